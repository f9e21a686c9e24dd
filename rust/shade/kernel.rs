//! Kernels: which optional work the shading loop does, as compile-time constants (`Fixed`) or
//! run-time flags (`General`, the benchmark baseline of the specialisation).
//!
//! `render::render` picks the `Fixed` kernel compiled for exactly the `Effects` of the plan:
//! each flag is a const generic, so an absent effect's code is not in the loop at all.

use crate::render::plan::Effects;

/// Which optional work a kernel does. `Fixed` answers from const generics (the branches fold
/// away at compile time); `General` reads flags at run time.
pub trait Kernel: Copy + Send + Sync {
    /// Evaluate the specular lobe.
    fn specular(self) -> bool;
    /// Trace occlusion rays for shadow-casting lights.
    fn shadows(self) -> bool;
    /// Trace mirror reflection rays.
    fn reflections(self) -> bool;
    /// Accumulate per-term outputs.
    fn terms(self) -> bool;
    /// Interpolate vertex normals.
    fn smooth(self) -> bool;
    /// Resolve textures and vertex colours at each hit (`shade/varying.rs`).
    fn varying(self) -> bool;
    /// Iterate lights by type (true) or one mixed list with a match per light (false).
    fn typed_lights(self) -> bool;
}

/// A kernel compiled for one combination of effects.
#[derive(Clone, Copy, Debug, Default)]
pub struct Fixed<
    const SPEC: bool,
    const SHADOW: bool,
    const REFL: bool,
    const TERMS: bool,
    const SMOOTH: bool,
    const VARY: bool,
>;

impl<
        const SPEC: bool,
        const SHADOW: bool,
        const REFL: bool,
        const TERMS: bool,
        const SMOOTH: bool,
        const VARY: bool,
    > Kernel for Fixed<SPEC, SHADOW, REFL, TERMS, SMOOTH, VARY>
{
    #[inline(always)]
    fn specular(self) -> bool {
        SPEC
    }
    #[inline(always)]
    fn shadows(self) -> bool {
        SHADOW
    }
    #[inline(always)]
    fn reflections(self) -> bool {
        REFL
    }
    #[inline(always)]
    fn terms(self) -> bool {
        TERMS
    }
    #[inline(always)]
    fn smooth(self) -> bool {
        SMOOTH
    }
    #[inline(always)]
    fn varying(self) -> bool {
        VARY
    }
    #[inline(always)]
    fn typed_lights(self) -> bool {
        true
    }
}

/// The one general kernel: every effect behind a run-time branch (benchmark baseline).
#[derive(Clone, Copy, Debug)]
pub struct General(pub Effects);

impl Kernel for General {
    #[inline(always)]
    fn specular(self) -> bool {
        self.0.specular
    }
    #[inline(always)]
    fn shadows(self) -> bool {
        self.0.shadows
    }
    #[inline(always)]
    fn reflections(self) -> bool {
        self.0.reflections
    }
    #[inline(always)]
    fn terms(self) -> bool {
        self.0.terms
    }
    #[inline(always)]
    fn smooth(self) -> bool {
        self.0.smooth
    }
    #[inline(always)]
    fn varying(self) -> bool {
        self.0.varying
    }
    #[inline(always)]
    fn typed_lights(self) -> bool {
        false
    }
}
