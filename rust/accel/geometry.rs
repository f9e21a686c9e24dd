//! Turns scene descriptions into the immutable runtime geometry the renderer traces.
//!
//! Data flow: `Mesh` (object space, shared) + `world_from_object` per instance -> `Geometry`:
//! the triangles of meshes placed once transformed to world space in f64, then stored in f32
//! relative to the centre of the geometry's bounds and scaled by a power of two ("render space",
//! see `Geometry::to_render_space`), normals by the inverse transpose and renormalised, and one
//! BVH over all of them; meshes placed several times stored once with a BVH each and a BVH over
//! their instances (`instanced.rs`). Triangles are numbered instance by instance
//! (`first_triangle[i] + face`) in both layouts. A `Geometry` is built once and
//! reused by every render until the meshes or transforms change; lights, materials and the
//! camera are not part of it.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{DAffine3, DMat3, DMat4, DVec3, Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::accel::build::release_free_memory;
use crate::accel::bvh::{BuildQuality, Bvh};
use crate::accel::instanced::{normalising_frame, Instanced, Placed};
use crate::accel::packet::PACKET;
use crate::accel::triangle::{intersect_triangle, Hit};
use crate::error::{Error, Result};
use crate::scene::instance::Instance;
use crate::scene::mesh::Mesh;

/// Where an instance's triangles are stored.
#[derive(Clone, Copy, Debug)]
enum Storage {
    /// In `Geometry::bvh`, in render space (the instance's mesh is placed only here).
    Flat,
    /// In its mesh's BLAS (the mesh is placed by several instances).
    Shared {
        /// The inverse transpose of the linear part, for the vertex normals of a hit.
        normal_from_object: DMat3,
    },
}

/// Every instance's triangles in render space, their normals and the BVHs over them.
///
/// Meshes placed by one instance are flattened into render space under one BVH (`bvh`, the
/// common case, and the path packet tracing takes); a mesh placed by several instances is
/// stored once, in object space, under its own BVH, with a BVH over those instances on top
/// (`instanced.rs`). `closest_hit` and `occluded` search both.
pub struct Geometry {
    /// The BVH over the flattened triangles (every triangle when `flat_bvh()` is `Some`).
    pub bvh: Bvh,
    /// The shared meshes and their instances; `None` when every mesh is placed once.
    instanced: Option<Instanced>,
    /// World position of render space's origin: every f32 position here is
    /// `(world - origin) * scale`.
    origin: DVec3,
    /// Power-of-two factor from world to render-space lengths.
    scale: f64,
    /// Index of each instance's first triangle, plus the total at the end.
    first_triangle: Vec<u32>,
    /// Index in `bvh`'s input of each flattened instance's first triangle, and the instance's
    /// first triangle in the scene's numbering (only read when `instanced` is `Some`).
    flat_first: Vec<(u32, u32)>,
    /// The instances as given (faces are read from their meshes).
    instances: Vec<Instance>,
    /// Per instance: where its triangles are.
    storage: Vec<Storage>,
    /// Per flattened instance: world-space unit vertex normals (zero where a supplied normal is
    /// unusable); `None` for instances without normals and for shared meshes' instances.
    normals: Vec<Option<Vec<Vec3A>>>,
}

fn to_f32(v: DVec3) -> Vec3A {
    Vec3A::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A unit vector, or zero when `v` is zero or not finite (shading then uses the geometric normal).
fn unit_or_zero(v: DVec3) -> Vec3A {
    let len = v.length();
    if len.is_finite() && len > 0.0 {
        to_f32(v / len)
    } else {
        Vec3A::ZERO
    }
}

/// Which vertices of `mesh` some face uses (bounds ignore the others).
fn used_vertices(mesh: &Mesh) -> Vec<bool> {
    let mut used = vec![false; mesh.positions.len()];
    for &i in mesh.faces.iter().flatten() {
        used[i as usize] = true;
    }
    used
}

impl Geometry {
    /// Places the instances in render space and builds the BVHs: meshes placed once are
    /// flattened under one BVH, meshes placed several times are stored once (see the type).
    pub fn build(instances: &[Instance], quality: BuildQuality) -> Result<Self> {
        Self::build_with(instances, quality, true)
    }

    /// Builds the trees for tracing many rays one at a time (`Bvh::single_rays`), if not yet
    /// built: the flattened meshes' CWBVH and each shared mesh's, in parallel.
    pub fn single_rays(&self) {
        let instanced = self.instanced.as_ref();
        rayon::join(
            || {
                self.bvh.single_rays();
            },
            || {
                if let Some(i) = instanced {
                    i.single_rays();
                }
            },
        );
    }

    /// Like `build`, but every instance is flattened into the one BVH, shared meshes too
    /// (tests compare the two layouts).
    #[doc(hidden)]
    pub fn build_flat(instances: &[Instance], quality: BuildQuality) -> Result<Self> {
        Self::build_with(instances, quality, false)
    }

    fn build_with(instances: &[Instance], quality: BuildQuality, share: bool) -> Result<Self> {
        let total: usize = instances.iter().map(|i| i.mesh.triangle_count()).sum();
        if total > u32::MAX as usize / 2 {
            return Err(Error::value(
                "meshes",
                format!("at most {} triangles in all, got {total}", u32::MAX / 2),
            ));
        }
        // The distinct meshes (by identity), how many instances place each, and which of
        // their vertices faces use.
        let mut meshes: Vec<Arc<Mesh>> = Vec::new();
        let mut uses: Vec<usize> = Vec::new();
        let mut mesh_of = Vec::with_capacity(instances.len());
        let mut index_of: HashMap<*const Mesh, usize> = HashMap::new();
        for inst in instances {
            let k = *index_of.entry(Arc::as_ptr(&inst.mesh)).or_insert_with(|| {
                meshes.push(inst.mesh.clone());
                uses.push(0);
                meshes.len() - 1
            });
            uses[k] += 1;
            mesh_of.push(k);
        }
        let used: Vec<Vec<bool>> = meshes.par_iter().map(|m| used_vertices(m)).collect();
        // World bounds over the vertices faces use, every instance (in parallel).
        let (lo, hi) = instances
            .par_iter()
            .zip(&mesh_of)
            .map(|(inst, &k)| {
                let m = inst.world_from_object;
                inst.mesh
                    .positions
                    .iter()
                    .zip(&used[k])
                    .filter(|(_, &u)| u)
                    .map(|(p, _)| m.transform_point3(p.as_dvec3()))
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
                        (lo.min(p), hi.max(p))
                    })
            })
            .reduce(
                || (DVec3::INFINITY, DVec3::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        drop(used);
        // Render space = (world - origin) * scale, origin at the centre of the bounds and scale a
        // power of two (exact in floating point) that brings the bounds' radius into (0.5, 1]:
        // f32 keeps its full precision for a model far from the world origin (CAD at 1e6), and
        // obvhs's fixed 1e-4 node epsilon stays small against the model (a model of 1e-4).
        let (origin, scale) = normalising_frame([lo, hi].into_iter().filter(|_| lo.x <= hi.x));
        let render_from_world =
            DAffine3::from_scale(DVec3::splat(scale)) * DAffine3::from_translation(-origin);
        // A flattened mesh's vertex in render space.
        let render_point =
            |m: DMat4, p: Vec3| to_f32((m.transform_point3(p.as_dvec3()) - origin) * scale);
        let shared_mesh: Vec<bool> = uses.iter().map(|&n| share && n > 1).collect();
        // Position of each shared mesh among the shared ones (its BLAS).
        let shared_index: Vec<usize> = shared_mesh
            .iter()
            .scan(0, |next, &s| {
                let i = *next;
                *next += usize::from(s);
                Some(i)
            })
            .collect();
        let flat_total: usize = instances
            .iter()
            .zip(&mesh_of)
            .filter(|(_, &k)| !shared_mesh[k])
            .map(|(i, _)| i.mesh.triangle_count())
            .sum();
        let mut tris = Vec::with_capacity(flat_total);
        let mut first_triangle = Vec::with_capacity(instances.len() + 1);
        let mut flat_first = Vec::new();
        let mut storage = Vec::with_capacity(instances.len());
        let mut normals = Vec::with_capacity(instances.len());
        let mut placed = Vec::new();
        let mut next = 0u32;
        for (inst, &k) in instances.iter().zip(&mesh_of) {
            first_triangle.push(next);
            // Normals transform by the inverse transpose of the linear part.
            let normal_from_object = DMat3::from_mat4(inst.world_from_object)
                .inverse()
                .transpose();
            if shared_mesh[k] {
                storage.push(Storage::Shared { normal_from_object });
                normals.push(None);
                placed.push(Placed {
                    mesh: shared_index[k],
                    render_from_object: render_from_world
                        * DAffine3::from_mat4(inst.world_from_object),
                    first_triangle: next,
                });
            } else {
                flat_first.push((tris.len() as u32, next));
                let m = inst.world_from_object;
                let local: Vec<Vec3A> = inst
                    .mesh
                    .positions
                    .par_iter()
                    .map(|&p| render_point(m, p))
                    .collect();
                tris.par_extend(inst.mesh.faces.par_iter().map(|f| {
                    [
                        local[f[0] as usize],
                        local[f[1] as usize],
                        local[f[2] as usize],
                    ]
                }));
                storage.push(Storage::Flat);
                normals.push(inst.mesh.normals.as_ref().map(|ns| {
                    ns.par_iter()
                        .map(|n| unit_or_zero(normal_from_object * n.as_dvec3()))
                        .collect()
                }));
            }
            next += inst.mesh.triangle_count() as u32;
        }
        first_triangle.push(next);
        // Triangle `t` of the flattened ones, from its instance's mesh (the same bits as the
        // copy in `tris`): the BVH's leaf-order copy is made from it.
        let flat_instances: Vec<&Instance> = instances
            .iter()
            .zip(&mesh_of)
            .filter(|(_, &k)| !shared_mesh[k])
            .map(|(inst, _)| inst)
            .collect();
        let flat_tri = |t: u32| {
            let j = flat_first.partition_point(|&(first, _)| first <= t) - 1;
            let inst = flat_instances[j];
            let face = inst.mesh.faces[(t - flat_first[j].0) as usize];
            face.map(|v| render_point(inst.world_from_object, inst.mesh.positions[v as usize]))
        };
        let bvh = Bvh::build_owned(tris, quality, false, flat_tri);
        let instanced = (!placed.is_empty()).then(|| {
            let shared: Vec<Arc<Mesh>> = meshes
                .iter()
                .zip(&shared_mesh)
                .filter(|(_, &s)| s)
                .map(|(m, _)| m.clone())
                .collect();
            Instanced::build(&shared, &placed, quality)
        });
        release_free_memory();
        Ok(Geometry {
            bvh,
            instanced,
            origin,
            scale,
            first_triangle,
            flat_first,
            instances: instances.to_vec(),
            storage,
            normals,
        })
    }

    /// The meshes placed by several instances, stored once, and the tree over their instances.
    #[cfg(test)]
    pub(crate) fn instanced(&self) -> Option<&Instanced> {
        self.instanced.as_ref()
    }

    /// The one BVH over every triangle, when no mesh is shared between instances (the
    /// geometry is flat: packet tracing of camera rays applies).
    #[inline(always)]
    pub fn flat_bvh(&self) -> Option<&Bvh> {
        match self.instanced {
            None => Some(&self.bvh),
            Some(_) => None,
        }
    }

    /// The closest hit along a render-space `ray` in `(ray.tmin, ray.tmax]`; `Hit::triangle`
    /// is in the scene's numbering (see `locate`) and `Hit::t` is the distance along `ray`.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let flat = self.bvh.closest_hit(ray);
        let Some(instanced) = &self.instanced else {
            return flat;
        };
        let flat = flat.map(|hit| self.renumbered(hit));
        let shared = instanced.closest_hit(&Self::beyond(ray, &flat));
        self.nearer(ray, flat, shared)
    }

    /// The closest hit of each of `rays` into `hits` (same length), exactly as `closest_hit`
    /// finds it, traced in packets of 64: for coherent rays such as the camera rays of a tile.
    /// The flattened meshes' packets first (`Bvh::closest_hits`), then the instances'
    /// (`Instanced::closest_hits`) bounded by their hits.
    pub fn closest_hits(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.bvh.closest_hits(rays, hits);
        let Some(instanced) = &self.instanced else {
            return;
        };
        for (rays, hits) in rays.chunks(PACKET).zip(hits.chunks_mut(PACKET)) {
            let n = rays.len();
            let (mut rest, mut shared) = ([rays[0]; PACKET], [None; PACKET]);
            for ((ray, hit), r) in rays.iter().zip(hits.iter_mut()).zip(&mut rest) {
                *hit = hit.map(|h| self.renumbered(h));
                *r = Self::beyond(ray, hit);
            }
            instanced.closest_hits(&rest[..n], &mut shared[..n]);
            for ((ray, hit), s) in rays.iter().zip(hits.iter_mut()).zip(shared) {
                *hit = self.nearer(ray, *hit, s);
            }
        }
    }

    /// A flattened mesh's hit in the scene's numbering (the flat BVH numbers its input).
    #[inline(always)]
    fn renumbered(&self, mut hit: Hit) -> Hit {
        let k = self.flat_first.partition_point(|f| f.0 <= hit.triangle) - 1;
        hit.triangle = hit.triangle - self.flat_first[k].0 + self.flat_first[k].1;
        hit
    }

    /// `ray` ending at the flattened meshes' hit, if any: where the instances are searched.
    #[inline(always)]
    fn beyond(ray: &Ray, flat: &Option<Hit>) -> Ray {
        Ray {
            tmax: flat.map_or(ray.tmax, |h| h.t),
            ..*ray
        }
    }

    /// The nearer of the flattened meshes' hit and the instances' (ties keep the flattened).
    #[inline(always)]
    fn nearer(&self, ray: &Ray, flat: Option<Hit>, shared: Option<Hit>) -> Option<Hit> {
        match shared {
            Some(mut hit) if flat.map_or(true, |f| hit.t < f.t) => {
                // t, u, v again from the render-space triangle (the one flattening would
                // store) and the render-space ray: the same inputs to the same test, so a
                // shared mesh's hit shades exactly as its flattened copy would. (In object
                // space they differ by rounding, relative to the triangle's size, and smooth
                // normals amplify that.) The test can only miss on an edge, by rounding.
                let tri = self.vertices(&hit);
                let whole = Ray {
                    tmax: f32::INFINITY,
                    ..*ray
                };
                if let Some((t, u, v)) = intersect_triangle(&whole, &tri) {
                    (hit.t, hit.u, hit.v) = (t, u, v);
                }
                Some(hit)
            }
            _ => flat,
        }
    }

    /// True when anything lies along a render-space `ray` in `(ray.tmin, ray.tmax]`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.bvh.occluded(ray) || self.instanced.as_ref().is_some_and(|i| i.occluded(ray))
    }

    /// `occluded` for each of `rays` into `out`: the flat part in packets
    /// (`Bvh::occluded_many`; `toward` the point they all end at, if any), then the instances
    /// ray by ray for the rays still unoccluded.
    pub fn occluded_many(&self, rays: &[Ray], toward: Option<Vec3A>, out: &mut [bool]) {
        self.bvh.occluded_many(rays, toward, out);
        if let Some(i) = &self.instanced {
            for (ray, o) in rays.iter().zip(out.iter_mut()) {
                *o = *o || i.occluded(ray);
            }
        }
    }

    /// The render-space vertices of the triangle `hit` hit (for the hit point and the
    /// geometric normal). A shared mesh's triangle is placed exactly as flattening it would
    /// (f64 transform, then f32), so both layouts shade the same.
    #[inline(always)]
    pub fn vertices(&self, hit: &Hit) -> [Vec3A; 3] {
        if self.instanced.is_none() {
            return *self.bvh.vertices(hit);
        }
        let (instance, face) = self.locate(hit.triangle);
        match self.storage[instance] {
            Storage::Flat => *self.bvh.vertices(hit),
            Storage::Shared { .. } => {
                let inst = &self.instances[instance];
                let m = inst.world_from_object;
                inst.mesh.faces[face].map(|i| {
                    let p = inst.mesh.positions[i as usize].as_dvec3();
                    to_f32((m.transform_point3(p) - self.origin) * self.scale)
                })
            }
        }
    }

    /// True when anything can be hit inside the pyramid from `origin` through `corners`
    /// (see `Bvh::may_hit_frustum`), over the whole scene's bounds. Conservative.
    pub fn may_hit_frustum(&self, origin: Vec3A, corners: [Vec3A; 4], forward: Vec3A) -> bool {
        self.bvh.may_hit_frustum(origin, corners, forward)
            || self.instanced.as_ref().is_some_and(|i| {
                i.bounds()
                    .is_some_and(|b| Bvh::box_may_hit_frustum(b, origin, corners, forward))
            })
    }

    /// The render-space box of everything that can be hit (`None` for an empty scene).
    pub fn bounds(&self) -> Option<(Vec3A, Vec3A)> {
        let flat = self.bvh.bounds();
        let shared = self.instanced.as_ref().and_then(|i| i.bounds());
        match (flat, shared) {
            (Some(a), Some(b)) => Some((a.min.min(b.min), a.max.max(b.max))),
            (a, b) => a.or(b).map(|b| (b.min, b.max)),
        }
    }

    /// True when anything can be hit by rays along `direction` from the quadrilateral of
    /// `origins` (see `Bvh::box_may_hit_prism`), over the whole scene's bounds. Conservative.
    pub fn may_hit_prism(&self, origins: [Vec3A; 4], direction: Vec3A) -> bool {
        let hit = |b| Bvh::box_may_hit_prism(b, origins, direction);
        self.bvh.bounds().is_some_and(hit)
            || self
                .instanced
                .as_ref()
                .is_some_and(|i| i.bounds().is_some_and(hit))
    }

    /// World position of the render-space origin (the centre of the geometry's bounds).
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// Render-space length of one world unit (a power of two).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// A world-space point in render space (`(p - origin) * scale`, in f64); cameras and
    /// lights are given to the renderer in render space.
    pub fn to_render_space(&self, p: [f64; 3]) -> [f64; 3] {
        ((DVec3::from_array(p) - self.origin) * self.scale).to_array()
    }

    /// World attenuation coefficients `(a, b, c)` for render-space distances `r' = r scale`:
    /// `a + b r + c r^2 = a + (b / scale) r' + (c / scale^2) r'^2`.
    pub fn attenuation_to_render_space(&self, [a, b, c]: [f64; 3]) -> [f64; 3] {
        [a, b / self.scale, c / (self.scale * self.scale)]
    }

    /// True when some instance has vertex normals (smooth shading).
    pub fn has_normals(&self) -> bool {
        self.instances.iter().any(|i| i.mesh.normals.is_some())
    }

    /// Number of instances.
    pub fn instance_count(&self) -> usize {
        self.instances.len()
    }

    /// Total triangles over all instances (including zero-area ones the BVH leaves out).
    pub fn triangle_count(&self) -> usize {
        *self.first_triangle.last().unwrap_or(&0) as usize
    }

    /// Triangles stored in the BVHs: a shared mesh's once however many instances place it
    /// (zero-area triangles excluded).
    pub fn stored_triangle_count(&self) -> usize {
        self.bvh.triangle_count() + self.instanced.as_ref().map_or(0, Instanced::triangle_count)
    }

    /// Number of meshes stored once for several instances.
    pub fn shared_mesh_count(&self) -> usize {
        self.instanced.as_ref().map_or(0, Instanced::mesh_count)
    }

    /// `(instance, face within its mesh)` of a triangle index in the scene's numbering.
    #[inline(always)]
    pub fn locate(&self, triangle: u32) -> (usize, usize) {
        let instance = self.first_triangle.partition_point(|&f| f <= triangle) - 1;
        (
            instance,
            (triangle - self.first_triangle[instance]) as usize,
        )
    }

    /// The interpolated unit shading normal at a hit, if the instance has usable vertex normals.
    #[inline(always)]
    pub fn shading_normal(&self, instance: usize, face: usize, hit: &Hit) -> Option<Vec3A> {
        let [n0, n1, n2] = self.vertex_normals(instance, face)?;
        let w0 = 1.0 - hit.u - hit.v;
        let n = w0 * n0 + hit.u * n1 + hit.v * n2;
        let len2 = n.length_squared();
        // Opposite normals at the vertices can cancel; below this the direction means nothing.
        if len2 > 1e-12 {
            Some(n / len2.sqrt())
        } else {
            None
        }
    }

    /// The mesh `instance` places (its texture coordinates and colours are read per hit).
    #[inline(always)]
    pub fn mesh(&self, instance: usize) -> &Mesh {
        &self.instances[instance].mesh
    }

    /// True when some instance's mesh has vertex colours.
    pub fn has_colors(&self) -> bool {
        self.instances.iter().any(|i| i.mesh.colors.is_some())
    }

    /// The render-space vertex normals of a face (unit, or zero where unusable), if the
    /// instance has vertex normals; `shading_normal` interpolates them.
    #[inline(always)]
    pub fn vertex_normals(&self, instance: usize, face: usize) -> Option<[Vec3A; 3]> {
        let mesh = &self.instances[instance].mesh;
        let f = mesh.faces[face];
        match (&self.normals[instance], &self.storage[instance]) {
            (Some(ns), _) => Some(f.map(|i| ns[i as usize])),
            // A shared mesh's normals are placed per hit, as flattening places them.
            (None, Storage::Shared { normal_from_object }) => {
                let ns = mesh.normals.as_ref()?;
                Some(f.map(|i| unit_or_zero(*normal_from_object * ns[i as usize].as_dvec3())))
            }
            (None, Storage::Flat) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat4;

    use crate::scene::instance::check_transform;

    use crate::accel::triangle::new_ray;
    use crate::accel::triangle::tests::{brute_force, Rng};

    /// Seeded rays from around the bounds toward points inside them; BVH == brute force.
    fn check_against_brute_force(g: &Geometry, tris: &[[Vec3A; 3]], rays: usize) {
        let (lo, hi) = tris
            .iter()
            .flatten()
            .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let (centre, extent) = ((lo + hi) * 0.5, hi - lo);
        let mut rng = Rng(0x2545f4914f6cdd1d);
        let mut hits = 0;
        for _ in 0..rays {
            let mut r3 = || Vec3A::new(rng.f32(), rng.f32(), rng.f32()) - 0.5;
            let o = centre + r3() * extent * 3.0;
            let target = centre + r3() * extent;
            let ray = new_ray(o, (target - o).normalize(), 0.0, f32::INFINITY);
            let got = g.closest_hit(&ray).map(|h| (h.t, h.triangle));
            let want = brute_force(tris, &ray);
            if g.flat_bvh().is_some() {
                assert_eq!(got, want, "{ray:?}");
            } else {
                // Shared meshes are tested in their own space: the same triangle, t to rounding.
                assert_eq!(got.map(|h| h.1), want.map(|h| h.1), "{ray:?}");
                if let (Some(a), Some(b)) = (got, want) {
                    assert!((a.0 - b.0).abs() <= 1e-5 * b.0.max(1.0), "{a:?} {b:?}");
                }
            }
            hits += usize::from(got.is_some());
        }
        assert!(
            hits > rays / 4,
            "too few rays hit ({hits} of {rays}) to test anything"
        );
    }

    fn flat(g: &Geometry, insts: &[Instance]) -> Vec<[Vec3A; 3]> {
        let (origin, scale) = (g.origin(), g.scale());
        insts
            .iter()
            .flat_map(|i| {
                let m = i.world_from_object;
                let w = move |k: u32| {
                    to_f32(
                        (m.transform_point3(i.mesh.positions[k as usize].as_dvec3()) - origin)
                            * scale,
                    )
                };
                i.mesh
                    .faces
                    .iter()
                    .map(move |f| [w(f[0]), w(f[1]), w(f[2])])
            })
            .collect()
    }

    #[test]
    fn bvh_equals_brute_force_on_the_spot_mesh() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("python/phongtrace/data/spot.obj");
        let loaded = crate::scene::obj::load(&path).unwrap();
        let mesh = Arc::new(loaded.meshes.into_iter().next().unwrap().mesh);
        assert_eq!(mesh.triangle_count(), 5856);
        let placed = check_transform([
            [2.0, 0.0, 0.0, 1.0],
            [0.0, 1.0, 0.5, 0.0],
            [0.0, 0.0, 0.5, -3.0],
            [0.0, 0.0, 0.0, 1.0],
        ])
        .unwrap();
        let insts = vec![
            Instance {
                mesh: mesh.clone(),
                world_from_object: DMat4::IDENTITY,
            },
            Instance {
                mesh,
                world_from_object: placed,
            },
        ];
        for quality in [
            BuildQuality::Fastest,
            BuildQuality::Fast,
            BuildQuality::VerySlow,
        ] {
            for g in [
                Geometry::build(&insts, quality).unwrap(),
                Geometry::build_flat(&insts, quality).unwrap(),
            ] {
                // Single rays as packets of one, then through the CWBVHs built on demand
                // (fewer rays: the brute force dominates a debug run).
                let tris = flat(&g, &insts);
                check_against_brute_force(&g, &tris, 2000);
                g.single_rays();
                check_against_brute_force(&g, &tris, 400);
            }
        }
    }

    #[test]
    fn bvh_equals_brute_force_on_a_generated_torus() {
        // A torus of 64 x 32 quads (4,096 triangles), major radius 1, minor 0.3.
        let (nu, nv) = (64usize, 32usize);
        let mut v = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                let (a, b) = (
                    i as f32 / nu as f32 * std::f32::consts::TAU,
                    j as f32 / nv as f32 * std::f32::consts::TAU,
                );
                let r = 1.0 + 0.3 * b.cos();
                v.extend([r * a.cos(), 0.3 * b.sin(), r * a.sin()]);
            }
        }
        let mut f = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                let k = |i: usize, j: usize| ((i % nu) * nv + j % nv) as i64;
                f.extend([
                    k(i, j),
                    k(i + 1, j),
                    k(i + 1, j + 1),
                    k(i, j),
                    k(i + 1, j + 1),
                    k(i, j + 1),
                ]);
            }
        }
        let mesh = Arc::new(Mesh::new(&v, &f, None).unwrap());
        let insts = vec![Instance {
            mesh,
            world_from_object: DMat4::IDENTITY,
        }];
        let g = Geometry::build(&insts, BuildQuality::Fast).unwrap();
        check_against_brute_force(&g, &flat(&g, &insts), 3000);
    }

    #[test]
    fn locates_faces_across_instances_and_scales_normals() {
        let v = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let n = [1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let mesh = Arc::new(Mesh::new(&v, &[0, 1, 2], Some(&n)).unwrap());
        // Non-uniform scale: x by 2. The normal (1, 0, 1) becomes (1/2, 0, 1) before renormalising.
        let scale = check_transform([
            [2.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 5.0],
            [0.0, 0.0, 0.0, 1.0],
        ])
        .unwrap();
        let insts = vec![
            Instance {
                mesh: mesh.clone(),
                world_from_object: DMat4::IDENTITY,
            },
            Instance {
                mesh,
                world_from_object: scale,
            },
        ];
        let g = Geometry::build(&insts, BuildQuality::Fast).unwrap();
        assert_eq!(g.triangle_count(), 2);
        assert_eq!(g.locate(0), (0, 0));
        assert_eq!(g.locate(1), (1, 0));
        let o = g.to_render_space([0.4, 0.2, 10.0]).map(|c| c as f32);
        let ray = new_ray(Vec3A::from_array(o), -Vec3A::Z, 0.0, f32::INFINITY);
        let hit = g.closest_hit(&ray).unwrap();
        assert_eq!(g.locate(hit.triangle), (1, 0));
        assert!(
            (f64::from(hit.t) - 5.0 * g.scale()).abs() < 1e-6 && (hit.u - 0.2).abs() < 1e-6,
            "{hit:?}"
        );
        let ns = g.shading_normal(1, 0, &hit).unwrap();
        let want = Vec3A::new(0.5, 0.0, 1.0).normalize();
        assert!((ns - want).length() < 1e-6, "{ns:?}");
    }
}
