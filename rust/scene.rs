//! Turns scene descriptions into the immutable runtime geometry the renderer traces.
//!
//! Data flow: `Mesh` (object space, shared) + `world_from_object` per instance -> `Geometry`:
//! every instance's triangles transformed to world space in f64, then stored in f32 relative to
//! the centre of the geometry's bounds and scaled by a power of two ("render space", see
//! `Geometry::to_render_space`),
//! normals by the inverse transpose and renormalised, and one BVH over all of them. Triangles
//! are numbered instance by instance (`first_triangle[i] + face`). A `Geometry` is built once and
//! reused by every render until the meshes or transforms change; lights, materials and the
//! camera are not part of it.

use std::sync::Arc;

use glam::{DMat3, DMat4, DVec3, Vec3A};

use crate::bvh::{BuildQuality, Bvh, Hit};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// One placement of a mesh in the world.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The mesh, shared between instances.
    pub mesh: Arc<Mesh>,
    /// Affine object-to-world transform (column vectors: `p_world = M p_object`).
    pub world_from_object: DMat4,
}

/// Validates a row-major 4x4 matrix: finite, affine (last row `0 0 0 1`) and invertible.
pub fn check_transform(rows: [[f64; 4]; 4]) -> Result<DMat4> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    if !flat.iter().all(|x| x.is_finite()) {
        return Err(Error::value(
            "transform",
            format!("must be finite, got {rows:?}"),
        ));
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(Error::value(
            "transform",
            format!(
                "must be affine with last row [0, 0, 0, 1], got {:?}",
                rows[3]
            ),
        ));
    }
    let m = DMat4::from_cols_array_2d(&rows).transpose();
    let linear = DMat3::from_mat4(m);
    // Singular when the determinant is tiny relative to the scale of the matrix.
    let scale = linear.x_axis.length() * linear.y_axis.length() * linear.z_axis.length();
    let det = linear.determinant();
    if scale == 0.0 || det.abs() <= 1e-12 * scale {
        return Err(Error::value(
            "transform",
            format!("must be invertible, its 3x3 part has determinant {det:e}"),
        ));
    }
    Ok(m)
}

/// World-space triangles of every instance, their normals and the BVH over them.
pub struct Geometry {
    /// The BVH; `Hit::triangle` indexes the flattened triangles.
    pub bvh: Bvh,
    /// World position of render space's origin: every f32 position here is
    /// `(world - origin) * scale`.
    origin: DVec3,
    /// Power-of-two factor from world to render-space lengths.
    scale: f64,
    /// Index of each instance's first triangle, plus the total at the end.
    first_triangle: Vec<u32>,
    /// The instances as given (faces are read from their meshes).
    instances: Vec<Instance>,
    /// Per instance: world-space unit vertex normals (zero where a supplied normal is unusable).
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

impl Geometry {
    /// Flattens the instances into world space and builds the BVH.
    pub fn build(instances: &[Instance], quality: BuildQuality) -> Result<Self> {
        let total: usize = instances.iter().map(|i| i.mesh.triangle_count()).sum();
        if total > u32::MAX as usize / 2 {
            return Err(Error::value(
                "meshes",
                format!("at most {} triangles in all, got {total}", u32::MAX / 2),
            ));
        }
        // World positions in f64, and their bounds over the vertices faces use.
        let world: Vec<Vec<DVec3>> = instances
            .iter()
            .map(|inst| {
                let m = inst.world_from_object;
                inst.mesh
                    .positions
                    .iter()
                    .map(|p| m.transform_point3(p.as_dvec3()))
                    .collect()
            })
            .collect();
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for (inst, w) in instances.iter().zip(&world) {
            for &i in inst.mesh.faces.iter().flatten() {
                lo = lo.min(w[i as usize]);
                hi = hi.max(w[i as usize]);
            }
        }
        // Render space = (world - origin) * scale, origin at the centre of the bounds and scale a
        // power of two (exact in floating point) that brings the bounds' radius into (0.5, 1]:
        // f32 keeps its full precision for a model far from the world origin (CAD at 1e6), and
        // obvhs's fixed 1e-4 node epsilon stays small against the model (a model of 1e-4).
        let radius = if lo.x <= hi.x {
            (hi - lo).length() * 0.5
        } else {
            0.0
        };
        let scale = if radius > 0.0 && radius.is_finite() {
            (-radius.log2().ceil()).exp2()
        } else {
            1.0
        };
        let origin = if lo.x <= hi.x {
            (lo + hi) * 0.5
        } else {
            DVec3::ZERO
        };
        let mut tris = Vec::with_capacity(total);
        let mut first_triangle = Vec::with_capacity(instances.len() + 1);
        let mut normals = Vec::with_capacity(instances.len());
        for (inst, w) in instances.iter().zip(&world) {
            first_triangle.push(tris.len() as u32);
            let local: Vec<Vec3A> = w.iter().map(|&p| to_f32((p - origin) * scale)).collect();
            tris.extend(inst.mesh.faces.iter().map(|f| {
                [
                    local[f[0] as usize],
                    local[f[1] as usize],
                    local[f[2] as usize],
                ]
            }));
            // Normals transform by the inverse transpose of the linear part.
            let normal_from_object = DMat3::from_mat4(inst.world_from_object)
                .inverse()
                .transpose();
            normals.push(inst.mesh.normals.as_ref().map(|ns| {
                ns.iter()
                    .map(|n| unit_or_zero(normal_from_object * n.as_dvec3()))
                    .collect()
            }));
        }
        first_triangle.push(tris.len() as u32);
        let bvh = Bvh::build(&tris, quality);
        Ok(Geometry {
            bvh,
            origin,
            scale,
            first_triangle,
            instances: instances.to_vec(),
            normals,
        })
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
        self.normals.iter().any(Option::is_some)
    }

    /// Number of instances.
    pub fn instance_count(&self) -> usize {
        self.instances.len()
    }

    /// Total triangles over all instances (including zero-area ones the BVH leaves out).
    pub fn triangle_count(&self) -> usize {
        *self.first_triangle.last().unwrap_or(&0) as usize
    }

    /// `(instance, face within its mesh)` of a flattened triangle index.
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
        let ns = self.normals[instance].as_ref()?;
        let f = self.instances[instance].mesh.faces[face];
        let w0 = 1.0 - hit.u - hit.v;
        let n = w0 * ns[f[0] as usize] + hit.u * ns[f[1] as usize] + hit.v * ns[f[2] as usize];
        let len2 = n.length_squared();
        // Opposite normals at the vertices can cancel; below this the direction means nothing.
        if len2 > 1e-12 {
            Some(n / len2.sqrt())
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::bvh::new_ray;
    use crate::bvh::tests::{brute_force, Rng};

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
            let got = g.bvh.closest_hit(&ray).map(|h| (h.t, h.triangle));
            assert_eq!(got, brute_force(tris, &ray), "{ray:?}");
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
        let loaded = crate::obj::load(&path).unwrap();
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
            let g = Geometry::build(&insts, quality).unwrap();
            check_against_brute_force(&g, &flat(&g, &insts), 2000);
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
    fn transforms_are_validated() {
        let id = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        assert!(check_transform(id).is_ok());
        let mut singular = id;
        singular[2][2] = 0.0;
        assert!(check_transform(singular).is_err());
        let mut projective = id;
        projective[3][0] = 1.0;
        assert!(check_transform(projective).is_err());
        let mut nan = id;
        nan[0][3] = f64::NAN;
        assert!(check_transform(nan).is_err());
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
        let ray = crate::bvh::new_ray(Vec3A::from_array(o), -Vec3A::Z, 0.0, f32::INFINITY);
        let hit = g.bvh.closest_hit(&ray).unwrap();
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
