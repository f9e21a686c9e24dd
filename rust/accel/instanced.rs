//! Instancing: a mesh that several instances place is stored once, in its own BVH.
//!
//! Data flow: `scene::Geometry::build` hands every mesh used by two or more instances to
//! `Instanced::build`, which builds one BVH per mesh (a BLAS, in parallel) over the mesh's
//! triangles in a normalised object space (`local = (p_object - centre) * scale`, centre of the
//! mesh's bounds and a power-of-two scale, so f32 keeps its precision for a mesh far from its
//! own origin or of any size), and one tree over the instances' render-space boxes (the TLAS,
//! `tlas.rs`).
//! A ray in render space is carried into an instance's local space by the affine inverse
//! `local_from_render` (in f64, so the origin of a shadow ray that `offset_origin` moved off the
//! surface in render space keeps that offset). The direction is then not unit length; the ray
//! parameter is the same in both spaces (`o_l + t d_l = local_from_render(o + t d)`), so `Hit::t`
//! stays the distance along the unit render-space ray and `tmin`/`tmax` carry over unchanged.
//! The watertight test and the slab test take any non-zero direction.
//!
//! Single rays walk the TLAS's CWBVH (`closest_hit`, `occluded`; shadow rays toward instances go
//! this way, and the renderer builds each BLAS's CWBVH for them, `single_rays`); a packet of rays
//! (the camera rays of a tile, or one bounce of its mirror rays, `closest_hits`) descends its
//! binary tree together, and at each instance it
//! enters, the rays that enter the instance's box are carried into local space once and traced
//! through the BLAS as one packet (`Bvh::closest_hits_in`, the same hits as `closest_hit`).
//! Both keep the closest hit over instances by `closer` (distance, then the triangle's number
//! in the scene), and an instance's search is bounded a little past the best distance so far
//! (`past`), so the answer depends neither on the order instances are visited in nor on the
//! layout: packets give single rays' hits bit for bit. A frame of 1,000 bunnies at 1080p
//! (`benches/bench_scaling.py`) takes 0.55x the time with packets that it takes with single
//! rays (`layout="cwbvh"`), about as long as the same scene flattened (criterion `instances_*`).

use std::sync::Arc;

use glam::{DAffine3, DVec3, UVec2, Vec3A};
use obvhs::{aabb::Aabb, ray::Ray};
use rayon::prelude::*;

use crate::accel::bvh::{end_traversal, intersect_node, BuildQuality, Bvh};
use crate::accel::packet::PACKET;
use crate::accel::tlas::Tlas;
use crate::accel::triangle::{closer, new_ray, Hit};
use crate::num::real::Wide;
use crate::num::simd::{LaneFn, Simd};
use crate::scene::mesh::Mesh;

/// A shared mesh's BVH, over its triangles in normalised object space.
struct Blas {
    bvh: Bvh,
    /// Object space from the BVH's local space: `p_object = centre + local / scale`.
    object_from_local: DAffine3,
}

/// Centre of the bounds of `points` and the power of two that brings their radius into
/// (0.5, 1]; `(0, 1)` for no points or a single point.
pub(crate) fn normalising_frame(points: impl Iterator<Item = DVec3>) -> (DVec3, f64) {
    let (lo, hi) = points.fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p), hi.max(p))
    });
    if lo.x > hi.x {
        return (DVec3::ZERO, 1.0);
    }
    let radius = (hi - lo).length() * 0.5;
    let scale = if radius > 0.0 && radius.is_finite() {
        (-radius.log2().ceil()).exp2()
    } else {
        1.0
    };
    ((lo + hi) * 0.5, scale)
}

impl Blas {
    fn build(mesh: &Mesh, quality: BuildQuality) -> Blas {
        let used = mesh
            .faces
            .iter()
            .flatten()
            .map(|&i| mesh.positions[i as usize].as_dvec3());
        let (centre, scale) = normalising_frame(used);
        let local = |i: u32| {
            let p = (mesh.positions[i as usize].as_dvec3() - centre) * scale;
            Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
        };
        let tri = |t: u32| mesh.faces[t as usize].map(local);
        let tris: Vec<[Vec3A; 3]> = (0..mesh.faces.len() as u32).map(tri).collect();
        let bvh = Bvh::build_owned(tris, quality, false, tri);
        Blas {
            bvh,
            object_from_local: DAffine3::from_translation(centre)
                * DAffine3::from_scale(DVec3::splat(1.0 / scale)),
        }
    }
}

/// One instance of a shared mesh, as the TLAS sees it.
struct Placement {
    /// The BLAS's local space from render space (the ray transform).
    local_from_render: DAffine3,
    /// Index into `Instanced::blases`.
    blas: u32,
    /// Index of the instance's first triangle in the scene's numbering.
    first_triangle: u32,
}

/// One instance handed to `Instanced::build`.
pub(crate) struct Placed {
    /// Index of the mesh in the list of shared meshes.
    pub mesh: usize,
    /// Render space from object space.
    pub render_from_object: DAffine3,
    /// Index of the instance's first triangle in the scene's numbering.
    pub first_triangle: u32,
}

/// BLASes of the shared meshes and the TLAS over their instances.
pub struct Instanced {
    blases: Vec<Blas>,
    placements: Vec<Placement>,
    /// Over the placements' render-space boxes; box `i` is `placements[i]`.
    tlas: Tlas,
}

/// The box of `b` under `m`, from its eight corners, padded outward by more than the f32
/// rounding of its coordinates so that the TLAS never culls a ray the BLAS would hit.
fn transformed_box(m: &DAffine3, lo: DVec3, hi: DVec3) -> Aabb {
    let (mut tlo, mut thi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for i in 0..8 {
        let c = DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        let p = m.transform_point3(c);
        tlo = tlo.min(p);
        thi = thi.max(p);
    }
    let pad = (thi - tlo).max_element() * 1e-5 + tlo.abs().max(thi.abs()).max_element() * 1e-6;
    let f = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
    Aabb::new(f(tlo - pad), f(thi + pad))
}

impl Instanced {
    /// Builds one BLAS per mesh of `meshes` (in parallel) and the TLAS over `placed`.
    pub(crate) fn build(meshes: &[Arc<Mesh>], placed: &[Placed], quality: BuildQuality) -> Self {
        let blases: Vec<Blas> = meshes.par_iter().map(|m| Blas::build(m, quality)).collect();
        // Local-space bounds of each BLAS (its triangles lie in [-1, 1]^3 by construction).
        let bounds: Vec<(DVec3, DVec3)> = meshes
            .iter()
            .zip(&blases)
            .map(|(m, b)| {
                let to_local = b.object_from_local.inverse();
                m.faces
                    .iter()
                    .flatten()
                    .map(|&i| to_local.transform_point3(m.positions[i as usize].as_dvec3()))
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
                        (lo.min(p), hi.max(p))
                    })
            })
            .collect();
        let mut boxes = Vec::with_capacity(placed.len());
        let mut placements = Vec::with_capacity(placed.len());
        for p in placed {
            let blas = &blases[p.mesh];
            let render_from_local = p.render_from_object * blas.object_from_local;
            let (lo, hi) = bounds[p.mesh];
            if lo.x > hi.x || blas.bvh.triangle_count() == 0 {
                continue; // nothing to hit
            }
            boxes.push(transformed_box(&render_from_local, lo, hi));
            placements.push(Placement {
                local_from_render: render_from_local.inverse(),
                blas: p.mesh as u32,
                first_triangle: p.first_triangle,
            });
        }
        Instanced {
            blases,
            placements,
            tlas: Tlas::build(&boxes),
        }
    }

    /// Builds every shared mesh's CWBVH for single rays (`Bvh::single_rays`), in parallel.
    pub(crate) fn single_rays(&self) {
        self.blases.par_iter().for_each(|b| {
            b.bvh.single_rays();
        });
    }

    /// Triangles stored in the BLASes (each shared mesh once, zero-area ones excluded).
    pub fn triangle_count(&self) -> usize {
        self.blases.iter().map(|b| b.bvh.triangle_count()).sum()
    }

    /// Number of BLASes (shared meshes).
    pub fn mesh_count(&self) -> usize {
        self.blases.len()
    }

    /// The render-space box around every instance (`None` when there is nothing to hit).
    pub fn bounds(&self) -> Option<Aabb> {
        self.tlas.bounds()
    }

    /// `ray` in the local space of `p`, with the same `tmin` and `tmax`.
    #[inline(always)]
    fn local_ray(p: &Placement, ray: &Ray) -> Ray {
        Self::local_ray_from(p, Self::local_origin(p, ray.origin), ray)
    }

    /// A render-space point in the local space of `p` (a ray's origin).
    #[inline(always)]
    fn local_origin(p: &Placement, o: Vec3A) -> Vec3A {
        let o = p.local_from_render.transform_point3(o.as_dvec3());
        Vec3A::new(o.x as f32, o.y as f32, o.z as f32)
    }

    /// `local_ray` given the local origin.
    #[inline(always)]
    fn local_ray_from(p: &Placement, origin: Vec3A, ray: &Ray) -> Ray {
        let d = p
            .local_from_render
            .transform_vector3(ray.direction.as_dvec3());
        new_ray(
            origin,
            Vec3A::new(d.x as f32, d.y as f32, d.z as f32),
            ray.tmin,
            ray.tmax,
        )
    }

    /// How far the next instances are searched once a hit at `t` is known: a little past `t`,
    /// so that a hit at exactly `t` in another instance (a copy on top of this one) is found
    /// whatever the order. The triangle test compares `t` scaled by its determinant with the
    /// ray's `tmax`, so a hit whose rounded `t` equals `tmax` can fail it; `2^-20` relative is
    /// far above that rounding. Farther candidates found in the margin lose to `closer`.
    #[inline(always)]
    fn past(t: f32) -> f32 {
        t + t.abs() * (1.0 / 1_048_576.0)
    }

    /// `hit` (an instance's, in the scene's numbering) if it is `closer` than `best`.
    #[inline(always)]
    fn nearer(hit: Hit, best: &Option<Hit>) -> bool {
        best.map_or(true, |b| closer(hit.t, hit.triangle, b.t, b.triangle))
    }

    /// The closest hit in `(ray.tmin, ray.tmax]` over every instance; `Hit::triangle` is in the
    /// scene's numbering.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let tlas = &self.tlas.cwbvh;
        if tlas.nodes.is_empty() {
            return None;
        }
        let mut traverse_ray = *ray;
        let mut best = None;
        let mut state = tlas.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            tlas,
            node,
            state,
            intersect_node(node, &traverse_ray, state.oct_inv4),
            {
                let p =
                    &self.placements[tlas.primitive_indices[state.primitive_id as usize] as usize];
                let local = Self::local_ray(p, &traverse_ray);
                if let Some(mut hit) = self.blases[p.blas as usize].bvh.closest_hit(&local) {
                    hit.triangle += p.first_triangle;
                    if Self::nearer(hit, &best) {
                        traverse_ray.tmax = Self::past(hit.t);
                        best = Some(hit);
                    }
                }
            }
        );
        best
    }

    /// The closest hit of each of `rays` into `hits` (same length), exactly as `closest_hit`
    /// finds it, traced in packets of 64 through the tree over instances: for coherent rays
    /// such as the camera rays of a tile.
    #[inline]
    pub fn closest_hits(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.closest_hits_with(Simd::detect(), rays, hits);
    }

    /// `closest_hits` with a chosen compiled copy (the portable one on CPUs without AVX2).
    pub fn closest_hits_with(&self, simd: Simd, rays: &[Ray], hits: &mut [Option<Hit>]) {
        assert_eq!(rays.len(), hits.len(), "one hit per ray");
        for (rays, hits) in rays.chunks(PACKET).zip(hits.chunks_mut(PACKET)) {
            simd.run(TraceInstances {
                instanced: self,
                rays,
                hits,
            });
        }
    }

    /// True when any instance has a triangle along `ray` in `(ray.tmin, ray.tmax]`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let tlas = &self.tlas.cwbvh;
        if tlas.nodes.is_empty() {
            return false;
        }
        let mut hit = false;
        let mut state = tlas.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            tlas,
            node,
            state,
            intersect_node(node, ray, state.oct_inv4),
            {
                let p =
                    &self.placements[tlas.primitive_indices[state.primitive_id as usize] as usize];
                if self.blases[p.blas as usize]
                    .bvh
                    .occluded(&Self::local_ray(p, ray))
                {
                    hit = true;
                    end_traversal(&mut state);
                }
            }
        );
        hit
    }
}

/// The bits of `v`'s coordinates.
#[inline(always)]
fn bits(v: Vec3A) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

/// One packet through the tree over instances, as code over the lanes.
struct TraceInstances<'a> {
    instanced: &'a Instanced,
    rays: &'a [Ray],
    hits: &'a mut [Option<Hit>],
}

impl LaneFn for TraceInstances<'_> {
    type Output = ();
    #[inline(always)]
    fn run<V: Wide>(self) {
        let TraceInstances {
            instanced,
            rays,
            hits,
        } = self;
        hits.fill(None);
        // The rays that enter one instance, in its local space, each bounded just past its
        // best hit so far (as `closest_hit` bounds the ray it carries there), and their hits.
        let mut local = [rays[0]; PACKET];
        let mut lane = [0u8; PACKET];
        let mut found = [None; PACKET];
        let Some(mut descent) = instanced.tlas.packet.descent::<V>(rays) else {
            return;
        };
        obvhs::fast_stack!((u32, u64), (64), descent.depth(), stack, {
            descent.start(&mut stack);
            while let Some((slot, lanes)) = descent.next::<V>(&mut stack) {
                let p = &instanced.placements[instanced.tlas.order[slot as usize] as usize];
                let mut n = 0;
                let mut rest = lanes;
                // Camera rays share their origin: it is carried over once (the same bits as
                // `local_ray` gives each).
                let mut origin = None;
                while rest != 0 {
                    let i = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let bounded = Ray {
                        tmax: *descent.cull(i),
                        ..rays[i]
                    };
                    let o = bounded.origin;
                    let local_o = match origin {
                        Some((from, to)) if bits(from) == bits(o) => to,
                        _ => {
                            let to = Instanced::local_origin(p, o);
                            origin = Some((o, to));
                            to
                        }
                    };
                    local[n] = Instanced::local_ray_from(p, local_o, &bounded);
                    lane[n] = i as u8;
                    n += 1;
                }
                let blas = &instanced.blases[p.blas as usize].bvh;
                blas.closest_hits_in::<V>(&local[..n], &mut found[..n]);
                for (&i, hit) in lane[..n].iter().zip(&found[..n]) {
                    let Some(mut hit) = *hit else {
                        continue;
                    };
                    let i = i as usize;
                    hit.triangle += p.first_triangle;
                    if Instanced::nearer(hit, &hits[i]) {
                        *descent.cull(i) = Instanced::past(hit.t);
                        hits[i] = Some(hit);
                    }
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use glam::{DMat4, DQuat};

    use crate::accel::geometry::Geometry;
    use crate::render::film::Frame;
    use crate::render::plan::{Options, Outputs};
    use crate::render::{render, Progress, Stats};
    use crate::scene::instance::Instance;
    use crate::scene::place::{place, CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};

    fn spot() -> Arc<Mesh> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("python/phongtrace/data/spot.obj");
        let loaded = crate::scene::obj::load(&path).unwrap();
        Arc::new(loaded.meshes.into_iter().next().unwrap().mesh)
    }

    fn quad() -> Arc<Mesh> {
        let v = [
            -1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0,
        ];
        Arc::new(Mesh::new(&v, &[0, 1, 2, 0, 2, 3], None).unwrap())
    }

    /// Renders `instances` as `geometry` lays them out, the camera and lights given in world
    /// space: colour, depth, normal and ids at 1 spp, shadows from both lights.
    fn render_scene(
        g: &Geometry,
        eye: DVec3,
        target: DVec3,
        materials: &[MaterialSpec],
    ) -> (Frame, Stats) {
        let size = (eye - target).length();
        let light = |kind, intensity, cast_shadows| LightSpec {
            kind,
            intensity,
            cast_shadows,
        };
        let lights = vec![
            light(LightKind::Ambient, [0.1; 3], false),
            light(
                LightKind::Directional {
                    direction: [-0.4, -1.0, -0.3],
                },
                [0.6; 3],
                true,
            ),
            light(
                LightKind::Point {
                    position: (target + DVec3::new(0.5, 1.0, 0.8) * size).to_array(),
                    attenuation: [1.0, 0.0, 0.0],
                },
                [0.8; 3],
                true,
            ),
        ];
        let outputs = Outputs::parse(
            &["color", "depth", "normal", "instance_id", "primitive_id"],
            3,
        )
        .unwrap();
        let spec = RenderSpec {
            camera: CameraSpec::look_at(
                eye.to_array(),
                target.to_array(),
                [0.0, 1.0, 0.0],
                40.0,
                96,
                72,
            ),
            lights,
            materials: materials.to_vec(),
            options: Options {
                outputs,
                spp: 1,
                seed: 0,
                max_depth: 2,
                background: [0.05, 0.05, 0.08],
                ..Options::default()
            },
        };
        let (camera, plan) = place(&spec, g).unwrap();
        render(g, &camera, &plan, &Progress::default()).unwrap()
    }

    /// A herd of cows on two floor tiles, `offset` from the world origin and `size` across:
    /// plain, mirrored, non-uniformly scaled and rotated instances of one mesh, one of them a
    /// mirror, shadows falling between instances.
    fn herd(offset: DVec3, size: f64) -> (Vec<Instance>, Vec<MaterialSpec>, DVec3, DVec3) {
        let (cow, floor) = (spot(), quad());
        let place =
            |m: DMat4| DMat4::from_translation(offset) * DMat4::from_scale(DVec3::splat(size)) * m;
        let mut instances = Vec::new();
        let mut add = |mesh: &Arc<Mesh>, m: DMat4| {
            instances.push(Instance {
                mesh: mesh.clone(),
                world_from_object: place(m),
            })
        };
        // A wall behind the herd, the one mesh placed once: the layout is hybrid (a flat BVH
        // and the instances' one), and the flat triangles' numbers are remapped.
        add(
            &quad(),
            DMat4::from_translation(DVec3::new(0.0, 0.2, -2.6))
                * DMat4::from_quat(DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2))
                * DMat4::from_scale(DVec3::splat(2.5)),
        );
        add(&cow, DMat4::IDENTITY);
        add(
            &cow,
            DMat4::from_translation(DVec3::new(1.3, 0.0, -0.4))
                * DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0)),
        );
        add(
            &cow,
            DMat4::from_translation(DVec3::new(-1.2, 0.1, 0.3))
                * DMat4::from_scale(DVec3::new(1.4, 0.6, 0.9)),
        );
        add(
            &cow,
            DMat4::from_translation(DVec3::new(0.2, 0.3, -1.4))
                * DMat4::from_quat(DQuat::from_axis_angle(
                    DVec3::new(1.0, 2.0, 0.5).normalize(),
                    0.7,
                )),
        );
        add(
            &floor,
            DMat4::from_translation(DVec3::new(-1.0, -0.75, 0.0)),
        );
        add(
            &floor,
            // Beside the first tile and a little lower: no coplanar overlap, no shared edge.
            DMat4::from_translation(DVec3::new(1.01, -0.77, 0.0)),
        );
        let mut materials = vec![MaterialSpec::default(); instances.len()];
        materials[2].reflectivity = [0.6; 3];
        materials[6].reflectivity = [0.3; 3];
        let eye = offset + DVec3::new(0.8, 1.6, 4.0) * size;
        (instances, materials, eye, offset)
    }

    #[test]
    fn instanced_scenes_render_as_their_flattened_copies() {
        for (offset, size) in [
            (DVec3::ZERO, 1.0),
            (DVec3::new(1e5, -2e5, 3e5), 1.0),
            (DVec3::new(1e6, 1e6, -1e6), 1e-4),
        ] {
            let (instances, materials, eye, target) = herd(offset, size);
            let shared = Geometry::build(&instances, BuildQuality::Fast).unwrap();
            let flat = Geometry::build_flat(&instances, BuildQuality::Fast).unwrap();
            assert!(shared.flat_bvh().is_none() && flat.flat_bvh().is_some());
            assert_eq!(shared.shared_mesh_count(), 2);
            assert_eq!(shared.triangle_count(), flat.triangle_count());
            assert_eq!(shared.stored_triangle_count(), 2 + 5856 + 2);
            assert_eq!(flat.stored_triangle_count(), 2 + 4 * 5856 + 4);
            let (a, sa) = render_scene(&shared, eye, target, &materials);
            let (b, sb) = render_scene(&flat, eye, target, &materials);
            let at = format!("offset {offset}, size {size}");
            // Every instance is seen, lit points cast shadow rays and the mirrors reflect.
            let mut seen: Vec<i32> = b.instance_id.clone();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen, [-1, 0, 1, 2, 3, 4, 5, 6], "{at}");
            assert!(
                sb.shadow_rays > 1000 && sb.reflection_rays > 500,
                "{at}: {sb:?}"
            );
            let differ: Vec<(usize, i32, i32)> = (0..a.instance_id.len())
                .filter(|&i| a.instance_id[i] != b.instance_id[i])
                .map(|i| (i, a.instance_id[i], b.instance_id[i]))
                .collect();
            assert!(differ.is_empty(), "{at}: {differ:?}");
            assert_eq!(
                (sa.shadow_rays, sa.reflection_rays),
                (sb.shadow_rays, sb.reflection_rays),
                "{at}"
            );
            assert_eq!(a.primitive_id, b.primitive_id, "{at}");
            let close = |x: &[f32], y: &[f32], tol: f32, what: &str| {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    assert!(
                        p == q || (p - q).abs() <= tol * q.abs().max(1.0),
                        "{at}: {what}[{i}] {p} vs {q}"
                    );
                }
            };
            close(&a.color, &b.color, 1e-5, "color");
            close(&a.normal, &b.normal, 1e-5, "normal");
            close(&a.depth, &b.depth, 1e-5, "depth");
            // The shadows are really there: some lit-side pixels of the floor are darker.
            assert!(b.color.iter().any(|&c| c > 0.3) && b.color.iter().any(|&c| c < 0.1));
        }
    }

    #[test]
    fn packets_through_instances_find_the_single_rays_hits_bit_for_bit() {
        let bits = |h: &Option<Hit>| {
            h.map(|h| {
                [
                    h.t.to_bits(),
                    h.u.to_bits(),
                    h.v.to_bits(),
                    h.triangle,
                    h.slot,
                ]
            })
        };
        let mut rng = crate::accel::triangle::tests::Rng(29);
        for (offset, size) in [
            (DVec3::ZERO, 1.0),
            (DVec3::new(1e5, -2e5, 3e5), 1.0),
            (DVec3::new(1e6, 1e6, -1e6), 1e-4),
        ] {
            let (mut instances, _, eye, target) = herd(offset, size);
            // A second cow exactly on the first: its hits tie with the first's, and the lower
            // triangle number (the first cow's) must win in both traversals.
            instances.push(instances[1].clone());
            let g = Geometry::build(&instances, BuildQuality::Fast).unwrap();
            // Single rays through each shared mesh's CWBVH (not packets of one).
            g.single_rays();
            let f32s = |p: DVec3| {
                let q = g.to_render_space(p.to_array());
                Vec3A::new(q[0] as f32, q[1] as f32, q[2] as f32)
            };
            let (e, t) = (f32s(eye), f32s(target));
            // Camera rays in 8x8 tiles of a 96x72 view, then rays from random points in random
            // directions (a packet of mixed axis permutations), then random intervals.
            let forward = (t - e).normalize();
            let right = forward.cross(Vec3A::Y).normalize();
            let up = right.cross(forward);
            let mut rays = Vec::new();
            for (ty, tx) in (0..9).flat_map(|y| (0..12).map(move |x| (y, x))) {
                for i in 0..64 {
                    let (x, y) = ((tx * 8 + i % 8) as f32, (ty * 8 + i / 8) as f32);
                    let d = forward + (x / 96.0 - 0.5) * 0.9 * right - (y / 72.0 - 0.5) * 0.7 * up;
                    rays.push(new_ray(e, d.normalize(), 0.0, f32::INFINITY));
                }
            }
            let span = (e - t).length();
            for k in 0..640 {
                let point = |rng: &mut crate::accel::triangle::tests::Rng| {
                    t + Vec3A::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * span
                };
                let o = point(&mut rng);
                let d = (point(&mut rng) - o).normalize();
                let (tmin, tmax) = if k % 2 == 0 {
                    (0.0, f32::INFINITY)
                } else {
                    let a = rng.f32() * span;
                    (a, a + rng.f32() * span)
                };
                rays.push(new_ray(o, d, tmin, tmax));
            }
            let single: Vec<_> = rays.iter().map(|r| bits(&g.closest_hit(r))).collect();
            let shared = g.instanced().unwrap();
            let alone: Vec<_> = rays.iter().map(|r| bits(&shared.closest_hit(r))).collect();
            let at = format!("offset {offset}, size {size}");
            for simd in [Simd::Portable, Simd::Avx2]
                .into_iter()
                .filter(|s| s.available())
            {
                let mut hits = vec![None; rays.len()];
                shared.closest_hits_with(simd, &rays, &mut hits);
                for (i, (h, s)) in hits.iter().zip(&alone).enumerate() {
                    assert_eq!(bits(h), *s, "{at} {simd:?} ray {i}: {:?}", rays[i]);
                }
            }
            let mut hits = vec![None; rays.len()];
            g.closest_hits(&rays, &mut hits);
            for (i, (h, s)) in hits.iter().zip(&single).enumerate() {
                assert_eq!(bits(h), *s, "{at} ray {i}: {:?}", rays[i]);
            }
            // Every instance is hit; the copy on top of the first cow never is.
            let mut seen: Vec<usize> = hits
                .iter()
                .flatten()
                .map(|h| g.locate(h.triangle).0)
                .collect();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen, [0, 1, 2, 3, 4, 5, 6], "{at}");
            assert!(hits.iter().flatten().count() > 4000, "{at}");
        }
    }

    #[test]
    fn shadow_rays_from_instances_do_not_hit_their_own_surface() {
        // Rays leaving every hit point of a far, tiny, mirrored instance toward the light must
        // not be blocked by the surface they start on: a convex mesh (a subdivided
        // octahedron-like sphere) lit from the outside sees no self-shadowing on its lit side.
        let (nu, nv) = (48usize, 24usize);
        let mut v = Vec::new();
        for j in 0..=nv {
            for i in 0..nu {
                let (th, ph) = (
                    std::f32::consts::PI * j as f32 / nv as f32,
                    std::f32::consts::TAU * i as f32 / nu as f32,
                );
                v.extend([th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()]);
            }
        }
        let mut f = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                let k = |i: usize, j: usize| (j * nu + i % nu) as i64;
                f.extend([
                    k(i, j),
                    k(i, j + 1),
                    k(i + 1, j + 1),
                    k(i, j),
                    k(i + 1, j + 1),
                    k(i + 1, j),
                ]);
            }
        }
        let ball = Arc::new(Mesh::new(&v, &f, None).unwrap());
        for (offset, size) in [(1e5, 1.0), (1e6, 1e-4), (0.0, 1.0)] {
            let place = |x: f64, mirror: f64| Instance {
                mesh: ball.clone(),
                world_from_object: DMat4::from_translation(
                    DVec3::splat(offset) + DVec3::X * x * size,
                ) * DMat4::from_scale(DVec3::new(
                    mirror * size,
                    size,
                    0.5 * size,
                )),
            };
            let instances = [place(0.0, -1.0), place(3.0, 1.0)];
            let g = Geometry::build(&instances, BuildQuality::Fast).unwrap();
            assert!(g.flat_bvh().is_none());
            let to_light = Vec3A::new(0.3, 1.0, 0.2).normalize();
            let (mut lit, mut blocked) = (0, 0);
            let mut rng = crate::accel::triangle::tests::Rng(5);
            for _ in 0..3000 {
                let target = g.to_render_space(
                    (DVec3::splat(offset)
                        + DVec3::new(
                            rng.f32() as f64 * 4.0 - 1.0,
                            rng.f32() as f64 * 2.0 - 1.0,
                            0.0,
                        ) * size)
                        .to_array(),
                );
                let o = Vec3A::new(target[0] as f32, target[1] as f32, 3.0);
                let ray = new_ray(o, -Vec3A::Z, 0.0, f32::INFINITY);
                let Some(hit) = g.closest_hit(&ray) else {
                    continue;
                };
                let [v0, v1, v2] = g.vertices(&hit);
                let p = (1.0 - hit.u - hit.v) * v0 + hit.u * v1 + hit.v * v2;
                let mut n = (v1 - v0).cross(v2 - v0).normalize();
                if n.dot(to_light) < 0.0 {
                    n = -n;
                }
                // Only points that face the light well: grazing ones may be shadowed by neighbours.
                if n.dot(to_light) < 0.3 || n.dot(Vec3A::Z) < 0.0 {
                    continue;
                }
                lit += 1;
                let shadow = new_ray(
                    crate::accel::triangle::offset_origin(p, n),
                    to_light,
                    0.0,
                    f32::INFINITY,
                );
                blocked += usize::from(g.occluded(&shadow));
            }
            assert!(lit > 300, "{lit}");
            assert_eq!(
                blocked, 0,
                "offset {offset}, size {size}: {blocked} of {lit} self-shadowed"
            );
        }
    }
}
