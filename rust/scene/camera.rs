//! Pinhole camera: validated once, then one ray per (continuous) pixel position.
//!
//! Conventions (README "Conventions"): right-handed world; `forward = normalize(target - eye)`,
//! `right = normalize(forward x up)`, `true_up = right x forward`; `fov_deg` is vertical. Row 0 is
//! the top row. A pixel position `(x, y)` is in pixels from the top-left corner, so the centre of
//! pixel (row i, column j) is `(j + 0.5, i + 0.5)` and its ray direction is
//! `normalize(forward + sx right + sy true_up)` with `sx = (2x/W - 1) tan(fov/2) W/H` and
//! `sy = (1 - 2y/H) tan(fov/2)`. The basis is computed in f64 and stored in f32.

use glam::{DVec3, Vec3A};
use obvhs::ray::Ray;

use crate::accel::triangle::new_ray;
use crate::num::lanes::Lanes;
use crate::num::real::{Real, Vector, Wide, V3};
use crate::num::simd::{LaneFn, Simd};

use crate::error::{Error, Result};

/// Largest width or height accepted, in pixels.
pub const MAX_SIDE: u32 = 1 << 15;
/// Largest pixel count accepted (W * H): 2^28 pixels is about 3 GiB of colour alone.
pub const MAX_PIXELS: u64 = 1 << 28;

/// A pinhole camera's image plane in f64: the eye, and the unnormalised direction through the
/// top-left corner of the image with its steps per pixel (`plane_point`).
#[derive(Clone, Copy, Debug)]
pub struct Pinhole {
    /// Eye position.
    pub eye: DVec3,
    /// Direction through the top-left corner of the image, at distance 1 along the view.
    pub top_left: DVec3,
    /// Step per pixel to the right.
    pub du: DVec3,
    /// Step per pixel down.
    pub dv: DVec3,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// The unnormalised direction through pixel position `(x, y)`: `top_left + x du + y dv`, the
/// image-plane point at distance 1 along the view (for one ray, eight lanes or f64).
#[inline(always)]
pub fn plane_point<R: Real, V: Vector<R = R>>(top_left: V, du: V, dv: V, x: R, y: R) -> V {
    top_left.add(du.scale(x)).add(dv.scale(y))
}

/// A validated pinhole camera with its image-plane basis in f32.
#[derive(Clone, Debug)]
pub struct Camera {
    /// Eye position in world space.
    pub eye: Vec3A,
    /// Direction through the top-left corner of the image, before normalisation.
    top_left: Vec3A,
    /// Step of the unnormalised direction per pixel to the right.
    du: Vec3A,
    /// Step of the unnormalised direction per pixel down.
    dv: Vec3A,
    /// Unit viewing axis (through the image centre), rounded once from the f64 basis.
    forward: Vec3A,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

fn finite3(name: &str, v: [f64; 3]) -> Result<DVec3> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(DVec3::from_array(v))
    } else {
        Err(Error::value(
            name,
            format!("must be three finite numbers, got {v:?}"),
        ))
    }
}

impl Pinhole {
    /// The unit viewing axis: the direction through the image centre.
    pub fn forward(&self) -> DVec3 {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        (self.top_left + self.du * (w / 2.0) + self.dv * (h / 2.0)).normalize()
    }

    /// Validates the description and computes the basis.
    pub fn new(
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        fov_deg: f64,
        width: u32,
        height: u32,
    ) -> Result<Self> {
        let eye = finite3("eye", eye)?;
        let target = finite3("target", target)?;
        let up = finite3("up", up)?;
        if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(Error::value(
                "fov",
                format!("must be in (0, 180) degrees, got {fov_deg}"),
            ));
        }
        for (name, side) in [("width", width), ("height", height)] {
            if side == 0 || side > MAX_SIDE {
                return Err(Error::value(
                    name,
                    format!("must be in 1..={MAX_SIDE} pixels, got {side}"),
                ));
            }
        }
        let pixels = u64::from(width) * u64::from(height);
        if pixels > MAX_PIXELS {
            return Err(Error::value(
                "width",
                format!("width x height must be at most {MAX_PIXELS} pixels, got {width} x {height} = {pixels}"),
            ));
        }
        let view = target - eye;
        if view.length() <= 1e-12 * eye.length().max(1.0) {
            return Err(Error::value(
                "target",
                format!("must differ from eye, both are {:?}", eye.to_array()),
            ));
        }
        let forward = view.normalize();
        let side = forward.cross(up);
        // |forward x up| = |up| sin(angle): refuse angles below about 1e-6 rad.
        if up.length() == 0.0 || side.length() <= 1e-6 * up.length() {
            return Err(Error::value(
                "up",
                format!(
                    "must not be parallel to the view direction {:?}, got {:?}",
                    forward.to_array(),
                    up.to_array()
                ),
            ));
        }
        let right = side.normalize();
        let true_up = right.cross(forward);
        let th = (fov_deg.to_radians() * 0.5).tan();
        let tw = th * f64::from(width) / f64::from(height);
        Ok(Pinhole {
            eye,
            top_left: forward - tw * right + th * true_up,
            du: right * (2.0 * tw / f64::from(width)),
            dv: true_up * (-2.0 * th / f64::from(height)),
            width,
            height,
        })
    }
}

impl Camera {
    /// Validates the description and stores its basis (`Pinhole`) in f32.
    pub fn new(
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        fov_deg: f64,
        width: u32,
        height: u32,
    ) -> Result<Self> {
        let p = Pinhole::new(eye, target, up, fov_deg, width, height)?;
        let f = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
        if !f(p.eye).is_finite() {
            return Err(Error::value(
                "eye",
                format!("must fit float32 (within about 3.4e38 of the geometry, in its units), got {:?}", p.eye.to_array()),
            ));
        }
        Ok(Camera {
            eye: f(p.eye),
            top_left: f(p.top_left),
            du: f(p.du),
            dv: f(p.dv),
            forward: f(p.forward()),
            width,
            height,
        })
    }

    /// The unit viewing axis (planar depth is the distance along it).
    pub fn forward(&self) -> Vec3A {
        self.forward
    }

    /// The angle a pixel subtends at the image centre, in radians (the spread of its ray cone:
    /// one pixel step of the image plane at distance 1).
    pub fn pixel_spread(&self) -> f64 {
        f64::from(self.dv.length())
    }

    /// The unnormalised direction through pixel position `(x, y)`: the image-plane point at
    /// distance 1 along the view direction.
    #[inline(always)]
    pub fn plane_point(&self, x: f32, y: f32) -> Vec3A {
        plane_point(self.top_left, self.du, self.dv, x, y)
    }

    /// The unit direction through pixel position `(x, y)` (pixels from the top-left corner).
    #[inline(always)]
    pub fn direction(&self, x: f32, y: f32) -> Vec3A {
        self.plane_point(x, y).normalize()
    }

    /// The camera ray through pixel position `(x, y)`, unbounded.
    #[inline(always)]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        new_ray(self.eye, self.direction(x, y), 0.0, f32::INFINITY)
    }

    /// The camera rays through the pixel positions `(xs[i], ys[i])` into `out`, eight at a
    /// time in `simd`'s lanes; each is bit for bit `self.ray(xs[i], ys[i])`.
    pub(crate) fn rays(&self, simd: Simd, xs: &[f32], ys: &[f32], out: &mut [Ray]) {
        debug_assert!(xs.len() == out.len() && ys.len() == out.len());
        for ((x, y), out) in xs.chunks(8).zip(ys.chunks(8)).zip(out.chunks_mut(8)) {
            let (mut xa, mut ya) = ([0.5; 8], [0.5; 8]);
            xa[..x.len()].copy_from_slice(x);
            ya[..y.len()].copy_from_slice(y);
            let [dx, dy, dz, ix, iy, iz] = simd.run(Directions {
                cam: self,
                x: &xa,
                y: &ya,
            });
            for (l, ray) in out.iter_mut().enumerate() {
                *ray = Ray {
                    origin: self.eye,
                    direction: Vec3A::new(dx[l], dy[l], dz[l]),
                    inv_direction: Vec3A::new(ix[l], iy[l], iz[l]),
                    tmin: 0.0,
                    tmax: f32::INFINITY,
                };
            }
        }
    }
}

/// `directions` as code over the lanes.
struct Directions<'a> {
    cam: &'a Camera,
    x: &'a [f32; 8],
    y: &'a [f32; 8],
}

impl LaneFn for Directions<'_> {
    type Output = [[f32; 8]; 6];
    #[inline(always)]
    fn run<V: Wide>(self) -> [[f32; 8]; 6] {
        directions::<V>(self.cam, self.x, self.y)
    }
}

/// Unit directions through eight pixel positions and their inverses, as `Camera::ray` makes
/// them: `normalize(top_left + x du + y dv) + 0` (glam's operations: `p / |p|`; `+ 0` turns `-0`
/// into `+0`), then obvhs's `safe_inverse` per component (`sign / EPSILON` where
/// `|d| <= EPSILON`, else `1 / d`).
#[inline(always)]
fn directions<V: Wide>(cam: &Camera, x: &[f32; 8], y: &[f32; 8]) -> [[f32; 8]; 6] {
    let (x, y) = (<V as Lanes>::load(x), <V as Lanes>::load(y));
    let (p, len) = unnormalised::<V>(cam, x, y);
    invert(p, len)
}

/// `plane_point` for eight positions, and its length.
#[inline(always)]
fn unnormalised<R: Real<Scalar = f32>>(cam: &Camera, x: R, y: R) -> ([R; 3], R) {
    let (tl, du, dv) = (cam.top_left, cam.du, cam.dv);
    let p = plane_point(
        V3::<R>::new(tl.x, tl.y, tl.z),
        V3::new(du.x, du.y, du.z),
        V3::new(dv.x, dv.y, dv.z),
        x,
        y,
    );
    (p.0, p.dot(p).sqrt())
}

/// The unit directions `p / len` (plus 0) and their safe inverses, stored.
#[inline(always)]
fn invert<V: Lanes>(p: [V; 3], len: V) -> [[f32; 8]; 6] {
    let mut out = [[0.0; 8]; 6];
    let eps = V::splat(f32::EPSILON);
    for (i, c) in p.into_iter().enumerate() {
        let d = c.div(len).add(V::splat(0.0));
        let sign = V::select(d.lt(V::splat(0.0)), V::splat(-1.0), V::splat(1.0));
        let inv = V::select(d.abs().le(eps), sign.div(eps), V::splat(1.0).div(d));
        d.store(&mut out[i]);
        inv.store(&mut out[3 + i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_in_lanes_are_the_scalar_rays() {
        let cam = Camera::new(
            [0.3, -1.0, 4.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            60.0,
            37,
            23,
        )
        .unwrap();
        // Every pixel centre plus jittered positions, in an odd count (a partial chunk), and the
        // centre column where a component is 0.
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for row in 0..23 {
            for col in 0..37 {
                xs.push(col as f32 + 0.5);
                ys.push(row as f32 + 0.5);
                xs.push(col as f32 + 0.123);
                ys.push(row as f32 + 0.877);
            }
        }
        xs.push(18.5);
        ys.push(11.5);
        for simd in [Simd::Portable, Simd::Avx2] {
            if !simd.available() {
                continue;
            }
            let mut rays = vec![cam.ray(0.0, 0.0); xs.len()];
            cam.rays(simd, &xs, &ys, &mut rays);
            for ((x, y), got) in xs.iter().zip(&ys).zip(&rays) {
                let want = cam.ray(*x, *y);
                let bits = |r: &Ray| {
                    [r.origin, r.direction, r.inv_direction].map(|v| v.to_array().map(f32::to_bits))
                };
                assert_eq!(bits(got), bits(&want), "{simd:?} at ({x}, {y})");
                assert_eq!((got.tmin, got.tmax), (want.tmin, want.tmax));
            }
        }
    }

    #[test]
    fn centre_pixel_looks_at_target() {
        let cam = Camera::new(
            [0.0, 1.0, 4.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            45.0,
            3,
            3,
        )
        .unwrap();
        let d = cam.direction(1.5, 1.5);
        assert!((d - Vec3A::new(0.0, 0.0, -1.0)).length() < 1e-6);
    }

    #[test]
    fn top_left_pixel_points_up_and_left() {
        let cam = Camera::new(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 1.0, 0.0],
            90.0,
            2,
            2,
        )
        .unwrap();
        let d = cam.direction(0.5, 0.5);
        // x = (2 * 0.5 / 2 - 1) * tan(45) = -0.5, y = +0.5.
        let want = Vec3A::new(-0.5, 0.5, -1.0).normalize();
        assert!((d - want).length() < 1e-6, "{d:?}");
    }

    #[test]
    fn rejects_bad_descriptions() {
        let ok = |e, t, u, f, w, h| Camera::new(e, t, u, f, w, h).is_ok();
        let (e, t, u) = ([0.0; 3], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]);
        assert!(ok(e, t, u, 45.0, 4, 4));
        assert!(!ok(e, e, u, 45.0, 4, 4));
        assert!(!ok(e, t, [0.0, 0.0, 1.0], 45.0, 4, 4));
        assert!(!ok(e, t, u, 0.0, 4, 4));
        assert!(!ok(e, t, u, 180.0, 4, 4));
        assert!(!ok(e, t, u, 45.0, 0, 4));
        assert!(!ok([f64::NAN, 0.0, 0.0], t, u, 45.0, 4, 4));
        assert!(!ok(e, t, u, 45.0, MAX_SIDE, MAX_SIDE));
    }
}
