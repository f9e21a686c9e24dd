//! All PyO3: the `phongtrace._core` module, NumPy in and out, and the one error mapping.
//!
//! The Python package (`python/phongtrace/`) validates and normalises user input, then calls
//! these functions with plain tuples; this file turns them into core types (which validate
//! again), releases the GIL for BVH builds and renders, and hands the output buffers to NumPy
//! without copying them. While a render runs on the worker pool, the calling thread wakes every
//! 50 ms to check for Ctrl-C (KeyboardInterrupt) and to report progress.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use glam::{DVec3, Vec3A};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::accel::bvh::BuildQuality;
use crate::accel::geometry::{check_transform, Geometry, Instance};
use crate::error::Error;
use crate::precise::{self, LightF64, MaterialF64, PreciseGeometry, PrecisePlan};
use crate::render::plan::{Options, Outputs, Plan, SceneLight};
use crate::render::sample::Sampler;
use crate::render::{self, Progress};
use crate::scene::camera::Camera;
use crate::scene::light::Light;
use crate::scene::material::{self, Material, SpecularModel};
use crate::scene::mesh::Mesh;

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Value { .. } | Error::Parse { .. } => PyValueError::new_err(e.to_string()),
            Error::Io { .. } => PyOSError::new_err(e.to_string()),
            Error::Cancelled => PyKeyboardInterrupt::new_err("render cancelled"),
        }
    }
}

type Rgb = [f64; 3];
/// `(emissive, ambient, diffuse, specular, shininess, specular_model, reflectivity)`.
type MaterialArgs = (Rgb, Rgb, Rgb, Rgb, f64, String, Rgb);
/// `(kind, intensity, position, direction, attenuation, cutoff_deg, exponent, cast_shadows)`.
type LightArgs = (String, Rgb, Rgb, Rgb, Rgb, f64, f64, bool);
/// `(eye, target, up, fov_deg, width, height)`.
type CameraArgs = (Rgb, Rgb, Rgb, f64, u32, u32);

/// A render's arguments, as the dict `phongtrace.render` validated and built (one key each).
#[derive(Clone, FromPyObject)]
#[pyo3(from_item_all)]
struct RenderArgs {
    camera: CameraArgs,
    lights: Vec<LightArgs>,
    materials: Vec<MaterialArgs>,
    background: Rgb,
    outputs: Vec<String>,
    spp: u32,
    seed: u64,
    sampler: String,
    tolerance: Option<f64>,
    max_depth: u32,
    threads: usize,
    bvh: String,
    precision: String,
    layout: String,
}

fn vec3(v: Rgb) -> Vec3A {
    Vec3A::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn material_from(args: MaterialArgs) -> PyResult<Material> {
    let (emissive, ambient, diffuse, specular, shininess, model, reflectivity) = args;
    let model = match model.as_str() {
        "blinn" => SpecularModel::Blinn,
        "phong" => SpecularModel::Phong,
        other => {
            return Err(Error::value(
                "specular_model",
                format!("must be \"blinn\" or \"phong\", got {other:?}"),
            )
            .into())
        }
    };
    let m = Material {
        emissive: vec3(emissive),
        ambient: vec3(ambient),
        diffuse: vec3(diffuse),
        specular: vec3(specular),
        shininess: shininess as f32,
        model,
        reflectivity: vec3(reflectivity),
    };
    m.validate()?;
    Ok(m)
}

fn material_to(m: &Material) -> MaterialArgs {
    let f = |v: Vec3A| v.to_array().map(f64::from);
    let model = match m.model {
        SpecularModel::Blinn => "blinn",
        SpecularModel::Phong => "phong",
    };
    (
        f(m.emissive),
        f(m.ambient),
        f(m.diffuse),
        f(m.specular),
        f64::from(m.shininess),
        model.to_string(),
        f(m.reflectivity),
    )
}

/// A core light from its tuple, in the render space of `geometry` (world space if `None`).
fn light_from(args: LightArgs, geometry: Option<&Geometry>, index: usize) -> PyResult<SceneLight> {
    let (kind, intensity, mut position, direction, mut attenuation, cutoff, exponent, cast_shadows) =
        args;
    if let Some(g) = geometry {
        position = g.to_render_space(position);
        attenuation = g.attenuation_to_render_space(attenuation);
    }
    let light = match kind.as_str() {
        "ambient" => Light::ambient(intensity)?,
        "directional" => Light::directional(direction, intensity)?,
        "point" => Light::point(position, intensity, attenuation)?,
        "spot" => Light::spot(
            position,
            direction,
            intensity,
            attenuation,
            cutoff,
            exponent,
        )?,
        other => {
            return Err(Error::value(
                "light",
                format!("unknown kind {other:?}; expected ambient, directional, point or spot"),
            )
            .into())
        }
    };
    Ok(SceneLight {
        light,
        cast_shadows,
        index,
    })
}

fn quality_from(name: &str) -> PyResult<BuildQuality> {
    BuildQuality::parse(name).ok_or_else(|| {
        Error::value(
            "bvh",
            format!(
                "unknown preset {name:?}; expected fastest, very_fast, fast, medium, slow or very_slow"
            ),
        )
        .into()
    })
}

/// A validated mesh in object space, shared by every instance of it.
#[pyclass(name = "Mesh", module = "phongtrace._core", frozen)]
struct PyMesh {
    inner: Arc<Mesh>,
}

/// The rows of an `(N, 3)` array as one flat slice: borrowed when the array is C-contiguous
/// (what the Python side passes), copied otherwise, so a mesh is copied once, into `Mesh`.
fn rows3<'a, T: numpy::Element + Copy>(
    name: &str,
    a: &'a PyReadonlyArray2<T>,
) -> PyResult<std::borrow::Cow<'a, [T]>> {
    let shape = a.as_array().shape().to_vec();
    if shape[1] != 3 {
        return Err(Error::value(
            name,
            format!("must have shape (N, 3), got ({}, {})", shape[0], shape[1]),
        )
        .into());
    }
    Ok(match a.as_slice() {
        Ok(flat) => flat.into(),
        Err(_) => a.as_array().iter().copied().collect::<Vec<T>>().into(),
    })
}

#[pymethods]
impl PyMesh {
    #[new]
    #[pyo3(signature = (vertices, faces, normals=None))]
    fn new(
        vertices: PyReadonlyArray2<f32>,
        faces: PyReadonlyArray2<i64>,
        normals: Option<PyReadonlyArray2<f32>>,
    ) -> PyResult<Self> {
        let v = rows3("vertices", &vertices)?;
        let f = rows3("faces", &faces)?;
        let n = normals.as_ref().map(|n| rows3("normals", n)).transpose()?;
        Ok(PyMesh {
            inner: Arc::new(Mesh::new(&v, &f, n.as_deref())?),
        })
    }

    /// Number of vertices.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.inner.positions.len()
    }

    /// Number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.inner.triangle_count()
    }
}

/// The scene's geometry: instances of meshes, and the BVH built over them on demand.
#[pyclass(name = "Scene", module = "phongtrace._core")]
struct PyScene {
    instances: Vec<Instance>,
    /// The built geometry and the preset it was built with; `None` after any change.
    built: Option<(Arc<Geometry>, BuildQuality)>,
    /// The double-precision geometry, built on the first `precision="f64"` render.
    precise: Option<Arc<PreciseGeometry>>,
}

impl PyScene {
    /// Validates a render's arguments, builds or reuses the BVH, and places the camera and the
    /// lights in its render space: `(geometry, build seconds, camera, plan)`.
    fn plan(
        &mut self,
        py: Python<'_>,
        args: RenderArgs,
    ) -> PyResult<(Arc<Geometry>, f64, Camera, Plan)> {
        let RenderArgs {
            camera,
            lights,
            materials,
            background,
            outputs,
            spp,
            seed,
            sampler,
            tolerance,
            max_depth,
            threads,
            bvh,
            precision,
            layout,
        } = args;
        let packets = match layout.as_str() {
            "bvh2" => true,
            "cwbvh" => false,
            other => {
                return Err(Error::value(
                    "layout",
                    format!("must be \"bvh2\" or \"cwbvh\", got {other:?}"),
                )
                .into())
            }
        };
        if precision != "f32" && precision != "f64" {
            return Err(Error::value(
                "precision",
                format!("must be \"f32\" or \"f64\", got {precision:?}"),
            )
            .into());
        }
        // Validate everything before any work; the BVH is built (or reused) first because
        // the camera and lights are placed in its render space.
        let (eye, target, up, fov, width, height) = camera;
        Camera::new(eye, target, up, fov, width, height)?;
        for (i, l) in lights.iter().enumerate() {
            light_from(l.clone(), None, i)?;
        }
        let materials = materials
            .into_iter()
            .map(material_from)
            .collect::<PyResult<Vec<_>>>()?;
        if materials.len() != self.instances.len() {
            return Err(Error::value(
                "materials",
                format!(
                    "need one per instance ({}), got {}",
                    self.instances.len(),
                    materials.len()
                ),
            )
            .into());
        }
        let outputs = Outputs::parse(&outputs, lights.len())?;
        let sampler = Sampler::parse(&sampler).ok_or_else(|| {
            Error::value(
                "sampler",
                format!("must be \"stratified\" or \"random\", got {sampler:?}"),
            )
        })?;
        let quality = quality_from(&bvh)?;
        let (geometry, build_s) = self.geometry(py, quality, threads)?;
        let place = |p: Rgb| geometry.to_render_space(p);
        // Render space is f32 centred on the geometry: a camera that is valid in world space
        // but cannot be placed there (eye and target closer than f32 resolves at the geometry's
        // size) is refused with the reason, not rendered as a degenerate image.
        let camera =
            Camera::new(place(eye), place(target), up, fov, width, height).map_err(|e| {
                let size = 1.0 / geometry.scale();
                let gap = (DVec3::from_array(target) - DVec3::from_array(eye)).length();
                Error::value(
                    "eye",
                    format!(
                    "must be farther from target: they are {gap:.3e} apart, but float32 positions \
                     beside geometry of radius ~{size:.3e} step by ~{:.1e}; move the camera back \
                     or render the part of the scene near it ({e})",
                    size * 1.2e-7
                ),
                )
            })?;
        let lights = lights
            .into_iter()
            .enumerate()
            .map(|(i, l)| light_from(l, Some(&geometry), i))
            .collect::<PyResult<Vec<_>>>()?;
        let smooth = self.instances.iter().any(|i| i.mesh.normals.is_some());
        let options = Options {
            outputs,
            spp,
            seed,
            sampler,
            tolerance,
            max_depth,
            background,
            packets,
        };
        let mut plan = Plan::new(options, &lights, materials, smooth)?;
        plan.depth_scale = (1.0 / geometry.scale()) as f32;
        Ok((geometry, build_s, camera, plan))
    }

    /// The geometry for `quality`, building it (without the GIL) if needed; and the build time.
    fn geometry(
        &mut self,
        py: Python<'_>,
        quality: BuildQuality,
        threads: usize,
    ) -> PyResult<(Arc<Geometry>, f64)> {
        if let Some((g, q)) = &self.built {
            if *q == quality {
                return Ok((g.clone(), 0.0));
            }
        }
        let instances = self.instances.clone();
        let start = Instant::now();
        let g = py.detach(move || {
            render::with_threads(threads, || Geometry::build(&instances, quality))
        })?;
        let g = Arc::new(g);
        self.built = Some((g.clone(), quality));
        Ok((g, start.elapsed().as_secs_f64()))
    }

    /// `render(precision="f64")`: validates as the fast path does, then renders with
    /// `precise.rs` from the caller's f64 numbers, and returns float64 arrays.
    fn render_f64<'py>(
        &mut self,
        py: Python<'py>,
        args: RenderArgs,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if args.tolerance.is_some() {
            return Err(Error::value(
                "tolerance",
                "must not be given with precision=\"f64\": the reference mode samples every pixel uniformly",
            )
            .into());
        }
        let raw = args.clone();
        let (geometry, mut build_s, _, plan) = self.plan(py, args)?;
        if !plan.outputs.terms.is_empty() {
            let names: Vec<&String> = plan.outputs.terms.iter().map(|(n, _)| n).collect();
            return Err(Error::value(
                "outputs",
                format!("per-term outputs are not available with precision=\"f64\", got {names:?}"),
            )
            .into());
        }
        let precise = match &self.precise {
            Some(p) => p.clone(),
            None => {
                let start = Instant::now();
                let instances = self.instances.clone();
                let (origin, scale) = (geometry.origin(), geometry.scale());
                let p = py.detach(move || {
                    render::with_threads(raw.threads, || {
                        PreciseGeometry::build(&instances, origin, scale)
                    })
                });
                build_s += start.elapsed().as_secs_f64();
                let p = Arc::new(p);
                self.precise = Some(p.clone());
                p
            }
        };
        let (eye, target, up, fov, width, height) = raw.camera;
        let d = DVec3::from_array;
        let place = |p: Rgb| d(geometry.to_render_space(p));
        let forward = (d(target) - d(eye)).normalize();
        let right = forward.cross(d(up)).normalize();
        let lights = raw
            .lights
            .iter()
            .map(|l| {
                let (kind, intensity, position, direction, attenuation, cutoff, exponent, shadows) =
                    l.clone();
                let intensity = d(intensity);
                match kind.as_str() {
                    "ambient" => LightF64::Ambient { intensity },
                    "directional" => LightF64::Directional {
                        to_light: -d(direction).normalize(),
                        intensity,
                        shadows,
                    },
                    spot => LightF64::Local {
                        position: place(position),
                        axis: d(direction).normalize_or_zero(),
                        intensity,
                        attenuation: d(geometry.attenuation_to_render_space(attenuation)),
                        cos_cutoff: cutoff.to_radians().cos(),
                        exponent,
                        spot: spot == "spot",
                        shadows,
                    },
                }
            })
            .collect();
        let materials = raw
            .materials
            .iter()
            .map(|m| MaterialF64 {
                emissive: d(m.0),
                ambient: d(m.1),
                diffuse: d(m.2),
                specular: d(m.3),
                shininess: m.4,
                phong: m.5 == "phong",
                reflectivity: d(m.6),
            })
            .collect();
        let outputs = plan.outputs.clone();
        let pplan = PrecisePlan {
            outputs: outputs.clone(),
            eye: place(eye),
            forward,
            right,
            up: right.cross(forward),
            tan_half_fov: (fov.to_radians() * 0.5).tan(),
            width,
            height,
            spp: plan.spp,
            sampler: plan.sampler,
            seed: plan.seed,
            max_depth: plan.max_depth,
            lights,
            materials,
            background: d(raw.background),
        };
        let start = Instant::now();
        let threads = raw.threads;
        let job = {
            let precise = precise.clone();
            move |state: &Progress| {
                render::with_threads(threads, || precise::render(&precise, &pplan, state))
            }
        };
        let frame = run_polled(py, threads, height as usize, progress.as_ref(), job)?;
        let wall = start.elapsed();
        let (h, w) = (height as usize, width as usize);
        let out = PyDict::new(py);
        let shape_err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
        if outputs.color {
            let a = Array3::from_shape_vec((h, w, 3), frame.color).map_err(shape_err)?;
            out.set_item("color", a.into_pyarray(py))?;
        }
        if outputs.depth {
            let a = Array2::from_shape_vec((h, w), frame.depth).map_err(shape_err)?;
            out.set_item("depth", a.into_pyarray(py))?;
        }
        if outputs.normal {
            let a = Array3::from_shape_vec((h, w, 3), frame.normal).map_err(shape_err)?;
            out.set_item("normal", a.into_pyarray(py))?;
        }
        for (on, name, ids) in [
            (outputs.instance_id, "instance_id", frame.instance_id),
            (outputs.primitive_id, "primitive_id", frame.primitive_id),
            (outputs.sample_count, "sample_count", frame.sample_count),
        ] {
            if on {
                let a = Array2::from_shape_vec((h, w), ids).map_err(shape_err)?;
                out.set_item(name, a.into_pyarray(py))?;
            }
        }
        let [camera_rays, shadow_rays, reflection_rays] = frame.rays;
        let stats = render::Stats {
            trace: wall,
            wall,
            camera_rays,
            shadow_rays,
            reflection_rays,
            samples: if outputs.color {
                u64::from(plan.spp) * (w * h) as u64
            } else {
                0
            },
            ..render::Stats::default()
        };
        let effects = plan.explain();
        let on: Vec<&str> = effects.iter().filter(|e| e.1).map(|e| e.0).collect();
        let s = stats_dict(
            py, &geometry, build_s, &stats, on, threads, plan.spp, &raw.bvh,
        )?;
        s.set_item("precision", "f64")?;
        out.set_item("stats", s)?;
        Ok(out)
    }
}

#[pymethods]
impl PyScene {
    #[new]
    fn new() -> Self {
        PyScene {
            instances: Vec::new(),
            built: None,
            precise: None,
        }
    }

    /// Adds an instance of `mesh` placed by the row-major 4x4 `transform`; returns its id.
    fn add_instance(&mut self, mesh: &PyMesh, transform: [[f64; 4]; 4]) -> PyResult<usize> {
        let world_from_object = check_transform(transform)?;
        self.instances.push(Instance {
            mesh: mesh.inner.clone(),
            world_from_object,
        });
        self.built = None;
        self.precise = None;
        Ok(self.instances.len() - 1)
    }

    /// Number of instances.
    #[getter]
    fn instance_count(&self) -> usize {
        self.instances.len()
    }

    /// True when a BVH is built and current.
    #[getter]
    fn is_built(&self) -> bool {
        self.built.is_some()
    }

    /// Builds the BVH now if it is missing or was built with another preset; returns seconds.
    #[pyo3(signature = (bvh="fast", threads=0))]
    fn build(&mut self, py: Python<'_>, bvh: &str, threads: usize) -> PyResult<f64> {
        let quality = quality_from(bvh)?;
        Ok(self.geometry(py, quality, threads)?.1)
    }

    /// Each effect and whether a render with these arguments would simulate it, with the reason:
    /// a list of `(name, on, why)` (builds the BVH if needed, renders nothing).
    fn explain(
        &mut self,
        py: Python<'_>,
        args: RenderArgs,
    ) -> PyResult<Vec<(&'static str, bool, String)>> {
        let (_, _, _, plan) = self.plan(py, args)?;
        Ok(plan.explain())
    }

    /// Renders; returns a dict of NumPy arrays plus `"stats"`.
    #[pyo3(signature = (args, progress=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        args: RenderArgs,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if args.precision == "f64" {
            return self.render_f64(py, args, progress);
        }
        let (threads, bvh, spp) = (args.threads, args.bvh.clone(), args.spp);
        let (geometry, build_s, camera, plan) = self.plan(py, args)?;
        let height = camera.height;

        let outputs = plan.outputs.clone();
        let effects = plan.explain();
        let job = {
            let geometry = geometry.clone();
            move |state: &Progress| {
                render::with_threads(threads, || render::render(&geometry, &camera, &plan, state))
            }
        };
        let (frame, stats) = run_polled(py, threads, height as usize, progress.as_ref(), job)?;

        let out = PyDict::new(py);
        let (h, w) = (frame.height, frame.width);
        let shape_err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
        if outputs.color {
            out.set_item(
                "color",
                Array3::from_shape_vec((h, w, 3), frame.color)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        if outputs.depth {
            out.set_item(
                "depth",
                Array2::from_shape_vec((h, w), frame.depth)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        if outputs.normal {
            out.set_item(
                "normal",
                Array3::from_shape_vec((h, w, 3), frame.normal)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        if outputs.instance_id {
            out.set_item(
                "instance_id",
                Array2::from_shape_vec((h, w), frame.instance_id)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        if outputs.primitive_id {
            out.set_item(
                "primitive_id",
                Array2::from_shape_vec((h, w), frame.primitive_id)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        if outputs.sample_count {
            out.set_item(
                "sample_count",
                Array2::from_shape_vec((h, w), frame.sample_count)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        for ((name, _), buf) in outputs.terms.iter().zip(frame.terms) {
            out.set_item(
                name,
                Array3::from_shape_vec((h, w, 3), buf.1)
                    .map_err(shape_err)?
                    .into_pyarray(py),
            )?;
        }
        let on: Vec<&str> = effects.iter().filter(|e| e.1).map(|e| e.0).collect();
        let s = stats_dict(py, &geometry, build_s, &stats, on, threads, spp, &bvh)?;
        s.set_item("precision", "f32")?;
        out.set_item("stats", s)?;
        Ok(out)
    }
}

/// `frame.stats`: seconds per phase, rays by kind, the effects simulated, sizes and settings.
#[allow(clippy::too_many_arguments)]
fn stats_dict<'py>(
    py: Python<'py>,
    geometry: &Geometry,
    build_s: f64,
    stats: &render::Stats,
    effects: Vec<&str>,
    threads: usize,
    spp: u32,
    bvh: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let s = PyDict::new(py);
    s.set_item("build_s", build_s)?;
    s.set_item("bvh_reused", build_s == 0.0)?;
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
    s.set_item("effects", effects)?;
    s.set_item("triangles", geometry.triangle_count())?;
    s.set_item("bvh_triangles", geometry.stored_triangle_count())?;
    s.set_item(
        "threads",
        render::with_threads(threads, rayon::current_num_threads),
    )?;
    s.set_item("spp", spp)?;
    s.set_item("bvh", bvh)?;
    Ok(s)
}

/// Runs `job` on a worker of the `threads` pool while this thread, every 50 ms, checks for
/// Ctrl-C and calls `progress(rows_done, rows)`; an exception from either cancels the job and
/// is raised. Starting the job on the pool, not on a thread of its own, took the fixed cost of
/// a render call from 1.3-1.9 ms to 0.08 ms (an 8x8 frame of the bunny, 2 threads).
fn run_polled<T: Send + 'static>(
    py: Python<'_>,
    threads: usize,
    rows: usize,
    progress: Option<&Bound<'_, PyAny>>,
    job: impl FnOnce(&Progress) -> crate::error::Result<T> + Send + 'static,
) -> PyResult<T> {
    let state = Arc::new(Progress::default());
    let (tx, rx) = mpsc::channel();
    // A Receiver is not Sync; the Mutex lets `detach` borrow it (only this thread locks it).
    let rx = std::sync::Mutex::new(rx);
    let recv = |timeout: Option<Duration>| {
        let rx = rx.lock().unwrap_or_else(|e| e.into_inner());
        match timeout {
            Some(t) => rx.recv_timeout(t),
            None => rx.recv().map_err(|_| mpsc::RecvTimeoutError::Disconnected),
        }
    };
    {
        let state = state.clone();
        render::spawn_on_threads(threads, move || {
            // A panic must not unwind out of a pool worker (rayon would abort the process):
            // it becomes an error raised in Python.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(&state)));
            let _ = tx.send(r.unwrap_or_else(|_| {
                Err(Error::value(
                    "render",
                    "stopped on an internal error (a panic); please report it",
                ))
            }));
        });
    }
    let result = loop {
        match py.detach(|| recv(Some(Duration::from_millis(50)))) {
            Ok(r) => break r,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                break Err(Error::value(
                    "render",
                    "the render thread stopped unexpectedly",
                ))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        let polled = py.check_signals().and_then(|_| match progress {
            Some(cb) => cb
                .call1((state.rows_done.load(Ordering::Relaxed), rows))
                .map(drop),
            None => Ok(()),
        });
        if let Err(e) = polled {
            state.cancel.store(true, Ordering::Relaxed);
            let _ = py.detach(|| recv(None));
            return Err(e);
        }
    };
    Ok(result?)
}

/// One OBJ object: `(name, vertices, faces, normals or None, material tuple or None)`.
type LoadedArgs<'py> = (
    String,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<i64>>,
    Option<Bound<'py, PyArray2<f32>>>,
    Option<MaterialArgs>,
);

/// Loads an OBJ file (and its MTL); returns the objects and a list of warnings.
#[pyfunction]
fn load_obj(py: Python<'_>, path: PathBuf) -> PyResult<(Vec<LoadedArgs<'_>>, Vec<String>)> {
    let loaded = py.detach(|| crate::scene::obj::load(&path))?;
    let mut out = Vec::with_capacity(loaded.meshes.len());
    for m in loaded.meshes {
        let nv = m.mesh.positions.len();
        let flat = |v: &[glam::Vec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
        let shape_err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
        let vertices =
            Array2::from_shape_vec((nv, 3), flat(&m.mesh.positions)).map_err(shape_err)?;
        let faces: Vec<i64> = m.mesh.faces.iter().flat_map(|f| f.map(i64::from)).collect();
        let faces = Array2::from_shape_vec((m.mesh.faces.len(), 3), faces).map_err(shape_err)?;
        let normals = match &m.mesh.normals {
            Some(n) => Some(
                Array2::from_shape_vec((nv, 3), flat(n))
                    .map_err(shape_err)?
                    .into_pyarray(py),
            ),
            None => None,
        };
        out.push((
            m.name,
            vertices.into_pyarray(py),
            faces.into_pyarray(py),
            normals,
            m.material.as_ref().map(material_to),
        ));
    }
    Ok((out, loaded.warnings))
}

/// Evaluates the BRDF for rows of directions: `(N, 3)` arrays in, `(N, 3)` RGB out.
#[pyfunction]
fn brdf<'py>(
    py: Python<'py>,
    material: MaterialArgs,
    w_in: PyReadonlyArray2<'py, f64>,
    w_out: PyReadonlyArray2<'py, f64>,
    normal: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = material_from(material)?;
    let (wi, wo, n) = (w_in.as_array(), w_out.as_array(), normal.as_array());
    let rows = wi.nrows();
    for (name, a) in [("w_in", &wi), ("w_out", &wo), ("normal", &n)] {
        if a.ncols() != 3 || a.nrows() != rows {
            return Err(Error::value(
                name,
                format!("must have shape ({rows}, 3), got {:?}", a.shape()),
            )
            .into());
        }
    }
    let row = |a: &numpy::ndarray::ArrayView2<f64>, i: usize| {
        Vec3A::new(a[[i, 0]] as f32, a[[i, 1]] as f32, a[[i, 2]] as f32)
    };
    let mut out = Array2::<f64>::zeros((rows, 3));
    for i in 0..rows {
        let f = material::brdf(&m, row(&wi, i), row(&wo, i), row(&n, i));
        for c in 0..3 {
            out[[i, c]] = f64::from(f[c]);
        }
    }
    Ok(out.into_pyarray(py))
}

/// The native core of phongtrace.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMesh>()?;
    m.add_class::<PyScene>()?;
    m.add_function(wrap_pyfunction!(load_obj, m)?)?;
    m.add_function(wrap_pyfunction!(brdf, m)?)?;
    m.add("MAX_SPP", crate::render::plan::MAX_SPP)?;
    m.add("OUTPUTS", crate::render::plan::Outputs::NAMES.to_vec())?;
    m.add("MAX_DEPTH", crate::render::plan::MAX_DEPTH)?;
    Ok(())
}
