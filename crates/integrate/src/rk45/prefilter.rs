//! The event search's prefilter: a bound on an accepted step's dense
//! output that rules out every event at the search's probes before they
//! run (about 94 % of the steps of an elastic chain pass it). Builds with
//! debug assertions run the probes anyway and assert that none finds an
//! event where the bound passed.

use super::{Branch, Rk45};

/// The values at a step's event probes (θ ≥ 1/4) of a difference of two
/// bodies' dense outputs less `offset` ([`Rk45::probes_see_nothing`]): its
/// value at the step's start and bounds (lo, hi) on the probes' values.
/// `a`, `b`: the two bodies' dense coefficients.
#[inline(always)]
fn probe_range(a: [f64; 5], b: [f64; 5], offset: f64) -> (f64, f64, f64) {
    let d: [f64; 5] = std::array::from_fn(|k| a[k] - b[k]);
    let (v0, v1) = (d[0] - offset, d[0] + d[1] - offset);
    let mut size = offset.abs();
    for k in 0..5 {
        size += a[k].abs() + b[k].abs();
    }
    let m = 0.25 * (d[2].abs() + d[3].abs() + 0.25 * d[4].abs()) + 1e-12 * size;
    let quarter = 0.75 * v0 + 0.25 * v1;
    (v0, quarter.min(v1) - m, quarter.max(v1) + m)
}

/// Whether no event probe sees contact events: its overlap (from the
/// displacements' coefficients `ua`, `ub`) never touches or keeps its sign,
/// and with `switch` (the sign of its branch's switch function: +1 loading,
/// −1 unloading) the switch function (from the velocities' `va`, `vb`)
/// does not go from > 0 to ≤ 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn contact_quiet(
    ua: [f64; 5],
    ub: [f64; 5],
    va: [f64; 5],
    vb: [f64; 5],
    gap: f64,
    side: f64,
    switch: Option<f64>,
    d_tiny: f64,
) -> bool {
    let (untouched, one_sign) = overlap_quiet(ua, ub, gap, side, d_tiny);
    let no_switch = switch.is_none_or(|s| {
        let (r0, lo, hi) = probe_range(va, vb, 0.0);
        let (g0, lo, hi) = (s * r0, (s * lo).min(s * hi), (s * lo).max(s * hi));
        (lo > 0.0) | ((hi < 0.0) & (g0 <= 0.0))
    });
    untouched | (one_sign & no_switch)
}

/// A contact's overlap at the event probes: whether no probe sees it
/// touch (all below `d_tiny`), and whether none sees its sign change
/// against the value the search starts from (`side`: the sign after the
/// contact's last event, which replaces a start within `d_tiny` of 0).
#[inline(always)]
fn overlap_quiet(a: [f64; 5], b: [f64; 5], gap: f64, side: f64, d_tiny: f64) -> (bool, bool) {
    let (d0, lo, hi) = probe_range(a, b, gap);
    let a0 = if side != 0.0 && d0.abs() < d_tiny {
        side * d_tiny * 1e-3
    } else {
        d0
    };
    let untouched = (a0 <= d_tiny) & (hi < d_tiny);
    let one_sign = ((lo > 0.0) & (a0 >= 0.0)) | ((hi < 0.0) & (a0 <= 0.0));
    (untouched, one_sign)
}

impl<'c> Rk45<'c> {
    /// Whether no event probe of the step just prepared can see an event
    /// of a contact of the window, from a bound on the dense output, so
    /// that the probes need not run (without a sliding contact; `LOSSY`:
    /// the lossy contacts' loss switches too). A contact's overlap departs
    /// from the straight line through its values at the step's ends, d₀ and
    /// d₁, by at most m = (|D₂| + |D₃| + |D₄|/4)/4 (D_k the difference of
    /// its two grains' dense coefficients; θ(1 − θ) ≤ 1/4), plus 1e-12 of
    /// the terms' size for the probes' rounding; at the probes (θ ≥ 1/4)
    /// the line runs between 3/4 d₀ + 1/4 d₁ and d₁. A contact passes if
    /// every probe then stays below `d_tiny` (no touch), or its overlap
    /// keeps one sign that the search's start value does not contradict
    /// (no close or open) and, lossy, its switch function (the rate,
    /// bounded the same way from the velocities' coefficients, signed for
    /// its branch) does not go from > 0 to ≤ 0. Not with a drive (the
    /// walls move).
    #[inline(always)]
    pub(super) fn probes_see_nothing<const LOSSY: bool>(&self) -> bool {
        let (n, w) = (self.n, self.window.live);
        let r = self.rcont.each_ref().map(|x| x.as_slice());
        let (gap, active, side) = (&self.table.gap_mm()[..=n], &self.active[..=n], &self.side[..=n]);
        let (lossy, branch) = (&self.lossy[..=n], &self.branch[..=n]);
        let d_tiny = self.d_tiny;
        // One contact from the dense coefficients of the bodies on its two
        // sides (displacements `ua`, `ub`; velocities `va`, `vb`).
        // (A function, not a closure, so that it is inlined into the
        // AVX2 step with the rest: a closure is compiled on its own, for
        // the baseline target.)
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn pass_one<const LOSSY: bool>(
            quiet: (bool, bool, Branch, f64, f64, f64),
            ua: [f64; 5],
            ub: [f64; 5],
            va: [f64; 5],
            vb: [f64; 5],
        ) -> bool {
            let (active, lossy, branch, gap, side, d_tiny) = quiet;
            let switch = LOSSY && lossy;
            let sign = if branch == Branch::Unloading { -1.0 } else { 1.0 };
            !active | contact_quiet(ua, ub, va, vb, gap, side, switch.then_some(sign), d_tiny)
        }
        let of = |c: usize| (active[c], lossy[c], branch[c], gap[c], side[c], d_tiny);
        let grain = |at: usize, i: usize| -> [f64; 5] { std::array::from_fn(|k| r[k][at + i]) };
        // A wall at rest: its position alone.
        let wall = |u: f64| [u, 0.0, 0.0, 0.0, 0.0];
        let still = [0.0; 5];
        // The walls' contacts, then the interior ones (contacts
        // 1 ..= min(w, N − 1), between grains c − 1 and c) through slices.
        let mut nothing = pass_one::<LOSSY>(of(0), wall(self.walls[0].u_mm), grain(0, 0), still, grain(n, 0));
        if w == n {
            nothing &= pass_one::<LOSSY>(of(n), grain(0, n - 1), wall(self.walls[1].u_mm), grain(n, n - 1), still);
        }
        let hi = w.min(n - 1);
        if hi >= 1 {
            let ul: [&[f64]; 5] = std::array::from_fn(|k| &r[k][..hi]);
            let ur: [&[f64]; 5] = std::array::from_fn(|k| &r[k][1..=hi]);
            let vl: [&[f64]; 5] = std::array::from_fn(|k| &r[k][n..n + hi]);
            let vr: [&[f64]; 5] = std::array::from_fn(|k| &r[k][n + 1..=n + hi]);
            let (gap, active, side) = (&gap[1..=hi], &active[1..=hi], &side[1..=hi]);
            let (lossy, branch) = (&lossy[1..=hi], &branch[1..=hi]);
            for j in 0..hi {
                let at = |x: &[&[f64]; 5]| -> [f64; 5] { std::array::from_fn(|k| x[k][j]) };
                let (va, vb) = if LOSSY { (at(&vl), at(&vr)) } else { (still, still) };
                let switch = LOSSY && lossy[j];
                let sign = if branch[j] == Branch::Unloading { -1.0 } else { 1.0 };
                nothing &= !active[j]
                    | contact_quiet(
                        at(&ul),
                        at(&ur),
                        va,
                        vb,
                        gap[j],
                        side[j],
                        switch.then_some(sign),
                        d_tiny,
                    );
            }
        }
        nothing
    }
}
