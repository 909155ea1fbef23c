//! What the occupied lanes of a batch hold, which [`VerletLanes::step`]
//! chooses its pass by: worked out once after a lane is loaded or cleared,
//! not at every step.

use super::{LANES, VerletLanes};

/// What the occupied lanes of a batch hold: what [`VerletLanes::step`]
/// chooses its pass by (they change only when a lane is loaded or
/// cleared).
#[derive(Clone, Copy, Debug)]
pub(super) struct Mix {
    /// No lane is lossy.
    pub(super) elastic: bool,
    /// A lane is under drag.
    pub(super) drag: bool,
    /// A lane has a body force or a drag.
    pub(super) body_force: bool,
    /// A lane's law is not Hertz.
    pub(super) law: bool,
    /// A lane has a dashpot.
    pub(super) dashpot: bool,
    /// A lane has a drive.
    pub(super) drive: bool,
}

impl Mix {
    /// The mix of `s`'s occupied lanes.
    pub(super) fn of(s: &VerletLanes) -> Mix {
        let occupied = |l: usize| s.grains[l] > 0;
        let drag = (0..LANES).any(|l| occupied(l) && s.drag_rows[1][l] != 0.0);
        Mix {
            // Without loss in any lane the blended force is the plain Hertz
            // force (keep = 1), so the cheaper elastic pass gives the same bits.
            elastic: !(0..LANES).any(|l| occupied(l) && s.lossy[l]),
            drag,
            body_force: (0..LANES).any(|l| occupied(l) && s.g[l] != 0.0) || drag,
            law: (0..LANES).any(|l| occupied(l) && !s.law[l].is_hertz()),
            dashpot: s.dashpot.any(),
            drive: s.drive.any(),
        }
    }
}
