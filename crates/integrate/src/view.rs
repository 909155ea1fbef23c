//! The interface every integrator feeds: the `Observer` trait, what it
//! answers (`Flow`, `Halt`), what it reads inside a step (`Reads`) and the
//! read-only `StepView` of a state.

use hertzchain_contact::ContactTable;

/// Why an observer halts a run before it has what it needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Halt {
    /// A step budget ran out (`--max-steps`).
    MaxSteps,
    /// The user interrupted the run (Ctrl-C).
    Interrupted,
    /// The state left the model's range (an overlap beyond what the
    /// contact law describes): what the observer saw is an error, not a
    /// result.
    OutOfRange,
}

/// What an observer tells the integrator after each state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Keep stepping.
    Continue,
    /// The observer has everything it needs: it will not change what it
    /// reports if the run goes on. A recorder that only records never says
    /// this; a run ends when every observer does (see the pair impl).
    Stop,
    /// End the run now, with what was measured so far, for the reason
    /// given; one observer's halt ends the run for all.
    Halt(Halt),
}

impl Flow {
    /// The more urgent of two flows: a halt over a stop over continuing.
    pub fn most_urgent(self, other: Flow) -> Flow {
        match (self, other) {
            (Flow::Halt(h), _) | (_, Flow::Halt(h)) => Flow::Halt(h),
            (Flow::Stop, _) | (_, Flow::Stop) => Flow::Stop,
            _ => Flow::Continue,
        }
    }
    /// Why the run ends after this flow, if it does.
    pub fn stop_reason(self) -> Option<crate::StopReason> {
        match self {
            Flow::Continue => None,
            Flow::Stop => Some(crate::StopReason::ObserverDone),
            Flow::Halt(Halt::MaxSteps) => Some(crate::StopReason::MaxSteps),
            Flow::Halt(Halt::Interrupted) => Some(crate::StopReason::Interrupted),
            Flow::Halt(Halt::OutOfRange) => Some(crate::StopReason::OutOfRange),
        }
    }
}

/// What a contact is doing at one instant (the branch of the loss law).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ContactMode {
    /// δ ≤ 0 (or no contact at a free end): no force.
    Open,
    /// δ > 0 on the loading branch, F = k δ^{3/2}.
    Loading,
    /// δ > 0 on the unloading branch, F = (1 − ω) k δ^{3/2} (a lossless
    /// contact whose overlap shrinks is reported here too).
    Unloading,
    /// δ > 0 held at dδ/dt = 0 by its neighbours, F between (1 − ω) and 1
    /// times k δ^{3/2} (the sliding mode of the loss law).
    Sliding,
}

impl ContactMode {
    /// 0 open, 1 loading, 2 unloading, 3 sliding (the series' `mode_c` columns).
    pub fn code(self) -> u8 {
        match self {
            ContactMode::Open => 0,
            ContactMode::Loading => 1,
            ContactMode::Unloading => 2,
            ContactMode::Sliding => 3,
        }
    }
}

/// Something fed every accepted state of a run (t = 0 included).
pub trait Observer {
    /// Looks at one state; returning [`Flow::Stop`] ends the run.
    fn observe(&mut self, view: &StepView<'_>) -> Flow;

    /// What this observer reads of the states inside a step
    /// ([`StepView::substep`]), asked once when a run starts; an adaptive
    /// integrator then fills only that much of them. States at a step's end
    /// are always complete. The default reads everything.
    fn substep_reads(&self) -> Reads {
        Reads::All
    }

    /// The step at which this observer halts the run whatever it sees
    /// (a budget of steps), asked once when a run starts. A run that would
    /// need more steps to reach its end time than an integrator accepts
    /// ([`crate::MAX_FIXED_STEPS`]) still runs when its budget is within
    /// that bound: it ends at the budget. The default is none.
    fn step_budget(&self) -> Option<u64> {
        None
    }

    /// Times (µs, increasing) at which this observer wants the state, asked
    /// once when a run starts: an adaptive integrator shows it its dense
    /// output at each of them (with [`StepView::sample`] set; a time 0 is
    /// the initial state), besides its steps. A fixed-step integrator's
    /// states are its steps; it ignores them. The default is none.
    fn sample_times(&self) -> &[f64] {
        &[]
    }
}

/// The part of a state inside a step that an observer reads
/// ([`Observer::substep_reads`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Reads {
    /// Every grain and contact.
    All,
    /// The contacts listed (0…N): their overlaps, rates, forces and modes,
    /// the displacements and velocities of the grains on either side, and
    /// the acceleration of a grain whose two contacts are both listed.
    /// Time, step and the scalar fields are set; every other entry of the
    /// view is left from an earlier state and must not be read. An empty
    /// list: the observer reads no grain or contact inside a step.
    Contacts(Vec<usize>),
}

impl Reads {
    /// What two observers read together.
    pub fn union(self, other: Reads) -> Reads {
        match (self, other) {
            (Reads::Contacts(mut a), Reads::Contacts(b)) => {
                a.extend(b);
                a.sort_unstable();
                a.dedup();
                Reads::Contacts(a)
            }
            _ => Reads::All,
        }
    }
}

/// A read-only view of the integrator's state at one time.
///
/// Grains are 0-based here (grain 1 of the paper is index 0); contacts are
/// numbered 0…N as in `hertzchain_core`.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// Time, µs.
    pub t_us: f64,
    /// Steps taken so far.
    pub step: u64,
    /// Whether this state lies inside a step (an integrator's dense output)
    /// rather than at its end.
    pub substep: bool,
    /// Whether this state is one of the uniformly spaced samples an
    /// adaptive integrator was asked for (RK45's `sample_us`).
    pub sample: bool,
    /// The branch of each lossy contact where the integrator tracks it
    /// (RK45), else empty.
    pub(crate) modes: &'a [ContactMode],
    /// Contacts held in the sliding mode (Verlet), else empty.
    pub(crate) held: &'a [bool],
    pub(crate) u: &'a [f64],
    pub(crate) v: &'a [f64],
    pub(crate) a: &'a [f64],
    pub(crate) f: &'a [f64],
    /// The contact table the run uses.
    pub table: &'a ContactTable,
    /// The uniform body acceleration (gravity), mm/µs²; 0 without one.
    pub g: f64,
    /// External forces on the grains, kN (padded; empty without any).
    pub(crate) ext: &'a [f64],
    /// The power the drive (moving walls, external forces) puts into the
    /// chain at this instant, J/µs; 0 without a drive.
    pub drive_power: f64,
}

impl<'a> StepView<'a> {
    /// Builds a view from padded arrays (length N + 2, walls at both ends)
    /// and contact forces (length N + 1).
    pub fn new(
        t_us: f64,
        step: u64,
        u: &'a [f64],
        v: &'a [f64],
        a: &'a [f64],
        f: &'a [f64],
        table: &'a ContactTable,
    ) -> Self {
        StepView {
            t_us,
            step,
            substep: false,
            sample: false,
            modes: &[],
            held: &[],
            u,
            v,
            a,
            f,
            table,
            g: 0.0,
            ext: &[],
            drive_power: 0.0,
        }
    }
    /// The external force on grain `i` (a `[[force]]` entry), kN; 0
    /// without one.
    #[inline]
    pub fn external_force_kn(&self, i: usize) -> f64 {
        self.ext.get(i + 1).copied().unwrap_or(0.0)
    }
    /// Displacement of the left (`right = false`) or right wall from its
    /// start, mm (0 for a fixed wall).
    #[inline]
    pub fn wall_displacement_mm(&self, right: bool) -> f64 {
        if right { self.u[self.u.len() - 1] } else { self.u[0] }
    }
    /// Number of grains N.
    #[inline]
    pub fn grains(&self) -> usize {
        self.u.len() - 2
    }
    /// Displacement of grain `i` from its initial position, mm.
    #[inline]
    pub fn displacement_mm(&self, i: usize) -> f64 {
        self.u[i + 1]
    }
    /// Velocity of grain `i`, mm/µs.
    #[inline]
    pub fn velocity_mm_per_us(&self, i: usize) -> f64 {
        self.v[i + 1]
    }
    /// Acceleration of grain `i`, mm/µs².
    #[inline]
    pub fn acceleration(&self, i: usize) -> f64 {
        self.a[i + 1]
    }
    /// Force on contact `c` (repulsive, ≥ 0), kN.
    #[inline]
    pub fn contact_force_kn(&self, c: usize) -> f64 {
        self.f[c]
    }
    /// Net force on grain `i`, positive towards grain N, kN.
    #[inline]
    pub fn net_force_kn(&self, i: usize) -> f64 {
        self.f[i] - self.f[i + 1]
    }
    /// Overlap of contact `c`, mm (negative when open).
    #[inline]
    pub fn overlap_mm(&self, c: usize) -> f64 {
        self.table.overlap_mm(c, self.u)
    }
    /// Rate dδ/dt of contact `c`, mm/µs.
    #[inline]
    pub fn overlap_rate(&self, c: usize) -> f64 {
        self.v[c] - self.v[c + 1]
    }
    /// What contact `c` is doing: open where δ ≤ 0 (to 1e-200 mm) or the contact is
    /// absent; else the branch the integrator applies (RK45's located
    /// branch; Verlet's held contacts as sliding, and unloading wherever its
    /// step-averaged force is below the loading force); for contacts without
    /// loss, loading while dδ/dt ≥ 0 and unloading while it is < 0.
    pub fn contact_mode(&self, c: usize) -> ContactMode {
        // Overlaps at rounding level below OPEN_BELOW_MM carry no force in
        // the fixed-step force loops: open.
        if !(self.overlap_mm(c) > hertzchain_contact::OPEN_BELOW_MM) || self.table.k()[c] == 0.0 {
            return ContactMode::Open;
        }
        if self.held.get(c) == Some(&true) {
            return ContactMode::Sliding;
        }
        if self.table.keep()[c] < 1.0 {
            if let Some(&m) = self.modes.get(c) {
                return m;
            }
            // A fixed-step integrator's force is the branch averaged over
            // its step: any reduction below the loading force is unloading.
            let loading = self.table.loading_force(c, self.overlap_mm(c));
            return if self.f[c] < loading * (1.0 - 1e-12) {
                ContactMode::Unloading
            } else {
                ContactMode::Loading
            };
        }
        if self.overlap_rate(c) < 0.0 {
            ContactMode::Unloading
        } else {
            ContactMode::Loading
        }
    }
    /// Whether contact `c` is held in the sliding mode: `contact_mode(c) ==
    /// ContactMode::Sliding`, without forming its overlap unless the
    /// integrator holds it (a probe's per-sample question).
    #[inline]
    pub fn contact_sliding(&self, c: usize) -> bool {
        let marked = self.held.get(c) == Some(&true) || self.modes.get(c) == Some(&ContactMode::Sliding);
        let sliding = marked && {
            let held = self.held.get(c) == Some(&true);
            let closed = self.overlap_mm(c) > hertzchain_contact::OPEN_BELOW_MM && self.table.k()[c] != 0.0;
            closed && (held || self.table.keep()[c] < 1.0)
        };
        debug_assert_eq!(sliding, self.contact_mode(c) == ContactMode::Sliding, "contact {c}");
        sliding
    }
    /// Padded displacements (walls at both ends).
    pub fn padded_displacements(&self) -> &'a [f64] {
        self.u
    }
    /// Padded velocities (walls at both ends).
    pub fn padded_velocities(&self) -> &'a [f64] {
        self.v
    }
    /// Kinetic energy Σ ½ m_i v_i², J.
    pub fn kinetic_energy_j(&self, mass_mg: &[f64]) -> f64 {
        mass_mg.iter().zip(&self.v[1..]).map(|(m, v)| 0.5 * m * v * v).sum()
    }
    /// Stored elastic energy along each contact's current branch, J.
    pub fn potential_energy_j(&self) -> f64 {
        self.table.potential_energy_j(self.u, self.v)
    }
    /// Potential energy of the body force, −g Σ m_i u_i (0 at the start and
    /// without a body force), J.
    pub fn body_potential_j(&self, mass_mg: &[f64]) -> f64 {
        if self.g == 0.0 {
            return 0.0;
        }
        -self.g * mass_mg.iter().zip(&self.u[1..]).map(|(m, u)| m * u).sum::<f64>()
    }
}

/// Observers compose: a pair is done when both are.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn observe(&mut self, view: &StepView<'_>) -> Flow {
        match (self.0.observe(view), self.1.observe(view)) {
            (Flow::Halt(h), _) | (_, Flow::Halt(h)) => Flow::Halt(h),
            (Flow::Stop, Flow::Stop) => Flow::Stop,
            _ => Flow::Continue,
        }
    }
    fn substep_reads(&self) -> Reads {
        self.0.substep_reads().union(self.1.substep_reads())
    }
}
