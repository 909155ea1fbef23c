//! `ContactTable`: per-contact constants computed once (prefactors, loss
//! factors, gaps, dashpots) and the whole-chain force routines.

use hertzchain_core::{Chain, ContactEnds, End, pair_d_coef};

use crate::{BinaryCollision, ContactLaw, OPEN_BELOW_MM, blended_force, blended_force_law, contact_force};

/// Per-contact constants of a chain, computed once.
///
/// Contacts are numbered 0…N as in `hertzchain_core`; absent contacts (free
/// ends) have `k = 0` and so carry no force. Displacement and velocity
/// arrays passed to [`ContactTable::forces`] are *padded*: length N + 2, with
/// the left wall at index 0, grain i (0-based) at index i + 1 and the right
/// wall at index N + 1; walls never move, so their entries stay 0. Contact
/// `c` joins padded bodies `c` and `c + 1`, and its overlap is
/// δ_c = u_c − u_{c+1} − gap_c.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactTable {
    k: Vec<f64>,
    keep: Vec<f64>,
    gap_mm: Vec<f64>,
    mu_mg: Vec<f64>,
    r_eff_mm: Vec<f64>,
    lossy: bool,
    law: ContactLaw,
    dashpot: Option<Dashpot>,
}

/// The dashpot in parallel with every contact (see
/// `hertzchain_core::Dissipation`): γ dδ/dt (viscous) or γ δ^{1/2} dδ/dt
/// (Kuwabara–Kono), while δ > 0, the total force clipped at 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dashpot {
    /// γ, kN·µs/mm (viscous) or kN·µs/mm^{3/2} (Kuwabara–Kono).
    pub gamma: f64,
    /// Kuwabara–Kono (δ^{1/2} factor) rather than viscous.
    pub kuwabara_kono: bool,
}

impl Dashpot {
    /// The total force of a closed contact (δ > 0) whose elastic force
    /// (branch factor included) is `elastic`: elastic + dashpot, never
    /// negative.
    #[inline(always)]
    pub fn total(&self, elastic: f64, delta_mm: f64, rate: f64) -> f64 {
        self.unclipped(elastic, delta_mm, rate).max(0.0)
    }
    /// elastic + dashpot before the clip (negative where the dashpot would
    /// pull).
    #[inline(always)]
    pub fn unclipped(&self, elastic: f64, delta_mm: f64, rate: f64) -> f64 {
        let damp = if self.kuwabara_kono {
            self.gamma * delta_mm.sqrt() * rate
        } else {
            self.gamma * rate
        };
        elastic + damp
    }
}

impl ContactTable {
    /// Starts each contact at overlap `delta0[c]` (a precompression): the
    /// gap becomes −δ0. Only [`crate::Model`] calls it, on a gap-free chain.
    pub(crate) fn preload(&mut self, delta0: &[f64]) {
        for (g, d) in self.gap_mm.iter_mut().zip(delta0) {
            *g -= d;
        }
    }

    /// Hertz stiffness k_c = √R_eff / D_c (F = k δ^{3/2}) per contact,
    /// kN/mm^{3/2}; 0 if absent.
    #[inline]
    pub fn k(&self) -> &[f64] {
        &self.k
    }
    /// Loss factor 1 − ω applied while unloading (Eq. 5), per contact.
    #[inline]
    pub fn keep(&self) -> &[f64] {
        &self.keep
    }
    /// Initial gap per contact, mm (δ = −gap at rest).
    #[inline]
    pub fn gap_mm(&self) -> &[f64] {
        &self.gap_mm
    }
    /// Reduced mass of the two bodies per contact (the grain's mass at a
    /// wall), mg; 0 if absent.
    #[inline]
    pub fn mu_mg(&self) -> &[f64] {
        &self.mu_mg
    }
    /// Effective radius R_i R_j/(R_i + R_j) per contact (R_i at a wall), mm;
    /// 0 if absent.
    #[inline]
    pub fn r_eff_mm(&self) -> &[f64] {
        &self.r_eff_mm
    }
    /// Whether any contact loses energy (ω > 0).
    #[inline]
    pub fn lossy(&self) -> bool {
        self.lossy
    }
    /// The elastic law of every contact.
    #[inline]
    pub fn law(&self) -> ContactLaw {
        self.law
    }
    /// The loading-branch force of contact `c` at overlap `delta_mm`, kN.
    #[inline(always)]
    pub fn loading_force(&self, c: usize, delta_mm: f64) -> f64 {
        self.law.force(self.k[c], delta_mm)
    }

    /// The contact constants of `chain`, unchecked (see [`crate::Model`],
    /// which checks them and keeps them with their chain).
    pub(crate) fn new(chain: &Chain) -> Self {
        let slots = chain.contact_slots();
        let (r, m, mat) = (chain.radius_mm(), chain.mass_mg(), chain.material());
        let mut t = ContactTable {
            k: vec![0.0; slots],
            keep: vec![1.0 - chain.omega(); slots],
            gap_mm: chain.gap_mm().to_vec(),
            mu_mg: vec![0.0; slots],
            r_eff_mm: vec![0.0; slots],
            lossy: chain.omega() > 0.0,
            law: ContactLaw::new(chain.contact().exponent),
            dashpot: chain.dissipation().and_then(|d| {
                d.model.filter(|_| d.gamma > 0.0).map(|m| Dashpot {
                    gamma: d.gamma,
                    kuwabara_kono: m == hertzchain_core::DashpotModel::KuwabaraKono,
                })
            }),
        };
        let k_common = chain.contact().stiffness_kn_per_mm_n;
        let wall_material = |e: End| match e {
            End::Wall { material } => Some(material),
            End::Free => None,
        };
        for c in 0..slots {
            let (r_eff, d, mu) = match chain.contact_ends(c) {
                ContactEnds::Grains(i, j) => (
                    r[i] * r[j] / (r[i] + r[j]),
                    pair_d_coef(&mat[i], &mat[j]),
                    m[i] * m[j] / (m[i] + m[j]),
                ),
                ContactEnds::LeftWall => {
                    let w = wall_material(chain.left()).expect("left wall");
                    (r[0], pair_d_coef(&mat[0], &w), m[0])
                }
                ContactEnds::RightWall => {
                    let n = chain.len() - 1;
                    let w = wall_material(chain.right()).expect("right wall");
                    (r[n], pair_d_coef(&mat[n], &w), m[n])
                }
                ContactEnds::None => continue,
            };
            t.k[c] = k_common.unwrap_or(r_eff.sqrt() / d);
            t.mu_mg[c] = mu;
            t.r_eff_mm[c] = r_eff;
        }
        t
    }

    /// The contacts' dashpot, if the chain has one.
    #[inline]
    pub fn dashpot(&self) -> Option<Dashpot> {
        self.dashpot
    }

    /// Number of contact slots, N + 1.
    pub fn len(&self) -> usize {
        self.k.len()
    }
    /// Always false.
    pub fn is_empty(&self) -> bool {
        self.k.is_empty()
    }

    /// Overlap δ_c of contact `c` from padded displacements, mm.
    #[inline(always)]
    pub fn overlap_mm(&self, c: usize, u: &[f64]) -> f64 {
        u[c] - u[c + 1] - self.gap_mm[c]
    }

    /// The binary collision contact `c` would make at relative speed `speed`.
    /// Returns `None` for an absent contact.
    pub fn binary(&self, c: usize, speed_mm_per_us: f64) -> Option<BinaryCollision> {
        (self.k[c] > 0.0).then(|| BinaryCollision {
            k: self.k[c],
            mu_mg: self.mu_mg[c],
            speed_mm_per_us,
            law: self.law,
        })
    }

    /// Contact forces of the whole chain into `f` (length N + 1, kN) from
    /// padded displacements `u` and padded velocities `v` (the velocities
    /// only decide the loading/unloading branch and are not read when
    /// `LOSSY` is false). `LOSSY = false` is exact only when ω = 0.
    #[inline]
    pub fn forces<const LOSSY: bool>(&self, u: &[f64], v: &[f64], f: &mut [f64]) {
        self.forces_first::<LOSSY>(self.k.len(), u, v, f);
    }

    /// [`Self::forces`] for contacts 0…m−1 only (the active window of a
    /// chain whose later grains are exactly at rest and untouched).
    #[inline]
    pub fn forces_first<const LOSSY: bool>(&self, m: usize, u: &[f64], v: &[f64], f: &mut [f64]) {
        let n = m.min(self.k.len());
        let (k, keep, gap) = (&self.k[..n], &self.keep[..n], &self.gap_mm[..n]);
        let (u0, u1) = (&u[..n], &u[1..n + 1]);
        let f = &mut f[..n];
        if !self.law.is_hertz() {
            let law = self.law;
            for c in 0..n {
                let d = u0[c] - u1[c] - gap[c];
                let fl = if d > OPEN_BELOW_MM { law.force(k[c], d) } else { 0.0 };
                f[c] = if LOSSY && v[c] - v[c + 1] < 0.0 {
                    keep[c] * fl
                } else {
                    fl
                };
            }
            return;
        }
        if LOSSY {
            let (v0, v1) = (&v[..n], &v[1..n + 1]);
            for c in 0..n {
                let d = u0[c] - u1[c] - gap[c];
                f[c] = contact_force(k[c], keep[c], d, v0[c] - v1[c]);
            }
        } else {
            // Branch-free so the loop vectorises: an open contact has d = 0.
            for c in 0..n {
                let d = u0[c] - u1[c] - gap[c];
                let d = if d > OPEN_BELOW_MM { d } else { 0.0 };
                f[c] = k[c] * d * d.sqrt();
            }
        }
    }

    /// Contact forces with the loss branch averaged over the coming step
    /// (see [`contact_force_blended`]): `v` holds padded half-step
    /// velocities v_{n+1/2}, `rate_prev` the overlap rates of the previous
    /// half step (updated in place). The rate is extrapolated linearly over
    /// the kick interval [t_{n+1/2}, t_{n+3/2}] and φ is the part of it on the
    /// loading branch. Keeps velocity Verlet second order at ω > 0.
    #[inline]
    pub fn forces_blended(&self, u: &[f64], v: &[f64], rate_prev: &mut [f64], f: &mut [f64]) {
        self.forces_blended_first(self.k.len(), u, v, rate_prev, f);
    }

    /// [`Self::forces_blended_first`], also marking in `switched` each lossy,
    /// closed contact whose rate dδ/dt changed sign (or is zero) since the
    /// last call, or whose extrapolated rate crosses zero inside the coming
    /// kick interval (the blend is about to unload it in part: where the
    /// neighbours would hold it, it enters the sliding mode now rather than
    /// after a step of partial unloading); returns whether any did. The
    /// forces are the same bits.
    #[inline]
    pub fn forces_blended_first_marked(
        &self,
        m: usize,
        u: &[f64],
        v: &[f64],
        rate_prev: &mut [f64],
        f: &mut [f64],
        switched: &mut [bool],
    ) -> bool {
        let n = m.min(self.k.len());
        let (k, keep, gap) = (&self.k[..n], &self.keep[..n], &self.gap_mm[..n]);
        let (u0, u1, v0, v1) = (&u[..n], &u[1..n + 1], &v[..n], &v[1..n + 1]);
        let (f, rp, sw) = (&mut f[..n], &mut rate_prev[..n], &mut switched[..n]);
        let mut any = false;
        let law = self.law;
        for c in 0..n {
            let d = u0[c] - u1[c] - gap[c];
            let r = v0[c] - v1[c];
            f[c] = if law.is_hertz() {
                blended_force(k[c], keep[c], d, r, rp[c])
            } else {
                blended_force_law(law, k[c], keep[c], d, r, rp[c])
            };
            let crossing = (r > 0.0) & (r + (r - rp[c]) < 0.0);
            let s = ((r * rp[c] <= 0.0) | crossing) & (keep[c] < 1.0) & (d > OPEN_BELOW_MM);
            sw[c] = s;
            any |= s;
            rp[c] = r;
        }
        any
    }

    /// [`Self::forces_blended`] for contacts 0…m−1 only.
    #[inline]
    pub fn forces_blended_first(&self, m: usize, u: &[f64], v: &[f64], rate_prev: &mut [f64], f: &mut [f64]) {
        let n = m.min(self.k.len());
        let (k, keep, gap) = (&self.k[..n], &self.keep[..n], &self.gap_mm[..n]);
        let (u0, u1, v0, v1) = (&u[..n], &u[1..n + 1], &v[..n], &v[1..n + 1]);
        let (f, rp) = (&mut f[..n], &mut rate_prev[..n]);
        let law = self.law;
        for c in 0..n {
            let d = u0[c] - u1[c] - gap[c];
            let r = v0[c] - v1[c];
            f[c] = blended_force_law(law, k[c], keep[c], d, r, rp[c]);
            rp[c] = r;
        }
    }

    /// Stored elastic energy recoverable along each contact's current branch
    /// (the loading potential V, times 1 − ω where the contact unloads), J.
    pub fn potential_energy_j(&self, u: &[f64], v: &[f64]) -> f64 {
        (0..self.k.len())
            .map(|c| {
                let e = self.law.potential(self.k[c], self.overlap_mm(c, u));
                if v[c] - v[c + 1] < 0.0 { self.keep[c] * e } else { e }
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_core::{ChainSpec, Material};

    #[test]
    fn prefactors_match_eq1() {
        let chain = ChainSpec::doney_sen_tapered(3, 0.1, 0.05).build().unwrap();
        let t = crate::Model::new(chain.clone()).unwrap().table().clone();
        let d = Material::silicon_carbide().d_coef_mm2_per_kn;
        let r = chain.radius_mm();
        // Eq. (1): F = (5/2) a δ^{3/2}, a = (2/(5D)) √(R1 R2/(R1 + R2)).
        let a12 = 2.0 / (5.0 * d) * (r[0] * r[1] / (r[0] + r[1])).sqrt();
        assert!((t.k[1] - 2.5 * a12).abs() < 1e-9 * t.k[1]);
        // Walls: R_eff = R_i.
        assert!((t.k[0] - r[0].sqrt() / d).abs() < 1e-9 * t.k[0]);
        assert!((t.k[3] - r[2].sqrt() / d).abs() < 1e-9 * t.k[3]);
        assert!(t.keep.iter().all(|&x| (x - 0.95).abs() < 1e-15));
    }

    #[test]
    fn mixed_materials_use_eq2() {
        let mut spec = ChainSpec::doney_sen_tapered(2, 0.0, 0.0);
        let steel = Material::from_moduli(7.8, 200.0, 0.3).unwrap();
        spec.grain_materials = Some(vec![Material::silicon_carbide(), steel]);
        spec.left = End::Free;
        spec.right = End::Free;
        let chain = spec.build().unwrap();
        let t = crate::Model::new(chain.clone()).unwrap().table().clone();
        let d = 0.75 * ((1.0 - 0.3f64.powi(2)) / 200.0) + 0.5 * 0.003266;
        assert!((t.k[1] - 2.5f64.sqrt() / d).abs() < 1e-9 * t.k[1]);
        assert_eq!(t.k[0], 0.0);
        assert_eq!(t.k[2], 0.0);
    }

    #[test]
    fn forces_from_padded_arrays() {
        let chain = ChainSpec::doney_sen_monodisperse(2, 0.2).build().unwrap();
        let t = crate::Model::new(chain.clone()).unwrap().table().clone();
        let u = [0.0, 0.01, 0.0, 0.0];
        let v = [0.0, -1.0, 0.0, 0.0];
        let mut f = [0.0; 3];
        t.forces::<true>(&u, &v, &mut f);
        // Left wall–grain 1 is open (δ = −0.01) and unloads nothing; grain 1 –
        // grain 2 overlaps 0.01 mm while δ decreases (v₁ − v₂ < 0).
        assert_eq!(f[0], 0.0);
        assert!((f[1] - 0.8 * t.k[1] * 0.01f64.powf(1.5)).abs() < 1e-12);
        assert_eq!(f[2], 0.0);
        let mut g = [0.0; 3];
        t.forces::<false>(&u, &v, &mut g);
        assert!((g[1] - t.k[1] * 0.01f64.powf(1.5)).abs() < 1e-12);
    }
}
