//! Hard-sphere analytics: the independent-collision model of Doney & Sen
//! (2005), Sec. III, and an event-driven hard-sphere chain to test it.
//!
//! One collision of a moving grain m_i with a resting m_{i+1}, restitution e,
//! mass ratio μ = m_{i+1}/m_i, gives v'_{i+1}/v_i = (1 + e)/(1 + μ) and passes
//! on the fraction μ (1 + e)² / (1 + μ)² of the kinetic energy. N − 1 such
//! collisions in a row give T_N. With μ = (1 − q)³ and e = 1 this is Eq. (12);
//! Eq. (15) writes the loss as E_L, which is related to e by
//!
//! ```text
//! E_L = μ (1 − e)      (so 0 ≤ E_L ≤ μ for 0 ≤ e ≤ 1),
//! ```
//!
//! obtained by equating Eq. (15)'s velocity ratio (2μ − E_L)/(μ(1 + μ)) with
//! (1 + e)/(1 + μ). For an isolated Hertz contact with the loss law of
//! Eq. (5), e = √(1 − ω) exactly.
//!
//! # References
//!
//! Doney & Sen, Phys. Rev. E 72, 041304 (2005), Eqs. (6)–(15), Figs. 8–9;
//! D. T. Wu, Physica A 315, 194 (2002).

mod event;

pub use event::{Arrival, HardChain, Outcome};

/// Why a hard-sphere computation was refused or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    InvalidValue {
        /// Parameter.
        name: String,
        /// Rejected value.
        value: f64,
        /// What is allowed.
        allowed: String,
    },
    /// Too few grains.
    #[error("grains = {grains} is not allowed: a chain needs at least 2 grains")]
    TooFewGrains {
        /// Grains given.
        grains: usize,
    },
    /// Collisions accumulate in finite time (inelastic collapse).
    #[error(
        "inelastic collapse at t = {t_us:e} µs: {collisions} collisions without time advancing \
         around grains {first}–{last} (grains that touch, with e < 1 or between two walls, \
         collide without end in zero time); the hard-sphere chain cannot continue past it: \
         add gaps or stop at the first arrival"
    )]
    InelasticCollapse {
        /// Time of the collapse, µs.
        t_us: f64,
        /// Collisions counted in the cluster.
        collisions: u64,
        /// First grain of the collapsing cluster (from 1).
        first: usize,
        /// Last grain of the collapsing cluster (from 1).
        last: usize,
    },
}

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

fn check_grains(n: usize) -> Result<()> {
    if n < 2 {
        Err(Error::TooFewGrains { grains: n })
    } else {
        Ok(())
    }
}

fn check_e(e: f64, name: &str) -> Result<()> {
    if (0.0..=1.0).contains(&e) {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            name: name.into(),
            value: e,
            allowed: "a coefficient of restitution lies in 0 ≤ e ≤ 1".into(),
        })
    }
}

/// Energy passed on by one collision: μ (1 + e)² / (1 + μ)², μ = m_{i+1}/m_i.
pub fn transfer_factor(mass_ratio: f64, e: f64) -> f64 {
    mass_ratio * (1.0 + e) * (1.0 + e) / ((1.0 + mass_ratio) * (1.0 + mass_ratio))
}

/// T_N of the independent-collision model for any masses (grain 1 struck)
/// and one restitution coefficient per contact (`e.len() == masses.len() − 1`).
pub fn independent_collisions(masses: &[f64], e: &[f64]) -> Result<f64> {
    check_grains(masses.len())?;
    if e.len() != masses.len() - 1 {
        return Err(Error::InvalidValue {
            name: "number of restitution coefficients".into(),
            value: e.len() as f64,
            allowed: format!("one per contact: {}", masses.len() - 1),
        });
    }
    for (i, m) in masses.iter().enumerate() {
        if !(m.is_finite() && *m > 0.0) {
            return Err(Error::InvalidValue {
                name: format!("mass of grain {}", i + 1),
                value: *m,
                allowed: "masses must be finite and > 0".into(),
            });
        }
    }
    let mut t = 1.0;
    for (w, &ei) in masses.windows(2).zip(e) {
        check_e(ei, "e")?;
        t *= transfer_factor(w[1] / w[0], ei);
    }
    Ok(t)
}

fn check_q(q: f64, inverse: bool) -> Result<()> {
    let ok = if inverse {
        q.is_finite() && q >= 0.0
    } else {
        (0.0..1.0).contains(&q)
    };
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidValue {
            name: "taper".into(),
            value: q,
            allowed: if inverse {
                "an inverse chain needs q ≥ 0"
            } else {
                "a tapered chain needs 0 ≤ q < 1"
            }
            .into(),
        })
    }
}

/// Eq. (12): lossless tapered chain, T_N = {4(1−q)³ / [1 + (1−q)³]²}^{N−1}.
pub fn eq12(grains: usize, q: f64) -> Result<f64> {
    eq15(grains, q, 0.0)
}

/// Eq. (15): lossy tapered chain,
/// T_N = {[2(1−q)³ − E_L]² / ((1−q)³ [1 + (1−q)³]²)}^{N−1}.
/// Allowed: N ≥ 2, 0 ≤ q < 1, 0 ≤ E_L ≤ (1−q)³ (e ≥ 0).
pub fn eq15(grains: usize, q: f64, e_l: f64) -> Result<f64> {
    check_q(q, false)?;
    lossy(grains, 1.0 - q, e_l)
}

/// The inverse chain (Fig. 9): the impulse enters the small end and
/// r_{i+1} = (1 + q) r_i; Eq. (15) with ε = 1 + q.
pub fn inverse(grains: usize, q: f64, e_l: f64) -> Result<f64> {
    check_q(q, true)?;
    lossy(grains, 1.0 + q, e_l)
}

fn lossy(grains: usize, eps: f64, e_l: f64) -> Result<f64> {
    check_grains(grains)?;
    let mu = eps * eps * eps;
    if !(e_l >= 0.0 && e_l <= mu) {
        return Err(Error::InvalidValue {
            name: "loss E_L".into(),
            value: e_l,
            allowed: format!("0 ≤ E_L ≤ ε³ = {mu} (E_L = ε³ (1 − e) with 0 ≤ e ≤ 1)"),
        });
    }
    let one = (2.0 * mu - e_l).powi(2) / (mu * (1.0 + mu) * (1.0 + mu));
    Ok(one.powi(grains as i32 - 1))
}

/// E_L of Eq. (15) for restitution e at mass ratio μ: E_L = μ (1 − e).
pub fn e_l_from_restitution(mass_ratio: f64, e: f64) -> f64 {
    mass_ratio * (1.0 - e)
}

/// The restitution of an isolated Hertz contact with the loss of Eq. (5):
/// e = √(1 − ω).
pub fn restitution_from_omega(omega: f64) -> f64 {
    (1.0 - omega).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300)
    }

    #[test]
    fn eq12_by_hand() {
        // q = 0.1: ε³ = 0.729, one collision passes 4·0.729/1.729² = 0.975437...
        let one = 4.0 * 0.729 / (1.729f64 * 1.729);
        assert!(close(eq12(2, 0.1).unwrap(), one, 1e-14));
        assert!(close(eq12(11, 0.1).unwrap(), one.powi(10), 1e-13));
        // q = 0.2: ε³ = 0.512 → 2.048 / 1.512² = 0.895833...
        assert!(close(eq12(2, 0.2).unwrap(), 2.048 / (1.512f64 * 1.512), 1e-14));
    }

    #[test]
    fn eq15_by_hand_and_limits() {
        // q = 0.1, E_L = 0.05: (1.458 − 0.05)² / (0.729 · 1.729²).
        let one = (1.458f64 - 0.05).powi(2) / (0.729 * 1.729 * 1.729);
        assert!(close(eq15(3, 0.1, 0.05).unwrap(), one * one, 1e-13));
        for (n, q) in [(3, 0.0), (10, 0.05), (25, 0.2)] {
            assert!(close(eq15(n, q, 0.0).unwrap(), eq12(n, q).unwrap(), 1e-15));
        }
        for n in [2, 5, 25] {
            assert_eq!(eq12(n, 0.0).unwrap(), 1.0);
        }
    }

    #[test]
    fn e_l_is_mu_times_one_minus_e() {
        // Eq. (15) with E_L = μ(1 − e) equals the independent-collision product
        // with restitution e, for tapered and inverse chains.
        for &(q, e) in &[(0.1, 0.9), (0.05, 0.5), (0.2, 1.0), (0.0, 0.7)] {
            let mu: f64 = (1.0 - q) * (1.0 - q) * (1.0 - q);
            let masses: Vec<f64> = (0..8).map(|i| mu.powi(i)).collect();
            let product = independent_collisions(&masses, &[e; 7]).unwrap();
            let closed = eq15(8, q, e_l_from_restitution(mu, e)).unwrap();
            assert!(close(closed, product, 1e-12), "q = {q}, e = {e}");
            let mu_inv: f64 = (1.0 + q).powi(3);
            let masses: Vec<f64> = (0..8).map(|i| mu_inv.powi(i)).collect();
            let product = independent_collisions(&masses, &[e; 7]).unwrap();
            let closed = inverse(8, q, e_l_from_restitution(mu_inv, e)).unwrap();
            assert!(close(closed, product, 1e-12), "inverse q = {q}, e = {e}");
        }
        assert!(close(restitution_from_omega(0.19), 0.9, 1e-15));
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(matches!(eq12(1, 0.1), Err(Error::TooFewGrains { .. })));
        assert!(eq12(5, 1.0).is_err());
        assert!(eq12(5, -0.1).is_err());
        assert!(inverse(5, -0.1, 0.0).is_err());
        assert!(eq15(5, 0.1, -0.01).is_err());
        assert!(eq15(5, 0.1, 0.8).is_err());
        assert!(independent_collisions(&[1.0, 0.5], &[1.1]).is_err());
        assert!(independent_collisions(&[1.0, 0.5], &[-0.1]).is_err());
        assert!(independent_collisions(&[1.0], &[]).is_err());
        let e = eq15(5, 0.1, 0.8).unwrap_err().to_string();
        assert!(e.contains("E_L = 0.8") && e.contains("0 ≤ E_L"), "{e}");
    }
}
