//! Criterion benches of textures: the Spot cow (shipped in the package, with its 1024x1024
//! texture) at 1920x1080 under an ambient, a directional and a point light, untextured against
//! its texture as `kd` with each filter, in the same run. Issue 13's target: bilinear at most
//! 1.3x untextured.
//!
//! Run: `cargo bench --bench textures`; `PHONGTRACE_THREADS` sets the worker count (default 2).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DMat4;

use phongtrace::scene::material::Maps;
use phongtrace::scene::obj;
use phongtrace::scene::place::{place, CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};
use phongtrace::scene::texture::{Filter, Image, Texture, Wrap};
use phongtrace::{render, with_threads, BuildQuality, Geometry, Instance, Options, Progress};

mod common;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("python/phongtrace/data")
        .join(name)
}

/// The shipped Spot texture, decoded from sRGB to linear f32.
fn spot_texture() -> Image {
    let file = std::fs::File::open(data("spot_texture.png")).expect("the shipped texture");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("its pixels");
    assert_eq!(
        info.color_type,
        png::ColorType::Rgb,
        "the Spot texture is RGB"
    );
    let decode = |c: u8| {
        let c = f64::from(c) / 255.0;
        (if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }) as f32
    };
    let texels = buf[..info.buffer_size()]
        .iter()
        .map(|&c| decode(c))
        .collect();
    Image::new(info.width as usize, info.height as usize, 3, texels).expect("a valid image")
}

fn benches(c: &mut Criterion) {
    let threads = common::threads();
    let loaded = obj::load(&data("spot.obj")).expect("the shipped Spot loads");
    let mesh = loaded.meshes.into_iter().next().expect("one object").mesh;
    assert!(mesh.uvs.is_some(), "the Spot has texture coordinates");
    let instance = Instance {
        mesh: Arc::new(mesh),
        world_from_object: DMat4::IDENTITY,
    };
    let geometry =
        with_threads(threads, || Geometry::build(&[instance], BuildQuality::Fast)).unwrap();
    let light = |kind, intensity| LightSpec {
        kind,
        intensity,
        cast_shadows: false,
    };
    let spec = RenderSpec {
        camera: CameraSpec::look_at(
            [2.3, 1.1, -2.6],
            [0.0, 0.0, 0.1],
            [0.0, 1.0, 0.0],
            30.0,
            1920,
            1080,
        ),
        lights: vec![
            light(LightKind::Ambient, [0.15; 3]),
            light(
                LightKind::Directional {
                    direction: [-0.4, -1.0, 0.5],
                },
                [0.6; 3],
            ),
            light(
                LightKind::Point {
                    position: [2.0, 2.0, -2.5],
                    attenuation: [1.0, 0.05, 0.05],
                },
                [1.0; 3],
            ),
        ],
        materials: vec![MaterialSpec::default()],
        options: Options::default(),
    };
    let image = Arc::new(spot_texture());
    let textured = |filter| {
        let mut spec = spec.clone();
        spec.materials[0].maps = Maps {
            diffuse: Some(Texture {
                image: image.clone(),
                wrap: Wrap::Repeat,
                filter,
                scale: [1.0; 3],
                uv_scale: [1.0; 2],
                uv_offset: [0.0; 2],
            }),
            ..Maps::default()
        };
        spec
    };
    let rows = [
        ("untextured", spec.clone()),
        ("nearest", textured(Filter::Nearest)),
        ("bilinear", textured(Filter::Bilinear)),
        ("trilinear", textured(Filter::Trilinear)),
    ];
    let progress = Progress::default();
    let placed: Vec<_> = rows
        .iter()
        .map(|(name, spec)| {
            let (camera, plan) = place(spec, &geometry).unwrap();
            assert_eq!(plan.effects.varying, *name != "untextured");
            (name, camera, plan)
        })
        .collect();
    // The images differ (the texture is not a constant) and stay finite.
    let means: Vec<f64> = placed
        .iter()
        .map(|(_, camera, plan)| {
            let (frame, _) =
                with_threads(threads, || render(&geometry, camera, plan, &progress)).unwrap();
            assert!(frame.color.iter().all(|c| c.is_finite() && *c >= 0.0));
            frame.color.iter().map(|&c| f64::from(c)).sum::<f64>()
        })
        .collect();
    assert!(means[0] != means[2], "the texture changes the image");
    let mut group = c.benchmark_group(format!("textures_spot_1080p_t{threads}"));
    group
        .sample_size(15)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    for (name, camera, plan) in &placed {
        group.bench_function(**name, |b| {
            b.iter(|| with_threads(threads, || render(&geometry, camera, plan, &progress)).unwrap())
        });
    }
    group.finish();
}

criterion_group!(textures, benches);
criterion_main!(textures);
