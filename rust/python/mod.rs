//! All PyO3: the `phongtrace._core` module. The bindings convert and call one core function;
//! they hold no rendering logic.
//!
//! - `convert.rs`: the package's objects (camera, lights, materials, render arguments) read as
//!   typed values and turned into the core's world-space descriptions (`scene/place.rs`);
//! - `error.rs`: the one mapping of `crate::error::Error` to Python exceptions;
//! - `scene.rs`: `Scene` (instances, the geometry built on demand, the render call, shared by
//!   any number of Python threads);
//! - `mesh.rs`: `Mesh` and `load_obj`;
//! - `frame.rs`: a finished render as NumPy arrays and its stats;
//! - `texture.rs`: `Image` (texels and their mip pyramid) and `Texture` (an image and its lookup).
//!
//! The GIL is released for OBJ loading, BVH builds and renders; output buffers are handed to
//! NumPy without copying them.

mod convert;
mod error;
mod frame;
mod mesh;
mod scene;
mod texture;

use glam::Vec3A;
use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::error::Error;
use crate::scene::material;
use crate::scene::place::{CameraSpec, MaterialSpec};

pub(crate) use mesh::PyMesh;
pub(crate) use scene::PyScene;
pub(crate) use texture::{PyImage, PyTexture};

/// Evaluates the BRDF for rows of directions: `(N, 3)` arrays in, `(N, 3)` RGB out.
#[pyfunction]
fn brdf<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = convert::material)] material: convert::MaterialArg,
    w_in: PyReadonlyArray2<'py, f64>,
    w_out: PyReadonlyArray2<'py, f64>,
    normal: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = MaterialSpec::try_from(material)?.material()?;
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

/// A camera's frame as the core computes it: its intrinsics `(fx, fy, cx, cy)` (`None` when
/// orthographic) and its axes `(right, down, forward)` in world space, OpenCV's convention.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn camera_frame(camera: convert::CameraArg) -> PyResult<(Option<[f64; 4]>, [[f64; 3]; 3])> {
    let spec = CameraSpec::try_from(camera)?;
    let axes = spec.axes()?.map(|a| a.to_array());
    Ok((spec.intrinsics()?, axes))
}

/// `(H, W, C)` float32 linear values as 8-bit codes through a table over their float bits
/// (`render::film::codes_by_table`): `first` code and `step` pattern per bucket of `2^shift`
/// patterns, as `phongtrace.viewer.image` builds them. The GIL is released meanwhile.
#[pyfunction]
fn codes_by_table<'py>(
    py: Python<'py>,
    linear: PyReadonlyArray3<'py, f32>,
    first: PyReadonlyArray1<'py, u8>,
    step: PyReadonlyArray1<'py, u32>,
    shift: u32,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let (first, step) = (first.as_slice()?, step.as_slice()?);
    if shift > 31 || first.len() != step.len() || first.len() <= (0x3f80_0000u32 >> shift) as usize
    {
        return Err(Error::value(
            "first",
            format!(
                "the table must have one entry per bucket up to 1.0's, got {} and {} for shift {shift}",
                first.len(),
                step.len()
            ),
        )
        .into());
    }
    let view = linear.as_array();
    let shape = view.dim();
    let values: std::borrow::Cow<[f32]> = match view.as_slice() {
        Some(s) => s.into(),
        None => view.iter().copied().collect::<Vec<_>>().into(),
    };
    let mut out = vec![0u8; values.len()];
    py.detach(|| {
        crate::render::film::codes_by_table(&values, (first, step, shift), &mut out);
    });
    let array = Array3::from_shape_vec(shape, out)
        .map_err(|e| Error::internal("codes_by_table", e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// The native core of phongtrace.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMesh>()?;
    m.add_class::<PyScene>()?;
    m.add_class::<PyImage>()?;
    m.add_class::<PyTexture>()?;
    m.add_function(wrap_pyfunction!(mesh::load_obj, m)?)?;
    m.add_function(wrap_pyfunction!(brdf, m)?)?;
    m.add_function(wrap_pyfunction!(camera_frame, m)?)?;
    m.add_function(wrap_pyfunction!(codes_by_table, m)?)?;
    m.add("MAX_SPP", crate::render::plan::MAX_SPP)?;
    m.add("OUTPUTS", crate::render::plan::Outputs::NAMES.to_vec())?;
    m.add("MAX_DEPTH", crate::render::plan::MAX_DEPTH)?;
    Ok(())
}
