//! `MaxProbe`: the largest value over a run of each contact force, grain
//! speed and the far wall's force (a design search's objectives).

use super::ratio::ratio;
use hertzchain_core::Chain;
use hertzchain_integrate::{Flow, Observer, StepView};
use serde::{Deserialize, Serialize};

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

impl MaxProbe {
    /// The contacts whose forces [`Self::push`] takes: 1, N − 1 and N.
    pub fn contacts(&self) -> [usize; 3] {
        [1, self.n - 1, self.n]
    }

    /// Grain N − 1 (from 0), whose velocity [`Self::push`] takes.
    pub fn last_grain(&self) -> usize {
        self.n - 1
    }

    /// One state: at `t_us`, the forces of [`Self::contacts`] (kN) and the
    /// last grain's velocity (mm/µs).
    pub fn push(&mut self, t_us: f64, f: [f64; 3], v: f64) {
        if !self.seen {
            self.f0 = f;
            self.seen = true;
        }
        let vals = [
            f[0] - self.f0[0],
            f[1] - self.f0[1],
            f[2] - self.f0[2],
            0.5 * self.mass_last_mg * v * v,
        ];
        for (m, x) in self.max.iter_mut().zip(vals) {
            if x > m.0 {
                *m = (x, t_us);
            }
        }
    }
}

impl Observer for MaxProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let c = self.contacts();
        let f = [
            s.contact_force_kn(c[0]),
            s.contact_force_kn(c[1]),
            s.contact_force_kn(c[2]),
        ];
        self.push(s.t_us, f, s.velocity_mm_per_us(self.last_grain()));
        Flow::Continue
    }
}
