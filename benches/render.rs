//! Criterion benches of the core phases on the peers' benchmark scene
//! (`../shared/peers/scene_bench.json`: the Stanford bunny, 1920x1080, three lights):
//! BVH build, primary-ray trace alone, and the full render (trace + shade + film). The trace
//! rows: `trace` (rows of single rays), `trace_tiles_single` (8x8 tiles, one `closest_hit` per
//! ray) against `trace_tiles_packet_{Avx2,Portable}` (one `closest_hits` packet per tile, in
//! each compiled copy), `trace_moller_trumbore` (obvhs's own test, the baseline of the
//! watertight one's cost). `shadows_*`: the scene's lights casting, shadow rays in packets
//! against one at a time. `cameras_*`: the benchmark camera as look-at and as the K and pose
//! it equals (the same image, checked bit for bit), in alternating rounds. `mirrors_*`: the
//! mirror scene of `tests/test_effects.py` at 1080p without reflections, with them (bounces in
//! packets, shaded in batches) and with them one hit at a time. `instances_*`: 400
//! Spot cows (a 20x20 herd) and 1,000 bunnies (a 10x10x10 grid), one mesh stored once under
//! the tree over instances against the same scene flattened into one BVH, images checked first.
//!
//! Run: `cargo bench --bench render` (set `PHONGTRACE_PEERS_DIR` if the shared folder lives
//! elsewhere). Each bench checks the image before timing it.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::{DMat4, DVec3};
use rayon::prelude::*;

use phongtrace::scene::camera::{Orientation, Projection};
use phongtrace::scene::obj;
use phongtrace::scene::place::{place, CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};

use phongtrace::{
    render, render_with, with_threads, BuildQuality, Camera, Frame, General, Geometry, Hit,
    Instance, Mesh, Options, Outputs, Plan, Progress, Simd,
};

mod common;
use common::{plan_for, setup, time_render};

/// Traces every pixel-centre ray with `hits` (rows in parallel); returns how many hit.
fn trace_with(camera: &Camera, hits: impl Fn(&obvhs::ray::Ray) -> bool + Sync) -> usize {
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..h)
        .into_par_iter()
        .map(|row| {
            (0..w)
                .filter(|&col| hits(&camera.ray(col as f32 + 0.5, row as f32 + 0.5)))
                .count()
        })
        .sum()
}

/// Primary rays with the watertight test.
fn trace_all(g: &Geometry, camera: &Camera) -> usize {
    trace_with(camera, |ray| g.bvh.closest_hit(ray).is_some())
}

/// Primary rays with obvhs's own traversal and Moller-Trumbore test: the baseline of the
/// watertight test's (and the epsilon-free node test's) cost.
fn trace_all_moller_trumbore(g: &Geometry, camera: &Camera) -> usize {
    trace_with(camera, |ray| {
        g.bvh.closest_hit_moller_trumbore(ray).is_some()
    })
}

/// The pixel-centre rays of 8x8 tiles, bands of 8 rows in parallel, handed to `trace` a tile at
/// a time (the render loop's shape, without the frustum skip); returns how many hit.
fn trace_tiles(
    camera: &Camera,
    trace: impl Fn(&[obvhs::ray::Ray], &mut [Option<Hit>]) + Sync,
) -> usize {
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..h.div_ceil(8))
        .into_par_iter()
        .map(|band| {
            let rows = 8.min(h - 8 * band);
            let mut rays = [camera.ray(0.5, 0.5); 64];
            let mut hits = [None; 64];
            let mut count = 0;
            for x0 in (0..w).step_by(8) {
                let tw = 8.min(w - x0);
                let n = tw * rows;
                for (i, ray) in rays[..n].iter_mut().enumerate() {
                    let (row, col) = (8 * band + i / tw, x0 + i % tw);
                    *ray = camera.ray(col as f32 + 0.5, row as f32 + 0.5);
                }
                trace(&rays[..n], &mut hits[..n]);
                count += hits[..n].iter().filter(|h| h.is_some()).count();
            }
            count
        })
        .sum()
}

/// `trace_tiles` with one `closest_hit` per ray.
fn trace_tiles_single(g: &Geometry, camera: &Camera) -> usize {
    trace_tiles(camera, |rays, hits| {
        for (ray, hit) in rays.iter().zip(hits) {
            *hit = g.bvh.closest_hit(ray);
        }
    })
}

/// `trace_tiles` with one packet per tile, in the compiled copy `simd`.
fn trace_tiles_packet(g: &Geometry, camera: &Camera, simd: Simd) -> usize {
    trace_tiles(camera, |rays, hits| {
        g.bvh.closest_hits_with(simd, rays, hits)
    })
}

/// `mesh` placed by `world_from_object` and then on a grid of `shape` (x, y, z counts) with
/// 1.5 times its size between centres, and a look-at camera framing the grid from the
/// direction `benches/bench_scaling.py` uses.
fn grid_of(
    mesh: &Arc<Mesh>,
    world_from_object: DMat4,
    shape: [usize; 3],
    spec: &RenderSpec,
) -> (Vec<Instance>, CameraSpec) {
    let (lo, hi) =
        mesh.positions
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
                let q = world_from_object.transform_point3(p.as_dvec3());
                (lo.min(q), hi.max(q))
            });
    let size = (hi - lo).max_element();
    let centre = DMat4::from_translation(-(lo + hi) * 0.5) * world_from_object;
    let mut instances = Vec::new();
    for i in 0..shape[0] {
        for j in 0..shape[1] {
            for k in 0..shape[2] {
                let at = [i, j, k].map(|n| n as f64);
                let half = shape.map(|n| (n as f64 - 1.0) / 2.0);
                let t = (DVec3::from_array(at) - DVec3::from_array(half)) * 1.5 * size;
                instances.push(Instance {
                    mesh: mesh.clone(),
                    world_from_object: DMat4::from_translation(t) * centre,
                });
            }
        }
    }
    let radius = 1.5 * size * *shape.iter().max().unwrap() as f64 * 0.75;
    let fov = 35.0f64;
    let eye =
        DVec3::new(0.55, 0.4, 1.0).normalize() * radius / (fov.to_radians() / 2.0).sin() * 1.05;
    let c = &spec.camera;
    let camera = CameraSpec::look_at(
        eye.to_array(),
        [0.0; 3],
        [0.0, 1.0, 0.0],
        fov,
        c.width,
        c.height,
    );
    (instances, camera)
}

/// False when the command line names a filter (a free argument) that none of `ids` contains:
/// the instance groups build their flattened scenes (69M triangles for the bunnies, minutes
/// and 8 GB) only for runs that time them. Criterion's filter is a regex; a plain substring is
/// what this recognises.
fn selected(ids: &[String]) -> bool {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // A free argument is not an option, nor the value of one (`--measurement-time 5`); an
    // argument after a flag is taken for its value, which can only select more.
    let takes_value = |o: &str| o.starts_with("--") && !o.contains('=') && o != "--bench";
    let free: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|&(i, a)| {
            !a.starts_with('-')
                && a.parse::<f64>().is_err()
                && (i == 0 || !takes_value(&args[i - 1]))
        })
        .map(|(_, a)| a)
        .collect();
    free.is_empty()
        || free
            .iter()
            .any(|f| ids.iter().any(|id| id.contains(f.as_str())))
}

fn benches(c: &mut Criterion) {
    let (threads, bench, geometry, spec) = setup();
    // The single-ray rows trace the CWBVH, built on demand.
    with_threads(threads, || geometry.single_rays());
    let (camera, plan) = place(&spec, &geometry).unwrap();
    let camera = &camera;
    let progress = Progress::default();

    // Correctness first: the peers report 20.42% of the 1920x1080 rays hit the bunny.
    let hits = with_threads(threads, || trace_all(&geometry, camera));
    let frac = hits as f64 / (1920.0 * 1080.0);
    assert!((frac - 0.2042).abs() < 0.0005, "hit fraction {frac}");
    let (frame, _) = with_threads(threads, || render(&geometry, camera, &plan, &progress)).unwrap();
    assert!(frame.color.iter().all(|c| c.is_finite() && *c >= 0.0));

    let mut group = c.benchmark_group(format!("bunny_1080p_t{threads}"));
    group
        .sample_size(15)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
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
        b.iter(|| with_threads(threads, || trace_all(&geometry, camera)))
    });
    // Packets: the same hits as single rays (checked ray by ray in the unit tests; here the count).
    let single_tiles = with_threads(threads, || trace_tiles_single(&geometry, camera));
    assert_eq!(single_tiles, hits);
    for simd in [Simd::Avx2, Simd::Portable]
        .into_iter()
        .filter(|s| s.available())
    {
        let n = with_threads(threads, || trace_tiles_packet(&geometry, camera, simd));
        assert_eq!(n, hits, "{simd:?}");
    }
    group.bench_function("trace_tiles_single", |b| {
        b.iter(|| with_threads(threads, || trace_tiles_single(&geometry, camera)))
    });
    for simd in [Simd::Avx2, Simd::Portable]
        .into_iter()
        .filter(|s| s.available())
    {
        group.bench_function(format!("trace_tiles_packet_{simd:?}"), |b| {
            b.iter(|| with_threads(threads, || trace_tiles_packet(&geometry, camera, simd)))
        });
    }
    group.bench_function("trace_moller_trumbore", |b| {
        b.iter(|| with_threads(threads, || trace_all_moller_trumbore(&geometry, camera)))
    });
    time_render(&mut group, "render", threads, || {
        render(&geometry, camera, &plan, &progress).unwrap()
    });
    group.finish();

    // Marginal cost of each effect: rows add one effect each; then each row is measured again
    // after the next effect is removed (the same scene as the row before), in reverse order.
    let flat_instances: Vec<Instance> = bench
        .instances
        .iter()
        .map(|i| {
            let mut mesh = (*i.mesh).clone();
            mesh.normals = None;
            Instance {
                mesh: Arc::new(mesh),
                world_from_object: i.world_from_object,
            }
        })
        .collect();
    let flat = with_threads(threads, || {
        Geometry::build(&flat_instances, BuildQuality::Fast)
    })
    .unwrap();
    let l = &spec.lights;
    let material = spec.materials[0].clone();
    let matte = MaterialSpec {
        specular: [0.0; 3],
        ..material.clone()
    };
    let shadowed: Vec<LightSpec> = l
        .iter()
        .map(|x| LightSpec {
            cast_shadows: true,
            ..*x
        })
        .collect();
    let mirror = MaterialSpec {
        reflectivity: [0.3; 3],
        ..material.clone()
    };
    type Row<'a> = (
        &'static str,
        &'a Geometry,
        Vec<LightSpec>,
        MaterialSpec,
        u32,
    );
    let rows: Vec<Row> = vec![
        ("ambient only", &flat, l[..1].to_vec(), matte.clone(), 1),
        ("+ directional", &flat, l[..2].to_vec(), matte.clone(), 1),
        ("+ point", &flat, l[..3].to_vec(), matte.clone(), 1),
        ("+ spot", &flat, l[..4].to_vec(), matte.clone(), 1),
        ("+ specular", &flat, l[..4].to_vec(), material.clone(), 1),
        (
            "+ smooth normals",
            &geometry,
            l[..4].to_vec(),
            material.clone(),
            1,
        ),
        (
            "+ shadows",
            &geometry,
            shadowed.clone(),
            material.clone(),
            1,
        ),
        (
            "+ reflections",
            &geometry,
            shadowed.clone(),
            mirror.clone(),
            1,
        ),
        ("+ spp 4", &geometry, shadowed, mirror.clone(), 4),
    ];
    let mut group = c.benchmark_group(format!("effects_bunny_1080p_t{threads}"));
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    let plans: Vec<Plan> = rows
        .iter()
        .map(|(_, g, lights, m, spp)| plan_for(&spec, g, lights, m.clone(), *spp, &["color"]))
        .collect();
    for (k, ((name, g, ..), plan)) in rows.iter().zip(&plans).enumerate() {
        time_render(&mut group, &format!("{k}_{name}"), threads, || {
            render(g, camera, plan, &progress).unwrap()
        });
    }
    for (k, ((name, g, ..), plan)) in rows.iter().zip(&plans).enumerate().rev().skip(1) {
        time_render(&mut group, &format!("{k}_{name}_again"), threads, || {
            render(g, camera, plan, &progress).unwrap()
        });
    }
    group.finish();

    // Specialised kernels against the one general kernel with run-time branches.
    let dir_only = plan_for(&spec, &flat, &l[1..2], matte.clone(), 1, &["color"]);
    let every_output = ["color", "diffuse", "specular", "light:1"];
    let every = plan_for(
        &spec,
        &geometry,
        &rows[8].2,
        mirror.clone(),
        1,
        &every_output,
    );
    assert!(every.effects.terms);
    let mut group = c.benchmark_group(format!("kernels_bunny_1080p_t{threads}"));
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for (name, g, plan) in [
        ("directional_no_specular", &flat, &dir_only),
        ("benchmark_scene", &geometry, &plan),
        ("every_effect", &geometry, &every),
    ] {
        time_render(&mut group, &format!("{name}_specialised"), threads, || {
            render(g, camera, plan, &progress).unwrap()
        });
        time_render(&mut group, &format!("{name}_general"), threads, || {
            render_with(General(plan.effects), g, camera, plan, &progress).unwrap()
        });
    }
    group.finish();

    // Shadow rays: the benchmark scene with its lights casting, in packets and one at a time
    // (the same camera packets; the image is the same, checked first), alternating rounds.
    let all_cast = plan_for(
        &spec,
        &geometry,
        &rows[6].2,
        material.clone(),
        1,
        &["color"],
    );
    let point_cast: Vec<LightSpec> = l
        .iter()
        .map(|x| LightSpec {
            cast_shadows: matches!(x.kind, LightKind::Point { .. }),
            ..*x
        })
        .collect();
    let one_cast = plan_for(
        &spec,
        &geometry,
        &point_cast,
        material.clone(),
        1,
        &["color"],
    );
    let mut single = all_cast.clone();
    single.shadow_packets = false;
    let (a, _) = with_threads(threads, || render(&geometry, camera, &all_cast, &progress)).unwrap();
    let (b, _) = with_threads(threads, || render(&geometry, camera, &single, &progress)).unwrap();
    let bits = |f: &Frame| f.color.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
    assert!(bits(&a) == bits(&b), "shadow packets change the image");
    let mut group = c.benchmark_group(format!("shadows_bunny_1080p_t{threads}"));
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for round in ["", "_again"] {
        for (name, p) in [
            ("none", &plan),
            ("point_light_packets", &one_cast),
            ("three_lights_packets", &all_cast),
            ("three_lights_single_rays", &single),
        ] {
            time_render(&mut group, &format!("{name}{round}"), threads, || {
                render(&geometry, camera, p, &progress).unwrap()
            });
        }
    }
    group.finish();

    // Mirror rays: the mirror scene of `tests/test_effects.py` at 1080p (a mirror square and a
    // glowing square above it), without reflections (`max_depth` 0), with them (each bounce of a
    // tile traced as one packet and shaded in batches), and with them shaded one hit at a time
    // (a per-term output asked for, each mirror ray alone), in alternating rounds.
    let square = |size: f32, z: f32| {
        let v = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
            .iter()
            .flat_map(|[x, y]| [x * size, y * size, z])
            .collect::<Vec<f32>>();
        Arc::new(Mesh::new(&v, &[0, 1, 2, 0, 2, 3], None).unwrap())
    };
    let room = [square(3.0, 0.0), square(0.6, 1.0)].map(|mesh| Instance {
        mesh,
        world_from_object: DMat4::IDENTITY,
    });
    let room_geometry =
        with_threads(threads, || Geometry::build(&room, BuildQuality::Fast)).unwrap();
    let glowing = |ke: [f64; 3], kr: f64| MaterialSpec {
        emissive: ke,
        ambient: [0.0; 3],
        diffuse: [0.0; 3],
        specular: [0.0; 3],
        reflectivity: [kr; 3],
        ..MaterialSpec::default()
    };
    let room_spec = |max_depth: u32, outputs: &[&str]| RenderSpec {
        camera: CameraSpec::look_at(
            [0.0, -2.5, 3.0],
            [0.0, 0.5, 0.0],
            [0.0, 1.0, 0.0],
            55.0,
            1920,
            1080,
        ),
        lights: vec![],
        materials: vec![glowing([0.1; 3], 0.6), glowing([0.8, 0.2, 0.1], 0.0)],
        options: Options {
            background: [0.0; 3],
            max_depth,
            outputs: Outputs::parse(outputs, 0).unwrap(),
            ..Options::default()
        },
    };
    let rooms = [
        ("no_reflections", room_spec(0, &["color"])),
        ("reflections", room_spec(1, &["color"])),
        ("reflections_one_hit", room_spec(1, &["color", "reflected"])),
    ]
    .map(|(name, spec)| {
        let (camera, plan) = place(&spec, &room_geometry).unwrap();
        (name, camera, plan)
    });
    let frames = rooms.each_ref().map(|(_, camera, plan)| {
        with_threads(threads, || render(&room_geometry, camera, plan, &progress))
            .unwrap()
            .0
    });
    assert!(
        bits(&frames[1]) == bits(&frames[2]),
        "mirror packets change the image"
    );
    assert!(
        bits(&frames[0]) != bits(&frames[1]),
        "the mirror reflects nothing"
    );
    let mut group = c.benchmark_group(format!("mirrors_1080p_t{threads}"));
    group
        .sample_size(15)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for round in ["", "_again"] {
        for (name, camera, plan) in &rooms {
            time_render(&mut group, &format!("{name}{round}"), threads, || {
                render(&room_geometry, camera, plan, &progress).unwrap()
            });
        }
    }
    group.finish();

    // The benchmark camera as K and a pose (the intrinsics and axes the core derives from its
    // fov and look-at): the same image bit for bit, and it should cost the same.
    let look = &spec.camera;
    let [fx, fy, cx, cy] = look.intrinsics().unwrap().unwrap();
    let [right, down, forward] = look.axes().unwrap().map(|a| a.to_array());
    let k_spec = RenderSpec {
        camera: CameraSpec {
            orientation: Orientation::Axes {
                right,
                down,
                forward,
            },
            projection: Projection::Intrinsics { fx, fy, cx, cy },
            ..*look
        },
        ..spec.clone()
    };
    let (k_camera, k_plan) = place(&k_spec, &geometry).unwrap();
    let (k_frame, _) =
        with_threads(threads, || render(&geometry, &k_camera, &k_plan, &progress)).unwrap();
    let bits = |f: &Frame| f.color.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
    assert!(
        bits(&k_frame) == bits(&frame),
        "the K camera's image differs"
    );
    let mut group = c.benchmark_group(format!("cameras_bunny_1080p_t{threads}"));
    group
        .sample_size(15)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for round in ["", "_again"] {
        time_render(&mut group, &format!("look_at{round}"), threads, || {
            render(&geometry, camera, &plan, &progress).unwrap()
        });
        time_render(&mut group, &format!("intrinsics{round}"), threads, || {
            render(&geometry, &k_camera, &k_plan, &progress).unwrap()
        });
    }
    group.finish();

    // Instances: one mesh stored once under the tree over instances, against the same scene
    // flattened into one BVH (a copy per instance). The images agree first: the same instance
    // and triangle at all but a few edge pixels, the same colour elsewhere within rounding.
    let cow = {
        let path =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/phongtrace/data/spot.obj");
        Arc::new(obj::load(&path).unwrap().meshes.remove(0).mesh)
    };
    let bunny = &bench.instances[0];
    for (name, mesh, world_from_object, shape) in [
        ("spot_x400", &cow, DMat4::IDENTITY, [20, 1, 20]),
        (
            "bunny_x1000",
            &bunny.mesh,
            bunny.world_from_object,
            [10, 10, 10],
        ),
    ] {
        let group_name = format!("instances_{name}_1080p_t{threads}");
        let ids = ["instanced", "flattened"].map(|b| format!("{group_name}/{b}"));
        if !selected(&ids) {
            continue;
        }
        let (instances, camera_spec) = grid_of(mesh, world_from_object, shape, &spec);
        let (shared, flat) = with_threads(threads, || {
            (
                Geometry::build(&instances, BuildQuality::Fast).unwrap(),
                Geometry::build_flat(&instances, BuildQuality::Fast).unwrap(),
            )
        });
        assert!(shared.flat_bvh().is_none() && flat.flat_bvh().is_some());
        let herd = RenderSpec {
            camera: camera_spec,
            materials: vec![spec.materials[0].clone(); instances.len()],
            options: Options {
                outputs: Outputs::parse(&["color", "instance_id", "primitive_id"], l.len())
                    .unwrap(),
                ..spec.options.clone()
            },
            ..spec.clone()
        };
        let (camera, shared_plan) = place(&herd, &shared).unwrap();
        let (_, flat_plan) = place(&herd, &flat).unwrap();
        let (a, _) = with_threads(threads, || {
            render(&shared, &camera, &shared_plan, &progress)
        })
        .unwrap();
        let (b, _) =
            with_threads(threads, || render(&flat, &camera, &flat_plan, &progress)).unwrap();
        let seen = b.instance_id.iter().filter(|&&i| i >= 0).count();
        assert!(seen > 50_000, "{name}: {seen} pixels hit");
        // A ray through an edge can take either triangle by rounding, which differs between
        // an instance's local space and render space, and a ray grazing a silhouette can hit
        // or miss it: a few pixels name the neighbour, or the instance behind.
        let other: Vec<usize> = (0..a.primitive_id.len())
            .filter(|&i| {
                a.primitive_id[i] != b.primitive_id[i] || a.instance_id[i] != b.instance_id[i]
            })
            .collect();
        assert!(
            other.len() * 1_000 <= seen,
            "{name}: {} of {seen} pixels hit another triangle",
            other.len()
        );
        let worst = (0..a.primitive_id.len())
            .filter(|i| other.binary_search(i).is_err())
            .flat_map(|i| (3 * i..3 * i + 3).map(|k| (a.color[k] - b.color[k]).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-5, "{name}: colours differ by {worst}");
        eprintln!(
            "{name}: {seen} pixels hit, {} on another triangle, colours within {worst:e} elsewhere",
            other.len()
        );
        let mut group = c.benchmark_group(group_name);
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(4))
            .warm_up_time(Duration::from_secs(1));
        for round in ["", "_again"] {
            time_render(&mut group, &format!("instanced{round}"), threads, || {
                render(&shared, &camera, &shared_plan, &progress).unwrap()
            });
            time_render(&mut group, &format!("flattened{round}"), threads, || {
                render(&flat, &camera, &flat_plan, &progress).unwrap()
            });
        }
        group.finish();
    }
}

criterion_group!(core, benches);
criterion_main!(core);
