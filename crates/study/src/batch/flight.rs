//! One chain in flight in a lane: the probes [`crate::run`] would feed
//! for its configuration, fed from the lane's state after each step, and
//! the outcome they make.

use crate::observe::{RangeGuard, TransmissionProbe};
use crate::{ContactSample, Error, MaxProbe, RatioProbe, Result, RunConfig, RunOutcome};
use hertzchain_contact::Model;
use hertzchain_integrate::{TimeScales, VerletLanes};

/// One chain in flight in a lane: the probes [`crate::run`] would feed.
pub(super) struct InFlight {
    pub(super) job: usize,
    /// None for a chain at rest under a load or a drive (no ratios).
    pub(super) probe: Option<RatioProbe>,
    pub(super) maxima: Option<MaxProbe>,
    /// A chain driven by a sine: the forces' rms over the last periods.
    pub(super) transmission: Option<TransmissionProbe>,
    /// A driven chain: its overlaps within the contact law's range.
    pub(super) range: Option<RangeGuard>,
    /// Whether the run ends once its ratios are known (else at t_end).
    pub(super) stop_when_known: bool,
    pub(super) last_step: u64,
    pub(super) chain_len: usize,
    pub(super) t_in_j: f64,
    pub(super) lossy: bool,
}

impl InFlight {
    /// Loads `model`'s chain (job `job`) into `lane` at t = 0 with the
    /// probes and the stop of [`crate::run_observed`] under `cfg`; `dt_us`:
    /// the step (None: the chain's default).
    pub(super) fn start(
        job: usize,
        model: &Model,
        lane: usize,
        lanes: &mut VerletLanes,
        cfg: &RunConfig,
        dt_us: Option<f64>,
    ) -> Result<InFlight> {
        let chain = model.chain();
        let probe = match crate::run::starts_at_rest(model) {
            true => None,
            false => Some(RatioProbe::new(model)?),
        };
        let dt = match dt_us {
            Some(dt) => dt,
            None => TimeScales::new(model)?.default_dt_us(),
        };
        lanes.load(lane, model, dt)?;
        let last_step = hertzchain_integrate::fixed_steps(cfg.t_end_us, dt)?;
        let range = model.driven().then(|| RangeGuard::new(chain));
        if let Some(g) = &range {
            lanes.watch_range(lane, g.limits_mm());
        }
        Ok(InFlight {
            job,
            probe,
            maxima: (cfg.maxima && chain.len() >= 2).then(|| MaxProbe::new(chain)),
            transmission: TransmissionProbe::new(model, cfg.t_end_us),
            range,
            stop_when_known: crate::run::stops_when_known(model, cfg),
            last_step,
            chain_len: chain.len(),
            t_in_j: chain.initial_kinetic_energy_j(),
            lossy: model.table().lossy(),
        })
    }
}

/// What the probes of a lane made of its state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Seen {
    /// Some ratio is not known yet (or the chain has none).
    Going,
    /// The first peaks are known.
    Known,
    /// A driven chain left the contact law's range (the run ends in an error).
    OutOfRange,
}

/// The error of `f`'s run, whose range guard saw a breach.
pub(super) fn out_of_range(model: &Model, f: &InFlight) -> Error {
    let b = f
        .range
        .as_ref()
        .and_then(RangeGuard::breach)
        .expect("a breach was seen");
    crate::run::out_of_range(model.chain(), b)
}

/// Shows the probes of `f` the state of `lane`, as [`crate::run`]'s do;
/// `may_breach`: whether the lane's overlaps may be out of range (false:
/// [`VerletLanes::beyond_range`] found every one within it, so the range
/// guard would not find one either).
pub(super) fn observe(lanes: &VerletLanes, lane: usize, f: &mut InFlight, may_breach: bool) -> Seen {
    let t = lanes.t_us(lane);
    if may_breach
        && let Some(g) = &mut f.range
        && g.check(t, |c| lanes.overlap(lane, c))
    {
        return Seen::OutOfRange;
    }
    if let Some(m) = &mut f.maxima {
        let c = m.contacts();
        let forces = c.map(|c| lanes.contact_force(lane, c));
        m.push(t, forces, lanes.velocity(lane, m.last_grain()));
    }
    if let Some(tr) = &mut f.transmission {
        let (far, drive) = tr.contacts();
        tr.push_step(
            lanes.steps(lane),
            t,
            lanes.contact_force(lane, far),
            lanes.contact_force(lane, drive),
        );
    }
    let Some(probe) = &mut f.probe else {
        return Seen::Known;
    };
    let (c_in, c_out) = probe.contacts();
    let last = probe.last_grain();
    // (A contact whose peaks are known is not read any more.)
    let (want_in, want_out) = probe.wants_contacts();
    let sample = |want: bool, c: usize| {
        if want {
            contact(lanes, lane, c)
        } else {
            ContactSample::default()
        }
    };
    let known = probe.push_step(
        t,
        lanes.drive_power(lane),
        lanes.velocity(lane, last),
        lanes.acceleration(lane, last),
        sample(want_in, c_in),
        sample(want_out, c_out),
    );
    if known { Seen::Known } else { Seen::Going }
}

/// Contact `c` of `lane` as the probe reads it. Lanes hold no contact (a
/// chain that would is rerun on the scalar integrator).
#[inline(always)]
fn contact(lanes: &VerletLanes, lane: usize, c: usize) -> ContactSample {
    ContactSample {
        overlap_mm: lanes.overlap(lane, c),
        rate: lanes.overlap_rate(lane, c),
        force_kn: lanes.contact_force(lane, c),
        held: false,
    }
}

pub(super) fn outcome(
    lanes: &VerletLanes,
    lane: usize,
    f: &InFlight,
    reason: crate::Stop,
    dt_us: Option<f64>,
) -> RunOutcome {
    let r = f.probe.as_ref();
    let (t_out, f_in, f_out) = (
        r.and_then(|r| r.t_out()),
        r.and_then(|r| r.f_in()),
        r.and_then(|r| r.f_out()),
    );
    let compression = r.and_then(|r| r.f_out_compression());
    RunOutcome {
        t_n: crate::Ratio {
            value: r.and_then(|r| r.t_n()),
            time_us: t_out.map(|p| p.t_us),
            flag: r.and_then(|r| r.t_n_flag()),
            err: None,
        },
        f_n: crate::Ratio {
            value: r.and_then(|r| r.f_n()),
            time_us: f_out.map(|p| p.t_us),
            flag: r.and_then(|r| r.f_n_flag()),
            err: None,
        },
        t_in_j: r.map_or(f.t_in_j, |r| r.input_energy_j()),
        t_out_j: t_out.map(|p| p.value),
        f_in_kn: f_in.map(|p| p.value),
        f_out_kn: f_out.map(|p| p.value),
        f_in_time_us: f_in.map(|p| p.t_us),
        f_out_compression_kn: compression.map(|p| p.value),
        f_out_compression_time_us: compression.map(|p| p.t_us),
        f_n_compression: r.and_then(|r| r.f_n_compression()),
        dt_us: lanes.dt_us(lane),
        steps: lanes.steps(lane),
        integrator: hertzchain_integrate::Method::Verlet { dt_us },
        stopped_at_us: lanes.t_us(lane),
        events: None,
        rejected_steps: None,
        // A lane that met a contact the scalar step might hold was rerun
        // there; every other lane held none.
        slide_events: Some(0),
        held_unsolved: None,
        error_basis: None,
        rtol_used: None,
        stop_reason: reason,
        grains: f.chain_len,
        energy: None,
        transmission: f.transmission.as_ref().and_then(|t| t.result()),
        maxima: f
            .maxima
            .as_ref()
            .map(|m| m.result(r.map_or(f.t_in_j, |r| r.total_input_energy_j()))),
        wave: None,
        restitution: None,
        series: None,
    }
}
