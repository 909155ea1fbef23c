//! What observers see: the padded arrays of a step's end and of its
//! substeps (the dense output), the few-contact substep plan, the view.

use super::{Branch, Rk45, dense_at};
use crate::{Reads, StepView};

/// Observers see each step at this many equal parts (dense output).
pub(super) const SUBSTEPS: usize = 4;

/// The part of a substep's state that the observers read
/// ([`Rk45::substep_plan`]).
pub(super) struct SubstepPlan {
    /// Contacts whose overlap, rate, force and mode are read.
    contacts: Vec<usize>,
    /// Grains on either side of them (displacement and velocity).
    grains: Vec<usize>,
    /// Grains whose two contacts are both read (acceleration).
    accel: Vec<usize>,
}

impl<'c> Rk45<'c> {
    pub(super) fn fill_view(&mut self) {
        let n = self.n;
        let (y, a) = (&self.y[..2 * n], &self.k[0].as_slice()[n..2 * n]);
        self.u_p[1..=n].copy_from_slice(&y[..n]);
        self.v_p[1..=n].copy_from_slice(&y[n..]);
        self.a_p[1..=n].copy_from_slice(a);
        self.pad_walls();
    }

    /// What the substeps fill for observers that read `reads`: `None`, the
    /// whole state (also with a drive, a dashpot or the smooth loss switch,
    /// whose forces this path does not form).
    pub(super) fn substep_plan(&self, reads: Reads) -> Option<SubstepPlan> {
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
    #[inline(always)]
    pub(super) fn fill_sparse(&mut self, th: f64, plan: &SubstepPlan) {
        let n = self.n;
        // (Past the window's edge contact and the grain after it every
        // value is +0 and already in place; the lists are sorted.)
        let w = self.window.live;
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
    pub(super) fn fill_padded(&mut self) {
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
    pub(super) fn pad_walls(&mut self) {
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

    pub(super) fn view(&self) -> StepView<'_> {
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
}
