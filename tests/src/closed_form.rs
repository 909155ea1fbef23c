//! Closed forms the tests and the studies (`cargo xtask reproduce
//! --study`) compare hertzchain with: the linear chain's Bessel solution.

/// J_n(x) by the trapezoid rule on Bessel's integral (1/π) ∫₀^π cos(nτ −
/// x sin τ) dτ: the integrand is smooth and periodic, so the rule converges
/// geometrically once its points outnumber n + x.
pub fn bessel_j(n: i32, x: f64) -> f64 {
    let m = 4000;
    let h = std::f64::consts::PI / m as f64;
    let f = |t: f64| (f64::from(n) * t - x * t.sin()).cos();
    let inner: f64 = (1..m).map(|i| f(i as f64 * h)).sum();
    (inner + 0.5 * (f(0.0) + f(std::f64::consts::PI))) * h / std::f64::consts::PI
}

/// The velocity of grain j (from 1) of a linear chain (spring k, mass m)
/// behind a fixed wall when grain 1 is struck at v0, in units of v0, at
/// x = ω t with ω = 2 √(k/m): by the image method (grain −1 struck at −v0
/// keeps the wall's grain 0 at rest) v_j = J_{2j−2}(x) − J_{2j+2}(x).
pub fn linear_velocity(j: i32, x: f64) -> f64 {
    bessel_j(2 * j - 2, x) - bessel_j(2 * j + 2, x)
}

/// The first maximum of `f` above `floor` on x ∈ (from, 400): a scan in
/// steps of 0.01, then bisection on the centred difference.
pub fn first_max(f: &dyn Fn(f64) -> f64, floor: f64, from: f64) -> f64 {
    let slope = |x: f64| f(x + 1e-6) - f(x - 1e-6);
    let mut x = from;
    while x < 400.0 {
        if slope(x) > 0.0 && slope(x + 0.01) <= 0.0 && f(x) > floor {
            let (mut lo, mut hi) = (x, x + 0.01);
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if slope(mid) > 0.0 { lo = mid } else { hi = mid }
            }
            return 0.5 * (lo + hi);
        }
        x += 0.01;
    }
    panic!("no maximum");
}

/// The first x from `from` stepping by `step` (either way) where `f` falls
/// to `level`, refined by bisection.
pub fn crossing(f: &dyn Fn(f64) -> f64, level: f64, from: f64, step: f64) -> f64 {
    let mut x = from;
    while f(x + step) > level {
        x += step;
    }
    let (mut a, mut b) = (x, x + step);
    for _ in 0..60 {
        let mid = 0.5 * (a + b);
        if f(mid) > level { a = mid } else { b = mid }
    }
    0.5 * (a + b)
}

/// The leading pulse of a struck linear chain behind a wall, as
/// `run --wave A,B` measures it: (speed, x at B's peak, B's peak velocity
/// over v0, width in grains) for ω = 2 √(k/m), x = ω t and the centres'
/// spacing at rest.
pub fn linear_chain_wave(a: i32, b: i32, omega: f64, spacing: f64) -> (f64, f64, f64, f64) {
    // (J_ν's first maximum lies beyond ν: the scans start a little before
    // the orders 2A − 2 and 2B − 2, where the functions are still tiny.)
    let xa = first_max(&|x| linear_velocity(a, x), 1e-3, f64::from(2 * a - 8));
    let xb = first_max(&|x| linear_velocity(b, x), 1e-3, f64::from(2 * b - 8));
    let peak = linear_velocity(b, xb);
    let half = |x: f64| linear_velocity(b, x);
    let (x0, x1) = (
        crossing(&half, 0.5 * peak, xb, -0.01),
        crossing(&half, 0.5 * peak, xb, 0.01),
    );
    let speed = f64::from(b - a) * spacing * omega / (xb - xa);
    let width = (x1 - x0) / omega * speed / spacing;
    (speed, xb, peak, width)
}
