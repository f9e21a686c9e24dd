//! Which lights a tile shades: the lights that can reach its hits, looked up once per tile
//! pass in a tree over the lights built once per render (`LightTree::build` in `render_with`).
//!
//! A tile's hits are summed up as a `Region`: the box of their shading points, cones bounding
//! their shading normals and their directions to the eye, the largest `kd` and `ks` of their
//! materials per channel and their smallest `ns`. `LightTree::select` drops a light (or a whole
//! subtree of them) when its term is exactly 0 at every hit of the region, so the image does
//! not change bit for bit:
//! - a spot light whose cone misses the region's bounding sphere;
//! - a light behind every hit's hemisphere: `N.L <= 0` for every normal in the normal cone and
//!   every direction from the region to the light (the model lights nothing there);
//! - a light whose intensity times `kd + ks` is zero in every channel.
//!
//! The tree: point lights sit in it by position; a narrow spot light (half-angle below 60
//! degrees) is entered once per piece of its cone inside the scene's box, each piece with its
//! box, so a node also bounds the points its lights can light (`lit_lo`, `lit_hi`) and a tile
//! visits only the spots aimed near it. A light met in several pieces is tested once per lookup.
//!
//! Neighbouring tiles look up nearly the same lights, so where the tree's lights are mostly
//! narrow spots (`LightTree::near`), a band's lookups share lists (`Nearby`): the lights that
//! can reach a sphere a few tiles across, listed from those of a larger sphere, listed from
//! the tree. A tile inside the small sphere runs the exact tests on its list only, all the
//! list's cones at once (`Cones::reaching`), instead of walking the tree; a tile outside it
//! starts a new list. The lists hold every light the walk would keep (a superset: the cones'
//! tests against a sphere, not the pieces' boxes), and a light kept that lights no hit adds 0.
//!
//! Every such test is conservative: angles get a margin (`MARGIN`) and the sphere a padding
//! well above f32 rounding, so a light that lights one lane is always kept.
//!
//! With a cutoff `eps > 0` (opt-in), a light whose largest possible term over the region is
//! below `eps` is skipped too, and its bound is added to the region's error bound:
//! `max_c I_c [kd_c max(N.L) + ks_c max(lobe)] * fatten(r_min) * max(fspot)`, with `r_min` the
//! distance from the light to the region's box, `max(N.L)` from the normal cone and the cone of
//! directions to the light, `max(lobe)` (Blinn's) from the normal cone and the cone of half
//! vectors, with the region's smallest `ns` (1 for Phong's lobe), and `max(fspot)` from the spot
//! axis and the same cone of directions (`reflectance`). A subtree is skipped at once when its
//! bound for any one light is below `eps`: then it adds the sum of its lights' intensities
//! times the same factors, an upper bound of what its lights would add.
//!
//! The selection comes back in the order the kernel sums lights (`Plan::lights` for the
//! general kernel, directional then point then spot lights for the fixed ones), so the sum's
//! rounding is the one without culling.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3A;

use crate::scene::light::{Light, SceneLight};

/// Angle margin of the exact tests, in radians: far above the rounding of a unit vector's
/// angle in f32 (about 1e-7 away from 0 and pi, 3e-4 next to them, where `acos` is steep).
const MARGIN: f32 = 2e-3;
/// Lights per leaf of the tree.
const LEAF: usize = 4;
/// Trees built so far (`LightTree::id`).
static TREES: AtomicU64 = AtomicU64::new(1);

/// The hits of one tile pass (or one mirror hit) as the lights see them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Region {
    /// Box of the shading points.
    pub(crate) lo: Vec3A,
    pub(crate) hi: Vec3A,
    /// Unit axis of a cone holding every shading normal.
    pub(crate) axis: Vec3A,
    /// The angle from `axis` past which a light is behind every normal of the cone
    /// (`PI / 2` plus its half-angle and `MARGIN`); `None` past `PI` (normals every way).
    behind: Option<Angle>,
    /// Whether `cones` bounds the directions to the eye (only the cutoff's bound reads them).
    views: bool,
    /// Unit axis of a cone holding every direction to the eye, and the largest chord
    /// `|V - eye|` (`2 sin` of half its angle, widened; infinite when unbounded).
    eye: Vec3A,
    eye_chord: f32,
    /// Largest `kd` and `ks` of the hits' materials, per channel.
    pub(crate) diffuse: Vec3A,
    pub(crate) specular: Vec3A,
    /// Smallest specular exponent, and whether some hit's lobe is Phong's.
    shininess: f32,
    phong: bool,
    /// Some hit is lit on both sides (Gooch's tones): no light is behind the region.
    two_sided: bool,
}

impl Region {
    /// An empty region, to grow with `add`; `views`: bound the directions to the eye too (for
    /// a cutoff: exact culling does not need them).
    pub(crate) fn empty(views: bool) -> Self {
        Region {
            views,
            lo: Vec3A::splat(f32::INFINITY),
            hi: Vec3A::splat(f32::NEG_INFINITY),
            axis: Vec3A::ZERO,
            behind: None,
            eye: Vec3A::Z,
            eye_chord: f32::INFINITY,
            diffuse: Vec3A::ZERO,
            specular: Vec3A::ZERO,
            shininess: f32::INFINITY,
            phong: false,
            two_sided: false,
        }
    }

    /// Adds a hit's material as `Material::bounds` gives it (lobes beyond Blinn-Phong).
    #[inline]
    pub(crate) fn add_bounded(
        &mut self,
        point: Vec3A,
        (lobes, lobe, front): ((Vec3A, Vec3A), (f32, bool), bool),
    ) {
        self.add(point, lobes, lobe);
        self.two_sided |= !front;
    }

    /// Adds a hit's point and material: `kd`, `ks`, `ns` and whether its lobe is Phong's
    /// (normals and view directions come in `cones`).
    #[inline(always)]
    pub(crate) fn add(&mut self, point: Vec3A, kd_ks: (Vec3A, Vec3A), ns_phong: (f32, bool)) {
        self.add_box((point, point), kd_ks, ns_phong);
    }

    /// Adds hits summed up: the box of their points, their largest `kd` and `ks` per channel,
    /// their smallest `ns` (0 where one is NaN or negative) and whether one's lobe is Phong's.
    #[inline(always)]
    pub(crate) fn add_box(
        &mut self,
        (lo, hi): (Vec3A, Vec3A),
        (kd, ks): (Vec3A, Vec3A),
        (ns, phong): (f32, bool),
    ) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
        self.diffuse = self.diffuse.max(kd);
        self.specular = self.specular.max(ks);
        // NaN stays out of the minimum, and then the lobe is not bounded below 1.
        self.shininess = if ns >= 0.0 {
            self.shininess.min(ns)
        } else {
            0.0
        };
        self.phong |= phong;
    }

    /// Sets the normal cone from the unit shading normals and (with `views`) the view cone from
    /// the unit directions to the eye of the hits (called after `add`): each axis is the
    /// normalised sum, each half-angle the largest angle to it.
    // Inlined: the batches' `Directions` run in their caller's SIMD copy.
    #[inline(always)]
    pub(crate) fn cones(&mut self, normals: impl Directions, to_eye: impl Directions) {
        let view = if self.views { cone(&to_eye) } else { None };
        match view {
            Some((axis, c)) => {
                self.eye = axis;
                // The chord between unit vectors at angle a is 2 sin(a / 2) = sqrt(2 - 2 cos a).
                self.eye_chord = (2.0 - 2.0 * c).max(0.0).sqrt() * (1.0 + 1e-3) + MARGIN;
            }
            None => (self.eye, self.eye_chord) = (Vec3A::Z, f32::INFINITY),
        }
        let Some((axis, c)) = cone(&normals).filter(|_| !self.two_sided) else {
            (self.axis, self.behind) = (Vec3A::Z, None);
            return;
        };
        self.axis = axis;
        // The angle PI / 2 + acos(c) + MARGIN as its cosine and sine, without acos: with
        // s = sqrt(1 - c^2), cos = -(s cos M + c sin M) and sin = c cos M - s sin M, below PI
        // while the sine is positive.
        let s = (1.0 - c * c).max(0.0).sqrt();
        let (sin_m, cos_m) = MARGIN.sin_cos();
        let sin = c * cos_m - s * sin_m;
        self.behind = (sin > 0.0).then_some(Angle {
            cos: -(s * cos_m + c * sin_m),
            sin,
        });
    }

    /// The angle from the normal cone's axis within which every normal lies, widened by
    /// `MARGIN` (`None` past `PI / 2`: then bounds take `N.L <= 1`).
    fn spread(&self) -> Option<Angle> {
        // `behind` is PI / 2 past it: cos(b - PI / 2) = sin b, sin(b - PI / 2) = -cos b.
        self.behind.filter(|b| b.cos < 0.0).map(|b| Angle {
            cos: b.sin,
            sin: -b.cos,
        })
    }

    /// Whether no hit was added.
    pub(crate) fn is_empty(&self) -> bool {
        self.lo.x > self.hi.x
    }

    /// Centre and radius of a sphere holding the box, padded for rounding.
    fn sphere(&self) -> (Vec3A, f32) {
        let c = (self.lo + self.hi) * 0.5;
        let r = (self.hi - self.lo).length() * 0.5;
        (c, r * (1.0 + 1e-4) + pad(c))
    }
}

/// Unit vectors a cone is fitted to (`Region::cones`), through the two passes the fit makes.
pub(crate) trait Directions {
    /// Their sum.
    fn sum(&self) -> Vec3A;
    /// The smallest cosine of one to the unit `axis` (1 where there are none; NaN ignored).
    fn least(&self, axis: Vec3A) -> f32;
}

/// Unit vectors one by one.
#[derive(Clone)]
pub(crate) struct Each<I>(pub(crate) I);

impl<I: Iterator<Item = Vec3A> + Clone> Directions for Each<I> {
    fn sum(&self) -> Vec3A {
        self.0.clone().fold(Vec3A::ZERO, |s, n| s + n)
    }

    fn least(&self, axis: Vec3A) -> f32 {
        self.0.clone().fold(1.0f32, |c, n| c.min(n.dot(axis)))
    }
}

/// The axis (normalised sum) of unit vectors and the smallest cosine of one to it; `None`
/// where they point every way or are not finite.
#[inline(always)]
fn cone(v: &impl Directions) -> Option<(Vec3A, f32)> {
    let sum = v.sum();
    let len = sum.length();
    if len.is_nan() || len <= 1e-3 {
        return None;
    }
    let axis = sum / len;
    let c = v.least(axis).min(1.0);
    (!c.is_nan()).then_some((axis, c.clamp(-1.0, 1.0)))
}

/// An angle in `[0, PI]` as its cosine and sine, so the tests compare cosines (no `acos` in
/// the lookup).
#[derive(Clone, Copy, Debug)]
struct Angle {
    cos: f32,
    sin: f32,
}

impl Angle {
    /// `MARGIN` itself.
    const MARGIN: Angle = Angle {
        cos: 0.999_998,
        sin: MARGIN,
    };

    /// The angle of a (sine, cosine) pair.
    fn from((sin, cos): (f32, f32)) -> Angle {
        Angle { cos, sin }
    }

    /// `self + other`, or `None` at or past `PI`.
    #[inline(always)]
    fn plus(self, other: Angle) -> Option<Angle> {
        let sin = self.sin * other.cos + self.cos * other.sin;
        let cos = self.cos * other.cos - self.sin * other.sin;
        (sin > 0.0 || (sin == 0.0 && cos > 0.0)).then_some(Angle { cos, sin })
    }

    /// `a + MARGIN`, or `None` at or past `PI` (no direction is beyond it).
    fn widened(a: f32) -> Option<Angle> {
        let a = a + MARGIN;
        (a < std::f32::consts::PI).then(|| {
            let (sin, cos) = a.sin_cos();
            Angle { cos, sin }
        })
    }

    /// Whether a direction at cosine `cos` to the axis is beyond this angle plus `half`
    /// (given as its sine and cosine, `half` in `[0, PI / 2]`): false where the sum reaches `PI`.
    #[inline(always)]
    fn beyond(self, cos: f32, (sin_h, cos_h): (f32, f32)) -> bool {
        // The sum is below PI iff cos(half) > cos(PI - angle).
        cos_h > -self.cos && cos < self.cos * cos_h - self.sin * sin_h
    }
}

/// Sine and cosine of the half-angle a sphere of radius `r` subtends at distance `d > r`.
#[inline(always)]
fn subtended(r: f32, d: f32) -> (f32, f32) {
    let s = (r / d).min(1.0);
    (s, (1.0 - s * s).max(0.0).sqrt())
}

/// Padding for rounding of positions around `c`.
fn pad(c: Vec3A) -> f32 {
    c.abs().max_element() * 1e-5 + 1e-30
}

/// The lights a region shades, and the bound of what the cutoff skipped.
#[derive(Clone, Debug, Default)]
pub(crate) struct Selection {
    /// Indices into `Plan::lights`, in the kernel's summation order.
    pub(crate) lights: Vec<u32>,
    /// The sum of the skipped lights' bounds (0 without a cutoff).
    pub(crate) bound: f32,
    /// Per light, the `stamp` of the last lookup that tested it (a spot light in pieces is
    /// tested once per lookup).
    seen: Vec<u32>,
    stamp: u32,
    /// The lights near the last regions looked up (`Nearby`).
    near: Nearby,
}

/// The tree lights that can reach some point of a sphere, kept between the lookups of one
/// band's tiles: neighbouring tiles' regions mostly fall inside one such sphere, and a region
/// inside it needs only these lights' own tests, not a walk of the tree. Two spheres: the
/// `inner` one, a few tiles across, listed from the `outer` one, listed from the tree.
#[derive(Clone, Debug, Default)]
struct Nearby {
    /// `LightTree::id` of the tree the lists come from.
    tree: u64,
    outer: List,
    inner: List,
}

/// The lights that can reach a sphere.
#[derive(Clone, Debug, Default)]
struct List {
    centre: Vec3A,
    radius: f32,
    /// Whether the list holds the sphere's lights; false before the first lookup and where
    /// too many lights reach the sphere for the list to pay (then its regions walk the tree).
    listed: bool,
    /// The sphere's narrow spot lights, tested per region all at once (`Cones::reaching`),
    /// and its other lights.
    cones: Cones,
    lights: Vec<u32>,
}

impl List {
    /// Whether the sphere holds the sphere `(centre, radius)`.
    fn holds(&self, (centre, radius): (Vec3A, f32)) -> bool {
        self.radius > 0.0 && centre.distance(self.centre) + radius <= self.radius
    }
}

/// Spot lights as lanes: apex, axis and widened half-angle, for the one test a `Nearby` list
/// runs over all of them per region (whether a cone can reach a sphere).
#[derive(Clone, Debug, Default)]
struct Cones {
    at: [Vec<f32>; 3],
    axis: [Vec<f32>; 3],
    cos: Vec<f32>,
    sin: Vec<f32>,
    index: Vec<u32>,
    intensity: Vec<Vec3A>,
}

impl Cones {
    fn clear(&mut self) {
        for v in self.at.iter_mut().chain(&mut self.axis) {
            v.clear();
        }
        self.cos.clear();
        self.sin.clear();
        self.index.clear();
        self.intensity.clear();
    }

    /// Appends entry `k` of `from`.
    fn copy(&mut self, from: &Cones, k: usize) {
        let v = |a: &[Vec<f32>; 3]| Vec3A::new(a[0][k], a[1][k], a[2][k]);
        let cone = Angle {
            cos: from.cos[k],
            sin: from.sin[k],
        };
        let entry = (v(&from.at), v(&from.axis), from.intensity[k]);
        self.push(from.index[k], entry, cone);
    }

    fn push(&mut self, index: u32, (at, axis, intensity): (Vec3A, Vec3A, Vec3A), cone: Angle) {
        for k in 0..3 {
            self.at[k].push(at[k]);
            self.axis[k].push(axis[k]);
        }
        self.cos.push(cone.cos);
        self.sin.push(cone.sin);
        self.index.push(index);
        self.intensity.push(intensity);
    }

    /// Calls `keep` with the entry of each light that can light some point of the sphere
    /// `(centre, radius)` (radius widened for rounding) with a normal in the cone `normals`
    /// (its axis and the angle past which a light is behind every normal, `Region::behind`):
    /// the tests of `light_bound` but for the materials, for all the lights at once.
    ///
    /// With `d` from the apex to the centre, the cone of half-angle `a` misses the sphere iff
    /// `d` is longer than `r` and the angle from the axis to `d` is more than `a` plus the
    /// sphere's half-angle `asin(r / |d|)`: times `|d|`, `d.S < cos(a) sqrt(|d|^2 - r^2) -
    /// sin(a) r` (the cones are narrow: `a` is below 60 degrees, so the sum is below `PI`).
    /// The light is behind the normals iff every direction from the sphere to it is more than
    /// the angle `b` from their axis `n`: `-d.n < cos(b) sqrt(|d|^2 - r^2) - sin(b) r`, where
    /// the sum of `b` and the sphere's half-angle is below `PI`.
    #[inline(always)]
    fn reaching(
        &self,
        (centre, radius): (Vec3A, f32),
        normals: Option<(Vec3A, Angle)>,
        mut keep: impl FnMut(usize),
    ) {
        const CHUNK: usize = 16;
        let r = radius * (1.0 + 1e-3) + pad(centre);
        let r2 = r * r;
        // No cone of normals: no light is behind them (`cos(b) = -2` fails the sum's test).
        let (n, b) = normals.unwrap_or((
            Vec3A::ZERO,
            Angle {
                cos: -2.0,
                sin: 0.0,
            },
        ));
        let count = self.index.len();
        let mut start = 0;
        while start < count {
            let end = (start + CHUNK).min(count);
            let mut reach = [false; CHUNK];
            let at = |k: usize| &self.at[k][start..end];
            let axis = |k: usize| &self.axis[k][start..end];
            let (x, y, z) = (at(0), at(1), at(2));
            let (ax, ay, az) = (axis(0), axis(1), axis(2));
            let (cos, sin) = (&self.cos[start..end], &self.sin[start..end]);
            for k in 0..end - start {
                let d = [centre.x - x[k], centre.y - y[k], centre.z - z[k]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let along = d[0] * ax[k] + d[1] * ay[k] + d[2] * az[k];
                let across = (d2 - r2).max(0.0).sqrt();
                let outside = along < cos[k] * across - sin[k] * r;
                let facing = d[0] * n.x + d[1] * n.y + d[2] * n.z;
                let behind = across > -b.cos * d2.sqrt() && -facing < b.cos * across - b.sin * r;
                reach[k] = !(d2 > r2 && (outside || behind));
            }
            for k in (0..end - start).filter(|&k| reach[k]) {
                keep(start + k);
            }
            start = end;
        }
    }
}

impl Selection {
    /// Starts a lookup over `n` lights: none tested yet.
    fn start(&mut self, n: usize) {
        self.lights.clear();
        self.bound = 0.0;
        if self.seen.len() != n {
            self.seen = vec![0; n];
            self.stamp = 0;
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.fill(0);
            self.stamp = 1;
        }
    }

    /// Forgets which lights were tested in this lookup.
    fn restart(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.fill(0);
            self.stamp = 1;
        }
    }

    /// Whether light `i` is tested for the first time in this lookup (and marks it).
    #[inline(always)]
    fn first(&mut self, i: u32) -> bool {
        let seen = &mut self.seen[i as usize];
        let first = *seen != self.stamp;
        *seen = self.stamp;
        first
    }
}

/// A node of the tree: the box of its lights' positions, the cone their light leaves in, and
/// what bounds their terms.
#[derive(Clone, Copy, Debug)]
struct Node {
    /// Box of its lights' positions.
    lo: Vec3A,
    hi: Vec3A,
    /// Box holding every point of the scene any of its lights can light (`lit` of `Source`).
    lit_lo: Vec3A,
    lit_hi: Vec3A,
    /// Centre and radius of a sphere holding the box, padded for rounding.
    centre: Vec3A,
    radius: f32,
    /// Unit axis of a cone holding every direction its lights emit in, and its half-angle
    /// widened by `MARGIN` (`None` with a point light).
    axis: Vec3A,
    emit: Option<Angle>,
    /// Largest channel of any intensity, and the sum over lights of each one's largest.
    peak: f32,
    total: f32,
    /// Smallest attenuation coefficients, and whether a light has none (`fatten = 1`).
    attenuation: [f32; 3],
    unattenuated: bool,
    /// Children (`first`, `first + 1`) or, for a leaf, its lights `order[first..first + count]`.
    first: u32,
    count: u32,
}

/// Lights in a tree, built once per render: directional lights in a list (they have no
/// position), point and spot lights in a binary tree over their positions.
#[derive(Clone, Debug, Default)]
pub struct LightTree {
    nodes: Vec<Node>,
    /// Indices into `Plan::lights` of the tree's lights, leaf by leaf (a narrow spot light
    /// once per piece of its cone).
    order: Vec<u32>,
    /// The box each entry of `order` can light.
    lit: Vec<(Vec3A, Vec3A)>,
    /// Indices into `Plan::lights` of the directional lights.
    directional: Vec<u32>,
    /// Summation rank of each of `Plan::lights` in the fixed kernels (typed order).
    rank: Vec<u32>,
    /// Indices into `Plan::lights` in that order.
    typed: Vec<u32>,
    /// Each of `Plan::lights`' cone half-angle widened by `MARGIN` (spot lights).
    cones: Vec<Option<Angle>>,
    /// Tells this tree's `Nearby` lists from another's.
    id: u64,
    /// The smallest radius of a `Nearby` sphere, where the lists pay: the tree's lights are
    /// mostly narrow spot lights (whose cones miss most spheres). `None`: every lookup walks
    /// the tree.
    near: Option<f32>,
}

/// `Nearby::inner` spheres are this many times the radius of the region that starts them.
const NEAR_SCALE: f32 = 6.0;
/// `Nearby::outer` spheres are this many times the inner one they are made for, and at
/// least `OUTER_LEAST` times `LightTree::near`.
const OUTER_SCALE: f32 = 4.0;
const OUTER_LEAST: f32 = 4.0;
/// An outer list is kept only while it holds at most this many lights.
const OUTER_LIGHTS: usize = 256;
/// `LightTree::near` is set only with at most this many point and wide spot lights.
const NEAR_OTHERS: usize = 8;

/// What one light reaches from: its position (none for directional lights) and emission, and
/// the box of the scene points it can light (one piece of it for a narrow spot light).
#[derive(Clone, Copy)]
struct Source {
    index: u32,
    position: Vec3A,
    /// Where the tree sorts it: the centre of `lit` for a spot light's piece, else `position`.
    key: Vec3A,
    lit: (Vec3A, Vec3A),
    axis: Vec3A,
    /// Half-angle of its emission cone (`PI` for a point light).
    emit: f32,
    peak: f32,
    attenuation: [f32; 3],
}

impl LightTree {
    /// The tree over `lights` (`Plan::lights`: no ambient lights); `scene` is the box of
    /// everything that can be hit, when known: a narrow spot light is then entered once per
    /// piece of its cone inside it, so a tile looks only at the spots aimed near it.
    pub fn build(lights: &[SceneLight], scene: Option<(Vec3A, Vec3A)>) -> Self {
        let typed = |l: &SceneLight| match l.light {
            Light::Directional { .. } => 0,
            Light::Point { .. } => 1,
            _ => 2,
        };
        let mut by_type: Vec<u32> = (0..lights.len() as u32).collect();
        by_type.sort_by_key(|&i| typed(&lights[i as usize]));
        let mut rank = vec![0; lights.len()];
        for (r, &i) in by_type.iter().enumerate() {
            rank[i as usize] = r as u32;
        }
        let everywhere = scene.map_or((Vec3A::NEG_INFINITY, Vec3A::INFINITY), |(lo, hi)| {
            let p = pad(lo.abs().max(hi.abs())) + (hi - lo).max_element() * 1e-4;
            (lo - p, hi + p)
        });
        let mut directional = Vec::new();
        let mut sources = Vec::new();
        let (mut narrow, mut others) = (0, 0);
        for (i, l) in lights.iter().enumerate() {
            let index = i as u32;
            match l.light {
                Light::Directional { .. } => directional.push(index),
                Light::Point {
                    position,
                    intensity,
                    attenuation,
                } => {
                    others += 1;
                    sources.push(Source {
                        index,
                        position,
                        key: position,
                        lit: everywhere,
                        axis: Vec3A::Z,
                        emit: std::f32::consts::PI,
                        peak: intensity.max_element(),
                        attenuation,
                    });
                }
                Light::Spot {
                    position,
                    axis,
                    intensity,
                    attenuation,
                    cos_cutoff,
                    ..
                } => {
                    let spot = Source {
                        index,
                        position,
                        key: position,
                        lit: everywhere,
                        axis,
                        emit: cos_cutoff.clamp(-1.0, 1.0).acos(),
                        peak: intensity.max_element(),
                        attenuation,
                    };
                    match scene {
                        Some(_) => {
                            let before = sources.len();
                            cone_pieces(&spot, everywhere, &mut sources);
                            if spot.emit + MARGIN < NARROW {
                                narrow += 1;
                            } else {
                                others += sources.len() - before;
                            }
                        }
                        None => sources.push(spot),
                    }
                }
                Light::Ambient { .. } => {}
            }
        }
        let mut tree = LightTree {
            nodes: Vec::new(),
            order: Vec::with_capacity(sources.len()),
            lit: Vec::with_capacity(sources.len()),
            directional,
            rank,
            typed: by_type,
            cones: lights
                .iter()
                .map(|l| match l.light {
                    Light::Spot { cos_cutoff, .. } => {
                        Angle::widened(cos_cutoff.clamp(-1.0, 1.0).acos())
                    }
                    _ => None,
                })
                .collect(),
            id: TREES.fetch_add(1, Ordering::Relaxed),
            near: scene
                .filter(|_| narrow > 0 && others <= NEAR_OTHERS)
                .map(|(lo, hi)| (hi - lo).length() / 64.0)
                .filter(|r| r.is_finite() && *r > 0.0),
        };
        if !sources.is_empty() {
            tree.nodes.push(node_of(&sources));
            tree.split(0, &mut sources);
        }
        tree
    }

    /// Splits node `n` (over `sources`) at the median of its box's longest axis, recursively.
    fn split(&mut self, n: usize, sources: &mut [Source]) {
        if sources.len() <= LEAF {
            self.nodes[n].first = self.order.len() as u32;
            self.order.extend(sources.iter().map(|s| s.index));
            self.lit.extend(sources.iter().map(|s| s.lit));
            return;
        }
        let (lo, hi) = sources
            .iter()
            .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), s| {
                (lo.min(s.key), hi.max(s.key))
            });
        let extent = hi - lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = sources.len() / 2;
        sources.select_nth_unstable_by(mid, |a, b| a.key[axis].total_cmp(&b.key[axis]));
        let (left, right) = sources.split_at_mut(mid);
        let first = self.nodes.len();
        self.nodes.push(node_of(left));
        self.nodes.push(node_of(right));
        self.nodes[n].first = first as u32;
        self.nodes[n].count = 0;
        self.split(first, left);
        self.split(first + 1, right);
    }

    /// Every light, in the summation order (`typed`: the fixed kernels'), as `select` would
    /// give them if it culled none.
    pub(crate) fn every(&self, typed: bool, out: &mut Selection) {
        out.lights.clear();
        out.bound = 0.0;
        if typed {
            out.lights.extend_from_slice(&self.typed);
        } else {
            out.lights.extend(0..self.rank.len() as u32);
        }
    }

    /// The lights of `lights` (`Plan::lights`) that can light some hit of `region`, into
    /// `out`, in the summation order (`typed`: the fixed kernels'); with `cutoff > 0`, also
    /// without those whose bound is below it.
    pub(crate) fn select(
        &self,
        lights: &[SceneLight],
        region: &Region,
        cutoff: f32,
        typed: bool,
        out: &mut Selection,
    ) {
        out.start(lights.len());
        if region.is_empty() {
            return;
        }
        let material = region.diffuse + region.specular;
        let m = material.max_element();
        if m.is_nan() || m <= 0.0 {
            // No diffuse or specular reflection at any hit: every term is 0.
            return;
        }
        let (centre, radius) = region.sphere();
        if !self.nodes.is_empty() {
            if self.nearby(lights, (centre, radius), out) {
                let (near, kept, bound) = (&out.near.inner, &mut out.lights, &mut out.bound);
                let mut test = |i: u32| {
                    let light = (&lights[i as usize].light, self.cones[i as usize]);
                    if let Some(b) =
                        light_bound(light, region, (centre, radius), (material, cutoff))
                    {
                        keep_or_bound(i, b, cutoff, (kept, bound));
                    }
                };
                near.lights.iter().for_each(|&i| test(i));
                let normals = region.behind.map(|b| (region.axis, b));
                let cones = &near.cones;
                if cutoff > 0.0 {
                    cones.reaching((centre, radius), normals, |k| test(cones.index[k]));
                } else {
                    // The exact tests are `reaching`'s but for the materials'.
                    cones.reaching((centre, radius), normals, |k| {
                        if (cones.intensity[k] * material).max_element() > 0.0 {
                            kept.push(cones.index[k]);
                        }
                    });
                }
            } else {
                self.walk(lights, region, (centre, radius), (material, cutoff), out);
            }
        }
        for &i in &self.directional {
            if let Light::Directional {
                to_light,
                intensity,
            } = lights[i as usize].light
            {
                if behind(region, to_light, (0.0, 1.0)) {
                    continue;
                }
                if (intensity * material).max_element() == 0.0 {
                    continue;
                }
                if cutoff > 0.0 {
                    let b = (intensity * reflectance(region, to_light, (0.0, 1.0))).max_element();
                    if b < cutoff {
                        out.bound += b;
                        continue;
                    }
                }
                out.lights.push(i);
            }
        }
        if typed {
            out.lights.sort_unstable_by_key(|&i| self.rank[i as usize]);
        } else {
            out.lights.sort_unstable();
        }
    }

    /// Whether `out.near.inner` lists the lights that can reach the sphere of a region (a
    /// sphere holding it), making new lists when it does not hold the region; false where the
    /// tree keeps no lists or too many lights reach them (then the region walks the tree).
    fn nearby(&self, lights: &[SceneLight], sphere: (Vec3A, f32), out: &mut Selection) -> bool {
        if out.near.tree == self.id && out.near.inner.holds(sphere) {
            return out.near.inner.listed;
        }
        let Some(least) = self.near else {
            return false;
        };
        let centre = sphere.0;
        let radius = (sphere.1 * NEAR_SCALE).max(least);
        if !(centre.is_finite() && radius.is_finite()) {
            return false;
        }
        if !(out.near.tree == self.id && out.near.outer.holds((centre, radius))) {
            let outer = (radius * OUTER_SCALE).max(least * OUTER_LEAST);
            self.list_outer(lights, (centre, outer), out);
            if !out.near.outer.listed {
                // A sphere too crowded to list is kept at the inner one's size: the regions
                // inside it walk the tree without trying again.
                out.near.outer.radius = radius;
            }
        }
        let near = &mut out.near;
        let (outer, inner) = (&near.outer, &mut near.inner);
        inner.cones.clear();
        inner.lights.clear();
        (inner.centre, inner.listed) = (centre, outer.listed);
        if !outer.listed {
            inner.radius = sphere.1;
            return false;
        }
        inner.radius = radius;
        inner.lights.extend_from_slice(&outer.lights);
        outer.cones.reaching((centre, radius), None, |k| {
            inner.cones.copy(&outer.cones, k)
        });
        true
    }

    /// Lists in `out.near.outer` the lights that can reach the sphere `(centre, radius)`,
    /// from the tree; `listed` is false where more than `OUTER_LIGHTS` do.
    fn list_outer(
        &self,
        lights: &[SceneLight],
        (centre, radius): (Vec3A, f32),
        out: &mut Selection,
    ) {
        // Every region in the sphere is in its box: the lights that can reach the box's
        // points (by the pieces of their cones) and the sphere (by the exact tests with no
        // normals, materials or cutoff) are all it needs.
        let padded = radius * (1.0 + 1e-4) + pad(centre);
        let mut wide = Region::empty(false);
        (wide.lo, wide.hi) = (centre - Vec3A::splat(padded), centre + Vec3A::splat(padded));
        wide.diffuse = Vec3A::ONE;
        self.walk(lights, &wide, (centre, padded), (Vec3A::ONE, 0.0), out);
        let listed = out.lights.len() <= OUTER_LIGHTS;
        out.near.tree = self.id;
        let list = &mut out.near.outer;
        (list.centre, list.radius, list.listed) = (centre, radius, listed);
        list.cones.clear();
        list.lights.clear();
        for &i in out.lights.iter().filter(|_| listed) {
            match (lights[i as usize].light, self.cones[i as usize]) {
                (
                    Light::Spot {
                        position,
                        axis,
                        intensity,
                        ..
                    },
                    Some(cone),
                ) if cone.cos > 0.5 => list.cones.push(i, (position, axis, intensity), cone),
                _ => list.lights.push(i),
            }
        }
        out.lights.clear();
        out.restart();
    }

    /// The tree's lights that can light some hit of `region` (in the tree's order), into
    /// `out.lights`; with `cutoff > 0`, also without those whose bound is below it.
    fn walk(
        &self,
        lights: &[SceneLight],
        region: &Region,
        (centre, radius): (Vec3A, f32),
        (material, cutoff): (Vec3A, f32),
        out: &mut Selection,
    ) {
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if self.prune(node, region, (centre, radius), material, cutoff, out) {
                continue;
            }
            if node.count == 0 {
                stack[top] = node.first;
                stack[top + 1] = node.first + 1;
                top += 2;
                continue;
            }
            let range = node.first as usize..(node.first + node.count) as usize;
            for (&i, &lit) in self.order[range.clone()].iter().zip(&self.lit[range]) {
                if !overlaps(lit, (region.lo, region.hi)) || !out.first(i) {
                    continue;
                }
                let light = (&lights[i as usize].light, self.cones[i as usize]);
                if let Some(b) = light_bound(light, region, (centre, radius), (material, cutoff)) {
                    keep_or_bound(i, b, cutoff, (&mut out.lights, &mut out.bound));
                }
            }
        }
    }

    /// Whether the node's lights can all be left out for `region`: exactly (none reaches a hit)
    /// or under the cutoff (then its bound goes to `out`).
    fn prune(
        &self,
        node: &Node,
        region: &Region,
        (centre, radius): (Vec3A, f32),
        material: Vec3A,
        cutoff: f32,
        out: &mut Selection,
    ) -> bool {
        if !overlaps((node.lit_lo, node.lit_hi), (region.lo, region.hi)) {
            return true;
        }
        let d = centre - node.centre;
        let dist = d.length();
        let reach = radius + node.radius;
        // The largest (N.L)_+ kd + ks lobe per channel toward any of the lights.
        let mut most = material;
        if dist > reach {
            // Every direction from a light toward a hit lies within `half` of `d`.
            let half = subtended(reach, dist);
            let dir = d / dist;
            if let Some(emit) = node.emit {
                if emit.beyond(dir.dot(node.axis), half) {
                    return true;
                }
            }
            if behind(region, -dir, half) {
                return true;
            }
            if cutoff > 0.0 {
                most = most.min(reflectance(region, -dir, half));
            }
        }
        if cutoff > 0.0 {
            let r = box_distance((region.lo, region.hi), (node.lo, node.hi));
            let f = fatten_bound(node.attenuation, node.unattenuated, r);
            let m = most.max_element();
            if node.peak * m * f < cutoff {
                out.bound += node.total * m * f;
                return true;
            }
        }
        false
    }
}

/// A leaf over `sources`; `split` sets where its lights (or children) are.
fn node_of(sources: &[Source]) -> Node {
    let mut lo = Vec3A::splat(f32::INFINITY);
    let mut hi = Vec3A::splat(f32::NEG_INFINITY);
    let (mut lit_lo, mut lit_hi) = (lo, hi);
    let mut peak = 0.0f32;
    let mut attenuation = [f32::INFINITY; 3];
    let mut unattenuated = false;
    let mut axis = Vec3A::ZERO;
    let mut point = false;
    // A light entered once per piece of its cone counts once in `total`.
    let mut once: Vec<(u32, f32)> = sources.iter().map(|s| (s.index, s.peak)).collect();
    once.sort_unstable_by_key(|&(i, _)| i);
    once.dedup_by_key(|&mut (i, _)| i);
    for s in sources {
        lo = lo.min(s.position);
        hi = hi.max(s.position);
        lit_lo = lit_lo.min(s.lit.0);
        lit_hi = lit_hi.max(s.lit.1);
        peak = peak.max(s.peak);
        for (a, c) in attenuation.iter_mut().zip(s.attenuation) {
            *a = a.min(c);
        }
        unattenuated |= s.attenuation == [0.0; 3];
        point |= s.emit >= std::f32::consts::PI;
        axis += s.axis;
    }
    let total = once.iter().map(|&(_, p)| p).sum::<f32>();
    let emit = if point || axis.length() <= 1e-3 {
        std::f32::consts::PI
    } else {
        let axis = axis.normalize();
        sources
            .iter()
            .map(|s| angle(axis, s.axis) + s.emit)
            .fold(0.0f32, f32::max)
            .min(std::f32::consts::PI)
    };
    let centre = (lo + hi) * 0.5;
    Node {
        lo,
        hi,
        lit_lo,
        lit_hi,
        centre,
        radius: (hi - lo).length() * 0.5 * (1.0 + 1e-4) + pad(centre),
        axis: if axis.length() > 1e-3 {
            axis.normalize()
        } else {
            Vec3A::Z
        },
        emit: Angle::widened(emit),
        peak,
        total,
        attenuation,
        unattenuated,
        first: 0,
        count: sources.len() as u32,
    }
}

/// Spot light cones narrower than this (half-angle, radians) are entered in pieces.
const NARROW: f32 = std::f32::consts::FRAC_PI_3;
/// At most this many pieces per cone.
const PIECES: usize = 8;

/// Pushes `spot` once per piece of its cone inside `scene` (padded), each with the box of
/// that piece, so the tree groups spots by where they shine; none when the scene lies wholly
/// behind it; once, lighting all of `scene`, when the cone is wide.
///
/// A piece is the cone between two planes across its axis at distances `t0 < t1` from the
/// apex: the convex hull of two disks of radius `t tan(half)`, whose box along a world axis
/// `i` is the disks' centres plus or minus `r sqrt(1 - a_i^2)`. `t` runs over the scene box's
/// corners projected onto the axis, so every scene point in the cone is in some piece.
fn cone_pieces(spot: &Source, scene: (Vec3A, Vec3A), out: &mut Vec<Source>) {
    let half = spot.emit + MARGIN;
    if half >= NARROW {
        out.push(*spot);
        return;
    }
    let (lo, hi) = scene;
    let (p, a) = (spot.position, spot.axis);
    let (mut near, mut far) = (f32::INFINITY, f32::NEG_INFINITY);
    for k in 0..8 {
        let corner = Vec3A::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let t = (corner - p).dot(a);
        (near, far) = (near.min(t), far.max(t));
    }
    let slack = pad(p.abs().max(lo.abs()).max(hi.abs())) + (far - near).abs() * 1e-4;
    if !(far.is_finite() && near.is_finite() && slack.is_finite()) {
        out.push(*spot);
        return;
    }
    if far <= -slack {
        // The whole scene is behind the light.
        return;
    }
    let near = near.max(0.0);
    let far = far + slack;
    let tan = half.tan() * (1.0 + 1e-4);
    let n = ((far - near) / (2.0 * far * tan))
        .ceil()
        .clamp(1.0, PIECES as f32) as usize;
    let across = (Vec3A::ONE - a * a).max(Vec3A::ZERO).sqrt();
    for k in 0..n {
        let t0 = near + (far - near) * k as f32 / n as f32;
        let t1 = near + (far - near) * (k + 1) as f32 / n as f32;
        let (c0, c1) = (p + a * t0, p + a * t1);
        let (e0, e1) = (across * (t0 * tan + slack), across * (t1 * tan + slack));
        let box_lo = (c0 - e0).min(c1 - e1).max(lo) - Vec3A::splat(slack);
        let box_hi = (c0 + e0).max(c1 + e1).min(hi) + Vec3A::splat(slack);
        if box_lo.cmple(box_hi).all() {
            out.push(Source {
                key: (box_lo + box_hi) * 0.5,
                lit: (box_lo, box_hi),
                ..*spot
            });
        }
    }
}

/// Whether two boxes share a point.
#[inline(always)]
fn overlaps((alo, ahi): (Vec3A, Vec3A), (blo, bhi): (Vec3A, Vec3A)) -> bool {
    alo.cmple(bhi).all() && blo.cmple(ahi).all()
}

/// Light `i` with bound `b` over a region: skipped under the cutoff (its bound added to
/// `bound`), else kept.
#[inline(always)]
fn keep_or_bound(i: u32, b: f32, cutoff: f32, (kept, bound): (&mut Vec<u32>, &mut f32)) {
    if b < cutoff {
        *bound += b;
    } else {
        kept.push(i);
    }
}

/// The bound of one point or spot light's term over `region` (`None`: exactly 0 everywhere);
/// `cone` is a spot light's widened half-angle; the bound is tight (not only the exact tests)
/// with a `cutoff` above 0.
fn light_bound(
    (light, cone): (&Light, Option<Angle>),
    region: &Region,
    (centre, radius): (Vec3A, f32),
    (material, cutoff): (Vec3A, f32),
) -> Option<f32> {
    let tight = cutoff > 0.0;
    let (position, intensity, attenuation, axis) = match *light {
        Light::Point {
            position,
            intensity,
            attenuation,
        } => (position, intensity, attenuation, None),
        Light::Spot {
            position,
            axis,
            intensity,
            attenuation,
            exponent,
            ..
        } => (position, intensity, attenuation, Some((axis, exponent))),
        _ => return Some(f32::INFINITY),
    };
    if (intensity * material).max_element() == 0.0 {
        return None;
    }
    let d = centre - position;
    let dist = d.length();
    // The largest fspot (N.L)_+ kd + ks lobe per channel, without the attenuation.
    let mut most = material;
    if dist > radius {
        let half = subtended(radius, dist);
        let dir = d / dist;
        if let (Some((axis, exponent)), Some(cone)) = (axis, cone) {
            if cone.beyond(dir.dot(axis), half) {
                return None;
            }
            if !tight {
                // Only the exact tests: the bound is compared with a cutoff of 0.
            } else if let Some(c) = Angle::from(half).plus(Angle::MARGIN) {
                let fspot = power_bound(nearest_cos(dir.dot(axis), c), exponent);
                if fspot < 1.0 {
                    most *= fspot * (1.0 + 1e-4);
                }
            }
        }
        if behind(region, -dir, half) {
            return None;
        }
        if tight {
            most = most.min(reflectance(region, -dir, half));
        }
    }
    let b = (intensity * most).max_element();
    let r = point_box_distance(position, (region.lo, region.hi));
    Some(b * fatten_bound(attenuation, attenuation == [0.0; 3], r))
}

/// The largest `kd (N.L)_+ + ks lobe` per channel over `region` toward a light seen within
/// `half` (sine, cosine) of `to_light`: the normal cone bounds `N.L`, and, for Blinn's lobe,
/// the normal cone and the cone of half vectors `H = (L + V) / |L + V|` bound `N.H`.
///
/// The half vectors: with `L` within `half` of `to_light` and `V` within the view cone,
/// `|(L + V) - (to_light + eye)|` is at most the sum of the two chords `c`, so `H` lies within
/// `asin(c / |to_light + eye|)` of their sum's direction (while `c` is below that length).
/// Lobes are bounded with the region's smallest `ns`; Phong's is bounded by 1.
fn reflectance(region: &Region, to_light: Vec3A, half: (f32, f32)) -> Vec3A {
    let Some(spread) = region.spread() else {
        return region.diffuse + region.specular;
    };
    let n_l = spread
        .plus(Angle::from(half))
        .map_or(1.0, |a| nearest_cos(region.axis.dot(to_light), a));
    let mut lobe = 1.0;
    if !region.phong && region.shininess > 0.0 {
        let h = to_light + region.eye;
        let len = h.length();
        let chord = (2.0 - 2.0 * half.1).max(0.0).sqrt() * (1.0 + 1e-3) + region.eye_chord;
        if chord < 0.9 * len {
            let sin = chord / len;
            let off = Angle {
                sin,
                cos: (1.0 - sin * sin).sqrt(),
            };
            if let Some(a) = spread.plus(off) {
                let c = nearest_cos(region.axis.dot(h) / len, a).max(0.0);
                lobe = power_bound(c, region.shininess);
            }
        }
    }
    let slack = 1.0 + 1e-4;
    region.diffuse * (n_l * slack).min(1.0) + region.specular * lobe
}

/// An upper bound of `c^n` for `c` in [0, 1] and `n >= 0`, without `powf` (the lookup takes
/// one per light): `c^n = e^(n ln c) <= e^(-x)` with `x = n (1 - c)`, since `ln c <= c - 1`,
/// and `e^(-x) <= 1 / (1 + x + x^2/2 + x^3/6 + x^4/24)` for `x >= 0`; widened for rounding.
#[inline(always)]
fn power_bound(c: f32, n: f32) -> f32 {
    let x = n * (1.0 - c.clamp(0.0, 1.0));
    if x.is_nan() || x <= 0.0 {
        // n = 0, c = 1 or NaN: at most 1.
        return 1.0;
    }
    let e = 1.0 + x * (1.0 + x * 0.5 * (1.0 + x / 3.0 * (1.0 + x * 0.25)));
    (1.0 / e * (1.0 + 1e-4)).min(1.0)
}

/// The largest cosine between a direction at cosine `cos` to an axis and a direction within
/// `spread` of that axis: `cos(max(0, acos(cos) - spread))`.
#[inline(always)]
fn nearest_cos(cos: f32, spread: Angle) -> f32 {
    if cos.is_nan() || cos >= spread.cos {
        return 1.0;
    }
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    (cos * spread.cos + sin * spread.sin).min(1.0)
}

/// Whether every direction within `half` (sine, cosine) of `to_light` is at or beyond 90
/// degrees from every normal of the region's cone (so `N.L <= 0` at every hit).
#[inline(always)]
fn behind(region: &Region, to_light: Vec3A, half: (f32, f32)) -> bool {
    region
        .behind
        .is_some_and(|b| b.beyond(region.axis.dot(to_light), half))
}

/// The angle between unit vectors.
fn angle(a: Vec3A, b: Vec3A) -> f32 {
    a.dot(b).clamp(-1.0, 1.0).acos()
}

/// The largest `1 / (a + b r + c r^2)` of lights with coefficients at least `attenuation`
/// at distances at least `r` (1 where some light has none; the largest float where the
/// denominator can be 0).
fn fatten_bound([a, b, c]: [f32; 3], unattenuated: bool, r: f32) -> f32 {
    let denom = a + r * (b + r * c);
    let f = if denom > 0.0 {
        (1.0 / denom).min(f32::MAX)
    } else {
        f32::MAX
    };
    if unattenuated {
        f.max(1.0)
    } else {
        f
    }
}

/// Distance between two boxes (0 where they overlap), shortened for rounding.
fn box_distance((alo, ahi): (Vec3A, Vec3A), (blo, bhi): (Vec3A, Vec3A)) -> f32 {
    let gap = (blo - ahi).max(alo - bhi).max(Vec3A::ZERO);
    (gap.length() * (1.0 - 1e-4) - pad(ahi.abs().max(alo.abs()))).max(0.0)
}

/// Distance from a point to a box, shortened for rounding.
fn point_box_distance(p: Vec3A, b: (Vec3A, Vec3A)) -> f32 {
    box_distance(b, (p, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 150 narrow spot lights above and below the box from -1 to 1, aimed at random points
    /// of it.
    fn narrow_spots() -> Vec<SceneLight> {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..150)
            .map(|index| {
                let height = if index % 3 == 0 {
                    -2.0 - next()
                } else {
                    2.0 + next()
                };
                let position = Vec3A::new(next() * 6.0 - 3.0, height, next() * 6.0 - 3.0);
                let aim = Vec3A::new(next(), next(), next()) * 2.0 - Vec3A::ONE;
                SceneLight {
                    light: Light::Spot {
                        position,
                        axis: (aim - position).normalize(),
                        intensity: Vec3A::ONE,
                        attenuation: [1.0, 0.0, 0.0],
                        cos_cutoff: (4.0 + 10.0 * next()).to_radians().cos(),
                        exponent: 1.0,
                    },
                    cast_shadows: false,
                    index,
                }
            })
            .collect()
    }

    #[test]
    fn nearby_lists_keep_every_light_the_walk_keeps() {
        let lights = narrow_spots();
        let tree = LightTree::build(&lights, Some((Vec3A::splat(-1.0), Vec3A::ONE)));
        assert!(tree.near.is_some());
        let walking = LightTree {
            near: None,
            ..tree.clone()
        };
        let (mut listed, mut lists, mut outers, mut selected, mut below) = (0, 0, 0, 0, 0);
        let mut cached = Selection::default();
        let mut walked = Selection::default();
        for row in 0..4 {
            let (mut centre, mut outer) = (Vec3A::NAN, Vec3A::NAN);
            for k in 0..200 {
                // One band's tiles left to right: a few hits on a wavy floor.
                let x0 = -1.0 + 2.0 * k as f32 / 200.0;
                let z0 = -0.8 + 0.5 * row as f32;
                let points: Vec<Vec3A> = (0..6)
                    .map(|j| {
                        let (x, z) = (x0 + 0.002 * j as f32, z0 + 0.003 * (j % 3) as f32);
                        Vec3A::new(x, -0.5 + 0.1 * (3.0 * x).sin() * z, z)
                    })
                    .collect();
                let mut region = Region::empty(false);
                for &p in &points {
                    region.add(p, (Vec3A::splat(0.5), Vec3A::splat(0.3)), (20.0, false));
                }
                let eye = Vec3A::new(0.0, 3.0, 6.0);
                region.cones(
                    Each(points.iter().map(|_| Vec3A::Y)),
                    Each(points.iter().map(|&p| (eye - p).normalize())),
                );
                tree.select(&lights, &region, 0.0, false, &mut cached);
                walking.select(&lights, &region, 0.0, false, &mut walked);
                let near = &cached.near;
                listed += usize::from(near.inner.listed);
                if near.inner.centre != centre {
                    (lists, centre) = (lists + 1, near.inner.centre);
                }
                if near.outer.centre != outer {
                    (outers, outer) = (outers + 1, near.outer.centre);
                }
                selected += cached.lights.len();
                below += cached.lights.iter().filter(|&&i| i % 3 == 0).count();
                for i in &walked.lights {
                    assert!(cached.lights.contains(i), "row {row}, tile {k}: light {i}");
                }
                // Any other light the list keeps lights no hit: it is outside the cone or
                // behind the floor.
                for &i in cached.lights.iter().filter(|i| !walked.lights.contains(i)) {
                    let Light::Spot {
                        position,
                        axis,
                        cos_cutoff,
                        ..
                    } = lights[i as usize].light
                    else {
                        unreachable!()
                    };
                    for &p in &points {
                        let cos = (p - position).normalize().dot(axis);
                        let lit = cos >= cos_cutoff && (position - p).dot(Vec3A::Y) > 0.0;
                        assert!(!lit, "row {row}, tile {k}: light {i} at {p}");
                    }
                }
            }
        }
        // The lists were used, each by several tiles (and each outer list by several inner
        // ones), and the tiles were lit.
        assert!(listed > 700, "{listed} of 800 tiles used lists");
        assert!(lists < 800 / 3, "{lists} lists for 800 tiles");
        assert!(outers < lists / 2, "{outers} outer lists for {lists}");
        assert!(selected > 800, "{selected} lights over 800 tiles");
        // The lights below the floor are behind every hit.
        assert_eq!(below, 0);
    }

    #[test]
    fn the_power_bound_is_above_the_power_and_falls_with_it() {
        for i in 0..=1000 {
            let c = i as f32 / 1000.0;
            for n in [0.0f32, 0.5, 1.0, 2.0, 8.0, 64.0, 700.0, 1e5] {
                let b = power_bound(c, n);
                let p = (c as f64).powf(n as f64);
                assert!(b as f64 >= p, "{c}^{n} = {p} above its bound {b}");
                assert!(b <= 1.0);
                // Near 1, where lobes and spot falloffs are lit, within a small factor: at
                // most e^x / (1 + x + ... + x^4 / 24) (7 at x = n (1 - c) = 8) from the
                // polynomial times e^(n (c - 1 - ln c)) (1.5 at c = 0.9) from the logarithm.
                let x = n as f64 * (1.0 - c as f64);
                if c >= 0.9 && x <= 8.0 {
                    assert!((b as f64) < 12.0 * p, "{c}^{n}: bound {b} for {p}");
                }
            }
        }
        assert_eq!(power_bound(f32::NAN, 2.0), 1.0);
        assert_eq!(power_bound(0.3, 0.0), 1.0);
    }
}
