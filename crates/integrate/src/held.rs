//! The tridiagonal solve for runs of contacts held at dδ/dt = 0 (the
//! sliding mode of the loss law), shared by the RK45 reference and Verlet.

/// Solves every run of consecutive contacts c ≤ n with `held(c)` for the
/// forces that give them relative acceleration `target(c)`, their
/// neighbours' forces fixed:
/// im_c f_{c−1} − (im_c + im_{c+1}) f_c + im_{c+1} f_{c+1} = target(c)
/// (padded inverse masses `im`, 0 at the walls; Thomas algorithm in the
/// scratch `cp`, `dp`, each at least n + 1 long).
pub(crate) fn solve_held_runs(
    f: &mut [f64],
    n: usize,
    held: impl Fn(usize) -> bool,
    im: &[f64],
    target: impl Fn(usize) -> f64,
    cp: &mut [f64],
    dp: &mut [f64],
) {
    let mut c = 0;
    while c <= n {
        if !held(c) {
            c += 1;
            continue;
        }
        let start = c;
        while c <= n && held(c) {
            c += 1;
        }
        for (j, cc) in (start..c).enumerate() {
            let sub = im[cc];
            let diag = -(im[cc] + im[cc + 1]);
            let sup = im[cc + 1];
            let mut rhs = target(cc);
            if j == 0 && cc > 0 {
                rhs -= sub * f[cc - 1];
            }
            if cc + 1 == c && cc < n {
                rhs -= sup * f[cc + 1];
            }
            if j == 0 {
                cp[j] = sup / diag;
                dp[j] = rhs / diag;
            } else {
                let m = diag - sub * cp[j - 1];
                cp[j] = sup / m;
                dp[j] = (rhs - sub * dp[j - 1]) / m;
            }
        }
        let len = c - start;
        for j in (0..len).rev() {
            f[start + j] = if j + 1 == len {
                dp[j]
            } else {
                dp[j] - cp[j] * f[start + j + 1]
            };
        }
    }
}

/// The part of contact c's relative acceleration a_c − a_{c+1} that a
/// uniform body acceleration `g` gives (padded bodies: 1…n grains, 0 and
/// n + 1 walls): −g at the left wall, +g at the right, 0 between grains.
#[inline]
pub(crate) fn body_relative_accel(c: usize, n: usize, g: f64) -> f64 {
    let on = |p: usize| if (1..=n).contains(&p) { g } else { 0.0 };
    on(c) - on(c + 1)
}
