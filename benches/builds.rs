//! Criterion benches of BVH builds (issue 15 part 3): the benchmark bunny (69,451 triangles)
//! and closed torus knots of 1M and 4M triangles, made here as `../shared/peers/gen_mesh.py`
//! makes the peers' `knot_1m` and `knot_4m` (the same grid and formula, so the same triangles
//! up to rounding), each built with the default preset (`fast`) as a render builds it: the
//! binary packet tree alone (`packet_tree`), and that tree plus the CWBVH that the paths
//! tracing rays one at a time build on demand (`both_trees`, `Geometry::single_rays`).
//!
//! The peers' builds (Open3D, Mitsuba 3) of the same knots are timed beside ours by
//! `python benches/bench_scaling.py --only triangles`, in one command.
//!
//! Run: `cargo bench --bench builds` (set `PHONGTRACE_PEERS_DIR` if the shared folder lives
//! elsewhere; `PHONGTRACE_THREADS` sets the worker count, default 2).

use std::f64::consts::TAU;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::{DMat4, DVec3};

use phongtrace::{with_threads, BuildQuality, Geometry, Instance, Mesh};

mod common;
use common::load_bench;

/// The grid of `gen_mesh.py`'s `grid_for`: `(n_u, n_v)` with `2 n_u n_v` close to `tris` and
/// `n_u / n_v` close to `aspect`.
fn grid_for(tris: usize, aspect: f64) -> (usize, usize) {
    let quads = (tris / 2).max(12) as f64;
    let n_v = ((quads / aspect).sqrt().round() as usize).max(3);
    let n_u = ((quads / n_v as f64).round() as usize).max(4);
    (n_u, n_v)
}

/// `gen_mesh.py`'s (2, 3) torus-knot tube (R 1, r 0.3, tube radius 0.15) on an `n_u` x `n_v`
/// periodic grid, each quad split in two: positions (f64 math, stored as f32) and faces.
fn torus_knot(n_u: usize, n_v: usize) -> (Vec<f32>, Vec<i64>) {
    let (p, q, big_r, r, tube) = (2.0, 3.0, 1.0, 0.3, 0.15);
    let mut positions = Vec::with_capacity(3 * n_u * n_v);
    for i in 0..n_u {
        let t = i as f64 * (TAU / n_u as f64);
        let (sq, cq) = (q * t).sin_cos();
        let (sp, cp) = (p * t).sin_cos();
        let rad = big_r + r * cq;
        let centre = DVec3::new(rad * cp, rad * sp, r * sq);
        let (drad, ddrad) = (-r * q * sq, -r * q * q * cq);
        let d1 = DVec3::new(
            drad * cp - rad * p * sp,
            drad * sp + rad * p * cp,
            r * q * cq,
        );
        let d2 = DVec3::new(
            ddrad * cp - 2.0 * drad * p * sp - rad * p * p * cp,
            ddrad * sp + 2.0 * drad * p * cp - rad * p * p * sp,
            -r * q * q * sq,
        );
        let tangent = d1.normalize();
        let binormal = d1.cross(d2).normalize();
        let normal = binormal.cross(tangent);
        for j in 0..n_v {
            let (sv, cv) = (j as f64 * (TAU / n_v as f64)).sin_cos();
            let x = centre + tube * (cv * normal + sv * binormal);
            positions.extend([x.x as f32, x.y as f32, x.z as f32]);
        }
    }
    let mut faces = Vec::with_capacity(6 * n_u * n_v);
    for i in 0..n_u {
        for j in 0..n_v {
            let at = |i: usize, j: usize| ((i % n_u) * n_v + j % n_v) as i64;
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            faces.extend([a, b, c, a, c, d]);
        }
    }
    (positions, faces)
}

fn knot(tris: usize) -> Vec<Instance> {
    let (n_u, n_v) = grid_for(tris, 24.0);
    let (positions, faces) = torus_knot(n_u, n_v);
    let mesh = Mesh::new(&positions, &faces, None).expect("a valid knot");
    vec![Instance {
        mesh: Arc::new(mesh),
        world_from_object: DMat4::IDENTITY,
    }]
}

fn benches(c: &mut Criterion) {
    let threads = common::threads();
    let scenes = [
        ("bunny", load_bench().instances, 69_451),
        ("knot_1m", knot(1_000_000), 999_936),
        ("knot_4m", knot(4_000_000), 3_999_760),
    ];
    for (name, instances, triangles) in &scenes {
        let g = with_threads(threads, || Geometry::build(instances, BuildQuality::Fast)).unwrap();
        assert_eq!(
            g.triangle_count(),
            *triangles,
            "{name}: the peers' mesh size"
        );
        let mut group = c.benchmark_group(format!("builds_{name}_t{threads}"));
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(if *triangles > 2_000_000 {
                25
            } else {
                6
            }))
            .warm_up_time(Duration::from_secs(1));
        group.bench_function("packet_tree", |b| {
            b.iter(|| with_threads(threads, || Geometry::build(instances, BuildQuality::Fast)))
        });
        group.bench_function("both_trees", |b| {
            b.iter(|| {
                with_threads(threads, || {
                    let g = Geometry::build(instances, BuildQuality::Fast).unwrap();
                    g.single_rays();
                    g
                })
            })
        });
        group.finish();
    }
}

criterion_group!(builds, benches);
criterion_main!(builds);
