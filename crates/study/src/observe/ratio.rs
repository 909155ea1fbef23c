//! `RatioProbe`: T_out and the first peaks of F_in and F_out (with the
//! compression maxima), their flags, and the quiet start replayed when the
//! pulse arrives.

use super::{
    NEAR_NOISE_FACTOR, NOISE_AMPLITUDE, PeakFlag, force_peak::ContactSample, force_peak::ForcePeak,
    quadrature::Quadrature,
};
use crate::peak::{FirstMax, Peak, Sample};
use crate::{Error, Result};
use hertzchain_contact::Model;
use hertzchain_integrate::{Flow, Observer, Reads, StepView};

/// out / input where that is a finite number (an input peak that rounds
/// to 0 gives no ratio).
pub(super) fn ratio(out: f64, input: f64) -> Option<f64> {
    let r = out / input;
    (input > 0.0 && r.is_finite()).then_some(r)
}

/// First-peak finders for T_out, F_in and F_out (and the compression
/// maxima of the two contacts).
#[derive(Clone, Debug)]
pub struct RatioProbe {
    last: usize,
    mass_last_mg: f64,
    c_in: usize,
    c_out: usize,
    ke: FirstMax,
    f_in: ForcePeak,
    f_out: ForcePeak,
    /// The far end's signals stay exactly zero until the pulse arrives:
    /// their finders skip those samples and are shown the last few when
    /// the first other one comes ([`QuietStart`]).
    ke_quiet: QuietStart,
    out_quiet: QuietStart,
    /// Input kinetic energy T_in, J.
    pub t_in_j: f64,
    /// The work a drive did on the chain so far, J (over the states seen).
    work: Quadrature<1>,
    /// Whether the scene has a drive (without one its power is 0 and the
    /// work quadrature is not fed: its sum stays the +0 it would reach).
    driven: bool,
    /// A driven run's last samples of the work, (t µs, W J, P J/µs), and
    /// their copy from when T_out's peak last moved: the work up to the
    /// peak's time is interpolated from it ([`Self::input_energy_j`]).
    work_recent: WorkSamples,
    work_at_peak: Option<WorkSamples>,
    snapshot_due: bool,
    /// A precompressed lossy chain ([`PeakFlag::IllPosed`]).
    ill_posed: bool,
}

/// The last [`WorkSamples::LEN`] samples of a drive's work, oldest first
/// once full.
#[derive(Clone, Copy, Debug, Default)]
struct WorkSamples {
    samples: [(f64, f64, f64); WorkSamples::LEN],
    count: usize,
}

impl WorkSamples {
    /// More than the peak finder looks back (its kink check keeps four).
    const LEN: usize = 8;

    fn push(&mut self, sample: (f64, f64, f64)) {
        self.samples[self.count % Self::LEN] = sample;
        self.count += 1;
    }

    /// The work at `t`: cubic Hermite in (W, dW/dt = P) between the two
    /// samples about `t`, or `None` when `t` is outside them.
    fn at(&self, t: f64) -> Option<f64> {
        let n = self.count.min(Self::LEN);
        let ordered: Vec<_> = (0..n).map(|k| self.samples[(self.count - n + k) % Self::LEN]).collect();
        let pair = ordered.windows(2).find(|w| w[0].0 <= t && t <= w[1].0)?;
        let ((t0, w0, p0), (t1, w1, p1)) = (pair[0], pair[1]);
        let h = t1 - t0;
        if h <= 0.0 {
            return Some(w1);
        }
        let x = (t - t0) / h;
        let (x2, x3) = (x * x, x * x * x);
        Some(
            (2.0 * x3 - 3.0 * x2 + 1.0) * w0
                + (x3 - 2.0 * x2 + x) * h * p0
                + (-2.0 * x3 + 3.0 * x2) * w1
                + (x3 - x2) * h * p1,
        )
    }
}

impl RatioProbe {
    /// Probes for `chain`: the last grain's kinetic energy, contact 1
    /// (grains 1–2) and contact N−1 (grains N−1 to N), with the noise floor
    /// [`NOISE_AMPLITUDE`].
    pub fn new(model: &Model) -> Result<Self> {
        Self::with_noise_amplitude(model, NOISE_AMPLITUDE)
    }

    /// [`Self::new`] with the noise floor at `amplitude` (relative to the
    /// fastest initial speed and the struck pair's δ_max) instead of
    /// [`NOISE_AMPLITUDE`]: an integrator whose absolute error is larger
    /// than that needs a higher floor.
    pub fn with_noise_amplitude(model: &Model, amplitude: f64) -> Result<Self> {
        let (chain, table) = (model.chain(), model.table());
        let n = chain.len();
        if n < 2 {
            return Err(Error::TooFewForRatios { grains: n });
        }
        let t_in = chain.initial_kinetic_energy_j();
        let v0 = chain.velocity0().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if !(t_in > 0.0 && v0 > 0.0) {
            return Err(Error::NoImpulse);
        }
        let (c_in, c_out) = (1, n - 1);
        let f_scale = table
            .binary(c_in, v0)
            .map(|b| b.peak_force_kn())
            .filter(|f| f.is_finite() && *f > 0.0)
            .ok_or_else(|| Error::InvalidSetting {
                name: "contact grain 1 – grain 2".into(),
                value: format!("stiffness k = {:e} kN/mm^1.5", table.k()[c_in]),
                allowed: "a scene whose binary collision at the impact speed has a finite, positive peak \
                          force: the elastic constant or masses overflow or underflow"
                    .into(),
            })?;
        let m_last = chain.mass_mg()[n - 1];
        // Floors in the units of each signal: |v| for energy, δ for force.
        let v_thr = amplitude * v0;
        let law = table.law();
        let d_thr = |k: f64| law.overlap_at(k, amplitude.powf(1.5) * f_scale);
        // On a precompressed chain the finders follow the dynamic overlap
        // and report the dynamic force F(δ) − F0 (F_N is their ratio).
        // (F0 as the force pass evaluates it at δ0, so the dynamic force
        // starts at exactly 0).
        let delta0 = model.static_overlap_mm();
        let finder = |c: usize| {
            let k = table.k()[c];
            let f0 = if delta0[c] > 0.0 { law.force(k, delta0[c]) } else { 0.0 };
            ForcePeak::new(law, k, d_thr(k), delta0[c], f0)
        };
        Ok(RatioProbe {
            last: n - 1,
            mass_last_mg: m_last,
            c_in,
            c_out,
            ke: FirstMax::new(v_thr),
            f_in: finder(c_in),
            f_out: finder(c_out),
            ke_quiet: QuietStart::default(),
            out_quiet: QuietStart::default(),
            t_in_j: t_in,
            work: Quadrature::new(),
            driven: model.driven(),
            work_recent: WorkSamples::default(),
            work_at_peak: None,
            snapshot_due: false,
            ill_posed: model.preloaded() && table.lossy(),
        })
    }

    /// The work a drive did on the chain up to the last state seen, J.
    pub fn work_j(&self) -> f64 {
        self.work.sum()[0]
    }

    /// T_in: the initial kinetic energy plus the work a drive did up to
    /// the time of T_out's peak (by the last state seen while it is not
    /// found), J. A drive still acting when the run stops then gives the
    /// same T_in whenever the run stops and whatever the integrator's
    /// steps (the work between the samples about the peak is interpolated
    /// to it).
    pub fn input_energy_j(&self) -> f64 {
        let samples = if self.snapshot_due {
            Some(&self.work_recent)
        } else {
            self.work_at_peak.as_ref()
        };
        let at_peak = self.t_out().zip(samples).and_then(|(p, w)| w.at(p.t_us));
        self.t_in_j + at_peak.unwrap_or(self.work_j())
    }

    /// The initial kinetic energy plus all the work a drive did by the
    /// last state seen, J.
    pub fn total_input_energy_j(&self) -> f64 {
        self.t_in_j + self.work_j()
    }
    /// Whether all the peaks are known.
    pub fn done(&self) -> bool {
        self.ke.done() && self.f_in.done() && self.f_out.done()
    }
    /// First peak of the last grain's kinetic energy: (time µs, T_out J).
    pub fn t_out(&self) -> Option<Peak> {
        self.ke.peak().map(|p| Peak {
            t_us: p.t_us,
            value: 0.5 * self.mass_last_mg * p.value * p.value,
        })
    }
    /// First peak of the contact force between grains 1 and 2 as applied
    /// (the loading value where it jumps down), kN.
    pub fn f_in(&self) -> Option<Peak> {
        self.f_in.peak().map(|p| p.0)
    }
    /// First peak of the contact force between grains N−1 and N as
    /// applied, kN.
    pub fn f_out(&self) -> Option<Peak> {
        self.f_out.peak().map(|p| p.0)
    }
    /// The loading force at the first compression maximum (first peak of
    /// the overlap) of grains 1–2, kN.
    pub fn f_in_compression(&self) -> Option<Peak> {
        self.f_in.compression().map(|p| p.0)
    }
    /// The loading force at the first compression maximum of grains N−1
    /// and N, kN: where the force drops at a sliding entry and the contact
    /// later compresses further, this is the later maximum.
    pub fn f_out_compression(&self) -> Option<Peak> {
        self.f_out.compression().map(|p| p.0)
    }
    /// T_N = T_out / T_in.
    pub fn t_n(&self) -> Option<f64> {
        let t_in = self.input_energy_j();
        self.t_out().and_then(|p| ratio(p.value, t_in))
    }
    /// F_N = F_out / F_in.
    pub fn f_n(&self) -> Option<f64> {
        ratio(self.f_out()?.value, self.f_in()?.value)
    }
    /// F_out / F_in from the compression maxima.
    pub fn f_n_compression(&self) -> Option<f64> {
        ratio(self.f_out_compression()?.value, self.f_in_compression()?.value)
    }
    /// The caveat on T_N, if any.
    pub fn t_n_flag(&self) -> Option<PeakFlag> {
        let p = self.ke.peak()?;
        if !self.ke.done() {
            Some(PeakFlag::Unconfirmed)
        } else if p.value * p.value < NEAR_NOISE_FACTOR * self.ke.threshold() * self.ke.threshold() {
            Some(PeakFlag::NearNoise)
        } else {
            self.ill_posed.then_some(PeakFlag::IllPosed)
        }
    }
    /// The caveat on F_N, if any.
    pub fn f_n_flag(&self) -> Option<PeakFlag> {
        if self.c_in == self.c_out {
            return Some(PeakFlag::SameContact);
        }
        let (out, out_ok) = self.f_out.peak()?;
        let (_, in_ok) = self.f_in.peak()?;
        if !(out_ok && in_ok) {
            Some(PeakFlag::Unconfirmed)
        } else if out.value < NEAR_NOISE_FACTOR * self.f_out.floor_kn() {
            Some(PeakFlag::NearNoise)
        } else {
            self.ill_posed.then_some(PeakFlag::IllPosed)
        }
    }
}

impl RatioProbe {
    /// Feeds one state: time, the last grain's velocity and acceleration,
    /// and contacts 1 and N − 1 (what [`Observer::observe`] reads from a
    /// [`StepView`]). Returns whether all the peaks are known.
    #[inline]
    pub fn push(&mut self, t: f64, v_last: f64, a_last: f64, c_in: ContactSample, c_out: ContactSample) -> bool {
        if !self.ke.done() {
            let s = Sample {
                t,
                y: v_last.abs(),
                dy: if v_last < 0.0 { -a_last } else { a_last },
            };
            if !self.ke_quiet.skip(t, s.y == 0.0 && s.dy == 0.0) {
                if self.ke_quiet.count > 0 {
                    replay_energy(&mut self.ke, &mut self.ke_quiet);
                }
                self.ke.push(s);
            }
        }
        let out_live = !self.f_out.done() && {
            let zero = c_out.overlap_mm - self.f_out.delta0 == 0.0
                && c_out.rate == 0.0
                && c_out.force_kn == 0.0
                && !c_out.held;
            !self.out_quiet.skip(t, zero)
        };
        if out_live && self.out_quiet.count > 0 {
            replay_force(&mut self.f_out, &mut self.out_quiet);
        }
        // (Two calls, not a loop over an array of the finders and their
        // samples: building that array took a fifth of this function's time
        // in the lanes' batches, `perf annotate`.)
        #[inline(always)]
        fn feed(finder: &mut ForcePeak, t: f64, c: ContactSample) {
            if !finder.done() {
                finder.push(
                    Sample {
                        t,
                        y: c.overlap_mm,
                        dy: c.rate,
                    },
                    c.force_kn,
                    c.held || c.rate < 0.0,
                );
            }
        }
        feed(&mut self.f_in, t, c_in);
        if out_live {
            feed(&mut self.f_out, t, c_out);
        }
        self.done()
    }

    /// [`Self::push`] of the state at a fixed step's end, with the power
    /// `drive_power` a drive puts in then (J/µs; its work counts into
    /// T_in): what [`Observer::observe`] does with a view that is not a
    /// substep, for a caller without one (the lanes).
    #[inline]
    pub fn push_step(
        &mut self,
        t: f64,
        drive_power: f64,
        v_last: f64,
        a_last: f64,
        c_in: ContactSample,
        c_out: ContactSample,
    ) -> bool {
        if !self.driven {
            return self.push(t, v_last, a_last, c_in, c_out);
        }
        let end = self.work.push_end(t, [drive_power]);
        let peak_before = self.drive_before(end, t, drive_power);
        let done = self.push(t, v_last, a_last, c_in, c_out);
        self.drive_after(end, peak_before);
        done
    }

    /// A driven run, before the samples: the work's recent samples at a
    /// step end; the kinetic-energy peak's time so far.
    fn drive_before(&mut self, step_end: bool, t: f64, drive_power: f64) -> Option<f64> {
        if step_end {
            self.work_recent.push((t, self.work_j(), drive_power));
        }
        self.ke.peak().map(|p| p.t_us)
    }

    /// A driven run, after the samples: the work's samples about the peak
    /// are kept once the peak moved (taken at the step end after it moved,
    /// so that they bracket it).
    fn drive_after(&mut self, step_end: bool, peak_before: Option<f64>) {
        let peak = self.ke.peak().map(|p| p.t_us);
        if peak.is_some() && (peak != peak_before || self.work_at_peak.is_none()) {
            self.snapshot_due = true;
        }
        if step_end && self.snapshot_due {
            self.work_at_peak = Some(self.work_recent);
            self.snapshot_due = false;
        }
    }

    /// Whether [`Self::push`] still reads the samples of the contacts in
    /// and out: a finder whose peaks are known ignores them.
    #[inline]
    pub fn wants_contacts(&self) -> (bool, bool) {
        (!self.f_in.done(), !self.f_out.done())
    }

    /// The contacts whose overlaps the probe follows: (1, N − 1).
    pub fn contacts(&self) -> (usize, usize) {
        (self.c_in, self.c_out)
    }

    /// The grain (from 0) whose kinetic energy the probe follows: N − 1.
    pub fn last_grain(&self) -> usize {
        self.last
    }
}

impl Observer for RatioProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let contact = |c: usize| ContactSample::of(s, c);
        // (The work is known at step ends: the samples are taken there.)
        let (step_end, peak_before) = if self.driven {
            let end = self.work.push(s, [s.drive_power]);
            (end, self.drive_before(end, s.t_us, s.drive_power))
        } else {
            (false, None)
        };
        let (want_in, want_out) = self.wants_contacts();
        let c_in = if want_in {
            contact(self.c_in)
        } else {
            ContactSample::default()
        };
        let c_out = if want_out {
            contact(self.c_out)
        } else {
            ContactSample::default()
        };
        let done = self.push(
            s.t_us,
            s.velocity_mm_per_us(self.last),
            s.acceleration(self.last),
            c_in,
            c_out,
        );
        if self.driven {
            self.drive_after(step_end, peak_before);
        }
        if done { Flow::Stop } else { Flow::Continue }
    }
    /// The two contacts followed and the last grain's two (its
    /// acceleration).
    fn substep_reads(&self) -> Reads {
        let mut c = vec![self.c_in, self.c_out, self.last, self.last + 1];
        c.sort_unstable();
        c.dedup();
        Reads::Contacts(c)
    }
}

/// The start of a signal that is exactly zero until the pulse arrives
/// (the far end ahead of the front): its samples are not fed to the peak
/// finder one by one; the times of the last four are kept and shown to it
/// when the first non-zero sample comes. A finder that has seen only zero
/// samples holds nothing but its last four (no maximum, no candidate), so
/// this is the state it would have had: the peaks are bit-identical, and
/// the per-step cost before the front arrives is a comparison.
#[derive(Clone, Debug, Default)]
struct QuietStart {
    times: [f64; 4],
    count: usize,
    live: bool,
}

impl QuietStart {
    /// Whether the sample at `t` is skipped: `zero` and nothing non-zero
    /// seen yet. A first non-zero sample ends the quiet start for good.
    #[inline]
    fn skip(&mut self, t: f64, zero: bool) -> bool {
        if self.live {
            return false;
        }
        if zero {
            self.times[self.count % 4] = t;
            self.count += 1;
            return true;
        }
        self.live = true;
        false
    }

    /// The skipped samples' times the finder still needs (the last four at
    /// most), oldest first; empties the record.
    fn take(&mut self) -> impl Iterator<Item = f64> + use<> {
        let (n, times, count) = (self.count.min(4), self.times, self.count);
        self.count = 0;
        (0..n).map(move |k| times[(count - n + k) % 4])
    }
}

/// Shows `ke` the zero samples its quiet start skipped (once per run).
#[cold]
#[inline(never)]
fn replay_energy(ke: &mut FirstMax, quiet: &mut QuietStart) {
    for tq in quiet.take() {
        ke.push(Sample { t: tq, y: 0.0, dy: 0.0 });
    }
}

/// Shows `f` the zero samples (overlap δ0, at rest, no force) its quiet
/// start skipped (once per run).
#[cold]
#[inline(never)]
fn replay_force(f: &mut ForcePeak, quiet: &mut QuietStart) {
    let delta0 = f.delta0;
    for tq in quiet.take() {
        f.push(
            Sample {
                t: tq,
                y: delta0,
                dy: 0.0,
            },
            0.0,
            false,
        );
    }
}
