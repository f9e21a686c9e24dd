//! `precision="f64"`: the exact reference mode, every step of a render in double precision.
//!
//! The fast path stores triangles, lights and materials in f32 and traces a compressed f32 BVH;
//! this module holds the double-precision geometry and traversal used to measure what f32 costs
//! in accuracy (`pt.accuracy_report`): instance transforms applied to the (f32) mesh vertices in
//! f64, the same render space (world minus the bounds centre, times a power of two, both
//! exact), a plain BVH2 with f64 boxes (object-median splits; build speed and tree quality
//! matter little here) and the watertight Woop-Benthin-Wald test in f64. The traversal is its
//! own, so an error in the fast trees cannot hide in the reference. Shading is the one model,
//! `shade::model` over f64, with the fast path's guards and sample positions, so the two paths
//! differ only by rounding. Per-term outputs and adaptive sampling are not part of this mode.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use crate::accel::geometry::Instance;
use crate::error::{Error, Result};
use crate::num::real::V3;
use crate::render::plan::Outputs;
use crate::render::sample::{self, Sampler};
use crate::render::Progress;
use crate::scene::camera::{plane_point, Pinhole};
use crate::scene::mesh::Mesh;
use crate::shade::model::{self, Coefficients, Occluder, Reach, ShadingPoint};
use crate::shade::point::Surface;

/// Triangles per BVH leaf, at most.
const LEAF: usize = 4;

/// A BVH2 node: a box and either two children (`count == 0`, at `first` and `first + 1`) or
/// `count` triangles from `first` in leaf order.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    first: u32,
    count: u32,
}

/// Every instance's triangles in f64 render space, with their BVH.
pub struct PreciseGeometry {
    /// Triangles in leaf order.
    tris: Vec<[DVec3; 3]>,
    /// Flattened index (`first_triangle[instance] + face`) of each entry of `tris`.
    ids: Vec<u32>,
    nodes: Vec<Node>,
    first_triangle: Vec<u32>,
    /// Faces of each instance's mesh.
    meshes: Vec<Arc<Mesh>>,
    /// Per instance: unit vertex normals in world directions (zero where unusable).
    normals: Vec<Option<Vec<DVec3>>>,
    /// Render-space length of one world unit.
    scale: f64,
}

/// A ray in f64 render space; `dir` is unit length.
#[derive(Clone, Copy, Debug)]
struct Ray64 {
    origin: DVec3,
    dir: DVec3,
    tmax: f64,
}

/// A closest hit: distance, barycentrics of vertices 1 and 2, leaf slot.
#[derive(Clone, Copy, Debug)]
struct Hit64 {
    t: f64,
    u: f64,
    v: f64,
    slot: usize,
}

impl PreciseGeometry {
    /// Flattens `instances` in f64 into the render space given by `origin` and `scale` (those of
    /// the fast path's `Geometry`, so depths and ids line up) and builds the BVH.
    pub fn build(instances: &[Instance], origin: DVec3, scale: f64) -> Self {
        let mut tris = Vec::new();
        let mut first_triangle = Vec::with_capacity(instances.len() + 1);
        let mut normals = Vec::with_capacity(instances.len());
        for inst in instances {
            first_triangle.push(tris.len() as u32);
            let m = inst.world_from_object;
            let local: Vec<DVec3> = inst
                .mesh
                .positions
                .iter()
                .map(|p| (m.transform_point3(p.as_dvec3()) - origin) * scale)
                .collect();
            tris.extend(inst.mesh.faces.iter().map(|f| f.map(|i| local[i as usize])));
            let normal_from_object = DMat3::from_mat4(m).inverse().transpose();
            normals.push(inst.mesh.normals.as_ref().map(|ns| {
                ns.iter()
                    .map(|n| {
                        let w = normal_from_object * n.as_dvec3();
                        let len = w.length();
                        if len.is_finite() && len > 0.0 {
                            w / len
                        } else {
                            DVec3::ZERO
                        }
                    })
                    .collect()
            }));
        }
        first_triangle.push(tris.len() as u32);
        let mut order: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| {
                let [a, b, c] = tris[i as usize];
                (b - a).cross(c - a) != DVec3::ZERO
            })
            .collect();
        let mut nodes = Vec::new();
        if !order.is_empty() {
            let centroids: Vec<DVec3> = tris.iter().map(|t| (t[0] + t[1] + t[2]) / 3.0).collect();
            nodes.push(Node {
                lo: DVec3::ZERO,
                hi: DVec3::ZERO,
                first: 0,
                count: 0,
            });
            build_node(&mut nodes, 0, &tris, &centroids, &mut order, 0);
        }
        PreciseGeometry {
            tris: order.iter().map(|&i| tris[i as usize]).collect(),
            ids: order,
            nodes,
            first_triangle,
            meshes: instances.iter().map(|i| i.mesh.clone()).collect(),
            normals,
            scale,
        }
    }

    /// `(instance, face)` of a flattened triangle index.
    fn locate(&self, triangle: u32) -> (usize, usize) {
        let instance = self.first_triangle.partition_point(|&f| f <= triangle) - 1;
        (
            instance,
            (triangle - self.first_triangle[instance]) as usize,
        )
    }

    /// The closest hit in `(0, ray.tmax)`; equal distances go to the smaller triangle index.
    fn closest_hit(&self, ray: &Ray64) -> Option<Hit64> {
        self.traverse(ray, false)
    }

    /// True when anything lies along `ray` in `(0, ray.tmax)`.
    fn occluded(&self, ray: &Ray64) -> bool {
        self.traverse(ray, true).is_some()
    }

    fn traverse(&self, ray: &Ray64, any: bool) -> Option<Hit64> {
        if self.nodes.is_empty() {
            return None;
        }
        let shear = Shear::new(ray.dir);
        let inv = DVec3::ONE / ray.dir;
        let mut best: Option<Hit64> = None;
        let mut tmax = ray.tmax;
        let mut stack = [0u32; 128];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if !slab(node, ray.origin, inv, tmax) {
                continue;
            }
            if node.count == 0 {
                stack[top] = node.first;
                stack[top + 1] = node.first + 1;
                top += 2;
                continue;
            }
            for slot in node.first as usize..(node.first + node.count) as usize {
                let Some((t, u, v)) = intersect(ray, &shear, &self.tris[slot]) else {
                    continue;
                };
                let closer = match best {
                    None => t <= tmax,
                    Some(b) => t < b.t || (t == b.t && self.ids[slot] < self.ids[b.slot]),
                };
                if closer {
                    best = Some(Hit64 { t, u, v, slot });
                    tmax = t;
                    if any {
                        return best;
                    }
                }
            }
        }
        best
    }
}

/// Recursive object-median build of the subtree at `nodes[index]` over `order`, whose entries
/// start at leaf slot `offset`.
fn build_node(
    nodes: &mut Vec<Node>,
    index: usize,
    tris: &[[DVec3; 3]],
    centroids: &[DVec3],
    order: &mut [u32],
    offset: usize,
) {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let (mut clo, mut chi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for &i in order.iter() {
        for v in tris[i as usize] {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        clo = clo.min(centroids[i as usize]);
        chi = chi.max(centroids[i as usize]);
    }
    let extent = chi - clo;
    if order.len() <= LEAF || extent.max_element() == 0.0 {
        nodes[index] = Node {
            lo,
            hi,
            first: offset as u32,
            count: order.len() as u32,
        };
        return;
    }
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
    });
    let first = nodes.len();
    let empty = nodes[index];
    nodes.push(empty);
    nodes.push(empty);
    nodes[index] = Node {
        lo,
        hi,
        first: first as u32,
        count: 0,
    };
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, first, tris, centroids, left, offset);
    build_node(nodes, first + 1, tris, centroids, right, offset + mid);
}

/// Ray/box overlap in `[0, tmax]`, with the far distance widened by `1 + 2 gamma(3)` so rounding
/// never culls a box the ray touches (Ize 2013, "Robust BVH Ray Traversal").
#[inline(always)]
fn slab(node: &Node, origin: DVec3, inv: DVec3, tmax: f64) -> bool {
    const WIDEN: f64 = 1.0 + 2.0 * (3.0 * f64::EPSILON * 0.5) / (1.0 - 3.0 * f64::EPSILON * 0.5);
    let a = (node.lo - origin) * inv;
    let b = (node.hi - origin) * inv;
    // NaN (0 * inf, a ray in a box's plane) drops out of min/max, keeping the test conservative.
    let near = a.min(b).max_element().max(0.0);
    let far = a.max(b).min_element().min(tmax) * WIDEN;
    near <= far
}

/// Per-ray constants of the watertight test (see `bvh.rs`), in f64.
struct Shear {
    k: [usize; 3],
    s: DVec3,
}

impl Shear {
    fn new(d: DVec3) -> Self {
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
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        Shear {
            k: [kx, ky, kz],
            s: DVec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]),
        }
    }
}

/// Watertight ray/triangle test in f64: `(t, u, v)` for `t` in `(0, tmax]`.
fn intersect(ray: &Ray64, sh: &Shear, tri: &[DVec3; 3]) -> Option<(f64, f64, f64)> {
    let [kx, ky, kz] = sh.k;
    let rel = tri.map(|p| p - ray.origin);
    let xy = rel.map(|p| (p[kx] - sh.s.x * p[kz], p[ky] - sh.s.y * p[kz]));
    let [(ax, ay), (bx, by), (cx, cy)] = xy;
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t = sh.s.z * (u * rel[0][kz] + v * rel[1][kz] + w * rel[2][kz]) / det;
    if !(t > 0.0 && t <= ray.tmax) {
        return None;
    }
    Some((t, v / det, w / det))
}

/// A material in f64 (as the user gave it).
#[derive(Clone, Copy, Debug)]
pub struct MaterialF64 {
    /// `ke`.
    pub emissive: DVec3,
    /// `ka`.
    pub ambient: DVec3,
    /// `kd`.
    pub diffuse: DVec3,
    /// `ks`.
    pub specular: DVec3,
    /// `ns`.
    pub shininess: f64,
    /// Phong `(R.V)^ns` instead of Blinn `(N.H)^ns`.
    pub phong: bool,
    /// `kr`.
    pub reflectivity: DVec3,
}

/// A light in f64 render space (validated by the fast path's `Light` constructors first).
#[derive(Clone, Copy, Debug)]
pub enum LightF64 {
    /// `Ia` contribution.
    Ambient {
        /// Intensity.
        intensity: DVec3,
    },
    /// Light from `-to_light` at infinity.
    Directional {
        /// Unit vector toward the light.
        to_light: DVec3,
        /// Intensity.
        intensity: DVec3,
        /// Trace occlusion rays.
        shadows: bool,
    },
    /// Point or spot light (`cos_cutoff` -1 and `exponent` 0 for a point light).
    Local {
        /// Render-space position.
        position: DVec3,
        /// Unit spot axis (the way light travels).
        axis: DVec3,
        /// Intensity.
        intensity: DVec3,
        /// Render-space `(a, b, c)`.
        attenuation: DVec3,
        /// Cosine of the cutoff angle.
        cos_cutoff: f64,
        /// Spot exponent.
        exponent: f64,
        /// Is a spot light.
        spot: bool,
        /// Trace occlusion rays.
        shadows: bool,
    },
}

/// Everything a double-precision render needs besides the geometry.
pub struct PrecisePlan {
    /// Requested outputs (no per-term outputs).
    pub outputs: Outputs,
    /// The camera in render space (the fast path's basis, unrounded).
    pub camera: Pinhole,
    /// Samples per pixel, their placement and seed.
    pub spp: u32,
    /// Sample placement.
    pub sampler: Sampler,
    /// Seed.
    pub seed: u64,
    /// Mirror bounces.
    pub max_depth: u32,
    /// Lights in scene order.
    pub lights: Vec<LightF64>,
    /// Material per instance.
    pub materials: Vec<MaterialF64>,
    /// Background colour.
    pub background: DVec3,
}

/// Outputs of a double-precision render (unrequested ones empty).
#[derive(Debug, Default)]
pub struct PreciseFrame {
    /// `3 W H` linear RGB.
    pub color: Vec<f64>,
    /// `W H` world distances, infinite on a miss.
    pub depth: Vec<f64>,
    /// `3 W H` unit shading normals, zero on a miss.
    pub normal: Vec<f64>,
    /// `W H` instance ids, -1 on a miss.
    pub instance_id: Vec<i32>,
    /// `W H` face indices, -1 on a miss.
    pub primitive_id: Vec<i32>,
    /// `W H` samples per pixel.
    pub sample_count: Vec<i32>,
    /// Camera, shadow and reflection rays traced.
    pub rays: [u64; 3],
}

/// Per-thread counts of shadow and reflection rays.
#[derive(Default)]
struct Counts {
    shadow: u64,
    reflection: u64,
}

impl PreciseGeometry {
    /// Resolves a hit into a shading point (`model::shading_point`, the fast path's rule).
    fn surface(&self, ray: &Ray64, hit: &Hit64) -> Surface<f64> {
        let tri = self.tris[hit.slot].map(V3::from);
        let (instance, face) = self.locate(self.ids[hit.slot]);
        let smooth = self.normals[instance].as_ref().map(|ns| {
            let f = self.meshes[instance].faces[face];
            (f.map(|i| V3::from(ns[i as usize])), true)
        });
        Surface {
            at: model::shading_point(tri, hit.u, hit.v, ray.dir.into(), smooth),
            instance,
            face,
        }
    }
}

/// Moves `p` off its surface along `n`: 2^-32 of the render space's unit radius (about 250x the
/// f64 rounding of a hit point there; the fast path's f32 offset is the same idea at 2^-16).
fn offset(p: DVec3, n: DVec3) -> DVec3 {
    p + n * (p.abs().max_element().max(1.0) * (1.0 / 4_294_967_296.0))
}

/// What `point` receives from `light` (`None` for ambient lights), and whether the light casts
/// shadows: `model::reach` for the f64 light descriptions.
fn reach(light: &LightF64, point: V3<f64>) -> Option<(Reach<f64>, bool)> {
    match *light {
        LightF64::Ambient { .. } => None,
        LightF64::Directional {
            to_light,
            intensity,
            shadows,
        } => Some((
            Reach {
                to_light: to_light.into(),
                intensity: intensity.into(),
                distance: f64::INFINITY,
                valid: true,
            },
            shadows,
        )),
        LightF64::Local {
            position,
            axis,
            intensity,
            attenuation,
            cos_cutoff,
            exponent,
            spot,
            shadows,
        } => {
            let (to_light, r, mut f, mut valid) =
                model::toward(position.into(), point, attenuation.to_array(), true);
            if spot {
                let (fspot, inside) =
                    model::spot_falloff(to_light, axis.into(), cos_cutoff, exponent, valid);
                f *= fspot;
                valid = inside;
            }
            let intensity = V3::from(intensity).scale(f).min(f64::MAX);
            Some((
                Reach {
                    to_light,
                    intensity,
                    distance: r,
                    valid,
                },
                shadows,
            ))
        }
    }
}

struct Shader<'a> {
    geometry: &'a PreciseGeometry,
    plan: &'a PrecisePlan,
    /// `Ia`, the sum of the ambient lights.
    ambient: V3<f64>,
}

/// Shadow queries in f64: one occlusion ray per lit point.
struct Shadows<'a> {
    geometry: &'a PreciseGeometry,
    counts: &'a mut Counts,
}

impl Occluder<f64> for Shadows<'_> {
    fn unoccluded(&mut self, p: &ShadingPoint<f64>, reach: &Reach<f64>, lit: u32) -> u32 {
        self.counts.shadow += 1;
        let (side, tmax) = model::shadow_ray(p.geometric, reach.to_light, reach.distance);
        let shadow = Ray64 {
            origin: offset(p.point.into(), side.into()),
            dir: reach.to_light.into(),
            tmax,
        };
        if self.geometry.occluded(&shadow) {
            0
        } else {
            lit
        }
    }
}

impl Shader<'_> {
    fn shade(
        &self,
        ray: &Ray64,
        hit: &Hit64,
        depth: u32,
        counts: &mut Counts,
    ) -> (DVec3, Surface<f64>) {
        let s = self.geometry.surface(ray, hit);
        let plan = self.plan;
        let m = &plan.materials[s.instance];
        let c = Coefficients {
            diffuse: m.diffuse.into(),
            specular: m.specular.into(),
            shininess: m.shininess,
            phong: u32::from(m.phong),
            glossy: u32::from(m.specular.max_element() > 0.0),
        };
        let mut color = model::base(m.emissive.into(), m.ambient.into(), self.ambient);
        let mut shadows = Shadows {
            geometry: self.geometry,
            counts,
        };
        for light in &plan.lights {
            let Some((reach, cast)) = reach(light, s.at.point) else {
                continue;
            };
            if let Some(t) = model::light_term(true, cast, &s.at, &c, &reach, &mut shadows) {
                color = color.add(t.sum());
            }
        }
        let counts = shadows.counts;
        let mut color = model::saturate(color);
        if m.reflectivity.max_element() > 0.0 && plan.max_depth > 0 {
            let reflected = if depth < plan.max_depth {
                counts.reflection += 1;
                let mirror = Ray64 {
                    origin: offset(s.at.point.into(), s.at.geometric.into()),
                    dir: model::mirror_ray(&s.at).into(),
                    tmax: f64::INFINITY,
                };
                match self.geometry.closest_hit(&mirror) {
                    Some(h) => self.shade(&mirror, &h, depth + 1, counts).0,
                    None => plan.background,
                }
            } else {
                plan.background
            };
            color = model::mirror_blend(color, reflected.into(), m.reflectivity.into());
        }
        (color.into(), s)
    }
}

/// Renders in double precision, rows in parallel on the current rayon pool;
/// `Err(Cancelled)` if `progress.cancel` was set.
pub fn render(
    geometry: &PreciseGeometry,
    plan: &PrecisePlan,
    progress: &Progress,
) -> Result<PreciseFrame> {
    let (w, h) = (plan.camera.width as usize, plan.camera.height as usize);
    let o = &plan.outputs;
    let take = |on: bool, len: usize| if on { len } else { 0 };
    let mut frame = PreciseFrame {
        color: vec![0.0; take(o.color, 3 * w * h)],
        depth: vec![f64::INFINITY; take(o.depth, w * h)],
        normal: vec![0.0; take(o.normal, 3 * w * h)],
        instance_id: vec![-1; take(o.instance_id, w * h)],
        primitive_id: vec![-1; take(o.primitive_id, w * h)],
        sample_count: vec![plan.spp as i32; take(o.sample_count, w * h)],
        rays: [0; 3],
    };
    let ambient = plan.lights.iter().fold(V3([0.0; 3]), |ia, l| match l {
        LightF64::Ambient { intensity } => ia.add((*intensity).into()),
        _ => ia,
    });
    let shader = Shader {
        geometry,
        plan,
        ambient,
    };
    let aux = o.any_auxiliary();
    let c = &plan.camera;
    let ray = |x: f64, y: f64| Ray64 {
        origin: c.eye,
        dir: plane_point(c.top_left.into(), c.du.into(), c.dv.into(), x, y)
            .normalize()
            .into(),
        tmax: f64::INFINITY,
    };
    let rows: Vec<[u64; 3]> = (0..h)
        .into_par_iter()
        .map(|row| {
            let mut counts = Counts::default();
            let mut out = Vec::with_capacity(if o.color { 3 * w } else { 0 });
            let mut auxes = Vec::with_capacity(if aux { w } else { 0 });
            if progress.cancel.load(Ordering::Relaxed) {
                return ([0; 3], out, auxes);
            }
            for col in 0..w {
                if o.color {
                    let mut sum = DVec3::ZERO;
                    for s in 0..plan.spp {
                        let p = sample::pattern(plan.seed, (row * w + col) as u64);
                        let (dx, dy) = sample::sampled_offset(plan.sampler, s, plan.spp, p);
                        let r = ray(col as f64 + f64::from(dx), row as f64 + f64::from(dy));
                        sum += match geometry.closest_hit(&r) {
                            Some(hit) => shader.shade(&r, &hit, 0, &mut counts).0,
                            None => plan.background,
                        };
                    }
                    out.extend((sum / f64::from(plan.spp)).to_array());
                }
                if aux {
                    let r = ray(col as f64 + 0.5, row as f64 + 0.5);
                    auxes.push(
                        geometry
                            .closest_hit(&r)
                            .map(|hit| (hit, geometry.surface(&r, &hit))),
                    );
                }
            }
            progress.rows_done.fetch_add(1, Ordering::Relaxed);
            let camera = u64::from(o.color) * w as u64 * u64::from(plan.spp) + auxes.len() as u64;
            ([camera, counts.shadow, counts.reflection], out, auxes)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .enumerate()
        .map(|(row, (rays, out, auxes))| {
            if o.color && !out.is_empty() {
                frame.color[3 * row * w..3 * (row + 1) * w].copy_from_slice(&out);
            }
            for (col, found) in auxes.into_iter().enumerate() {
                let Some((hit, s)) = found else { continue };
                let p = row * w + col;
                if o.depth {
                    frame.depth[p] = hit.t / geometry.scale;
                }
                if o.normal {
                    frame.normal[3 * p..3 * p + 3].copy_from_slice(&s.at.normal.0);
                }
                if o.instance_id {
                    frame.instance_id[p] = s.instance as i32;
                }
                if o.primitive_id {
                    frame.primitive_id[p] = s.face as i32;
                }
            }
            rays
        })
        .collect();
    if progress.cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    for r in rows {
        for (total, n) in frame.rays.iter_mut().zip(r) {
            *total += n;
        }
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    use glam::{DMat4, Vec3};

    use crate::accel::triangle::tests::Rng;

    /// Random triangles in a unit box, as one instance placed far away by a transform.
    fn soup(n: usize, rng: &mut Rng) -> Instance {
        let mut positions = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(rng.f32(), rng.f32(), rng.f32());
            for _ in 0..3 {
                positions.push(c + 0.1 * Vec3::new(rng.f32(), rng.f32(), rng.f32()));
            }
        }
        let faces = (0..n as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        Instance {
            mesh: Arc::new(Mesh {
                positions,
                faces,
                normals: None,
            }),
            world_from_object: DMat4::from_translation(DVec3::new(1e5, -3e4, 7.0)),
        }
    }

    #[test]
    fn bvh_finds_the_brute_force_closest_hit() {
        let mut rng = Rng(0x9e3779b97f4a7c15);
        let inst = soup(500, &mut rng);
        let origin = DVec3::new(1e5 + 0.5, -3e4 + 0.5, 7.5);
        let g = PreciseGeometry::build(&[inst], origin, 2.0);
        let mut hits = 0;
        for _ in 0..2000 {
            let r3 = |rng: &mut Rng| {
                DVec3::new(rng.f32().into(), rng.f32().into(), rng.f32().into()) - 0.5
            };
            let o = r3(&mut rng) * 4.0;
            let ray = Ray64 {
                origin: o,
                dir: (r3(&mut rng) - o).normalize(),
                tmax: f64::INFINITY,
            };
            let shear = Shear::new(ray.dir);
            let brute = (0..g.tris.len())
                .filter_map(|s| intersect(&ray, &shear, &g.tris[s]).map(|(t, ..)| (t, g.ids[s])))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let found = g.closest_hit(&ray).map(|h| (h.t, g.ids[h.slot]));
            assert_eq!(found, brute);
            assert_eq!(g.occluded(&ray), brute.is_some());
            hits += usize::from(brute.is_some());
        }
        assert!(hits > 200, "{hits} hits");
    }

    #[test]
    fn empty_and_degenerate_geometry_is_never_hit() {
        let flat = Instance {
            mesh: Arc::new(Mesh {
                positions: vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
                faces: vec![[0, 1, 2]],
                normals: None,
            }),
            world_from_object: DMat4::IDENTITY,
        };
        let g = PreciseGeometry::build(&[flat], DVec3::ZERO, 1.0);
        let ray = Ray64 {
            origin: DVec3::new(0.5, 0.0, 1.0),
            dir: -DVec3::Z,
            tmax: f64::INFINITY,
        };
        assert!(g.closest_hit(&ray).is_none() && !g.occluded(&ray));
        assert!(PreciseGeometry::build(&[], DVec3::ZERO, 1.0)
            .closest_hit(&ray)
            .is_none());
    }

    #[test]
    fn lobe_power_guards_in_f64() {
        use crate::shade::model::lobe_power;
        assert_eq!(lobe_power(0.0, 0.0), 1.0);
        assert_eq!(lobe_power(-1e-7, 2.5), 0.0);
        assert_eq!(lobe_power(f64::NAN.max(0.3), 1.0), 0.3);
        assert_eq!(lobe_power(1e-200, 3.0), 0.0);
    }
}
