//! Which compiled copy of the lane code runs: AVX2 where the CPU has it, else the portable one.
//!
//! The packet traversal, the camera's ray generation and the eight-lane shading are each
//! written once over the lanes (a `LaneFn`) and compiled twice by `Simd::run`: for the target's
//! baseline, and inside a `#[target_feature(enable = "avx2")]` function, into which the
//! `#[inline(always)]` body and every lane operation it calls are inlined. `Simd::detect` picks
//! one copy per process.

use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
use crate::num::lanes::Avx;
use crate::num::lanes::Portable;
use crate::num::real::Wide;

/// Code written once over the lanes, run in the copy a `Simd` names (`Simd::run`).
pub(crate) trait LaneFn {
    /// What the code returns.
    type Output;
    /// The body for lanes `V`; `#[inline(always)]` in every impl, so each copy gets its own.
    fn run<V: Wide>(self) -> Self::Output;
}

/// The AVX2 copy of `f`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<F: LaneFn>(f: F) -> F::Output {
    f.run::<Avx>()
}

/// Which compiled copy of the lane code runs.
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

    /// Runs `f` in this copy (the portable one where this CPU lacks AVX2).
    #[inline]
    pub(crate) fn run<F: LaneFn>(self, f: F) -> F::Output {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 (checked by `available`, a cached feature bit).
            Simd::Avx2 if self.available() => unsafe { run_avx2(f) },
            _ => f.run::<Portable>(),
        }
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
