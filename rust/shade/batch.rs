//! Shading eight hits at once: the local Blinn-Phong sum of `render.rs`, lane by lane over the
//! `Lanes` of `lanes.rs` (structure of arrays), in the AVX2 or the portable copy (`Simd`).
//!
//! `render::run_pass` resolves each hit into a shading point (scalar: vertex fetch and
//! normals), fills a `Batch` of up to eight, and calls `shade`, which returns the colours
//! `ke + ka Ia + sum_i fspot_i fatten_i I_i B_i [kd (N.L_i) + ks spec_i^ns]` before the final
//! clamp to the largest f32. Each light is evaluated for all eight lanes with masks where the
//! scalar code branches: a lane is lit where the light reaches it and `N.L > 0`; only lit lanes
//! of a shadow-casting light trace an occlusion ray (through the caller's closure, one ray per
//! lane), so the rays are exactly those of the scalar path.
//!
//! Every operation is the scalar code's operation in the same order, except the powers: the
//! specular lobe `x^ns` and the spot falloff `cos^e` use `pow01` (log2 and exp2 by
//! polynomials; relative error below `2e-7 (1 + |log2 x^y|)` against f64, so 2e-7 at the
//! centre of a highlight and 1.4e-6 where the lobe has fallen to 1/64; measured 1.4e-7 at
//! most), where the scalar path calls `powf`. The guards are the scalar code's: no halfway vector
//! for `L == -V` (the lobe is 0), a light at the point contributes nothing, `x^0 = 1` for
//! every `x` (a constant lobe where lit), results below the smallest normal f32 are 0, and
//! every intensity saturates at the largest f32. Kernel flags stay compile-time constants here
//! too: a kernel without specular does not compute the lobe at all.

use glam::Vec3A;

#[cfg(target_arch = "x86_64")]
use crate::num::lanes::Avx;
use crate::num::lanes::{Lanes, Portable};
use crate::num::simd::Simd;
use crate::render::plan::{Plan, SceneLight};
use crate::render::Kernel;
use crate::scene::light::Light;
use crate::scene::material::{Material, SpecularModel};

/// Lanes of a batch.
pub(crate) const WIDTH: usize = 8;

type F8 = [f32; WIDTH];

/// Up to eight shading points, one per lane, with their materials.
#[derive(Clone, Debug, Default)]
pub(crate) struct Batch {
    /// Lanes in use (the rest are ignored).
    pub(crate) len: usize,
    point: [F8; 3],
    normal: [F8; 3],
    geometric: [F8; 3],
    to_eye: [F8; 3],
    /// Lanes pushed as hits (`push_hit`): their shading points are resolved in lanes.
    raw: u32,
    /// Of those: the triangle's vertices, the barycentrics, the ray direction, and the vertex
    /// normals where `smooth` has the lane's bit.
    tri: [[F8; 3]; 3],
    u: F8,
    v: F8,
    dir: [F8; 3],
    vertex_normals: [[F8; 3]; 3],
    smooth: u32,
    /// `ke + ka Ia`, per channel.
    base: [F8; 3],
    diffuse: [F8; 3],
    specular: [F8; 3],
    shininess: F8,
    /// Lanes whose material uses the Phong lobe (bit per lane).
    phong: u32,
    /// Lanes whose material has `ks > 0` in some channel.
    glossy: u32,
}

impl Batch {
    /// Adds a resolved shading point in the next lane: unit shading and geometric normals
    /// facing the viewer, unit `V`.
    #[inline(always)]
    pub(crate) fn push(
        &mut self,
        point: Vec3A,
        [normal, geometric]: [Vec3A; 2],
        to_eye: Vec3A,
        m: &Material,
        ambient: Vec3A,
    ) {
        let l = self.len;
        put(&mut self.point, l, point);
        put(&mut self.normal, l, normal);
        put(&mut self.geometric, l, geometric);
        put(&mut self.to_eye, l, to_eye);
        self.raw &= !(1 << l);
        self.material(m, ambient);
    }

    /// Adds a hit in the next lane, to be resolved into a shading point in lanes (what
    /// `render::surface` does for one hit, operation for operation): the triangle's vertices,
    /// the hit's barycentrics `(u, v)`, the unit ray direction, and the vertex normals if the
    /// kernel interpolates them and the mesh has them.
    #[inline(always)]
    pub(crate) fn push_hit(
        &mut self,
        tri: &[Vec3A; 3],
        (u, v): (f32, f32),
        dir: Vec3A,
        normals: Option<[Vec3A; 3]>,
        m: &Material,
        ambient: Vec3A,
    ) {
        let l = self.len;
        for (dst, p) in self.tri.iter_mut().zip(tri) {
            put(dst, l, *p);
        }
        self.u[l] = u;
        self.v[l] = v;
        put(&mut self.dir, l, dir);
        let bit = 1 << l;
        self.raw |= bit;
        match normals {
            Some(ns) => {
                for (dst, n) in self.vertex_normals.iter_mut().zip(ns) {
                    put(dst, l, n);
                }
                self.smooth |= bit;
            }
            None => self.smooth &= !bit,
        }
        self.material(m, ambient);
    }

    /// The lane's material, and one more lane in use.
    #[inline(always)]
    fn material(&mut self, m: &Material, ambient: Vec3A) {
        let l = self.len;
        debug_assert!(l < WIDTH, "a batch holds eight lanes");
        put(&mut self.base, l, m.emissive + m.ambient * ambient);
        put(&mut self.diffuse, l, m.diffuse);
        put(&mut self.specular, l, m.specular);
        self.shininess[l] = m.shininess;
        let bit = 1 << l;
        self.phong = (self.phong & !bit)
            | if m.model == SpecularModel::Phong {
                bit
            } else {
                0
            };
        self.glossy = (self.glossy & !bit) | if m.has_specular() { bit } else { 0 };
        self.len += 1;
    }

    /// Empties the batch (lane contents are overwritten by the next pushes); no lane is left
    /// marked as a hit to resolve, so a batch of resolved points skips the resolve.
    #[inline(always)]
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        self.raw = 0;
    }
}

/// Lane `l` of `dst` set to `v`.
#[inline(always)]
fn put(dst: &mut [F8; 3], l: usize, v: Vec3A) {
    dst[0][l] = v.x;
    dst[1][l] = v.y;
    dst[2][l] = v.z;
}

/// What an occlusion test gets: the shading point, its geometric normal (facing the viewer),
/// the unit direction toward the light and the light's distance.
pub(crate) type Occluded<'a> = dyn FnMut(Vec3A, Vec3A, Vec3A, f32) -> bool + 'a;

/// The local colour of each lane of `b`, per channel (lanes past `b.len` hold garbage).
/// `occluded` traces one occlusion ray; it is called only for lit lanes of shadow-casting
/// lights when the kernel has shadows.
#[inline]
pub(crate) fn shade<K: Kernel>(
    simd: Simd,
    k: K,
    plan: &Plan,
    b: &Batch,
    occluded: &mut Occluded,
) -> [F8; 3] {
    match simd {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Simd::Avx2` is only chosen (by `Simd::detect`, or by callers after
        // `available`) where the CPU has AVX2.
        Simd::Avx2 => unsafe { shade_avx2(k, plan, b, occluded) },
        _ => shade_lanes::<Portable, K>(k, plan, b, occluded),
    }
}

/// The AVX2 copy of `shade_lanes`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn shade_avx2<K: Kernel>(k: K, plan: &Plan, b: &Batch, occluded: &mut Occluded) -> [F8; 3] {
    shade_lanes::<Avx, K>(k, plan, b, occluded)
}

/// Three lanes vectors: x, y, z (or r, g, b).
#[derive(Clone, Copy)]
struct V3<V>([V; 3]);

impl<V: Lanes> V3<V> {
    #[inline(always)]
    fn load(a: &[F8; 3]) -> Self {
        V3([V::load(&a[0]), V::load(&a[1]), V::load(&a[2])])
    }
    #[inline(always)]
    fn splat(v: Vec3A) -> Self {
        V3([V::splat(v.x), V::splat(v.y), V::splat(v.z)])
    }
    /// `(x x' + y y') + z z'`, the order of glam's `dot`.
    #[inline(always)]
    fn dot(self, o: Self) -> V {
        self.0[0]
            .mul(o.0[0])
            .add(self.0[1].mul(o.0[1]))
            .add(self.0[2].mul(o.0[2]))
    }
    // No closures here: a closure does not get `shade_avx2`'s target feature, and the AVX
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
    fn scale(self, s: V) -> Self {
        V3([self.0[0].mul(s), self.0[1].mul(s), self.0[2].mul(s)])
    }
    #[inline(always)]
    fn div(self, s: V) -> Self {
        V3([self.0[0].div(s), self.0[1].div(s), self.0[2].div(s)])
    }
    #[inline(always)]
    fn min(self, s: V) -> Self {
        V3([self.0[0].min(s), self.0[1].min(s), self.0[2].min(s)])
    }
    #[inline(always)]
    fn store(self) -> [F8; 3] {
        let mut a = [[0.0; WIDTH]; 3];
        for (o, c) in a.iter_mut().zip(self.0) {
            c.store(o);
        }
        a
    }
}

/// A mask with lane `l` set where bit `l` of `bits` is.
#[inline(always)]
fn mask_of<V: Lanes>(bits: u32) -> V {
    V::load(&std::array::from_fn(|l| {
        f32::from_bits(if bits >> l & 1 != 0 { u32::MAX } else { 0 })
    }))
}

/// What reaches the lanes from one light: unit `L`, `fspot fatten I` per channel, the distance,
/// and the lanes it reaches at all.
struct Reach<V> {
    to_light: V3<V>,
    intensity: V3<V>,
    distance: V,
    valid: V,
}

#[inline(always)]
fn shade_lanes<V: Lanes, K: Kernel>(
    k: K,
    plan: &Plan,
    b: &Batch,
    occluded: &mut Occluded,
) -> [F8; 3] {
    let live = mask_of::<V>((1u32 << b.len) - 1);
    let s = Shading::resolve(k, b);
    let mut color = V3::<V>::load(&b.base);
    let typed = plan
        .directional
        .iter()
        .chain(&plan.points)
        .chain(&plan.spots);
    let mixed = plan.lights.iter();
    let lights: &mut dyn Iterator<Item = &SceneLight> = if k.typed_lights() {
        &mut { typed }
    } else {
        &mut { mixed }
    };
    for l in lights {
        if let Some(reach) = reach(&l.light, s.point, live) {
            color = lit::<V, K>(k, b, &s, l, reach, color, occluded);
        }
    }
    color.store()
}

/// `Light::incident` for eight points at once (`None` for ambient lights).
#[inline(always)]
fn reach<V: Lanes>(light: &Light, point: V3<V>, live: V) -> Option<Reach<V>> {
    let max = V::splat(f32::MAX);
    match *light {
        Light::Ambient { .. } => None,
        Light::Directional {
            to_light,
            intensity,
        } => Some(Reach {
            to_light: V3::splat(to_light),
            intensity: V3::splat(intensity),
            distance: V::splat(f32::INFINITY),
            valid: live,
        }),
        Light::Point {
            position,
            intensity,
            attenuation,
        } => {
            let (to_light, r, f, valid) = toward(position, attenuation, point, live);
            Some(Reach {
                to_light,
                intensity: V3::<V>::splat(intensity).scale(f).min(max),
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
            let (to_light, r, f, valid) = toward(position, attenuation, point, live);
            // fspot = ((-L).S)^e inside the cone (-L).S >= cos(cutoff), else no light.
            let cos = V::splat(0.0).sub(to_light.dot(V3::splat(axis)));
            let valid = valid.and_not(cos.lt(V::splat(cos_cutoff)));
            let fspot = pow01(
                cos.max(V::splat(0.0)).min(V::splat(1.0)),
                V::splat(exponent),
            );
            let f = f.mul(fspot);
            Some(Reach {
                to_light,
                intensity: V3::<V>::splat(intensity).scale(f).min(max),
                distance: r,
                valid,
            })
        }
    }
}

/// The shading points of a batch in lanes.
struct Shading<V> {
    point: V3<V>,
    normal: V3<V>,
    geometric: V3<V>,
    to_eye: V3<V>,
}

impl<V: Lanes> Shading<V> {
    /// The pushed points, with the `push_hit` lanes resolved as `render::surface` resolves a
    /// hit: `P = (1 - u - v) v0 + u v1 + v v2`, `V = -d`, `N_g = normalize((v1 - v0) x (v2 - v0))`
    /// turned toward the viewer, and (smooth lanes) the interpolated normal turned into `N_g`'s
    /// hemisphere, used where it faces the viewer (else `N_g`).
    #[inline(always)]
    fn resolve<K: Kernel>(k: K, b: &Batch) -> Self {
        let given = Shading {
            point: V3::load(&b.point),
            normal: V3::load(&b.normal),
            geometric: V3::load(&b.geometric),
            to_eye: V3::load(&b.to_eye),
        };
        if b.raw == 0 {
            return given;
        }
        let zero = V::splat(0.0);
        let minus = V::splat(-1.0);
        let (v0, v1, v2) = (
            V3::<V>::load(&b.tri[0]),
            V3::<V>::load(&b.tri[1]),
            V3::<V>::load(&b.tri[2]),
        );
        let (u, v) = (V::load(&b.u), V::load(&b.v));
        let w0 = V::splat(1.0).sub(u).sub(v);
        let point = v0.scale(w0).add(v1.scale(u)).add(v2.scale(v));
        let to_eye = V3::<V>::load(&b.dir).scale(minus);
        let geometric = unit(cross(v1.sub(v0), v2.sub(v0)));
        let away = geometric.dot(to_eye).lt(zero);
        let geometric = select3(away, geometric.scale(minus), geometric);
        let mut normal = geometric;
        if k.smooth() && b.raw & b.smooth != 0 {
            let n = V3::<V>::load(&b.vertex_normals[0])
                .scale(w0)
                .add(V3::<V>::load(&b.vertex_normals[1]).scale(u))
                .add(V3::<V>::load(&b.vertex_normals[2]).scale(v));
            let len2 = n.dot(n);
            let usable = mask_of::<V>(b.smooth).and(len2.gt(V::splat(1e-12)));
            let n = n.div(len2.sqrt());
            let n = select3(n.dot(geometric).lt(zero), n.scale(minus), n);
            let facing = usable.and(n.dot(to_eye).gt(zero));
            normal = select3(facing, n, geometric);
        }
        let raw = mask_of::<V>(b.raw);
        Shading {
            point: select3(raw, point, given.point),
            normal: select3(raw, normal, given.normal),
            geometric: select3(raw, geometric, given.geometric),
            to_eye: select3(raw, to_eye, given.to_eye),
        }
    }
}

/// `a x b` in glam's order: `(a.y b.z - a.z b.y, a.z b.x - a.x b.z, a.x b.y - a.y b.x)`.
#[inline(always)]
fn cross<V: Lanes>(a: V3<V>, b: V3<V>) -> V3<V> {
    let [ax, ay, az] = a.0;
    let [bx, by, bz] = b.0;
    V3([
        ay.mul(bz).sub(az.mul(by)),
        az.mul(bx).sub(ax.mul(bz)),
        ax.mul(by).sub(ay.mul(bx)),
    ])
}

/// glam's `normalize`: `a / |a|`.
#[inline(always)]
fn unit<V: Lanes>(a: V3<V>) -> V3<V> {
    a.div(a.dot(a).sqrt())
}

/// Per lane `if mask { a } else { b }`, for each component.
#[inline(always)]
fn select3<V: Lanes>(mask: V, a: V3<V>, b: V3<V>) -> V3<V> {
    V3([
        V::select(mask, a.0[0], b.0[0]),
        V::select(mask, a.0[1], b.0[1]),
        V::select(mask, a.0[2], b.0[2]),
    ])
}

/// `light::toward` for eight points: unit `L`, the distance, `fatten`, and the lanes where
/// `r > 0`; `fatten = 1 / (a + b r + c r^2)`, 1 for all-zero coefficients.
#[inline(always)]
fn toward<V: Lanes>(
    position: Vec3A,
    [a, b, c]: [f32; 3],
    point: V3<V>,
    live: V,
) -> (V3<V>, V, V, V) {
    let d = V3::splat(position).sub(point);
    let r = d.dot(d).sqrt();
    let valid = live.and(r.gt(V::splat(0.0)));
    let to_light = d.div(r);
    let denom = V::splat(a).add(r.mul(V::splat(b).add(r.mul(V::splat(c)))));
    let fatten = V::select(
        denom.gt(V::splat(0.0)),
        V::splat(1.0).div(denom).min(V::splat(f32::MAX)),
        V::splat(1.0),
    );
    (to_light, r, fatten, valid)
}

/// `color` plus one light's `fspot fatten I [kd N.L + ks spec^ns]` where it is lit.
#[inline(always)]
fn lit<V: Lanes, K: Kernel>(
    k: K,
    b: &Batch,
    s: &Shading<V>,
    l: &SceneLight,
    reach: Reach<V>,
    color: V3<V>,
    occluded: &mut Occluded,
) -> V3<V> {
    let normal = s.normal;
    let n_dot_l = normal.dot(reach.to_light);
    let mut lit = reach.valid.and(n_dot_l.gt(V::splat(0.0)));
    let mut bits = lit.bits();
    if bits == 0 {
        return color;
    }
    if k.shadows() && l.cast_shadows {
        let (ls, ps, gs) = (reach.to_light.store(), s.point.store(), s.geometric.store());
        let at = |a: &[F8; 3], l: usize| Vec3A::new(a[0][l], a[1][l], a[2][l]);
        let mut dist = [0.0; WIDTH];
        reach.distance.store(&mut dist);
        let mut rest = bits;
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if occluded(at(&ps, lane), at(&gs, lane), at(&ls, lane), dist[lane]) {
                bits &= !(1 << lane);
            }
        }
        if bits == 0 {
            return color;
        }
        lit = mask_of(bits);
    }
    let diffuse = reach
        .intensity
        .mul(V3::<V>::load(&b.diffuse).scale(n_dot_l));
    let term = if k.specular() && bits & b.glossy != 0 {
        let to_eye = s.to_eye;
        let cosine = specular_cosine(b, bits, normal, reach.to_light, to_eye, n_dot_l);
        let spec = lobe_power(cosine, V::load(&b.shininess));
        diffuse.add(reach.intensity.mul(V3::<V>::load(&b.specular).scale(spec)))
    } else {
        diffuse
    };
    let zero = V::splat(0.0);
    V3([
        color.0[0].add(V::select(lit, term.0[0], zero)),
        color.0[1].add(V::select(lit, term.0[1], zero)),
        color.0[2].add(V::select(lit, term.0[2], zero)),
    ])
}

/// `material::specular_cosine` per lane: `N.H` for Blinn lanes, `R.V` for Phong lanes (each
/// computed only if some lit lane needs it).
#[inline(always)]
fn specular_cosine<V: Lanes>(b: &Batch, bits: u32, n: V3<V>, l: V3<V>, v: V3<V>, n_dot_l: V) -> V {
    let phong = bits & b.phong;
    if phong == 0 {
        blinn(n, l, v)
    } else if phong == bits {
        mirror(n, l, v, n_dot_l)
    } else {
        V::select(mask_of(b.phong), mirror(n, l, v, n_dot_l), blinn(n, l, v))
    }
}

/// `N.H` with `H = normalize(L + V)`, as `N.(L + V) / |L + V|`; no halfway vector (0) for
/// `L == -V`.
#[inline(always)]
fn blinn<V: Lanes>(n: V3<V>, l: V3<V>, v: V3<V>) -> V {
    let h = l.add(v);
    let len2 = h.dot(h);
    V::select(
        len2.gt(V::splat(1e-12)),
        n.dot(h).div(len2.sqrt()),
        V::splat(0.0),
    )
}

/// `R.V` with the mirror direction `R = 2 (N.L) N - L`.
#[inline(always)]
fn mirror<V: Lanes>(n: V3<V>, l: V3<V>, v: V3<V>, n_dot_l: V) -> V {
    let two = V::splat(2.0).mul(n_dot_l);
    V3([two.mul(n.0[0]), two.mul(n.0[1]), two.mul(n.0[2])])
        .sub(l)
        .dot(v)
}

/// `material::lobe_power`: `clamp(x, 0, 1)^ns`, 0 below the smallest normal f32.
#[inline(always)]
fn lobe_power<V: Lanes>(x: V, ns: V) -> V {
    let p = pow01(x.max(V::splat(0.0)).min(V::splat(1.0)), ns);
    V::select(p.lt(V::splat(f32::MIN_POSITIVE)), V::splat(0.0), p)
}

/// `x^y` for `x` in [0, 1] and finite `y >= 0`, as `2^(y log2 x)`: `x^0 = 1` for every `x`
/// (also `0^0`), `0^y = 0` for `y > 0`, and 0 wherever the result is below `2^-126`.
///
/// `log2 x = e + log2 m` with `m` in [sqrt(1/2), sqrt(2)) and `ln m = 2 atanh(t)`,
/// `t = (m - 1) / (m + 1)`, `|t| < 0.172`, by its series to `t^9` (truncation below 3e-10);
/// `2^f`, `|f| <= 1/2`, by the Taylor series of `e^(f ln 2)` to degree 7 (below 6e-9).
/// Subnormal `x` is scaled by `2^24` first.
#[inline(always)]
fn pow01<V: Lanes>(x: V, y: V) -> V {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn pow_portable(x: f32, y: f32) -> f32 {
        let mut out = [0.0; WIDTH];
        pow01(Portable::splat(x), Portable::splat(y)).store(&mut out);
        out[0]
    }

    #[test]
    fn pow01_matches_f64_and_keeps_the_guards() {
        // Exact cases: the guards of `material::lobe_power` and `Light::incident`.
        assert_eq!(pow_portable(0.0, 0.0), 1.0);
        assert_eq!(pow_portable(0.3, 0.0), 1.0);
        assert_eq!(pow_portable(0.0, 2.5), 0.0);
        assert_eq!(pow_portable(1.0, 64.0), 1.0);
        assert_eq!(pow_portable(0.5, 1000.0), 0.0);
        assert_eq!(pow_portable(1e-40, 1.0), 0.0);
        // A dense sweep of x in (0, 1] (normal and subnormal) and of exponents.
        let mut worst = 0.0f64;
        let xs = (1..=4000)
            .map(|i| i as f32 / 4000.0)
            .chain([1e-40, 1e-30, 0.999_999_9]);
        for x in xs {
            for y in [0.25f32, 0.5, 1.0, 2.0, 2.5, 8.0, 32.0, 64.0, 127.5, 1000.0] {
                let want = (x as f64).powf(y as f64);
                let got = pow_portable(x, y) as f64;
                if want > 1e-30 {
                    // An error in log2 x of a few ulp: relative error grows with |log2 x^y|.
                    let scale = 1.0 + want.log2().abs();
                    worst = worst.max((got - want).abs() / want / scale);
                } else {
                    assert!(got <= 2e-30, "{x}^{y}: {got} for {want}");
                }
            }
        }
        assert!(worst < 2e-7, "relative error {worst} (1 + |log2 x^y|)");
    }

    #[test]
    fn avx_and_portable_powers_agree_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[target_feature(enable = "avx2")]
            unsafe fn avx(x: &[f32; 8], y: &[f32; 8]) -> [f32; 8] {
                let mut out = [0.0; 8];
                pow01(Avx::load(x), Avx::load(y)).store(&mut out);
                out
            }
            for i in 0..500 {
                let x: [f32; 8] = std::array::from_fn(|l| ((i * 8 + l) as f32 / 4000.0).min(1.0));
                let y: [f32; 8] =
                    std::array::from_fn(|l| [0.0, 0.5, 1.0, 3.0, 8.0, 32.0, 64.0, 200.0][l]);
                let x = std::hint::black_box(x);
                let mut want = [0.0; 8];
                pow01(Portable::load(&x), Portable::load(&y)).store(&mut want);
                // SAFETY: AVX2 was detected above.
                let got = unsafe { avx(&x, &y) };
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{x:?}");
            }
        }
    }
}
