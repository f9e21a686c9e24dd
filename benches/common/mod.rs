//! What the criterion benches share: the peers' benchmark scene (`scene_bench.json`: the
//! Stanford bunny at 1920x1080, three lights) loaded and described in world space, plans for
//! it with other lights or materials, and timing a render.
// Each bench uses the part it needs.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;

use glam::DMat4;
use serde_json::Value;

use phongtrace::scene::obj;
use phongtrace::scene::place::{place, CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};
use phongtrace::{
    check_transform, with_threads, BuildQuality, Frame, Geometry, Instance, Options, Outputs, Plan,
    Stats,
};

/// The benchmark scene, parsed from the peers' JSON.
pub struct Bench {
    pub instances: Vec<Instance>,
    pub spec: Value,
}

pub fn arr3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("a JSON array of 3 numbers");
    [0, 1, 2].map(|i| a[i].as_f64().expect("a number"))
}

pub fn load_bench() -> Bench {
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

/// The benchmark's camera, lights (in scene order: ambient, directional, point, spot), material
/// and background, as described in world space; colour only, 1 spp.
pub fn describe(bench: &Bench) -> RenderSpec {
    let spec = &bench.spec;
    let c = &spec["camera"];
    let camera = CameraSpec::look_at(
        arr3(&c["eye"]),
        arr3(&c["look_at"]),
        arr3(&c["up"]),
        c["vfov_deg"].as_f64().unwrap(),
        c["width"].as_u64().unwrap() as u32,
        c["height"].as_u64().unwrap() as u32,
    );
    let light = |kind, intensity| LightSpec {
        kind,
        intensity,
        cast_shadows: false,
    };
    let mut lights = vec![light(LightKind::Ambient, arr3(&spec["ambient"]))];
    for l in spec["lights"].as_array().unwrap() {
        let kind = match l["type"].as_str().unwrap() {
            "directional" => LightKind::Directional {
                direction: arr3(&l["direction"]),
            },
            "point" => LightKind::Point {
                position: arr3(&l["position"]),
                attenuation: arr3(&l["attenuation"]),
            },
            _ => LightKind::Spot {
                position: arr3(&l["position"]),
                direction: arr3(&l["direction"]),
                attenuation: arr3(&l["attenuation"]),
                cutoff_deg: l["cutoff_deg"].as_f64().unwrap(),
                exponent: l["exponent"].as_f64().unwrap(),
            },
        };
        lights.push(light(kind, arr3(&l["intensity"])));
    }
    let m = &spec["material"];
    let material = MaterialSpec {
        emissive: arr3(&m["ke"]),
        ambient: arr3(&m["ka"]),
        diffuse: arr3(&m["kd"]),
        specular: arr3(&m["ks"]),
        shininess: m["ns"].as_f64().unwrap(),
        ..MaterialSpec::default()
    };
    RenderSpec {
        camera,
        lights,
        materials: vec![material; bench.instances.len()],
        options: Options {
            background: arr3(&spec["background"]),
            ..Options::default()
        },
    }
}

/// The plan of `spec` with `lights`, `material` on every instance, `spp` samples and
/// `outputs`, placed in the render space of `g`.
pub fn plan_for(
    spec: &RenderSpec,
    g: &Geometry,
    lights: &[LightSpec],
    material: MaterialSpec,
    spp: u32,
    outputs: &[&str],
) -> Plan {
    let spec = RenderSpec {
        lights: lights.to_vec(),
        materials: vec![material; g.instance_count()],
        options: Options {
            spp,
            outputs: Outputs::parse(outputs, lights.len()).unwrap(),
            ..spec.options.clone()
        },
        ..spec.clone()
    };
    place(&spec, g).unwrap().1
}

/// Times `f` in a benchmark named `name` of `group`.
pub fn time_render(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    threads: usize,
    f: impl Fn() -> (Frame, Stats) + Sync,
) {
    group.bench_function(name, |b| b.iter(|| with_threads(threads, &f)));
}

/// The worker count the benches run with: `PHONGTRACE_THREADS`, default 2.
pub fn threads() -> usize {
    std::env::var("PHONGTRACE_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2)
}

/// The worker count (`threads`), the benchmark scene, its geometry (the `fast` preset) and its
/// description.
pub fn setup() -> (usize, Bench, Geometry, RenderSpec) {
    let bench = load_bench();
    let threads = threads();
    let geometry = with_threads(threads, || {
        Geometry::build(&bench.instances, BuildQuality::Fast)
    })
    .unwrap();
    let spec = describe(&bench);
    (threads, bench, geometry, spec)
}
