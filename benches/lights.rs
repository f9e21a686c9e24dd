//! Criterion benches of many lights (issue 17) on the benchmark bunny at 1920x1080, in one
//! run: its own three lights (the baseline), `N` point lights spread over the scene, and 200
//! narrow spot lights aimed at the bunny, each with the lights selected per tile (the default)
//! against every light at every hit (`Plan::cull_lights = false`, the loop before selection).
//!
//! The many-lights scenes: `N` white point lights uniform in the bunny's box grown by a
//! quarter of its size on every side, `attenuation = (1, 0, 40)`, the same total intensity for
//! every `N` (each light `50 / N`), beside the scene's ambient light; the 200 spots stand on a
//! dome over the bunny, 6-degree cones (half-angle; and again at 3 degrees) aimed at random
//! points of its box, intensity 2 each.
//! Before timing, the selected image is checked bit for bit against every light's, and the
//! cutoff's largest pixel error against its reported bound (1,000 lights; exact at 10,000
//! would take minutes a frame); the figures are printed.
//!
//! Run: `cargo bench --bench lights` (set `PHONGTRACE_PEERS_DIR` if the shared folder lives
//! elsewhere; `PHONGTRACE_THREADS` sets the worker count, default 2).

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DVec3;

use phongtrace::scene::place::{LightKind, LightSpec, RenderSpec};
use phongtrace::{render, with_threads, Camera, Frame, Geometry, Plan, Progress};

mod common;
use common::{plan_for, setup, time_render};

/// xorshift64*, in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn within(&mut self, lo: DVec3, hi: DVec3) -> DVec3 {
        lo + (hi - lo) * DVec3::new(self.next(), self.next(), self.next())
    }
}

/// The ambient light of the scene and `n` point lights over `(lo, hi)`.
fn points(ambient: &LightSpec, (lo, hi): (DVec3, DVec3), n: usize) -> Vec<LightSpec> {
    let mut rng = Rng(0x5eed_1a11_0000 + n as u64);
    let grow = (hi - lo) * 0.25;
    let mut lights = vec![*ambient];
    lights.extend((0..n).map(|_| LightSpec {
        kind: LightKind::Point {
            position: rng.within(lo - grow, hi + grow).to_array(),
            attenuation: [1.0, 0.0, 40.0],
        },
        intensity: [50.0 / n as f64; 3],
        cast_shadows: false,
    }));
    lights
}

/// The ambient light and `n` narrow spots (half-angle `cutoff_deg`) on a dome over `(lo, hi)`,
/// aimed into it.
fn spots(
    ambient: &LightSpec,
    (lo, hi): (DVec3, DVec3),
    n: usize,
    cutoff_deg: f64,
) -> Vec<LightSpec> {
    let mut rng = Rng(0x5907_0000 + n as u64);
    let (centre, radius) = ((lo + hi) * 0.5, (hi - lo).length());
    let mut lights = vec![*ambient];
    lights.extend((0..n).map(|_| {
        let (azimuth, height) = (rng.next() * std::f64::consts::TAU, 0.2 + 0.8 * rng.next());
        let flat = (1.0 - height * height).sqrt();
        let at = centre + radius * DVec3::new(flat * azimuth.cos(), height, flat * azimuth.sin());
        let aim = rng.within(lo, hi);
        LightSpec {
            kind: LightKind::Spot {
                position: at.to_array(),
                direction: (aim - at).to_array(),
                attenuation: [1.0, 0.0, 0.1],
                cutoff_deg,
                exponent: 2.0,
            },
            intensity: [2.0; 3],
            cast_shadows: false,
        }
    }));
    lights
}

/// The plan of `spec` with `lights`, light selection on or off, and `cutoff`.
fn plan_of(spec: &RenderSpec, g: &Geometry, lights: &[LightSpec], cull: bool, cutoff: f64) -> Plan {
    let spec = RenderSpec {
        options: phongtrace::Options {
            light_cutoff: cutoff,
            ..spec.options.clone()
        },
        ..spec.clone()
    };
    let mut plan = plan_for(&spec, g, lights, spec.materials[0].clone(), 1, &["color"]);
    plan.cull_lights = cull;
    plan
}

fn benches(c: &mut Criterion) {
    let (threads, bench, geometry, spec) = setup();
    let (camera, three) = phongtrace::scene::place::place(&spec, &geometry).unwrap();
    let camera: &Camera = &camera;
    let progress = Progress::default();
    let run = |p: &Plan| with_threads(threads, || render(&geometry, camera, p, &progress)).unwrap();
    // The bunny's box in world space.
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for i in &bench.instances {
        for p in &i.mesh.positions {
            let w = i.world_from_object.transform_point3(p.as_dvec3());
            (lo, hi) = (lo.min(w), hi.max(w));
        }
    }
    let ambient = spec.lights[0];
    let bits = |f: &Frame| f.color.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
    let cutoff = 1.0 / 255.0;

    let mut rows: Vec<(String, Plan)> = vec![("three_lights".into(), three.clone())];
    for n in [1000usize, 10_000] {
        let lights = points(&ambient, (lo, hi), n);
        let cut = plan_of(&spec, &geometry, &lights, true, cutoff);
        let (k, sk) = run(&cut);
        eprintln!(
            "{n} point lights, cutoff 1/255: {:.1} lights per tile, bound {:.5}",
            sk.lights_per_tile(),
            sk.cutoff_bound
        );
        if n == 1000 {
            // Exact: selected against every light; the cutoff's error against its bound.
            let exact = plan_of(&spec, &geometry, &lights, true, 0.0);
            let every = plan_of(&spec, &geometry, &lights, false, 0.0);
            let (e, se) = run(&exact);
            assert!(
                bits(&run(&every).0) == bits(&e),
                "selection changes the image"
            );
            let worst = e
                .color
                .iter()
                .zip(&k.color)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            eprintln!(
                "{n} point lights, exact: {:.1} lights per tile; the cutoff's largest error {worst:.5}",
                se.lights_per_tile()
            );
            assert!(
                worst <= sk.cutoff_bound,
                "the cutoff's error passes its bound"
            );
            rows.push((format!("points_{n}_every_light"), every));
            rows.push((format!("points_{n}_exact"), exact));
        }
        rows.push((format!("points_{n}_cutoff_1_255"), cut));
    }
    for (name, deg) in [("spots_200", 6.0), ("spots_200_3deg", 3.0)] {
        let narrow = spots(&ambient, (lo, hi), 200, deg);
        let culled = plan_of(&spec, &geometry, &narrow, true, 0.0);
        let every = plan_of(&spec, &geometry, &narrow, false, 0.0);
        let (a, sa) = run(&culled);
        assert!(
            bits(&run(&every).0) == bits(&a),
            "selection changes the image"
        );
        eprintln!(
            "200 spot lights, {deg}-degree cones: {:.1} lights per tile selected",
            sa.lights_per_tile()
        );
        rows.push((format!("{name}_selected"), culled));
        rows.push((format!("{name}_every_light"), every));
    }

    let mut group = c.benchmark_group(format!("lights_bunny_1080p_t{threads}"));
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for round in ["", "_again"] {
        for (name, p) in &rows {
            time_render(&mut group, &format!("{name}{round}"), threads, || {
                render(&geometry, camera, p, &progress).unwrap()
            });
        }
    }
    group.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
