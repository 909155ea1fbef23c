//! Observables as observers: the ratio probe (T_N, F_N and their peaks), the
//! energy ledger, time series, the transmission of a sine drive, maxima.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use hertzchain_contact::Model;
use hertzchain_core::Chain;
use hertzchain_integrate::{Flow, Observer, Reads, StepView};

use hertzchain_contact::ContactLaw;
use serde::{Deserialize, Serialize};

use crate::peak::{FirstMax, PROMINENCE, Peak, Sample};
use crate::{Error, Result, SeriesSpec};

/// Force maxima below this fraction of the input scale (the struck pair's
/// binary peak force) are noise, not peaks.
pub const NOISE_FRACTION: f64 = 1e-9;

/// The same floor in amplitude units, NOISE_FRACTION^{2/3}: a speed below
/// 1e-6 of the fastest initial speed, or an overlap below 1e-6 of the
/// struck pair's δ_max (scaled by its stiffness), has not been reached by
/// the pulse. For the last grain's kinetic energy this is
/// 1e-12 (m_N/m_1) T_in of a struck chain: ahead of the pulse the precursor
/// grows monotonically, so only an integrator's rounding-level wiggles lie
/// below it, while the rattling of a tiny last grain (T_N ≈ 1e-10 at
/// N = 20, q = 0.3) lies far above it.
pub const NOISE_AMPLITUDE: f64 = 1e-6;

/// A ratio is flagged as near the noise floor below this multiple of it.
pub const NEAR_NOISE_FACTOR: f64 = 10.0;

/// A caveat on a reported ratio.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum PeakFlag {
    /// The peak (T_out, or F_out for F_N) lies within 10× of the noise
    /// floor ([`NOISE_AMPLITUDE`]): it may be a rattle of a tiny grain, and
    /// small changes of the scene can move it by orders of magnitude.
    NearNoise,
    /// The run ended before the signal fell from its maximum: the value is
    /// the largest seen, not a confirmed first peak.
    Unconfirmed,
    /// N = 2: grains 1–2 are both the struck and the last contact, so
    /// F_N = 1 by construction.
    SameContact,
}

impl std::fmt::Display for PeakFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PeakFlag::NearNoise => "near-noise",
            PeakFlag::Unconfirmed => "unconfirmed",
            PeakFlag::SameContact => "same-contact",
        })
    }
}

/// Samples a force finder waits, after the applied force left the loading
/// branch, for the overlap's maximum to be located (a kink maximum takes
/// two samples to resolve) before it takes the overlap at the drop.
const DROP_WAIT: u8 = 4;

/// A drop of the applied force below the loading branch that no maximum
/// of δ explains (yet).
#[derive(Clone, Copy, Debug)]
struct Drop {
    /// Samples seen since the drop.
    waited: u8,
    /// Whether the contact left the loading branch (dδ/dt < 0 or held) at
    /// one of them.
    yielded: bool,
    /// The overlap at the drop.
    at: Peak,
}

/// One contact's state as [`RatioProbe::push`] reads it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactSample {
    /// Overlap δ, mm.
    pub overlap_mm: f64,
    /// dδ/dt, mm/µs.
    pub rate: f64,
    /// The force the integrator applies, kN.
    pub force_kn: f64,
    /// Held at dδ/dt = 0 in the sliding mode of the loss law.
    pub held: bool,
}

/// The first peaks of one contact's force: the applied force's (F_in,
/// F_out) and the overlap's (the compression maximum).
///
/// The applied force f = m k δ^{3/2} is the loading force times a branch
/// factor m ≤ 1: 1 while loading, 1 − ω while unloading, λ ∈ [1 − ω, 1]
/// while held in the sliding mode. Its first maximum lies where the
/// overlap stops growing: a smooth maximum of δ (ω = 0), or a jump down
/// where the contact leaves the loading branch (to unloading or sliding)
/// at dδ/dt = 0; its value is then the left limit, the loading force at
/// that overlap. So the overlap's maxima are the candidates (located on the
/// Hermite interpolant, kinks included), and one counts as the force's peak
/// once the applied force has fallen [`PROMINENCE`] below its loading
/// value. Where the force drops with no maximum of δ located (the overlap
/// held on a plateau, its rate a rounding-level positive number), the
/// overlap at the drop is taken after [`DROP_WAIT`] samples. The overlap's
/// own first peak (prominence on δ) is kept beside it: where a held
/// contact later compresses further, it is the later compression maximum.
#[derive(Clone, Debug)]
struct ForcePeak {
    k: f64,
    law: ContactLaw,
    /// The contact's static overlap (a precompression; else 0), mm: the
    /// finder follows the dynamic overlap δ − δ0.
    delta0: f64,
    /// Its static force, kN: peaks are reported as the dynamic force
    /// F(δ) − F0.
    f0: f64,
    delta: FirstMax,
    found: Option<Peak>,
    dropped: Option<Drop>,
    prev: Option<Sample>,
}

impl ForcePeak {
    fn new(law: ContactLaw, k: f64, threshold_mm: f64, delta0: f64, f0: f64) -> Self {
        ForcePeak {
            k,
            law,
            delta0,
            f0,
            delta: FirstMax::new(threshold_mm),
            found: None,
            dropped: None,
            prev: None,
        }
    }

    #[inline(always)]
    fn push(&mut self, s: Sample, f_applied: f64, yielding: bool) {
        let s = Sample {
            y: s.y - self.delta0,
            ..s
        };
        self.delta.push(s);
        let prev = self.prev.replace(s);
        if self.found.is_some() {
            return;
        }
        if let Some(c) = self.delta.candidate() {
            if f_applied < self.loading(c.value) * (1.0 - PROMINENCE) {
                self.found = Some(c);
            }
            return;
        }
        match self.dropped {
            // The force fell and no maximum of δ was located since: the
            // overlap at the drop, if the contact really left the loading
            // branch (dδ/dt < 0 or held) at a sample of the wait — a dip of
            // a step or of a brief sliding episode is a maximum, even if the
            // force recovers at once. A fixed step's blended force can dip
            // by itself at a grazing touch of dδ/dt = 0 (the extrapolated
            // rate crosses zero, the real one turns back): no maximum.
            Some(d) if d.waited + 1 >= DROP_WAIT => {
                if d.yielded || yielding {
                    self.found = Some(d.at);
                } else {
                    self.dropped = None;
                }
            }
            Some(d) => {
                self.dropped = Some(Drop {
                    waited: d.waited + 1,
                    yielded: d.yielded || yielding,
                    at: d.at,
                })
            }
            None if s.y >= self.delta.threshold() && f_applied < self.loading(s.y) * (1.0 - PROMINENCE) => {
                let at = match prev {
                    Some(p) if p.y > s.y => Peak { t_us: p.t, value: p.y },
                    _ => Peak { t_us: s.t, value: s.y },
                };
                self.dropped = Some(Drop {
                    waited: 0,
                    yielded: yielding,
                    at,
                });
            }
            None => {}
        }
    }

    fn done(&self) -> bool {
        self.found.is_some() && self.delta.done()
    }

    /// The loading force at dynamic overlap `y`, kN.
    #[inline]
    fn loading(&self, y: f64) -> f64 {
        self.law.force(self.k, y + self.delta0)
    }

    fn force(&self, p: Peak) -> Peak {
        Peak {
            t_us: p.t_us,
            value: self.dynamic(p.value),
        }
    }

    /// The dynamic force F(δ0 + y) − F(δ0), kN: by its Taylor series where
    /// y ≪ δ0 (the difference would cancel to rounding, even to 0).
    fn dynamic(&self, y: f64) -> f64 {
        if self.delta0 > 0.0 && y.abs() < 1e-4 * self.delta0 {
            let n = self.law.exponent();
            let x = y / self.delta0;
            self.f0 * n * x * (1.0 + 0.5 * (n - 1.0) * x * (1.0 + (n - 2.0) * x / 3.0))
        } else {
            self.loading(y) - self.f0
        }
    }

    /// The applied force's first peak (kN), and whether it is confirmed.
    fn peak(&self) -> Option<(Peak, bool)> {
        match self.found {
            Some(p) => Some((self.force(p), true)),
            None => self.delta.peak().map(|p| (self.force(p), false)),
        }
    }

    /// The overlap's first peak as a force (kN), and whether it is confirmed.
    fn compression(&self) -> Option<(Peak, bool)> {
        self.delta.peak().map(|p| (self.force(p), self.delta.done()))
    }

    /// The noise floor in force units, kN.
    fn floor_kn(&self) -> f64 {
        self.dynamic(self.delta.threshold())
    }
}

/// out / input where that is a finite number (an input peak that rounds
/// to 0 gives no ratio).
fn ratio(out: f64, input: f64) -> Option<f64> {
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
        })
    }

    /// The work a drive did on the chain up to the last state seen, J.
    pub fn work_j(&self) -> f64 {
        self.work.sum()[0]
    }

    /// T_in: the initial kinetic energy plus the work a drive did by the
    /// last state seen, J.
    pub fn input_energy_j(&self) -> f64 {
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
            None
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
            None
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
        for (finder, c, live) in [(&mut self.f_in, c_in, true), (&mut self.f_out, c_out, out_live)] {
            if live && !finder.done() {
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
        self.done()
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
        let contact = |c: usize| ContactSample {
            overlap_mm: s.overlap_mm(c),
            rate: s.overlap_rate(c),
            force_kn: s.contact_force_kn(c),
            held: s.contact_sliding(c),
        };
        if self.driven {
            self.work.push(s, [s.drive_power]);
        }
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

/// Energy bookkeeping: total energy now, its largest deviation from the
/// start, and what has been dissipated.
///
/// The stored energy counts each contact along its current branch: the Hertz
/// potential V while loading, (1 − ω) V while unloading (what it will give
/// back). So `dissipated = E₀ − KE − PE` is exact whenever contacts are open,
/// and at ω = 0 the deviation measures the integrator's energy error.
///
/// Beside it the probe keeps a ledger by mechanism, each a trapezoidal
/// quadrature over the states seen of its power: the work of a drive
/// (walls' contact forces × their velocities, external forces × their
/// grains' velocities), the loss to ω (the loading force less the
/// unloading branch's, times |dδ/dt|, while a contact opens), to dashpots (the applied force less the elastic one,
/// times dδ/dt) and to drag (η Σ v²). With the mechanical energy
/// E = KE + Σ V(δ) (− g Σ m u), E(t) = E(0) + W − L_ω − L_dashpot − L_drag
/// up to the integrator's and the quadrature's error: the residual.
#[derive(Clone, Debug)]
pub struct EnergyProbe {
    mass_mg: Vec<f64>,
    /// Initial total energy, J.
    pub initial_j: f64,
    /// Total energy at the last state seen, J.
    pub current_j: f64,
    /// Largest |E − E₀| seen, J.
    pub max_deviation_j: f64,
    /// The ledger's terms so far, J.
    pub ledger: Ledger,
    drag: f64,
    mechanical0_j: f64,
    seen: bool,
    quadrature: Quadrature<4>,
}

/// Energy by mechanism over a run, J ([`EnergyProbe`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    /// Work a drive did on the chain.
    pub work_in_j: f64,
    /// Lost to the restitutive loss ω.
    pub dissipated_omega_j: f64,
    /// Lost in the contacts' dashpots.
    pub dissipated_dashpot_j: f64,
    /// Lost to drag.
    pub dissipated_drag_j: f64,
    /// E(end) − [E(0) + W − losses], with E = KE + Σ V(δ) (− g Σ m u): the
    /// integrator's and the quadrature's error.
    pub balance_residual_j: f64,
}

impl EnergyProbe {
    /// A probe for `chain`.
    pub fn new(chain: &Chain) -> Self {
        let e0 = chain.initial_kinetic_energy_j();
        EnergyProbe {
            mass_mg: chain.mass_mg().to_vec(),
            initial_j: e0,
            current_j: e0,
            max_deviation_j: 0.0,
            ledger: Ledger::default(),
            drag: chain.dissipation().map_or(0.0, |d| d.drag),
            mechanical0_j: 0.0,
            seen: false,
            quadrature: Quadrature::new(),
        }
    }

    /// The powers of the ledger at one state: (work in, ω, dashpot, drag),
    /// J/µs, and the mechanical energy KE + Σ V(δ) (− g Σ m u), J.
    fn powers(&self, s: &StepView<'_>) -> ([f64; 4], f64) {
        let t = s.table;
        let law = t.law();
        let dashpot = t.dashpot().is_some();
        let (mut p_omega, mut p_dash, mut elastic) = (0.0, 0.0, 0.0);
        for c in 0..t.len() {
            let d = s.overlap_mm(c);
            if !(d > hertzchain_contact::OPEN_BELOW_MM) || t.k()[c] == 0.0 {
                continue;
            }
            elastic += law.potential(t.k()[c], d);
            let r = s.overlap_rate(c);
            let fl = t.loading_force(c, d);
            let f = s.contact_force_kn(c);
            // The contacts' loss rate (f − F_l) dδ/dt: ω's share is the
            // unloading branch's reduction while the contact opens, the
            // dashpot's the rest (each all of it where the other is absent).
            let keep = t.keep()[c];
            if !dashpot {
                p_omega += (f - fl) * r;
            } else if keep == 1.0 {
                p_dash += (f - fl) * r;
            } else {
                let f_el = if r < 0.0 { keep * fl } else { fl };
                p_omega += (f_el - fl) * r;
                p_dash += (f - f_el) * r;
            }
        }
        let p_drag = if self.drag > 0.0 {
            (0..s.grains())
                .map(|i| self.drag * s.velocity_mm_per_us(i).powi(2))
                .sum()
        } else {
            0.0
        };
        let e = s.kinetic_energy_j(&self.mass_mg) + elastic + s.body_potential_j(&self.mass_mg);
        ([s.drive_power, p_omega, p_dash, p_drag], e)
    }
}

impl Observer for EnergyProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let e = s.kinetic_energy_j(&self.mass_mg) + s.potential_energy_j() + s.body_potential_j(&self.mass_mg);
        // (The first state seen: an adaptive integrator's dense output
        // inside its first step also counts step 0.)
        if !self.seen {
            self.initial_j = e;
        }
        self.current_j = e;
        self.max_deviation_j = self.max_deviation_j.max((e - self.initial_j).abs());
        let (p, mech) = self.powers(s);
        if !self.seen {
            self.mechanical0_j = mech;
            self.seen = true;
        }
        if !self.quadrature.push(s, p) {
            return Flow::Continue;
        }
        let [w, lo, ld, lr] = self.quadrature.sum();
        let l = &mut self.ledger;
        (
            l.work_in_j,
            l.dissipated_omega_j,
            l.dissipated_dashpot_j,
            l.dissipated_drag_j,
        ) = (w, lo, ld, lr);
        l.balance_residual_j = mech
            - (self.mechanical0_j + l.work_in_j - l.dissipated_omega_j - l.dissipated_dashpot_j - l.dissipated_drag_j);
        // A recorder never has "everything it needs": it never ends a run.
        Flow::Continue
    }
}

/// Records a time series of chosen grains and contacts, to a CSV file or
/// in memory ([`SeriesTable`]): `t_us`, then
/// per grain g `u_mm_g`, `v_mm_per_us_g`, `ke_j_g`, `f_net_kn_g` (net force,
/// positive towards grain N), per contact j (0 = left end, j = grains j and
/// j + 1, N = right end) `delta_mm_cj`, `rate_mm_per_us_cj`, `force_kn_cj`
/// (the force as applied, branch factor included) and `mode_cj`
/// (0 open, 1 loading, 2 unloading, 3 sliding, [`hertzchain_integrate::ContactMode::code`]), and
/// with energy `ke_total_j`, `pe_j`, `e_total_j` and the ledger's
/// `work_in_j`, `dissipated_omega_j`, `dissipated_dashpot_j`,
/// `dissipated_drag_j` ([`EnergyProbe`]; on an adaptive integrator's samples,
/// as of the last step's end).
///
/// Rows are every `every`-th step of a fixed-step integrator, or, when
/// `sampled`, the uniform samples an adaptive integrator hands over
/// ([`StepView::sample`]). File rows are written through a buffer: a run that
/// stops early (an error, an interrupt) still leaves every row up to its
/// last complete one once the recorder is finished or dropped.
#[derive(Debug)]
pub struct SeriesRecorder {
    path: Option<PathBuf>,
    writer: Option<csv::Writer<BufWriter<File>>>,
    table: Option<SeriesTable>,
    every: u64,
    sampled: bool,
    grains: Vec<usize>,
    contacts: Vec<usize>,
    mass_mg: Vec<f64>,
    energy: bool,
    ledger: Option<EnergyProbe>,
    error: Option<String>,
    row: Vec<f64>,
    text: Vec<String>,
    rows: u64,
}

/// A time series kept in memory: the columns of [`SeriesRecorder`]'s CSV,
/// row by row (`SeriesSpec::path = None`; [`crate::RunOutcome::series`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeriesTable {
    /// Column names, as in the CSV header.
    pub columns: Vec<String>,
    /// The values, row-major: row r, column c at `r * columns.len() + c`.
    pub values: Vec<f64>,
}

impl SeriesTable {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.columns.len()).unwrap_or(0)
    }

    /// The column called `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.columns.iter().position(|x| x == name)?;
        Some(
            self.values
                .iter()
                .skip(c)
                .step_by(self.columns.len())
                .copied()
                .collect(),
        )
    }
}

impl SeriesRecorder {
    /// A recorder of `spec` for `chain`: to the CSV file `spec.path`, or in
    /// memory without one.
    pub fn create(spec: &SeriesSpec, chain: &Chain, energy: bool) -> Result<Self> {
        let n = chain.len();
        if spec.every == 0 {
            return Err(Error::InvalidSetting {
                name: "every".into(),
                value: "0".into(),
                allowed: "write a row every K ≥ 1 steps".into(),
            });
        }
        for &g in &spec.grains {
            if g == 0 || g > n {
                return Err(Error::InvalidSetting {
                    name: "grains-out".into(),
                    value: g.to_string(),
                    allowed: format!("grains are numbered 1…{n}"),
                });
            }
        }
        for &c in &spec.contacts {
            if c > n {
                return Err(Error::InvalidSetting {
                    name: "contacts-out".into(),
                    value: c.to_string(),
                    allowed: format!("contacts are numbered 0…{n} (0 the left end, {n} the right end)"),
                });
            }
        }
        let mut header = vec!["t_us".to_string()];
        for g in &spec.grains {
            for col in ["u_mm", "v_mm_per_us", "ke_j", "f_net_kn"] {
                header.push(format!("{col}_g{g}"));
            }
        }
        for c in &spec.contacts {
            for col in ["delta_mm", "rate_mm_per_us", "force_kn", "mode"] {
                header.push(format!("{col}_c{c}"));
            }
        }
        if energy {
            header.extend(
                [
                    "ke_total_j",
                    "pe_j",
                    "e_total_j",
                    "work_in_j",
                    "dissipated_omega_j",
                    "dissipated_dashpot_j",
                    "dissipated_drag_j",
                ]
                .map(String::from),
            );
        }
        let (writer, table) = match &spec.path {
            Some(path) => {
                let out_err = |e: &dyn std::fmt::Display| Error::Output {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                };
                let file = File::create(path).map_err(|e| out_err(&e))?;
                let mut writer = csv::Writer::from_writer(BufWriter::new(file));
                writer.write_record(&header).map_err(|e| out_err(&e))?;
                (Some(writer), None)
            }
            None => (
                None,
                Some(SeriesTable {
                    columns: header,
                    values: Vec::new(),
                }),
            ),
        };
        Ok(SeriesRecorder {
            path: spec.path.clone(),
            writer,
            table,
            every: spec.every,
            sampled: spec.sample_us.is_some(),
            grains: spec.grains.iter().map(|g| g - 1).collect(),
            contacts: spec.contacts.clone(),
            mass_mg: chain.mass_mg().to_vec(),
            energy,
            ledger: energy.then(|| EnergyProbe::new(chain)),
            error: None,
            row: Vec::new(),
            text: Vec::new(),
            rows: 0,
        })
    }

    /// Rows recorded so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the file, or hands over the table kept in memory; reports
    /// the first write error, if any.
    pub fn finish(mut self) -> Result<Option<SeriesTable>> {
        let path = self.path.clone().unwrap_or_default();
        if let Some(e) = self.error.take() {
            return Err(Error::Output { path, message: e });
        }
        if let Some(w) = &mut self.writer {
            w.flush().map_err(|e| Error::Output {
                path,
                message: e.to_string(),
            })?;
        }
        Ok(self.table.take())
    }
}

impl Observer for SeriesRecorder {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if let Some(l) = &mut self.ledger {
            l.observe(s);
        }
        let due = if self.sampled {
            s.sample
        } else {
            !s.substep && s.step.is_multiple_of(self.every)
        };
        if !due || self.error.is_some() {
            return Flow::Continue;
        }
        self.row.clear();
        self.row.push(s.t_us);
        for &i in &self.grains {
            let v = s.velocity_mm_per_us(i);
            self.row.push(s.displacement_mm(i));
            self.row.push(v);
            self.row.push(0.5 * self.mass_mg[i] * v * v);
            self.row.push(s.net_force_kn(i));
        }
        for &c in &self.contacts {
            self.row.push(s.overlap_mm(c));
            self.row.push(s.overlap_rate(c));
            self.row.push(s.contact_force_kn(c));
            self.row.push(f64::from(s.contact_mode(c).code()));
        }
        if self.energy {
            let ke = s.kinetic_energy_j(&self.mass_mg);
            let pe = s.potential_energy_j() + s.body_potential_j(&self.mass_mg);
            self.row.extend([ke, pe, ke + pe]);
            if let Some(l) = &self.ledger {
                let l = l.ledger;
                self.row.extend([
                    l.work_in_j,
                    l.dissipated_omega_j,
                    l.dissipated_dashpot_j,
                    l.dissipated_drag_j,
                ]);
            }
        }
        if let Some(t) = &mut self.table {
            t.values.extend_from_slice(&self.row);
        }
        if let Some(w) = &mut self.writer {
            // Rust's shortest round-trip text of each value (a mode code
            // prints as its integer).
            self.text.clear();
            self.text.extend(self.row.iter().map(f64::to_string));
            if let Err(e) = w.write_record(&self.text) {
                self.error = Some(e.to_string());
            }
        }
        self.rows += 1;
        // A recorder never has "everything it needs": it never ends a run.
        Flow::Continue
    }
}

/// The steady response of a chain driven by a sine wall motion: the RMS of
/// the dynamic force (less its value at t = 0) on the far end's contact and
/// on the driven wall's contact, over the last periods of the run (the last
/// five, at most the run's second half). Their ratio is the transmission
/// that a frequency sweep turns into a spectrum.
#[derive(Clone, Debug)]
pub struct TransmissionProbe {
    c_far: usize,
    c_drive: usize,
    start_us: f64,
    f0: [f64; 2],
    sums: [f64; 2],
    last: Option<(f64, [f64; 2])>,
    span_us: f64,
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
            sums: [0.0; 2],
            last: None,
            span_us: 0.0,
        })
    }

    /// The result, once the run covered part of the window.
    pub fn result(&self) -> Option<Transmission> {
        if !(self.span_us > 0.0) {
            return None;
        }
        let far = (self.sums[0] / self.span_us).sqrt();
        let drive = (self.sums[1] / self.span_us).sqrt();
        Some(Transmission {
            far_rms_kn: far,
            drive_rms_kn: drive,
            ratio: ratio(far, drive),
            window_us: self.span_us,
        })
    }
}

impl Observer for TransmissionProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let f = [s.contact_force_kn(self.c_far), s.contact_force_kn(self.c_drive)];
        if s.step == 0 && !s.substep {
            self.f0 = f;
        }
        let sq = [(f[0] - self.f0[0]).powi(2), (f[1] - self.f0[1]).powi(2)];
        if s.t_us >= self.start_us
            && let Some((t0, q0)) = self.last
        {
            let dt = s.t_us - t0.max(self.start_us);
            if dt > 0.0 {
                for k in 0..2 {
                    self.sums[k] += 0.5 * (q0[k] + sq[k]) * dt;
                }
                self.span_us += dt;
            }
        }
        self.last = Some((s.t_us, sq));
        Flow::Continue
    }
}

/// Time integrals of K powers over the states of a run: composite Simpson
/// over an adaptive step's three interior dense-output points where it
/// shows them (RK45: θ = 1/4, 1/2, 3/4), the trapezoid rule between step
/// ends otherwise (a fixed-step integrator's every step).
#[derive(Clone, Debug)]
pub(crate) struct Quadrature<const K: usize> {
    sum: [f64; K],
    start: Option<(f64, [f64; K])>,
    inner: Vec<(f64, [f64; K])>,
}

impl<const K: usize> Quadrature<K> {
    pub(crate) fn new() -> Self {
        Quadrature {
            sum: [0.0; K],
            start: None,
            inner: Vec::with_capacity(4),
        }
    }

    /// The integrals up to the last step end seen.
    pub(crate) fn sum(&self) -> [f64; K] {
        self.sum
    }

    /// Feeds one state; returns whether it ended a step (the sums then
    /// reach its time).
    pub(crate) fn push(&mut self, s: &StepView<'_>, p: [f64; K]) -> bool {
        if s.sample && s.substep {
            return false;
        }
        if s.substep {
            self.inner.push((s.t_us, p));
            return false;
        }
        if let Some((t0, p0)) = self.start {
            let h = s.t_us - t0;
            let uniform = self.inner.len() == 3
                && h > 0.0
                && self
                    .inner
                    .iter()
                    .enumerate()
                    .all(|(j, (t, _))| (t - (t0 + (j + 1) as f64 * 0.25 * h)).abs() <= 1e-9 * h);
            for k in 0..K {
                if uniform {
                    let q = &self.inner;
                    self.sum[k] += h / 12.0 * (p0[k] + 4.0 * q[0].1[k] + 2.0 * q[1].1[k] + 4.0 * q[2].1[k] + p[k]);
                } else {
                    let mut prev = (t0, p0[k]);
                    for &(t, v) in self.inner.iter().chain(std::iter::once(&(s.t_us, p))) {
                        self.sum[k] += 0.5 * (prev.1 + v[k]) * (t - prev.0);
                        prev = (t, v[k]);
                    }
                }
            }
        }
        self.inner.clear();
        self.start = Some((s.t_us, p));
        true
    }
}

/// The largest values over a whole run (not only the first peaks): the
/// dynamic force (less its value at t = 0) on contact 1 (grains 1–2),
/// contact N − 1 (grains N − 1 and N) and the far end's contact N, and the
/// last grain's kinetic energy, taken over every state the integrator shows
/// (RK45's dense output inside its steps included). What a protector must
/// survive: a chain can keep its first transmitted peak small and pass a
/// larger force later.
#[derive(Clone, Debug)]
pub struct MaxProbe {
    n: usize,
    mass_last_mg: f64,
    f0: [f64; 3],
    /// (value, time) of each maximum: F_in, F_out, F_wall (kN), KE_N (J).
    pub max: [(f64, f64); 4],
    seen: bool,
}

/// What [`MaxProbe`] measured, with the ratios to the input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Maxima {
    /// Largest dynamic force on contact 1, kN.
    pub f_in_max_kn: f64,
    /// Largest dynamic force on contact N − 1, kN.
    pub f_out_max_kn: f64,
    /// Largest dynamic force on the far end's contact N (0 at a free end), kN.
    pub f_wall_max_kn: f64,
    /// Its time, µs.
    pub f_wall_max_time_us: f64,
    /// Largest kinetic energy of grain N, J.
    pub t_out_max_j: f64,
    /// f_out_max / f_in_max.
    pub f_n_max: Option<f64>,
    /// t_out_max / T_in.
    pub t_n_max: Option<f64>,
}

impl MaxProbe {
    /// A probe for `chain` (at least two grains).
    pub fn new(chain: &Chain) -> Self {
        let n = chain.len();
        MaxProbe {
            n,
            mass_last_mg: chain.mass_mg()[n - 1],
            f0: [0.0; 3],
            max: [(0.0, 0.0); 4],
            seen: false,
        }
    }

    /// The maxima, with T_in (J) for the energy ratio.
    pub fn result(&self, t_in_j: f64) -> Maxima {
        let [fi, fo, fw, ke] = self.max;
        Maxima {
            f_in_max_kn: fi.0,
            f_out_max_kn: fo.0,
            f_wall_max_kn: fw.0,
            f_wall_max_time_us: fw.1,
            t_out_max_j: ke.0,
            f_n_max: ratio(fo.0, fi.0),
            t_n_max: ratio(ke.0, t_in_j),
        }
    }
}

impl Observer for MaxProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let n = self.n;
        let f = [s.contact_force_kn(1), s.contact_force_kn(n - 1), s.contact_force_kn(n)];
        if !self.seen {
            self.f0 = f;
            self.seen = true;
        }
        let v = s.velocity_mm_per_us(n - 1);
        let vals = [
            f[0] - self.f0[0],
            f[1] - self.f0[1],
            f[2] - self.f0[2],
            0.5 * self.mass_last_mg * v * v,
        ];
        for (m, x) in self.max.iter_mut().zip(vals) {
            if x > m.0 {
                *m = (x, s.t_us);
            }
        }
        Flow::Continue
    }
}
