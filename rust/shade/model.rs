//! The illumination model, each formula once, generic over the vector it runs on (`Vector`
//! over a `Real`: `Vec3A` for one f32 hit, `V3` of eight f32 lanes for eight hits, `V3<f64>`
//! for `precision="f64"`).
//!
//! For a shading point with unit normal `N`, unit `V` toward the eye and a material
//! `(ke, ka, kd, ks, ns, kr)`, the local colour is
//!
//! `I = ke + ka Ia + sum_i fspot_i fatten_i I_i B_i [kd (N.L_i) + ks spec_i^ns]`
//!
//! with `spec = N.H` (Blinn, `H = normalize(L + V)`) or `R.V` (Phong, `R = 2 (N.L) N - L`),
//! both clamped to [0, 1] before the power; a light's whole term is 0 where `N.L <= 0`; `B_i` is
//! 0 where a shadow ray toward a shadow-casting light is blocked. A mirror then blends
//! `(1 - kr) I + kr I_reflected`. Guards (README "Hard cases"): no halfway vector for
//! `L == -V` (the lobe is 0), a light at the point contributes nothing, `x^0 = 1` for every `x`,
//! powers below the smallest normal float are 0, and every intensity and colour saturates at
//! the largest finite float, so a colour is never inf or NaN.
//!
//! Branches are masks (`Real::Mask`) so the same operations run for one hit or eight; the
//! callers (`point.rs`, `batch.rs`, `precise.rs`) only gather inputs and scatter results.

use crate::num::real::{Real, Vector};
use crate::scene::light::Light;

/// A shading point: position, unit shading and geometric normals (both facing the viewer),
/// and the unit direction toward the viewer.
#[derive(Clone, Copy, Debug)]
pub struct ShadingPoint<V> {
    /// Position `P`.
    pub point: V,
    /// Unit shading normal `N`.
    pub normal: V,
    /// Unit geometric normal `N_g` (ray offsets, shadow-ray sides).
    pub geometric: V,
    /// Unit `V = -d`.
    pub to_eye: V,
}

/// Resolves a hit into a two-sided shading point: `P = (1 - u - v) v0 + u v1 + v v2`,
/// `V = -d`, `N_g = normalize((v1 - v0) x (v2 - v0))` turned toward the viewer. With vertex
/// normals (`smooth`, in the lanes `mask`), `N` is the interpolated normal turned into `N_g`'s
/// hemisphere (consistent two-sided shading), used where it faces the viewer; elsewhere (the
/// silhouette of a smooth mesh, or vertex normals that cancel) `N = N_g`.
#[inline(always)]
pub fn shading_point<R: Real, V: Vector<R = R>>(
    [v0, v1, v2]: [V; 3],
    u: R,
    v: R,
    dir: V,
    smooth: Option<([V; 3], R::Mask)>,
) -> ShadingPoint<V> {
    let zero = R::c(0.0);
    let w0 = R::c(1.0).sub(u).sub(v);
    let point = v0.scale(w0).add(v1.scale(u)).add(v2.scale(v));
    let to_eye = dir.neg();
    // Degenerate triangles are not in any BVH, but a shared mesh's triangle, placed per hit,
    // can round to zero area in render space (fuzz_api): its normal is then the view's.
    let g = v1.sub(v0).cross(v2.sub(v0));
    let geometric = V::select(g.dot(g).gt(zero), g.normalize(), to_eye);
    let away = geometric.dot(to_eye).lt(zero);
    let geometric = V::select(away, geometric.neg(), geometric);
    let mut normal = geometric;
    if let Some(([n0, n1, n2], mask)) = smooth {
        let n = n0.scale(w0).add(n1.scale(u)).add(n2.scale(v));
        let len2 = n.dot(n);
        // Opposite vertex normals can cancel; below this the direction means nothing.
        let usable = R::and(mask, len2.gt(R::splat(R::TINY_LEN2)));
        let n = n.div(len2.sqrt());
        let n = V::select(n.dot(geometric).lt(zero), n.neg(), n);
        let facing = R::and(usable, n.dot(to_eye).gt(zero));
        normal = V::select(facing, n, geometric);
    }
    ShadingPoint {
        point,
        normal,
        geometric,
        to_eye,
    }
}

/// `fatten = 1 / (a + b r + c r^2)`, saturating at the largest float (a subnormal
/// denominator); all-zero coefficients mean no attenuation (1).
#[inline(always)]
pub fn attenuation<R: Real>(r: R, [a, b, c]: [R::Scalar; 3]) -> R {
    let denom = R::splat(a).add(r.mul(R::splat(b).add(r.mul(R::splat(c)))));
    R::select(
        denom.gt(R::c(0.0)),
        R::c(1.0).div(denom).min(R::splat(R::MAX)),
        R::c(1.0),
    )
}

/// What a point receives from a light: unit `L` toward it, `fspot fatten I` per channel, the
/// distance (infinite for directional lights) and the lanes it reaches at all.
#[derive(Clone, Copy, Debug)]
pub struct Reach<V: Vector> {
    /// Unit direction from the point toward the light.
    pub to_light: V,
    /// `fspot fatten I`, saturated.
    pub intensity: V,
    /// `fspot fatten` alone (what a colour that already holds the light's, a spectral pair
    /// of `Coefficients::paired`, is scaled by).
    pub falloff: V::R,
    /// Distance to the light.
    pub distance: V::R,
    /// Lanes the light reaches (inside a spot's cone, not at the light's position).
    pub valid: <V::R as Real>::Mask,
}

/// A local light at `position` seen from `point`: unit `L`, the distance `r`, `fatten`, and
/// the lanes of `live` with `r > 0` (a light exactly at the point contributes nothing).
#[inline(always)]
pub fn toward<R: Real, V: Vector<R = R>>(
    position: V,
    point: V,
    coefficients: [R::Scalar; 3],
    live: R::Mask,
) -> (V, R, R, R::Mask) {
    let d = position.sub(point);
    let r = d.dot(d).sqrt();
    let valid = R::and(live, r.gt(R::c(0.0)));
    (d.div(r), r, attenuation(r, coefficients), valid)
}

/// `fspot = ((-L).S)^e` with `(-L).S` clamped to [0, 1], and the lanes of `valid` inside the
/// cone `(-L).S >= cos(cutoff)`.
#[inline(always)]
pub fn spot_falloff<R: Real, V: Vector<R = R>>(
    to_light: V,
    axis: V,
    cos_cutoff: R::Scalar,
    exponent: R::Scalar,
    valid: R::Mask,
) -> (R, R::Mask) {
    let cos = R::c(0.0).sub(to_light.dot(axis));
    let inside = R::and_not(valid, cos.lt(R::splat(cos_cutoff)));
    if R::bits(inside) == 0 {
        // No lane in the cone: the light is skipped, its power never needed.
        return (R::c(0.0), inside);
    }
    let cos = cos.max(R::c(0.0)).min(R::c(1.0));
    (power(cos, exponent), inside)
}

/// `x^e` for `x` in [0, 1] and one exponent `e >= 0` for every lane: by multiplication for
/// the exponents 0 to 4 (the common spot falloffs; at most two roundings, closer to the exact
/// power than `pow01`'s logarithm and exponential, and cheaper), else `pow01`.
#[inline(always)]
pub fn power<R: Real>(x: R, e: R::Scalar) -> R {
    let is = |n: f32| e == R::Scalar::from(n);
    if is(0.0) {
        R::c(1.0)
    } else if is(1.0) {
        x
    } else if is(2.0) {
        x.mul(x)
    } else if is(3.0) {
        x.mul(x).mul(x)
    } else if is(4.0) {
        let x2 = x.mul(x);
        x2.mul(x2)
    } else {
        R::pow01(x, R::splat(e))
    }
}

/// What `point` receives from `light` in the lanes of `live` (`None` for ambient lights).
#[inline(always)]
pub fn reach<R: Real<Scalar = f32>, V: Vector<R = R>>(
    light: &Light,
    point: V,
    live: R::Mask,
) -> Option<Reach<V>> {
    let max = R::splat(R::MAX);
    match *light {
        Light::Ambient { .. } => None,
        Light::Directional {
            to_light,
            intensity,
        } => Some(Reach {
            to_light: splat3::<V>(to_light),
            intensity: splat3::<V>(intensity),
            falloff: R::c(1.0),
            distance: R::splat(R::INFINITY),
            valid: live,
        }),
        Light::Point {
            position,
            intensity,
            attenuation,
        } => {
            let (to_light, r, f, valid) = toward(splat3::<V>(position), point, attenuation, live);
            Some(Reach {
                to_light,
                intensity: splat3::<V>(intensity).scale(f).min(max),
                falloff: f,
                distance: r,
                valid,
            })
        }
        Light::Spot {
            position,
            axis,
            intensity,
            attenuation,
            cos_cutoff,
            exponent,
        } => {
            let (to_light, r, f, valid) = toward(splat3::<V>(position), point, attenuation, live);
            let (fspot, valid) =
                spot_falloff(to_light, splat3::<V>(axis), cos_cutoff, exponent, valid);
            let falloff = f.mul(fspot);
            Some(Reach {
                to_light,
                intensity: splat3::<V>(intensity).scale(falloff).min(max),
                falloff,
                distance: r,
                valid,
            })
        }
    }
}

/// A world vector in every lane of `V`.
#[inline(always)]
fn splat3<V: Vector>(v: glam::Vec3A) -> V
where
    V::R: Real<Scalar = f32>,
{
    V::new(v.x, v.y, v.z)
}

/// `N.H` with `H = normalize(L + V)`, as `N.(L + V) / |L + V|`; 0 where there is no halfway
/// vector (`L == -V`: such a light is behind the surface whenever the viewer is in front).
#[inline(always)]
pub fn blinn_cosine<R: Real, V: Vector<R = R>>(n: V, l: V, v: V) -> R {
    let h = l.add(v);
    let len2 = h.dot(h);
    R::select(
        len2.gt(R::splat(R::TINY_LEN2)),
        n.dot(h).div(len2.sqrt()),
        R::c(0.0),
    )
}

/// `R.V` with the mirror direction of the light `R = 2 (N.L) N - L`.
#[inline(always)]
pub fn phong_cosine<R: Real, V: Vector<R = R>>(n: V, l: V, v: V, n_dot_l: R) -> R {
    n.scale(R::c(2.0).mul(n_dot_l)).sub(l).dot(v)
}

/// The specular cosine before the power, per lane: Phong where bit `l` of `phong` is set, else
/// Blinn (each computed only if some lane of `lit` needs it).
#[inline(always)]
pub fn specular_cosine<R: Real, V: Vector<R = R>>(
    phong: u32,
    lit: u32,
    n: V,
    l: V,
    v: V,
    n_dot_l: R,
) -> R {
    let p = lit & phong;
    if p == 0 {
        blinn_cosine(n, l, v)
    } else if p == lit {
        phong_cosine(n, l, v, n_dot_l)
    } else {
        R::select(
            R::mask(phong),
            phong_cosine(n, l, v, n_dot_l),
            blinn_cosine(n, l, v),
        )
    }
}

/// The lobe `clamp(x, 0, 1)^ns`, 0 below the smallest normal float. The clamp keeps
/// `(-1e-7)^2.5` from being NaN; the flush keeps shininess 1e4 off the slow subnormal path.
#[inline(always)]
pub fn lobe_power<R: Real>(x: R, ns: R) -> R {
    let p = R::pow01(x.max(R::c(0.0)).min(R::c(1.0)), ns);
    R::select(p.lt(R::splat(R::MIN_POSITIVE)), R::c(0.0), p)
}

/// A material's coefficients at the shading points (per lane for lanes).
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<V: Vector> {
    /// `kd`.
    pub diffuse: V,
    /// `ks`.
    pub specular: V,
    /// `ns`.
    pub shininess: V::R,
    /// Lanes whose lobe is Phong's (bit per lane; bit 0 for scalars).
    pub phong: u32,
    /// Lanes with `ks > 0` in some channel.
    pub glossy: u32,
    /// Lobes beyond Blinn-Phong, where some lane has one (`None` in kernels without them).
    pub lobes: Option<Lobes<V>>,
    /// Spectral rendering: `diffuse` and `specular` are this light's pairs (`kd I` and `ks I`
    /// integrated over the wavelengths, per unit of `fspot fatten`), and this is the light's
    /// own colour (`I`, for Fresnel and Gooch's tones). `None` in RGB.
    pub paired: Option<V>,
}

/// The lobes beyond Blinn-Phong, per lane: Oren-Nayar's and Gooch's in place of Lambert's,
/// GGX's in place of Blinn's or Phong's, with their parameters (garbage in other lanes).
#[derive(Clone, Copy, Debug)]
pub struct Lobes<V: Vector> {
    /// Lanes with Oren-Nayar's diffuse lobe (bit per lane).
    pub oren: u32,
    /// Lanes with Gooch's cool-to-warm shading.
    pub gooch: u32,
    /// Lanes with the GGX microfacet specular lobe.
    pub ggx: u32,
    /// Oren-Nayar's `A = 1 - 0.5 s^2 / (s^2 + 0.33)` and `B = 0.45 s^2 / (s^2 + 0.09)`.
    pub oren_ab: (V::R, V::R),
    /// GGX's `alpha` (the roughness).
    pub alpha: V::R,
    /// Gooch's tones `(0, 0, b)` and `(y, y, 0)`.
    pub cool: V,
    /// See `cool`.
    pub warm: V,
    /// Gooch's `alpha` and `beta`: `k_cool = (0, 0, b) + alpha kd`, `k_warm = (y, y, 0) + beta kd`.
    pub tone_kd: (V::R, V::R),
}

/// One light's term where it lights the point: `fspot fatten I kd (N.L)` and, if computed,
/// `fspot fatten I ks spec^ns`, valid in the lanes `lit`.
#[derive(Clone, Copy, Debug)]
pub struct Term<V: Vector> {
    /// The diffuse part.
    pub diffuse: V,
    /// The specular part (`None` where no lit lane is glossy, or the kernel has no specular).
    pub specular: Option<V>,
    /// Lanes the light lights.
    pub lit: <V::R as Real>::Mask,
}

impl<V: Vector> Term<V> {
    /// `diffuse + specular`.
    #[inline(always)]
    pub fn sum(&self) -> V {
        match self.specular {
            Some(s) => self.diffuse.add(s),
            None => self.diffuse,
        }
    }
}

/// Answers shadow queries for `light_term`: of the lanes `lit`, those whose shadow ray toward
/// the light is not blocked. Only called for lanes the light would light.
pub trait Occluder<V: Vector> {
    /// Bits of `lit` left lit after the shadow rays.
    fn unoccluded(&mut self, p: &ShadingPoint<V>, reach: &Reach<V>, lit: u32) -> u32;

    /// Whether the occluder only records the queries (a pass whose colours are dropped): then
    /// `light_term` stops at each light's query.
    fn records(&self) -> bool {
        false
    }
}

/// Bits of a lobe set: which lobes beyond Blinn-Phong's a light loop is compiled with.
pub mod lobe {
    /// Oren-Nayar's diffuse lobe.
    pub const OREN: u8 = 1;
    /// Gooch's cool-to-warm tones.
    pub const GOOCH: u8 = 2;
    /// The GGX specular lobe.
    pub const GGX: u8 = 4;
    /// Every lobe (the reference paths, where a branch costs nothing that matters).
    pub const ALL: u8 = OREN | GOOCH | GGX;
}

/// The lobe set some lane of `lobes` uses (0 for Blinn-Phong's alone).
#[inline(always)]
pub fn lobe_set<V: Vector>(lobes: &Option<Lobes<V>>) -> u8 {
    match lobes {
        None => 0,
        Some(x) => {
            (u8::from(x.oren != 0) * lobe::OREN)
                | (u8::from(x.gooch != 0) * lobe::GOOCH)
                | (u8::from(x.ggx != 0) * lobe::GGX)
        }
    }
}

/// Runs `$body` with `$m` a const `u8` equal to the lobe set `$set`: one monomorphised copy of
/// the body per set, so a loop compiled for GGX holds no Oren-Nayar or Gooch code, and one for
/// Blinn-Phong alone (set 0) holds none of them.
macro_rules! with_lobes {
    ($set:expr, $m:ident => $body:expr) => {
        $crate::shade::model::with_lobes!(@sets $set, $m, $body, 0 1 2 3 4 5 6 7)
    };
    (@sets $set:expr, $m:ident, $body:expr, $($n:literal)*) => {
        match $set {
            $($n => {
                const $m: u8 = $n;
                $body
            })*
            _ => unreachable!("a lobe set has three bits"),
        }
    };
}
pub(crate) use with_lobes;

/// One light's term at `p` (after the cone and `N.L` tests, then the shadow rays when
/// `shadows`: no occlusion ray for a light that contributes nothing here); `None` where it
/// lights no lane. `lobe` says whether the kernel evaluates the specular lobe at all.
///
/// `M` is the lobe set compiled in (`lobe`): a lobe outside it is not in the code, so `M`
/// must hold every lobe of `c.lobes` (`lobe_set`); callers pick it with `with_lobes!`.
///
/// Gooch's lanes are lit on both sides (its cool tone is where `N.L <= 0`); everywhere else a
/// light lights only where `N.L > 0` and its shadow ray, if any, is clear.
#[inline(always)]
pub fn light_term<const M: u8, R: Real, V: Vector<R = R>, O: Occluder<V>>(
    lobe: bool,
    shadows: bool,
    p: &ShadingPoint<V>,
    c: &Coefficients<V>,
    reach: &Reach<V>,
    occluder: &mut O,
) -> Option<Term<V>> {
    let n_dot_l = p.normal.dot(reach.to_light);
    let front = R::and(reach.valid, n_dot_l.gt(R::c(0.0)));
    let mut bits = R::bits(front);
    debug_assert_eq!(
        lobe_set(&c.lobes) & !M,
        0,
        "a lobe outside the compiled set"
    );
    let lobes = if M == 0 { None } else { c.lobes };
    let gooch = match &lobes {
        Some(x) if M & lobe::GOOCH != 0 && x.gooch != 0 => x.gooch & R::bits(reach.valid),
        _ => 0,
    };
    if bits == 0 && gooch == 0 {
        return None;
    }
    let front_bits = bits;
    if shadows && bits != 0 {
        bits = occluder.unoccluded(p, reach, bits);
        if bits == 0 && gooch == 0 {
            return None;
        }
    }
    if occluder.records() {
        return None;
    }
    let lit = R::mask(bits);
    // Closures here would not inherit the kernel's target features (their intrinsics would be
    // calls): the helpers are `inline(always)` functions.
    let paired = c.paired.is_some();
    // Diffuse kd (N.L) and specular ks spec^ns, each times fspot fatten I.
    let mut diffuse = under(paired, reach, c.diffuse, n_dot_l);
    // Blinn's or Phong's lobe, unless every glossy lit lane is GGX's.
    let ggx_lanes = match &lobes {
        Some(x) if M & lobe::GGX != 0 => x.ggx,
        _ => 0,
    };
    let classic = bits & c.glossy & !ggx_lanes;
    let mut specular = if lobe && classic != 0 {
        let cosine = specular_cosine(c.phong, bits, p.normal, reach.to_light, p.to_eye, n_dot_l);
        let spec = lobe_power(cosine, c.shininess);
        Some(under(paired, reach, c.specular, spec))
    } else {
        None
    };
    let Some(x) = lobes else {
        return Some(Term {
            diffuse,
            specular,
            lit,
        });
    };
    if M & lobe::OREN != 0 && x.oren & bits != 0 {
        let on = oren_nayar(p, reach.to_light, n_dot_l, x.oren_ab);
        diffuse = V::select(R::mask(x.oren), diffuse.scale(on), diffuse);
    }
    // The light's colour at the point (spectral: its own colour times fspot fatten).
    let light = match c.paired {
        Some(w) => w.scale(reach.falloff),
        None => reach.intensity,
    };
    if M & lobe::GGX != 0 && lobe && x.ggx & bits & c.glossy != 0 {
        let ks = under(paired, reach, c.specular, R::c(1.0));
        let g = ggx(p, reach.to_light, n_dot_l, x.alpha, (ks, light));
        let other = specular.unwrap_or(V::c(0.0));
        specular = Some(V::select(R::mask(x.ggx), g, other));
    }
    if M & lobe::GOOCH == 0 || gooch == 0 {
        return Some(Term {
            diffuse,
            specular,
            lit,
        });
    }
    // Gooch: I [t k_warm + (1 - t) k_cool] with t = (1 + N.L) / 2, and t = 0 (the cool side)
    // where a shadow ray is blocked.
    let blocked = R::mask(front_bits & !bits);
    let t = R::c(0.5).mul(R::c(1.0).add(R::select(blocked, R::c(-1.0), n_dot_l)));
    let s = R::c(1.0).sub(t);
    let tone = light.mul(x.warm.scale(t).add(x.cool.scale(s)));
    let tone = tone.add(under(
        paired,
        reach,
        c.diffuse,
        x.tone_kd.1.mul(t).add(x.tone_kd.0.mul(s)),
    ));
    diffuse = V::select(R::mask(gooch), tone, diffuse);
    // Gooch's back and blocked lanes have no specular.
    // (A `map` closure would not inherit the kernel's target features.)
    #[allow(clippy::manual_map)]
    let specular = match specular {
        Some(sp) => Some(V::select(lit, sp, V::c(0.0))),
        None => None,
    };
    Some(Term {
        diffuse,
        specular,
        lit: R::mask(bits | gooch),
    })
}

/// `k I x`: a coefficient times the light's `fspot fatten I` times `x`; `paired` (spectral), the
/// pair `k` (which holds the light's colour) times `fspot fatten x`.
#[inline(always)]
fn under<R: Real, V: Vector<R = R>>(paired: bool, reach: &Reach<V>, k: V, x: R) -> V {
    if paired {
        k.scale(reach.falloff.mul(x))
    } else {
        reach.intensity.mul(k.scale(x))
    }
}

/// GGX's visibility `vis(x) = 1 / (x + sqrt(a^2 + (1 - a^2) x^2))`, `G1(x) = 2 x vis(x)`.
#[inline(always)]
fn visibility<R: Real>(a2: R, x: R) -> R {
    let one = R::c(1.0);
    one.div(x.add(a2.add(one.sub(a2).mul(x.mul(x))).sqrt()))
}

/// Oren-Nayar's factor on Lambert's term (Oren and Nayar 1994, the qualitative model):
/// `A + B max(0, cos(phi_i - phi_r)) sin(a) tan(b)`, written without angles as
/// `A + B max(0, L.V - (N.L)(N.V)) / max(N.L, N.V)`.
#[inline(always)]
pub fn oren_nayar<R: Real, V: Vector<R = R>>(
    p: &ShadingPoint<V>,
    l: V,
    n_dot_l: R,
    (a, b): (R, R),
) -> R {
    let n_dot_v = p.normal.dot(p.to_eye).max(R::c(0.0));
    let s = l.dot(p.to_eye).sub(n_dot_l.mul(n_dot_v)).max(R::c(0.0));
    let t = n_dot_l.max(n_dot_v).max(R::splat(R::MIN_POSITIVE));
    a.add(b.mul(s.div(t)))
}

/// GGX's term per unit of light, `F D G / (4 (N.L)(N.V))` times `N.L` and the light:
/// `D = a^2 / (pi ((N.H)^2 (a^2 - 1) + 1)^2)` (Trowbridge-Reitz), the separable Smith
/// `G = G1(L) G1(V)` with `G1(x) = 2 (N.x) / ((N.x) + sqrt(a^2 + (1 - a^2)(N.x)^2))`, and
/// Schlick's `F = ks + (1 - ks)(1 - L.H)^5`, so `F I = ks I (1 - c^5) + I c^5`. `(ks, light)` is
/// `ks I` and `I` (spectral: the pair and the light's colour). The `N.V` of `G1(V)` cancels,
/// so grazing views stay finite; `a^2` is kept above the smallest normal float and `D`
/// saturates, so a roughness near 0 gives a large finite peak.
#[inline(always)]
pub fn ggx<R: Real, V: Vector<R = R>>(
    p: &ShadingPoint<V>,
    l: V,
    n_dot_l: R,
    alpha: R,
    (ks, light): (V, V),
) -> V {
    let zero = R::c(0.0);
    let one = R::c(1.0);
    let h = l.add(p.to_eye);
    let len2 = h.dot(h);
    let some = len2.gt(R::splat(R::TINY_LEN2));
    let inv = R::select(some, one.div(len2.sqrt()), zero);
    let n_dot_h = p.normal.dot(h).mul(inv).max(zero).min(one);
    let l_dot_h = l.dot(h).mul(inv).max(zero).min(one);
    let a2 = alpha.mul(alpha).max(R::splat(R::MIN_POSITIVE));
    // (N.H)^2 (a^2 - 1) + 1 as sin^2 + cos^2 a^2, with sin^2 = |N x H|^2: no cancellation near
    // the peak, where a small roughness magnifies it.
    let cross = p.normal.cross(h);
    let sin2 = cross.dot(cross).mul(inv.mul(inv)).min(one);
    let d = sin2.add(n_dot_h.mul(n_dot_h).mul(a2));
    let big = R::splat(R::MAX);
    let distribution = a2.div(R::c(std::f32::consts::PI).mul(d.mul(d))).min(big);
    // G / (4 (N.L)(N.V)) = vis(N.L) vis(N.V), vis(x) = 1 / (x + sqrt(a^2 + (1 - a^2) x^2)).
    let n_dot_v = p.normal.dot(p.to_eye).max(zero);
    let w = distribution
        .mul(n_dot_l.mul(visibility(a2, n_dot_l)))
        .mul(visibility(a2, n_dot_v))
        .min(big);
    let c = one.sub(l_dot_h);
    let c2 = c.mul(c);
    let c5 = c2.mul(c2).mul(c);
    let fresnel = ks.scale(one.sub(c5)).add(light.scale(c5));
    let g = saturate(fresnel.scale(w));
    V::select(some, g, V::c(0.0))
}

/// How a shadow ray toward a light leaves the point: the side of the geometric normal the light
/// is on (Ray Tracing Gems ch. 6: offset the origin along it) and the ray's end, just short of
/// a light at a finite distance.
#[inline(always)]
pub fn shadow_ray<R: Real, V: Vector<R = R>>(geometric: V, to_light: V, distance: R) -> (V, R) {
    let side = V::select(
        geometric.dot(to_light).ge(R::c(0.0)),
        geometric,
        geometric.neg(),
    );
    let finite = distance.lt(R::splat(R::INFINITY));
    let shortened = distance.mul(R::c(1.0).sub(R::splat(R::SHADOW_SHORTEN)));
    (side, R::select(finite, shortened, distance))
}

/// The unit mirror direction `R = d - 2 (d.N) N` of the view ray `d = -V`; where an
/// interpolated normal mirrors below the surface, the geometric normal's mirror instead.
#[inline(always)]
pub fn mirror_ray<R: Real, V: Vector<R = R>>(p: &ShadingPoint<V>) -> V {
    let d = p.to_eye.neg();
    let r = mirror(d, p.normal);
    let below = R::c(0.0).ge(r.dot(p.geometric));
    if R::bits(below) == 0 {
        return r.normalize();
    }
    V::select(below, mirror(d, p.geometric), r).normalize()
}

/// `d - 2 (d.n) n`.
#[inline(always)]
fn mirror<R: Real, V: Vector<R = R>>(d: V, n: V) -> V {
    d.sub(n.scale(R::c(2.0).mul(d.dot(n))))
}

/// `ke + ka Ia`.
#[inline(always)]
pub fn base<R: Real, V: Vector<R = R>>(emissive: V, ambient: V, ia: V) -> V {
    emissive.add(ambient.mul(ia))
}

/// The colour after a mirror: `(1 - kr) local + kr reflected`, saturated.
#[inline(always)]
pub fn mirror_blend<R: Real, V: Vector<R = R>>(local: V, reflected: V, kr: V) -> V {
    saturate(V::c(1.0).sub(kr).mul(local).add(kr.mul(reflected)))
}

/// Each channel clamped to the largest float: products of huge but finite factors stay finite.
#[inline(always)]
pub fn saturate<R: Real, V: Vector<R = R>>(v: V) -> V {
    v.min(R::splat(R::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::real::V3;

    #[test]
    fn small_whole_powers_are_within_two_roundings_of_the_exact_power() {
        for i in 0..=2000 {
            let x = i as f32 / 2000.0;
            for e in [0.0f32, 1.0, 2.0, 3.0, 4.0, 2.5, 7.0] {
                let exact = (x as f64).powf(e as f64);
                let p = power(x, e) as f64;
                // Multiplication rounds at most twice; pow01 (for 2.5 and 7) a little more.
                let ulps = if e.fract() == 0.0 && e <= 4.0 {
                    2.0
                } else {
                    64.0
                };
                let tol = ulps * f32::EPSILON as f64 * exact + 1e-40;
                assert!((p - exact).abs() <= tol, "{x}^{e}: {p} against {exact}");
            }
        }
        assert_eq!(power(0.0f32, 0.0), 1.0);
        assert_eq!(power(0.3f64, 2.0), 0.3 * 0.3);
    }

    struct Lit;
    impl<V: Vector> Occluder<V> for Lit {
        fn unoccluded(&mut self, _: &ShadingPoint<V>, _: &Reach<V>, lit: u32) -> u32 {
            lit
        }
    }

    fn point(normal: [f32; 3], to_eye: [f32; 3]) -> ShadingPoint<V3<f32>> {
        ShadingPoint {
            point: V3([0.0; 3]),
            normal: V3(normal),
            geometric: V3(normal),
            to_eye: V3(to_eye),
        }
    }

    fn coefficients(phong: bool) -> Coefficients<V3<f32>> {
        Coefficients {
            diffuse: V3([0.5; 3]),
            specular: V3([0.25; 3]),
            shininess: 2.0,
            phong: u32::from(phong),
            glossy: 1,
            lobes: None,
            paired: None,
        }
    }

    fn unit_light(l: [f32; 3]) -> Reach<V3<f32>> {
        Reach {
            to_light: V3(l).normalize(),
            intensity: V3([1.0; 3]),
            falloff: 1.0,
            distance: f32::INFINITY,
            valid: true,
        }
    }

    #[test]
    fn blinn_closed_form() {
        let p = point([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]);
        let reach = unit_light([1.0, 0.0, 1.0]);
        let t = light_term::<0, _, _, _>(true, false, &p, &coefficients(false), &reach, &mut Lit)
            .unwrap();
        let ndl = std::f32::consts::FRAC_1_SQRT_2;
        // H bisects 0 and 45 degrees: N.H = cos(22.5 deg).
        let ndh = (std::f32::consts::PI / 8.0).cos();
        assert!((t.diffuse.0[0] - 0.5 * ndl).abs() < 1e-6);
        assert!((t.specular.unwrap().0[0] - 0.25 * ndh * ndh).abs() < 1e-6);
    }

    #[test]
    fn phong_closed_form_and_no_light_from_behind() {
        let v = V3([-1.0f32, 0.0, 1.0]).normalize().0;
        let p = point([0.0, 0.0, 1.0], v);
        // R is the mirror of L, which is exactly V.
        let t = light_term::<0, _, _, _>(
            true,
            false,
            &p,
            &coefficients(true),
            &unit_light([1.0, 0.0, 1.0]),
            &mut Lit,
        );
        assert!((t.unwrap().specular.unwrap().0[0] - 0.25).abs() < 1e-6);
        let behind = unit_light([0.0, 0.0, -1.0]);
        assert!(
            light_term::<0, _, _, _>(true, false, &p, &coefficients(true), &behind, &mut Lit)
                .is_none()
        );
    }

    #[test]
    fn guards() {
        assert_eq!(lobe_power(-1e-7f32, 2.5), 0.0);
        assert_eq!(lobe_power(0.0f32, 0.0), 1.0);
        assert_eq!(lobe_power(0.5f32, 1e4), 0.0);
        let z = V3([0.0f32, 0.0, 1.0]);
        let x = V3([1.0f32, 0.0, 0.0]);
        assert_eq!(blinn_cosine(z, x, x.neg()), 0.0);
        assert_eq!(attenuation(2.0f32, [0.0; 3]), 1.0);
        assert_eq!(attenuation(0.0f32, [1e-45, 0.0, 0.0]), f32::MAX);
        assert!((attenuation(2.0f64, [1.0, 0.5, 0.25]) - 1.0 / 3.0).abs() < 1e-15);
        let (_, _, _, valid) = toward(V3([1.0f32; 3]), V3([1.0; 3]), [1.0, 0.0, 0.0], true);
        assert!(!valid);
    }

    #[test]
    fn spot_cone_and_falloff() {
        let l = Light::spot(
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0; 3],
            [1.0, 0.0, 0.0],
            45.0,
            2.0,
        )
        .unwrap();
        let on_axis = reach::<f32, V3<f32>>(&l, V3([0.0; 3]), true).unwrap();
        assert!(on_axis.valid && (on_axis.intensity.0[0] - 1.0).abs() < 1e-6);
        // 30 degrees off axis: cos^2 = 0.75.
        let x = (30f32).to_radians().tan();
        let off = reach::<f32, V3<f32>>(&l, V3([x, 0.0, 0.0]), true).unwrap();
        assert!((off.intensity.0[0] - 0.75).abs() < 1e-5);
        assert!(
            !reach::<f32, V3<f32>>(&l, V3([2.0, 0.0, 0.0]), true)
                .unwrap()
                .valid
        );
    }

    #[test]
    fn shadow_rays_leave_toward_the_light_and_stop_short() {
        let g = V3([0.0f64, 0.0, 1.0]);
        let (side, tmax) = shadow_ray(g, V3([0.0, 0.0, -1.0]), 2.0);
        assert_eq!(side.0, [-0.0, -0.0, -1.0]);
        assert_eq!(tmax, 2.0 * (1.0 - 1e-9));
        assert_eq!(shadow_ray(g, g, f64::INFINITY).1, f64::INFINITY);
    }
}
