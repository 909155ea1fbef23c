//! One accepted step: trial steps shortened until one passes the error
//! test, truncated at the first event or the drive's next breakpoint, its
//! substeps and end shown to the observer, branches switched and settled,
//! the energy guard checked.

use super::branches::MAX_RETRIES;
use super::events::{Event, EventKind};
use super::output::{SUBSTEPS, SubstepPlan};
use super::{At, Rk45};
use crate::{Error, Flow, Observer, Result};

/// What one accepted step ended on ([`Rk45::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Step {
    /// The step's full length, a drive's breakpoint or t_end: no event.
    Accepted,
    /// An event, where the step was truncated; the contact's branch has
    /// been switched.
    Event(Event),
}

/// The step loop's state over one [`Rk45::run`].
pub(super) struct Stepping {
    /// Where the run ends, µs.
    pub(super) t_end_us: f64,
    /// Steps below this are too small: 1e-14 of the largest step, µs.
    pub(super) h_min: f64,
    /// What the observer reads inside a step, when not everything.
    pub(super) plan: Option<SubstepPlan>,
    /// Accepted steps in a row shorter than `h_min`.
    pub(super) tiny: u32,
    /// Events in a row at θ < 1e-6 (a step collapsing onto events).
    pub(super) crowded: u32,
    /// Retries of the current step for a branch missed inside it.
    pub(super) retries: u32,
}

impl<'c> Rk45<'c> {
    /// [`Self::step`] compiled for the widest vector unit this CPU has
    /// (AVX2, detected at run time) or for the baseline target: the step's
    /// loops over the contacts are the same operations in the same order
    /// (no FMA, no reassociation), so both give the same bits; AVX2 steps
    /// four components per instruction where the baseline steps two.
    #[inline(always)]
    pub(super) fn step_on_this_cpu<O: Observer>(
        &mut self,
        lp: &mut Stepping,
        observer: &mut O,
    ) -> Result<(Step, Flow)> {
        #[cfg(target_arch = "x86_64")]
        if !self.baseline && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was detected on this CPU just now.
            #[allow(unsafe_code)]
            return unsafe { self.step_avx2(lp, observer) };
        }
        self.step(lp, observer)
    }

    /// [`Self::step`] with AVX2 enabled (its callees are `inline(always)`,
    /// so they are compiled with it).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2<O: Observer>(&mut self, lp: &mut Stepping, observer: &mut O) -> Result<(Step, Flow)> {
        self.step(lp, observer)
    }

    /// Takes one accepted step towards `lp.t_end_us` (redoing rejected
    /// trials shorter), shows its substeps and its end to `observer`, and
    /// says whether it ended on an event and what the observer answered.
    /// The step ends on an event (its contact's branch switched, the
    /// integration restarted), on the drive's next breakpoint or at t_end,
    /// whichever comes first.
    ///
    /// # Errors
    ///
    /// [`Error::StepSizeTooSmall`] when steps collapse, [`Error::Rk45Unstable`]
    /// for a non-finite state or an energy gain, [`Error::Unsettled`] when
    /// the branches cannot be made consistent.
    #[inline(always)]
    pub(super) fn step<O: Observer>(&mut self, lp: &mut Stepping, observer: &mut O) -> Result<(Step, Flow)> {
        loop {
            let mut h_full = self.control.h.min(self.control.h_max).min(lp.t_end_us - self.t);
            // A step ends on the drive's next breakpoint, never across it.
            while self.next_break < self.breaks.len() && self.breaks[self.next_break] <= self.t {
                self.next_break += 1;
            }
            let to_break = self.breaks.get(self.next_break).map(|b| b - self.t);
            if let Some(dt) = to_break
                && dt <= h_full
            {
                h_full = dt;
            }
            let mut h = h_full;
            let err = self.trial(h);
            if !err.is_finite() {
                return Err(self.unstable("a non-finite state in a trial step"));
            }
            if err > 1.0 {
                self.counts.rejected += 1;
                let h_next = self.control.reject(h, err);
                if h_next < lp.h_min {
                    return Err(Error::StepSizeTooSmall {
                        t_us: self.t,
                        h_us: h_next,
                    });
                }
                continue;
            }
            // Accepted: look for events inside it.
            self.prepare_dense(h);
            let event = self.locate();
            if let Some(Event { theta: th, .. }) = event {
                // Redo the step to end exactly at the event. The shorter
                // step's error is below the accepted one's, but its state is
                // checked like any other.
                h *= th.max(1e-12);
                let err_event = self.trial(h);
                if !err_event.is_finite() {
                    return Err(self.unstable("a non-finite state in a step truncated at an event"));
                }
                if err_event > 1.0 {
                    self.counts.rejected += 1;
                    self.control.retry(0.5 * h);
                    continue;
                }
                if th < 1e-6 {
                    lp.crowded += 1;
                    if lp.crowded > 10_000 {
                        return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                    }
                } else {
                    lp.crowded = 0;
                }
            } else {
                lp.crowded = 0;
                // A branch that is wrong at the step's end with no crossing
                // found means the crossing and its reversal both fell
                // between the event probes: redo the step shorter.
                if self.table.lossy()
                    && self.regularized.is_none()
                    && lp.retries < MAX_RETRIES
                    && h > 1e3 * lp.h_min
                    && let Some((c, _)) = self.inconsistent(true)
                    && self.violation(true, c) > 4.0 * self.violation(false, c)
                {
                    lp.retries += 1;
                    self.counts.retried += 1;
                    self.control.retry(0.25 * h);
                    continue;
                }
            }
            lp.retries = 0;
            // The next step's size (the controller's PI proposal).
            let h_new = self.control.accept(h_full, h, err);
            // Observers see the dense output inside the step too, so peaks
            // are located on a fine grid however long the step. (Without an
            // event the step is the one `locate` searched, its dense output
            // already prepared.)
            if event.is_some() {
                self.prepare_dense(h);
            }
            let mut flow = Flow::Continue;
            // The substeps, and the uniform samples asked for, in time order.
            self.thetas.clear();
            self.thetas
                .extend((1..SUBSTEPS).map(|j| (j as f64 / SUBSTEPS as f64, false)));
            if let Some(ds) = self.settings.sample_us {
                while (self.next_sample as f64) * ds <= self.t + h {
                    let th = ((self.next_sample as f64) * ds - self.t) / h;
                    self.thetas.push((th.clamp(0.0, 1.0), true));
                    self.next_sample += 1;
                }
                self.thetas.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let (times, next) = &mut self.sample_times;
            if times.get(*next).is_some_and(|&t| t <= self.t + h) {
                while let Some(&t) = times.get(*next)
                    && t <= self.t + h
                {
                    self.thetas.push((((t - self.t) / h).clamp(0.0, 1.0), true));
                    *next += 1;
                }
                self.thetas.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let mut theta_prev = 0.0;
            // (A sliding contact's force comes from a solve over its run of
            // contacts: the whole state then.)
            let sparse = lp.plan.as_ref().filter(|_| !self.any_sliding());
            for j in 0..self.thetas.len() {
                let (th, sample) = self.thetas[j];
                if let Some(plan) = sparse {
                    self.fill_sparse(th, plan);
                } else {
                    self.dense_state(th);
                    let mut f = std::mem::take(&mut self.f);
                    self.forces(At::Dense, &mut f);
                    self.f = f;
                    self.fill_padded();
                }
                if self.driver.is_some() {
                    let power_before = self.drive_power;
                    self.pad_walls();
                    self.work_bound += (0.5 * (power_before + self.drive_power) * (th - theta_prev) * h).max(0.0);
                    theta_prev = th;
                }
                let mut view = self.view();
                view.t_us = self.t + th * h;
                view.substep = true;
                view.sample = sample;
                flow = flow.most_urgent(observer.observe(&view));
            }
            // Advance.
            std::mem::swap(&mut self.y, &mut self.y_new);
            let on_break = event.is_none() && to_break.is_some_and(|dt| h >= dt);
            self.t = if on_break {
                self.breaks[self.next_break]
            } else {
                self.t + h
            };
            self.counts.accepted += 1;
            // Observers see the step's end as the step reached it: at a
            // breakpoint, the drive's left limit (the restart below shows
            // the right one).
            self.clock(self.t, true);
            // (FSAL; k[6] is rewritten by the next trial before it is read.)
            self.k.swap(0, 6);
            // Forces at the new state on the old branches, for the observer:
            // the last stage's (FSAL: the same state, branches and walls)
            // unless a drive's clock moved the walls to a breakpoint.
            if self.driver.is_none() {
                std::mem::swap(&mut self.f, &mut self.f_end);
            } else {
                let mut f = std::mem::take(&mut self.f);
                self.forces(At::State, &mut f);
                self.f = f;
            }
            let power_before = self.drive_power;
            self.fill_view();
            if self.driver.is_some() {
                self.work_bound += (0.5 * (power_before + self.drive_power) * (1.0 - theta_prev) * h).max(0.0);
            }
            flow = flow.most_urgent(observer.observe(&self.view()));
            // Past a breakpoint the drive's right-hand side jumps: restart.
            let mut switched = on_break;
            if let Some(ev) = event {
                self.switch(ev.contact, ev.kind);
                switched = ev.kind != EventKind::Touch;
            }
            if self.table.lossy() && self.regularized.is_none() && self.settle()? {
                switched = true;
            }
            {
                if switched {
                    // The right-hand side changed: restart (no FSAL) and let
                    // observers see the post-switch accelerations.
                    self.rhs(false, 0);
                    self.fill_view();
                    flow = flow.most_urgent(observer.observe(&self.view()));
                }
            }
            self.control.h = h_new;
            if h < lp.h_min {
                lp.tiny += 1;
                if lp.tiny > 10_000 {
                    return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                }
            } else {
                lp.tiny = 0;
            }
            self.check()?;
            let step = match event {
                Some(ev) => Step::Event(ev),
                None => Step::Accepted,
            };
            return Ok((step, flow));
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{Flow, Observer, Rk45, Rk45Settings, StepView};
    use hertzchain_contact::Model;
    use hertzchain_core::{ChainSpec, Disorder, Dissipation, Distribution, Initial};

    /// Every step's time, first grain's and last grain's state, in bits.
    #[derive(Default)]
    struct Trace(Vec<[u64; 5]>);
    impl Observer for Trace {
        fn observe(&mut self, s: &StepView<'_>) -> Flow {
            let n = s.grains();
            self.0.push([
                s.t_us.to_bits(),
                s.displacement_mm(0).to_bits(),
                s.velocity_mm_per_us(0).to_bits(),
                s.displacement_mm(n - 1).to_bits(),
                s.velocity_mm_per_us(n - 1).to_bits(),
            ]);
            Flow::Continue
        }
    }

    #[test]
    fn the_avx2_step_and_the_baseline_step_give_the_same_bits() {
        let mut specs = vec![
            ChainSpec::doney_sen_tapered(20, 0.1, 0.0),
            // (Loss branches and the sliding mode.)
            ChainSpec::doney_sen_tapered(16, 0.1, 0.09),
            ChainSpec::doney_sen_monodisperse(30, 0.05),
        ];
        let mut disordered = ChainSpec::doney_sen_monodisperse(60, 0.0);
        disordered.disorder = Some(Disorder {
            relative: 0.05,
            on_mass: false,
            distribution: Distribution::Uniform,
            seed: 4,
        });
        specs.push(disordered);
        let mut damped = ChainSpec::doney_sen_tapered(12, 0.05, 0.0);
        damped.dissipation = Some(Dissipation {
            model: Some(hertzchain_core::DashpotModel::Viscous),
            gamma: 0.05,
            drag: 0.001,
        });
        specs.push(damped);
        let mut cone = ChainSpec::doney_sen_tapered(10, 0.0, 0.02);
        cone.contact.exponent = 2.0;
        cone.initial = Initial::Struck {
            velocity_mm_per_us: 0.02,
        };
        specs.push(cone);
        for spec in &specs {
            let model = Model::new(spec.build().unwrap()).unwrap();
            let run = |baseline: bool| {
                let mut s = Rk45::new(&model, Rk45Settings::default()).unwrap();
                if baseline {
                    s = s.baseline_target();
                }
                let mut trace = Trace::default();
                let stats = s.run(300.0, &mut trace).unwrap();
                (stats, s.counts, trace.0)
            };
            let (a, b) = (run(false), run(true));
            assert!(a.2.len() > 100, "{spec:?}");
            assert_eq!(a.0, b.0, "{spec:?}");
            assert_eq!(a.1, b.1, "{spec:?}");
            assert!(a.2 == b.2, "{spec:?}: the traces differ");
        }
    }
}
