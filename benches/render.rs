//! Criterion benches of the core phases on the peers' benchmark scene
//! (`../shared/peers/scene_bench.json`: the Stanford bunny, 1920x1080, three lights):
//! BVH build, primary-ray trace alone, and the full render (trace + shade + film).
//!
//! Run: `cargo bench --bench render` (set `PHONGTRACE_PEERS_DIR` if the shared folder lives
//! elsewhere). Each bench checks the image before timing it.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DMat4;
use rayon::prelude::*;
use serde_json::Value;

use phongtrace::{
    check_transform, obj, render, with_threads, BuildQuality, Camera, Geometry, Instance, Light,
    Material, Outputs, Plan, Progress,
};

/// The benchmark scene, parsed from the peers' JSON.
struct Bench {
    instances: Vec<Instance>,
    spec: Value,
}

fn arr3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("a JSON array of 3 numbers");
    [0, 1, 2].map(|i| a[i].as_f64().expect("a number"))
}

fn load_bench() -> Bench {
    let dir = std::env::var_os("PHONGTRACE_PEERS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/peers"));
    let path = dir.join("scene_bench.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (set PHONGTRACE_PEERS_DIR)", path.display()));
    let spec: Value = serde_json::from_str(&text).expect("valid JSON");
    let mesh = &spec["mesh"];
    let loaded = obj::load(&dir.join(mesh["file"].as_str().unwrap())).expect("the bunny loads");
    let rows: Vec<[f64; 4]> = mesh["transform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let r = r.as_array().unwrap();
            [0, 1, 2, 3].map(|i| r[i].as_f64().unwrap())
        })
        .collect();
    let transform: DMat4 = check_transform([rows[0], rows[1], rows[2], rows[3]]).unwrap();
    let instances: Vec<Instance> = loaded
        .meshes
        .into_iter()
        .map(|m| Instance {
            mesh: Arc::new(m.mesh),
            world_from_object: transform,
        })
        .collect();
    Bench { instances, spec }
}

/// The camera and plan of the benchmark, placed in the render space of `g`.
fn place(bench: &Bench, g: &Geometry) -> (Camera, Plan) {
    let spec = &bench.spec;
    let at = |v: &Value| g.to_render_space(arr3(v));
    let c = &spec["camera"];
    let camera = Camera::new(
        at(&c["eye"]),
        at(&c["look_at"]),
        arr3(&c["up"]),
        c["vfov_deg"].as_f64().unwrap(),
        c["width"].as_u64().unwrap() as u32,
        c["height"].as_u64().unwrap() as u32,
    )
    .unwrap();
    let mut lights = vec![Light::ambient(arr3(&spec["ambient"])).unwrap()];
    for l in spec["lights"].as_array().unwrap() {
        lights.push(match l["type"].as_str().unwrap() {
            "directional" => {
                Light::directional(arr3(&l["direction"]), arr3(&l["intensity"])).unwrap()
            }
            "point" => Light::point(
                at(&l["position"]),
                arr3(&l["intensity"]),
                g.attenuation_to_render_space(arr3(&l["attenuation"])),
            )
            .unwrap(),
            _ => Light::spot(
                at(&l["position"]),
                arr3(&l["direction"]),
                arr3(&l["intensity"]),
                g.attenuation_to_render_space(arr3(&l["attenuation"])),
                l["cutoff_deg"].as_f64().unwrap(),
                l["exponent"].as_f64().unwrap(),
            )
            .unwrap(),
        });
    }
    let m = &spec["material"];
    let f = |k: &str| glam::Vec3A::from_array(arr3(&m[k]).map(|x| x as f32));
    let material = Material {
        emissive: f("ke"),
        ambient: f("ka"),
        diffuse: f("kd"),
        specular: f("ks"),
        shininess: m["ns"].as_f64().unwrap() as f32,
        ..Material::default()
    };
    let outputs = Outputs {
        color: true,
        ..Outputs::default()
    };
    let materials = vec![material; bench.instances.len()];
    let plan = Plan::new(outputs, 1, 0, &lights, materials, arr3(&spec["background"])).unwrap();
    (camera, plan)
}

/// Traces every pixel-centre ray with obvhs's Moller-Trumbore test (the baseline of the
/// watertight test's cost); returns how many hit.
fn trace_all_moller_trumbore(g: &Geometry, camera: &Camera) -> usize {
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..h)
        .into_par_iter()
        .map(|row| {
            (0..w)
                .filter(|&col| {
                    let ray = camera.ray(col as f32 + 0.5, row as f32 + 0.5);
                    g.bvh.closest_hit_moller_trumbore(&ray).is_some()
                })
                .count()
        })
        .sum()
}

/// Traces every pixel-centre ray; returns how many hit.
fn trace_all(g: &Geometry, camera: &Camera) -> usize {
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..h)
        .into_par_iter()
        .map(|row| {
            (0..w)
                .filter(|&col| {
                    let ray = camera.ray(col as f32 + 0.5, row as f32 + 0.5);
                    g.bvh.closest_hit(&ray).is_some()
                })
                .count()
        })
        .sum()
}

fn benches(c: &mut Criterion) {
    let bench = load_bench();
    let threads = std::env::var("PHONGTRACE_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let geometry = with_threads(threads, || {
        Geometry::build(&bench.instances, BuildQuality::Fast)
    })
    .unwrap();
    let (camera, plan) = place(&bench, &geometry);

    // Correctness first: the peers report 20.42% of the 1920x1080 rays hit the bunny.
    let hits = with_threads(threads, || trace_all(&geometry, &camera));
    let frac = hits as f64 / (1920.0 * 1080.0);
    assert!((frac - 0.2042).abs() < 0.0005, "hit fraction {frac}");
    let (frame, _) = with_threads(threads, || {
        render(&geometry, &camera, &plan, &Progress::default())
    })
    .unwrap();
    assert!(frame.color.iter().all(|c| c.is_finite() && *c >= 0.0));

    let mut group = c.benchmark_group(format!("bunny_1080p_t{threads}"));
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(2));
    for quality in [
        BuildQuality::Fastest,
        BuildQuality::Fast,
        BuildQuality::Medium,
    ] {
        group.bench_function(format!("build_{quality:?}"), |b| {
            b.iter(|| with_threads(threads, || Geometry::build(&bench.instances, quality)).unwrap())
        });
    }
    group.bench_function("trace", |b| {
        b.iter(|| with_threads(threads, || trace_all(&geometry, &camera)))
    });
    group.bench_function("trace_moller_trumbore", |b| {
        b.iter(|| with_threads(threads, || trace_all_moller_trumbore(&geometry, &camera)))
    });
    group.bench_function("render", |b| {
        b.iter(|| {
            with_threads(threads, || {
                render(&geometry, &camera, &plan, &Progress::default())
            })
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
