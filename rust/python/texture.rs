//! `Image` (linear texels and their mip pyramid, built with the GIL released) and `Texture` (an
//! image with its wrap mode, filter, colour factor and uv transform), NumPy in and out.
//!
//! `phongtrace.Texture` decodes files and sRGB codes and checks the user's values first; these
//! classes check again and hold the core's `Image` and `Texture`.

use std::sync::Arc;

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use crate::error::Error;
use crate::scene::texture::{Filter, Image, Texture, Wrap};

/// Linear float32 texels with their mip pyramid, shared by every texture that uses them.
#[pyclass(name = "Image", module = "phongtrace._core", frozen)]
pub(crate) struct PyImage {
    pub(crate) inner: Arc<Image>,
}

/// An image with how it is looked up.
#[pyclass(name = "Texture", module = "phongtrace._core", frozen)]
pub(crate) struct PyTexture {
    pub(crate) inner: Texture,
}

/// `(height, width, channels)` and the values of a float32 array of shape (H, W, C) or (H, W),
/// copied once (borrowed rows when C-contiguous).
fn texels(data: &Bound<'_, PyAny>) -> PyResult<(usize, usize, usize, Vec<f32>)> {
    let flat = |slice: Result<&[f32], _>, iter: &mut dyn Iterator<Item = f32>| match slice {
        Ok(s) => s.to_vec(),
        Err(_) => iter.collect(),
    };
    if let Ok(a) = data.extract::<PyReadonlyArray3<'_, f32>>() {
        let view = a.as_array();
        let (h, w, c) = view.dim();
        return Ok((h, w, c, flat(a.as_slice(), &mut view.iter().copied())));
    }
    if let Ok(a) = data.extract::<PyReadonlyArray2<'_, f32>>() {
        let view = a.as_array();
        let (h, w) = view.dim();
        return Ok((h, w, 1, flat(a.as_slice(), &mut view.iter().copied())));
    }
    Err(PyTypeError::new_err(format!(
        "data must be a float32 array of shape (H, W, C) or (H, W), got {}",
        describe(data)
    )))
}

/// A value's type, and its dtype and shape when it is an array.
fn describe(value: &Bound<'_, PyAny>) -> String {
    let kind = value
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    match (value.getattr("dtype"), value.getattr("shape")) {
        (Ok(dtype), Ok(shape)) => format!("{kind} of dtype {dtype} and shape {shape}"),
        _ => kind,
    }
}

/// Finite numbers for `name` (uv_scale, uv_offset, scale).
fn finite<const N: usize>(name: &str, values: [f64; N]) -> Result<[f64; N], Error> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(Error::value(
            name,
            format!("must be finite, got {values:?}"),
        ))
    }
}

#[pymethods]
impl PyImage {
    #[new]
    fn new(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (h, w, c, values) = texels(data)?;
        let image = py.detach(|| Image::new(w, h, c, values))?;
        Ok(PyImage {
            inner: Arc::new(image),
        })
    }

    /// Width in texels.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }

    /// Height in texels.
    #[getter]
    fn height(&self) -> usize {
        self.inner.height()
    }

    /// Values per texel: 1 or 3.
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels()
    }

    /// Number of mip levels, the image included.
    #[getter]
    fn levels(&self) -> usize {
        self.inner.levels()
    }

    /// Bytes held by all levels.
    #[getter]
    fn nbytes(&self) -> usize {
        self.inner.bytes()
    }

    /// Mip level `index` (0 = the image) as a new (H, W, C) float32 array.
    fn level<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let levels = self.inner.levels();
        let (w, h, data) = self.inner.level(index).ok_or_else(|| {
            Error::value(
                "index",
                format!("must be below {levels} (the number of levels), got {index}"),
            )
        })?;
        let shape = (h, w, self.inner.channels());
        let a = Array3::from_shape_vec(shape, data.to_vec())
            .map_err(|e| Error::internal("Image.level", e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

#[pymethods]
impl PyTexture {
    #[new]
    fn new(
        image: &PyImage,
        wrap: &str,
        filter: &str,
        scale: [f64; 3],
        uv_scale: [f64; 2],
        uv_offset: [f64; 2],
    ) -> PyResult<Self> {
        let wrap = Wrap::parse(wrap).ok_or_else(|| {
            Error::value(
                "wrap",
                format!("must be one of {}, got {wrap:?}", one_of(&Wrap::NAMES)),
            )
        })?;
        let filter = Filter::parse(filter).ok_or_else(|| {
            Error::value(
                "filter",
                format!("must be one of {}, got {filter:?}", one_of(&Filter::NAMES)),
            )
        })?;
        let scale = finite("scale", scale)?;
        if scale.iter().any(|&s| s < 0.0) {
            return Err(Error::value("scale", format!("must be >= 0, got {scale:?}")).into());
        }
        Ok(PyTexture {
            inner: Texture {
                image: image.inner.clone(),
                wrap,
                filter,
                scale,
                uv_scale: finite("uv_scale", uv_scale)?,
                uv_offset: finite("uv_offset", uv_offset)?,
            },
        })
    }

    /// Values per texel of the image: 1 or 3.
    #[getter]
    fn channels(&self) -> usize {
        self.inner.image.channels()
    }

    /// The filtered values at rows of uv, `(N, 2)`, with footprints `(N,)` (log2 of the pixel's
    /// footprint width in uv units; -inf = level 0): `(N, 3)` RGB.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        uv: PyReadonlyArray2<'py, f64>,
        footprint: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (uv, footprint) = (uv.as_array(), footprint.as_array());
        let rows = uv.nrows();
        if uv.ncols() != 2 {
            let shape = uv.shape();
            return Err(Error::value(
                "uv",
                format!("must have shape (N, 2), got ({}, {})", shape[0], shape[1]),
            )
            .into());
        }
        if footprint.len() != rows {
            return Err(Error::value(
                "footprint",
                format!("must have shape ({rows},), got ({},)", footprint.len()),
            )
            .into());
        }
        let mut out = Array2::<f64>::zeros((rows, 3));
        for (i, mut row) in out.rows_mut().into_iter().enumerate() {
            let value = self.inner.sample([uv[[i, 0]], uv[[i, 1]]], footprint[i]);
            for (o, v) in row.iter_mut().zip(value) {
                *o = v;
            }
        }
        Ok(out.into_pyarray(py))
    }
}

/// `'a', 'b' or 'c'`, for messages listing the valid names.
fn one_of(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    match quoted.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => quoted.concat(),
    }
}
