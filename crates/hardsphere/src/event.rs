//! `HardChain`: an event-driven hard-sphere chain with walls, gaps and
//! restitution, which detects inelastic collapse.

use crate::{Error, Result, check_e, check_grains};

/// The first collision that sets the last grain moving.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arrival {
    /// Time, µs.
    pub t_us: f64,
    /// Kinetic energy of the last grain just after it, over the initial
    /// kinetic energy.
    pub t_n: f64,
    /// Collisions up to and including it.
    pub collisions: u64,
}

/// One processed collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Time, µs.
    pub t_us: f64,
    /// Contact 0…N (0 and N are the walls).
    pub contact: usize,
    /// Whether a wall was involved.
    pub wall: bool,
}

/// What a run to an end time did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Collisions processed (wall hits included).
    pub collisions: u64,
    /// Wall hits.
    pub wall_hits: u64,
    /// Time reached, µs.
    pub t_us: f64,
    /// The first arrival at the last grain, if it happened.
    pub first_arrival: Option<Arrival>,
}

/// An event-driven chain of hard spheres: free flight between exact binary
/// collisions processed in time order, restitution e at every contact
/// (walls included).
///
/// Contacts are numbered 0…N like the Hertz chain's (0 = left wall). Gaps
/// may be zero (touching grains, as in the paper); collisions at the same
/// instant are processed front first (highest contact first), which is the
/// order of the independent-collision model, so the first arrival at the
/// last grain equals the product of one-collision transfers exactly.
#[derive(Clone, Debug)]
pub struct HardChain {
    mass: Vec<f64>,
    v: Vec<f64>,
    /// Separation at each contact (≥ 0), mm; unused for absent walls.
    sep: Vec<f64>,
    e: f64,
    left_wall: bool,
    right_wall: bool,
    t_us: f64,
    t_in: f64,
    collisions: u64,
    wall_hits: u64,
    first_arrival: Option<Arrival>,
}

/// Events at one instant before the chain is declared collapsed, per grain².
const COLLAPSE_EVENTS_PER_N2: u64 = 1000;

impl HardChain {
    /// A chain of `masses` (mg) with initial velocities `v0` (mm/µs) and
    /// gaps `gaps_mm` (N + 1 entries, contacts 0…N; entries of absent walls
    /// are ignored).
    pub fn new(
        masses: Vec<f64>,
        v0: Vec<f64>,
        gaps_mm: Vec<f64>,
        e: f64,
        left_wall: bool,
        right_wall: bool,
    ) -> Result<Self> {
        let n = masses.len();
        check_grains(n)?;
        check_e(e, "e")?;
        let bad = |name: String, value: f64, allowed: &str| Error::InvalidValue {
            name,
            value,
            allowed: allowed.into(),
        };
        if v0.len() != n || gaps_mm.len() != n + 1 {
            return Err(bad(
                "length of v0 or gaps".into(),
                v0.len() as f64,
                "one velocity per grain, N + 1 gaps",
            ));
        }
        for (i, m) in masses.iter().enumerate() {
            if !(m.is_finite() && *m > 0.0) {
                return Err(bad(
                    format!("mass of grain {}", i + 1),
                    *m,
                    "masses must be finite and > 0",
                ));
            }
        }
        for (i, g) in gaps_mm.iter().enumerate() {
            if !(g.is_finite() && *g >= 0.0) {
                return Err(bad(format!("gap at contact {i}"), *g, "gaps must be finite and ≥ 0"));
            }
        }
        let t_in = masses.iter().zip(&v0).map(|(m, v)| 0.5 * m * v * v).sum();
        Ok(HardChain {
            mass: masses,
            v: v0,
            sep: gaps_mm,
            e,
            left_wall,
            right_wall,
            t_us: 0.0,
            t_in,
            collisions: 0,
            wall_hits: 0,
            first_arrival: None,
        })
    }

    /// The paper's touching chain between walls: masses (1 ∓ q)^{3i}
    /// (tapered, or inverse with `inverse`), grain 1 at unit speed.
    pub fn geometric(grains: usize, q: f64, e: f64, inverse: bool) -> Result<Self> {
        check_grains(grains)?;
        let ratio = if inverse { 1.0 + q } else { 1.0 - q };
        if !(ratio.is_finite() && ratio > 0.0 && q >= 0.0) {
            return Err(Error::InvalidValue {
                name: "taper".into(),
                value: q,
                allowed: if inverse { "q ≥ 0" } else { "0 ≤ q < 1" }.into(),
            });
        }
        let mu = ratio.powi(3);
        let masses = (0..grains).map(|i| mu.powi(i as i32)).collect();
        let mut v0 = vec![0.0; grains];
        v0[0] = 1.0;
        HardChain::new(masses, v0, vec![0.0; grains + 1], e, true, true)
    }

    /// Velocities, mm/µs.
    pub fn velocities(&self) -> &[f64] {
        &self.v
    }
    /// Current time, µs.
    pub fn t_us(&self) -> f64 {
        self.t_us
    }
    /// Total kinetic energy, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.mass.iter().zip(&self.v).map(|(m, v)| 0.5 * m * v * v).sum()
    }
    /// Total momentum, mg·mm/µs.
    pub fn momentum(&self) -> f64 {
        self.mass.iter().zip(&self.v).map(|(m, v)| m * v).sum()
    }
    /// The first arrival at the last grain, once it happened.
    pub fn first_arrival(&self) -> Option<Arrival> {
        self.first_arrival
    }

    fn closing_speed(&self, c: usize) -> Option<f64> {
        let n = self.mass.len();
        match c {
            0 if self.left_wall => Some(-self.v[0]),
            0 => None,
            c if c == n && self.right_wall => Some(self.v[n - 1]),
            c if c == n => None,
            c => Some(self.v[c - 1] - self.v[c]),
        }
    }

    /// The next collision: (time from now, contact), front first on ties.
    fn next(&self) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for c in (0..self.sep.len()).rev() {
            if let Some(w) = self.closing_speed(c)
                && w > 0.0
            {
                let dt = self.sep[c] / w;
                if best.is_none_or(|(b, _)| dt < b) {
                    best = Some((dt, c));
                }
            }
        }
        best
    }

    /// Processes the next collision if it happens by `t_end_us`.
    pub fn step(&mut self, t_end_us: f64) -> Option<Collision> {
        let (dt, c) = self.next()?;
        if self.t_us + dt > t_end_us {
            self.advance(t_end_us - self.t_us);
            self.t_us = t_end_us;
            return None;
        }
        self.advance(dt);
        self.t_us += dt;
        self.sep[c] = 0.0;
        let n = self.mass.len();
        let wall = c == 0 || c == n;
        if wall {
            let i = if c == 0 { 0 } else { n - 1 };
            self.v[i] *= -self.e;
            self.wall_hits += 1;
        } else {
            let (i, j) = (c - 1, c);
            let (mi, mj) = (self.mass[i], self.mass[j]);
            let (vi, vj) = (self.v[i], self.v[j]);
            let p = mi * vi + mj * vj;
            let w = vi - vj;
            self.v[i] = (p - mj * self.e * w) / (mi + mj);
            self.v[j] = (p + mi * self.e * w) / (mi + mj);
        }
        self.collisions += 1;
        if c == n - 1 && self.first_arrival.is_none() {
            let m = self.mass[n - 1];
            let v = self.v[n - 1];
            self.first_arrival = Some(Arrival {
                t_us: self.t_us,
                t_n: 0.5 * m * v * v / self.t_in,
                collisions: self.collisions,
            });
        }
        Some(Collision {
            t_us: self.t_us,
            contact: c,
            wall,
        })
    }

    fn advance(&mut self, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        for c in 0..self.sep.len() {
            if let Some(w) = self.closing_speed(c) {
                self.sep[c] = (self.sep[c] - w * dt).max(0.0);
            }
        }
    }

    /// Runs to `t_end_us`, or stops with [`Error::InelasticCollapse`] when
    /// collisions pile up at one instant.
    pub fn run(&mut self, t_end_us: f64) -> Result<Outcome> {
        self.run_until(t_end_us, false)
    }

    /// Runs until the pulse first sets the last grain moving and returns
    /// that arrival.
    pub fn run_to_first_arrival(&mut self) -> Result<Option<Arrival>> {
        self.run_until(f64::INFINITY, true)?;
        Ok(self.first_arrival)
    }

    fn run_until(&mut self, t_end_us: f64, stop_at_arrival: bool) -> Result<Outcome> {
        let n = self.mass.len() as u64;
        let limit = COLLAPSE_EVENTS_PER_N2 * n * n + 10_000;
        let mut streak = 0u64;
        let (mut lo, mut hi) = (usize::MAX, 0usize);
        let mut last_t = self.t_us;
        while let Some(c) = self.step(t_end_us) {
            if c.t_us - last_t <= 1e-14 * c.t_us.abs() {
                streak += 1;
                lo = lo.min(c.contact);
                hi = hi.max(c.contact);
                if streak > limit {
                    return Err(Error::InelasticCollapse {
                        t_us: c.t_us,
                        collisions: streak,
                        first: lo.max(1),
                        last: hi.min(self.mass.len()),
                    });
                }
            } else {
                streak = 0;
                (lo, hi) = (usize::MAX, 0);
            }
            last_t = c.t_us;
            if stop_at_arrival && self.first_arrival.is_some() {
                break;
            }
        }
        Ok(Outcome {
            collisions: self.collisions,
            wall_hits: self.wall_hits,
            t_us: self.t_us,
            first_arrival: self.first_arrival,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{eq12, eq15, independent_collisions, inverse};

    #[test]
    fn first_arrival_is_eq12_exactly() {
        for (n, q) in [(3, 0.0), (10, 0.05), (20, 0.1), (25, 0.2)] {
            let mut c = HardChain::geometric(n, q, 1.0, false).unwrap();
            let a = c.run_to_first_arrival().unwrap().unwrap();
            let want = eq12(n, q).unwrap();
            assert!(
                (a.t_n - want).abs() <= 1e-13 * want,
                "N = {n}, q = {q}: {} vs {want}",
                a.t_n
            );
            assert_eq!(a.collisions, n as u64 - 1);
        }
    }

    #[test]
    fn first_arrival_is_the_product_with_losses() {
        for (n, q, e) in [(8, 0.1, 0.9), (15, 0.05, 0.95)] {
            let mu: f64 = (1.0 - q) * (1.0 - q) * (1.0 - q);
            let mut c = HardChain::geometric(n, q, e, false).unwrap();
            let a = c.run_to_first_arrival().unwrap().unwrap();
            let masses: Vec<f64> = (0..n).map(|i| mu.powi(i as i32)).collect();
            let want = independent_collisions(&masses, &vec![e; n - 1]).unwrap();
            assert!((a.t_n - want).abs() <= 1e-13 * want);
            let closed = eq15(n, q, mu * (1.0 - e)).unwrap();
            assert!((a.t_n - closed).abs() <= 1e-12 * closed);
        }
        let mut c = HardChain::geometric(12, 0.1, 1.0, true).unwrap();
        let a = c.run_to_first_arrival().unwrap().unwrap();
        let want = inverse(12, 0.1, 0.0).unwrap();
        assert!((a.t_n - want).abs() <= 1e-13 * want);
    }

    #[test]
    fn elastic_chain_conserves_energy_and_momentum_between_wall_hits() {
        // Gaps make the collisions happen at distinct times.
        let masses = vec![1.0, 0.7, 0.5, 0.3, 0.2];
        let gaps = vec![0.0, 0.1, 0.05, 0.2, 0.01, 0.3];
        let mut c = HardChain::new(masses, vec![1.0, 0.0, 0.0, 0.0, -0.5], gaps, 1.0, true, true).unwrap();
        let (e0, mut p) = (c.kinetic_energy(), c.momentum());
        let mut walls = 0;
        for _ in 0..2000 {
            let Some(ev) = c.step(1e6) else { break };
            assert!((c.kinetic_energy() - e0).abs() < 1e-12 * e0);
            if ev.wall {
                walls += 1;
            } else {
                assert!(
                    (c.momentum() - p).abs() < 1e-12,
                    "momentum changed at a grain collision"
                );
            }
            p = c.momentum();
        }
        assert!(walls > 10, "the chain keeps bouncing between the walls");
        assert!(c.t_us() > 0.0);
    }

    #[test]
    fn inelastic_collapse_is_detected() {
        // Touching, nearly equal grains with e < 1 re-collide without end at t = 0.
        let mut c = HardChain::geometric(6, 0.0, 0.5, false).unwrap();
        let err = c.run(10.0).unwrap_err();
        assert!(matches!(err, Error::InelasticCollapse { .. }), "{err}");
        assert!(err.to_string().contains("inelastic collapse"));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(HardChain::geometric(1, 0.1, 1.0, false).is_err());
        assert!(HardChain::geometric(5, 1.0, 1.0, false).is_err());
        assert!(HardChain::geometric(5, 0.1, 1.5, false).is_err());
        assert!(HardChain::new(vec![1.0, 1.0], vec![1.0, 0.0], vec![0.0, -1.0, 0.0], 1.0, true, true).is_err());
    }
}
