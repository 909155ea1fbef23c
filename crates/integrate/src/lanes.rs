//! Velocity Verlet on several independent chains at once, one chain per SIMD
//! lane: the state is stored grain-major with the chains side by side
//! (`u[grain][lane]`), so every arithmetic line of the step runs on all lanes
//! in one vector instruction.
//!
//! Each lane performs exactly the floating-point operations of
//! [`Verlet`](crate::Verlet) (blended loss switch, same order), so a lane's
//! trajectory is bit-identical to the scalar run of the same chain and step;
//! the tests check that. Chains of different N share a batch: a chain
//! shorter than the batch continues into ghost grains of zero inverse mass,
//! the first of which stands in for its right wall. A lane whose chain is
//! done is refilled with the next chain by the driver (`hertzchain-study`),
//! or left idle (dt = 0, nothing moves).
//!
//! The portable kernel is plain Rust over flat arrays, compiled for the
//! baseline target and, on x86-64, again with AVX2 enabled (the compiler
//! vectorises it; Rust never contracts `a * b + c` into a fused
//! multiply–add). The AVX-512 kernel is written with intrinsics as one
//! fused pass over the rows (each row loaded and stored once), with exact
//! `sqrt` and `div` and no fused multiply–add, so it too gives the scalar
//! integrator's bits. [`LaneKernel::detect`] picks the widest kernel the CPU
//! supports at run time. The opt-in [`LaneKernel::Avx512Fast`] trades
//! bit-identity for approximate square roots and reciprocals refined by
//! Newton steps.

use hertzchain_contact::{Model, blended_force};

use crate::{Error, Result, TimeScales};

/// Chains per batch: 8 × f64 fills one AVX-512 register, two AVX2 ones.
pub const LANES: usize = 8;

type Lane = [f64; LANES];

/// Which compiled kernel runs the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneKernel {
    /// The baseline target's instructions (SSE2 on x86-64).
    Portable,
    /// x86-64 with AVX2 (256-bit vectors).
    Avx2,
    /// x86-64 with AVX-512F (512-bit vectors).
    Avx512,
    /// AVX-512F with the square root and the division of the force law
    /// replaced by `vrsqrt14pd` / `vrcp14pd` plus two Newton steps and fused
    /// multiply–adds. Not bit-identical to the scalar integrator: on the test chains
    /// T_N and F_N agree to 1e-12 relative (measured 2.7e-14); over the
    /// paper's 2178-chain grid T_N to 1.2e-14 and F_N to 2.5e-6, the largest
    /// differences in chains with sliding contacts (q = 0.1, ω ≥ 0.08),
    /// where the first F_out maximum is ill-conditioned. Opt-in.
    Avx512Fast,
}

impl LaneKernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if LaneKernel::Avx512.available() {
                return LaneKernel::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return LaneKernel::Avx2;
            }
        }
        LaneKernel::Portable
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            LaneKernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            LaneKernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            LaneKernel::Avx512 | LaneKernel::Avx512Fast => {
                std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Name for reports.
    pub fn name(self) -> &'static str {
        match self {
            LaneKernel::Portable => "portable",
            LaneKernel::Avx2 => "avx2",
            LaneKernel::Avx512 => "avx512",
            LaneKernel::Avx512Fast => "avx512-fast",
        }
    }
}

/// Up to [`LANES`] chains stepped together with one velocity Verlet step
/// each (each lane with its own dt).
#[derive(Clone, Debug)]
pub struct VerletLanes {
    /// Grains per lane including ghosts.
    n: usize,
    kernel: LaneKernel,
    u: Vec<Lane>,
    v: Vec<Lane>,
    a: Vec<Lane>,
    f: Vec<Lane>,
    rate_prev: Vec<Lane>,
    k: Vec<Lane>,
    keep: Vec<Lane>,
    gap: Vec<Lane>,
    inv_mass: Vec<Lane>,
    mass: Vec<Lane>,
    dt: Lane,
    half: Lane,
    /// dt and dt/2 of each lane repeated for every grain, so the kernel's
    /// loops run over flat arrays.
    dt_rows: Vec<Lane>,
    half_rows: Vec<Lane>,
    step: [u64; LANES],
    grains: [usize; LANES],
    front: [usize; LANES],
    e0: Lane,
    scales: [Option<TimeScales>; LANES],
    lossy: [bool; LANES],
    /// Lanes that met a contact the scalar Verlet may hold (sliding mode).
    sliding: [bool; LANES],
    /// Per contact, 2 dt (im_c + im_{c+1}) ω / (1 − ω): a rate |dδ/dt| above
    /// this times the contact's force rules out holding it (0 where
    /// lossless or absent).
    hold_gain: Vec<Lane>,
}

/// Steps between the per-lane energy checks (as in [`Verlet`](crate::Verlet)).
const CHECK_EVERY: u64 = 256;
const ENERGY_SLACK: f64 = 0.05;

impl VerletLanes {
    /// An empty batch for chains of up to `max_grains` grains.
    pub fn new(max_grains: usize, kernel: LaneKernel) -> Self {
        let n = max_grains;
        let z = || vec![[0.0; LANES]; n + 2];
        VerletLanes {
            n,
            kernel: if kernel.available() {
                kernel
            } else {
                LaneKernel::Portable
            },
            u: z(),
            v: z(),
            a: z(),
            f: z(),
            rate_prev: z(),
            k: z(),
            keep: vec![[1.0; LANES]; n + 2],
            gap: z(),
            inv_mass: z(),
            mass: z(),
            dt: [0.0; LANES],
            half: [0.0; LANES],
            dt_rows: z(),
            half_rows: z(),
            step: [0; LANES],
            grains: [0; LANES],
            front: [0; LANES],
            e0: [0.0; LANES],
            scales: [None; LANES],
            lossy: [false; LANES],
            sliding: [false; LANES],
            hold_gain: z(),
        }
    }

    /// The kernel in use.
    pub fn kernel(&self) -> LaneKernel {
        self.kernel
    }

    /// Largest chain the batch holds.
    pub fn max_grains(&self) -> usize {
        self.n
    }

    /// Puts `chain` into `lane` at t = 0 with step `dt_us` (validated as
    /// [`Verlet::new`](crate::Verlet::new) does).
    pub fn load(&mut self, lane: usize, model: &Model, dt_us: f64) -> Result<()> {
        let (chain, table) = (model.chain(), model.table());
        let n = chain.len();
        if n > self.n || lane >= LANES {
            return Err(Error::DoesNotFit {
                grains: n,
                max_grains: self.n,
                lane,
            });
        }
        if !table.law().is_hertz() {
            return Err(Error::LanesNeedHertz {
                exponent: table.law().exponent(),
            });
        }
        if model.preloaded() || model.viscous() || model.driven() {
            return Err(Error::LanesNeedPlainChain);
        }
        // The scalar integrator validates the step and computes the t = 0
        // forces; the lane starts from exactly its state.
        let scalar = crate::Verlet::new(model, dt_us)?;
        let scales = *scalar.scales();
        self.clear(lane);
        for i in 0..n {
            self.inv_mass[i + 1][lane] = chain.inv_mass()[i];
            self.mass[i + 1][lane] = chain.mass_mg()[i];
        }
        for c in 0..=n {
            self.k[c][lane] = table.k()[c];
            self.keep[c][lane] = table.keep()[c];
            self.gap[c][lane] = table.gap_mm()[c];
            let keep = table.keep()[c];
            self.hold_gain[c][lane] = if table.k()[c] > 0.0 && keep < 1.0 && keep > 0.0 {
                2.0 * dt_us * (self.inv_mass[c][lane] + self.inv_mass[c + 1][lane]) * (1.0 - keep) / keep
            } else {
                0.0
            };
        }
        let [u, v, a, f, rp] = scalar.padded_state();
        for p in 0..n + 2 {
            self.u[p][lane] = u[p];
            self.v[p][lane] = v[p];
            self.a[p][lane] = a[p];
        }
        for c in 0..=n {
            self.f[c][lane] = f[c];
            self.rate_prev[c][lane] = rp[c];
        }
        self.dt[lane] = dt_us;
        self.half[lane] = 0.5 * dt_us;
        for (d, h) in self.dt_rows.iter_mut().zip(&mut self.half_rows) {
            d[lane] = dt_us;
            h[lane] = 0.5 * dt_us;
        }
        self.grains[lane] = n;
        self.e0[lane] = chain.initial_kinetic_energy_j();
        self.scales[lane] = Some(scales);
        self.lossy[lane] = table.lossy();
        self.front[lane] = (1..=n)
            .rev()
            .find(|&i| self.v[i][lane] != 0.0 || self.u[i][lane] != 0.0 || self.a[i][lane] != 0.0)
            .unwrap_or(0);
        Ok(())
    }

    /// Empties `lane`: dt = 0, so nothing in it moves.
    pub fn clear(&mut self, lane: usize) {
        for arr in [
            &mut self.u,
            &mut self.v,
            &mut self.a,
            &mut self.f,
            &mut self.rate_prev,
            &mut self.k,
            &mut self.gap,
            &mut self.inv_mass,
            &mut self.mass,
            &mut self.dt_rows,
            &mut self.half_rows,
            &mut self.hold_gain,
        ] {
            for x in arr.iter_mut() {
                x[lane] = 0.0;
            }
        }
        for x in &mut self.keep {
            x[lane] = 1.0;
        }
        self.dt[lane] = 0.0;
        self.half[lane] = 0.0;
        self.step[lane] = 0;
        self.grains[lane] = 0;
        self.front[lane] = 0;
        self.e0[lane] = 0.0;
        self.scales[lane] = None;
        self.lossy[lane] = false;
        self.sliding[lane] = false;
    }

    /// Whether `lane` has met a contact that the scalar [`Verlet`](crate::Verlet)
    /// may hold at dδ/dt = 0 (the sliding mode of the loss law, solved there
    /// by a tridiagonal solve the lanes do not do). From the step at which
    /// this turns true the lane's trajectory is no longer the scalar one:
    /// its chain must be rerun on the scalar integrator. The test is a
    /// superset of the scalar integrator's, so a lane that never reports it
    /// stays bit-identical to the scalar run.
    pub fn sliding(&self, lane: usize) -> bool {
        self.sliding[lane]
    }

    /// Flags lanes in which a contact within the first `m + 1` meets the
    /// necessary conditions for the scalar integrator to hold it: loaded
    /// and lossy, a rate dδ/dt at the half step within one step's reach of
    /// zero under the branch interval, and neighbours whose forces would
    /// hold it at rest inside [(1 − ω)F, F] (with a relative slack of 1e-9
    /// for rounding).
    fn detect_sliding(&mut self, m: usize) {
        let rows = m.min(self.n) + 1;
        for c in 0..rows {
            let (f, rp, gain) = (&self.f[c], &self.rate_prev[c], &self.hold_gain[c]);
            // The held force and the force at rest differ by at most ωF,
            // and F ≤ f / (1 − ω), so |r| ≤ dt (im_c + im_{c+1}) ω f / (1 − ω)
            // (twice that here, for rounding). One select per lane, no branch.
            let mut near = false;
            for l in 0..LANES {
                near |= (f[l] > 0.0) & (rp[l].abs() <= gain[l] * f[l]);
            }
            if near {
                self.check_hold(c);
            }
        }
    }

    /// The rest of [`Self::detect_sliding`]'s test for contact `c` in every
    /// lane: whether its neighbours' forces would hold it at rest inside
    /// [(1 − ω)F, F].
    fn check_hold(&mut self, c: usize) {
        let (im0, im1) = (self.inv_mass[c], self.inv_mass[c + 1]);
        for l in 0..LANES {
            let (fc, gain) = (self.f[c][l], self.hold_gain[c][l]);
            if self.sliding[l] || self.grains[l] == 0 || !(fc > 0.0 && self.rate_prev[c][l].abs() <= gain * fc) {
                continue;
            }
            let keep = self.keep[c][l];
            if keep >= 1.0 {
                continue;
            }
            let fl = hertzchain_contact::hertz_force(self.k[c][l], self.overlap(l, c));
            let left = if c > 0 { im0[l] * self.f[c - 1][l] } else { 0.0 };
            let right = if c < self.n { im1[l] * self.f[c + 1][l] } else { 0.0 };
            let f_rest = (left + right) / (im0[l] + im1[l]);
            if f_rest >= keep * fl * (1.0 - 1e-9) && f_rest <= fl * (1.0 + 1e-9) {
                self.sliding[l] = true;
            }
        }
    }

    /// Whether `lane` holds a chain.
    pub fn occupied(&self, lane: usize) -> bool {
        self.grains[lane] > 0
    }

    /// Grains of the chain in `lane`.
    pub fn grains(&self, lane: usize) -> usize {
        self.grains[lane]
    }

    /// Steps taken by `lane`.
    pub fn steps(&self, lane: usize) -> u64 {
        self.step[lane]
    }

    /// Step of `lane`, µs.
    pub fn dt_us(&self, lane: usize) -> f64 {
        self.dt[lane]
    }

    /// Time of `lane`, µs.
    pub fn t_us(&self, lane: usize) -> f64 {
        self.step[lane] as f64 * self.dt[lane]
    }

    /// Velocity of grain `i` (from 0) in `lane`, mm/µs.
    #[inline]
    pub fn velocity(&self, lane: usize, i: usize) -> f64 {
        self.v[i + 1][lane]
    }

    /// Acceleration of grain `i` (from 0) in `lane`.
    #[inline]
    pub fn acceleration(&self, lane: usize, i: usize) -> f64 {
        self.a[i + 1][lane]
    }

    /// Overlap of contact `c` in `lane`, mm.
    #[inline]
    pub fn overlap(&self, lane: usize, c: usize) -> f64 {
        self.u[c][lane] - self.u[c + 1][lane] - self.gap[c][lane]
    }

    /// Force of contact `c` in `lane` as the last step applied it (the
    /// loss branch averaged over the kick interval), kN.
    #[inline]
    pub fn contact_force(&self, lane: usize, c: usize) -> f64 {
        self.f[c][lane]
    }

    /// dδ/dt of contact `c` in `lane`.
    #[inline]
    pub fn overlap_rate(&self, lane: usize, c: usize) -> f64 {
        self.v[c][lane] - self.v[c + 1][lane]
    }

    /// One step of every lane.
    #[allow(unsafe_code)] // calling the target-feature kernels; see below
    pub fn step(&mut self) {
        let m = (0..LANES)
            .filter(|&l| self.grains[l] > 0)
            .map(|l| (self.front[l] + 2).min(self.n))
            .max()
            .unwrap_or(0);
        if m == 0 {
            return;
        }
        // Without loss in any lane the blended force is the plain Hertz force
        // (keep = 1), so the cheaper elastic pass gives the same bits.
        let elastic = !self.lossy.iter().zip(&self.grains).any(|(&l, &n)| l && n > 0);
        // Whether the sliding check must run its full pass: the fused
        // AVX-512 kernels evaluate its cheap first test in registers.
        let mut near = !elastic;
        match (self.kernel, elastic) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `kernel` is only Avx512 when the CPU has AVX-512F (checked in `new`).
            (LaneKernel::Avx512, false) => near = unsafe { step_avx512(self, m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            (LaneKernel::Avx512, true) => unsafe { step_avx512_elastic(self, m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2.
            (LaneKernel::Avx2, false) => near = unsafe { step_avx2(self, m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2.
            (LaneKernel::Avx2, true) => unsafe { step_avx2_elastic(self, m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above (AVX-512F).
            (LaneKernel::Avx512Fast, false) => near = unsafe { step_avx512_fast(self, m) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above; without loss the exact elastic pass is faster.
            (LaneKernel::Avx512Fast, true) => unsafe { step_avx512_elastic(self, m) },
            (_, false) => {
                step_body(self, m);
                near = near_any(self, m);
            }
            (_, true) => step_with::<ElasticForces>(self, m),
        }
        if near {
            self.detect_sliding(m);
        }
        for l in 0..LANES {
            if self.grains[l] == 0 {
                continue;
            }
            self.step[l] += 1;
            let n = self.grains[l];
            while self.front[l] < n && (self.v[self.front[l] + 1][l] != 0.0 || self.u[self.front[l] + 1][l] != 0.0) {
                self.front[l] += 1;
            }
        }
    }

    /// The energy check of the scalar integrator for `lane`, due every
    /// 256 steps and at the end: a non-finite state or kinetic energy above
    /// the input energy stops the run.
    pub fn check(&self, lane: usize) -> Result<()> {
        let n = self.grains[lane];
        let mut ke = 0.0;
        let mut worst = (0usize, 0.0f64);
        for i in 0..n {
            let v = self.v[i + 1][lane];
            let e = 0.5 * self.mass[i + 1][lane] * v * v;
            if !(e.is_finite() && self.u[i + 1][lane].is_finite()) {
                return Err(self.unstable(lane, i, "a non-finite velocity or displacement".to_string()));
            }
            ke += e;
            if e > worst.1 {
                worst = (i, e);
            }
        }
        // As the scalar integrator: KE + (1 − ω)V never grows under the loss law.
        let pe: f64 = (0..=n)
            .map(|c| self.keep[c][lane] * hertzchain_contact::hertz_potential(self.k[c][lane], self.overlap(lane, c)))
            .sum();
        if !pe.is_finite() || ke + pe > (1.0 + ENERGY_SLACK) * self.e0[lane] {
            return Err(self.unstable(
                lane,
                worst.0,
                format!(
                    "the energy KE + (1 − ω)V = {:.6e} J exceeds the initial energy {:.6e} J (fastest grain)",
                    ke + pe,
                    self.e0[lane]
                ),
            ));
        }
        Ok(())
    }

    /// Whether `lane` is due for its periodic energy check.
    pub fn check_due(&self, lane: usize) -> bool {
        self.step[lane].is_multiple_of(CHECK_EVERY)
    }

    fn unstable(&self, lane: usize, grain: usize, what: String) -> Error {
        let dt = self.dt[lane];
        let safe = self.scales[lane].map_or(0.25 * dt, |s| s.default_dt_us());
        Error::Unstable {
            t_us: self.t_us(lane),
            step: self.step[lane],
            grain: grain + 1,
            what,
            dt_us: dt,
            suggest_us: safe.min(0.25 * dt),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn step_avx512(s: &mut VerletLanes, m: usize) -> bool {
    fused_avx512(s, m, FusedLaw::Exact)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2(s: &mut VerletLanes, m: usize) -> bool {
    step_body(s, m);
    near_any(s, m)
}

/// Whether any contact within the first `m + 1` of any lane passes the
/// sliding check's first test (f > 0 and |dδ/dt| ≤ gain · f, the test
/// [`VerletLanes::detect_sliding`] starts with), in one pass over the flat
/// rows that the compiler vectorises; the full check runs only then.
#[inline(always)]
fn near_any(s: &VerletLanes, m: usize) -> bool {
    let rows = m.min(s.n) + 1;
    let (f, rp, gain) = (
        s.f[..rows].as_flattened(),
        s.rate_prev[..rows].as_flattened(),
        s.hold_gain[..rows].as_flattened(),
    );
    f.iter()
        .zip(rp)
        .zip(gain)
        .fold(false, |near, ((&f, &r), &g)| near | ((f > 0.0) & (r.abs() <= g * f)))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn step_avx512_elastic(s: &mut VerletLanes, m: usize) {
    fused_avx512(s, m, FusedLaw::Elastic);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2_elastic(s: &mut VerletLanes, m: usize) {
    step_with::<ElasticForces>(s, m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn step_avx512_fast(s: &mut VerletLanes, m: usize) -> bool {
    fused_avx512(s, m, FusedLaw::Fast)
}

/// Grains 1…m and contacts 0…m of every lane: the scalar step's operations
/// on flat arrays (grain-major, lanes side by side), so the compiler's loop
/// vectoriser turns each line into vector instructions.
#[inline(always)]
fn step_body(s: &mut VerletLanes, m: usize) {
    step_with::<ExactForces>(s, m)
}

/// The contact-force pass of one step over flat arrays of equal length
/// (contact c's left body in `u0`/`v0`, its right body in `u1`/`v1`).
trait ForcePass {
    #[allow(clippy::too_many_arguments)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        v0: &[f64],
        v1: &[f64],
        k: &[f64],
        keep: &[f64],
        gap: &[f64],
        f: &mut [f64],
        rp: &mut [f64],
    );
}

/// [`blended_force`] contact by contact: the scalar integrator's operations.
struct ExactForces;

impl ForcePass for ExactForces {
    #[inline(always)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        v0: &[f64],
        v1: &[f64],
        k: &[f64],
        keep: &[f64],
        gap: &[f64],
        f: &mut [f64],
        rp: &mut [f64],
    ) {
        let n = f.len();
        let (u0, u1, v0, v1, k, keep, gap, rp) = (
            &u0[..n],
            &u1[..n],
            &v0[..n],
            &v1[..n],
            &k[..n],
            &keep[..n],
            &gap[..n],
            &mut rp[..n],
        );
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let r = v0[j] - v1[j];
            f[j] = blended_force(k[j], keep[j], d, r, rp[j]);
            rp[j] = r;
        }
    }
}

/// The scalar integrator's ω = 0 loop ([`ContactTable::forces`]): the
/// Hertz force of overlaps above [`hertzchain_contact::OPEN_BELOW_MM`].
struct ElasticForces;

impl ForcePass for ElasticForces {
    #[inline(always)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        _v0: &[f64],
        _v1: &[f64],
        k: &[f64],
        _keep: &[f64],
        gap: &[f64],
        f: &mut [f64],
        _rp: &mut [f64],
    ) {
        let n = f.len();
        let (u0, u1, k, gap) = (&u0[..n], &u1[..n], &k[..n], &gap[..n]);
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let d = if d > hertzchain_contact::OPEN_BELOW_MM { d } else { 0.0 };
            f[j] = k[j] * d * d.sqrt();
        }
    }
}

#[inline(always)]
fn step_with<P: ForcePass>(s: &mut VerletLanes, m: usize) {
    const L: usize = LANES;
    let grains = L..(m + 1) * L;
    {
        let u = &mut s.u.as_flattened_mut()[grains.clone()];
        let v = &mut s.v.as_flattened_mut()[grains.clone()];
        let a = &s.a.as_flattened()[grains.clone()];
        let dt = &s.dt_rows.as_flattened()[grains.clone()];
        let h = &s.half_rows.as_flattened()[grains.clone()];
        for j in 0..u.len() {
            v[j] += h[j] * a[j];
            u[j] += dt[j] * v[j];
        }
    }
    {
        let len = (m + 1) * L;
        let (uf, vf) = (s.u.as_flattened(), s.v.as_flattened());
        let (u0, u1, v0, v1) = (&uf[..len], &uf[L..len + L], &vf[..len], &vf[L..len + L]);
        let k = &s.k.as_flattened()[..len];
        let keep = &s.keep.as_flattened()[..len];
        let gap = &s.gap.as_flattened()[..len];
        let f = &mut s.f.as_flattened_mut()[..len];
        let rp = &mut s.rate_prev.as_flattened_mut()[..len];
        P::forces(u0, u1, v0, v1, k, keep, gap, f, rp);
    }
    {
        let ff = s.f.as_flattened();
        let (fl, fr) = (&ff[..m * L], &ff[L..(m + 1) * L]);
        let im = &s.inv_mass.as_flattened()[grains.clone()];
        let h = &s.half_rows.as_flattened()[grains.clone()];
        let v = &mut s.v.as_flattened_mut()[grains.clone()];
        let a = &mut s.a.as_flattened_mut()[grains];
        for j in 0..v.len() {
            a[j] = (fl[j] - fr[j]) * im[j];
            v[j] += h[j] * a[j];
        }
    }
}

/// Force law of a fused AVX-512 step.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, PartialEq, Eq)]
enum FusedLaw {
    /// [`blended_force`], exact `sqrt` and `div`, no FMA: the scalar bits.
    Exact,
    /// The ω = 0 loop of the scalar integrator.
    Elastic,
    /// Approximate `rsqrt14` / `rcp14` with Newton steps and FMA.
    Fast,
}

/// One Verlet step of every lane in a single pass over the rows with
/// AVX-512 intrinsics: for row i, kick–drift grain i + 1, the force of
/// contact i, then the acceleration and second kick of grain i; the rows in
/// flight stay in registers, so each row is loaded and stored once.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
#[allow(unsafe_code)]
/// Returns whether any contact passed the sliding check's first test
/// (f > 0 and |dδ/dt| ≤ gain · f, [`VerletLanes::detect_sliding`]); always
/// false for the elastic law.
fn fused_avx512(s: &mut VerletLanes, m: usize, law: FusedLaw) -> bool {
    use std::arch::x86_64::*;
    assert!(m >= 1 && m <= s.n);
    let rows = s.n + 2;
    for x in [
        &s.u,
        &s.v,
        &s.a,
        &s.f,
        &s.rate_prev,
        &s.k,
        &s.keep,
        &s.gap,
        &s.inv_mass,
        &s.hold_gain,
    ] {
        assert!(x.len() >= rows);
    }
    // SAFETY: AVX-512F and FMA are enabled for this function (it is only
    // called after runtime detection); every row is a [f64; 8] of 64 bytes
    // and every row index used below is ≤ m + 1 ≤ n + 1 < rows (asserted).
    unsafe {
        let ld = |x: &Vec<Lane>, i: usize| _mm512_loadu_pd(x.as_ptr().add(i).cast::<f64>());
        let st = |x: &mut Vec<Lane>, i: usize, val: __m512d| _mm512_storeu_pd(x.as_mut_ptr().add(i).cast::<f64>(), val);
        let h = _mm512_loadu_pd(s.half.as_ptr());
        let dt = _mm512_loadu_pd(s.dt.as_ptr());
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let two = _mm512_set1_pd(2.0);
        let half = _mm512_set1_pd(0.5);
        let three_halves = _mm512_set1_pd(1.5);
        let tiny = _mm512_set1_pd(hertzchain_contact::OPEN_BELOW_MM);
        // Kick–drift: v += h a; u += dt v (no FMA, as the scalar step).
        let kick_drift = |u: __m512d, v: __m512d, a: __m512d| {
            let v = _mm512_add_pd(v, _mm512_mul_pd(h, a));
            let u = _mm512_add_pd(u, _mm512_mul_pd(dt, v));
            (u, v)
        };
        // Force of one contact from its two rows; returns (f, r).
        let force = |u0: __m512d,
                     u1: __m512d,
                     v0: __m512d,
                     v1: __m512d,
                     k: __m512d,
                     keep: __m512d,
                     gap: __m512d,
                     rp: __m512d| {
            let d = _mm512_sub_pd(_mm512_sub_pd(u0, u1), gap);
            let r = _mm512_sub_pd(v0, v1);
            let closed = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, tiny);
            if law == FusedLaw::Elastic {
                let dp = _mm512_maskz_mov_pd(closed, d);
                let val = _mm512_mul_pd(_mm512_mul_pd(k, dp), _mm512_sqrt_pd(dp));
                return (val, r);
            }
            let slope = _mm512_sub_pd(r, rp);
            let neg_r = _mm512_sub_pd(zero, r);
            let q = if law == FusedLaw::Fast {
                let mut inv = _mm512_rcp14_pd(slope);
                inv = _mm512_mul_pd(inv, _mm512_fnmadd_pd(slope, inv, two));
                inv = _mm512_mul_pd(inv, _mm512_fnmadd_pd(slope, inv, two));
                _mm512_mul_pd(neg_r, inv)
            } else {
                _mm512_div_pd(neg_r, slope)
            };
            // clamp(q, 0, 1); a NaN q only arises with slope = 0, masked below.
            let s0 = _mm512_min_pd(_mm512_max_pd(q, zero), one);
            let neg = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(slope, zero);
            let phi = _mm512_mask_blend_pd(neg, _mm512_sub_pd(one, s0), s0);
            let flat = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(slope, zero);
            let loading = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(r, zero);
            let phi = _mm512_mask_blend_pd(flat, phi, _mm512_mask_blend_pd(loading, zero, one));
            let factor = if law == FusedLaw::Fast {
                _mm512_fmadd_pd(_mm512_sub_pd(one, keep), phi, keep)
            } else {
                _mm512_add_pd(keep, _mm512_mul_pd(_mm512_sub_pd(one, keep), phi))
            };
            let dp = _mm512_maskz_mov_pd(closed, d);
            let val = if law == FusedLaw::Fast {
                let dq = _mm512_mask_blend_pd(closed, one, d);
                let mut y = _mm512_rsqrt14_pd(dq);
                let hd = _mm512_mul_pd(half, dq);
                y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hd, _mm512_mul_pd(y, y), three_halves));
                y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hd, _mm512_mul_pd(y, y), three_halves));
                let d32 = _mm512_mul_pd(_mm512_mul_pd(dq, dq), y);
                _mm512_mul_pd(_mm512_mul_pd(k, d32), factor)
            } else {
                // ((k dp) √dp) · factor, as blended_force groups it.
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(k, dp), _mm512_sqrt_pd(dp)), factor)
            };
            (_mm512_maskz_mov_pd(closed, val), r)
        };
        // Row 1 and contact 0 (the left wall, row 0, never moves).
        let (mut ui, mut vi) = kick_drift(ld(&s.u, 1), ld(&s.v, 1), ld(&s.a, 1));
        st(&mut s.u, 1, ui);
        let (f0, r0) = force(
            ld(&s.u, 0),
            ui,
            ld(&s.v, 0),
            vi,
            ld(&s.k, 0),
            ld(&s.keep, 0),
            ld(&s.gap, 0),
            ld(&s.rate_prev, 0),
        );
        st(&mut s.f, 0, f0);
        // The sliding check's first test, f > 0 and |r| ≤ gain f, as
        // `detect_sliding` evaluates it (same operations).
        let near = |f: __m512d, r: __m512d, gain: __m512d| {
            _mm512_cmp_pd_mask::<_CMP_GT_OQ>(f, zero)
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(_mm512_abs_pd(r), _mm512_mul_pd(gain, f))
        };
        let mut near_any: __mmask8 = 0;
        if law != FusedLaw::Elastic {
            st(&mut s.rate_prev, 0, r0);
            near_any |= near(f0, r0, ld(&s.hold_gain, 0));
        }
        let mut f_prev = f0;
        for i in 1..=m {
            let (mut un, mut vn) = (ld(&s.u, i + 1), ld(&s.v, i + 1));
            if i < m {
                (un, vn) = kick_drift(un, vn, ld(&s.a, i + 1));
                st(&mut s.u, i + 1, un);
            }
            let (fi, ri) = force(
                ui,
                un,
                vi,
                vn,
                ld(&s.k, i),
                ld(&s.keep, i),
                ld(&s.gap, i),
                ld(&s.rate_prev, i),
            );
            st(&mut s.f, i, fi);
            if law != FusedLaw::Elastic {
                st(&mut s.rate_prev, i, ri);
                near_any |= near(fi, ri, ld(&s.hold_gain, i));
            }
            let ai = _mm512_mul_pd(_mm512_sub_pd(f_prev, fi), ld(&s.inv_mass, i));
            vi = _mm512_add_pd(vi, _mm512_mul_pd(h, ai));
            st(&mut s.a, i, ai);
            st(&mut s.v, i, vi);
            (ui, vi, f_prev) = (un, vn, fi);
        }
        // Row m + 1 was kicked only if it is inside the window (it is not);
        // its velocity is unchanged, nothing to store.
        let _ = (ui, vi);
        near_any != 0
    }
}
