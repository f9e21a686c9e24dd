//! A finished render as the dict `phongtrace.Frame` reads: the requested outputs as NumPy
//! arrays (the frame's buffers handed over, not copied), then `"stats"`.

use std::time::Duration;

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::accel::geometry::Geometry;
use crate::error::Error;
use crate::precise::PreciseFrame;
use crate::render::film::Frame;
use crate::render::plan::Outputs;
use crate::render::{self, Stats};

/// What `frame.stats` reports besides the render's own `Stats`.
pub(crate) struct Run<'a> {
    /// The geometry rendered.
    pub geometry: &'a Geometry,
    /// Seconds spent building it for this render (0 when reused).
    pub build_s: f64,
    /// The effects simulated.
    pub effects: Vec<&'static str>,
    /// Worker threads asked for (0 = one per core).
    pub threads: usize,
    /// Samples per pixel.
    pub spp: u32,
    /// The BVH preset's name.
    pub bvh: &'a str,
    /// `"f32"` or `"f64"`.
    pub precision: &'static str,
    /// Distinct texture images the render read, and their bytes (all mip levels): an image
    /// used by many materials or instances is stored, and counted, once.
    pub textures: (usize, usize),
}

/// Puts `data`, of `shape`, under `name` (a length that does not match is a bug of this crate).
fn put<T: numpy::Element>(
    out: &Bound<'_, PyDict>,
    name: &str,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<()> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| Error::internal("render", format!("output {name}: {e}")))?;
    out.set_item(name, a.into_pyarray(out.py()))
}

/// The outputs every frame may hold, in `phongtrace.Frame`'s order: colour, depth, normal,
/// uv and albedo (f32, or f64 from the reference path), then the ids and sample counts.
fn put_fixed<F: numpy::Element>(
    out: &Bound<'_, PyDict>,
    outputs: &Outputs,
    (h, w): (usize, usize),
    [color, depth, normal, uv, albedo, depth_z, position, alpha]: [Vec<F>; 8],
    [instance_id, primitive_id, sample_count]: [Vec<i32>; 3],
) -> PyResult<()> {
    for (on, name, shape, buf) in [
        (outputs.color, "color", &[h, w, 3][..], color),
        (outputs.depth, "depth", &[h, w][..], depth),
        (outputs.normal, "normal", &[h, w, 3][..], normal),
        (outputs.uv, "uv", &[h, w, 2][..], uv),
        (outputs.albedo, "albedo", &[h, w, 3][..], albedo),
        (outputs.depth_z, "depth_z", &[h, w][..], depth_z),
        (outputs.position, "position", &[h, w, 3][..], position),
        (outputs.alpha, "alpha", &[h, w][..], alpha),
    ] {
        if on {
            put(out, name, shape, buf)?;
        }
    }
    for (on, name, ids) in [
        (outputs.instance_id, "instance_id", instance_id),
        (outputs.primitive_id, "primitive_id", primitive_id),
        (outputs.sample_count, "sample_count", sample_count),
    ] {
        if on {
            put(out, name, &[h, w], ids)?;
        }
    }
    Ok(())
}

/// `put_fixed` with the buffers of a `Frame` or a `PreciseFrame` (the same fields, f32 or f64).
macro_rules! put_frame {
    ($out:expr, $outputs:expr, $size:expr, $frame:ident) => {
        put_fixed(
            $out,
            $outputs,
            $size,
            [
                $frame.color,
                $frame.depth,
                $frame.normal,
                $frame.uv,
                $frame.albedo,
                $frame.depth_z,
                $frame.position,
                $frame.alpha,
            ],
            [$frame.instance_id, $frame.primitive_id, $frame.sample_count],
        )
    };
}

/// The f32 path's outputs, per-term outputs and stats.
pub(crate) fn frame_dict<'py>(
    py: Python<'py>,
    frame: Frame,
    outputs: &Outputs,
    stats: &Stats,
    run: &Run<'_>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let size = (frame.height, frame.width);
    put_frame!(&out, outputs, size, frame)?;
    for ((name, _), (_, buf)) in outputs.terms.iter().zip(frame.terms) {
        put(&out, name, &[size.0, size.1, 3], buf)?;
    }
    out.set_item("stats", stats_dict(py, stats, run)?)?;
    Ok(out)
}

/// The f64 path's outputs (float64 colour, depth and normal) and stats; `wall` is the whole
/// render's time, reported as its trace time too (the path does not time its phases).
pub(crate) fn precise_dict<'py>(
    py: Python<'py>,
    frame: PreciseFrame,
    outputs: &Outputs,
    size: (usize, usize),
    (wall, lights): (Duration, usize),
    run: &Run<'_>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    put_frame!(&out, outputs, size, frame)?;
    let [camera_rays, shadow_rays, reflection_rays] = frame.rays;
    let pixels = (size.0 * size.1) as u64;
    let stats = Stats {
        trace: wall,
        wall,
        camera_rays,
        shadow_rays,
        reflection_rays,
        samples: if outputs.color {
            u64::from(run.spp) * pixels
        } else {
            0
        },
        // Every light at every hit: the reference culls none.
        light_selections: 1,
        lights_shaded: lights as u64,
        ..Stats::default()
    };
    out.set_item("stats", stats_dict(py, &stats, run)?)?;
    Ok(out)
}

/// `frame.stats`: seconds per phase, rays by kind, the effects simulated, sizes and settings.
fn stats_dict<'py>(py: Python<'py>, stats: &Stats, run: &Run<'_>) -> PyResult<Bound<'py, PyDict>> {
    let s = PyDict::new(py);
    s.set_item("build_s", run.build_s)?;
    s.set_item("bvh_reused", run.build_s == 0.0)?;
    s.set_item("trace_s", stats.trace.as_secs_f64())?;
    s.set_item("shade_s", stats.shade.as_secs_f64())?;
    s.set_item("render_s", stats.wall.as_secs_f64())?;
    s.set_item(
        "rays",
        stats.camera_rays + stats.shadow_rays + stats.reflection_rays,
    )?;
    s.set_item("camera_rays", stats.camera_rays)?;
    s.set_item("shadow_rays", stats.shadow_rays)?;
    s.set_item("reflection_rays", stats.reflection_rays)?;
    s.set_item("samples", stats.samples)?;
    s.set_item("lights_per_tile", stats.lights_per_tile())?;
    s.set_item("cutoff_bound", f64::from(stats.cutoff_bound))?;
    s.set_item("effects", run.effects.clone())?;
    s.set_item("triangles", run.geometry.triangle_count())?;
    s.set_item("bvh_triangles", run.geometry.stored_triangle_count())?;
    s.set_item(
        "threads",
        render::with_threads(run.threads, rayon::current_num_threads),
    )?;
    s.set_item("spp", run.spp)?;
    s.set_item("bvh", run.bvh)?;
    s.set_item("precision", run.precision)?;
    s.set_item("textures", run.textures.0)?;
    s.set_item("texture_bytes", run.textures.1)?;
    Ok(s)
}
