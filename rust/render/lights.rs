//! Which lights a tile shades: the lights that can reach its hits, looked up once per tile
//! pass in a tree over the lights built once per render (`LightTree::build` in `Plan::new`).
//!
//! A tile's hits are summed up as a `Region`: the box of their shading points, a cone bounding
//! their shading normals, and the largest `kd` and `ks` of their materials per channel.
//! `LightTree::select` drops a light (or a whole subtree of them) when its term is exactly 0
//! at every hit of the region, so the image does not change bit for bit:
//! - a spot light whose cone misses the region's bounding sphere;
//! - a light behind every hit's hemisphere: `N.L <= 0` for every normal in the normal cone and
//!   every direction from the region to the light (the model lights nothing there);
//! - a light whose intensity times `kd + ks` is zero in every channel.
//!
//! Every such test is conservative: angles get a margin (`MARGIN`) and the sphere a padding
//! well above f32 rounding, so a light that lights one lane is always kept.
//!
//! With a cutoff `eps > 0` (opt-in), a light whose largest possible term over the region,
//! `max_c I_c (kd_c + ks_c) * fatten(r_min) * fspot_max` (with `N.L <= 1`, `spec <= 1`,
//! `fspot <= 1`, `r_min` the distance from the light to the region's box), is below `eps` is
//! skipped too, and its bound is added to the region's error bound. A subtree is skipped at
//! once when its bound for any one light is below `eps`: then it adds the sum of its lights'
//! intensities times the same factors, an upper bound of what its lights would add.
//!
//! The selection comes back in the order the kernel sums lights (`Plan::lights` for the
//! general kernel, directional then point then spot lights for the fixed ones), so the sum's
//! rounding is the one without culling.

use glam::Vec3A;

use crate::scene::light::{Light, SceneLight};

/// Angle margin of the exact tests, in radians: far above the rounding of a unit vector's
/// angle in f32 (about 1e-7 away from 0 and pi, 3e-4 next to them, where `acos` is steep).
const MARGIN: f32 = 2e-3;
/// Lights per leaf of the tree.
const LEAF: usize = 4;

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
    /// Largest `kd` and `ks` of the hits' materials, per channel.
    pub(crate) diffuse: Vec3A,
    pub(crate) specular: Vec3A,
}

impl Region {
    /// An empty region, to grow with `add`.
    pub(crate) fn empty() -> Self {
        Region {
            lo: Vec3A::splat(f32::INFINITY),
            hi: Vec3A::splat(f32::NEG_INFINITY),
            axis: Vec3A::ZERO,
            behind: None,
            diffuse: Vec3A::ZERO,
            specular: Vec3A::ZERO,
        }
    }

    /// Adds a hit's point and material (normals come in `normals`).
    #[inline(always)]
    pub(crate) fn add(&mut self, point: Vec3A, diffuse: Vec3A, specular: Vec3A) {
        self.lo = self.lo.min(point);
        self.hi = self.hi.max(point);
        self.diffuse = self.diffuse.max(diffuse);
        self.specular = self.specular.max(specular);
    }

    /// Sets the normal cone from the unit shading normals `normals` (called after `add`): the
    /// axis is their normalised sum, the half-angle the largest angle to it.
    pub(crate) fn normals(&mut self, normals: impl Iterator<Item = Vec3A> + Clone) {
        let sum = normals.clone().fold(Vec3A::ZERO, |s, n| s + n);
        let len = sum.length();
        if len.is_nan() || len <= 1e-3 {
            (self.axis, self.behind) = (Vec3A::Z, None);
            return;
        }
        let axis = sum / len;
        let c = normals
            .fold(1.0f32, |c, n| c.min(n.dot(axis)))
            .clamp(-1.0, 1.0);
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

/// An angle in `[0, PI]` as its cosine and sine, so the tests compare cosines (no `acos` in
/// the lookup).
#[derive(Clone, Copy, Debug)]
struct Angle {
    cos: f32,
    sin: f32,
}

impl Angle {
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
}

/// A node of the tree: the box of its lights' positions, the cone their light leaves in, and
/// what bounds their terms.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vec3A,
    hi: Vec3A,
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
    /// Indices into `Plan::lights` of the tree's lights, leaf by leaf.
    order: Vec<u32>,
    /// Indices into `Plan::lights` of the directional lights.
    directional: Vec<u32>,
    /// Summation rank of each of `Plan::lights` in the fixed kernels (typed order).
    rank: Vec<u32>,
    /// Indices into `Plan::lights` in that order.
    typed: Vec<u32>,
    /// Each of `Plan::lights`' cone half-angle widened by `MARGIN` (spot lights).
    cones: Vec<Option<Angle>>,
}

/// What one light reaches from: its position (none for directional lights) and emission.
struct Source {
    index: u32,
    position: Vec3A,
    axis: Vec3A,
    /// Half-angle of its emission cone (`PI` for a point light).
    emit: f32,
    peak: f32,
    attenuation: [f32; 3],
}

impl LightTree {
    /// The tree over `lights` (`Plan::lights`: no ambient lights).
    pub fn build(lights: &[SceneLight]) -> Self {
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
        let mut directional = Vec::new();
        let mut sources = Vec::new();
        for (i, l) in lights.iter().enumerate() {
            let index = i as u32;
            match l.light {
                Light::Directional { .. } => directional.push(index),
                Light::Point {
                    position,
                    intensity,
                    attenuation,
                } => sources.push(Source {
                    index,
                    position,
                    axis: Vec3A::Z,
                    emit: std::f32::consts::PI,
                    peak: intensity.max_element(),
                    attenuation,
                }),
                Light::Spot {
                    position,
                    axis,
                    intensity,
                    attenuation,
                    cos_cutoff,
                    ..
                } => sources.push(Source {
                    index,
                    position,
                    axis,
                    emit: cos_cutoff.clamp(-1.0, 1.0).acos(),
                    peak: intensity.max_element(),
                    attenuation,
                }),
                Light::Ambient { .. } => {}
            }
        }
        let mut tree = LightTree {
            nodes: Vec::new(),
            order: Vec::with_capacity(sources.len()),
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
            return;
        }
        let extent = self.nodes[n].hi - self.nodes[n].lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = sources.len() / 2;
        sources.select_nth_unstable_by(mid, |a, b| a.position[axis].total_cmp(&b.position[axis]));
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
        out.lights.clear();
        out.bound = 0.0;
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
        for &i in &self.directional {
            if let Light::Directional {
                to_light,
                intensity,
            } = lights[i as usize].light
            {
                if behind(region, to_light, (0.0, 1.0)) {
                    continue;
                }
                let b = (intensity * material).max_element();
                if b == 0.0 {
                    continue;
                }
                if b < cutoff {
                    out.bound += b;
                    continue;
                }
                out.lights.push(i);
            }
        }
        if !self.nodes.is_empty() {
            let mut stack = [0u32; 64];
            let mut top = 1;
            while top > 0 {
                top -= 1;
                let node = &self.nodes[stack[top] as usize];
                if self.prune(node, region, (centre, radius), m, cutoff, out) {
                    continue;
                }
                if node.count == 0 {
                    stack[top] = node.first;
                    stack[top + 1] = node.first + 1;
                    top += 2;
                    continue;
                }
                let leaf = &self.order[node.first as usize..(node.first + node.count) as usize];
                for &i in leaf {
                    if let Some(b) = light_bound(
                        &lights[i as usize].light,
                        self.cones[i as usize],
                        region,
                        (centre, radius),
                        material,
                    ) {
                        if b < cutoff {
                            out.bound += b;
                        } else {
                            out.lights.push(i);
                        }
                    }
                }
            }
        }
        if typed {
            out.lights.sort_unstable_by_key(|&i| self.rank[i as usize]);
        } else {
            out.lights.sort_unstable();
        }
    }

    /// Whether the node's lights can all be left out for `region`: exactly (none reaches a hit)
    /// or under the cutoff (then its bound goes to `out`).
    fn prune(
        &self,
        node: &Node,
        region: &Region,
        (centre, radius): (Vec3A, f32),
        m: f32,
        cutoff: f32,
        out: &mut Selection,
    ) -> bool {
        let d = centre - node.centre;
        let dist = d.length();
        let reach = radius + node.radius;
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
        }
        if cutoff > 0.0 {
            let r = box_distance((region.lo, region.hi), (node.lo, node.hi));
            let f = fatten_bound(node.attenuation, node.unattenuated, r);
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
    let (mut peak, mut total) = (0.0f32, 0.0f32);
    let mut attenuation = [f32::INFINITY; 3];
    let mut unattenuated = false;
    let mut axis = Vec3A::ZERO;
    let mut point = false;
    for s in sources {
        lo = lo.min(s.position);
        hi = hi.max(s.position);
        peak = peak.max(s.peak);
        total += s.peak;
        for (a, c) in attenuation.iter_mut().zip(s.attenuation) {
            *a = a.min(c);
        }
        unattenuated |= s.attenuation == [0.0; 3];
        point |= s.emit >= std::f32::consts::PI;
        axis += s.axis;
    }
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

/// The bound of one point or spot light's term over `region` (`None`: exactly 0 everywhere);
/// `cone` is a spot light's widened half-angle.
fn light_bound(
    light: &Light,
    cone: Option<Angle>,
    region: &Region,
    (centre, radius): (Vec3A, f32),
    material: Vec3A,
) -> Option<f32> {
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
            ..
        } => (position, intensity, attenuation, Some(axis)),
        _ => return Some(f32::INFINITY),
    };
    let b = (intensity * material).max_element();
    if b == 0.0 {
        return None;
    }
    let d = centre - position;
    let dist = d.length();
    if dist > radius {
        let half = subtended(radius, dist);
        let dir = d / dist;
        if let (Some(axis), Some(cone)) = (axis, cone) {
            if cone.beyond(dir.dot(axis), half) {
                return None;
            }
        }
        if behind(region, -dir, half) {
            return None;
        }
    }
    let r = point_box_distance(position, (region.lo, region.hi));
    Some(b * fatten_bound(attenuation, attenuation == [0.0; 3], r))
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
