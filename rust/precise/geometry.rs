//! The double-precision geometry of `precision="f64"`: every instance's triangles in f64
//! render space, a plain BVH2 with f64 boxes (object-median splits; build speed and tree
//! quality matter little here) and the watertight Woop-Benthin-Wald test in f64. Its own
//! traversal, so an error in the fast trees cannot hide in the reference.

use std::sync::Arc;

use glam::{DMat3, DVec3};

use crate::scene::instance::Instance;
use crate::scene::mesh::Mesh;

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
    pub(crate) tris: Vec<[DVec3; 3]>,
    /// Flattened index (`first_triangle[instance] + face`) of each entry of `tris`.
    pub(crate) ids: Vec<u32>,
    nodes: Vec<Node>,
    pub(crate) first_triangle: Vec<u32>,
    /// Faces of each instance's mesh.
    pub(crate) meshes: Vec<Arc<Mesh>>,
    /// Per instance: unit vertex normals in world directions (zero where unusable).
    pub(crate) normals: Vec<Option<Vec<DVec3>>>,
    /// Render-space length of one world unit.
    pub(crate) scale: f64,
}

/// A ray in f64 render space; `dir` is unit length.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ray64 {
    pub(crate) origin: DVec3,
    pub(crate) dir: DVec3,
    pub(crate) tmax: f64,
}

/// A closest hit: distance, barycentrics of vertices 1 and 2, leaf slot.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit64 {
    pub(crate) t: f64,
    pub(crate) u: f64,
    pub(crate) v: f64,
    pub(crate) slot: usize,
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
    pub(crate) fn locate(&self, triangle: u32) -> (usize, usize) {
        let instance = self.first_triangle.partition_point(|&f| f <= triangle) - 1;
        (
            instance,
            (triangle - self.first_triangle[instance]) as usize,
        )
    }

    /// The closest hit in `(0, ray.tmax)`; equal distances go to the smaller triangle index.
    pub(crate) fn closest_hit(&self, ray: &Ray64) -> Option<Hit64> {
        self.traverse(ray, false)
    }

    /// True when anything lies along `ray` in `(0, ray.tmax)`.
    pub(crate) fn occluded(&self, ray: &Ray64) -> bool {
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
                uvs: None,
                colors: None,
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
                uvs: None,
                colors: None,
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
}
