//! The step-size controller: dopri5's PI control of the step from the
//! error estimate, with its parameters named and their ranges stated.
//!
//! After a trial step of size h with scaled error err (the RMS of the
//! error estimate over atol · scale + rtol · |y|, so err ≤ 1 accepts), the
//! next step is h / fac with
//!
//! ```text
//! fac = clamp(err^α / err_old^β / SAFETY, 1 / FAC_MAX, 1 / FAC_MIN),  α = 1/5 − 0.75 β,
//! ```
//!
//! err_old the last accepted step's error (at least 1e-4); a rejected
//! step retries at h / min(1 / FAC_MIN, err^α / SAFETY) and the step after
//! a rejection does not grow.
//!
//! # References
//!
//! E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential
//! Equations I*, §II.4 (automatic step size control) and the code dopri5.f
//! (its `safe`, `fac1`, `fac2`, `beta`, whose defaults these are);
//! K. Gustafsson, ACM TOMS 17, 533 (1991) for the PI form.

/// Safety factor on the proposed step (dopri5's `safe`); 1e-4 < SAFETY < 1.
const SAFETY: f64 = 0.9;
/// Smallest ratio of the next step to this one (dopri5's `fac1`): a step
/// shrinks at most fivefold; 0 < FAC_MIN ≤ 1.
const FAC_MIN: f64 = 0.2;
/// Largest ratio of the next step to this one (dopri5's `fac2`): a step
/// grows at most tenfold; FAC_MAX ≥ 1.
const FAC_MAX: f64 = 10.0;
/// The PI controller's weight of the previous error (dopri5's `beta`,
/// "stabilized step size control"); 0 ≤ BETA ≤ 0.2.
const BETA: f64 = 0.04;
/// The exponent α = 1/(q + 1) − 0.75 β of the current error (q = 4, the
/// embedded solution's order).
const ALPHA: f64 = 0.2 - BETA * 0.75;
/// The floor of the previous error (dopri5's initial `facold`).
const ERR_OLD_MIN: f64 = 1e-4;

/// The controller's state between steps.
#[derive(Clone, Copy, Debug)]
pub(super) struct StepControl {
    /// The step the next trial takes (before the limits of the run), µs.
    pub(super) h: f64,
    /// The largest step, µs (the scene's shortest contact time).
    pub(super) h_max: f64,
    /// The last accepted step's error, at least [`ERR_OLD_MIN`].
    err_old: f64,
    /// Whether the last trial was rejected (the next accepted step then
    /// does not grow).
    last_reject: bool,
}

impl StepControl {
    /// A controller whose first trial is a thousandth of `h_max`.
    pub(super) fn new(h_max: f64) -> Self {
        StepControl {
            h: h_max * 1e-3,
            h_max,
            err_old: ERR_OLD_MIN,
            last_reject: false,
        }
    }

    /// Starts a run's step loop: the first accepted step may grow (a
    /// rejection in an earlier run does not hold it back).
    pub(super) fn forget_rejection(&mut self) {
        self.last_reject = false;
    }

    /// The step a rejected trial of size `h` with error `err` (> 1)
    /// retries at; it becomes the next trial's.
    pub(super) fn reject(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = err.powf(ALPHA);
        self.h = h / (1.0f64 / FAC_MIN).min(fac11 / SAFETY);
        self.last_reject = true;
        self.h
    }

    /// A trial redone shorter without an error verdict (a step truncated
    /// at an event that failed, a branch retry): the next trial is `h` and
    /// counts as after a rejection.
    pub(super) fn retry(&mut self, h: f64) {
        self.h = h;
        self.last_reject = true;
    }

    /// The step after an accepted one: `h_full` the trial's length before
    /// any truncation at an event, `h` the length taken, `err` its error
    /// (≤ 1). Also records the error for the next proposal.
    pub(super) fn accept(&mut self, h_full: f64, h: f64, err: f64) -> f64 {
        let fac11 = err.max(1e-300).powf(ALPHA);
        let mut fac = fac11 / self.err_old.powf(BETA);
        fac = (1.0f64 / FAC_MAX).max((1.0f64 / FAC_MIN).min(fac / SAFETY));
        let mut h_new = h_full / fac;
        if self.last_reject {
            h_new = h_new.min(h);
        }
        self.err_old = err.max(ERR_OLD_MIN);
        self.last_reject = false;
        h_new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controller_keeps_its_limits() {
        let mut c = StepControl::new(1.0);
        assert_eq!(c.h, 1e-3);
        // A tiny error grows the step tenfold at most, a huge one shrinks
        // it fivefold at most.
        assert_eq!(c.accept(1.0, 1.0, 0.0), FAC_MAX);
        assert!((c.reject(1.0, 1e30) - FAC_MIN).abs() < 1e-15);
        // After a rejection the accepted step does not grow.
        assert_eq!(c.accept(1.0, 0.5, 1e-8), 0.5);
        // An error of exactly 1 with the floor of the previous error
        // shrinks by SAFETY / ERR_OLD_MIN^β … as dopri5 does.
        let mut c = StepControl::new(1.0);
        let h = c.accept(1.0, 1.0, 1.0);
        let expected = 1.0 / (1.0f64 / ERR_OLD_MIN.powf(BETA) / SAFETY);
        assert!((h - expected).abs() < 1e-15, "{h} vs {expected}");
        assert!(h < 1.0);
    }
}
