//! `Scene`: instances of meshes, the geometry built over them on demand, and the render call.
//!
//! One `Scene` may render on many Python threads at once. Its state sits behind a mutex that
//! is only ever taken with the GIL released (`with_state`), and its holder never needs the GIL,
//! so no lock order can deadlock; a BVH build runs under it, so renders that arrive while the
//! geometry is missing wait for that one build instead of each building their own. A render
//! takes the built geometry as an `Arc` and renders it read-only, so renders run side by side,
//! each giving the image it gives alone. `add_instance` during a render changes the next
//! render's geometry, not that one's (`phongtrace.Scene.add_mesh` waits for running renders,
//! so the package's renders always see a scene whole).
//!
//! A render is one job on the worker pool; this thread wakes every 50 ms to check for Ctrl-C
//! (KeyboardInterrupt) and to report progress. A panic in the job, or a job that vanishes,
//! is an internal fault (RuntimeError), never a user error.

use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::accel::bvh::BuildQuality;
use crate::accel::geometry::Geometry;
use crate::error::{Error, Result};
use crate::precise::{self, PreciseGeometry};
use crate::python::convert::{self, RenderArgs, Request};
use crate::python::frame::{frame_dict, precise_dict, Run};
use crate::python::mesh::PyMesh;
use crate::render::{self, Progress};
use crate::scene::instance::{check_transform, Instance};
use crate::scene::place;

/// What a `Scene` holds; see the module doc for who may lock it and when.
#[derive(Default)]
struct State {
    instances: Vec<Instance>,
    /// The built geometry and the preset it was built with; `None` after any change.
    built: Option<(Arc<Geometry>, BuildQuality)>,
    /// The double-precision geometry, built on the first `precision="f64"` render.
    precise: Option<Arc<PreciseGeometry>>,
}

impl State {
    /// The geometry for `quality`, building it if needed; and the seconds the build took.
    fn geometry(&mut self, quality: BuildQuality, threads: usize) -> Result<(Arc<Geometry>, f64)> {
        if let Some((g, q)) = &self.built {
            if *q == quality {
                return Ok((g.clone(), 0.0));
            }
        }
        let start = Instant::now();
        let g = render::with_threads(threads, || Geometry::build(&self.instances, quality))?;
        let g = Arc::new(g);
        self.built = Some((g.clone(), quality));
        Ok((g, start.elapsed().as_secs_f64()))
    }

    /// The double-precision geometry in the render space of `geometry`, built if needed.
    fn precise(&mut self, geometry: &Geometry, threads: usize) -> (Arc<PreciseGeometry>, f64) {
        if let Some(p) = &self.precise {
            return (p.clone(), 0.0);
        }
        let start = Instant::now();
        let (origin, scale) = (geometry.origin(), geometry.scale());
        let p = render::with_threads(threads, || {
            PreciseGeometry::build(&self.instances, origin, scale)
        });
        let p = Arc::new(p);
        self.precise = Some(p.clone());
        (p, start.elapsed().as_secs_f64())
    }
}

/// The scene's geometry: instances of meshes, and the BVH built over them on demand.
#[pyclass(name = "Scene", module = "phongtrace._core", frozen)]
pub(crate) struct PyScene {
    state: Mutex<State>,
}

impl PyScene {
    /// Runs `f` on the locked state with the GIL released (see the module doc).
    fn with_state<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut State) -> R + Send) -> R {
        py.detach(|| f(&mut self.state.lock().unwrap_or_else(PoisonError::into_inner)))
    }

    /// Checks `request` against the scene and builds (or reuses) what it renders:
    /// `(geometry, precise geometry if f64, build seconds)`.
    fn prepare(
        &self,
        py: Python<'_>,
        request: &Request,
    ) -> Result<(Arc<Geometry>, Option<Arc<PreciseGeometry>>, f64)> {
        self.with_state(py, |s| {
            let instances = s.instances.len();
            match request.f64 {
                true => request.spec.validate_f64(instances)?,
                false => request.spec.validate(instances)?,
            }
            let (geometry, build_s) = s.geometry(request.quality, request.threads)?;
            if !request.f64 {
                return Ok((geometry, None, build_s));
            }
            let (precise, precise_s) = s.precise(&geometry, request.threads);
            Ok((geometry, Some(precise), build_s + precise_s))
        })
    }

    /// `render(precision="f64")`: the reference path, float64 arrays.
    fn render_f64<'py>(
        &self,
        py: Python<'py>,
        request: Request,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (geometry, precise, build_s) = self.prepare(py, &request)?;
        let precise = precise.ok_or_else(|| Error::internal("render", "no f64 geometry"))?;
        if request.spec.options.light_cutoff > 0.0 {
            return Err(Error::value(
                "light_cutoff",
                "applies to precision=\"f32\"; the f64 reference shades every light at every hit",
            )
            .into());
        }
        let (pplan, plan) = place::place_f64(&request.spec, &geometry)?;
        let outputs = pplan.outputs.clone();
        let (width, height) = (pplan.camera.width as usize, pplan.camera.height as usize);
        let threads = request.threads;
        let start = Instant::now();
        let job = move |state: &Progress| {
            render::with_threads(threads, || precise::render(&precise, &pplan, state))
        };
        let frame = run_polled(py, threads, height, progress.as_ref(), job)?;
        let wall = start.elapsed();
        let run = Run {
            geometry: &geometry,
            build_s,
            effects: effects(&plan.explain()),
            threads,
            spp: plan.spp,
            bvh: &request.bvh,
            precision: "f64",
            textures: plan.texture_storage(),
        };
        let lights = plan.lights.len();
        precise_dict(py, frame, &outputs, (height, width), (wall, lights), &run)
    }
}

/// The names of the effects that are on.
fn effects(explained: &[(&'static str, bool, String)]) -> Vec<&'static str> {
    explained.iter().filter(|e| e.1).map(|e| e.0).collect()
}

#[pymethods]
impl PyScene {
    #[new]
    fn new() -> Self {
        PyScene {
            state: Mutex::new(State::default()),
        }
    }

    /// Adds an instance of `mesh` placed by the row-major 4x4 `transform`; returns its id.
    fn add_instance(
        &self,
        py: Python<'_>,
        mesh: &PyMesh,
        transform: [[f64; 4]; 4],
    ) -> PyResult<usize> {
        let instance = Instance {
            mesh: mesh.inner.clone(),
            world_from_object: check_transform(transform)?,
        };
        Ok(self.with_state(py, |s| {
            s.instances.push(instance);
            s.built = None;
            s.precise = None;
            s.instances.len() - 1
        }))
    }

    /// Number of instances.
    #[getter]
    fn instance_count(&self, py: Python<'_>) -> usize {
        self.with_state(py, |s| s.instances.len())
    }

    /// True when a BVH is built and current.
    #[getter]
    fn is_built(&self, py: Python<'_>) -> bool {
        self.with_state(py, |s| s.built.is_some())
    }

    /// Builds the BVH now if it is missing or was built with another preset; returns seconds.
    #[pyo3(signature = (bvh="fast", threads=0))]
    fn build(&self, py: Python<'_>, bvh: &str, threads: usize) -> PyResult<f64> {
        let quality = convert::quality(bvh)?;
        Ok(self.with_state(py, |s| s.geometry(quality, threads))?.1)
    }

    /// Each effect and whether a render with these arguments would simulate it, with the reason:
    /// a list of `(name, on, why)` (builds the BVH if needed, renders nothing).
    fn explain(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = convert::render_args)] args: RenderArgs,
    ) -> PyResult<Vec<(&'static str, bool, String)>> {
        let request = Request {
            f64: false,
            ..Request::try_from(args)?
        };
        let (geometry, _, _) = self.prepare(py, &request)?;
        let (_, plan) = place::place(&request.spec, &geometry)?;
        Ok(plan.explain())
    }

    /// Renders; returns a dict of NumPy arrays plus `"stats"`.
    #[pyo3(signature = (args, progress=None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = convert::render_args)] args: RenderArgs,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let request = Request::try_from(args)?;
        if request.f64 {
            return self.render_f64(py, request, progress);
        }
        let (geometry, _, build_s) = self.prepare(py, &request)?;
        let (camera, plan) = place::place(&request.spec, &geometry)?;
        let outputs = plan.outputs.clone();
        let run_effects = effects(&plan.explain());
        let textures = plan.texture_storage();
        let (threads, spp, height) = (request.threads, plan.spp, camera.height as usize);
        let job = {
            let geometry = geometry.clone();
            move |state: &Progress| {
                render::with_threads(threads, || render::render(&geometry, &camera, &plan, state))
            }
        };
        let (frame, stats) = run_polled(py, threads, height, progress.as_ref(), job)?;
        let run = Run {
            geometry: &geometry,
            build_s,
            effects: run_effects,
            threads,
            spp,
            bvh: &request.bvh,
            precision: "f32",
            textures,
        };
        frame_dict(py, frame, &outputs, &stats, &run)
    }
}

/// A job's result as its caller sees it: a panic caught in the job is an internal fault.
fn settle<T>(caught: std::thread::Result<Result<T>>) -> Result<T> {
    caught.unwrap_or_else(|_| {
        Err(Error::internal(
            "render",
            "stopped on an internal error (a panic); please report it",
        ))
    })
}

/// The fault of a job that ended without sending its result.
fn lost() -> Error {
    Error::internal("render", "the render thread stopped unexpectedly")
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
    job: impl FnOnce(&Progress) -> Result<T> + Send + 'static,
) -> PyResult<T> {
    let state = Arc::new(Progress::default());
    let (tx, rx) = mpsc::channel();
    // A Receiver is not Sync; the Mutex lets `detach` borrow it (only this thread locks it).
    let rx = Mutex::new(rx);
    let recv = |timeout: Option<Duration>| {
        let rx = rx.lock().unwrap_or_else(PoisonError::into_inner);
        match timeout {
            Some(t) => rx.recv_timeout(t),
            None => rx.recv().map_err(|_| mpsc::RecvTimeoutError::Disconnected),
        }
    };
    {
        let state = state.clone();
        render::spawn_on_threads(threads, move || {
            // A panic must not unwind out of a pool worker (rayon would abort the process).
            let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(&state)));
            let _ = tx.send(settle(caught));
        });
    }
    let result = loop {
        match py.detach(|| recv(Some(Duration::from_millis(50)))) {
            Ok(r) => break r,
            Err(mpsc::RecvTimeoutError::Disconnected) => break Err(lost()),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_in_a_job_or_a_lost_job_is_an_internal_fault() {
        let caught = std::panic::catch_unwind(|| -> Result<()> { panic!("boom") });
        let e = settle(caught).unwrap_err();
        assert!(matches!(e, Error::Internal { .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "render: stopped on an internal error (a panic); please report it"
        );
        assert_eq!(settle(Ok(Ok(3))).unwrap(), 3);
        assert!(matches!(
            settle::<()>(Ok(Err(Error::Cancelled))),
            Err(Error::Cancelled)
        ));
        let e = lost();
        assert!(matches!(e, Error::Internal { .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "render: the render thread stopped unexpectedly"
        );
    }
}
