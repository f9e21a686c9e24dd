//! `Bvh`: the triangles of one build and the two trees over them, with the single-ray
//! traversal of the CWBVH (obvhs's compressed wide BVH, 8 children per node).
//!
//! Data flow: `geometry.rs` hands render-space triangles to `Bvh::build`; `build.rs` makes
//! the CWBVH and the binary packet tree (`packet.rs`) from one PLOC build; the renderer then
//! asks `closest_hit` and `occluded` (single rays: shadow and mirror rays, camera rays when
//! packets are off) and `closest_hits` (the camera rays of a tile, in packets). `instanced.rs`
//! walks its tree over instances, a CWBVH too, with `intersect_node` and `end_traversal`.
//! Triangle tests and the tie-break come from `triangle.rs`.
//!
//! The triangles are stored once, in the packet tree's leaf order, so each packet leaf reads
//! consecutive triangles; the CWBVH's `primitive_indices` name positions in that order (its
//! leaves hold 1 to 3 triangles of one packet leaf, but the triangles of one CWBVH node's
//! leaves are not consecutive there). The layout favours the packets because they trace every
//! camera tile: on the 4M-triangle knot they are about 5% faster than over the CWBVH's order
//! with a slot list per leaf, while single rays pay one more load per triangle.
//! `Hit::triangle` is always the index into the caller's input (the reorder stays hidden
//! here). Triangles of exactly zero area are left out: they are never hit.
//!
//! Every `BuildQuality` preset, and the packet traversal of `closest_hits`, give the same hit
//! bit for bit: both traversals cull at `cull_bound` past the best hit and break ties with
//! `closer` (`triangle.rs`), and the CWBVH's quantized slab test is widened by
//! `QUANTIZED_FAR` so that rounding never hides a tie.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use glam::{UVec2, Vec3A, Vec4};
use rayon::prelude::*;

use obvhs::{
    aabb::Aabb,
    cwbvh::{node::extract_byte64, node::CwBvhNode, CwBvh, Traversal},
    faststack::FastStack,
    ray::Ray,
    triangle::Triangle,
    BvhBuildParams,
};

use crate::accel::build;
use crate::accel::packet::PacketBvh;
use crate::accel::triangle::{closer, intersect, is_degenerate, Hit, RayShear};
use crate::num::lanes::Lanes;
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

/// The BVH and its triangles in leaf order.
///
/// Every ray kind traces the binary packet tree: camera, shadow and mirror rays in packets,
/// and a single ray as a packet of one. The CWBVH, obvhs's 8-wide tree, is built only for the
/// paths that trace many rays one at a time (`layout="cwbvh"`, the one-hit path's shadow and
/// mirror rays, shadow rays through instances, `precision="f64"`): `single_rays` builds it (or
/// `Bvh::build` with it), and `closest_hit` and `occluded` use it once it exists. Both trees
/// give the same answers, bit for bit.
pub struct Bvh {
    /// Built on demand (`single_rays`); set once, never waited for, so a trace never blocks.
    cwbvh: OnceLock<CwBvh>,
    /// The binary tree, for packets of rays (`closest_hits`, `occluded_many`).
    packet: PacketBvh,
    /// The preset it was built with (the CWBVH's, when built later).
    quality: BuildQuality,
    /// Bounds of every triangle, if any.
    bounds: Option<Aabb>,
    /// Triangle vertices, in the packet tree's leaf order; CWBVH slot `s` holds
    /// `leaf_tris[cwbvh.primitive_indices[s]]`.
    leaf_tris: Vec<[Vec3A; 3]>,
    /// Input index of each entry of `leaf_tris`.
    leaf_ids: Vec<u32>,
    /// Seconds spent building.
    pub build_time: Duration,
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

/// `ROBUST_FAR` for the CWBVH's quantized node test, whose slab distances are sums of two
/// products (`q ext / d + (p - o) / d`) that can each be several times the result: 2^-14, about
/// 40 times the largest error seen (a ray through a fan's shared vertex, touching the corner of
/// one triangle's box), at the cost of entering boxes the ray passes within 6e-5 of its
/// distance.
const QUANTIZED_FAR: f32 = 1.0 + 1.0 / 16_384.0;

impl Bvh {
    /// Builds both trees over `tris` (world space). Zero-area triangles are left out.
    pub fn build(tris: &[[Vec3A; 3]], quality: BuildQuality) -> Bvh {
        Self::build_owned(tris.to_vec(), quality, true, |i| tris[i as usize])
    }

    /// `build`, taking the triangles: once the trees are built, their buffer is overwritten
    /// with the leaf-order copy, made from `again`, which must give `tris[i]` bit for bit
    /// (recomputed from the mesh it came from), so a large mesh is never held twice. Filled in
    /// parallel from a source, the copy's loads are independent; permuting `tris` in place
    /// would follow the permutation's cycles, one cache miss after another. The CWBVH only if
    /// `single_rays` (else on demand).
    pub fn build_owned(
        tris: Vec<[Vec3A; 3]>,
        quality: BuildQuality,
        single_rays: bool,
        again: impl Fn(u32) -> [Vec3A; 3] + Sync,
    ) -> Bvh {
        let start = Instant::now();
        let kept: Vec<u32> = (0..tris.len() as u32)
            .into_par_iter()
            .filter(|&i| !is_degenerate(&tris[i as usize]))
            .collect();
        let (cwbvh, packet, order) = if kept.is_empty() {
            (Some(CwBvh::default()), PacketBvh::default(), Vec::new())
        } else {
            build::build(&tris, &kept, quality.params(), single_rays)
        };
        let leaf_ids: Vec<u32> = order.par_iter().map(|&p| kept[p as usize]).collect();
        drop(order);
        drop(kept);
        // The leaf-order copy goes into the build's own buffer, whose pages are resident.
        let mut leaf_tris = tris;
        leaf_tris.resize(leaf_ids.len(), [Vec3A::ZERO; 3]);
        leaf_tris.shrink_to_fit();
        leaf_tris
            .par_iter_mut()
            .zip(&leaf_ids)
            .for_each(|(t, &i)| *t = again(i));
        let bounds = packet.bounds();
        let once = OnceLock::new();
        if let Some(c) = cwbvh {
            let _ = once.set(c);
        }
        Bvh {
            cwbvh: once,
            packet,
            quality,
            bounds,
            leaf_tris,
            leaf_ids,
            build_time: start.elapsed(),
        }
    }

    /// The CWBVH for tracing many rays one at a time, built now from the leaf-order triangles
    /// if it was not (one more build with the same preset; its leaves name the same slots).
    /// Never blocks: two threads asking at once may both build it, and one copy is kept.
    pub fn single_rays(&self) -> &CwBvh {
        if let Some(c) = self.cwbvh.get() {
            return c;
        }
        let all: Vec<u32> = (0..self.leaf_tris.len() as u32).collect();
        let (cwbvh, _, order) = build::build(&self.leaf_tris, &all, self.quality.params(), true);
        let mut cwbvh = cwbvh.expect("built with the CWBVH");
        // Its leaves name slots of its own leaf order, whose entries are our slots.
        for p in &mut cwbvh.primitive_indices {
            *p = order[*p as usize];
        }
        let _ = self.cwbvh.set(cwbvh);
        self.cwbvh.get().expect("just set")
    }

    /// Whether the CWBVH is built (`single_rays`).
    pub fn has_single_rays(&self) -> bool {
        self.cwbvh.get().is_some()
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
        self.bounds
            .is_some_and(|b| Self::box_may_hit_frustum(b, origin, corners, forward))
    }

    /// The bounds of everything in the tree, if anything is.
    pub fn bounds(&self) -> Option<Aabb> {
        self.bounds
    }

    /// `may_hit_frustum` for any box `b`.
    pub fn box_may_hit_frustum(
        b: Aabb,
        origin: Vec3A,
        corners: [Vec3A; 4],
        forward: Vec3A,
    ) -> bool {
        let mut box_corners = corners_of(b);
        let mut lengths = [0.0f32; 8];
        for (p, l) in box_corners.iter_mut().zip(&mut lengths) {
            *p -= origin;
            *l = p.length();
        }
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
                .zip(&lengths)
                .all(|(p, &l)| n.dot(*p) < -1e-6 * len * l)
        })
    }

    /// `box_may_hit_frustum` for parallel rays: false when no ray with `direction` starting in
    /// the quadrilateral of `origins` (in order around it) can hit anything in box `b`: the box
    /// lies wholly outside one side of the prism they sweep, or behind the quadrilateral's
    /// plane (normal to `direction`). Conservative, with the same margin.
    pub fn box_may_hit_prism(b: Aabb, origins: [Vec3A; 4], direction: Vec3A) -> bool {
        let box_corners = corners_of(b);
        let centre = origins.iter().fold(Vec3A::ZERO, |a, &c| a + c) * 0.25;
        let mut planes = [(direction, origins[0]); 5];
        for i in 0..4 {
            let (a, b) = (origins[i], origins[(i + 1) % 4]);
            let n = (b - a).cross(direction);
            planes[i] = (if n.dot(centre - a) < 0.0 { -n } else { n }, a);
        }
        // As the pyramid's test, with the margin also covering the rounding of the origins.
        !planes.iter().any(|&(n, at)| {
            let len = n.length();
            box_corners.iter().all(|p| {
                let d = *p - at;
                n.dot(d) < -1e-6 * len * (d.length() + at.length())
            })
        })
    }

    /// The closest hit along `ray` in `(ray.tmin, ray.tmax]`, if any.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let Some(cwbvh) = self.cwbvh.get() else {
            // A packet of one ray: the same hit.
            let mut hit = [None];
            self.closest_hits(std::slice::from_ref(ray), &mut hit);
            return hit[0];
        };
        if cwbvh.nodes.is_empty() {
            return None;
        }
        let shear = RayShear::new(ray.direction);
        // Nodes are culled at `cull_bound` of the best hit, not at its `t` (ties stay findable).
        let mut traverse_ray = *ray;
        let mut best: Option<Hit> = None;
        let mut state = cwbvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            cwbvh,
            node,
            state,
            intersect_node(node, &traverse_ray, state.oct_inv4),
            {
                let slot = cwbvh.primitive_indices[state.primitive_id as usize];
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

    /// `closest_hits` in the compiled copy `V` the caller already runs in (`instanced.rs`
    /// traces an instance's rays with it from inside its packet over instances).
    #[inline(always)]
    pub(crate) fn closest_hits_in<V: Lanes>(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.packet
            .closest_hits_in::<V>(&self.leaf_tris, &self.leaf_ids, rays, hits);
    }

    /// Benchmark baseline only: closest hit with obvhs's Moller-Trumbore test (not watertight,
    /// no barycentrics), over the same tree; `benches/render.rs` times it against `closest_hit`.
    #[doc(hidden)]
    pub fn closest_hit_moller_trumbore(&self, ray: &Ray) -> Option<f32> {
        let cwbvh = self.single_rays();
        if cwbvh.nodes.is_empty() {
            return None;
        }
        let mut hit = obvhs::ray::RayHit::none();
        cwbvh
            .ray_traverse(*ray, &mut hit, |r, slot| {
                let [v0, v1, v2] = self.leaf_tris[cwbvh.primitive_indices[slot] as usize];
                Triangle { v0, v1, v2 }.intersect(r)
            })
            .then_some(hit.t)
    }

    /// The world-space vertices of the triangle that `hit` hit.
    #[inline(always)]
    pub fn vertices(&self, hit: &Hit) -> &[Vec3A; 3] {
        &self.leaf_tris[hit.slot as usize]
    }

    /// `occluded` for each of `rays` into `out`, traced in packets of 64 over the binary BVH
    /// (the same answers: `PacketBvh::occluded`); `toward` is the point all of them end at, if
    /// they do (shadow rays toward a point light).
    pub fn occluded_many(&self, rays: &[Ray], toward: Option<Vec3A>, out: &mut [bool]) {
        self.occluded_many_with(Simd::detect(), rays, toward, out);
    }

    /// `occluded_many` with a chosen compiled copy, for tests and benchmarks of both.
    pub fn occluded_many_with(
        &self,
        simd: Simd,
        rays: &[Ray],
        toward: Option<Vec3A>,
        out: &mut [bool],
    ) {
        self.packet
            .occluded(simd, &self.leaf_tris, &self.leaf_ids, (rays, toward), out);
    }

    /// True when anything lies along `ray` in `(ray.tmin, ray.tmax]` (early exit on the first hit).
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let Some(cwbvh) = self.cwbvh.get() else {
            // A packet of one ray: the same answer.
            let mut blocked = [false];
            self.occluded_many(std::slice::from_ref(ray), None, &mut blocked);
            return blocked[0];
        };
        if cwbvh.nodes.is_empty() {
            return false;
        }
        let shear = RayShear::new(ray.direction);
        let mut state = cwbvh.new_traversal(ray.direction);
        let mut node;
        let mut hit = false;
        obvhs::traverse!(
            cwbvh,
            node,
            state,
            intersect_node(node, ray, state.oct_inv4),
            {
                let slot = cwbvh.primitive_indices[state.primitive_id as usize];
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

/// The eight corners of `b` (bit 0 of the index picks x's max, bit 1 y's, bit 2 z's). A plain
/// loop: `array::map` here is left a call, and the tiles' frustum tests run once per tile.
#[inline(always)]
fn corners_of(b: Aabb) -> [Vec3A; 8] {
    let mut corners = [Vec3A::ZERO; 8];
    for (i, c) in corners.iter_mut().enumerate() {
        *c = Vec3A::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
    }
    corners
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::triangle::new_ray;
    use crate::accel::triangle::tests::{brute_force, sphere_tris, Rng};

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

#[cfg(test)]
mod packet_tests {
    //! The packet traversal (`closest_hits`, `packet.rs`) against `closest_hit`, bit for bit.

    use super::*;
    use crate::accel::triangle::tests::{brute_force, sphere_tris, Rng};
    use crate::accel::triangle::{new_ray, offset_origin};

    /// Every compiled copy this CPU runs.
    fn copies() -> Vec<Simd> {
        [Simd::Portable, Simd::Avx2]
            .into_iter()
            .filter(|s| s.available())
            .collect()
    }

    /// A hit bit for bit.
    fn bits(h: &Option<Hit>) -> Option<[u32; 5]> {
        h.map(|h| {
            [
                h.t.to_bits(),
                h.u.to_bits(),
                h.v.to_bits(),
                h.triangle,
                h.slot,
            ]
        })
    }

    /// Asserts that packets give exactly `closest_hit`'s answer for every ray, in every copy;
    /// returns how many rays hit.
    fn assert_packets_match(bvh: &Bvh, rays: &[Ray]) -> usize {
        let single: Vec<_> = rays.iter().map(|r| bits(&bvh.closest_hit(r))).collect();
        for simd in copies() {
            let mut hits = vec![None; rays.len()];
            bvh.closest_hits_with(simd, rays, &mut hits);
            for (i, (h, s)) in hits.iter().zip(&single).enumerate() {
                assert_eq!(bits(h), *s, "{simd:?} ray {i}: {:?}", rays[i]);
            }
        }
        single.iter().filter(|s| s.is_some()).count()
    }

    fn point(rng: &mut Rng, half: f32) -> Vec3A {
        Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * (2.0 * half)
    }

    /// The rays of a `side` x `side` pinhole tile from `eye` toward `at`, `spread` wide.
    fn tile(eye: Vec3A, at: Vec3A, side: usize, spread: f32) -> Vec<Ray> {
        let f = (at - eye).normalize();
        let (u, v) = f.any_orthonormal_pair();
        (0..side * side)
            .map(|i| {
                let (x, y) = (
                    (i % side) as f32 / side as f32,
                    (i / side) as f32 / side as f32,
                );
                let d = f + spread * ((x - 0.5) * u + (y - 0.5) * v);
                new_ray(eye, d.normalize(), 0.0, f32::INFINITY)
            })
            .collect()
    }

    #[test]
    fn the_cwbvh_built_on_demand_finds_what_the_packet_tree_finds() {
        // Without its CWBVH a BVH answers single rays as packets of one; `single_rays` then
        // builds the CWBVH from the leaf-order triangles (in parts, above `SPLIT_ABOVE`), and
        // both answer as the BVH built with its CWBVH from the start, bit for bit.
        for (n, quality) in [(40, BuildQuality::Fast), (260, BuildQuality::Fastest)] {
            let tris = sphere_tris(n);
            let eager = Bvh::build(&tris, quality);
            let lazy = Bvh::build_owned(tris.clone(), quality, false, |i| tris[i as usize]);
            assert!(eager.has_single_rays() && !lazy.has_single_rays());
            assert_eq!(lazy.bounds().map(|b| b.min), eager.bounds().map(|b| b.min));
            let mut rng = Rng(23);
            let rays: Vec<Ray> = (0..4000)
                .map(|k| {
                    let o = point(&mut rng, 3.0);
                    let d = (point(&mut rng, 0.9) - o).normalize();
                    let tmax = if k % 3 == 0 { 2.0 } else { f32::INFINITY };
                    new_ray(o, d, 0.0, tmax)
                })
                .collect();
            let answers = |b: &Bvh| -> Vec<(Option<[u32; 5]>, bool)> {
                rays.iter()
                    .map(|r| (bits(&b.closest_hit(r)), b.occluded(r)))
                    .collect()
            };
            let want = answers(&eager);
            assert!(want.iter().filter(|a| a.0.is_some()).count() > 1000);
            assert!(want.iter().any(|a| !a.1) && want.iter().any(|a| a.1));
            assert_eq!(answers(&lazy), want, "as packets of one, {n}");
            let built = lazy.single_rays();
            assert!(lazy.has_single_rays());
            assert_eq!(
                built.primitive_indices.len(),
                eager.single_rays().primitive_indices.len()
            );
            assert_eq!(
                answers(&lazy),
                want,
                "through the CWBVH built on demand, {n}"
            );
        }
    }

    #[test]
    fn coherent_tiles_match_single_rays() {
        let tris = sphere_tris(40);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(5);
        let mut hit = 0;
        for k in 0..150 {
            let eye = point(&mut rng, 4.0);
            let eye = if eye.length() < 1.5 { eye * 3.0 } else { eye };
            let at = point(&mut rng, 0.8);
            hit += assert_packets_match(&bvh, &tile(eye, at, 8, 0.02 + 0.3 * (k % 5) as f32));
        }
        assert!(hit > 3000, "{hit} hits");
    }

    #[test]
    fn tiles_over_a_dense_mesh_match_single_rays() {
        // 4 x 160 x 320 triangles, about 10 per ray's footprint: the packets diverge below the
        // top levels, and most leaves are entered by one or two rays.
        let tris = sphere_tris(160);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(17);
        for k in 0..12 {
            let eye = point(&mut rng, 1.0).normalize() * 3.0;
            let rays = tile(eye, point(&mut rng, 0.2), 8, 0.2 + 0.01 * k as f32);
            assert_eq!(assert_packets_match(&bvh, &rays), 64, "tile {k}");
            let mut hits = vec![None; rays.len()];
            bvh.closest_hits(&rays, &mut hits);
            let mut hit: Vec<u32> = hits.iter().flatten().map(|h| h.triangle).collect();
            hit.sort_unstable();
            hit.dedup();
            assert!(hit.len() > 40, "tile {k}: {} distinct triangles", hit.len());
        }
    }

    #[test]
    fn incoherent_rays_match_single_rays() {
        let tris = sphere_tris(24);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(11);
        // 64 random origins and directions per packet (mixed axis permutations), plus sizes
        // that leave partial packets and partial chunks.
        for n in [64, 1, 7, 8, 9, 63, 65, 130, 200] {
            let rays: Vec<Ray> = (0..n)
                .map(|_| {
                    let o = point(&mut rng, 3.0);
                    let d = (point(&mut rng, 0.6) - o).normalize();
                    new_ray(o, d, 0.0, f32::INFINITY)
                })
                .collect();
            assert_packets_match(&bvh, &rays);
            // And the packet's answer is the brute-force closest hit.
            let mut hits = vec![None; n];
            bvh.closest_hits(&rays, &mut hits);
            for (r, h) in rays.iter().zip(&hits) {
                assert_eq!(h.map(|h| (h.t, h.triangle)), brute_force(&tris, r));
            }
        }
    }

    #[test]
    fn rays_from_inside_grazing_and_ranged_match_single_rays() {
        let tris = sphere_tris(32);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(23);
        // From inside the sphere: every ray hits.
        let inside = tile(Vec3A::new(0.1, -0.2, 0.3), Vec3A::X, 8, 1.5);
        assert_eq!(assert_packets_match(&bvh, &inside), 64);
        // Grazing: tangent to the sphere, offsets around the silhouette.
        let mut grazing = Vec::new();
        for i in 0..256 {
            let r = 1.0 + (i as f32 - 128.0) * 1e-4;
            let a = rng.f32() * std::f32::consts::TAU;
            let o = Vec3A::new(r * a.cos(), r * a.sin(), -3.0);
            grazing.push(new_ray(o, Vec3A::Z, 0.0, f32::INFINITY));
        }
        assert!(assert_packets_match(&bvh, &grazing) > 50);
        // tmin and tmax honoured: random intervals through the sphere.
        let mut ranged = Vec::new();
        for _ in 0..256 {
            let tmin = rng.f32() * 3.0;
            let tmax = tmin + rng.f32() * 3.0;
            ranged.push(new_ray(
                Vec3A::new(0.0, 0.0, -3.0),
                (point(&mut rng, 0.4) + 3.0 * Vec3A::Z).normalize(),
                tmin,
                tmax,
            ));
        }
        let hit = assert_packets_match(&bvh, &ranged);
        assert!(hit > 20 && hit < 236, "{hit}");
        for r in &ranged {
            if let Some(h) = bvh.closest_hit(r) {
                assert!(h.t > r.tmin && h.t <= r.tmax * (1.0 + 1e-6), "{h:?} {r:?}");
            }
        }
    }

    #[test]
    fn rays_through_a_fans_shared_vertex_always_hit() {
        // A fan of 12 triangles around (0.3, -0.2, 0.1), tilted, and rays aimed at the centre.
        let c = Vec3A::new(0.3, -0.2, 0.1);
        let ring = |k: usize| {
            let a = k as f32 * std::f32::consts::TAU / 12.0;
            c + Vec3A::new(a.cos(), a.sin(), 0.3 * a.cos())
        };
        let tris: Vec<_> = (0..12).map(|k| [c, ring(k), ring(k + 1)]).collect();
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(41);
        let rays: Vec<Ray> = (0..200)
            .map(|i| {
                let side = if i % 2 == 0 { 2.0 } else { -2.0 };
                let o = c + Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, side);
                new_ray(o, (c - o).normalize(), 0.0, f32::INFINITY)
            })
            .collect();
        assert_eq!(assert_packets_match(&bvh, &rays), rays.len());
    }

    #[test]
    fn parallel_rays_match_single_rays() {
        // Tiles of parallel rays (a directional light's, an orthographic camera's), which
        // share no origin and so have no pyramid: across the sphere from outside, along
        // directions with each sign of their major axis, and from inside it; some ranged.
        let tris = sphere_tris(24);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(23);
        let mut rays = Vec::new();
        for cluster in 0..80 {
            let d = [
                Vec3A::new(0.3, 1.0, -0.2),
                Vec3A::new(-0.7, -0.2, 0.68),
                Vec3A::new(0.1, -0.3, -1.0),
                Vec3A::new(1.0, 0.0, 0.0),
            ][cluster % 4]
                .normalize();
            let (u, v) = d.any_orthonormal_pair();
            let inside = cluster % 5 == 0;
            let centre = if inside {
                point(&mut rng, 0.4)
            } else {
                point(&mut rng, 1.5) - 3.0 * d
            };
            let width = if inside { 0.3 } else { 0.5 };
            for j in 0..64 {
                let (x, y) = ((j % 8) as f32 / 8.0 - 0.5, (j / 8) as f32 / 8.0 - 0.5);
                let (tmin, tmax) = match j % 11 {
                    0 => (0.5, f32::INFINITY),
                    1 => (0.0, 2.9),
                    _ => (0.0, f32::INFINITY),
                };
                rays.push(new_ray(centre + width * (x * u + y * v), d, tmin, tmax));
            }
        }
        // Tiles starting on the surface itself, as shadow rays do before their origin is
        // offset: hits at distances near 0, in boxes that end about where the rays start.
        for k in 0..20 {
            let tri = tris[(k * 37) % tris.len()];
            let d = (Vec3A::new(0.2, 0.9, 0.3) * if k % 2 == 0 { 1.0 } else { -1.0 }).normalize();
            for _ in 0..64 {
                let (a, b) = (rng.f32(), rng.f32());
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                let p = tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0]);
                rays.push(new_ray(p, d, 0.0, f32::INFINITY));
            }
        }
        let hits = assert_packets_match(&bvh, &rays);
        assert!(hits > 1500 && hits < rays.len() - 800, "{hits}");
    }

    #[test]
    fn occlusion_packets_answer_as_single_rays() {
        // Shadow rays as shading makes them, from points around a sphere of triangles: along
        // one direction (unbounded), and toward a point light from the points themselves and
        // from origins offset off them (`offset_origin`, the direction still from the point),
        // ending short of the light; some end exactly at a triangle's hit distance.
        let tris = sphere_tris(24);
        let bvh = Bvh::build(&tris, BuildQuality::Fast);
        let mut rng = Rng(7);
        let light = Vec3A::new(2.5, 3.0, -1.0);
        let mut sets: [(Vec<Ray>, Option<Vec3A>); 4] = [
            (Vec::new(), None),
            (Vec::new(), Some(light)),
            (Vec::new(), Some(light)),
            (Vec::new(), None),
        ];
        for i in 0..1500 {
            let p = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 2.6;
            let to = light - p;
            let (d, tmax) = (to.normalize(), to.length() * (1.0 - 1e-4));
            let n = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5).normalize();
            let set = i % 3;
            let mut r = match set {
                0 => new_ray(
                    p,
                    Vec3A::new(0.3, 1.0, -0.2).normalize(),
                    0.0,
                    f32::INFINITY,
                ),
                1 => new_ray(p, d, 0.0, tmax),
                _ => new_ray(offset_origin(p, n), d, 0.0, tmax),
            };
            if i % 7 == 0 {
                // End exactly at the first hit, if any: the interval's closed end.
                if let Some(h) = bvh.closest_hit(&r) {
                    r = new_ray(r.origin, r.direction, 0.0, h.t);
                }
            }
            sets[set].0.push(r);
        }
        // Parallel rays from clusters of points, as a tile's toward a directional light, along
        // directions with each sign of their major axis, some starting past their origin or
        // ending short.
        for cluster in 0..40 {
            let centre = Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 2.4;
            let d = [
                Vec3A::new(0.3, 1.0, -0.2),
                Vec3A::new(-0.7, -0.2, 0.68),
                Vec3A::new(0.1, -0.3, -1.0),
            ][cluster % 3]
                .normalize();
            for j in 0..64 {
                let p =
                    centre + Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 0.15;
                let (tmin, tmax) = match j % 9 {
                    0 => (0.05, f32::INFINITY),
                    1 => (0.0, 0.4),
                    _ => (0.0, f32::INFINITY),
                };
                sets[3].0.push(new_ray(p, d, tmin, tmax));
            }
        }
        for (rays, toward) in &sets {
            let single: Vec<bool> = rays.iter().map(|r| bvh.occluded(r)).collect();
            let blocked = single.iter().filter(|&&o| o).count();
            assert!(blocked > 50 && blocked < rays.len() - 50, "{blocked}");
            for simd in copies() {
                let mut out = vec![false; rays.len()];
                bvh.occluded_many_with(simd, rays, *toward, &mut out);
                assert_eq!(out, single, "{simd:?} toward {toward:?}");
            }
        }
    }

    #[test]
    fn empty_bvh_hits_nothing() {
        let bvh = Bvh::build(&[], BuildQuality::Fast);
        let rays = tile(Vec3A::Z, Vec3A::ZERO, 8, 0.5);
        let mut hits = vec![None; rays.len()];
        for simd in copies() {
            hits.fill(Some(Hit {
                t: 1.0,
                u: 0.0,
                v: 0.0,
                triangle: 0,
                slot: 0,
            }));
            bvh.closest_hits_with(simd, &rays, &mut hits);
            assert!(hits.iter().all(Option::is_none));
        }
    }
}
