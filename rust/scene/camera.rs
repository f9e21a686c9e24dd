//! Cameras: a description (`CameraSpec`: where the eye is, which way it looks, how it
//! projects), validated once into an image plane in f64 (`ImagePlane`) and its f32 form
//! (`Camera`), which gives one ray per (continuous) pixel position.
//!
//! Conventions (README "Conventions" and "Coming from OpenCV ..."): right-handed world. The
//! camera's axes are OpenCV's: `right`, `down` and `forward` (x right, y down, z forward). A
//! look-at camera has `forward = normalize(target - eye)`, `right = normalize(forward x up)`,
//! `down = forward x right` (minus the true up). A pixel position `(x, y)` is in pixels from
//! the top-left corner of the image, so pixel (row i, column j) spans `[j, j+1] x [i, i+1]` and
//! its centre `(j + 0.5, i + 0.5)` is `K`'s pixel `(u, v) = (j, i)`, as OpenCV's `projectPoints`.
//!
//! - Perspective with intrinsics `fx, fy, cx, cy`: the ray through `(x, y)` starts at the eye
//!   with direction `normalize(forward + (x - 0.5 - cx)/fx right + (y - 0.5 - cy)/fy down)`. A
//!   vertical field of view `fov` is `fx = fy = (H/2) / tan(fov/2)`, `cx = W/2 - 0.5`,
//!   `cy = H/2 - 0.5`: both descriptions are one computation, so they give the same rays bit for
//!   bit.
//! - Orthographic with `view_height` world units over the image: every ray has direction
//!   `forward` and starts on the plane through the eye normal to it, at
//!   `eye + (x - W/2) s right + (y - H/2) s down` with `s = view_height / H`.
//!
//! The image plane is computed in f64 and stored in f32.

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

/// Which way a camera looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Orientation {
    /// Toward a point, with an up direction (need not be unit or perpendicular to the view).
    LookAt {
        /// The point looked at.
        target: [f64; 3],
        /// Up direction.
        up: [f64; 3],
    },
    /// The camera's axes in world space: the rotation of a world-from-camera pose in OpenCV's
    /// convention (its columns), orthonormal and right-handed.
    Axes {
        /// The camera's x axis (image right).
        right: [f64; 3],
        /// The camera's y axis (image down).
        down: [f64; 3],
        /// The camera's z axis (the viewing axis).
        forward: [f64; 3],
    },
}

/// How a camera maps its frame to pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Perspective with a vertical field of view in degrees, principal point at the centre.
    Fov(f64),
    /// Perspective with the intrinsics of a matrix `K` (in pixels, OpenCV's pixel centres).
    Intrinsics {
        /// Focal length along x.
        fx: f64,
        /// Focal length along y.
        fy: f64,
        /// Principal point, x.
        cx: f64,
        /// Principal point, y.
        cy: f64,
    },
    /// Parallel rays; the image spans `view_height` world units vertically.
    Orthographic {
        /// The image's height in world units.
        view_height: f64,
    },
}

/// A camera as described, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    /// Eye position (the origin of the camera frame).
    pub eye: [f64; 3],
    /// Which way it looks.
    pub orientation: Orientation,
    /// How it projects.
    pub projection: Projection,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl CameraSpec {
    /// A perspective camera at `eye` looking at `target`, with a vertical `fov_deg`.
    pub fn look_at(
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        fov_deg: f64,
        width: u32,
        height: u32,
    ) -> Self {
        CameraSpec {
            eye,
            orientation: Orientation::LookAt { target, up },
            projection: Projection::Fov(fov_deg),
            width,
            height,
        }
    }

    /// The camera's axes `(right, down, forward)` in world space, validated.
    pub fn axes(&self) -> Result<[DVec3; 3]> {
        let eye = finite3("eye", self.eye)?;
        match self.orientation {
            Orientation::LookAt { target, up } => {
                let target = finite3("target", target)?;
                let up = finite3("up", up)?;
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
                Ok([right, forward.cross(right), forward])
            }
            Orientation::Axes {
                right,
                down,
                forward,
            } => {
                let axes = [right, down, forward].map(DVec3::from_array);
                // The package checks the pose at 1e-6 (camera.py); this backstop is a little
                // looser, so rounding at that boundary never refuses what it accepted.
                let tol = 2e-6;
                let rigid = axes
                    .iter()
                    .all(|a| a.is_finite() && (a.length() - 1.0).abs() <= tol)
                    && axes[0].dot(axes[1]).abs() <= tol
                    && axes[1].dot(axes[2]).abs() <= tol
                    && axes[0].dot(axes[2]).abs() <= tol
                    && axes[0].cross(axes[1]).dot(axes[2]) > 0.0;
                if !rigid {
                    return Err(Error::value(
                        "pose",
                        format!(
                            "must be a rotation (orthonormal, determinant 1), got axes {axes:?}"
                        ),
                    ));
                }
                Ok(axes)
            }
        }
    }

    /// The intrinsics `(fx, fy, cx, cy)` of a perspective camera (`None` when orthographic).
    pub fn intrinsics(&self) -> Result<Option<[f64; 4]>> {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        match self.projection {
            Projection::Fov(fov_deg) => {
                if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg < 180.0) {
                    return Err(Error::value(
                        "fov",
                        format!("must be in (0, 180) degrees, got {fov_deg}"),
                    ));
                }
                let f = (h * 0.5) / (fov_deg.to_radians() * 0.5).tan();
                Ok(Some([f, f, w * 0.5 - 0.5, h * 0.5 - 0.5]))
            }
            Projection::Intrinsics { fx, fy, cx, cy } => {
                let k = [fx, fy, cx, cy];
                if !k.iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
                    return Err(Error::value(
                        "K",
                        format!("must have finite fx, fy > 0 and finite cx, cy, got fx, fy, cx, cy = {k:?}"),
                    ));
                }
                Ok(Some(k))
            }
            Projection::Orthographic { view_height } => {
                if !(view_height.is_finite() && view_height > 0.0) {
                    return Err(Error::value(
                        "view_height",
                        format!("must be a finite number > 0 (world units), got {view_height}"),
                    ));
                }
                Ok(None)
            }
        }
    }
}

/// A camera's image plane in f64: each pixel position's ray origin and unnormalised direction
/// are affine in the position (`plane_point`).
#[derive(Clone, Copy, Debug)]
pub struct ImagePlane {
    /// The ray origin at pixel position (0, 0): the eye of a perspective camera.
    pub eye: DVec3,
    /// Direction through the top-left corner of the image, at distance 1 along the view
    /// (`forward` itself for an orthographic camera).
    pub top_left: DVec3,
    /// Step of the direction per pixel to the right (zero when orthographic).
    pub du: DVec3,
    /// Step of the direction per pixel down (zero when orthographic).
    pub dv: DVec3,
    /// Step of the origin per pixel to the right and down (zero when perspective), or `None`.
    pub shift: Option<(DVec3, DVec3)>,
    /// The unit viewing axis.
    pub forward: DVec3,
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

/// A validated camera with its image plane in f32.
#[derive(Clone, Debug)]
pub struct Camera {
    /// Ray origin at pixel position (0, 0): the eye of a perspective camera.
    pub eye: Vec3A,
    /// Direction through the top-left corner of the image, before normalisation.
    top_left: Vec3A,
    /// Step of the unnormalised direction per pixel to the right.
    du: Vec3A,
    /// Step of the unnormalised direction per pixel down.
    dv: Vec3A,
    /// Steps of the origin per pixel right and down, for an orthographic camera.
    shift: Option<(Vec3A, Vec3A)>,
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

/// Checks an image size.
fn check_size(width: u32, height: u32) -> Result<()> {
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
    Ok(())
}

impl ImagePlane {
    /// Validates `spec` and computes its image plane, with the eye placed by `eye` (world to
    /// render space) and world lengths multiplied by `scale` (its render length of one unit);
    /// directions are the same in both spaces.
    pub fn new(spec: &CameraSpec, eye: impl Fn([f64; 3]) -> [f64; 3], scale: f64) -> Result<Self> {
        check_size(spec.width, spec.height)?;
        let [right, down, forward] = spec.axes()?;
        let intrinsics = spec.intrinsics()?;
        let at = DVec3::from_array(eye(spec.eye));
        let (w, h) = (f64::from(spec.width), f64::from(spec.height));
        let plane = match (intrinsics, spec.projection) {
            (Some([fx, fy, cx, cy]), _) => ImagePlane {
                eye: at,
                top_left: forward - ((0.5 + cx) / fx) * right - ((0.5 + cy) / fy) * down,
                du: right / fx,
                dv: down / fy,
                shift: None,
                forward,
                width: spec.width,
                height: spec.height,
            },
            (None, Projection::Orthographic { view_height }) => {
                let s = view_height * scale / h;
                ImagePlane {
                    eye: at - (0.5 * w * s) * right - (0.5 * h * s) * down,
                    top_left: forward,
                    du: DVec3::ZERO,
                    dv: DVec3::ZERO,
                    shift: Some((s * right, s * down)),
                    forward,
                    width: spec.width,
                    height: spec.height,
                }
            }
            (None, _) => unreachable!("only an orthographic camera has no intrinsics"),
        };
        Ok(plane)
    }

    /// The ray origin and unnormalised direction through pixel position `(x, y)`.
    pub fn ray(&self, x: f64, y: f64) -> (DVec3, DVec3) {
        let d =
            plane_point::<f64, V3<f64>>(self.top_left.into(), self.du.into(), self.dv.into(), x, y);
        let origin = match self.shift {
            Some((su, sv)) => self.eye + su * x + sv * y,
            None => self.eye,
        };
        (origin, d.into())
    }
}

impl Camera {
    /// Validates `spec` and stores its image plane in world space, in f32.
    pub fn new(spec: &CameraSpec) -> Result<Self> {
        Camera::of(&ImagePlane::new(spec, |p| p, 1.0)?)
    }

    /// The f32 form of an image plane; refuses one whose eye does not fit f32.
    pub fn of(p: &ImagePlane) -> Result<Self> {
        let f = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
        if ![p.top_left, p.du, p.dv].iter().all(|v| f(*v).is_finite()) {
            return Err(Error::value(
                "K",
                format!(
                    "must give image-plane steps that fit float32 (focal lengths too small for \
                     the image), got top-left {:?} and steps {:?}, {:?}",
                    p.top_left.to_array(),
                    p.du.to_array(),
                    p.dv.to_array()
                ),
            ));
        }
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
            shift: p.shift.map(|(u, v)| (f(u), f(v))),
            forward: f(p.forward),
            width: p.width,
            height: p.height,
        })
    }

    /// The unit viewing axis (planar depth is the distance along it).
    pub fn forward(&self) -> Vec3A {
        self.forward
    }

    /// A pixel's ray cone: its width at the origin and its spread per unit distance. A
    /// perspective pixel starts as a point and spreads by the angle it subtends at the image
    /// centre (one pixel step of the image plane at distance 1); an orthographic one is a pixel
    /// wide and does not spread.
    pub fn pixel_cone(&self) -> (f64, f64) {
        match self.shift {
            Some((_, v)) => (f64::from(v.length()), 0.0),
            None => (0.0, f64::from(self.dv.length())),
        }
    }

    /// The steps of the ray origin per pixel right and down, for an orthographic camera.
    pub fn shift(&self) -> Option<(Vec3A, Vec3A)> {
        self.shift
    }

    /// The ray origin at pixel position `(x, y)`.
    #[inline(always)]
    pub fn origin(&self, x: f32, y: f32) -> Vec3A {
        match self.shift {
            Some((u, v)) => self.eye + u * x + v * y,
            None => self.eye,
        }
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
        new_ray(self.origin(x, y), self.direction(x, y), 0.0, f32::INFINITY)
    }

    /// The camera rays through the pixel positions `(xs[i], ys[i])` into `out`, eight at a
    /// time in `simd`'s lanes; each is bit for bit `self.ray(xs[i], ys[i])`.
    pub(crate) fn rays(&self, simd: Simd, xs: &[f32], ys: &[f32], out: &mut [Ray]) {
        debug_assert!(xs.len() == out.len() && ys.len() == out.len());
        if self.shift.is_some() {
            // Parallel rays: one direction, an origin per position.
            for ((x, y), out) in xs.iter().zip(ys).zip(out) {
                *out = self.ray(*x, *y);
            }
            return;
        }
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
        let cam = Camera::new(&CameraSpec::look_at(
            [0.3, -1.0, 4.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            60.0,
            37,
            23,
        ))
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
        let cam = Camera::new(&CameraSpec::look_at(
            [0.0, 1.0, 4.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            45.0,
            3,
            3,
        ))
        .unwrap();
        let d = cam.direction(1.5, 1.5);
        assert!((d - Vec3A::new(0.0, 0.0, -1.0)).length() < 1e-6);
    }

    #[test]
    fn top_left_pixel_points_up_and_left() {
        let cam = Camera::new(&CameraSpec::look_at(
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 1.0, 0.0],
            90.0,
            2,
            2,
        ))
        .unwrap();
        let d = cam.direction(0.5, 0.5);
        // x = (2 * 0.5 / 2 - 1) * tan(45) = -0.5, y = +0.5.
        let want = Vec3A::new(-0.5, 0.5, -1.0).normalize();
        assert!((d - want).length() < 1e-6, "{d:?}");
    }

    /// The spec of a K camera with the intrinsics and axes the core computes for `spec`.
    fn as_intrinsics(spec: &CameraSpec) -> CameraSpec {
        let [fx, fy, cx, cy] = spec.intrinsics().unwrap().unwrap();
        let [right, down, forward] = spec.axes().unwrap().map(|a| a.to_array());
        CameraSpec {
            orientation: Orientation::Axes {
                right,
                down,
                forward,
            },
            projection: Projection::Intrinsics { fx, fy, cx, cy },
            ..*spec
        }
    }

    #[test]
    fn a_k_camera_equal_to_a_look_at_camera_gives_the_same_rays() {
        let look = CameraSpec::look_at(
            [0.3, -1.0, 4.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.2],
            50.0,
            37,
            23,
        );
        let (a, b) = (
            Camera::new(&look).unwrap(),
            Camera::new(&as_intrinsics(&look)).unwrap(),
        );
        for (x, y) in [(0.5, 0.5), (18.5, 11.5), (36.9, 0.1), (3.25, 22.75)] {
            let bits = |r: Ray| [r.origin, r.direction].map(|v| v.to_array().map(f32::to_bits));
            assert_eq!(bits(a.ray(x, y)), bits(b.ray(x, y)), "({x}, {y})");
        }
    }

    #[test]
    fn k_pixel_centres_are_opencv_pixels() {
        // Identity pose: the camera frame is the world's, OpenCV axes (y down, z forward).
        let spec = CameraSpec {
            eye: [0.0; 3],
            orientation: Orientation::Axes {
                right: [1.0, 0.0, 0.0],
                down: [0.0, 1.0, 0.0],
                forward: [0.0, 0.0, 1.0],
            },
            projection: Projection::Intrinsics {
                fx: 100.0,
                fy: 80.0,
                cx: 12.0,
                cy: 30.0,
            },
            width: 40,
            height: 50,
        };
        let cam = Camera::new(&spec).unwrap();
        // Pixel (row 7, column 3) is K's (u, v) = (3, 7): direction ((3-12)/100, (7-30)/80, 1).
        let d = cam.direction(3.5, 7.5);
        let want = Vec3A::new(-0.09, -23.0 / 80.0, 1.0).normalize();
        assert!((d - want).length() < 1e-6, "{d:?}");
        // The principal point's pixel looks along the axis.
        let axis = cam.direction(12.5, 30.5);
        assert!((axis - Vec3A::Z).length() < 1e-7, "{axis:?}");
    }

    #[test]
    fn orthographic_rays_are_parallel_from_the_eye_plane() {
        let spec = CameraSpec {
            projection: Projection::Orthographic { view_height: 4.0 },
            ..CameraSpec::look_at(
                [1.0, 2.0, 10.0],
                [1.0, 2.0, 0.0],
                [0.0, 1.0, 0.0],
                1.0,
                8,
                4,
            )
        };
        let cam = Camera::new(&spec).unwrap();
        assert_eq!(cam.pixel_cone(), (1.0, 0.0));
        // Pixel (row 0, column 0) centre: half a pixel in from the top-left corner of the
        // 8 x 4 world-unit view, one unit per pixel.
        let r = cam.ray(0.5, 0.5);
        assert!((r.origin - Vec3A::new(1.0 - 3.5, 2.0 + 1.5, 10.0)).length() < 1e-6);
        assert_eq!(r.direction, Vec3A::NEG_Z);
        let mut rays = vec![r; 3];
        cam.rays(
            Simd::detect(),
            &[0.5, 4.0, 7.5],
            &[0.5, 2.0, 3.5],
            &mut rays,
        );
        assert!((rays[1].origin - Vec3A::new(1.0, 2.0, 10.0)).length() < 1e-6);
        assert!(rays.iter().all(|r| r.direction == Vec3A::NEG_Z));
    }

    #[test]
    fn bad_intrinsics_poses_and_view_heights_are_named() {
        let look = CameraSpec::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], 40.0, 8, 8);
        let message = |spec: CameraSpec| Camera::new(&spec).unwrap_err().to_string();
        let mut k = as_intrinsics(&look);
        k.projection = Projection::Intrinsics {
            fx: 0.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        };
        assert!(message(k).starts_with("K "), "{}", message(k));
        let mut sheared = as_intrinsics(&look);
        sheared.orientation = Orientation::Axes {
            right: [1.0, 0.0, 0.0],
            down: [0.1, 1.0, 0.0],
            forward: [0.0, 0.0, 1.0],
        };
        assert!(message(sheared).starts_with("pose "));
        let ortho = CameraSpec {
            projection: Projection::Orthographic { view_height: -1.0 },
            ..look
        };
        assert!(message(ortho).starts_with("view_height "));
    }

    #[test]
    fn rejects_bad_descriptions() {
        let ok = |e, t, u, f, w, h| Camera::new(&CameraSpec::look_at(e, t, u, f, w, h)).is_ok();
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
