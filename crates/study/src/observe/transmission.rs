//! `TransmissionProbe`: the amplitude a sine drive transmits to the far end,
//! measured over the run's last periods.

use super::{quadrature::Quadrature, ratio::ratio};
use hertzchain_contact::Model;
use hertzchain_integrate::{Flow, Observer, StepView};
use serde::{Deserialize, Serialize};

/// The steady response of a chain driven by a sine wall motion: the RMS of
/// the dynamic force (less its value at t = 0) on the far end's contact and
/// on the driven wall's contact, over the last periods of the run (the last
/// five, at most the run's second half). Their ratio is the transmission
/// that a frequency sweep turns into a spectrum. The mean squares are
/// integrals over the states the integrator shows (Simpson's rule on RK45's
/// dense output, the trapezoid rule on Verlet's steps), from exactly the
/// window's start.
#[derive(Clone, Debug)]
pub struct TransmissionProbe {
    c_far: usize,
    c_drive: usize,
    start_us: f64,
    f0: [f64; 2],
    squares: Quadrature<2>,
    /// The first state's time and the last step end's, µs.
    first_us: Option<f64>,
    last_end_us: f64,
}

/// What [`TransmissionProbe`] measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transmission {
    /// RMS dynamic force on the far end's contact, kN.
    pub far_rms_kn: f64,
    /// RMS dynamic force on the driven wall's contact, kN.
    pub drive_rms_kn: f64,
    /// far / drive (none where the drive's force is 0).
    pub ratio: Option<f64>,
    /// The window the RMS covers, µs.
    pub window_us: f64,
}

impl TransmissionProbe {
    /// A probe for a run of `model` to `t_end_us`, if a wall is driven by
    /// a sine.
    pub fn new(model: &Model, t_end_us: f64) -> Option<Self> {
        let chain = model.chain();
        let d = chain.drive()?;
        let n = chain.len();
        let period = d.period_us()?;
        let left_driven = d.left.as_ref().is_some_and(|m| m.period_us().is_some());
        let (c_drive, c_far) = if left_driven {
            (0, if chain.right().is_wall() { n } else { n - 1 })
        } else {
            (n, if chain.left().is_wall() { 0 } else { 1 })
        };
        let window = (5.0 * period).min(0.5 * t_end_us);
        Some(TransmissionProbe {
            c_far,
            c_drive,
            start_us: t_end_us - window,
            f0: [0.0; 2],
            squares: Quadrature::from(t_end_us - window),
            first_us: None,
            last_end_us: f64::NEG_INFINITY,
        })
    }

    /// The result, once the run covered part of the window.
    pub fn result(&self) -> Option<Transmission> {
        let span_us = self.last_end_us - self.start_us.max(self.first_us?);
        if !(span_us > 0.0) {
            return None;
        }
        let [far, drive] = self.squares.sum().map(|q| (q / span_us).sqrt());
        Some(Transmission {
            far_rms_kn: far,
            drive_rms_kn: drive,
            ratio: ratio(far, drive),
            window_us: span_us,
        })
    }
}

impl TransmissionProbe {
    /// The contacts whose forces the probe follows: (far, driven).
    pub fn contacts(&self) -> (usize, usize) {
        (self.c_far, self.c_drive)
    }

    /// The forces of [`Self::contacts`] before the step's samples are
    /// squared: those of step 0 are the baseline.
    fn squares_of(&mut self, step: u64, substep: bool, f: [f64; 2]) -> [f64; 2] {
        if step == 0 && !substep {
            self.f0 = f;
        }
        [(f[0] - self.f0[0]).powi(2), (f[1] - self.f0[1]).powi(2)]
    }

    /// Feeds the state at a fixed step's end (step `step`, time `t`): the
    /// forces of [`Self::contacts`], as [`Observer::observe`] reads them
    /// from a view that is not a substep.
    pub fn push_step(&mut self, step: u64, t: f64, f_far: f64, f_drive: f64) {
        let sq = self.squares_of(step, false, [f_far, f_drive]);
        self.first_us.get_or_insert(t);
        if self.squares.push_end(t, sq) {
            self.last_end_us = t;
        }
    }
}

impl Observer for TransmissionProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let f = [s.contact_force_kn(self.c_far), s.contact_force_kn(self.c_drive)];
        let sq = self.squares_of(s.step, s.substep, f);
        self.first_us.get_or_insert(s.t_us);
        if self.squares.push(s, sq) {
            self.last_end_us = s.t_us;
        }
        Flow::Continue
    }
}
