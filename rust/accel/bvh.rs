//! Thin wrapper over an obvhs compressed wide BVH (CWBVH) with a watertight triangle test.
//!
//! `Bvh::build` takes world-space triangles, builds with obvhs's PLOC builder and stores the
//! triangles in the leaf order of the packet tree (`packet.rs`), so that each packet leaf reads
//! consecutive triangles; the CWBVH's `primitive_indices` are rewritten to positions in that
//! order (its leaves hold 1 to 3 triangles of one packet leaf, but the triangles of one CWBVH
//! node's leaves are not consecutive there). Camera rays in packets, the tiles the renderer
//! traces, 1 thread: 4M-triangle knot 0.127 -> 0.120 s, bunny 0.045 -> 0.043 s, against the
//! CWBVH's leaf order with a slot list per packet leaf; single rays over the CWBVH, one more
//! load per triangle: knot 0.274 -> 0.283 s, bunny unchanged at 0.20 s. `Hit::triangle` is
//! always the index into the caller's input (the reorder stays hidden here). Triangles of
//! exactly zero area are left out: they are never hit.
//!
//! The triangle test is Woop, Benthin and Wald (2013), "Watertight Ray/Triangle Intersection"
//! (JCGT 2(1)): vertices are translated to the ray origin and sheared so the ray runs along +z;
//! the 2D edge functions U, V, W are recomputed in f64 when one is exactly 0, so a ray through a
//! shared edge or vertex hits at least one of the triangles around it. Barycentrics come out of
//! the same computation (`U, V, W / det`).
//!
//! The closest hit is deterministic: on an exact tie in `t` (a ray through an edge or vertex
//! shared by several triangles) the smaller input index wins (`closer`), and nodes are culled at
//! a conservative bound past the best hit (`cull_bound`, and a widened slab test) so that a tie
//! is always found. The answer therefore depends neither on traversal order nor on the tree:
//! every `BuildQuality` preset, and the packet traversal of `closest_hits` (`packet.rs`, over a
//! binary tree from the same build), give the same hit bit for bit.

use std::time::{Duration, Instant};

use glam::{DVec3, UVec2, Vec3A, Vec4};
use rayon::prelude::*;

use obvhs::{
    aabb::Aabb,
    bvh2::{reinsertion::ReinsertionOptimizer, Bvh2},
    cwbvh::{
        bvh2_to_cwbvh::bvh2_to_cwbvh, node::extract_byte64, node::CwBvhNode, CwBvh, Traversal,
    },
    faststack::FastStack,
    ploc::PlocBuilder,
    ray::Ray,
    triangle::Triangle,
    BvhBuildParams,
};

use crate::accel::packet::PacketBvh;
use crate::num::simd::Simd;

/// How much work the builder spends on tree quality (obvhs presets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BuildQuality {
    /// `fastest_build`: PLOC search distance 1, no reinsertion.
    Fastest,
    /// `very_fast_build`.
    VeryFast,
    /// `fast_build`: the default, best total time for one frame at 1080p on the bunny.
    #[default]
    Fast,
    /// `medium_build`.
    Medium,
    /// `slow_build`: spatial pre-splits, wider search.
    Slow,
    /// `very_slow_build`.
    VerySlow,
}

impl BuildQuality {
    /// Parses the user-facing preset name.
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "fastest" => Self::Fastest,
            "very_fast" => Self::VeryFast,
            "fast" => Self::Fast,
            "medium" => Self::Medium,
            "slow" => Self::Slow,
            "very_slow" => Self::VerySlow,
            _ => return None,
        })
    }

    fn params(self) -> BvhBuildParams {
        match self {
            Self::Fastest => BvhBuildParams::fastest_build(),
            Self::VeryFast => BvhBuildParams::very_fast_build(),
            Self::Fast => BvhBuildParams::fast_build(),
            Self::Medium => BvhBuildParams::medium_build(),
            // Spatial pre-splits duplicate leaf references; our leaf-order copy of the triangles
            // handles that, so the slow presets are used unchanged.
            Self::Slow => BvhBuildParams::slow_build(),
            Self::VerySlow => BvhBuildParams::very_slow_build(),
        }
    }
}

/// A closest hit: distance along the unit ray and barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray (the ray direction is unit length, so this is metric).
    pub t: f32,
    /// Barycentric weight of vertex 1.
    pub u: f32,
    /// Barycentric weight of vertex 2.
    pub v: f32,
    /// Index of the triangle in the input of `Bvh::build`.
    pub triangle: u32,
    /// Position of the triangle in the BVH's leaf order (for `Bvh::vertices`). With spatial
    /// splits a triangle is stored more than once, and either copy may be named.
    pub(crate) slot: u32,
}

/// The BVH and its triangles in leaf order.
pub struct Bvh {
    cwbvh: CwBvh,
    /// The binary tree of the same build, for packets of camera rays (`closest_hits`).
    packet: PacketBvh,
    /// Triangle vertices, in the packet tree's leaf order; CWBVH slot `s` holds
    /// `leaf_tris[cwbvh.primitive_indices[s]]`.
    leaf_tris: Vec<[Vec3A; 3]>,
    /// Input index of each entry of `leaf_tris`.
    leaf_ids: Vec<u32>,
    /// Seconds spent building.
    pub build_time: Duration,
}

/// A ray for this BVH: use this, not `Ray::new`, for every ray that is traced.
///
/// obvhs inverts a `-0.0` direction component to `-1/eps` but picks the slab order with
/// `d < 0.0` (false for `-0.0`), so such a ray misses every box that is flat along that axis
/// (a single quad, a floor). Adding `+0.0` turns `-0.0` into `+0.0` and changes nothing else.
#[inline(always)]
pub fn new_ray(origin: Vec3A, direction: Vec3A, tmin: f32, tmax: f32) -> Ray {
    Ray::new(origin, direction + Vec3A::ZERO, tmin, tmax)
}

/// Origin for a secondary ray leaving a surface at `p` on the side of the unit normal `n`.
///
/// Wachter and Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
/// Gems, ch. 6): each coordinate moves by `256 n_i` units in the last place of its float (so the
/// offset grows with |p|, like the rounding error of `p`), and by `n_i / 65536` absolute near 0,
/// where ulps are too small to cover the error of the hit point. At |p| = 1 the offset is about
/// 3e-5; at 1e5 about 2; it scales with the magnitude of the coordinates, not the scene.
#[inline(always)]
pub fn offset_origin(p: Vec3A, n: Vec3A) -> Vec3A {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let bump = |p: f32, n: f32| {
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            let of = (INT_SCALE * n) as i32;
            // Moving the bits of a negative float up makes it more negative: flip the step.
            let of = if p < 0.0 { -of } else { of };
            f32::from_bits((p.to_bits() as i32).wrapping_add(of) as u32)
        }
    };
    Vec3A::new(bump(p.x, n.x), bump(p.y, n.y), bump(p.z, n.z))
}

/// Which children of a CWBVH node `ray` enters within `[ray.tmin, ray.tmax]`, as obvhs's
/// traversal hit mask.
///
/// The slab test of obvhs's `CwBvhNode::intersect_ray` (Ylitie et al. 2017, 4 children at a
/// time in SSE), with one change: obvhs clamps the entry distance to a fixed 1e-4 instead of
/// `ray.tmin`, so boxes a ray leaves within 1e-4 of its origin are skipped, and with them a
/// surface 1e-4 in front of the camera or an occluder 1e-4 from a shadow ray's start. Here the
/// ray's own interval is used, so visibility does not depend on an absolute distance; and the
/// far distance is widened by `QUANTIZED_FAR` so rounding never culls a box the ray touches.
#[inline(always)]
pub(crate) fn intersect_node(node: &CwBvhNode, ray: &Ray, oct_inv4: u32) -> u32 {
    let dir_inv = node.compute_extent() * ray.inv_direction;
    let origin = (Vec3A::from(node.p) - ray.origin) * ray.inv_direction;
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let q = |v: &[u8; 8], i: usize| {
        Vec4::new(
            f32::from(v[4 * i]),
            f32::from(v[4 * i + 1]),
            f32::from(v[4 * i + 2]),
            f32::from(v[4 * i + 3]),
        )
    };
    // Near and far planes per axis, by the sign of the direction (octant order).
    let pick = |lo: &[u8; 8], hi: &[u8; 8], negative: bool, i: usize| {
        if negative {
            (q(hi, i), q(lo, i))
        } else {
            (q(lo, i), q(hi, i))
        }
    };
    let d = ray.direction;
    let (tmin_ray, tmax_ray) = (Vec4::splat(ray.tmin), Vec4::splat(ray.tmax));
    let mut hit_mask = 0u32;
    for i in 0..2 {
        let (x0, x1) = pick(&node.child_min_x, &node.child_max_x, d.x < 0.0, i);
        let (y0, y1) = pick(&node.child_min_y, &node.child_max_y, d.y < 0.0, i);
        let (z0, z1) = pick(&node.child_min_z, &node.child_max_z, d.z < 0.0, i);
        let near = (x0 * dir_inv.x + origin.x)
            .max(y0 * dir_inv.y + origin.y)
            .max(z0 * dir_inv.z + origin.z)
            .max(tmin_ray);
        let far = ((x1 * dir_inv.x + origin.x)
            .min(y1 * dir_inv.y + origin.y)
            .min(z1 * dir_inv.z + origin.z)
            * QUANTIZED_FAR)
            .min(tmax_ray);
        let mask = near.cmple(far).bitmask();
        for j in 0..4 {
            if mask & (1 << j) != 0 {
                let child = 4 * i + j;
                hit_mask |= extract_byte64(child_bits8, child) << extract_byte64(bit_index8, child);
            }
        }
    }
    hit_mask
}

/// Per-ray constants of the watertight test: the axis permutation and the shear.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayShear {
    pub(crate) kx: usize,
    pub(crate) ky: usize,
    pub(crate) kz: usize,
    pub(crate) sx: f32,
    pub(crate) sy: f32,
    pub(crate) sz: f32,
}

impl RayShear {
    #[inline(always)]
    pub(crate) fn new(d: Vec3A) -> Self {
        let [kx, ky, kz] = Self::axes(d);
        RayShear {
            kx,
            ky,
            kz,
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
        }
    }

    /// The permutation `[kx, ky, kz]` alone.
    #[inline(always)]
    pub(crate) fn axes(d: Vec3A) -> [usize; 3] {
        // kz = dominant axis of the direction; swap kx, ky to keep the winding when d[kz] < 0.
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        [kx, ky, kz]
    }
}

/// A triangle hit before it is resolved into a `Hit`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    pub(crate) t: f32,
    pub(crate) u: f32,
    pub(crate) v: f32,
    /// Upper bound on the exact distance of this hit, for culling nodes (see `cull_bound`).
    pub(crate) cull: f32,
}

/// Multiplier of a slab test's far distance that makes it conservative under rounding: Ize
/// (2013), "Robust BVH Ray Traversal" (JCGT 2(2)), `1 + 2 gamma(3)` with `gamma(n) = n eps / (1 -
/// n eps)`, eps = 2^-24; rounded up.
pub(crate) const ROBUST_FAR: f32 = 1.0 + 4.0 * f32::EPSILON;

/// `ROBUST_FAR` for the CWBVH's quantized node test, whose slab distances are sums of two
/// products (`q ext / d + (p - o) / d`) that can each be several times the result: 2^-14, about
/// 40 times the largest error seen (a ray through a fan's shared vertex, touching the corner of
/// one triangle's box), at the cost of entering boxes the ray passes within 6e-5 of its
/// distance.
const QUANTIZED_FAR: f32 = 1.0 + 1.0 / 16_384.0;

/// The distance past which nodes may be culled once a hit at `t` is known, where `magnitude`
/// is `|sz / det| (|U az| + |V bz| + |W cz|)`, the size of the terms that summed to `t`.
///
/// Culling at `t` itself is not enough for a deterministic closest hit: a second triangle hit at
/// exactly the same computed `t` (a ray through a shared edge or vertex) must still be found, so
/// the tie can go to the smaller input index whatever the traversal order. Its computed `t` can
/// differ from the exact distance by rounding, and the node test rounds too; the bound adds a
/// margin of `2^-18` of the magnitude of the terms (far above the few ulps each of the dozen
/// operations can lose) and `2^-20` relative for the node test.
#[inline(always)]
pub(crate) fn cull_bound(t: f32, magnitude: f32) -> f32 {
    (t + magnitude * (1.0 / 262_144.0)) * (1.0 + 1.0 / 1_048_576.0)
}

/// True when a hit at `t` on triangle `id` beats the best so far: the closer one, and on an
/// exact tie in `t` the smaller input index, so the result never depends on traversal order
/// (nor on the BVH the builder made).
#[inline(always)]
pub(crate) fn closer(t: f32, id: u32, best_t: f32, best_id: u32) -> bool {
    t < best_t || (t == best_t && id < best_id)
}

/// Watertight ray/triangle test. Returns the hit for `t` in `(tmin, tmax]`.
///
/// The division-free range test uses the ray's own interval only, never the best hit so far:
/// `T > tmax det` can round differently from `T / det > tmax` and so reject an exact tie; the
/// caller compares computed distances with `closer` instead.
#[inline(always)]
pub(crate) fn intersect(ray: &Ray, s: &RayShear, tri: &[Vec3A; 3]) -> Option<Candidate> {
    let a = tri[0] - ray.origin;
    let b = tri[1] - ray.origin;
    let c = tri[2] - ray.origin;
    // Shear and scale the vertices so the ray runs along +z from the origin.
    let ax = a[s.kx] - s.sx * a[s.kz];
    let ay = a[s.ky] - s.sy * a[s.kz];
    let bx = b[s.kx] - s.sx * b[s.kz];
    let by = b[s.ky] - s.sy * b[s.kz];
    let cx = c[s.kx] - s.sx * c[s.kz];
    let cy = c[s.ky] - s.sy * c[s.kz];
    // Scaled barycentrics: U = C x B, V = A x C, W = B x A (2D cross products).
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        // Exactly on an edge in f32: decide in f64, where these products are exact.
        let (ax, ay, bx, by, cx, cy) = (
            f64::from(ax),
            f64::from(ay),
            f64::from(bx),
            f64::from(by),
            f64::from(cx),
            f64::from(cy),
        );
        u = (cx * by - cy * bx) as f32;
        v = (ax * cy - ay * cx) as f32;
        w = (bx * ay - by * ax) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    // Scaled distance T = U Az + V Bz + W Cz; compare T/det against (tmin, tmax] without dividing.
    let t_scaled = s.sz * (u * a[s.kz] + v * b[s.kz] + w * c[s.kz]);
    let sign = det.signum();
    let (t_abs, det_abs) = (t_scaled * sign, det * sign);
    if t_abs <= ray.tmin * det_abs || t_abs > ray.tmax * det_abs {
        return None;
    }
    let inv = 1.0 / det;
    let t = t_scaled * inv;
    let magnitude =
        (s.sz * inv).abs() * ((u * a[s.kz]).abs() + (v * b[s.kz]).abs() + (w * c[s.kz]).abs());
    Some(Candidate {
        t,
        u: v * inv,
        v: w * inv,
        cull: cull_bound(t, magnitude),
    })
}

/// The watertight test of one triangle against `ray`: `(t, u, v)` for `t` in `(tmin, tmax]`.
#[inline]
pub fn intersect_triangle(ray: &Ray, tri: &[Vec3A; 3]) -> Option<(f32, f32, f32)> {
    intersect(ray, &RayShear::new(ray.direction), tri).map(|c| (c.t, c.u, c.v))
}

/// True when the triangle has zero area (collinear or repeated vertices), or an area so small
/// that its normal cannot be computed in f32 (the renderer's `normalize((v1 - v0) x (v2 - v0))`).
///
/// The first test takes the cross product in f64 from the f32 vertices: edge differences and
/// products are exact there, so it is exact. The second catches cross products that underflow.
fn is_degenerate(tri: &[Vec3A; 3]) -> bool {
    let p = |v: Vec3A| DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
    let (a, b, c) = (p(tri[0]), p(tri[1]), p(tri[2]));
    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    (b - a).cross(c - a) == DVec3::ZERO || n.length_squared() == 0.0 || !n.normalize().is_finite()
}

impl Bvh {
    /// Builds over `tris` (world space). Zero-area triangles are left out.
    pub fn build(tris: &[[Vec3A; 3]], quality: BuildQuality) -> Bvh {
        Self::build_owned(tris.to_vec(), quality)
    }

    /// `build`, taking the triangles: they become the leaf-order copy in place when every
    /// one is kept (no zero-area ones, no spatial splits), so a large mesh is held once.
    pub fn build_owned(mut tris: Vec<[Vec3A; 3]>, quality: BuildQuality) -> Bvh {
        let start = Instant::now();
        let kept: Vec<u32> = (0..tris.len() as u32)
            .into_par_iter()
            .filter(|&i| !is_degenerate(&tris[i as usize]))
            .collect();
        let (cwbvh, packet, order) = if kept.is_empty() {
            (CwBvh::default(), PacketBvh::default(), Vec::new())
        } else {
            crate::accel::build::build(&tris, &kept, quality.params())
        };
        let leaf_ids: Vec<u32> = order.iter().map(|&p| kept[p as usize]).collect();
        drop(order);
        drop(kept);
        let leaf_tris = if is_permutation(&leaf_ids, tris.len()) {
            gather_in_place(&mut tris, &leaf_ids);
            tris
        } else {
            leaf_ids.iter().map(|&i| tris[i as usize]).collect()
        };
        Bvh {
            cwbvh,
            packet,
            leaf_tris,
            leaf_ids,
            build_time: start.elapsed(),
        }
    }

    /// Number of triangles the BVH can hit (zero-area ones excluded).
    pub fn triangle_count(&self) -> usize {
        self.leaf_ids.len()
    }

    /// False when no ray from `origin` with a direction inside the pyramid spanned by the four
    /// `corners` (unnormalised directions, in order around the pyramid) can hit anything: the
    /// scene's bounding box lies wholly outside one side of it, or behind the plane through
    /// `origin` normal to `forward` (every direction of the pyramid has `d.forward > 0`).
    /// Conservative: true whenever unsure. Used to skip camera-ray tiles that see only background.
    pub fn may_hit_frustum(&self, origin: Vec3A, corners: [Vec3A; 4], forward: Vec3A) -> bool {
        !self.cwbvh.nodes.is_empty()
            && Self::box_may_hit_frustum(self.cwbvh.total_aabb, origin, corners, forward)
    }

    /// `may_hit_frustum` for any box `b`.
    pub fn box_may_hit_frustum(
        b: Aabb,
        origin: Vec3A,
        corners: [Vec3A; 4],
        forward: Vec3A,
    ) -> bool {
        let box_corners = [0, 1, 2, 3, 4, 5, 6, 7].map(|i| {
            Vec3A::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            ) - origin
        });
        let centre = corners.iter().fold(Vec3A::ZERO, |a, &c| a + c);
        let mut planes = [forward; 5];
        for i in 0..4 {
            let n = corners[i].cross(corners[(i + 1) % 4]);
            planes[i] = if n.dot(centre) < 0.0 { -n } else { n };
        }
        // Outside a plane by more than rounding: every box corner strictly on its far side,
        // with a margin of 1e-6 of the corner's distance so float error never culls a hit.
        !planes.iter().any(|n| {
            let len = n.length();
            box_corners
                .iter()
                .all(|p| n.dot(*p) < -1e-6 * len * p.length())
        })
    }

    /// The closest hit along `ray` in `(ray.tmin, ray.tmax]`, if any.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        if self.cwbvh.nodes.is_empty() {
            return None;
        }
        let shear = RayShear::new(ray.direction);
        // Nodes are culled at `cull_bound` of the best hit, not at its `t` (ties stay findable).
        let mut traverse_ray = *ray;
        let mut best: Option<Hit> = None;
        let mut state = self.cwbvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            self.cwbvh,
            node,
            state,
            intersect_node(node, &traverse_ray, state.oct_inv4),
            {
                let slot = self.cwbvh.primitive_indices[state.primitive_id as usize];
                if let Some(c) = intersect(ray, &shear, &self.leaf_tris[slot as usize]) {
                    let id = self.leaf_ids[slot as usize];
                    let (best_t, best_id) =
                        best.map_or((f32::INFINITY, u32::MAX), |b| (b.t, b.triangle));
                    if closer(c.t, id, best_t, best_id) {
                        traverse_ray.tmax = traverse_ray.tmax.min(c.cull);
                        best = Some(Hit {
                            t: c.t,
                            u: c.u,
                            v: c.v,
                            triangle: id,
                            slot,
                        });
                    }
                }
            }
        );
        best
    }

    /// The closest hit of each of `rays` into `hits` (same length), exactly as `closest_hit`
    /// finds it, traced in packets of 64: for coherent rays such as the camera rays of a tile.
    #[inline]
    pub fn closest_hits(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.closest_hits_with(Simd::detect(), rays, hits);
    }

    /// `closest_hits` with a chosen compiled copy (`Simd::Avx2` falls back to the portable one
    /// on CPUs without AVX2); for tests and benchmarks of both.
    pub fn closest_hits_with(&self, simd: Simd, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.packet
            .closest_hits(simd, &self.leaf_tris, &self.leaf_ids, rays, hits);
    }

    /// Benchmark baseline only: closest hit with obvhs's Moller-Trumbore test (not watertight,
    /// no barycentrics), over the same tree; `benches/render.rs` times it against `closest_hit`.
    #[doc(hidden)]
    pub fn closest_hit_moller_trumbore(&self, ray: &Ray) -> Option<f32> {
        if self.cwbvh.nodes.is_empty() {
            return None;
        }
        let mut hit = obvhs::ray::RayHit::none();
        self.cwbvh
            .ray_traverse(*ray, &mut hit, |r, slot| {
                let [v0, v1, v2] = self.leaf_tris[self.cwbvh.primitive_indices[slot] as usize];
                Triangle { v0, v1, v2 }.intersect(r)
            })
            .then_some(hit.t)
    }

    /// The world-space vertices of the triangle that `hit` hit.
    #[inline(always)]
    pub fn vertices(&self, hit: &Hit) -> &[Vec3A; 3] {
        &self.leaf_tris[hit.slot as usize]
    }

    /// True when anything lies along `ray` in `(ray.tmin, ray.tmax]` (early exit on the first hit).
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.cwbvh.nodes.is_empty() {
            return false;
        }
        let shear = RayShear::new(ray.direction);
        let mut state = self.cwbvh.new_traversal(ray.direction);
        let mut node;
        let mut hit = false;
        obvhs::traverse!(
            self.cwbvh,
            node,
            state,
            intersect_node(node, ray, state.oct_inv4),
            {
                let slot = self.cwbvh.primitive_indices[state.primitive_id as usize];
                if intersect(ray, &shear, &self.leaf_tris[slot as usize]).is_some() {
                    hit = true;
                    end_traversal(&mut state);
                }
            }
        );
        hit
    }
}

/// Ends an `obvhs::traverse!` from inside its primitive block: no primitives, node groups or
/// stack entries left, so the macro's loop exits at its next check. (A `break` there only
/// leaves the loop over the current leaf's primitives and traversal goes on.)
#[inline(always)]
pub(crate) fn end_traversal(state: &mut Traversal) {
    state.stack.clear();
    state.current_group = UVec2::ZERO;
    state.primitive_group = UVec2::ZERO;
}

/// True when `ids` holds each of `0..n` exactly once.
fn is_permutation(ids: &[u32], n: usize) -> bool {
    let mut seen = vec![false; n];
    ids.len() == n
        && ids
            .iter()
            .all(|&i| !std::mem::replace(&mut seen[i as usize], true))
}

/// `v[i] = old v[ids[i]]` for a permutation `ids`, following its cycles (no second array).
fn gather_in_place<T: Copy>(v: &mut [T], ids: &[u32]) {
    let mut done = vec![false; v.len()];
    for start in 0..v.len() {
        if done[start] {
            continue;
        }
        let first = v[start];
        let mut j = start;
        loop {
            done[j] = true;
            let k = ids[j] as usize;
            if k == start {
                v[j] = first;
                break;
            }
            v[j] = v[k];
            j = k;
        }
    }
}

/// obvhs's `build_cwbvh_from_tris` without its debug-build validation (which dominates test time
/// on real meshes); tests call `CwBvh::validate` themselves on small inputs. Also returns the
/// binary BVH it converted (for `PacketBvh`).
pub(crate) fn build_trees(prims: &[Triangle], params: BvhBuildParams) -> (CwBvh, Bvh2) {
    use obvhs::splits::split_aabbs_preset;
    let mut bvh2 = if params.pre_split {
        let mut aabbs: Vec<_> = prims.iter().map(|t| t.aabb()).collect();
        let areas = aabbs.iter().map(|a| a.half_area());
        let largest = areas.clone().fold(0.0f32, f32::max);
        let avg = areas.sum::<f32>() / aabbs.len() as f32;
        let mut indices: Vec<u32> = (0..prims.len() as u32).collect();
        split_aabbs_preset(&mut aabbs, &mut indices, prims, avg, largest);
        PlocBuilder::with_capacity(aabbs.len()).build(
            params.ploc_search_distance,
            &aabbs,
            indices,
            params.sort_precision,
            params.search_depth_threshold,
        )
    } else {
        PlocBuilder::with_capacity(prims.len()).build(
            params.ploc_search_distance,
            prims,
            (0..prims.len() as u32).collect(),
            params.sort_precision,
            params.search_depth_threshold,
        )
    };
    bvh2.uses_spatial_splits = params.pre_split;
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    let cwbvh = bvh2_to_cwbvh(&bvh2, params.max_prims_per_leaf.clamp(1, 3), true, false);
    (cwbvh, bvh2)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Deterministic xorshift for seeded rays.
    pub(crate) struct Rng(pub(crate) u64);
    impl Rng {
        pub(crate) fn f32(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    pub(crate) fn brute_force(tris: &[[Vec3A; 3]], ray: &Ray) -> Option<(f32, u32)> {
        let shear = RayShear::new(ray.direction);
        let mut best: Option<(f32, u32)> = None;
        for (i, tri) in tris.iter().enumerate() {
            if is_degenerate(tri) {
                continue;
            }
            if let Some(c) = intersect(ray, &shear, tri) {
                let (bt, bi) = best.unwrap_or((f32::INFINITY, u32::MAX));
                if closer(c.t, i as u32, bt, bi) {
                    best = Some((c.t, i as u32));
                }
            }
        }
        best
    }

    pub(crate) fn sphere_tris(n: usize) -> Vec<[Vec3A; 3]> {
        // UV sphere of radius 1: n rings x 2n segments.
        let p = |i: usize, j: usize| {
            let th = std::f32::consts::PI * i as f32 / n as f32;
            let ph = std::f32::consts::PI * j as f32 / n as f32;
            Vec3A::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
        };
        let mut tris = Vec::new();
        for i in 0..n {
            for j in 0..2 * n {
                tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
            }
        }
        tris
    }

    #[test]
    fn closest_hit_equals_brute_force() {
        let tris = sphere_tris(24);
        for quality in [
            BuildQuality::Fastest,
            BuildQuality::Fast,
            BuildQuality::Slow,
        ] {
            let bvh = Bvh::build(&tris, quality);
            let mut rng = Rng(0x9e3779b97f4a7c15);
            for _ in 0..2000 {
                let o = Vec3A::new(
                    rng.f32() * 6.0 - 3.0,
                    rng.f32() * 6.0 - 3.0,
                    rng.f32() * 6.0 - 3.0,
                );
                let target = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5);
                let ray = new_ray(o, (target - o).normalize(), 0.0, f32::INFINITY);
                let got = bvh.closest_hit(&ray).map(|h| (h.t, h.triangle));
                assert_eq!(got, brute_force(&tris, &ray), "{quality:?} {ray:?}");
            }
        }
    }

    #[test]
    fn frustum_culling_never_drops_a_hit() {
        let bvh = Bvh::build(&sphere_tris(12), BuildQuality::Fast);
        let mut rng = Rng(31);
        let (mut culled, mut hits) = (0, 0);
        for _ in 0..3000 {
            let o = Vec3A::new(
                rng.f32() * 8.0 - 4.0,
                rng.f32() * 8.0 - 4.0,
                rng.f32() * 8.0 - 4.0,
            );
            let d = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5).normalize();
            let (u, v) = d.any_orthonormal_pair();
            let w = rng.f32() * 0.3;
            let corners = [
                d - w * u - w * v,
                d + w * u - w * v,
                d + w * u + w * v,
                d - w * u + w * v,
            ];
            let visible = bvh.may_hit_frustum(o, corners, d);
            if bvh
                .closest_hit(&new_ray(o, d, 0.0, f32::INFINITY))
                .is_some()
            {
                hits += 1;
                assert!(visible, "culled a hit: {o:?} {d:?} {w}");
            }
            culled += usize::from(!visible);
        }
        assert!(hits > 100 && culled > 500, "hits {hits}, culled {culled}");
    }

    #[test]
    fn centre_ray_hits_with_barycentrics() {
        let tri = [Vec3A::ZERO, Vec3A::X, Vec3A::Y];
        let bvh = Bvh::build(&[tri], BuildQuality::Fast);
        let ray = new_ray(Vec3A::new(0.25, 0.5, 2.0), -Vec3A::Z, 0.0, f32::INFINITY);
        let h = bvh.closest_hit(&ray).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!(
            (h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6,
            "{h:?}"
        );
        assert!(bvh.occluded(&ray));
        let short = Ray::new(ray.origin, ray.direction, 0.0, 1.0);
        assert!(!bvh.occluded(&short));
    }

    #[test]
    fn offset_origins_leave_the_surface_at_every_scale() {
        // A tilted triangle at several distances from the origin; a ray from the offset
        // origin along the normal must not hit the triangle it starts on.
        let mut rng = Rng(77);
        for scale in [1e-4f32, 1.0, 1e3, 1e5, 1e6] {
            for _ in 0..200 {
                let base = Vec3A::new(rng.f32(), rng.f32(), rng.f32()) * scale;
                let tri = [
                    base,
                    base + Vec3A::new(1.0, 0.1, 0.2) * scale,
                    base + Vec3A::new(0.2, 1.0, 0.7) * scale,
                ];
                let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
                let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
                let p = (1.0 - u - v) * tri[0] + u * tri[1] + v * tri[2];
                for dir in [n, (n + Vec3A::new(0.3, -0.2, 0.1)).normalize()] {
                    let o = offset_origin(p, n);
                    let ray = new_ray(o, dir, 0.0, f32::INFINITY);
                    assert!(
                        intersect(&ray, &RayShear::new(dir), &tri).is_none(),
                        "self-hit at scale {scale}"
                    );
                }
                // And the offset is small: within 1e-3 of the scale of the coordinates.
                assert!((offset_origin(p, n) - p).length() <= 1e-3 * scale.max(1.0 / 32.0));
            }
        }
    }

    #[test]
    fn degenerate_triangles_are_never_hit() {
        let tris = [
            [Vec3A::ZERO, Vec3A::ZERO, Vec3A::ZERO],
            [Vec3A::ZERO, Vec3A::X, Vec3A::X * 2.0],
            [Vec3A::ZERO, Vec3A::X, Vec3A::X],
        ];
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        assert_eq!(bvh.triangle_count(), 0);
        let ray = new_ray(Vec3A::new(0.5, 0.0, 1.0), -Vec3A::Z, 0.0, f32::INFINITY);
        assert!(bvh.closest_hit(&ray).is_none());
    }

    #[test]
    fn rays_through_shared_edges_and_vertices_do_not_escape() {
        // A closed octahedron; rays from outside aimed exactly at its vertices and edge midpoints.
        let v = [
            Vec3A::X,
            -Vec3A::X,
            Vec3A::Y,
            -Vec3A::Y,
            Vec3A::Z,
            -Vec3A::Z,
        ];
        let faces = [
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        let tris: Vec<_> = faces.iter().map(|f| [v[f[0]], v[f[1]], v[f[2]]]).collect();
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut targets: Vec<Vec3A> = v.to_vec();
        for f in &faces {
            for k in 0..3 {
                targets.push((v[f[k]] + v[f[(k + 1) % 3]]) * 0.5);
            }
        }
        for t in targets {
            // Origins along the outward radial line (slightly perturbed), so the ray enters the solid
            // exactly through the vertex or edge, rather than grazing it.
            for o in [
                t * 4.0,
                t * 4.0 + Vec3A::new(0.01, 0.02, -0.03),
                t * 3.0 - Vec3A::new(0.02, -0.01, 0.01),
            ] {
                let ray = new_ray(o, (t - o).normalize(), 0.0, f32::INFINITY);
                assert!(
                    bvh.closest_hit(&ray).is_some(),
                    "escaped at {t:?} from {o:?}"
                );
            }
        }
    }

    #[test]
    fn build_presets_give_identical_hits_through_shared_edges_and_vertices() {
        // A 12 x 12 grid of unit squares (two triangles each) in z = 0, and rays from random
        // points above and below aimed exactly at its vertices and edge midpoints, where two to
        // six triangles are hit at the same distance: the tie-break makes the answer the same
        // whatever tree the preset builds, in both the single-ray and the packet traversal.
        let n = 12;
        let p = |i: usize, j: usize| Vec3A::new(i as f32 - 6.0, j as f32 - 6.0, 0.0);
        let mut tris = Vec::new();
        for i in 0..n {
            for j in 0..n {
                tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
            }
        }
        let mut rng = Rng(3);
        let mut rays = Vec::new();
        for i in 1..n {
            for j in 1..n {
                for target in [
                    p(i, j),
                    (p(i, j) + p(i + 1, j)) * 0.5,
                    (p(i, j) + p(i + 1, j + 1)) * 0.5,
                ] {
                    let side = if rng.f32() < 0.5 { 1.0 } else { -1.0 };
                    let o = Vec3A::new(
                        rng.f32() * 8.0 - 4.0,
                        rng.f32() * 8.0 - 4.0,
                        side * (1.0 + rng.f32() * 5.0),
                    );
                    rays.push(new_ray(o, (target - o).normalize(), 0.0, f32::INFINITY));
                }
            }
        }
        let key =
            |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.triangle));
        let mut reference: Option<Vec<_>> = None;
        for quality in [
            BuildQuality::Fastest,
            BuildQuality::VeryFast,
            BuildQuality::Fast,
            BuildQuality::Medium,
            BuildQuality::Slow,
            BuildQuality::VerySlow,
        ] {
            let bvh = Bvh::build(&tris, quality);
            let single: Vec<_> = rays.iter().map(|r| key(bvh.closest_hit(r))).collect();
            assert!(
                single.iter().all(Option::is_some),
                "{quality:?}: a ray escaped"
            );
            let mut hits = vec![None; rays.len()];
            for simd in [Simd::Portable, Simd::Avx2] {
                bvh.closest_hits_with(simd, &rays, &mut hits);
                let packet: Vec<_> = hits.iter().map(|&h| key(h)).collect();
                assert_eq!(packet, single, "{quality:?} {simd:?}");
            }
            match &reference {
                None => reference = Some(single),
                Some(r) => assert_eq!(&single, r, "{quality:?}"),
            }
        }
    }
}
