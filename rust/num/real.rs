//! `Real`: the number type the shading model (`shade/model.rs`) is written over, and `Vector`,
//! its three-component vector (`V3<R>` for any `Real`, `glam::Vec3A` for one f32 hit).
//!
//! Implemented by `f32` (the fast path's one-hit shading: per-term outputs, mirrors), `f64`
//! (`precision="f64"`) and the eight-lane types of `lanes.rs` (`Portable`, `Avx`: eight hits
//! at once). A comparison gives a `Mask`: `bool` for scalars, a lane mask for lanes, so a
//! formula's branches are written once as `select`s and every type runs the same operations
//! in the same order. Each operation is one correctly rounded IEEE operation (no FMA, no
//! approximate reciprocal); `min(a, b)` is `a < b ? a : b` and `max(a, b)` is `a > b ? a : b`,
//! the semantics of `minps`/`maxps`, for every type. Powers differ by design: scalars call
//! `powf`, lanes a polynomial (`pow01_lanes`, relative error below 2e-7 (1 + |log2 x^y|)),
//! which is why the lane and scalar f32 paths agree to a few ulps rather than bit for bit.
//!
//! The tolerances that depend on the precision are associated constants, defined here once:
//!
//! | constant | f32 (and lanes) | f64 | guards |
//! |---|---|---|---|
//! | `TINY_LEN2` | 1e-12 | 1e-24 | `|L + V|^2` with no halfway vector; an interpolated normal whose vertex normals cancel |
//! | `SHADOW_SHORTEN` | 1e-5 | 1e-9 | a shadow ray toward a light at distance `r` stops at `r (1 - SHADOW_SHORTEN)`, so the light's own surface never occludes it |
//!
//! Both are about 100 ulps of 1 in their precision: far above rounding, far below any
//! distance or cosine a scene resolves.

#[cfg(target_arch = "x86_64")]
use super::lanes::Avx;
use super::lanes::{Lanes, Portable};

/// A number the model runs on: a scalar (`f32`, `f64`) or eight f32 lanes.
pub trait Real: Copy {
    /// The result of a comparison: `bool`, or a lane mask.
    type Mask: Copy + std::fmt::Debug;
    /// The scalar of one lane: the type of constants and light parameters.
    type Scalar: Copy + PartialEq + From<f32>;
    /// Squared lengths below this have no usable direction (see the module table).
    const TINY_LEN2: Self::Scalar;
    /// Relative shortening of shadow rays toward a light at a finite distance.
    const SHADOW_SHORTEN: Self::Scalar;
    /// The largest finite value: intensities and colours saturate here.
    const MAX: Self::Scalar;
    /// The smallest positive normal value: powers below it are flushed to 0.
    const MIN_POSITIVE: Self::Scalar;
    /// Positive infinity: the distance of a directional light.
    const INFINITY: Self::Scalar;

    /// Every lane `s`.
    fn splat(s: Self::Scalar) -> Self;
    /// Every lane `s`, from an f32 constant (exact in every type).
    fn c(s: f32) -> Self;
    /// `self + o`.
    fn add(self, o: Self) -> Self;
    /// `self - o`.
    fn sub(self, o: Self) -> Self;
    /// `self * o`.
    fn mul(self, o: Self) -> Self;
    /// `self / o`.
    fn div(self, o: Self) -> Self;
    /// `self < o ? self : o`.
    fn min(self, o: Self) -> Self;
    /// `self > o ? self : o`.
    fn max(self, o: Self) -> Self;
    /// Correctly rounded square root.
    fn sqrt(self) -> Self;
    /// `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// Per lane `if mask { a } else { b }`.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// `a && b`.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a && !b`.
    fn and_not(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Bit `l` set where lane `l` of `m` is true (bit 0 for scalars).
    fn bits(m: Self::Mask) -> u32;
    /// The mask whose lane `l` is bit `l` of `bits`.
    fn mask(bits: u32) -> Self::Mask;
    /// `x^y` for `x` in [0, 1] and finite `y >= 0`, with `x^0 = 1` (also `0^0`).
    fn pow01(x: Self, y: Self) -> Self;
}

/// The lane types: `Lanes` that are also the model's `Real`.
pub(crate) trait Wide: Lanes + Real<Mask = Self, Scalar = f32> {}
impl Wide for Portable {}
#[cfg(target_arch = "x86_64")]
impl Wide for Avx {}

macro_rules! scalar_real {
    ($t:ty, $tiny:expr, $shorten:expr) => {
        impl Real for $t {
            type Mask = bool;
            type Scalar = $t;
            const TINY_LEN2: $t = $tiny;
            const SHADOW_SHORTEN: $t = $shorten;
            const MAX: $t = <$t>::MAX;
            const MIN_POSITIVE: $t = <$t>::MIN_POSITIVE;
            const INFINITY: $t = <$t>::INFINITY;
            #[inline(always)]
            fn splat(s: $t) -> Self {
                s
            }
            #[inline(always)]
            fn c(s: f32) -> Self {
                s as $t
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                self + o
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                self - o
            }
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                self * o
            }
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                self / o
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                if self < o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                if self > o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn ge(self, o: Self) -> bool {
                self >= o
            }
            #[inline(always)]
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn and(a: bool, b: bool) -> bool {
                a && b
            }
            #[inline(always)]
            fn and_not(a: bool, b: bool) -> bool {
                a && !b
            }
            #[inline(always)]
            fn bits(m: bool) -> u32 {
                u32::from(m)
            }
            #[inline(always)]
            fn mask(bits: u32) -> bool {
                bits & 1 != 0
            }
            #[inline(always)]
            fn pow01(x: Self, y: Self) -> Self {
                x.powf(y)
            }
        }
    };
}

scalar_real!(f32, 1e-12, 1e-5);
scalar_real!(f64, 1e-24, 1e-9);

macro_rules! lanes_real {
    ($t:ty) => {
        impl Real for $t {
            type Mask = $t;
            type Scalar = f32;
            const TINY_LEN2: f32 = <f32 as Real>::TINY_LEN2;
            const SHADOW_SHORTEN: f32 = <f32 as Real>::SHADOW_SHORTEN;
            const MAX: f32 = f32::MAX;
            const MIN_POSITIVE: f32 = f32::MIN_POSITIVE;
            const INFINITY: f32 = f32::INFINITY;
            #[inline(always)]
            fn splat(s: f32) -> Self {
                Lanes::splat(s)
            }
            #[inline(always)]
            fn c(s: f32) -> Self {
                Lanes::splat(s)
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Lanes::add(self, o)
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Lanes::sub(self, o)
            }
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Lanes::mul(self, o)
            }
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                Lanes::div(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                Lanes::min(self, o)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Lanes::max(self, o)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                Lanes::sqrt(self)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> Self {
                Lanes::lt(self, o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> Self {
                Lanes::gt(self, o)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Self {
                Lanes::le(o, self)
            }
            #[inline(always)]
            fn select(mask: Self, a: Self, b: Self) -> Self {
                <$t as Lanes>::select(mask, a, b)
            }
            #[inline(always)]
            fn and(a: Self, b: Self) -> Self {
                Lanes::and(a, b)
            }
            #[inline(always)]
            fn and_not(a: Self, b: Self) -> Self {
                Lanes::and_not(a, b)
            }
            #[inline(always)]
            fn bits(m: Self) -> u32 {
                Lanes::bits(m)
            }
            #[inline(always)]
            fn mask(bits: u32) -> Self {
                <$t as Lanes>::load(&std::array::from_fn(|l| {
                    f32::from_bits(if bits >> l & 1 != 0 { u32::MAX } else { 0 })
                }))
            }
            #[inline(always)]
            fn pow01(x: Self, y: Self) -> Self {
                pow01_lanes(x, y)
            }
        }
    };
}

lanes_real!(Portable);
#[cfg(target_arch = "x86_64")]
lanes_real!(Avx);

/// `x^y` for `x` in [0, 1] and finite `y >= 0`, as `2^(y log2 x)`: `x^0 = 1` for every `x`
/// (also `0^0`), `0^y = 0` for `y > 0`, and 0 wherever the result is below `2^-126`.
///
/// `log2 x = e + log2 m` with `m` in [sqrt(1/2), sqrt(2)) and `ln m = 2 atanh(t)`,
/// `t = (m - 1) / (m + 1)`, `|t| < 0.172`, by its series to `t^9` (truncation below 3e-10);
/// `2^f`, `|f| <= 1/2`, by the Taylor series of `e^(f ln 2)` to degree 7 (below 6e-9).
/// Subnormal `x` is scaled by `2^24` first.
#[inline(always)]
pub(crate) fn pow01_lanes<V: Lanes>(x: V, y: V) -> V {
    let splat = V::splat;
    let tiny = x.lt(splat(f32::MIN_POSITIVE));
    let (e, m) = V::select(tiny, x.mul(splat(16_777_216.0)), x).split_exponent();
    let e = V::select(tiny, e.sub(splat(24.0)), e);
    let big = m.gt(splat(std::f32::consts::SQRT_2));
    let m = V::select(big, m.mul(splat(0.5)), m);
    let e = V::select(big, e.add(splat(1.0)), e);
    let t = m.sub(splat(1.0)).div(m.add(splat(1.0)));
    let t2 = t.mul(t);
    let series = splat(1.0 / 9.0)
        .mul(t2)
        .add(splat(1.0 / 7.0))
        .mul(t2)
        .add(splat(1.0 / 5.0))
        .mul(t2)
        .add(splat(1.0 / 3.0))
        .mul(t2)
        .add(splat(1.0));
    let ln_m = splat(2.0).mul(t).mul(series);
    let log2x = e.add(ln_m.mul(splat(std::f32::consts::LOG2_E)));
    // x = 0: e = -151 and m = 1 (bits of 0 scaled), so z <= -151 y: 0 for y > 0, no -inf.
    let z = y.mul(log2x);
    let zc = z.max(splat(-126.0));
    let n = zc.round();
    let u = zc.sub(n).mul(splat(std::f32::consts::LN_2));
    let mut p = splat(1.0 / 5040.0);
    for c in [720.0, 120.0, 24.0, 6.0, 2.0, 1.0, 1.0] {
        p = p.mul(u).add(splat(1.0 / c));
    }
    let r = V::select(z.lt(splat(-126.0)), splat(0.0), p.mul(n.pow2i()));
    V::select(y.eq(splat(0.0)), splat(1.0), r)
}

/// A three-component vector over a `Real` (a point, a direction or an RGB colour): what the
/// model's formulas are written over. `V3<R>` is the vector of any `Real` (eight vectors in
/// structure-of-arrays form for lanes); `glam::Vec3A` is the f32 one, so one hit is shaded with
/// SSE operations. Both give the same IEEE results: each method is one correctly rounded
/// operation per component, `dot` is `(x x' + y y') + z z'` and `normalize` is `a / |a|`.
pub trait Vector: Copy {
    /// The number type of the components.
    type R: Real;
    /// From three scalars.
    fn new(
        x: <Self::R as Real>::Scalar,
        y: <Self::R as Real>::Scalar,
        z: <Self::R as Real>::Scalar,
    ) -> Self;
    /// Every component the f32 constant `s` (exact in every type).
    fn c(s: f32) -> Self;
    /// Component-wise `self + o`.
    fn add(self, o: Self) -> Self;
    /// Component-wise `self - o`.
    fn sub(self, o: Self) -> Self;
    /// Component-wise `self * o`.
    fn mul(self, o: Self) -> Self;
    /// `self * s`.
    fn scale(self, s: Self::R) -> Self;
    /// `self / s`.
    fn div(self, s: Self::R) -> Self;
    /// Component-wise `min(self, s)`.
    fn min(self, s: Self::R) -> Self;
    /// `(x x' + y y') + z z'`.
    fn dot(self, o: Self) -> Self::R;
    /// `(a.y b.z - a.z b.y, a.z b.x - a.x b.z, a.x b.y - a.y b.x)`.
    fn cross(self, o: Self) -> Self;
    /// `self / |self|`.
    fn normalize(self) -> Self;
    /// `-self`.
    fn neg(self) -> Self;
    /// Per lane `if mask { a } else { b }`.
    fn select(mask: <Self::R as Real>::Mask, a: Self, b: Self) -> Self;
}

/// A three-component vector of `R`; for lanes, eight vectors in structure-of-arrays form.
#[derive(Clone, Copy, Debug)]
pub struct V3<R>(pub [R; 3]);

impl<R: Real> Vector for V3<R> {
    type R = R;
    #[inline(always)]
    fn new(x: R::Scalar, y: R::Scalar, z: R::Scalar) -> Self {
        V3([R::splat(x), R::splat(y), R::splat(z)])
    }
    #[inline(always)]
    fn c(s: f32) -> Self {
        V3([R::c(s); 3])
    }
    // No closures in these: a closure does not get an AVX2 caller's target feature, and the
    // intrinsics would not be inlined into it.
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3([
            self.0[0].add(o.0[0]),
            self.0[1].add(o.0[1]),
            self.0[2].add(o.0[2]),
        ])
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3([
            self.0[0].sub(o.0[0]),
            self.0[1].sub(o.0[1]),
            self.0[2].sub(o.0[2]),
        ])
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        V3([
            self.0[0].mul(o.0[0]),
            self.0[1].mul(o.0[1]),
            self.0[2].mul(o.0[2]),
        ])
    }
    #[inline(always)]
    fn scale(self, s: R) -> Self {
        V3([self.0[0].mul(s), self.0[1].mul(s), self.0[2].mul(s)])
    }
    #[inline(always)]
    fn div(self, s: R) -> Self {
        V3([self.0[0].div(s), self.0[1].div(s), self.0[2].div(s)])
    }
    #[inline(always)]
    fn min(self, s: R) -> Self {
        V3([self.0[0].min(s), self.0[1].min(s), self.0[2].min(s)])
    }
    #[inline(always)]
    fn dot(self, o: Self) -> R {
        self.0[0]
            .mul(o.0[0])
            .add(self.0[1].mul(o.0[1]))
            .add(self.0[2].mul(o.0[2]))
    }
    #[inline(always)]
    fn cross(self, b: Self) -> Self {
        let [ax, ay, az] = self.0;
        let [bx, by, bz] = b.0;
        V3([
            ay.mul(bz).sub(az.mul(by)),
            az.mul(bx).sub(ax.mul(bz)),
            ax.mul(by).sub(ay.mul(bx)),
        ])
    }
    #[inline(always)]
    fn normalize(self) -> Self {
        self.div(self.dot(self).sqrt())
    }
    #[inline(always)]
    fn neg(self) -> Self {
        self.scale(R::c(-1.0))
    }
    #[inline(always)]
    fn select(mask: R::Mask, a: Self, b: Self) -> Self {
        V3([
            R::select(mask, a.0[0], b.0[0]),
            R::select(mask, a.0[1], b.0[1]),
            R::select(mask, a.0[2], b.0[2]),
        ])
    }
}

/// glam's f32 vector (SSE): the same operations as `V3<f32>`, four lanes at a time.
impl Vector for glam::Vec3A {
    type R = f32;
    #[inline(always)]
    fn new(x: f32, y: f32, z: f32) -> Self {
        glam::Vec3A::new(x, y, z)
    }
    #[inline(always)]
    fn c(s: f32) -> Self {
        glam::Vec3A::splat(s)
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn scale(self, s: f32) -> Self {
        self * s
    }
    #[inline(always)]
    fn div(self, s: f32) -> Self {
        self / s
    }
    #[inline(always)]
    fn min(self, s: f32) -> Self {
        // minps: `a < b ? a : b` per component, as `Real::min`.
        glam::Vec3A::min(self, glam::Vec3A::splat(s))
    }
    #[inline(always)]
    fn dot(self, o: Self) -> f32 {
        glam::Vec3A::dot(self, o)
    }
    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        glam::Vec3A::cross(self, o)
    }
    #[inline(always)]
    fn normalize(self) -> Self {
        glam::Vec3A::normalize(self)
    }
    #[inline(always)]
    fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
}

impl From<glam::DVec3> for V3<f64> {
    #[inline(always)]
    fn from(v: glam::DVec3) -> Self {
        V3([v.x, v.y, v.z])
    }
}

impl From<V3<f64>> for glam::DVec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        glam::DVec3::from_array(v.0)
    }
}
