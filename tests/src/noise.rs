//! Seeded Gaussian noise for synthetic measurements (the calibration's
//! test and its worked example draw the same numbers).

/// A seeded standard normal: xorshift64 and Box–Muller.
#[derive(Clone, Debug)]
pub struct Gauss(pub u64);

impl Gauss {
    /// A uniform draw in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal draw.
    pub fn next_normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_draws_have_mean_zero_and_unit_variance() {
        let mut g = Gauss(0x9E37_79B9_7F4A_7C15);
        let x: Vec<f64> = (0..20_000).map(|_| g.next_normal()).collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / x.len() as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.03, "{mean} {var}");
    }
}
