//! `VerletLanes`: a batch of chains side by side (grain-major rows, one lane
//! a chain, ghost grains past a short chain), loaded and cleared lane by lane,
//! stepped by the kernel chosen at construction, with the sliding-mode
//! detection that hands a chain to the scalar integrator. The dispatch to the
//! target-feature kernels is this crate's one `unsafe` call site besides the
//! intrinsics.

use super::dashpot::DashpotRows;
use super::drive::DriveRows;
use super::law::{LawElasticForces, LawExactForces};
use super::mix::Mix;
use super::{
    LANES, Lane, kernels::ElasticForces, kernels::ExactForces, kernels::near_any, kernels::step_avx2,
    kernels::step_avx2_body_force, kernels::step_avx512, kernels::step_avx512_elastic, kernels::step_avx512_fast,
    kernels::step_body, kernels::step_body_force, kernels::step_with, select::LaneKernel, split::step_split,
    split::step_split_avx2,
};
use crate::{Error, Result, TimeScales};
use hertzchain_contact::{ContactLaw, Model};

/// Up to [`LANES`] chains stepped together with one velocity Verlet step
/// each (each lane with its own dt).
#[derive(Clone, Debug)]
pub struct VerletLanes {
    /// Grains per lane including ghosts.
    pub(super) n: usize,
    kernel: LaneKernel,
    pub(super) u: Vec<Lane>,
    pub(super) v: Vec<Lane>,
    pub(super) a: Vec<Lane>,
    pub(super) f: Vec<Lane>,
    pub(super) rate_prev: Vec<Lane>,
    pub(super) k: Vec<Lane>,
    pub(super) keep: Vec<Lane>,
    pub(super) gap: Vec<Lane>,
    /// Each lane's force exponent n on its contact rows (3/2 elsewhere).
    pub(super) exponent: Vec<Lane>,
    /// Each lane's contact law.
    pub(super) law: [ContactLaw; LANES],
    pub(super) inv_mass: Vec<Lane>,
    pub(super) mass: Vec<Lane>,
    pub(super) dt: Lane,
    pub(super) half: Lane,
    /// dt and dt/2 of each lane repeated for every grain, so the kernel's
    /// loops run over flat arrays.
    pub(super) dt_rows: Vec<Lane>,
    pub(super) half_rows: Vec<Lane>,
    pub(super) step: [u64; LANES],
    pub(super) grains: [usize; LANES],
    /// Each lane's body acceleration (gravity along the chain), mm/µs².
    pub(super) g: Lane,
    /// The body acceleration of each lane's own grains, by row (0 for
    /// ghost grains, the walls and lanes without one).
    pub(super) g_rows: Vec<Lane>,
    /// η/m of each lane's own grains under a drag η, by row (0 elsewhere).
    pub(super) drag_rows: Vec<Lane>,
    front: [usize; LANES],
    pub(super) e0: Lane,
    pub(super) scales: [Option<TimeScales>; LANES],
    pub(super) lossy: [bool; LANES],
    /// Lanes that met a contact the scalar Verlet may hold (sliding mode).
    pub(super) sliding: [bool; LANES],
    /// Per contact, 2 dt (im_c + im_{c+1}) ω / (1 − ω): a rate |dδ/dt| above
    /// this times the contact's force rules out holding it (0 where
    /// lossless or absent).
    pub(super) hold_gain: Vec<Lane>,
    /// The dashpots of lossless lanes that have one.
    pub(super) dashpot: DashpotRows,
    /// The drives (wall motions, forces on grains) of lossless lanes that
    /// have one.
    pub(super) drive: DriveRows,
    /// Per contact, the overlap a watched lane's contact may reach
    /// ([`Self::watch_range`]; +∞ elsewhere), mm.
    pub(super) range_limit: Vec<Lane>,
    /// What the occupied lanes hold, for the step's choice of pass; None
    /// after a load or a clear until the next step works it out.
    pub(super) mix: Option<Mix>,
}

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
            exponent: vec![[1.5; LANES]; n + 2],
            law: [ContactLaw::HERTZ; LANES],
            inv_mass: z(),
            mass: z(),
            dt: [0.0; LANES],
            half: [0.0; LANES],
            dt_rows: z(),
            half_rows: z(),
            step: [0; LANES],
            grains: [0; LANES],
            g: [0.0; LANES],
            g_rows: z(),
            drag_rows: z(),
            front: [0; LANES],
            e0: [0.0; LANES],
            scales: [None; LANES],
            lossy: [false; LANES],
            sliding: [false; LANES],
            hold_gain: z(),
            dashpot: DashpotRows::new(n + 2),
            drive: DriveRows::new(n + 2),
            range_limit: vec![[f64::INFINITY; LANES]; n + 2],
            mix: None,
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
        self.mix = None;
        let (chain, table) = (model.chain(), model.table());
        let n = chain.len();
        if n > self.n || lane >= LANES {
            return Err(Error::DoesNotFit {
                grains: n,
                max_grains: self.n,
                lane,
            });
        }
        // (A precompression or a body force is in the lanes: the t = 0 state
        // is the scalar integrator's static equilibrium, copied below, and
        // the lane steps the whole chain as the scalar run does.)
        // F = k δ^n for n other than 1, 3/2, 2, 5/2, 3 needs `powf`, which
        // does not vectorise: a lane pass through it ran slower than the
        // scalar integrator (200 realisations of N = 100 at n = 2, when
        // that took `powf`: 6.45 s against 5.30 s).
        if !table.law().has_product_form() {
            return Err(Error::LanesNeedProductForm {
                exponent: table.law().exponent(),
            });
        }
        // (A drag or a drive is in the lanes with a loss too: the lanes'
        // sliding test carries their shares of a held contact's relative
        // acceleration, and a dashpot's is in the forces the test reads.)
        let drag = chain.dissipation().map_or(0.0, |d| d.drag);
        // The scalar integrator validates the step and computes the t = 0
        // forces; the lane starts from exactly its state.
        let scalar = crate::Verlet::new(model, dt_us)?;
        let scales = *scalar.scales();
        self.clear(lane);
        for i in 0..n {
            self.inv_mass[i + 1][lane] = chain.inv_mass()[i];
            self.mass[i + 1][lane] = chain.mass_mg()[i];
        }
        self.law[lane] = table.law();
        for c in 0..=n {
            self.exponent[c][lane] = table.law().exponent();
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
        if let Some((dp, start)) = scalar.dashpot_start() {
            self.dashpot.load(lane, dp, start);
        }
        if let Some(start) = scalar.drive_start() {
            self.drive.load(lane, n, start);
        }
        self.dt[lane] = dt_us;
        self.half[lane] = 0.5 * dt_us;
        for (d, h) in self.dt_rows.iter_mut().zip(&mut self.half_rows) {
            d[lane] = dt_us;
            h[lane] = 0.5 * dt_us;
        }
        self.grains[lane] = n;
        self.g[lane] = chain.body_acceleration();
        for i in 1..=n {
            self.g_rows[i][lane] = self.g[lane];
            // (The scalar integrator's η · (1/m), the same product.)
            self.drag_rows[i][lane] = if drag > 0.0 { drag * self.inv_mass[i][lane] } else { 0.0 };
        }
        // (The stored energy of a precompression too, as the scalar guard.)
        self.e0[lane] = model.initial_guarded_energy_j();
        self.scales[lane] = Some(scales);
        self.lossy[lane] = table.lossy();
        // (Displacements count from a precompression's equilibrium, so its
        // grains ahead of the pulse are loaded though u = 0: the scalar run
        // steps such a chain full width from the start, and so does the
        // lane, rather than rely on the window's test seeing every force.)
        // (So does a chain driven anywhere but at its left wall, as the
        // scalar run.)
        self.front[lane] = if model.preloaded() || self.drive.left_only(lane) == Some(false) {
            n
        } else {
            (1..=n)
                .rev()
                .find(|&i| self.v[i][lane] != 0.0 || self.u[i][lane] != 0.0 || self.a[i][lane] != 0.0)
                .unwrap_or(0)
        };
        Ok(())
    }

    /// Empties `lane`: dt = 0, so nothing in it moves.
    pub fn clear(&mut self, lane: usize) {
        self.mix = None;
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
            &mut self.g_rows,
            &mut self.drag_rows,
        ] {
            for x in arr.iter_mut() {
                x[lane] = 0.0;
            }
        }
        for x in &mut self.keep {
            x[lane] = 1.0;
        }
        for x in &mut self.range_limit {
            x[lane] = f64::INFINITY;
        }
        for x in &mut self.exponent {
            x[lane] = 1.5;
        }
        self.law[lane] = ContactLaw::HERTZ;
        self.dt[lane] = 0.0;
        self.half[lane] = 0.0;
        self.step[lane] = 0;
        self.grains[lane] = 0;
        self.g[lane] = 0.0;
        self.front[lane] = 0;
        self.e0[lane] = 0.0;
        self.scales[lane] = None;
        self.lossy[lane] = false;
        self.sliding[lane] = false;
        self.dashpot.clear(lane);
        self.drive.clear(lane);
    }

    /// The contact law of the chain in `lane` (Hertz when empty).
    pub(super) fn law(&self, lane: usize) -> ContactLaw {
        self.law[lane]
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

    /// The power a drive puts into the chain in `lane` at its last step
    /// end, J/µs (0 without a drive; the scalar run's `StepView::drive_power`).
    pub fn drive_power(&self, lane: usize) -> f64 {
        self.drive.power(lane)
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
        let mix = match self.mix {
            Some(mix) => mix,
            None => *self.mix.insert(Mix::of(self)),
        };
        let (elastic, body_force) = (mix.elastic, mix.body_force);
        // Whether the sliding check must run its full pass: the fused
        // AVX-512 kernels evaluate its cheap first test in registers.
        let mut near = !elastic;
        match (self.kernel, elastic) {
            // (A lossy lane under drag too: its sliding test reads the last
            // step's accelerations, before the kick.)
            _ if mix.dashpot || mix.drive || mix.law || (!elastic && mix.drag) => {
                let law = mix.law;
                match (self.kernel, elastic, law) {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: every kernel but the portable one is chosen only
                    // on a CPU with AVX2 (AVX-512F implies it).
                    (LaneKernel::Avx2 | LaneKernel::Avx512 | LaneKernel::Avx512Fast, e, law) => unsafe {
                        step_split_avx2(self, m, body_force, e, law)
                    },
                    (_, true, false) => step_split::<ElasticForces>(self, m, body_force, false),
                    (_, false, false) => step_split::<ExactForces>(self, m, body_force, true),
                    (_, true, true) => step_split::<LawElasticForces>(self, m, body_force, false),
                    (_, false, true) => step_split::<LawExactForces>(self, m, body_force, true),
                }
                // (The sliding test ran inside the step, before the close
                // shares moved the forces.)
                near = false;
            }
            _ if body_force => {
                match (self.kernel, elastic) {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: every kernel but the portable one is chosen only
                    // on a CPU with AVX2 (AVX-512F implies it).
                    (LaneKernel::Avx2 | LaneKernel::Avx512 | LaneKernel::Avx512Fast, e) => unsafe {
                        step_avx2_body_force(self, m, e)
                    },
                    (_, true) => step_body_force::<ElasticForces>(self, m),
                    (_, false) => step_body_force::<ExactForces>(self, m),
                }
                near = !elastic && near_any(self, m);
            }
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
            (LaneKernel::Avx2, true) => unsafe { super::fused2::step_avx2_elastic_fused(self, m) },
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
}
