//! Criterion benches of the shading models (issue 16): the benchmark bunny at 1920x1080 under
//! its three lights in Blinn-Phong, against the same frame with GGX, Oren-Nayar and Gooch lobes
//! and rendered spectrally (a table of per-material, per-light colours, as `pt.render` builds for
//! a scene with a Spectrum), each row twice in alternating order, all in the same run. Targets:
//! GGX at most 1.3x Blinn-Phong; spectral at most 2.5x RGB.
//!
//! Run: `cargo bench --bench models`; `PHONGTRACE_THREADS` sets the worker count (default 2).

#[path = "common/mod.rs"]
mod common;

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::Vec3A;

use phongtrace::render::plan::Spectral;
use phongtrace::scene::material::{DiffuseModel, SpecularModel};
use phongtrace::scene::place::{place, MaterialSpec, RenderSpec};
use phongtrace::{render, Plan, Progress};

use common::{setup, time_render};

/// The plan of `spec` with `material` on every instance (and `spectral`, if given).
fn plan_with(
    spec: &RenderSpec,
    g: &phongtrace::Geometry,
    material: MaterialSpec,
    spectral: Option<Arc<Spectral>>,
) -> Plan {
    let mut spec = spec.clone();
    spec.materials = vec![material; g.instance_count()];
    spec.options.spectral = spectral;
    place(&spec, g).unwrap().1
}

/// The spectral table of `spec`'s lights and material: each pair is `kd I` and `ks I` (what
/// an upsampled white light gives an upsampled grey material, near enough; the kernel's cost
/// does not depend on the numbers).
fn table(spec: &RenderSpec, instances: usize) -> Arc<Spectral> {
    let m = &spec.materials[0];
    let v = |c: [f64; 3]| Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32);
    let lights = spec.lights.len();
    let mut pairs = Vec::with_capacity(instances * lights);
    for _ in 0..instances {
        for l in &spec.lights {
            let i = v(l.intensity);
            pairs.push([v(m.diffuse) * i, v(m.specular) * i]);
        }
    }
    Arc::new(Spectral {
        lights,
        pairs,
        colors: spec.lights.iter().map(|l| v(l.intensity)).collect(),
        emissive: vec![v(m.emissive); instances],
        bases: vec![[Vec3A::ONE; 7]; lights],
        ..Spectral::default()
    })
}

fn benches(c: &mut Criterion) {
    let (threads, _, geometry, spec) = setup();
    let (camera, _) = place(&spec, &geometry).unwrap();
    let progress = Progress::default();
    let base = spec.materials[0].clone();
    let rows: Vec<(&str, Plan)> = vec![
        ("blinn", plan_with(&spec, &geometry, base.clone(), None)),
        (
            "ggx",
            plan_with(
                &spec,
                &geometry,
                MaterialSpec {
                    model: SpecularModel::Ggx,
                    roughness: 0.3,
                    ..base.clone()
                },
                None,
            ),
        ),
        (
            "oren_nayar",
            plan_with(
                &spec,
                &geometry,
                MaterialSpec {
                    diffuse_model: DiffuseModel::OrenNayar,
                    sigma: 0.3,
                    ..base.clone()
                },
                None,
            ),
        ),
        (
            "gooch",
            plan_with(
                &spec,
                &geometry,
                MaterialSpec {
                    diffuse_model: DiffuseModel::Gooch,
                    ..base.clone()
                },
                None,
            ),
        ),
        (
            "spectral",
            plan_with(
                &spec,
                &geometry,
                base.clone(),
                Some(table(&spec, geometry.instance_count())),
            ),
        ),
    ];
    assert!(!rows[0].1.effects.varying && rows[1].1.effects.varying && rows[4].1.effects.varying);
    let mut group = c.benchmark_group(format!("models_bunny_1080p_t{threads}"));
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for round in ["", "_again"] {
        let order: Vec<&(&str, Plan)> = if round.is_empty() {
            rows.iter().collect()
        } else {
            rows.iter().rev().collect()
        };
        for (name, plan) in order {
            time_render(&mut group, &format!("{name}{round}"), threads, || {
                render(&geometry, &camera, plan, &progress).unwrap()
            });
        }
    }
    group.finish();
}

criterion_group!(models, benches);
criterion_main!(models);
