//! The first peak of a contact force as the ratio probe finds it: the loading
//! branch's supremum at a loss switch, the drop that confirms a peak, the
//! samples a probe reads of a contact.

use crate::peak::{FirstMax, PROMINENCE, Peak, Sample};
use hertzchain_contact::ContactLaw;

/// Samples a force finder waits, after the applied force left the loading
/// branch, for the overlap's maximum to be located (a kink maximum takes
/// two samples to resolve) before it takes the overlap at the drop.
const DROP_WAIT: u8 = 4;

/// A drop of the applied force below the loading branch that no maximum
/// of δ explains (yet).
#[derive(Clone, Copy, Debug)]
struct Drop {
    /// Samples seen since the drop.
    waited: u8,
    /// Whether the contact left the loading branch (dδ/dt < 0 or held) at
    /// one of them.
    yielded: bool,
    /// The overlap at the drop.
    at: Peak,
}

/// One contact's state as [`RatioProbe::push`] reads it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactSample {
    /// Overlap δ, mm.
    pub overlap_mm: f64,
    /// dδ/dt, mm/µs.
    pub rate: f64,
    /// The force the integrator applies, kN.
    pub force_kn: f64,
    /// Held at dδ/dt = 0 in the sliding mode of the loss law.
    pub held: bool,
}

impl ContactSample {
    /// Contact `c` of the state `s`.
    #[inline]
    pub fn of(s: &hertzchain_integrate::StepView<'_>, c: usize) -> Self {
        ContactSample {
            overlap_mm: s.overlap_mm(c),
            rate: s.overlap_rate(c),
            force_kn: s.contact_force_kn(c),
            held: s.contact_sliding(c),
        }
    }
}

/// The first peaks of one contact's force: the applied force's (F_in,
/// F_out) and the overlap's (the compression maximum).
///
/// The applied force f = m k δ^{3/2} is the loading force times a branch
/// factor m ≤ 1: 1 while loading, 1 − ω while unloading, λ ∈ [1 − ω, 1]
/// while held in the sliding mode. Its first maximum lies where the
/// overlap stops growing: a smooth maximum of δ (ω = 0), or a jump down
/// where the contact leaves the loading branch (to unloading or sliding)
/// at dδ/dt = 0; its value is then the left limit, the loading force at
/// that overlap. So the overlap's maxima are the candidates (located on the
/// Hermite interpolant, kinks included), and one counts as the force's peak
/// once the applied force has fallen [`PROMINENCE`] below its loading
/// value. Where the force drops with no maximum of δ located (the overlap
/// held on a plateau, its rate a rounding-level positive number), the
/// overlap at the drop is taken after [`DROP_WAIT`] samples. The overlap's
/// own first peak (prominence on δ) is kept beside it: where a held
/// contact later compresses further, it is the later compression maximum.
#[derive(Clone, Debug)]
pub(super) struct ForcePeak {
    k: f64,
    law: ContactLaw,
    /// The contact's static overlap (a precompression; else 0), mm: the
    /// finder follows the dynamic overlap δ − δ0.
    pub(super) delta0: f64,
    /// Its static force, kN: peaks are reported as the dynamic force
    /// F(δ) − F0.
    f0: f64,
    delta: FirstMax,
    found: Option<Peak>,
    dropped: Option<Drop>,
    prev: Option<Sample>,
}

impl ForcePeak {
    pub(super) fn new(law: ContactLaw, k: f64, threshold_mm: f64, delta0: f64, f0: f64) -> Self {
        ForcePeak {
            k,
            law,
            delta0,
            f0,
            delta: FirstMax::new(threshold_mm),
            found: None,
            dropped: None,
            prev: None,
        }
    }

    #[inline(always)]
    pub(super) fn push(&mut self, s: Sample, f_applied: f64, yielding: bool) {
        let s = Sample {
            y: s.y - self.delta0,
            ..s
        };
        self.delta.push(s);
        let prev = self.prev.replace(s);
        if self.found.is_some() {
            return;
        }
        if let Some(c) = self.delta.candidate() {
            if f_applied < self.loading(c.value) * (1.0 - PROMINENCE) {
                self.found = Some(c);
            }
            return;
        }
        match self.dropped {
            // The force fell and no maximum of δ was located since: the
            // overlap at the drop, if the contact really left the loading
            // branch (dδ/dt < 0 or held) at a sample of the wait — a dip of
            // a step or of a brief sliding episode is a maximum, even if the
            // force recovers at once. A fixed step's blended force can dip
            // by itself at a grazing touch of dδ/dt = 0 (the extrapolated
            // rate crosses zero, the real one turns back): no maximum.
            Some(d) if d.waited + 1 >= DROP_WAIT => {
                if d.yielded || yielding {
                    self.found = Some(d.at);
                } else {
                    self.dropped = None;
                }
            }
            Some(d) => {
                self.dropped = Some(Drop {
                    waited: d.waited + 1,
                    yielded: d.yielded || yielding,
                    at: d.at,
                })
            }
            None if s.y >= self.delta.threshold() && f_applied < self.loading(s.y) * (1.0 - PROMINENCE) => {
                let at = match prev {
                    Some(p) if p.y > s.y => Peak { t_us: p.t, value: p.y },
                    _ => Peak { t_us: s.t, value: s.y },
                };
                self.dropped = Some(Drop {
                    waited: 0,
                    yielded: yielding,
                    at,
                });
            }
            None => {}
        }
    }

    pub(super) fn done(&self) -> bool {
        self.found.is_some() && self.delta.done()
    }

    /// The loading force at dynamic overlap `y`, kN.
    #[inline]
    fn loading(&self, y: f64) -> f64 {
        self.law.force(self.k, y + self.delta0)
    }

    fn force(&self, p: Peak) -> Peak {
        Peak {
            t_us: p.t_us,
            value: self.dynamic(p.value),
        }
    }

    /// The dynamic force F(δ0 + y) − F(δ0), kN: by its Taylor series where
    /// y ≪ δ0 (the difference would cancel to rounding, even to 0).
    fn dynamic(&self, y: f64) -> f64 {
        if self.delta0 > 0.0 && y.abs() < 1e-4 * self.delta0 {
            let n = self.law.exponent();
            let x = y / self.delta0;
            self.f0 * n * x * (1.0 + 0.5 * (n - 1.0) * x * (1.0 + (n - 2.0) * x / 3.0))
        } else {
            self.loading(y) - self.f0
        }
    }

    /// The applied force's first peak (kN), and whether it is confirmed.
    pub(super) fn peak(&self) -> Option<(Peak, bool)> {
        match self.found {
            Some(p) => Some((self.force(p), true)),
            None => self.delta.peak().map(|p| (self.force(p), false)),
        }
    }

    /// The overlap's first peak as a force (kN), and whether it is confirmed.
    pub(super) fn compression(&self) -> Option<(Peak, bool)> {
        self.delta.peak().map(|p| (self.force(p), self.delta.done()))
    }

    /// The noise floor in force units, kN.
    pub(super) fn floor_kn(&self) -> f64 {
        self.dynamic(self.delta.threshold())
    }
}
