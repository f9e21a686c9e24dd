//! Which compiled copy of the lane code runs: AVX2 where the CPU has it, else the portable one.
//!
//! The packet traversal, the camera's ray generation and the eight-lane shading are each
//! compiled twice over `Lanes` (`lanes.rs`): once for the target's baseline and once inside a
//! `#[target_feature(enable = "avx2")]` function. `Simd::detect` picks one per process.

use std::sync::OnceLock;

/// Which compiled copy of the packet code runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// Baseline x86-64 (SSE2) or the target's default: runs everywhere.
    Portable,
    /// AVX2 (8 lanes per instruction); used only where the CPU has it.
    Avx2,
}

impl Simd {
    /// The fastest copy this CPU runs, decided once; `PHONGTRACE_SIMD=portable` forces the
    /// portable one.
    pub fn detect() -> Simd {
        static CHOICE: OnceLock<Simd> = OnceLock::new();
        *CHOICE.get_or_init(|| {
            let forced = std::env::var("PHONGTRACE_SIMD").is_ok_and(|v| v == "portable");
            if !forced && Simd::Avx2.available() {
                Simd::Avx2
            } else {
                Simd::Portable
            }
        })
    }

    /// True when this CPU can run this copy.
    pub fn available(self) -> bool {
        match self {
            Simd::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            Simd::Avx2 => false,
        }
    }
}
