//! The ray/triangle layer every traversal shares: `Hit`, the constructors of traced rays, the
//! watertight triangle test and the rules that make the closest hit deterministic.
//!
//! Data flow: the camera (`scene/camera.rs`) and the shading of secondary rays (`shade/`) make
//! rays with `new_ray` and `offset_origin`; the single-ray traversal (`bvh.rs`) and the packet
//! traversal (`packet.rs`, the same test in lanes) test triangles with `intersect` and keep
//! the best candidate with `closer`; `geometry.rs` repeats one test in render space for a
//! shared mesh's hit (`intersect_triangle`); the renderer reads the `Hit`. Nothing here knows
//! a tree, so the traversals depend on this file and not on each other.
//!
//! The triangle test is Woop, Benthin and Wald (2013), "Watertight Ray/Triangle Intersection"
//! (JCGT 2(1)): vertices are translated to the ray origin and sheared so the ray runs along +z;
//! the 2D edge functions U, V, W are recomputed in f64 when one is exactly 0, so a ray through a
//! shared edge or vertex hits at least one of the triangles around it. Barycentrics come out of
//! the same computation (`U, V, W / det`).
//!
//! The closest hit is deterministic: on an exact tie in `t` (a ray through an edge or vertex
//! shared by several triangles) the smaller input index wins (`closer`), and a traversal culls
//! nodes at a conservative bound past the best hit (`cull_bound`, with a slab test widened by
//! `ROBUST_FAR`) so that a tie is always found. The answer therefore depends neither on the
//! traversal order nor on the tree.

use glam::{DVec3, Vec3A};
use obvhs::ray::Ray;

use crate::num::lanes::Lanes;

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

/// A ray for the BVHs: use this, not `Ray::new`, for every ray that is traced.
///
/// obvhs inverts a `-0.0` direction component to `-1/eps` but picks the slab order with
/// `d < 0.0` (false for `-0.0`), so such a ray misses every box that is flat along that axis
/// (a single quad, a floor). Adding `+0.0` turns `-0.0` into `+0.0` and changes nothing else.
#[inline(always)]
pub fn new_ray(origin: Vec3A, direction: Vec3A, tmin: f32, tmax: f32) -> Ray {
    Ray::new(origin, direction + Vec3A::ZERO, tmin, tmax)
}

/// Below this magnitude `offset_origin` moves a coordinate by `FLOAT_SCALE n_i`, above it by
/// `INT_SCALE n_i` units in the last place.
const ORIGIN: f32 = 1.0 / 32.0;
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
const INT_SCALE: f32 = 256.0;

/// Origin for a secondary ray leaving a surface at `p` on the side of the unit normal `n`.
///
/// Wachter and Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
/// Gems, ch. 6): each coordinate moves by `256 n_i` units in the last place of its float (so the
/// offset grows with |p|, like the rounding error of `p`), and by `n_i / 65536` absolute near 0,
/// where ulps are too small to cover the error of the hit point. At |p| = 1 the offset is about
/// 3e-5; at 1e5 about 2; it scales with the magnitude of the coordinates, not the scene.
#[inline(always)]
pub fn offset_origin(p: Vec3A, n: Vec3A) -> Vec3A {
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

/// The origins, directions and inverse directions of eight rays of `new_ray` in lanes, each
/// `[x, y, z]`: the same operations (`+0.0` on the direction, obvhs's safe inverse), so the same
/// rays bit for bit (the caller adds the distances).
#[inline(always)]
pub(crate) fn new_rays<V: Lanes>(origin: [V; 3], direction: [V; 3]) -> [[V; 3]; 3] {
    let mut d = direction;
    let mut inv = direction;
    for k in 0..3 {
        d[k] = direction[k].add(V::splat(0.0));
        // obvhs's `safe_inverse`: `signum(x) / eps` where `|x| <= eps`, else `1 / x`.
        let sign = d[k].and(V::splat(-0.0)).or(V::splat(1.0));
        inv[k] = V::select(
            d[k].abs().le(V::splat(f32::EPSILON)),
            sign.div(V::splat(f32::EPSILON)),
            V::splat(1.0).div(d[k]),
        );
    }
    [origin, d, inv]
}

/// `offset_origin` of eight points in lanes: the same operations, so the same origins bit for
/// bit (a NaN step moves nothing, as `NaN as i32` is 0).
#[inline(always)]
pub(crate) fn offset_origins<V: Lanes>(p: [V; 3], n: [V; 3]) -> [V; 3] {
    let mut out = p;
    for k in 0..3 {
        let (p, n) = (p[k], n[k]);
        let near = p.abs().lt(V::splat(ORIGIN));
        let small = p.add(V::splat(FLOAT_SCALE).mul(n));
        let steps = V::splat(INT_SCALE).mul(n);
        let steps = V::select(steps.eq(steps), steps, V::splat(0.0));
        let steps = V::select(p.lt(V::splat(0.0)), V::splat(0.0).sub(steps), steps);
        out[k] = V::select(near, small, p.step_bits(steps));
    }
    out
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
pub(crate) fn is_degenerate(tri: &[Vec3A; 3]) -> bool {
    let p = |v: Vec3A| DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
    let (a, b, c) = (p(tri[0]), p(tri[1]), p(tri[2]));
    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    (b - a).cross(c - a) == DVec3::ZERO || n.length_squared() == 0.0 || !n.normalize().is_finite()
}

#[cfg(test)]
pub(crate) mod tests {
    //! The triangle test's own tests, and helpers for the tests of `accel/` and `precise.rs`:
    //! seeded numbers, a brute-force closest hit and a sphere mesh.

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

    /// The closest hit over every triangle of `tris`, no tree: `(t, index)`.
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

    /// A UV sphere of radius 1: `n` rings of `2n` segments, two triangles each.
    pub(crate) fn sphere_tris(n: usize) -> Vec<[Vec3A; 3]> {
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
}
