//! `Mesh` (a validated mesh shared by its instances) and `load_obj`, NumPy in and out.

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::error::Error;
use crate::python::convert::MaterialArg;
use crate::scene::mesh::Mesh;

/// A validated mesh in object space, shared by every instance of it.
#[pyclass(name = "Mesh", module = "phongtrace._core", frozen)]
pub(crate) struct PyMesh {
    pub(crate) inner: Arc<Mesh>,
}

/// The rows of an `(N, columns)` array as one flat slice: borrowed when the array is
/// C-contiguous (what the Python side passes), copied otherwise, so a mesh is copied once,
/// into `Mesh`.
fn rows<'a, T: numpy::Element + Copy>(
    name: &str,
    a: &'a PyReadonlyArray2<T>,
    columns: usize,
) -> PyResult<Cow<'a, [T]>> {
    let shape = a.as_array().shape().to_vec();
    if shape[1] != columns {
        return Err(Error::value(
            name,
            format!(
                "must have shape (N, {columns}), got ({}, {})",
                shape[0], shape[1]
            ),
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
    #[pyo3(signature = (vertices, faces, normals=None, uvs=None, colors=None))]
    fn new(
        vertices: PyReadonlyArray2<f32>,
        faces: PyReadonlyArray2<i64>,
        normals: Option<PyReadonlyArray2<f32>>,
        uvs: Option<PyReadonlyArray2<f32>>,
        colors: Option<PyReadonlyArray2<f32>>,
    ) -> PyResult<Self> {
        let v = rows("vertices", &vertices, 3)?;
        let f = rows("faces", &faces, 3)?;
        let n = normals
            .as_ref()
            .map(|n| rows("normals", n, 3))
            .transpose()?;
        let uv = uvs.as_ref().map(|a| rows("uvs", a, 2)).transpose()?;
        let c = colors.as_ref().map(|a| rows("colors", a, 3)).transpose()?;
        let mesh = Mesh::new(&v, &f, n.as_deref())?.with_attributes(uv.as_deref(), c.as_deref())?;
        Ok(PyMesh {
            inner: Arc::new(mesh),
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

/// One OBJ object, as a dict of these names.
#[derive(IntoPyObject)]
pub(crate) struct LoadedObject<'py> {
    name: String,
    vertices: Bound<'py, PyArray2<f32>>,
    faces: Bound<'py, PyArray2<i64>>,
    normals: Option<Bound<'py, PyArray2<f32>>>,
    /// The object's MTL material, if it has one.
    material: Option<MaterialArg>,
}

/// `(rows, 3)` values as an array (a length mismatch is a bug of this crate).
fn array3<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    values: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let a = Array2::from_shape_vec((rows, 3), values)
        .map_err(|e| Error::internal("load_obj", e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Loads an OBJ file (and its MTL); returns the objects and a list of warnings.
#[pyfunction]
pub(crate) fn load_obj(
    py: Python<'_>,
    path: PathBuf,
) -> PyResult<(Vec<LoadedObject<'_>>, Vec<String>)> {
    let loaded = py.detach(|| crate::scene::obj::load(&path))?;
    let flat = |v: &[glam::Vec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
    let mut out = Vec::with_capacity(loaded.meshes.len());
    for m in loaded.meshes {
        let nv = m.mesh.positions.len();
        let faces: Vec<i64> = m.mesh.faces.iter().flat_map(|f| f.map(i64::from)).collect();
        out.push(LoadedObject {
            vertices: array3(py, nv, flat(&m.mesh.positions))?,
            faces: array3(py, m.mesh.faces.len(), faces)?,
            normals: match &m.mesh.normals {
                Some(n) => Some(array3(py, nv, flat(n))?),
                None => None,
            },
            material: m.material.as_ref().map(MaterialArg::from),
            name: m.name,
        });
    }
    Ok((out, loaded.warnings))
}
