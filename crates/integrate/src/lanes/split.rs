//! The split step: lanes of which some need work between a step's phases
//! (a dashpot, a drive, a force exponent other than 3/2) run the phases one
//! by one over flat rows, in the scalar loop's order, with each lane's
//! extra work between them.

use super::VerletLanes;
use super::kernels::{
    ElasticForces, ExactForces, ForcePass, force_pass, kick, kick_body_force, kick_drift, kick_loaded, near_any,
};
use super::law::{LawElasticForces, LawExactForces};

/// One step of lanes of which some need work between the step's phases (a
/// dashpot, a drive), in the scalar loop's order: kick–drift, the driven
/// walls and forces, predicted rates, the force pass `P`, the dashpots,
/// the sliding test where a lane is lossy (on the forces the scalar
/// held-contact solve sees), the kick (with a body force, drag or drive
/// where a lane has one), the close shares, then the walls' velocities and
/// the drives' power.
#[inline(always)]
pub(super) fn step_split<P: ForcePass>(s: &mut VerletLanes, m: usize, body_force: bool, lossy: bool) {
    let (dashpot, drive) = (s.dashpot.any(), s.drive.any());
    if drive {
        s.drive_save_walls();
    }
    kick_drift(s, m);
    if drive {
        s.drive_walls();
    }
    if dashpot {
        s.predict_rates(m);
    }
    force_pass::<P>(s, m);
    if dashpot {
        s.add_dashpots(m);
    }
    if lossy && near_any(s, m) {
        s.detect_sliding(m);
    }
    if drive {
        kick_loaded::<true>(s, m);
    } else if body_force {
        kick_body_force(s, m);
    } else {
        kick(s, m);
    }
    if dashpot && s.dashpot.any_extra() {
        s.split_close_extra(m);
    }
    if drive {
        s.drive_after();
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn step_split_avx2(s: &mut VerletLanes, m: usize, body_force: bool, elastic: bool, law: bool) {
    match (elastic, law) {
        (true, false) => step_split::<ElasticForces>(s, m, body_force, false),
        (false, false) => step_split::<ExactForces>(s, m, body_force, true),
        (true, true) => step_split::<LawElasticForces>(s, m, body_force, false),
        (false, true) => step_split::<LawExactForces>(s, m, body_force, true),
    }
}
