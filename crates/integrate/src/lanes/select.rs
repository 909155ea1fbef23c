//! Which lane kernel runs: the widest the CPU supports, detected at run time,
//! or one asked for by name.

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
