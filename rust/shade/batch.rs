//! Shading eight hits at once: `model.rs`'s formulas over eight f32 lanes (structure of
//! arrays), in the AVX2 or the portable copy (`Simd`).
//!
//! `render::run_pass` fills a `Batch` of up to eight hits (triangle, barycentrics, ray
//! direction, vertex normals; or shading points already resolved) with their materials and
//! calls `shade`, which returns `ke + ka Ia + sum_i fspot_i fatten_i I_i B_i [kd (N.L_i) + ks
//! spec_i^ns]` per lane before the final clamp. Branches of the model are lane masks: a lane is
//! lit where the light reaches it and `N.L > 0`; only lit lanes of a shadow-casting light trace
//! an occlusion ray (through the caller's closure, one ray per lane), so the rays are exactly
//! those of the one-hit path. The colours equal the one-hit path's but for the powers (the
//! lanes' `pow01` against `powf`, see `num/real.rs`). Kernel flags stay compile-time constants
//! here too: a kernel without specular does not compute the lobe at all.

use std::marker::PhantomData;

use glam::Vec3A;
use obvhs::ray::Ray;

use crate::accel::triangle::{new_rays, offset_origins};
use crate::num::lanes::Lanes;
use crate::num::real::{Real, Vector, Wide, V3};
use crate::num::simd::{LaneFn, Simd};
use crate::render::lights::{Directions, Region};
use crate::render::plan::{Plan, Spectral};
use crate::scene::material::{Material, SpecularModel, NO_ROW};
use crate::shade::kernel::Kernel;
use crate::shade::model::{self, Coefficients, Lobes, Occluder, Reach, ShadingPoint};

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
    /// The lanes with lobes beyond Blinn-Phong's or a spectral row (`None` while none has:
    /// Blinn-Phong's RGB batches stay this size).
    ext: Option<Box<Extended>>,
}

/// The materials of a batch's lanes that the kernels resolving coefficients per hit read:
/// lobes beyond Blinn-Phong's (`Material::lobes`) and spectral rows (`Material::row`).
#[derive(Clone, Debug)]
struct Extended {
    /// Lanes whose material is kept here (bit per lane).
    lanes: u32,
    materials: [Material; WIDTH],
}

impl Batch {
    /// No lane in use, for reuse: lane data past `len` is ignored, so only the lane count and
    /// the per-lane bits are reset (a lobe or spectral store, if grown, is kept).
    #[inline(always)]
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        (self.raw, self.smooth, self.phong, self.glossy) = (0, 0, 0, 0);
        if let Some(ext) = &mut self.ext {
            ext.lanes = 0;
        }
    }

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
        if m.row != NO_ROW || m.extended() {
            let ext = self.ext.get_or_insert_with(|| {
                Box::new(Extended {
                    lanes: 0,
                    materials: [*m; WIDTH],
                })
            });
            ext.lanes |= bit;
            ext.materials[l] = *m;
        } else if let Some(ext) = &mut self.ext {
            ext.lanes &= !bit;
        }
        self.len += 1;
    }

    /// The lobes of the lanes that have lobes beyond Blinn-Phong's, in lanes (inlined into
    /// the kernel, whose target features its lane operations need).
    #[inline(always)]
    fn lobes<V: Wide>(&self) -> Option<Lobes<V3<V>>> {
        let ext = self.ext.as_ref()?;
        let mut any = false;
        let mut x = Lobes {
            oren: 0,
            gooch: 0,
            ggx: 0,
            oren_ab: (<V as Real>::c(1.0), <V as Real>::c(0.0)),
            alpha: <V as Real>::c(1.0),
            cool: V3::c(0.0),
            warm: V3::c(0.0),
            tone_kd: (<V as Real>::c(0.0), <V as Real>::c(0.0)),
        };
        let (mut a, mut b, mut alpha) = ([1.0; WIDTH], [0.0; WIDTH], [1.0; WIDTH]);
        let (mut cool, mut warm) = ([[0.0; WIDTH]; 3], [[0.0; WIDTH]; 3]);
        let (mut ta, mut tb) = ([0.0; WIDTH], [0.0; WIDTH]);
        for l in 0..self.len {
            if ext.lanes & (1 << l) == 0 {
                continue;
            }
            let Some(m) = ext.materials[l].lobes() else {
                continue;
            };
            any = true;
            x.oren |= m.oren << l;
            x.gooch |= m.gooch << l;
            x.ggx |= m.ggx << l;
            (a[l], b[l]) = m.oren_ab;
            alpha[l] = m.alpha;
            put(&mut cool, l, m.cool);
            put(&mut warm, l, m.warm);
            (ta[l], tb[l]) = m.tone_kd;
        }
        if !any {
            return None;
        }
        x.oren_ab = (V::load(&a), V::load(&b));
        x.alpha = V::load(&alpha);
        x.cool = load(&cool);
        x.warm = load(&warm);
        x.tone_kd = (V::load(&ta), V::load(&tb));
        Some(x)
    }

    /// The lanes' spectral pairs under scene light `light` and its colour, in lanes (`None`
    /// outside a spectral render).
    #[inline(always)]
    fn pairs<V: Wide>(&self, spectral: &Spectral, light: usize) -> ([V3<V>; 2], V3<V>) {
        let (mut d, mut s) = ([[0.0; WIDTH]; 3], [[0.0; WIDTH]; 3]);
        if let Some(ext) = &self.ext {
            for l in 0..self.len {
                if ext.lanes & (1 << l) != 0 {
                    let [pd, ps] = spectral.pair_of(&ext.materials[l], light);
                    put(&mut d, l, pd);
                    put(&mut s, l, ps);
                }
            }
        }
        let c = spectral.colors[light];
        ([load(&d), load(&s)], V3::new(c.x, c.y, c.z))
    }
}

/// Lane `l` of `dst` set to `v`.
#[inline(always)]
fn put(dst: &mut [F8; 3], l: usize, v: Vec3A) {
    dst[0][l] = v.x;
    dst[1][l] = v.y;
    dst[2][l] = v.z;
}

/// Lane `l` of `a`.
#[inline(always)]
fn at(a: &[F8; 3], l: usize) -> Vec3A {
    Vec3A::new(a[0][l], a[1][l], a[2][l])
}

/// The occlusion rays of a batch's lanes toward one light: each lane's shading point, its
/// geometric normal (facing the viewer), the unit direction toward the light and the light's
/// distance.
pub(crate) struct ShadowLanes {
    point: [F8; 3],
    geometric: [F8; 3],
    to_light: [F8; 3],
    distance: F8,
    /// In a recording pass (`record`), the rays themselves, made in lanes.
    rays: Option<RayLanes>,
}

/// Eight occlusion rays as `Ctx::shadow_ray` makes them one by one (`model::shadow_ray`, then
/// `offset_origin` and `new_ray`), made in lanes by the same operations, so the same rays bit
/// for bit: shading hands a packet's rays over without a scalar pass per lane.
pub(crate) struct RayLanes {
    origin: [F8; 3],
    direction: [F8; 3],
    inv_direction: [F8; 3],
    tmax: F8,
}

impl RayLanes {
    #[inline(always)]
    fn new<V: Wide>(p: &ShadingPoint<V3<V>>, reach: &Reach<V3<V>>) -> RayLanes {
        Self::of(p.point, p.geometric, reach.to_light, reach.distance)
    }

    /// The rays from `point` (geometric normal `geometric`) toward lights at `distance` along
    /// `to_light`.
    #[inline(always)]
    fn of<V: Wide>(point: V3<V>, geometric: V3<V>, to_light: V3<V>, distance: V) -> RayLanes {
        let (side, tmax) = model::shadow_ray(geometric, to_light, distance);
        let origin = offset_origins(point.0, side.0);
        let [origin, direction, inv_direction] = new_rays(origin, to_light.0);
        let mut rays = RayLanes {
            origin: store(V3(origin)),
            direction: store(V3(direction)),
            inv_direction: store(V3(inv_direction)),
            tmax: [0.0; WIDTH],
        };
        Lanes::store(tmax, &mut rays.tmax);
        rays
    }

    /// Lane `l`'s ray.
    #[inline(always)]
    pub(crate) fn ray(&self, l: usize) -> Ray {
        Ray {
            origin: at(&self.origin, l),
            direction: at(&self.direction, l),
            inv_direction: at(&self.inv_direction, l),
            tmin: 0.0,
            tmax: self.tmax[l],
        }
    }
}

impl ShadowLanes {
    /// The lanes' rays, in a recording pass.
    #[inline(always)]
    pub(crate) fn rays(&self) -> Option<&RayLanes> {
        self.rays.as_ref()
    }

    /// Lane `l`: `(point, geometric, to_light, distance)`.
    #[inline(always)]
    pub(crate) fn lane(&self, l: usize) -> (Vec3A, Vec3A, Vec3A, f32) {
        (
            at(&self.point, l),
            at(&self.geometric, l),
            at(&self.to_light, l),
            self.distance[l],
        )
    }
}

/// What shading asks of the shadows: `occluded(light, rays, lit)` gets the place of a
/// shadow-casting light in the list of lights `shade` sums, the lanes' occlusion rays toward it and the lanes lit by it, and
/// returns those of the lit lanes whose ray reaches the light.
pub(crate) type Occluded<'a> = dyn FnMut(usize, &ShadowLanes, u32) -> u32 + 'a;

/// Three lanes vectors from structure-of-arrays storage.
#[inline(always)]
fn load<V: Wide>(a: &[F8; 3]) -> V3<V> {
    V3([V::load(&a[0]), V::load(&a[1]), V::load(&a[2])])
}

/// `v` into structure-of-arrays storage.
#[inline(always)]
fn store<V: Wide>(v: V3<V>) -> [F8; 3] {
    let mut a = [[0.0; WIDTH]; 3];
    for (o, c) in a.iter_mut().zip(v.0) {
        Lanes::store(c, o);
    }
    a
}

/// The local colour of each lane of `b`, per channel (lanes past `b.len` hold garbage), in
/// `simd`'s copy, summed over `lights` (indices into `Plan::lights`, in summation order).
/// `occluded` traces one occlusion ray; it is called only for lit lanes of shadow-casting
/// lights when the kernel has shadows.
#[inline]
pub(crate) fn shade<K: Kernel>(
    simd: Simd,
    k: K,
    (plan, lights): (&Plan, &[u32]),
    b: &Batch,
    occluded: &mut Occluded,
) -> [F8; 3] {
    simd.run(ShadeBatch {
        k,
        plan,
        lights,
        b,
        occluded,
        records: false,
    })
}

/// The occlusion queries `shade` would make for batch `b`, made through `occluded` (whose
/// answers are ignored) without the shading: the lanes and rays are the ones `shade` asks
/// about, since the loop is the same up to the query (`Occluder::records`).
pub(crate) fn record<K: Kernel>(
    simd: Simd,
    k: K,
    (plan, lights): (&Plan, &[u32]),
    b: &Batch,
    occluded: &mut Occluded,
) {
    simd.run(ShadeBatch {
        k,
        plan,
        lights,
        b,
        occluded,
        records: true,
    });
}

/// `shade_lanes` as code over the lanes.
struct ShadeBatch<'a, 'o, K> {
    k: K,
    plan: &'a Plan,
    lights: &'a [u32],
    b: &'a Batch,
    occluded: &'a mut Occluded<'o>,
    /// Only the occlusion queries (`record`).
    records: bool,
}

impl<K: Kernel> LaneFn for ShadeBatch<'_, '_, K> {
    type Output = [F8; 3];
    #[inline(always)]
    fn run<V: Wide>(self) -> [F8; 3] {
        let occluded = (self.occluded, self.records);
        shade_lanes::<V, K>(self.k, (self.plan, self.lights), self.b, occluded)
    }
}

/// `resolve_lanes` as code over the lanes.
struct ResolveBatch<'a, K> {
    k: K,
    b: &'a mut Batch,
}

impl<K: Kernel> LaneFn for ResolveBatch<'_, K> {
    type Output = ();
    #[inline(always)]
    fn run<V: Wide>(self) {
        let s = resolve::<V, K>(self.k, self.b);
        let b = self.b;
        b.point = store(s.point);
        b.normal = store(s.normal);
        b.geometric = store(s.geometric);
        b.to_eye = store(s.to_eye);
        b.raw = 0;
    }
}

impl Batch {
    /// Resolves the lanes pushed as hits into shading points, in place (the same values
    /// `shade` would resolve), so the tile can bound its hits before it selects lights.
    #[inline]
    pub(crate) fn resolve<K: Kernel>(&mut self, simd: Simd, k: K) {
        if self.raw != 0 {
            simd.run(ResolveBatch { k, b: self });
        }
    }

    /// Lane `l`'s shading point (after `resolve`): what `render::surface` gives its hit.
    #[inline(always)]
    pub(crate) fn shading_point(&self, l: usize) -> ShadingPoint<Vec3A> {
        debug_assert_eq!(self.raw & (1 << l), 0, "resolve the batch first");
        ShadingPoint {
            point: at(&self.point, l),
            normal: at(&self.normal, l),
            geometric: at(&self.geometric, l),
            to_eye: at(&self.to_eye, l),
        }
    }

    /// Adds the lanes' points and materials to `region` (after `resolve`).
    pub(crate) fn bound(&self, region: &mut Region) {
        debug_assert_eq!(self.raw, 0, "resolve the batch first");
        for l in 0..self.len {
            if let Some(ext) = self.ext.as_ref().filter(|e| e.lanes & (1 << l) != 0) {
                region.add_bounded(at(&self.point, l), ext.materials[l].bounds());
                continue;
            }
            region.add(
                at(&self.point, l),
                (at(&self.diffuse, l), at(&self.specular, l)),
                (self.shininess[l], self.phong & (1 << l) != 0),
            );
        }
    }

    /// Adds the lanes of `batches` (resolved) to `region`: their points and materials, and
    /// the cones of their normals and directions to the eye (`Region::cones`), a lane array at
    /// a time.
    pub(crate) fn bound_all<T>(simd: Simd, batches: &[(Batch, T)], region: &mut Region) {
        simd.run(BoundBatches { batches, region });
    }

    /// The lanes in use, as a mask.
    #[inline(always)]
    fn live<V: Lanes>(&self) -> V {
        const LANE: F8 = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        V::load(&LANE).lt(V::splat(self.len as f32))
    }
}

/// `Batch::bound_all` as code over the lanes.
struct BoundBatches<'a, T> {
    batches: &'a [(Batch, T)],
    region: &'a mut Region,
}

impl<T> LaneFn for BoundBatches<'_, T> {
    type Output = ();
    #[inline(always)]
    fn run<V: Wide>(self) {
        bound_lanes::<V, T>(self.batches, self.region);
    }
}

/// `BoundBatches` over lanes `V`.
#[inline(always)]
fn bound_lanes<V: Lanes, T>(batches: &[(Batch, T)], region: &mut Region) {
    let (inf, zero) = (V::splat(f32::INFINITY), V::splat(0.0));
    let (mut lo, mut hi) = ([inf; 3], [V::splat(f32::NEG_INFINITY); 3]);
    let (mut kd, mut ks, mut ns) = ([zero; 3], [zero; 3], inf);
    let mut phong = 0;
    for (b, _) in batches {
        debug_assert_eq!(b.raw, 0, "resolve the batch first");
        if b.ext.is_some() {
            // Lanes with lobes beyond Blinn-Phong's bound their materials their own way.
            b.bound(region);
            continue;
        }
        let live = b.live::<V>();
        for c in 0..3 {
            let p = V::load(&b.point[c]);
            lo[c] = lo[c].min(V::select(live, p, inf));
            hi[c] = hi[c].max(V::select(live, p, V::splat(f32::NEG_INFINITY)));
            kd[c] = kd[c].max(V::select(live, V::load(&b.diffuse[c]), zero));
            ks[c] = ks[c].max(V::select(live, V::load(&b.specular[c]), zero));
        }
        // As `Region::add`: a NaN or negative exponent counts as 0.
        let n = V::load(&b.shininess);
        let n = V::select(Lanes::le(zero, n), n, zero);
        ns = ns.min(V::select(live, n, inf));
        phong |= b.phong & ((1u32 << b.len) - 1);
    }
    region.add_box(
        (
            across3(lo, f32::min, f32::INFINITY),
            across3(hi, f32::max, f32::NEG_INFINITY),
        ),
        (across3(kd, f32::max, 0.0), across3(ks, f32::max, 0.0)),
        (across(ns, f32::min, f32::INFINITY), phong != 0),
    );
    region.cones(
        LaneDirections::<V, T> {
            batches,
            eye: false,
            lanes: PhantomData,
        },
        LaneDirections::<V, T> {
            batches,
            eye: true,
            lanes: PhantomData,
        },
    );
}

/// `f` folded over the lanes of `v`, from `start`.
#[inline(always)]
fn across<V: Lanes>(v: V, f: fn(f32, f32) -> f32, start: f32) -> f32 {
    let mut a = [0.0; WIDTH];
    v.store(&mut a);
    a.into_iter().fold(start, f)
}

/// `across` for each component.
#[inline(always)]
fn across3<V: Lanes>(v: [V; 3], f: fn(f32, f32) -> f32, start: f32) -> Vec3A {
    Vec3A::new(
        across(v[0], f, start),
        across(v[1], f, start),
        across(v[2], f, start),
    )
}

/// The unit shading normals (or, `eye`, directions to the eye) of batches' lanes, for
/// `Region::cones`, a lane array at a time.
struct LaneDirections<'a, V, T> {
    batches: &'a [(Batch, T)],
    eye: bool,
    lanes: PhantomData<V>,
}

impl<V: Lanes, T> LaneDirections<'_, V, T> {
    #[inline(always)]
    fn of<'b>(&self, b: &'b Batch) -> &'b [F8; 3] {
        if self.eye {
            &b.to_eye
        } else {
            &b.normal
        }
    }
}

impl<V: Lanes, T> Directions for LaneDirections<'_, V, T> {
    #[inline(always)]
    fn sum(&self) -> Vec3A {
        let zero = V::splat(0.0);
        let mut sum = [zero; 3];
        for (b, _) in self.batches {
            let (live, d) = (b.live::<V>(), self.of(b));
            for c in 0..3 {
                sum[c] = sum[c].add(V::select(live, V::load(&d[c]), zero));
            }
        }
        across3(sum, |a, b| a + b, 0.0)
    }

    #[inline(always)]
    fn least(&self, axis: Vec3A) -> f32 {
        let one = V::splat(1.0);
        let mut least = one;
        for (b, _) in self.batches {
            let d = self.of(b);
            let dot = V::load(&d[0])
                .mul(V::splat(axis.x))
                .add(V::load(&d[1]).mul(V::splat(axis.y)))
                .add(V::load(&d[2]).mul(V::splat(axis.z)));
            // Lanes not in use and NaN are left out, as `Each` leaves NaN out.
            let keep = Lanes::eq(dot, dot).and(b.live::<V>());
            least = least.min(V::select(keep, dot, one));
        }
        across(least, f32::min, 1.0)
    }
}

/// Shadow queries of a batch: the lit lanes' occlusion rays toward the light being summed
/// (`light`, its place in the batch's list of lights), through the caller's closure.
struct Shadows<'a, 'b> {
    occluded: &'a mut Occluded<'b>,
    light: usize,
    /// Only the queries: the light loop stops at each light's (`record`).
    records: bool,
}

impl<V: Wide> Occluder<V3<V>> for Shadows<'_, '_> {
    #[inline(always)]
    fn unoccluded(&mut self, p: &ShadingPoint<V3<V>>, reach: &Reach<V3<V>>, lit: u32) -> u32 {
        let mut rays = ShadowLanes {
            point: store(p.point),
            geometric: store(p.geometric),
            to_light: store(reach.to_light),
            distance: [0.0; WIDTH],
            rays: self.records.then(|| RayLanes::new(p, reach)),
        };
        Lanes::store(reach.distance, &mut rays.distance);
        (self.occluded)(self.light, &rays, lit)
    }

    #[inline(always)]
    fn records(&self) -> bool {
        self.records
    }
}

#[inline(always)]
fn shade_lanes<V: Wide, K: Kernel>(
    k: K,
    (plan, lights): (&Plan, &[u32]),
    b: &Batch,
    (occluded, records): (&mut Occluded, bool),
) -> [F8; 3] {
    let s = resolve::<V, K>(k, b);
    let mut c = Coefficients {
        diffuse: load::<V>(&b.diffuse),
        specular: load(&b.specular),
        shininess: V::load(&b.shininess),
        phong: b.phong,
        glossy: b.glossy,
        lobes: None,
        paired: None,
    };
    let color = load::<V>(&b.base);
    let mut shadows = Shadows {
        occluded,
        light: 0,
        records,
    };
    // Kernels that resolve coefficients per hit also read lobes and spectral pairs; the light
    // loop is compiled for the lobes this batch holds (`model::with_lobes`).
    if !k.varying() {
        return sum_lights::<0, V, K>(k, (plan, lights, None), b, (&s, c), color, &mut shadows);
    }
    c.lobes = b.lobes::<V>();
    let spectral = plan.spectral.as_deref();
    model::with_lobes!(model::lobe_set(&c.lobes), M => {
        sum_lights::<M, V, K>(k, (plan, lights, spectral), b, (&s, c), color, &mut shadows)
    })
}

/// `color` plus the batch's terms of `lights`, compiled with the lobe set `M`.
// Not inlined in debug builds: eight inlined copies of the loop, whose stack slots an
// unoptimised build does not share, overflow a worker's stack. (Optimised builds inline it,
// so the loop keeps the kernel's target features.)
#[cfg_attr(not(debug_assertions), inline(always))]
fn sum_lights<const M: u8, V: Wide, K: Kernel>(
    k: K,
    (plan, lights, spectral): (&Plan, &[u32], Option<&Spectral>),
    b: &Batch,
    (s, mut c): (&ShadingPoint<V3<V>>, Coefficients<V3<V>>),
    mut color: V3<V>,
    shadows: &mut Shadows,
) -> [F8; 3] {
    let live = V::mask((1u32 << b.len) - 1);
    for (slot, &i) in lights.iter().enumerate() {
        let l = &plan.lights[i as usize];
        let cast = k.shadows() && l.cast_shadows;
        if shadows.records && !cast {
            continue;
        }
        let Some(reach) = model::reach(&l.light, s.point, live) else {
            continue;
        };
        shadows.light = slot;
        if let Some(sp) = spectral {
            let ([d, sp_s], w) = b.pairs::<V>(sp, l.index);
            (c.diffuse, c.specular, c.paired) = (d, sp_s, Some(w));
        }
        if let Some(t) = model::light_term::<M, _, _, _>(k.specular(), cast, s, &c, &reach, shadows)
        {
            color = color.add(V3::select(t.lit, t.sum(), V3::c(0.0)));
        }
    }
    store(color)
}

/// The batch's shading points: the pushed ones, with the `push_hit` lanes resolved by
/// `model::shading_point`.
#[inline(always)]
fn resolve<V: Wide, K: Kernel>(k: K, b: &Batch) -> ShadingPoint<V3<V>> {
    let given = ShadingPoint {
        point: load(&b.point),
        normal: load(&b.normal),
        geometric: load(&b.geometric),
        to_eye: load(&b.to_eye),
    };
    if b.raw == 0 {
        return given;
    }
    let tri = [load(&b.tri[0]), load(&b.tri[1]), load(&b.tri[2])];
    let smooth = if k.smooth() && b.raw & b.smooth != 0 {
        let ns = &b.vertex_normals;
        Some((
            [load(&ns[0]), load(&ns[1]), load(&ns[2])],
            V::mask(b.smooth),
        ))
    } else {
        None
    };
    let (u, v) = (V::load(&b.u), V::load(&b.v));
    let s = model::shading_point(tri, u, v, load(&b.dir), smooth);
    let raw = V::mask(b.raw);
    ShadingPoint {
        point: V3::select(raw, s.point, given.point),
        normal: V3::select(raw, s.normal, given.normal),
        geometric: V3::select(raw, s.geometric, given.geometric),
        to_eye: V3::select(raw, s.to_eye, given.to_eye),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "x86_64")]
    use crate::num::lanes::Avx;
    use crate::num::lanes::Portable;
    use crate::num::real::pow01_lanes;
    use crate::render::lights::{LightTree, Selection};
    use crate::render::plan::{Options, SceneLight};
    use crate::scene::light::Light;
    use crate::scene::material::DiffuseModel;
    use crate::shade::kernel::Fixed;
    use crate::shade::point::occlusion_ray;

    /// A small deterministic generator (xorshift), for inputs only.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
        fn direction(&mut self) -> Vec3A {
            loop {
                let v = Vec3A::new(self.next(), self.next(), self.next()) * 2.0 - Vec3A::ONE;
                if v.length_squared() > 0.01 {
                    return v.normalize();
                }
            }
        }
    }

    /// One hit shaded the way `point.rs` shades it (the model in f32, scalar, no shadows).
    fn one_hit(plan: &Plan, m: &Material, at: &ShadingPoint<Vec3A>) -> [f32; 3] {
        struct Lit;
        impl Occluder<Vec3A> for Lit {
            fn unoccluded(&mut self, _: &ShadingPoint<Vec3A>, _: &Reach<Vec3A>, lit: u32) -> u32 {
                lit
            }
        }
        let c = m.coefficients();
        let mut color = model::base(m.emissive, m.ambient, plan.ambient);
        for l in plan
            .directional
            .iter()
            .chain(&plan.points)
            .chain(&plan.spots)
        {
            if let Some(reach) = model::reach(&l.light, at.point, true) {
                if let Some(t) = model::light_term::<{ model::lobe::ALL }, _, _, _>(
                    true, false, at, &c, &reach, &mut Lit,
                ) {
                    color = color.add(t.sum());
                }
            }
        }
        color.to_array()
    }

    /// A mix of lights: ambient, directional, two points (one at the origin) and a spot.
    fn scene_lights() -> Vec<SceneLight> {
        [
            Light::ambient([0.1, 0.2, 0.1]).unwrap(),
            Light::directional([-0.3, -0.5, -1.0], [0.6, 0.5, 0.4]).unwrap(),
            Light::point([1.0, 1.5, 2.0], [1.2, 1.0, 0.8], [1.0, 0.2, 0.1]).unwrap(),
            Light::point([0.0, 0.0, 0.0], [0.3; 3], [0.0, 0.0, 1.0]).unwrap(),
            Light::spot(
                [0.0, 3.0, 2.0],
                [0.0, -1.0, -0.8],
                [0.9, 0.9, 1.5],
                [1.0, 0.0, 0.05],
                65.0,
                8.0,
            )
            .unwrap(),
        ]
        .into_iter()
        .enumerate()
        .map(|(index, light)| SceneLight {
            light,
            cast_shadows: false,
            index,
        })
        .collect()
    }

    /// The largest relative difference between kernel `k`'s lanes and the one-hit path (with
    /// every lobe compiled in) over 400 random batches of `materials` under `scene_lights`;
    /// the portable and AVX2 copies of the lanes agree bit for bit.
    fn worst_against_one_hit<K: Kernel>(k: K, materials: &[Material]) -> f32 {
        let lights = scene_lights();
        let plan = Plan::new(Options::default(), &lights, materials.to_vec(), false).unwrap();
        let mut every = Selection::default();
        LightTree::build(&plan.lights, None).every(true, &mut every);
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut worst = 0.0f32;
        for round in 0..400 {
            let mut batch = Batch::default();
            let mut points = Vec::new();
            let len = 1 + round % WIDTH;
            for lane in 0..len {
                let m = &materials[(round + lane) % materials.len()];
                let normal = rng.direction();
                let mut to_eye = rng.direction();
                if normal.dot(to_eye) < 0.0 {
                    to_eye = -to_eye;
                }
                // Lane 0 of every fourth batch sits on the point light at the origin (r = 0).
                let point = if round % 4 == 0 && lane == 0 {
                    Vec3A::ZERO
                } else {
                    rng.direction() * 2.0
                };
                batch.push(point, [normal, normal], to_eye, m, plan.ambient);
                points.push((
                    m,
                    ShadingPoint {
                        point,
                        normal,
                        geometric: normal,
                        to_eye,
                    },
                ));
            }
            let mut never =
                |_, _: &ShadowLanes, _| -> u32 { unreachable!("no light casts shadows") };
            let mut copies = vec![shade(
                Simd::Portable,
                k,
                (&plan, &every.lights),
                &batch,
                &mut never,
            )];
            if Simd::Avx2.available() {
                copies.push(shade(
                    Simd::Avx2,
                    k,
                    (&plan, &every.lights),
                    &batch,
                    &mut never,
                ));
                assert_eq!(
                    copies[0].map(|c| c.map(f32::to_bits)),
                    copies[1].map(|c| c.map(f32::to_bits))
                );
            }
            for (lane, (m, at)) in points.iter().enumerate() {
                let want = one_hit(&plan, m, at);
                for (ch, w) in want.iter().enumerate() {
                    let got = copies[0][ch][lane];
                    let err = (got - w).abs() / w.abs().max(1e-3);
                    worst = worst.max(err);
                }
            }
        }
        worst
    }

    #[test]
    fn lanes_equal_the_one_hit_path() {
        let materials = [
            Material {
                diffuse: Vec3A::new(0.8, 0.3, 0.2),
                specular: Vec3A::splat(0.5),
                shininess: 64.0,
                ..Material::default()
            },
            Material {
                diffuse: Vec3A::splat(0.4),
                specular: Vec3A::new(0.2, 0.9, 0.4),
                shininess: 12.0,
                model: SpecularModel::Phong,
                ..Material::default()
            },
            Material {
                specular: Vec3A::ZERO,
                ..Material::default()
            },
            Material {
                shininess: 0.0,
                ..Material::default()
            },
            Material {
                emissive: Vec3A::new(0.05, 0.0, 0.1),
                specular: Vec3A::ONE,
                shininess: 4000.0,
                ..Material::default()
            },
        ];
        let worst =
            worst_against_one_hit(Fixed::<true, false, false, false, false, false>, &materials);
        // The lanes' polynomial power against `powf`: a few f32 ulps.
        assert!(worst < 2e-6, "largest relative difference {worst}");
        assert!(
            worst > 0.0,
            "the two paths compute the powers differently, so some lane differs"
        );
    }

    #[test]
    fn each_lobe_set_shades_like_every_lobe_compiled_in() {
        // Batches of each combination of the three lobes (with Blinn-Phong lanes beside them)
        // run the light loop compiled for that set alone (`model::with_lobes`); the one-hit
        // reference has every lobe compiled in. A lobe missing from a set would shade its
        // lanes as Blinn-Phong's, far from the reference.
        let lobes = [
            Material {
                diffuse_model: DiffuseModel::OrenNayar,
                sigma: 0.6,
                ..Material::default()
            },
            Material {
                diffuse_model: DiffuseModel::Gooch,
                diffuse: Vec3A::new(0.7, 0.2, 0.1),
                ..Material::default()
            },
            Material {
                model: SpecularModel::Ggx,
                roughness: 0.3,
                specular: Vec3A::new(0.9, 0.6, 0.3),
                ..Material::default()
            },
        ];
        let vary = Fixed::<true, false, false, false, false, true>;
        for set in 1..8usize {
            let mut materials: Vec<Material> = (0..3)
                .filter(|i| set & (1 << i) != 0)
                .map(|i| lobes[i])
                .collect();
            materials.push(Material {
                shininess: 40.0,
                ..Material::default()
            });
            let worst = worst_against_one_hit(vary, &materials);
            assert!(
                worst < 1e-5,
                "lobe set {set}: largest relative difference {worst}"
            );
        }
    }

    fn pow_portable(x: f32, y: f32) -> f32 {
        let mut out = [0.0; WIDTH];
        pow01_lanes(<Portable as Lanes>::splat(x), <Portable as Lanes>::splat(y)).store(&mut out);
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
                pow01_lanes(Avx::load(x), Avx::load(y)).store(&mut out);
                out
            }
            for i in 0..500 {
                let x: [f32; 8] = std::array::from_fn(|l| ((i * 8 + l) as f32 / 4000.0).min(1.0));
                let y: [f32; 8] =
                    std::array::from_fn(|l| [0.0, 0.5, 1.0, 3.0, 8.0, 32.0, 64.0, 200.0][l]);
                let x = std::hint::black_box(x);
                let mut want = [0.0; 8];
                pow01_lanes(Portable::load(&x), Portable::load(&y)).store(&mut want);
                // SAFETY: AVX2 was detected above.
                let got = unsafe { avx(&x, &y) };
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{x:?}");
            }
        }
    }

    #[test]
    fn lane_occlusion_rays_are_the_single_rays() {
        // Points near 0 (the absolute offset), negative and large coordinates (the ulp steps),
        // directions with components at, below and just above obvhs's eps, -0.0, lights on
        // the back side of the geometric normal, at a distance and at infinity.
        let mut rng = Rng(29);
        let scales = [1e-3f32, 0.02, 1.0, 40.0, 3e5];
        let tiny = [
            0.0,
            -0.0,
            f32::EPSILON,
            -f32::EPSILON,
            2.0 * f32::EPSILON,
            1e-30,
        ];
        fn lanes<V: Wide>(inputs: &[[F8; 3]; 3], distance: &F8) -> RayLanes {
            let load = |a: &[F8; 3]| V3([V::load(&a[0]), V::load(&a[1]), V::load(&a[2])]);
            let [point, geometric, to_light] = [&inputs[0], &inputs[1], &inputs[2]].map(load);
            RayLanes::of(point, geometric, to_light, V::load(distance))
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn avx(inputs: &[[F8; 3]; 3], distance: &F8) -> RayLanes {
            lanes::<Avx>(inputs, distance)
        }
        let bits = |r: &Ray| {
            let v =
                [r.origin, r.direction, r.inv_direction].map(|v| v.to_array().map(f32::to_bits));
            (v, r.tmin.to_bits(), r.tmax.to_bits())
        };
        for round in 0..400 {
            let mut inputs = [[[0.0f32; WIDTH]; 3]; 3];
            let mut distance = [0.0f32; WIDTH];
            for l in 0..WIDTH {
                let scale = scales[(round + l) % scales.len()];
                let mut p =
                    (Vec3A::new(rng.next(), rng.next(), rng.next()) * 2.0 - Vec3A::ONE) * scale;
                let mut d = rng.direction();
                if l % 3 == 0 {
                    d[l % 3] = tiny[(round + l) % tiny.len()];
                    d = d.normalize_or(Vec3A::Z);
                    d[(round + l) % 3] = tiny[(round + 2 * l) % tiny.len()];
                }
                if l == 7 {
                    p = Vec3A::new(-0.0, 0.03125, -0.03125);
                }
                let n = rng.direction();
                for (k, v) in [p, n, d].iter().enumerate() {
                    for a in 0..3 {
                        inputs[k][a][l] = v[a];
                    }
                }
                distance[l] = if l == 5 {
                    f32::INFINITY
                } else {
                    rng.next() * 10.0 * scale
                };
            }
            let mut copies = vec![lanes::<Portable>(&inputs, &distance)];
            #[cfg(target_arch = "x86_64")]
            if Simd::Avx2.available() {
                // SAFETY: the CPU has AVX2 (checked above).
                copies.push(unsafe { avx(&inputs, &distance) });
            }
            for rays in &copies {
                for l in 0..WIDTH {
                    let at =
                        |k: usize| Vec3A::new(inputs[k][0][l], inputs[k][1][l], inputs[k][2][l]);
                    let want = occlusion_ray(at(0), at(1), at(2), distance[l]);
                    assert_eq!(bits(&rays.ray(l)), bits(&want), "round {round}, lane {l}");
                }
            }
        }
    }
}
