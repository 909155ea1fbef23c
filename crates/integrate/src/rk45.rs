use hertzchain_contact::{ContactTable, Model};
use nalgebra::DVector;

use crate::{Error, Flow, Observer, Reads, Result, RunStats, StepView, StopReason, TimeScales};

/// Settings of the adaptive Dormand–Prince 5(4) reference integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rk45Settings {
    /// Relative tolerance; finite, 1e-14 ≤ rtol ≤ 1e-2. Default
    /// [`Rk45Settings::DEFAULT_RTOL`].
    pub rtol: f64,
    /// Absolute tolerance, relative to the scene's scales (the struck
    /// contact's binary δ_max for displacements, the fastest initial speed
    /// for velocities); finite and > 0. Default: equal to `rtol`.
    pub atol: f64,
    /// Uniform samples for observers, µs: every multiple of this inside a
    /// step is handed to the observer as a dense-output state with
    /// [`StepView::sample`] set (a time series of the reference
    /// trajectory). Finite and > 0; default none.
    pub sample_us: Option<f64>,
}

impl Rk45Settings {
    /// The default tolerance: the cheapest that met 1e-6 on T_N and F_N in
    /// the work–precision diagram (rtol 1e-8) with a decade of margin; over
    /// the paper's 2178-chain grid it keeps T_N within 6.3e-8 of rtol 1e-12.
    pub const DEFAULT_RTOL: f64 = 1e-9;

    /// rtol with atol = rtol.
    pub fn with_rtol(rtol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol: rtol,
            sample_us: None,
        }
    }

    /// rtol and atol.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol,
            sample_us: None,
        }
    }
}

impl Default for Rk45Settings {
    /// rtol = atol = [`Rk45Settings::DEFAULT_RTOL`], no samples.
    fn default() -> Self {
        Self::with_rtol(Self::DEFAULT_RTOL)
    }
}

// The branch of the loss law each contact is on (Doney & Sen, Eq. 5):
// Loading (dδ/dt ≥ 0, F = k δ^{3/2}, also open contacts), Unloading
// (F = (1 − ω) k δ^{3/2}) or Sliding (held at dδ/dt = 0 by its neighbours,
// the force between (1 − ω)F and F that keeps it there: the Filippov
// sliding mode). `Open` is never stored: the overlap says that.
use crate::view::ContactMode as Branch;

/// Counts of what the reference integrator did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rk45Counts {
    /// Accepted steps (event-truncated steps included).
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Contacts opening or closing (δ = 0).
    pub open_close_events: u64,
    /// Loading → unloading switches (maximum compression).
    pub unload_events: u64,
    /// Unloading → loading switches (reloading).
    pub reload_events: u64,
    /// Entries into the sliding mode.
    pub slide_events: u64,
    /// Exits from the sliding mode.
    pub slide_exit_events: u64,
    /// Branch changes made at a step's end because a contact's branch had
    /// become inconsistent there without a located crossing (two contacts
    /// switching at the same instant, or a sliding force pushed out of
    /// [(1 − ω)F, F] by a neighbour's switch).
    pub settled: u64,
    /// Steps redone at a quarter of their length because a branch was
    /// inconsistent at their end without a located crossing: a switch and
    /// its reversal both inside one step (a contact that unloads for a few
    /// ns and then slides), which the event probes did not resolve.
    pub retried: u64,
}

impl Rk45Counts {
    /// All located events.
    pub fn events(&self) -> u64 {
        self.open_close_events + self.unload_events + self.reload_events + self.slide_events + self.slide_exit_events
    }
}

// Dormand & Prince (1980) 5(4) tableau, as in Hairer, Nørsett & Wanner,
// Solving ODEs I, Table II.5.2, and their dopri5.f.
/// Relative margin below which a branch is not called inconsistent at a
/// step's end ([`Rk45::settle`]); at loose tolerances the margin is
/// 100 × max(rtol, atol), the accuracy to which switches are located.
const SETTLE_MARGIN: f64 = 1e-9;

/// Times a step is redone shorter for a branch found inconsistent at its
/// end ([`Rk45Counts::retried`]) before the branch is settled there instead.
const MAX_RETRIES: u32 = 8;

/// Observers see each step at this many equal parts (dense output).
const SUBSTEPS: usize = 4;

const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// b − b̂ (fifth minus fourth order weights).
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Dense output coefficients of dopri5.f.
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// Adaptive Dormand–Prince 5(4) with event location: the reference
/// integrator.
///
/// FSAL, PI step-size control on `rtol`/`atol` (Hairer's dopri5 constants),
/// and the method's fourth-order continuous extension. The force law is
/// non-smooth where a contact opens or closes (δ = 0) and where it switches
/// between loading and unloading (dδ/dt = 0); each such point is located on
/// the dense output by bisection, the step is redone to end exactly there,
/// the branch is switched and the integration restarts, so no step straddles
/// a non-smooth point. A contact that cannot unload under the reduced force
/// (its relative acceleration with (1 − ω)F would be ≥ 0) slides: its force
/// is solved from dδ/dt = 0 (a tridiagonal system over runs of sliding
/// contacts) until that force leaves [(1 − ω)F, F].
///
/// # References
///
/// J. R. Dormand and P. J. Prince, J. Comput. Appl. Math. 6, 19 (1980);
/// E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential
/// Equations I*, §II.4–II.6; A. F. Filippov, *Differential Equations with
/// Discontinuous Righthand Sides* (1988).
#[derive(Debug)]
pub struct Rk45<'c> {
    table: &'c ContactTable,
    settings: Rk45Settings,
    n: usize,
    inv_mass_p: Vec<f64>,
    /// Uniform body acceleration (gravity), mm/µs²; 0 without one.
    g: f64,
    /// Drag coefficient η, kN·µs/mm; 0 without one.
    drag: f64,
    branch: Vec<Branch>,
    /// The active window: grains 0..live (0-based) may move in the step
    /// being taken; every grain past it is at rest at +0 with +0 slopes in
    /// every buffer, and every contact from `live` on carries no force.
    /// Ahead of a pulse the state is exactly zero, so the step's loops run
    /// over the window alone and give bit for bit what the whole chain's
    /// would (their skipped terms are exact zeros). The window grows when
    /// its edge contact (`live`) takes a force and never shrinks; it is
    /// the whole chain with a drive, gravity, a drag, dashpots or the
    /// smooth loss switch.
    live: std::cell::Cell<usize>,
    active: Vec<bool>,
    /// Contacts whose loss branch matters (k > 0 and ω > 0).
    lossy: Vec<bool>,
    /// Whether any contact is lossy (without one no contact ever slides).
    any_lossy: bool,
    /// How many contacts are on the sliding branch ([`Self::set_branch`]).
    n_sliding: usize,
    /// Sign the overlap has after the last open/close event of each contact
    /// (+1 closed, −1 open): a step that starts on the event does not find
    /// it again in the rounding of δ ≈ 0.
    side: Vec<f64>,
    scale: DVector<f64>,
    /// Overlaps below this are treated as no contact for event purposes, mm.
    d_tiny: f64,
    t: f64,
    h: f64,
    h_max: f64,
    y: DVector<f64>,
    k: [DVector<f64>; 7],
    y_new: DVector<f64>,
    y_stage: DVector<f64>,
    err: DVector<f64>,
    rcont: [DVector<f64>; 5],
    y_dense: DVector<f64>,
    // Padded views for observers and force scratch.
    u_p: Vec<f64>,
    v_p: Vec<f64>,
    a_p: Vec<f64>,
    f: Vec<f64>,
    f_scratch: Vec<f64>,
    /// The last trial's forces at its end state (its seventh stage).
    f_end: Vec<f64>,
    /// The event functions at a probe's start, per contact (locate's buffer).
    events_scratch: Vec<[f64; 3]>,
    /// The event functions at a probe's end (the event search's buffer).
    events_now: Vec<[f64; 3]>,
    /// The overlaps at a probe's start and end (the elastic event search's
    /// buffers).
    overlap_scratch: [Vec<f64>; 2],
    tri: std::cell::RefCell<(Vec<f64>, Vec<f64>)>,
    facold: f64,
    counts: Rk45Counts,
    e0_j: f64,
    mass_mg: Vec<f64>,
    scales: TimeScales,
    /// Scratch: the dense-output points handed to observers in a step
    /// (θ, whether a uniform sample).
    thetas: Vec<(f64, bool)>,
    /// Index of the next uniform sample (time `next_sample × sample_us`).
    next_sample: u64,
    /// Width of the smooth loss switch in relative velocity, mm/µs
    /// ([`Rk45::with_regularized_loss`]); `None`: the exact switch.
    regularized: Option<f64>,
    /// Moving walls and external forces, if any.
    driver: Option<crate::drive::Driver>,
    /// The walls at the time the state being evaluated belongs to
    /// ([`Self::clock`]); at rest at 0 without a drive.
    walls: [hertzchain_core::WallState; 2],
    /// With a drive: the prescribed acceleration of each padded body at
    /// that time (a forced grain's external force / m, a moving wall's
    /// acceleration); empty without one.
    drive_acc: Vec<f64>,
    /// With a drive: the external forces on the grains then, kN (padded).
    ext_kn: Vec<f64>,
    /// The step of the last trial and of the dense output, µs.
    h_trial: f64,
    h_dense: f64,
    /// Where the drive is not smooth: steps end there (sorted, µs), and
    /// the next one ahead.
    breaks: Vec<f64>,
    next_break: usize,
    /// The drive's power at the last state shown to observers, J/µs, and
    /// the positive work it did so far (the energy guard's allowance), J.
    drive_power: f64,
    work_bound: f64,
}

/// The part of a substep's state that the observers read
/// ([`Rk45::substep_plan`]).
struct SubstepPlan {
    /// Contacts whose overlap, rate, force and mode are read.
    contacts: Vec<usize>,
    /// Grains on either side of them (displacement and velocity).
    grains: Vec<usize>,
    /// Grains whose two contacts are both read (acceleration).
    accel: Vec<usize>,
}

/// Runs `body` over the active window's ranges `lo..hi` of the state
/// vector: once over the whole of it when the window is the chain, else over
/// its displacements and its velocities. (A macro, not a closure, so that
/// each range's body is compiled for it: the whole-chain case keeps the
/// constant bounds of a loop over the full state.)
macro_rules! over_window {
    ($rk:expr, |$lo:ident, $hi:ident| $body:expr) => {{
        let (n, w) = ($rk.n, $rk.live.get());
        if w == n {
            let ($lo, $hi) = (0, 2 * n);
            $body;
        } else {
            let ($lo, $hi) = (0, w);
            $body;
            let ($lo, $hi) = (n, n + w);
            $body;
        }
    }};
}

/// `out[i] = y[i] + Σ_j w[j] k[j][i]`, the terms added in the order given:
/// a stage's state from the slopes before it (weights h a_sj).
#[inline(always)]
fn stage_sum<const S: usize>(out: &mut [f64], y: &[f64], k: [&[f64]; S], w: [f64; S]) {
    let n = out.len();
    let (y, k) = (&y[..n], k.map(|kj| &kj[..n]));
    for i in 0..n {
        let mut acc = y[i];
        for j in 0..S {
            acc += w[j] * k[j][i];
        }
        out[i] = acc;
    }
}

/// Component `i` of the dense output at θ = `th` from its coefficients `r`
/// (dopri5's form; the one formula every dense state uses).
#[inline(always)]
fn dense_at(r: &[&[f64]; 5], th: f64, i: usize) -> f64 {
    let th1 = 1.0 - th;
    r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])))
}

/// The values at a step's event probes (θ ≥ 1/4) of a difference of two
/// bodies' dense outputs less `offset` ([`Rk45::probes_see_nothing`]): its
/// value at the step's start and bounds (lo, hi) on the probes' values.
/// `a`, `b`: the two bodies' dense coefficients.
#[inline(always)]
fn probe_range(a: [f64; 5], b: [f64; 5], offset: f64) -> (f64, f64, f64) {
    let d: [f64; 5] = std::array::from_fn(|k| a[k] - b[k]);
    let (v0, v1) = (d[0] - offset, d[0] + d[1] - offset);
    let mut size = offset.abs();
    for k in 0..5 {
        size += a[k].abs() + b[k].abs();
    }
    let m = 0.25 * (d[2].abs() + d[3].abs() + 0.25 * d[4].abs()) + 1e-12 * size;
    let quarter = 0.75 * v0 + 0.25 * v1;
    (v0, quarter.min(v1) - m, quarter.max(v1) + m)
}

/// Whether no event probe sees contact events: its overlap (from the
/// displacements' coefficients `ua`, `ub`) never touches or keeps its sign,
/// and with `switch` (the sign of its branch's switch function: +1 loading,
/// −1 unloading) the switch function (from the velocities' `va`, `vb`)
/// does not go from > 0 to ≤ 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn contact_quiet(
    ua: [f64; 5],
    ub: [f64; 5],
    va: [f64; 5],
    vb: [f64; 5],
    gap: f64,
    side: f64,
    switch: Option<f64>,
    d_tiny: f64,
) -> bool {
    let (untouched, one_sign) = overlap_quiet(ua, ub, gap, side, d_tiny);
    let no_switch = switch.is_none_or(|s| {
        let (r0, lo, hi) = probe_range(va, vb, 0.0);
        let (g0, lo, hi) = (s * r0, (s * lo).min(s * hi), (s * lo).max(s * hi));
        (lo > 0.0) | ((hi < 0.0) & (g0 <= 0.0))
    });
    untouched | (one_sign & no_switch)
}

/// A contact's overlap at the event probes: whether no probe sees it
/// touch (all below `d_tiny`), and whether none sees its sign change
/// against the value the search starts from (`side`: the sign after the
/// contact's last event, which replaces a start within `d_tiny` of 0).
#[inline(always)]
fn overlap_quiet(a: [f64; 5], b: [f64; 5], gap: f64, side: f64, d_tiny: f64) -> (bool, bool) {
    let (d0, lo, hi) = probe_range(a, b, gap);
    let a0 = if side != 0.0 && d0.abs() < d_tiny {
        side * d_tiny * 1e-3
    } else {
        d0
    };
    let untouched = (a0 <= d_tiny) & (hi < d_tiny);
    let one_sign = ((lo > 0.0) & (a0 >= 0.0)) | ((hi < 0.0) & (a0 <= 0.0));
    (untouched, one_sign)
}

/// Where the event search evaluates the event functions in an accepted
/// step, as fractions of it.
const EVENT_PROBES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// The nodes c_i of the tableau (the times of the stages in a step).
const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];

impl<'c> Rk45<'c> {
    /// Prepares a run; validates the tolerances.
    pub fn new(model: &'c Model, settings: Rk45Settings) -> Result<Self> {
        let (chain, table) = (model.chain(), model.table());
        if !(settings.rtol.is_finite() && (1e-14..=1e-2).contains(&settings.rtol)) {
            return Err(Error::InvalidTolerance {
                name: "rtol",
                value: settings.rtol,
                allowed: "1e-14 ≤ rtol ≤ 1e-2",
            });
        }
        if !(settings.atol.is_finite() && settings.atol > 0.0) {
            return Err(Error::InvalidTolerance {
                name: "atol",
                value: settings.atol,
                allowed: "atol > 0 (relative to the scene's displacement and velocity scales)",
            });
        }
        if let Some(dt) = settings.sample_us
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(Error::InvalidTolerance {
                name: "sample interval (µs)",
                value: dt,
                allowed: "a finite interval > 0 µs",
            });
        }
        let scales = TimeScales::new(model)?;
        let n = chain.len();
        let mut inv_mass_p = vec![0.0; n + 2];
        inv_mass_p[1..=n].copy_from_slice(chain.inv_mass());
        // Scales of the error norm: the fastest initial speed and the
        // largest binary overlap at it; a precompression adds its static
        // overlaps and the speed its stored energy would give the chain's
        // mass (the only scales of a loaded chain left at rest).
        let stored = model.initial_potential_j();
        let v_load = (2.0 * stored / chain.mass_mg().iter().sum::<f64>()).sqrt();
        // A drive's: the speed its energy scale would give the chain.
        let v_drive = (2.0 * model.drive_energy_scale_j() / chain.mass_mg().iter().sum::<f64>()).sqrt();
        let v0 = chain
            .velocity0()
            .iter()
            .fold(v_load.max(v_drive), |a, v| a.max(v.abs()));
        let d_scale = (0..table.len())
            .filter_map(|c| table.binary(c, v0))
            .map(|b| b.delta_max_mm())
            .fold(0.0f64, f64::max)
            .max(model.static_overlap_mm().iter().copied().fold(0.0, f64::max))
            .max(f64::MIN_POSITIVE);
        let mut scale = DVector::from_element(2 * n, v0);
        scale.rows_mut(0, n).fill(d_scale);
        let mut y = DVector::zeros(2 * n);
        y.rows_mut(n, n).copy_from_slice(chain.velocity0());
        let zeros = || DVector::zeros(2 * n);
        let h_max = if scales.contact_time_min_us.is_finite() {
            scales.contact_time_min_us
        } else {
            1e3
        };
        let mut s = Rk45 {
            table,
            settings,
            n,
            inv_mass_p,
            g: chain.body_acceleration(),
            drag: chain.dissipation().map_or(0.0, |d| d.drag),
            branch: vec![Branch::Loading; n + 1],
            live: std::cell::Cell::new(n),
            active: table.k().iter().map(|&k| k > 0.0).collect(),
            side: vec![0.0; n + 1],
            lossy: table
                .keep()
                .iter()
                .zip(table.k())
                .map(|(&keep, &k)| k > 0.0 && keep < 1.0)
                .collect(),
            any_lossy: table
                .keep()
                .iter()
                .zip(table.k())
                .any(|(&keep, &k)| k > 0.0 && keep < 1.0),
            n_sliding: 0,
            scale,
            d_tiny: 1e-10 * d_scale,
            t: 0.0,
            h: h_max * 1e-3,
            h_max,
            y,
            k: std::array::from_fn(|_| zeros()),
            y_new: zeros(),
            y_stage: zeros(),
            err: zeros(),
            rcont: std::array::from_fn(|_| zeros()),
            y_dense: zeros(),
            u_p: vec![0.0; n + 2],
            v_p: vec![0.0; n + 2],
            a_p: vec![0.0; n + 2],
            f: vec![0.0; n + 1],
            f_scratch: vec![0.0; n + 1],
            f_end: vec![0.0; n + 1],
            events_scratch: vec![[f64::NAN; 3]; n + 1],
            overlap_scratch: [vec![0.0; n + 1], vec![0.0; n + 1]],
            events_now: vec![[f64::NAN; 3]; n + 1],
            tri: std::cell::RefCell::new((vec![0.0; n + 1], vec![0.0; n + 1])),
            facold: 1e-4,
            counts: Rk45Counts::default(),
            e0_j: model.initial_guarded_energy_j(),
            mass_mg: chain.mass_mg().to_vec(),
            scales,
            regularized: None,
            thetas: Vec::with_capacity(SUBSTEPS + 8),
            next_sample: 1,
            driver: crate::drive::Driver::new(model),
            walls: Default::default(),
            drive_acc: Vec::new(),
            ext_kn: Vec::new(),
            h_trial: 0.0,
            h_dense: 0.0,
            breaks: Vec::new(),
            next_break: 0,
            drive_power: 0.0,
            work_bound: 0.0,
        };
        if let Some(d) = &s.driver {
            s.drive_acc = vec![0.0; n + 2];
            s.ext_kn = vec![0.0; n + 2];
            s.breaks = d.breakpoints();
            s.clock(0.0, false);
        }
        // Initial branches: the branch of a contact follows the sign of
        // dδ/dt only while it is closed; an open contact (δ ≤ 0, every
        // contact of a chain that starts touching) is on loading, the branch
        // it takes when it closes.
        for c in 0..=n {
            if s.overlap_of(&s.y, c) > 0.0 && s.rate_of(&s.y, c) < 0.0 {
                s.branch[c] = Branch::Unloading;
            }
        }
        let windowed = s.driver.is_none() && s.g == 0.0 && s.drag == 0.0 && table.dashpot().is_none();
        if windowed {
            // The window: past the last grain that moves or feels a force
            // at the start (+0 exactly: a -0 counts as moving). Every other
            // buffer starts at +0.
            let mut f = vec![0.0; n + 1];
            s.forces(&s.y, &s.branch, &mut f);
            let y = s.y.as_slice();
            let moving = |i: usize| y[i].to_bits() != 0 || y[n + i].to_bits() != 0 || f[i].to_bits() != 0;
            let live = (0..n).rev().find(|&i| moving(i)).map_or(0, |i| i + 1);
            let live = if f[live..].iter().all(|x| x.to_bits() == 0) {
                live
            } else {
                n
            };
            s.live.set(live);
        }
        Ok(s)
    }

    /// Steps the whole chain every step instead of its active window (the
    /// same results bit for bit, slower ahead of a pulse): for tests.
    #[doc(hidden)]
    pub fn full_width(self) -> Self {
        self.live.set(self.n);
        self
    }

    /// The grains the active window holds now (from grain 1): the others
    /// are at rest, untouched, and not stepped.
    pub fn window_grains(&self) -> usize {
        self.live.get()
    }

    /// Replaces the loss law's switch by a smooth one of width `width` × the
    /// fastest initial speed in the relative velocity r = dδ/dt:
    /// F = k δ^{3/2} (1 − ω s(r)), s(r) = (1 − tanh(r / width)) / 2.
    ///
    /// An independent oracle for the sliding mode: the regularised
    /// equations are smooth away from δ = 0, so no branch is ever chosen or
    /// settled, and as the width → 0 their solution tends to the Filippov
    /// (equivalent-force) solution that [`Rk45`] integrates with events.
    /// Stiff for small widths (steps shrink like the width); for
    /// verification only.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTolerance`] unless 0 < `width` ≤ 1.
    pub fn with_regularized_loss(mut self, width: f64) -> Result<Self> {
        if !(width.is_finite() && width > 0.0 && width <= 1.0) {
            return Err(Error::InvalidTolerance {
                name: "regularization width",
                value: width,
                allowed: "0 < width ≤ 1 (relative to the fastest initial speed)",
            });
        }
        self.regularized = Some(width * self.scale[self.n]);
        self.live.set(self.n);
        self.lossy.fill(false);
        self.any_lossy = false;
        self.branch.fill(Branch::Loading);
        self.n_sliding = 0;
        Ok(self)
    }

    /// What the integrator did so far.
    pub fn counts(&self) -> Rk45Counts {
        self.counts
    }

    /// The scene's time scales.
    pub fn scales(&self) -> &TimeScales {
        &self.scales
    }

    /// Sets the drive to time `t` (`left`: its left limit, for a state at
    /// the end of a step): the walls and the prescribed accelerations that
    /// the force and acceleration evaluations of a state at `t` use. A
    /// no-op without a drive.
    #[inline]
    fn clock(&mut self, t: f64, left: bool) {
        if self.driver.is_some() {
            self.set_drive_time(t, left);
        }
    }

    /// [`Self::clock`]'s work, kept out of line: inlined into the step's
    /// loops it slowed undriven chains by up to 1.8× (N = 1000).
    #[cold]
    #[inline(never)]
    fn set_drive_time(&mut self, t: f64, left: bool) {
        if let Some(d) = &self.driver {
            self.walls = d.walls(t, left);
            d.force_accel(t, left, &mut self.drive_acc);
            self.drive_acc[0] = self.walls[0].a_mm_per_us2;
            self.drive_acc[self.n + 1] = self.walls[1].a_mm_per_us2;
        }
    }

    /// The prescribed acceleration of padded body `p` at the clock's time
    /// (0 without a drive).
    #[inline]
    fn driven_accel(&self, p: usize) -> f64 {
        if self.drive_acc.is_empty() {
            0.0
        } else {
            self.drive_acc[p]
        }
    }

    #[inline]
    fn u_of(&self, y: &DVector<f64>, p: usize) -> f64 {
        if p == 0 {
            self.walls[0].u_mm
        } else if p == self.n + 1 {
            self.walls[1].u_mm
        } else {
            y.as_slice()[p - 1]
        }
    }
    #[inline]
    fn v_of(&self, y: &DVector<f64>, p: usize) -> f64 {
        if p == 0 {
            self.walls[0].v_mm_per_us
        } else if p == self.n + 1 {
            self.walls[1].v_mm_per_us
        } else {
            y.as_slice()[self.n + p - 1]
        }
    }
    #[inline]
    fn overlap_of(&self, y: &DVector<f64>, c: usize) -> f64 {
        self.u_of(y, c) - self.u_of(y, c + 1) - self.table.gap_mm()[c]
    }
    /// The overlaps of the window's contacts (0..=live) at `y` into `out`
    /// (N + 1 long; the rest is not written).
    #[inline]
    fn overlaps(&self, y: &DVector<f64>, out: &mut [f64]) {
        self.overlaps_in(y, out, 0, self.live.get());
    }

    /// The overlaps of contacts `lo..=hi` at `y` into `out`: the operations
    /// of [`Self::overlap_of`] through plain slices.
    #[inline]
    fn overlaps_in(&self, y: &DVector<f64>, out: &mut [f64], lo: usize, hi: usize) {
        let n = self.n;
        let (u, gap, out) = (&y.as_slice()[..n], &self.table.gap_mm()[..=n], &mut out[..=n]);
        // (A chain has at least one grain.)
        if lo == 0 && hi == n {
            // (The whole chain: one loop with constant bounds.)
            out[0] = self.walls[0].u_mm - u[0] - gap[0];
            for c in 1..n {
                out[c] = u[c - 1] - u[c] - gap[c];
            }
            out[n] = u[n - 1] - self.walls[1].u_mm - gap[n];
            return;
        }
        if lo == 0 {
            out[0] = self.walls[0].u_mm - u[0] - gap[0];
        }
        let (a, b) = (lo.max(1), (hi + 1).min(n));
        if a < b {
            let (ul, ur, gap, out) = (&u[a - 1..b - 1], &u[a..b], &gap[a..b], &mut out[a..b]);
            for i in 0..out.len() {
                out[i] = ul[i] - ur[i] - gap[i];
            }
        }
        if hi == n {
            out[n] = u[n - 1] - self.walls[1].u_mm - gap[n];
        }
    }

    #[inline]
    fn rate_of(&self, y: &DVector<f64>, c: usize) -> f64 {
        self.v_of(y, c) - self.v_of(y, c + 1)
    }

    /// The force law's forces of contacts `lo..=hi` on `branch` from
    /// their overlaps in `f`.
    #[inline(always)]
    fn law_forces(&self, branch: &[Branch], f: &mut [f64], lo: usize, hi: usize) {
        let table = self.table;
        let law = table.law();
        let (keep, k) = (&table.keep()[lo..=hi], &table.k()[lo..=hi]);
        let (branch, f) = (&branch[lo..=hi], &mut f[lo..=hi]);
        if law.is_hertz() {
            // The law's `force` without its branch, so that the pass
            // vectorises: at δ ≤ 0 (or NaN) k · 0 · √0 = +0, the value it
            // returns there.
            for (f, k) in f.iter_mut().zip(k) {
                let dp = f.max(0.0);
                *f = k * dp * dp.sqrt();
            }
        } else {
            for (f, k) in f.iter_mut().zip(k) {
                *f = law.force(*k, *f);
            }
        }
        if table.lossy() {
            for c in 0..f.len() {
                if branch[c] == Branch::Unloading {
                    f[c] *= keep[c];
                }
            }
        }
    }

    /// Contact forces for `branch` at state `y` into `f`.
    fn forces(&self, y: &DVector<f64>, branch: &[Branch], f: &mut [f64]) {
        let n = self.n;
        if let Some(width) = self.regularized {
            for c in 0..=n {
                let fl = self.table.loading_force(c, self.overlap_of(y, c));
                let s = 0.5 * (1.0 - (self.rate_of(y, c) / width).tanh());
                f[c] = fl * (1.0 - (1.0 - self.table.keep()[c]) * s);
            }
            return;
        }
        // (Through plain slices, the walls outside the loop: the same
        // operations as `overlap_of` and `loading_force`, in the same order.)
        // (`branch` is the integrator's own: its sliding count holds.)
        debug_assert!(std::ptr::eq(branch, self.branch.as_slice()));
        let any_sliding = self.any_sliding();
        {
            let mut w = self.live.get();
            self.overlaps(y, f);
            self.law_forces(branch, f, 0, w);
            // The window's edge contact took a force: the grain past it
            // moves from now on.
            while w < n && f[w] != 0.0 {
                w += 1;
                self.overlaps_in(y, f, w, w);
                self.law_forces(branch, f, w, w);
            }
            self.live.set(w);
        }
        // The dashpot of each closed contact, the total clipped at 0 (a
        // kink in the force that the step-size control resolves; not an
        // event).
        if let Some(dp) = self.table.dashpot() {
            for c in 0..=n {
                let d = self.overlap_of(y, c);
                // (Only contacts that exist: a free end's slot has k = 0.)
                // A contact whose close was just located counts as closed
                // within d_tiny of δ = 0, so the viscous dashpot's jump
                // falls on the event and not inside the next step (which
                // the step control could not pass at tight tolerances).
                let closed = d > 0.0 || (self.side[c] > 0.0 && d > -self.d_tiny);
                if closed && self.table.k()[c] > 0.0 {
                    f[c] = dp.total(f[c], d.max(0.0), self.rate_of(y, c));
                }
            }
        }
        if !any_sliding {
            return;
        }
        // Sliding contacts: im_c F_{c−1} − (im_c + im_{c+1}) F_c + im_{c+1} F_{c+1} = 0
        // (padded bodies c and c + 1 keep equal accelerations), solved by the
        // Thomas algorithm over each run of consecutive sliding contacts.
        let mut tri = self.tri.borrow_mut();
        let (cp, dp) = &mut *tri;
        crate::held::solve_held_runs(
            f,
            n,
            |c| branch[c] == Branch::Sliding,
            &self.inv_mass_p,
            |c| {
                let im = &self.inv_mass_p;
                let drag = self.drag * (self.v_of(y, c) * im[c] - self.v_of(y, c + 1) * im[c + 1]);
                drag - crate::held::body_relative_accel(c, n, self.g)
                    - (self.driven_accel(c) - self.driven_accel(c + 1))
            },
            cp,
            dp,
        );
    }

    /// dy/dt at `y` for `branch`; also leaves the contact forces in `f`.
    fn rhs(&mut self, y_is_stage: bool, out: usize) {
        let n = self.n;
        if !y_is_stage {
            self.clock(self.t, false);
        }
        let mut f = std::mem::take(&mut self.f);
        {
            let y = if y_is_stage { &self.y_stage } else { &self.y };
            self.forces(y, &self.branch, &mut f);
        }
        let y = if y_is_stage { &self.y_stage } else { &self.y };
        {
            // (The window's grains: the slopes past it stay +0.)
            let w = self.live.get();
            let y = &y.as_slice()[..2 * n];
            let k = &mut self.k[out].as_mut_slice()[..2 * n];
            let (drag, g) = (self.drag, self.g);
            let (ku, kv) = k.split_at_mut(n);
            let (v, im, fl, fr) = (&y[n..n + w], &self.inv_mass_p[1..=w], &f[..w], &f[1..=w]);
            let (ku, kv) = (&mut ku[..w], &mut kv[..w]);
            // (One loop: a copy of a short chain's velocities as a call to
            // memcpy cost more than the copy.)
            for i in 0..w {
                ku[i] = v[i];
                kv[i] = (fl[i] - fr[i] - drag * v[i]) * im[i] + g;
            }
            if !self.drive_acc.is_empty() {
                for i in 0..n {
                    k[n + i] += self.drive_acc[i + 1];
                }
            }
        }
        self.f = f;
        self.counts.rhs_evaluations += 1;
    }

    fn fill_view(&mut self) {
        let n = self.n;
        let (y, a) = (&self.y.as_slice()[..2 * n], &self.k[0].as_slice()[n..2 * n]);
        self.u_p[1..=n].copy_from_slice(&y[..n]);
        self.v_p[1..=n].copy_from_slice(&y[n..]);
        self.a_p[1..=n].copy_from_slice(a);
        self.pad_walls();
    }

    /// What the substeps fill for observers that read `reads`: `None`, the
    /// whole state (also with a drive, a dashpot or the smooth loss switch,
    /// whose forces this path does not form).
    fn substep_plan(&self, reads: Reads) -> Option<SubstepPlan> {
        let n = self.n;
        let Reads::Contacts(mut contacts) = reads else {
            return None;
        };
        if self.driver.is_some() || self.regularized.is_some() || self.table.dashpot().is_some() {
            return None;
        }
        contacts.retain(|&c| c <= n);
        contacts.sort_unstable();
        contacts.dedup();
        let mut grains: Vec<usize> = contacts
            .iter()
            .flat_map(|&c| [c.checked_sub(1), (c < n).then_some(c)])
            .flatten()
            .collect();
        grains.sort_unstable();
        grains.dedup();
        let accel = grains
            .iter()
            .copied()
            .filter(|&i| contacts.binary_search(&i).is_ok() && contacts.binary_search(&(i + 1)).is_ok())
            .collect();
        Some(SubstepPlan {
            contacts,
            grains,
            accel,
        })
    }

    /// A substep's state for `plan` alone: the dense output of the planned
    /// grains, the listed contacts' forces and the planned accelerations,
    /// each by the same operations as the whole state's
    /// (`dense_prefix`, `forces` without a sliding contact, `fill_padded`).
    fn fill_sparse(&mut self, th: f64, plan: &SubstepPlan) {
        let n = self.n;
        // (Past the window's edge contact and the grain after it every
        // value is +0 and already in place; the lists are sorted.)
        let w = self.live.get();
        let r = self.rcont.each_ref().map(|x| x.as_slice());
        let yd = self.y_dense.as_mut_slice();
        for &i in plan.grains.iter().take_while(|&&i| i <= w) {
            for j in [i, n + i] {
                yd[j] = dense_at(&r, th, j);
            }
            self.u_p[i + 1] = yd[i];
            self.v_p[i + 1] = yd[n + i];
        }
        let table = self.table;
        let law = table.law();
        for &c in plan.contacts.iter().take_while(|&&c| c <= w) {
            // (u_p holds the walls at both ends: the overlap of `forces`.)
            let fl = law.force(table.k()[c], self.u_p[c] - self.u_p[c + 1] - table.gap_mm()[c]);
            self.f[c] = match self.branch[c] {
                Branch::Unloading => table.keep()[c] * fl,
                Branch::Loading | Branch::Sliding | Branch::Open => fl,
            };
        }
        for &i in plan.accel.iter().take_while(|&&i| i <= w) {
            self.a_p[i + 1] =
                (self.f[i] - self.f[i + 1] - self.drag * yd[n + i]) * self.inv_mass_p[i + 1] + self.g + 0.0;
        }
    }

    /// The observers' padded grain arrays from the dense state and the
    /// forces in `f` (the accelerations as `rhs` forms them, plus the
    /// drive's: + 0 without one, as `driven_accel` gives).
    fn fill_padded(&mut self) {
        let n = self.n;
        let y = &self.y_dense.as_slice()[..2 * n];
        let (f, im) = (&self.f[..=n], &self.inv_mass_p[..n + 2]);
        let (drag, g) = (self.drag, self.g);
        let (u_p, v_p, a_p) = (&mut self.u_p[..n + 2], &mut self.v_p[..n + 2], &mut self.a_p[..n + 2]);
        u_p[1..=n].copy_from_slice(&y[..n]);
        v_p[1..=n].copy_from_slice(&y[n..]);
        if self.drive_acc.is_empty() {
            for i in 0..n {
                a_p[i + 1] = (f[i] - f[i + 1] - drag * y[n + i]) * im[i + 1] + g + 0.0;
            }
        } else {
            let d = &self.drive_acc[..n + 2];
            for i in 0..n {
                a_p[i + 1] = (f[i] - f[i + 1] - drag * y[n + i]) * im[i + 1] + g + d[i + 1];
            }
        }
    }

    /// The walls (and, with a drive, the external forces and the drive's
    /// power) in the observers' padded arrays, at the clock's time.
    fn pad_walls(&mut self) {
        let n = self.n;
        for (p, w) in [(0, self.walls[0]), (n + 1, self.walls[1])] {
            self.u_p[p] = w.u_mm;
            self.v_p[p] = w.v_mm_per_us;
            self.a_p[p] = w.a_mm_per_us2;
        }
        if let Some(d) = &self.driver {
            for p in 1..=n {
                self.ext_kn[p] = self.drive_acc[p] * self.mass_mg[p - 1];
            }
            self.drive_power = d.power(&self.f, &self.v_p, &self.ext_kn);
        }
    }

    fn view(&self) -> StepView<'_> {
        let mut view = StepView::new(
            self.t,
            self.counts.accepted,
            &self.u_p,
            &self.v_p,
            &self.a_p,
            &self.f,
            self.table,
        );
        view.modes = &self.branch;
        view.g = self.g;
        view.ext = &self.ext_kn;
        view.drive_power = self.drive_power;
        view
    }

    /// One trial step of size h from (t, y) with k[0] = f(y); fills y_new, k[1..7], err.
    fn trial(&mut self, h: f64) -> f64 {
        let dim = 2 * self.n;
        self.h_trial = h;
        for s in 1..7 {
            // Over the window (a stage's rhs may widen it): past it the
            // stage state is the state, +0.
            let a = A[s].map(|a| h * a);
            over_window!(self, |lo, hi| self.stage_span(s, &a, lo, hi));
            // (The stages at the step's end see the drive's left limit: a
            // step never straddles a breakpoint, and one ending on it
            // belongs to the interval before.)
            if self.driver.is_some() {
                self.clock(self.t + C[s] * h, C[s] == 1.0);
            }
            self.rhs(true, s);
            if s == 6 {
                // (Swapped, not copied: every stage rewrites y_stage, and
                // the contact forces' scratch is rewritten before it is
                // read. f_end: the forces at the step's end on the step's
                // branches, for the observers if the step is accepted.)
                std::mem::swap(&mut self.y_new, &mut self.y_stage);
                std::mem::swap(&mut self.f_end, &mut self.f);
            }
        }
        // Error estimate, over the window: past it every term is +0, and
        // leaving a +0 out of the sum leaves it bit for bit.
        let mut sum = 0.0;
        over_window!(self, |lo, hi| sum = self.error_span(h, lo, hi, sum));
        (sum / dim as f64).sqrt()
    }

    /// Stage `s`'s state (weights `a` = h A[s]) in components `lo..hi`.
    #[inline(always)]
    fn stage_span(&mut self, s: usize, a: &[f64; 6], lo: usize, hi: usize) {
        // Through plain slices of one length (no per-element bounds checks
        // of the vectors), the same operations in the same order. The
        // non-zero entries of row s of A, in order (A[6][1] = 0).
        let y = &self.y.as_slice()[lo..hi];
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let ys = &mut self.y_stage.as_mut_slice()[lo..hi];
        match s {
            1 => stage_sum(ys, y, [k[0]], [a[0]]),
            2 => stage_sum(ys, y, [k[0], k[1]], [a[0], a[1]]),
            3 => stage_sum(ys, y, [k[0], k[1], k[2]], [a[0], a[1], a[2]]),
            4 => stage_sum(ys, y, [k[0], k[1], k[2], k[3]], [a[0], a[1], a[2], a[3]]),
            5 => stage_sum(ys, y, [k[0], k[1], k[2], k[3], k[4]], [a[0], a[1], a[2], a[3], a[4]]),
            _ => stage_sum(ys, y, [k[0], k[2], k[3], k[4], k[5]], [a[0], a[2], a[3], a[4], a[5]]),
        }
    }

    /// The error estimate of components `lo..hi` into `err`; returns `sum`
    /// plus their squared scaled errors, added in order.
    #[inline(always)]
    fn error_span(&mut self, h: f64, lo: usize, hi: usize, mut sum: f64) -> f64 {
        let (atol, rtol) = (self.settings.atol, self.settings.rtol);
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let (y, y_new) = (&self.y.as_slice()[lo..hi], &self.y_new.as_slice()[lo..hi]);
        let scale = &self.scale.as_slice()[lo..hi];
        let err = &mut self.err.as_mut_slice()[lo..hi];
        // (The non-zero entries of E in order: E[1] = 0.)
        let [k0, _, k2, k3, k4, k5, k6] = k;
        for i in 0..y.len() {
            let mut e = 0.0;
            e += E[0] * k0[i];
            e += E[2] * k2[i];
            e += E[3] * k3[i];
            e += E[4] * k4[i];
            e += E[5] * k5[i];
            e += E[6] * k6[i];
            e *= h;
            err[i] = e;
            let sk = atol * scale[i] + rtol * y[i].abs().max(y_new[i].abs());
            sum += (e / sk) * (e / sk);
        }
        sum
    }

    fn prepare_dense(&mut self, h: f64) {
        self.h_dense = h;
        // (Over the window: past it the coefficients stay +0 and the state.)
        over_window!(self, |lo, hi| self.dense_coefficients(h, lo, hi));
    }

    /// The dense output's coefficients of components `lo..hi`.
    #[inline(always)]
    fn dense_coefficients(&mut self, h: f64, lo: usize, hi: usize) {
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let (y, y_new) = (&self.y.as_slice()[lo..hi], &self.y_new.as_slice()[lo..hi]);
        let [r0, r1, r2, r3, r4] = &mut self.rcont;
        let (r0, r1, r2, r3, r4) = (
            &mut r0.as_mut_slice()[lo..hi],
            &mut r1.as_mut_slice()[lo..hi],
            &mut r2.as_mut_slice()[lo..hi],
            &mut r3.as_mut_slice()[lo..hi],
            &mut r4.as_mut_slice()[lo..hi],
        );
        for i in 0..y.len() {
            let y0 = y[i];
            let y1 = y_new[i];
            let dy = y1 - y0;
            let bspl = h * k[0][i] - dy;
            r0[i] = y0;
            r1[i] = dy;
            r2[i] = bspl;
            r3[i] = dy - h * k[6][i] - bspl;
            // (The non-zero entries of D in order: D[1] = 0.)
            let mut d = 0.0;
            d += D[0] * k[0][i];
            d += D[2] * k[2][i];
            d += D[3] * k[3][i];
            d += D[4] * k[4][i];
            d += D[5] * k[5][i];
            d += D[6] * k[6][i];
            r4[i] = h * d;
        }
    }

    fn dense_state(&mut self, th: f64) {
        self.dense_prefix(th, 2 * self.n);
    }

    /// The dense output's first `len` components (the positions alone with
    /// `len` = N) into `y_dense`, the rest left as they were.
    fn dense_prefix(&mut self, th: f64, len: usize) {
        if self.driver.is_some() {
            self.clock(self.t + th * self.h_dense, th >= 1.0);
        }
        // (Through plain slices: the same loop written on `self` after the
        // drive's `&mut self` call ran 1.8× slower on long chains. Over the
        // window: past it the dense state is the state, +0.)
        let (n, w) = (self.n, self.live.get());
        if w == n {
            self.dense_span(th, 0, len);
        } else {
            self.dense_span(th, 0, w);
            if len > n {
                self.dense_span(th, n, n + w);
            }
        }
    }

    #[inline(always)]
    fn dense_span(&mut self, th: f64, lo: usize, hi: usize) {
        let r = self.rcont.each_ref().map(|x| &x.as_slice()[lo..hi]);
        for (i, y) in self.y_dense.as_mut_slice()[lo..hi].iter_mut().enumerate() {
            *y = dense_at(&r, th, i);
        }
    }

    /// Event functions of contact c at state y: (g_open, g_switch, g_switch2).
    /// Switch functions are arranged so that the event is a + → − crossing.
    #[inline]
    fn events_at(&self, y: &DVector<f64>, f: &[f64], c: usize) -> [f64; 3] {
        let d = self.overlap_of(y, c);
        let r = self.rate_of(y, c);
        match self.branch[c] {
            Branch::Loading | Branch::Open => [d, r, f64::NAN],
            Branch::Unloading => [d, -r, f64::NAN],
            Branch::Sliding => {
                let fl = self.table.loading_force(c, d);
                [d, fl - f[c], f[c] - self.table.keep()[c] * fl]
            }
        }
    }

    fn any_sliding(&self) -> bool {
        debug_assert_eq!(self.n_sliding > 0, self.branch.contains(&Branch::Sliding));
        self.n_sliding > 0
    }

    /// Finds the earliest event in the accepted trial step (dense output
    /// prepared). Returns (θ, contact, which function).
    fn locate(&mut self) -> Option<(f64, usize, usize)> {
        let n = self.n;
        let sliding = self.any_sliding();
        if !sliding && !self.any_lossy {
            return self.locate_contacts();
        }
        // (Builds with debug assertions run the probes anyway and check the
        // bound against them.)
        let nothing = !sliding && self.driver.is_none() && self.probes_see_nothing::<true>();
        if nothing && !cfg!(debug_assertions) {
            return None;
        }
        let mut f_buf = std::mem::take(&mut self.f_scratch);
        self.clock(self.t, false);
        if sliding {
            self.forces(&self.y, &self.branch, &mut f_buf);
        }
        // (Only active contacts are searched; the others' entries are not read.)
        let mut prev = std::mem::take(&mut self.events_scratch);
        // An elastic contact has only its opening/closing event: its switch
        // functions are never read, so only the overlap is evaluated.
        let events = |s: &Self, y: &DVector<f64>, f: &[f64], c: usize| {
            if s.lossy[c] {
                s.events_at(y, f, c)
            } else {
                [s.overlap_of(y, c), f64::NAN, f64::NAN]
            }
        };
        if sliding {
            for c in 0..=n {
                if self.active[c] {
                    prev[c] = events(self, &self.y, &f_buf, c);
                }
            }
        } else {
            self.switch_events(&self.y, &mut prev);
        }
        for (c, p) in prev.iter_mut().enumerate() {
            if self.side[c] != 0.0 && p[0].abs() < self.d_tiny {
                p[0] = self.side[c] * self.d_tiny * 1e-3;
            }
        }
        // (Without a sliding contact no force is formed here and the window
        // stays put: its contacts alone can cross. A sliding contact's
        // search forms forces, which may widen it: every contact then.)
        let hi = if sliding { n } else { self.live.get() };
        let mut prev_th = 0.0;
        let mut found: Option<(f64, usize, usize)> = None;
        for &th in &EVENT_PROBES {
            self.dense_state(th);
            if sliding {
                self.forces(&self.y_dense, &self.branch, &mut f_buf);
            } else {
                // Without a sliding contact: every contact's event functions
                // through slices, and one test whether any crosses (the
                // tests of the loop below); most probes see none.
                let mut now = std::mem::take(&mut self.events_now);
                self.switch_events(&self.y_dense, &mut now);
                let d_tiny = self.d_tiny;
                let hit = (0..=hi).fold(false, |hit, c| {
                    let (a, b) = (prev[c], now[c]);
                    let touching = a[0].max(b[0]) > d_tiny;
                    let closes = a[0] * b[0] < 0.0;
                    let switches = self.lossy[c] & (a[1] > 0.0) & (b[1] <= 0.0);
                    hit | (self.active[c] & touching & (closes | switches))
                });
                if !hit {
                    std::mem::swap(&mut prev, &mut now);
                    self.events_now = now;
                    prev_th = th;
                    continue;
                }
                debug_assert!(
                    !nothing,
                    "the probe bound passed a step whose probe at θ = {th} sees an event"
                );
                self.events_now = now;
            }
            for c in 0..=hi {
                if !self.active[c] {
                    continue;
                }
                let g = events(self, &self.y_dense, &f_buf, c);
                // Overlaps that never exceed d_tiny (the doubly exponential
                // precursor ahead of the pulse) carry no force worth an event.
                let touching = prev[c][0].max(g[0]) > self.d_tiny;
                for w in 0..3 {
                    let (a, b) = (prev[c][w], g[w]);
                    if a.is_nan() || b.is_nan() || !touching || (w > 0 && !self.lossy[c]) {
                        continue;
                    }
                    let crossed = if w == 0 { a * b < 0.0 } else { a > 0.0 && b <= 0.0 };
                    if crossed {
                        let root = self.bisect(prev_th, th, c, w, a, &mut f_buf);
                        if found.is_none_or(|(t0, _, _)| root < t0) {
                            found = Some((root, c, w));
                        }
                    }
                }
                prev[c] = g;
            }
            if found.is_some() {
                break;
            }
            prev_th = th;
        }
        self.f_scratch = f_buf;
        self.events_scratch = prev;
        found
    }

    /// The event functions of every contact at `y` when none slides, as
    /// `locate` forms them (`events_at` for a lossy contact, the overlap
    /// alone for an elastic one), through plain slices.
    fn switch_events(&self, y: &DVector<f64>, out: &mut [[f64; 3]]) {
        let n = self.n;
        // (The window's contacts; the rest are not written.)
        let w = self.live.get();
        let (u, v) = (&y.as_slice()[..n], &y.as_slice()[n..2 * n]);
        let gap = &self.table.gap_mm()[..=n];
        let (w0, w1) = (self.walls[0], self.walls[1]);
        let (lossy, branch, out) = (&self.lossy[..=n], &self.branch[..=n], &mut out[..=n]);
        for c in 0..=w {
            let (ul, vl) = if c == 0 {
                (w0.u_mm, w0.v_mm_per_us)
            } else {
                (u[c - 1], v[c - 1])
            };
            let (ur, vr) = if c == n {
                (w1.u_mm, w1.v_mm_per_us)
            } else {
                (u[c], v[c])
            };
            let (d, r) = (ul - ur - gap[c], vl - vr);
            let g = if !lossy[c] {
                f64::NAN
            } else if branch[c] == Branch::Unloading {
                -r
            } else {
                r
            };
            out[c] = [d, g, f64::NAN];
        }
    }

    /// Whether no event probe of the step just prepared can see an event
    /// of a contact of the window, from a bound on the dense output, so
    /// that the probes need not run (without a sliding contact; `LOSSY`:
    /// the lossy contacts' loss switches too). A contact's overlap departs
    /// from the straight line through its values at the step's ends, d₀ and
    /// d₁, by at most m = (|D₂| + |D₃| + |D₄|/4)/4 (D_k the difference of
    /// its two grains' dense coefficients; θ(1 − θ) ≤ 1/4), plus 1e-12 of
    /// the terms' size for the probes' rounding; at the probes (θ ≥ 1/4)
    /// the line runs between 3/4 d₀ + 1/4 d₁ and d₁. A contact passes if
    /// every probe then stays below `d_tiny` (no touch), or its overlap
    /// keeps one sign that the search's start value does not contradict
    /// (no close or open) and, lossy, its switch function (the rate,
    /// bounded the same way from the velocities' coefficients, signed for
    /// its branch) does not go from > 0 to ≤ 0. Not with a drive (the
    /// walls move).
    fn probes_see_nothing<const LOSSY: bool>(&self) -> bool {
        let (n, w) = (self.n, self.live.get());
        let r = self.rcont.each_ref().map(|x| x.as_slice());
        let (gap, active, side) = (&self.table.gap_mm()[..=n], &self.active[..=n], &self.side[..=n]);
        let (lossy, branch) = (&self.lossy[..=n], &self.branch[..=n]);
        let d_tiny = self.d_tiny;
        // One contact from the dense coefficients of the bodies on its two
        // sides (displacements `ua`, `ub`; velocities `va`, `vb`).
        let pass = |c: usize, ua: [f64; 5], ub: [f64; 5], va: [f64; 5], vb: [f64; 5]| {
            let switch = LOSSY && lossy[c];
            let sign = if branch[c] == Branch::Unloading { -1.0 } else { 1.0 };
            !active[c] | contact_quiet(ua, ub, va, vb, gap[c], side[c], switch.then_some(sign), d_tiny)
        };
        let grain = |at: usize, i: usize| -> [f64; 5] { std::array::from_fn(|k| r[k][at + i]) };
        // A wall at rest: its position alone.
        let wall = |u: f64| [u, 0.0, 0.0, 0.0, 0.0];
        let still = [0.0; 5];
        // The walls' contacts, then the interior ones (contacts
        // 1 ..= min(w, N − 1), between grains c − 1 and c) through slices.
        let mut nothing = pass(0, wall(self.walls[0].u_mm), grain(0, 0), still, grain(n, 0));
        if w == n {
            nothing &= pass(n, grain(0, n - 1), wall(self.walls[1].u_mm), grain(n, n - 1), still);
        }
        let hi = w.min(n - 1);
        if hi >= 1 {
            let ul: [&[f64]; 5] = std::array::from_fn(|k| &r[k][..hi]);
            let ur: [&[f64]; 5] = std::array::from_fn(|k| &r[k][1..=hi]);
            let vl: [&[f64]; 5] = std::array::from_fn(|k| &r[k][n..n + hi]);
            let vr: [&[f64]; 5] = std::array::from_fn(|k| &r[k][n + 1..=n + hi]);
            let (gap, active, side) = (&gap[1..=hi], &active[1..=hi], &side[1..=hi]);
            let (lossy, branch) = (&lossy[1..=hi], &branch[1..=hi]);
            for j in 0..hi {
                let at = |x: &[&[f64]; 5]| -> [f64; 5] { std::array::from_fn(|k| x[k][j]) };
                let (va, vb) = if LOSSY { (at(&vl), at(&vr)) } else { (still, still) };
                let switch = LOSSY && lossy[j];
                let sign = if branch[j] == Branch::Unloading { -1.0 } else { 1.0 };
                nothing &= !active[j]
                    | contact_quiet(
                        at(&ul),
                        at(&ur),
                        va,
                        vb,
                        gap[j],
                        side[j],
                        switch.then_some(sign),
                        d_tiny,
                    );
            }
        }
        nothing
    }

    /// The dense output's positions at θ = `th` into `y_dense` and the
    /// window's overlaps from them into `out`, in one pass: what
    /// `dense_prefix(th, N)` and `overlaps` leave, by the same operations.
    fn probe_overlaps(&mut self, th: f64, out: &mut [f64]) {
        if self.driver.is_some() {
            // (The walls move with the clock `dense_prefix` sets.)
            self.dense_prefix(th, self.n);
            self.overlaps(&self.y_dense, out);
            return;
        }
        let (n, w) = (self.n, self.live.get());
        let r = self.rcont.each_ref().map(|x| &x.as_slice()[..n]);
        let gap = &self.table.gap_mm()[..=n];
        let (yd, out) = (&mut self.y_dense.as_mut_slice()[..n], &mut out[..=n]);
        let mut left = self.walls[0].u_mm;
        for i in 0..w {
            let u = dense_at(&r, th, i);
            yd[i] = u;
            out[i] = left - u - gap[i];
            left = u;
        }
        // The window's edge contact (the wall's when the window is the
        // chain): past the window the positions are the state's.
        out[w] = if w == n {
            left - self.walls[1].u_mm - gap[n]
        } else {
            left - yd[w] - gap[w]
        };
    }

    /// [`Self::locate`] when no contact is lossy or sliding: the only events
    /// are contacts closing and opening, and only the positions of the
    /// dense output are needed (the same overlaps, probes and crossings as
    /// the general search).
    fn locate_contacts(&mut self) -> Option<(f64, usize, usize)> {
        self.clock(self.t, false);
        let [mut prev, mut now] = std::mem::take(&mut self.overlap_scratch);
        self.overlaps(&self.y, &mut prev);
        // (Builds with debug assertions, the tests', run the probes anyway
        // and check the bound against them.)
        let nothing = self.driver.is_none() && self.probes_see_nothing::<false>();
        if nothing && !cfg!(debug_assertions) {
            self.overlap_scratch = [prev, now];
            return None;
        }
        for (c, p) in prev.iter_mut().enumerate() {
            if self.side[c] != 0.0 && p.abs() < self.d_tiny {
                *p = self.side[c] * self.d_tiny * 1e-3;
            }
        }
        let mut prev_th = 0.0;
        let mut found: Option<(f64, usize, usize)> = None;
        for &th in &EVENT_PROBES {
            self.probe_overlaps(th, &mut now);
            // Most probes see no crossing: one branch-free pass tells, and
            // the probe's overlaps become the next one's start.
            let d_tiny = self.d_tiny;
            // (The window's contacts: the others' overlaps do not move.)
            let w = self.live.get();
            let hit = prev[..=w]
                .iter()
                .zip(&now[..=w])
                .zip(&self.active[..=w])
                .fold(false, |hit, ((&a, &b), &on)| {
                    hit | (on & (a.max(b) > d_tiny) & (a * b < 0.0))
                });
            if !hit {
                std::mem::swap(&mut prev, &mut now);
                prev_th = th;
                continue;
            }
            debug_assert!(
                !nothing,
                "the probe bound passed a step whose probe at θ = {th} sees a crossing"
            );
            let mut bisected = false;
            for c in 0..=w {
                if !self.active[c] {
                    continue;
                }
                // (After a bisection the later contacts read the state it
                // left, as in `locate`.)
                let b = if bisected {
                    self.overlap_of(&self.y_dense, c)
                } else {
                    now[c]
                };
                let a = prev[c];
                // (As in `locate`: the precursor's overlaps below d_tiny
                // carry no event.)
                if a.max(b) > self.d_tiny && a * b < 0.0 {
                    let mut f_buf = std::mem::take(&mut self.f_scratch);
                    let root = self.bisect(prev_th, th, c, 0, a, &mut f_buf);
                    self.f_scratch = f_buf;
                    bisected = true;
                    if found.is_none_or(|(t0, _, _)| root < t0) {
                        found = Some((root, c, 0));
                    }
                }
                prev[c] = b;
            }
            if found.is_some() {
                break;
            }
            prev_th = th;
        }
        self.overlap_scratch = [prev, now];
        found
    }

    /// The first root of event function `w` of contact `c` on the dense
    /// output in (lo, hi], where g(lo) = `g_lo` and the crossing is known:
    /// Illinois (modified regula falsi), falling back to bisection, to a
    /// bracket of 1e-14 of the step.
    fn bisect(&mut self, mut lo: f64, mut hi: f64, c: usize, w: usize, g_lo: f64, f_buf: &mut [f64]) -> f64 {
        let sliding = self.any_sliding();
        // (The elastic search reads the positions alone; the general one
        // goes on reading the whole dense state bisection leaves behind.)
        let positions_only = w == 0 && !sliding && !self.any_lossy;
        let eval = |s: &mut Self, th: f64, f_buf: &mut [f64]| {
            if positions_only {
                s.dense_prefix(th, s.n);
                return s.overlap_of(&s.y_dense, c);
            }
            s.dense_state(th);
            if sliding {
                s.forces(&s.y_dense, &s.branch, f_buf);
            }
            s.events_at(&s.y_dense, f_buf, c)[w]
        };
        // For switch functions the crossing is + → ≤ 0; map g so that the
        // "before" side is positive in both cases.
        let sign = if w == 0 && g_lo < 0.0 { -1.0 } else { 1.0 };
        let mut ga = sign * g_lo;
        let mut gb = sign * eval(self, hi, f_buf);
        let mut side = 0i8;
        for it in 0..200 {
            if hi - lo < 1e-14 {
                break;
            }
            let mid = if it % 4 == 3 || !(ga > 0.0 && gb <= 0.0) || ga == gb {
                0.5 * (lo + hi)
            } else {
                (lo * gb - hi * ga) / (gb - ga)
            };
            let mid = mid.clamp(lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo));
            let g = sign * eval(self, mid, f_buf);
            if g > 0.0 {
                lo = mid;
                ga = g;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                hi = mid;
                gb = g;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        hi
    }

    /// Relative acceleration of contact c at the current state if it were
    /// on `trial` (others unchanged).
    fn relative_accel(&mut self, c: usize, trial: Branch) -> f64 {
        let saved = self.branch[c];
        // (Neither is the sliding branch: the sliding count holds.)
        debug_assert!(saved != Branch::Sliding && trial != Branch::Sliding);
        self.branch[c] = trial;
        self.clock(self.t, false);
        let mut f = std::mem::take(&mut self.f_scratch);
        self.forces(&self.y, &self.branch, &mut f);
        self.branch[c] = saved;
        let im = &self.inv_mass_p;
        let a = |p: usize| {
            if p == 0 || p == self.n + 1 {
                self.driven_accel(p)
            } else {
                (f[p - 1] - f[p] - self.drag * self.v_of(&self.y, p)) * im[p] + self.g + self.driven_accel(p)
            }
        };
        let r = a(c) - a(c + 1);
        self.f_scratch = f;
        r
    }

    /// The rate |dδ/dt| of contact `c` at `y` below which it counts as zero:
    /// events are located to the dense output's accuracy, so a rate that
    /// small is at a located switch.
    fn rate_tol(&self, y: &DVector<f64>, c: usize) -> f64 {
        let margin = SETTLE_MARGIN.max(100.0 * self.settings.rtol.max(self.settings.atol));
        let v_abs = self.v_of(y, c).abs().max(self.v_of(y, c + 1).abs());
        margin * (self.scale[self.n] + v_abs)
    }

    fn switch(&mut self, c: usize, w: usize) {
        self.clock(self.t, false);
        if w == 0 {
            self.counts.open_close_events += 1;
            // A contact that closes is loading; one that opens carries no
            // force and waits on loading, the branch it closes on. (An open
            // contact left on unloading would load at (1 − ω)F if its close
            // fell inside the event tolerance and was not located.)
            let r = self.rate_of(&self.y, c);
            self.set_branch(c, Branch::Loading);
            self.side[c] = if r >= 0.0 { 1.0 } else { -1.0 };
            return;
        }
        let d = self.overlap_of(&self.y, c);
        // Sliding is entered only at dδ/dt ≈ 0: a branch found wrong with a
        // rate of the wrong sign well beyond the event tolerance (a switch
        // that was missed) goes straight to the other branch.
        let at_rest = self.rate_of(&self.y, c).abs() <= self.rate_tol(&self.y, c);
        let new = match (self.branch[c], w) {
            (Branch::Loading | Branch::Open, _) => {
                self.counts.unload_events += 1;
                if d > 0.0 && at_rest && self.relative_accel(c, Branch::Unloading) >= 0.0 {
                    self.counts.slide_events += 1;
                    Branch::Sliding
                } else {
                    Branch::Unloading
                }
            }
            (Branch::Unloading, _) => {
                self.counts.reload_events += 1;
                if d > 0.0 && at_rest && self.relative_accel(c, Branch::Loading) <= 0.0 {
                    self.counts.slide_events += 1;
                    Branch::Sliding
                } else {
                    Branch::Loading
                }
            }
            (Branch::Sliding, 1) => {
                self.counts.slide_exit_events += 1;
                Branch::Loading
            }
            (Branch::Sliding, _) => {
                self.counts.slide_exit_events += 1;
                Branch::Unloading
            }
        };
        self.set_branch(c, new);
    }

    /// Puts contact `c` on branch `b`, keeping the sliding count.
    fn set_branch(&mut self, c: usize, b: Branch) {
        let was = std::mem::replace(&mut self.branch[c], b) == Branch::Sliding;
        let is = b == Branch::Sliding;
        self.n_sliding = self.n_sliding + usize::from(is) - usize::from(was);
    }

    /// Makes every contact's branch consistent with the state after a step:
    /// a sliding contact whose force left [(1 − ω)F, F] exits, a loading
    /// contact that is separating and decelerating under F unloads (or
    /// slides), an unloading one that is closing and accelerating under
    /// (1 − ω)F reloads (or slides). Returns whether anything changed.
    ///
    /// # Errors
    ///
    /// [`Error::Unsettled`] when the branches still disagree with the state
    /// after 2(N + 1) changes (each contact can change at most twice for one
    /// consistent assignment).
    fn settle(&mut self) -> Result<bool> {
        let n = self.n;
        let mut changed = false;
        for _round in 0..=2 * (n + 1) {
            let Some((c, w)) = self.inconsistent(false) else {
                return Ok(changed);
            };
            self.counts.settled += 1;
            self.switch(c, w);
            changed = true;
        }
        match self.inconsistent(false) {
            None => Ok(changed),
            Some((c, _)) => Err(Error::Unsettled {
                t_us: self.t,
                contact: c,
                changes: 2 * (n + 1) + 1,
            }),
        }
    }

    /// The first contact whose branch is inconsistent with the state (`y`,
    /// or the trial step's end `y_new`), and the switch that fixes it.
    fn inconsistent(&mut self, at_trial_end: bool) -> Option<(usize, usize)> {
        let n = self.n;
        let margin = SETTLE_MARGIN.max(100.0 * self.settings.rtol.max(self.settings.atol));
        if at_trial_end {
            self.clock(self.t + self.h_trial, true);
        } else {
            self.clock(self.t, false);
        }
        // Only a sliding contact, or one whose rate has the wrong sign for
        // its branch, can be inconsistent (both tests below need s · r < 0):
        // without one, neither the forces nor the margins are needed.
        {
            let y = if at_trial_end { &self.y_new } else { &self.y };
            let mut ev = std::mem::take(&mut self.events_now);
            self.switch_events(y, &mut ev);
            // (The switch function is the rate signed for the branch: < 0
            // when it is the wrong sign; NaN for elastic contacts.)
            let d_tiny = self.d_tiny;
            let suspect = (0..=self.live.get()).fold(false, |any, c| {
                let [d, g, _] = ev[c];
                let wrong = (self.branch[c] == Branch::Sliding) | (g < 0.0);
                any | (self.lossy[c] & self.active[c] & wrong & !(d <= d_tiny))
            });
            self.events_now = ev;
            if !suspect {
                return None;
            }
        }
        let mut f = std::mem::take(&mut self.f_scratch);
        {
            let y = if at_trial_end { &self.y_new } else { &self.y };
            self.forces(y, &self.branch, &mut f);
            let mut fix: Option<(usize, usize)> = None;
            for c in 0..=n {
                if !self.lossy[c] || !self.active[c] {
                    continue;
                }
                let d = self.overlap_of(y, c);
                if d <= self.d_tiny {
                    continue;
                }
                let fl = self.table.loading_force(c, d);
                // Rounding-level violations at a switch point are not
                // inconsistencies; these margins are far below rtol.
                let tol = margin * fl;
                match self.branch[c] {
                    Branch::Sliding => {
                        if f[c] > fl + tol {
                            fix = Some((c, 1));
                        } else if f[c] < self.table.keep()[c] * fl - tol {
                            fix = Some((c, 2));
                        }
                    }
                    Branch::Loading | Branch::Unloading | Branch::Open => {
                        let r = self.rate_of(y, c);
                        let im = &self.inv_mass_p;
                        let acc = |p: usize| {
                            if p == 0 || p == n + 1 {
                                self.driven_accel(p)
                            } else {
                                (f[p - 1] - f[p] - self.drag * self.v_of(y, p)) * im[p] + self.g + self.driven_accel(p)
                            }
                        };
                        let ra = acc(c) - acc(c + 1);
                        // Margins on the scale of the terms that make up the
                        // rate and the relative acceleration, not of their
                        // (possibly cancelling) sums.
                        let fc = |k: usize| if k <= n { f[k].abs() } else { 0.0 };
                        let eps_a =
                            SETTLE_MARGIN * ((fc(c.wrapping_sub(1)) + fc(c)) * im[c] + (fc(c) + fc(c + 1)) * im[c + 1]);
                        let eps_r = self.rate_tol(y, c);
                        let s = if self.branch[c] == Branch::Unloading { -1.0 } else { 1.0 };
                        // Loading needs dδ/dt ≥ 0, unloading ≤ 0; at dδ/dt ≈ 0
                        // the relative acceleration decides.
                        if s * r < -eps_r || (s * r < 0.0 && s * ra < -eps_a) {
                            fix = Some((c, 1));
                        }
                    }
                }
                if fix.is_some() {
                    break;
                }
            }
            self.f_scratch = f;
            fix
        }
    }

    /// How far contact `c`'s state (`y`, or the trial step's end) is from
    /// its branch: the rate of the wrong sign for loading and unloading, the
    /// force outside [(1 − ω)F, F] (relative to the rate scale) for sliding.
    /// A violation that grew over a step is a crossing missed inside it; one
    /// that did not was already there and is settled, not retried.
    fn violation(&mut self, at_trial_end: bool, c: usize) -> f64 {
        if at_trial_end {
            self.clock(self.t + self.h_trial, true);
        } else {
            self.clock(self.t, false);
        }
        let y = if at_trial_end { &self.y_new } else { &self.y };
        match self.branch[c] {
            Branch::Loading | Branch::Open => (-self.rate_of(y, c)).max(0.0),
            Branch::Unloading => self.rate_of(y, c).max(0.0),
            Branch::Sliding => {
                let mut f = std::mem::take(&mut self.f_scratch);
                let y = if at_trial_end { &self.y_new } else { &self.y };
                self.forces(y, &self.branch, &mut f);
                let fl = self.table.loading_force(c, self.overlap_of(y, c));
                let out = (f[c] - fl).max(self.table.keep()[c] * fl - f[c]).max(0.0);
                self.f_scratch = f;
                if fl > 0.0 { out / fl } else { 0.0 }
            }
        }
    }

    /// Runs until `t_end_us` or until the observer stops it.
    pub fn run<O: Observer>(&mut self, t_end_us: f64, observer: &mut O) -> Result<RunStats> {
        if !(t_end_us.is_finite() && t_end_us >= 0.0) {
            return Err(Error::InvalidEndTime { t_end_us });
        }
        self.scales.check_finishable(t_end_us)?;
        self.rhs(false, 0);
        self.fill_view();
        let plan = self.substep_plan(observer.substep_reads());
        let mut first = self.view();
        first.sample = self.settings.sample_us.is_some();
        if let Some(reason) = observer.observe(&first).stop_reason() {
            return Ok(self.stats(reason));
        }
        let mut last_reject = false;
        let mut tiny = 0u32;
        let mut crowded = 0u32;
        let mut retries = 0u32;
        let h_min = 1e-14 * self.h_max;
        while self.t < t_end_us {
            let mut h_full = self.h.min(self.h_max).min(t_end_us - self.t);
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
                let fac11 = err.powf(0.2 - 0.04 * 0.75);
                self.h = h / (1.0f64 / 0.2).min(fac11 / 0.9);
                if self.h < h_min {
                    return Err(Error::StepSizeTooSmall {
                        t_us: self.t,
                        h_us: self.h,
                    });
                }
                last_reject = true;
                continue;
            }
            // Accepted: look for events inside it.
            self.prepare_dense(h);
            let event = self.locate();
            if let Some((th, _, _)) = event {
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
                    self.h = 0.5 * h;
                    last_reject = true;
                    continue;
                }
                if th < 1e-6 {
                    crowded += 1;
                    if crowded > 10_000 {
                        return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                    }
                } else {
                    crowded = 0;
                }
            } else {
                crowded = 0;
                // A branch that is wrong at the step's end with no crossing
                // found means the crossing and its reversal both fell
                // between the event probes: redo the step shorter.
                if self.table.lossy()
                    && self.regularized.is_none()
                    && retries < MAX_RETRIES
                    && h > 1e3 * h_min
                    && let Some((c, _)) = self.inconsistent(true)
                    && self.violation(true, c) > 4.0 * self.violation(false, c)
                {
                    retries += 1;
                    self.counts.retried += 1;
                    self.h = 0.25 * h;
                    last_reject = true;
                    continue;
                }
            }
            retries = 0;
            // Step size proposal (PI control, dopri5 constants).
            let fac11 = err.max(1e-300).powf(0.2 - 0.04 * 0.75);
            let mut fac = fac11 / self.facold.powf(0.04);
            fac = (1.0f64 / 10.0).max((1.0f64 / 0.2).min(fac / 0.9));
            let mut h_new = h_full / fac;
            if last_reject {
                h_new = h_new.min(h);
            }
            self.facold = err.max(1e-4);
            last_reject = false;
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
            let mut theta_prev = 0.0;
            // (A sliding contact's force comes from a solve over its run of
            // contacts: the whole state then.)
            let sparse = plan.as_ref().filter(|_| !self.any_sliding());
            for j in 0..self.thetas.len() {
                let (th, sample) = self.thetas[j];
                if let Some(plan) = sparse {
                    self.fill_sparse(th, plan);
                } else {
                    self.dense_state(th);
                    let mut f = std::mem::take(&mut self.f);
                    self.forces(&self.y_dense, &self.branch, &mut f);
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
                self.forces(&self.y, &self.branch, &mut f);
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
            if let Some((_, c, w)) = event {
                self.switch(c, w);
                switched = w != 0;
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
            self.h = h_new;
            if h < h_min {
                tiny += 1;
                if tiny > 10_000 {
                    return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                }
            } else {
                tiny = 0;
            }
            self.check()?;
            if let Some(reason) = flow.stop_reason() {
                return Ok(self.stats(reason));
            }
        }
        Ok(self.stats(StopReason::TimeReached))
    }

    /// Stops the run if the state is non-finite or the chain holds more
    /// energy than it was given: kinetic energy plus the energy each contact
    /// would return if it unloaded now, (1 − ω) V, never grows under the
    /// loss law (it is conserved at ω = 0), so it may exceed E₀ only by the
    /// integrator's error ([`Self::energy_slack`]).
    fn check(&self) -> Result<()> {
        let n = self.n;
        // (Through plain slices: the operations of `overlap_of` in order.)
        let (u, v, m) = (
            &self.y.as_slice()[..n],
            &self.y.as_slice()[n..2 * n],
            &self.mass_mg[..n],
        );
        let (keep, k, gap, law) = (
            &self.table.keep()[..=n],
            &self.table.k()[..=n],
            &self.table.gap_mm()[..=n],
            self.table.law(),
        );
        // (Over the window: past it every term is +0.)
        let w = self.live.get();
        let (mut ke, mut pe, mut mu) = (0.0, 0.0, 0.0);
        for i in 0..w {
            ke += 0.5 * m[i] * v[i] * v[i];
            mu += m[i] * u[i];
        }
        let (w0, w1) = (self.walls[0].u_mm, self.walls[1].u_mm);
        let pot = |c: usize, d: f64| keep[c] * law.potential(k[c], d);
        pe += pot(0, w0 - u[0] - gap[0]);
        for c in 1..(w + 1).min(n) {
            pe += pot(c, u[c - 1] - u[c] - gap[c]);
        }
        if w == n {
            pe += pot(n, u[n - 1] - w1 - gap[n]);
        }
        // The body force's potential, −g Σ m_i u_i (0 at the start).
        let e = ke + pe - self.g * mu;
        if !e.is_finite() {
            return Err(self.unstable("a non-finite state"));
        }
        let given = self.e0_j + self.work_bound;
        if e > given * (1.0 + self.energy_slack()) {
            return Err(self.unstable(&format!(
                "the energy E = KE + (1 − ω)V = {e:.9e} J exceeds what the chain was given, {given:.9e} J \
                 (initial energy + work by a drive), by {:.2e} (allowed {:.1e} at this tolerance)",
                e / given - 1.0,
                self.energy_slack()
            )));
        }
        Ok(())
    }

    /// The relative energy gain [`Self::check`] tolerates: 1e-4 plus 1e4 ×
    /// the tolerance (DP5 is not symplectic: its energy drifts with the
    /// number of steps), at most 5 %.
    fn energy_slack(&self) -> f64 {
        if self.driver.is_some() {
            // The drive's work is a quadrature over the dense output: the
            // guard only catches blow-ups.
            return 0.05;
        }
        (1e-4 + 1e4 * self.settings.rtol.max(self.settings.atol)).min(0.05)
    }

    fn unstable(&self, what: &str) -> Error {
        Error::Rk45Unstable {
            t_us: self.t,
            step: self.counts.accepted,
            what: what.to_string(),
        }
    }

    fn stats(&self, reason: StopReason) -> RunStats {
        RunStats {
            steps: self.counts.accepted,
            stopped_at_us: self.t,
            dt_us: self.h,
            reason,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_core::ChainSpec;

    /// The stage sums, the error estimate and the dense output skip exactly
    /// the zero entries of the tableau, and only those.
    #[test]
    fn the_unrolled_sums_skip_the_tableau_zeros_only() {
        let used: [&[usize]; 7] = [
            &[],
            &[0],
            &[0, 1],
            &[0, 1, 2],
            &[0, 1, 2, 3],
            &[0, 1, 2, 3, 4],
            &[0, 2, 3, 4, 5],
        ];
        for (s, row) in A.iter().enumerate() {
            for (j, a) in row.iter().enumerate() {
                assert_eq!(*a != 0.0, used[s].contains(&j), "A[{s}][{j}] = {a}");
            }
        }
        for (j, (e, d)) in E.iter().zip(D).enumerate() {
            assert_eq!(*e == 0.0, j == 1, "E[{j}] = {e}");
            assert_eq!(d == 0.0, j == 1, "D[{j}] = {d}");
        }
    }

    #[test]
    fn the_energy_guard_counts_stored_energy() {
        // A state with the initial kinetic energy and an extra overlap at
        // rest: the kinetic energy alone does not exceed E0, KE + (1 − ω)V
        // does. The old guard (kinetic energy only) let such states pass.
        let chain = ChainSpec::doney_sen_tapered(5, 0.1, 0.05).build().unwrap();
        let model = Model::new(chain.clone()).unwrap();
        // (The whole chain: the state is set by hand past the window.)
        let mut s = Rk45::new(&model, Rk45Settings::default()).unwrap().full_width();
        assert!(s.check().is_ok());
        let n = s.n;
        // Grain 2 pushed into grain 3 by 0.02 mm (V ≈ 0.2 J > E0 = 0.084 J).
        s.y[1] = 0.02;
        let e = s.check().unwrap_err();
        assert!(matches!(e, Error::Rk45Unstable { .. }), "{e}");
        assert!(e.to_string().contains("exceeds what the chain was given"), "{e}");
        // Kinetic energy unchanged throughout.
        assert_eq!(s.y[n], chain.velocity0()[0]);
    }

    #[test]
    fn open_contacts_start_on_loading() {
        // Grain 1 moves away from grain 2 into the left wall: contact 1
        // opens with dδ/dt < 0 and must wait on loading.
        let mut spec = ChainSpec::doney_sen_tapered(5, 0.1, 0.05);
        spec.initial = hertzchain_core::Initial::Struck {
            velocity_mm_per_us: -0.01,
        };
        let chain = spec.build().unwrap();
        let model = Model::new(chain.clone()).unwrap();
        let s = Rk45::new(&model, Rk45Settings::default()).unwrap();
        assert!(s.branch.iter().all(|&b| b == Branch::Loading), "{:?}", s.branch);
    }
}
