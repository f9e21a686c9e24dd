//! Light selection against shading every light: the same image bit for bit on every path
//! (lanes, one hit with terms and mirrors, adaptive, the general kernel, single rays), fewer
//! lights per tile, and a cutoff whose reported bound holds: over whole frames, and at every
//! hit of random regions against the textbook terms of the lights it skips.

use std::sync::Arc;

use glam::{DMat4, DVec3, Vec3A};

use crate::accel::bvh::BuildQuality;
use crate::accel::geometry::Geometry;
use crate::render::film::Frame;
use crate::render::lights::{Each, LightTree, Region, Selection};
use crate::render::plan::{Options, Outputs};
use crate::render::{render, render_with, General, Progress, Stats};
use crate::scene::instance::Instance;
use crate::scene::light::{Light, SceneLight};
use crate::scene::mesh::Mesh;
use crate::scene::place::{place, CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};

/// xorshift64*, in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn unit(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

/// A smooth UV sphere of radius 1 at the origin.
fn sphere() -> Arc<Mesh> {
    let (rings, segments) = (16, 24);
    let mut v = Vec::new();
    for i in 0..=rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            let p = DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            v.extend(p.to_array().map(|c| c as f32));
        }
    }
    let mut f = Vec::new();
    for i in 0..rings as i64 {
        for j in 0..segments as i64 {
            let a = i * segments as i64 + j;
            let b = i * segments as i64 + (j + 1) % segments as i64;
            let (c, d) = (a + segments as i64, b + segments as i64);
            f.extend([a, c, b, b, c, d]);
        }
    }
    let normals = v.clone();
    Arc::new(Mesh::new(&v, &f, Some(&normals)).unwrap())
}

fn quad() -> Arc<Mesh> {
    let v = [
        -1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0,
    ];
    Arc::new(Mesh::new(&v, &[0, 1, 2, 0, 2, 3], None).unwrap())
}

/// Three spheres on a floor before a mirror wall, lit by `n` random point and narrow spot
/// lights (some behind the scene, some casting shadows) and two directional lights; one
/// sphere has no `kd` or `ks`.
/// The test scene with `n` random point and spot lights, or (`narrow`) `n` spot lights of 2 to
/// 25 degrees, the lights whose lookups keep `Nearby` lists.
fn scene(seed: u64, n: usize, narrow: bool) -> (Geometry, Vec<LightSpec>, Vec<MaterialSpec>) {
    let mut rng = Rng(seed | 1);
    let (ball, floor) = (sphere(), quad());
    let at = |m: DMat4, mesh: &Arc<Mesh>| Instance {
        mesh: mesh.clone(),
        world_from_object: m,
    };
    let instances = vec![
        at(DMat4::from_scale(DVec3::splat(4.0)), &floor),
        at(DMat4::from_translation(DVec3::new(0.0, 1.0, 0.0)), &ball),
        at(
            DMat4::from_translation(DVec3::new(-2.2, 0.7, 0.6))
                * DMat4::from_scale(DVec3::splat(0.7)),
            &ball,
        ),
        at(
            DMat4::from_translation(DVec3::new(2.0, 0.6, -0.5))
                * DMat4::from_scale(DVec3::splat(0.6)),
            &ball,
        ),
        at(
            DMat4::from_translation(DVec3::new(0.0, 2.0, -3.0))
                * DMat4::from_rotation_x(std::f64::consts::FRAC_PI_2)
                * DMat4::from_scale(DVec3::new(4.0, 1.0, 2.0)),
            &floor,
        ),
    ];
    let geometry = Geometry::build_flat(&instances, BuildQuality::Fast).unwrap();
    let mut materials = vec![MaterialSpec::default(); instances.len()];
    materials[1].specular = [0.6; 3];
    materials[2].diffuse = [0.0; 3];
    materials[2].specular = [0.0; 3];
    materials[2].emissive = [0.3, 0.1, 0.0];
    materials[4].reflectivity = [0.5; 3];
    let mut lights = vec![
        LightSpec {
            kind: LightKind::Ambient,
            intensity: [0.05; 3],
            cast_shadows: false,
        },
        LightSpec {
            kind: LightKind::Directional {
                direction: [-0.3, -1.0, -0.4],
            },
            intensity: [0.3; 3],
            cast_shadows: true,
        },
        // From below the floor: behind every hit of the floor's tiles.
        LightSpec {
            kind: LightKind::Directional {
                direction: [0.1, 1.0, 0.2],
            },
            intensity: [0.2; 3],
            cast_shadows: false,
        },
    ];
    for i in 0..n {
        let position = DVec3::new(
            rng.range(-5.0, 5.0),
            rng.range(-1.5, 4.0),
            rng.range(-4.0, 4.0),
        );
        let attenuation = [
            rng.range(0.5, 1.0),
            rng.range(0.0, 0.5),
            rng.range(1.0, 20.0),
        ];
        let intensity = [
            rng.range(0.0, 1.0),
            rng.range(0.0, 1.0),
            rng.range(0.0, 1.0),
        ];
        let kind = if i % 2 == 0 && !narrow {
            LightKind::Point {
                position: position.to_array(),
                attenuation,
            }
        } else {
            // Aimed near the scene's centre or anywhere.
            let aim = if i % 4 == 1 {
                (DVec3::new(rng.range(-2.0, 2.0), 0.5, rng.range(-1.0, 1.0)) - position).normalize()
            } else {
                rng.unit()
            };
            LightKind::Spot {
                position: position.to_array(),
                direction: aim.to_array(),
                attenuation,
                cutoff_deg: rng.range(2.0, 25.0),
                exponent: rng.range(0.0, 8.0),
            }
        };
        lights.push(LightSpec {
            kind,
            intensity,
            cast_shadows: i % 5 == 0,
        });
    }
    (geometry, lights, materials)
}

/// Renders the scene at 64x48 with `options`, selecting lights (`cull`) or shading every one;
/// with the general kernel if `general`.
fn shot(
    (geometry, lights, materials): &(Geometry, Vec<LightSpec>, Vec<MaterialSpec>),
    options: &Options,
    cull: bool,
    general: bool,
) -> (Frame, Stats) {
    let spec = RenderSpec {
        camera: CameraSpec::look_at(
            [0.5, 3.0, 7.0],
            [0.0, 0.8, -0.5],
            [0.0, 1.0, 0.0],
            50.0,
            64,
            48,
        ),
        lights: lights.clone(),
        materials: materials.clone(),
        options: options.clone(),
    };
    let (camera, mut plan) = place(&spec, geometry).unwrap();
    plan.cull_lights = cull;
    if general {
        let k = General(plan.effects);
        render_with(k, geometry, &camera, &plan, &Progress::default()).unwrap()
    } else {
        render(geometry, &camera, &plan, &Progress::default()).unwrap()
    }
}

fn options(outputs: &[&str], lights: usize) -> Options {
    Options {
        outputs: Outputs::parse(outputs, lights).unwrap(),
        background: [0.02, 0.03, 0.05],
        ..Options::default()
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn culling_leaves_every_path_bit_identical() {
    for (seed, narrow) in [
        (1u64, false),
        (7, false),
        (42, false),
        (5, true),
        (13, true),
    ] {
        let s = scene(seed, 120, narrow);
        let n = s.1.len();
        let lanes = Options {
            max_depth: 0,
            ..options(&["color"], n)
        };
        let cases = [
            ("lanes", lanes.clone(), false),
            ("lanes, general kernel", lanes.clone(), true),
            (
                "lanes, single rays",
                Options {
                    packets: false,
                    ..lanes.clone()
                },
                false,
            ),
            (
                "adaptive",
                Options {
                    spp: 8,
                    tolerance: Some(0.02),
                    ..options(&["color", "sample_count"], n)
                },
                false,
            ),
            (
                "mirrors",
                Options {
                    max_depth: 3,
                    ..options(&["color"], n)
                },
                false,
            ),
            ("mirrors, general kernel", options(&["color"], n), true),
            (
                "terms",
                options(&["color", "diffuse", "specular", "light:5"], n),
                false,
            ),
        ];
        for (what, o, general) in &cases {
            let (a, sa) = shot(&s, o, true, *general);
            let (b, sb) = shot(&s, o, false, *general);
            let at = format!("seed {seed}, {what}");
            assert_eq!(bits(&a.color), bits(&b.color), "{at}: colour");
            for ((name, x), (_, y)) in a.terms.iter().zip(&b.terms) {
                assert_eq!(bits(x), bits(y), "{at}: {name}");
            }
            assert_eq!(a.sample_count, b.sample_count, "{at}");
            assert!(
                sa.lights_per_tile() < 0.8 * sb.lights_per_tile(),
                "{at}: {} lights per tile against {}",
                sa.lights_per_tile(),
                sb.lights_per_tile()
            );
            assert!(sa.shadow_rays <= sb.shadow_rays, "{at}");
            assert_eq!(sa.cutoff_bound, 0.0, "{at}");
        }
    }
}

#[test]
fn the_cutoff_error_stays_within_its_bound() {
    for (seed, narrow) in [
        (3u64, false),
        (11, false),
        (29, false),
        (64, false),
        (8, true),
    ] {
        let s = scene(seed, 200, narrow);
        let n = s.1.len();
        let (exact, se) = shot(&s, &options(&["color"], n), true, false);
        let mut last = 0.0f32;
        for eps in [1e-4f64, 1e-3, 1.0 / 255.0, 0.05] {
            let o = Options {
                light_cutoff: eps,
                ..options(&["color"], n)
            };
            let (cut, sc) = shot(&s, &o, true, false);
            let worst = exact
                .color
                .iter()
                .zip(&cut.color)
                .map(|(a, b)| (a - b).abs() - 1e-6 * a.abs())
                .fold(0.0f32, f32::max);
            let at = format!("seed {seed}, eps {eps}");
            assert!(
                worst <= sc.cutoff_bound,
                "{at}: error {worst} above the bound {}",
                sc.cutoff_bound
            );
            if eps >= 1.0 / 255.0 {
                assert!(sc.cutoff_bound > 0.0, "{at}: nothing skipped");
                assert!(sc.lights_per_tile() < se.lights_per_tile(), "{at}");
            }
            assert!(sc.cutoff_bound >= last, "{at}: a larger cutoff skips more");
            last = sc.cutoff_bound;
        }
    }
}

/// The textbook term of `light` at a point (f64): `fspot fatten I [kd (N.L)_+ + ks lobe]`,
/// with Blinn's `(N.H)_+^ns` or Phong's `(R.V)_+^ns`; the largest channel.
fn term(light: &Light, (p, n, v): (DVec3, DVec3, DVec3), (kd, ks, ns, phong): Lobe) -> f64 {
    let d3 = |v: Vec3A| v.as_dvec3();
    let (l, intensity, f) = match *light {
        Light::Directional {
            to_light,
            intensity,
        } => (d3(to_light).normalize(), d3(intensity), 1.0),
        Light::Point {
            position,
            intensity,
            attenuation: [a, b, c],
        } => {
            let to = d3(position) - p;
            let r = to.length();
            let f = 1.0 / (a as f64 + b as f64 * r + c as f64 * r * r);
            (to / r, d3(intensity), f)
        }
        Light::Spot {
            position,
            axis,
            intensity,
            attenuation: [a, b, c],
            cos_cutoff,
            exponent,
        } => {
            let to = d3(position) - p;
            let r = to.length();
            let cos = -(to / r).dot(d3(axis));
            if cos < cos_cutoff as f64 {
                return 0.0;
            }
            let f =
                cos.max(0.0).powf(exponent as f64) / (a as f64 + b as f64 * r + c as f64 * r * r);
            (to / r, d3(intensity), f)
        }
        Light::Ambient { .. } => return 0.0,
    };
    let n_l = n.dot(l);
    if n_l <= 0.0 {
        return 0.0;
    }
    let cosine = if phong {
        (2.0 * n_l * n - l).dot(v)
    } else {
        n.dot((l + v).normalize())
    };
    let lobe = cosine.clamp(0.0, 1.0).powf(ns as f64);
    (intensity * f * (d3(kd) * n_l + d3(ks) * lobe)).max_element()
}

/// `kd`, `ks`, `ns` and whether the lobe is Phong's.
type Lobe = (Vec3A, Vec3A, f32, bool);

/// A unit vector within `spread` radians of `axis`.
fn within(rng: &mut Rng, axis: DVec3, spread: f64) -> DVec3 {
    loop {
        let u = rng.unit();
        if u.angle_between(axis) <= spread {
            return u;
        }
    }
}

#[test]
fn every_skipped_light_stays_within_its_bound_at_every_hit() {
    // Random clusters of hits (points in a small box, normals in a cone, a viewer), random
    // lights around them and random materials: at each hit, the terms of the lights the cutoff
    // skips sum to at most the selection's bound, and with no cutoff every light with a term
    // somewhere is selected.
    let mut rng = Rng(0x0b0b_5eed);
    let (mut skipped, mut kept) = (0usize, 0usize);
    let mut tightest = f64::INFINITY;
    for round in 0..300 {
        let centre = DVec3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        );
        let size = [0.01, 0.1, 0.5][round % 3];
        let axis = rng.unit();
        let spread = [0.05, 0.4, 1.2, 2.5][round % 4];
        let eye = centre + rng.unit() * rng.range(1.0, 6.0);
        let lobes: Vec<Lobe> = (0..3)
            .map(|k| {
                let ns = [0.0, 1.0, 8.0, 64.0, 700.0][(round + k) % 5];
                // Every other round purely specular, so the lobe's bound decides.
                let kd = Vec3A::new(rng.next() as f32, rng.next() as f32, rng.next() as f32)
                    * (round % 2) as f32;
                let ks = Vec3A::splat(rng.next() as f32);
                (kd, ks, ns, (round + k) % 7 == 0)
            })
            .collect();
        let hits: Vec<(DVec3, DVec3, DVec3, Lobe)> = (0..24)
            .map(|k| {
                let p = centre
                    + DVec3::new(
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                    ) * size;
                let n = within(&mut rng, axis, spread);
                ((p), n, (eye - p).normalize(), lobes[k % 3])
            })
            .collect();
        let mut region = Region::empty(true);
        for &(p, _, _, (kd, ks, ns, phong)) in &hits {
            region.add(p.as_vec3a(), (kd, ks), (ns, phong));
        }
        region.cones(
            Each(hits.iter().map(|h| h.1.as_vec3a())),
            Each(hits.iter().map(|h| h.2.as_vec3a())),
        );
        let lights: Vec<SceneLight> = (0..60)
            .map(|i| {
                // Half of them near the mirror image of the viewer: highlights in the region.
                let toward = if i % 2 == 0 {
                    let v = (eye - centre).normalize();
                    within(&mut rng, 2.0 * v.dot(axis) * axis - v, 0.3)
                } else {
                    rng.unit()
                };
                let position = centre + toward * rng.range(0.05, 4.0);
                let intensity = Vec3A::new(rng.next() as f32, rng.next() as f32, 0.3) * 0.2;
                let attenuation = [1.0, rng.range(0.0, 1.0) as f32, rng.range(0.0, 30.0) as f32];
                let light = match i % 3 {
                    0 => Light::Point {
                        position: position.as_vec3a(),
                        intensity,
                        attenuation,
                    },
                    1 => Light::Spot {
                        position: position.as_vec3a(),
                        axis: within(&mut rng, (centre - position).normalize(), 0.6).as_vec3a(),
                        intensity,
                        attenuation,
                        cos_cutoff: rng.range(2f64, 40.0).to_radians().cos() as f32,
                        exponent: rng.range(0.0, 10.0) as f32,
                    },
                    _ => Light::Directional {
                        to_light: rng.unit().as_vec3a(),
                        intensity: intensity * 0.05,
                    },
                };
                SceneLight {
                    light,
                    cast_shadows: false,
                    index: i,
                }
            })
            .collect();
        let scene = (centre - 5.0).as_vec3a();
        let tree = LightTree::build(&lights, Some((scene, (centre + 5.0).as_vec3a())));
        let mut out = Selection::default();
        for (cutoff, typed) in [
            (0.0f32, false),
            (1e-3, true),
            (1.0 / 255.0, false),
            (0.03, true),
        ] {
            tree.select(&lights, &region, cutoff, typed, &mut out);
            let chosen: Vec<bool> = (0..lights.len() as u32)
                .map(|i| out.lights.contains(&i))
                .collect();
            for &(p, n, v, lobe) in &hits {
                let mut missed = 0.0;
                for (l, &kept) in lights.iter().zip(&chosen) {
                    if !kept {
                        let t = term(&l.light, (p, n, v), lobe);
                        missed += t;
                        if cutoff == 0.0 {
                            assert!(t < 1e-7, "round {round}: a light with term {t} was culled");
                        }
                    }
                }
                assert!(
                    missed <= out.bound as f64 * (1.0 + 1e-4) + 1e-7,
                    "round {round}, cutoff {cutoff}: skipped terms sum to {missed}, bound {}",
                    out.bound
                );
                if missed > 1e-4 {
                    tightest = tightest.min(out.bound as f64 / missed);
                }
            }
            kept += out.lights.len();
            skipped += chosen.iter().filter(|&&c| !c).count();
        }
    }
    assert!(
        skipped > 1000 && kept > 1000,
        "{skipped} skipped, {kept} kept"
    );
    eprintln!("tightest bound over the skipped terms: {tightest:.3}");
}
