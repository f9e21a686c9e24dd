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
use crate::scene::obj::TextureMap;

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
    /// `(N, 2)` texture coordinates, when every vertex of the object has one.
    uvs: Option<Bound<'py, PyArray2<f32>>>,
    /// `(N, 3)` linear RGB vertex colours (decoded from the file's sRGB).
    colors: Option<Bound<'py, PyArray2<f32>>>,
    /// The object's MTL material, if it has one (values clamped into range).
    material: Option<MaterialArg>,
    /// That material's name in its MTL file.
    material_name: Option<String>,
    /// The material's texture maps, one per slot that has one.
    maps: Vec<LoadedMap>,
}

/// One texture map of a loaded material, as a dict of these names.
#[derive(IntoPyObject)]
pub(crate) struct LoadedMap {
    /// The material field it replaces: emissive, ambient, diffuse, specular or shininess.
    slot: &'static str,
    /// The image file, resolved relative to the MTL file (it may be missing).
    path: PathBuf,
    /// The MTL constant it multiplies (RGB; the same value thrice for shininess).
    scale: (f32, f32, f32),
    uv_scale: (f32, f32),
    uv_offset: (f32, f32),
    /// "repeat", or "clamp" for `-clamp on`.
    wrap: &'static str,
}

impl From<(&'static str, &TextureMap)> for LoadedMap {
    fn from((slot, m): (&'static str, &TextureMap)) -> Self {
        LoadedMap {
            slot,
            path: m.path.clone(),
            scale: m.scale.into(),
            uv_scale: m.uv_scale.into(),
            uv_offset: m.uv_offset.into(),
            wrap: if m.clamp { "clamp" } else { "repeat" },
        }
    }
}

/// `(rows, columns)` values as an array (a length mismatch is a bug of this crate).
fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    columns: usize,
    values: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let a = Array2::from_shape_vec((rows, columns), values)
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
        let uvs = m
            .mesh
            .uvs
            .as_ref()
            .map(|uv| array(py, nv, 2, uv.iter().flat_map(|t| t.to_array()).collect()))
            .transpose()?;
        out.push(LoadedObject {
            vertices: array(py, nv, 3, flat(&m.mesh.positions))?,
            faces: array(py, m.mesh.faces.len(), 3, faces)?,
            normals: m
                .mesh
                .normals
                .as_deref()
                .map(|n| array(py, nv, 3, flat(n)))
                .transpose()?,
            uvs,
            colors: m
                .mesh
                .colors
                .as_deref()
                .map(|c| array(py, nv, 3, flat(c)))
                .transpose()?,
            material: m.material.as_ref().map(MaterialArg::from),
            material_name: m.material_name,
            maps: m.maps.slots().map(LoadedMap::from).collect(),
            name: m.name,
        });
    }
    Ok((out, loaded.warnings))
}
