//! The drive's clock: the walls' states and the prescribed accelerations at
//! the time of the state being evaluated (moving walls and external forces).

use super::Rk45;

impl<'c> Rk45<'c> {
    /// Sets the drive to time `t` (`left`: its left limit, for a state at
    /// the end of a step): the walls and the prescribed accelerations that
    /// the force and acceleration evaluations of a state at `t` use. A
    /// no-op without a drive.
    #[inline]
    pub(super) fn clock(&mut self, t: f64, left: bool) {
        if self.driver.is_some() {
            self.set_drive_time(t, left);
        }
    }

    /// [`Self::clock`]'s work, kept out of line so that undriven chains'
    /// step loops stay tight (docs/speed.md, "Code shaped by a
    /// measurement").
    #[cold]
    #[inline(never)]
    pub(super) fn set_drive_time(&mut self, t: f64, left: bool) {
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
    pub(super) fn driven_accel(&self, p: usize) -> f64 {
        if self.drive_acc.is_empty() {
            0.0
        } else {
            self.drive_acc[p]
        }
    }
}
