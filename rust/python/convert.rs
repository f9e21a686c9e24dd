//! Python values in, core descriptions out: typed `FromPyObject` views of the package's objects.
//!
//! The package hands over its own objects, already validated: a `phongtrace.Camera`, lights and
//! `phongtrace.Material`s are read by attribute (each light class names its kind in the class
//! attribute `_kind`), a render's other arguments come as one dict with a key each. A value of
//! the wrong Python type, or an object without the attributes read, raises TypeError here,
//! naming the field; names of kinds, samplers, presets and layouts become core enums or raise
//! ValueError; the core then checks the values again (`scene/place.rs`).

use pyo3::exceptions::{PyAttributeError, PyKeyError, PyTypeError};
use pyo3::prelude::*;

use crate::accel::bvh::BuildQuality;
use crate::error::{Error, Result};
use crate::python::texture::PyTexture;
use crate::render::plan::{Options, Outputs, Spectral};
use crate::render::sample::Sampler;
use crate::scene::camera::{Orientation, Projection};
use std::sync::Arc;

use glam::Vec3A;

use crate::scene::material::{DiffuseModel, Maps, Material, SpecularModel};
use crate::scene::place::{CameraSpec, LightKind, LightSpec, MaterialSpec, RenderSpec};
use crate::scene::texture::Texture;

type Rgb = [f64; 3];
/// A spectral table as Python passes it: pairs, light colours, emissive colours, bases, flat.
type SpectralArg = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

/// A `phongtrace.Texture`, read through its native handle (`_native`, a `_core.Texture`).
pub(crate) struct TextureArg(Texture);

impl<'py> FromPyObject<'_, 'py> for TextureArg {
    type Error = PyErr;

    fn extract(ob: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let native = ob.getattr("_native")?;
        let t = native.cast::<PyTexture>()?;
        Ok(TextureArg(t.get().inner.clone()))
    }
}

impl<'py> IntoPyObject<'py> for TextureArg {
    type Target = PyTexture;
    type Output = Bound<'py, PyTexture>;
    type Error = PyErr;

    fn into_pyobject(self, py: Python<'py>) -> PyResult<Self::Output> {
        Bound::new(py, PyTexture { inner: self.0 })
    }
}

/// An RGB coefficient: a constant, or a texture in its place.
#[derive(FromPyObject, IntoPyObject)]
pub(crate) enum RgbArg {
    /// Texture.
    Texture(TextureArg),
    /// Constant.
    Value(Rgb),
}

/// The shininess: a constant, or a one-channel texture in its place.
#[derive(FromPyObject, IntoPyObject)]
pub(crate) enum ScalarArg {
    /// Texture.
    Texture(TextureArg),
    /// Constant.
    Value(f64),
}

impl RgbArg {
    /// The constant (a texture's `scale` in its place) and the texture.
    fn split(self) -> (Rgb, Option<Texture>) {
        match self {
            RgbArg::Value(v) => (v, None),
            RgbArg::Texture(TextureArg(t)) => (t.scale, Some(t)),
        }
    }
}

/// A `phongtrace.Camera` (or `OrthographicCamera`), read from its attributes: `_orientation`
/// is `("look_at", target + up)` or `("axes", right + down + forward)`, `_projection` is
/// `("fov", [fov])`, `("intrinsics", [fx, fy, cx, cy])` or `("orthographic", [view_height])`.
#[derive(FromPyObject)]
pub(crate) struct CameraArg {
    eye: Rgb,
    #[pyo3(attribute("_orientation"))]
    orientation: (String, Vec<f64>),
    #[pyo3(attribute("_projection"))]
    projection: (String, Vec<f64>),
    width: u32,
    height: u32,
}

/// A phongtrace light, read from its attributes: `_kind` (`"ambient"`, `"directional"`,
/// `"point"` or `"spot"`) and those of the kind; a kind's class lacks the others.
#[derive(FromPyObject)]
pub(crate) struct LightArg {
    #[pyo3(attribute("_kind"))]
    kind: String,
    intensity: Rgb,
    #[pyo3(default)]
    position: Option<Rgb>,
    #[pyo3(default)]
    direction: Option<Rgb>,
    #[pyo3(default)]
    attenuation: Option<Rgb>,
    #[pyo3(default)]
    cutoff: Option<f64>,
    #[pyo3(default)]
    exponent: Option<f64>,
    #[pyo3(default)]
    cast_shadows: bool,
}

/// A `phongtrace.Material`, read from its attributes; written back (`load_obj`) as a dict of
/// the same names, `Material(**d)`.
#[derive(FromPyObject, IntoPyObject)]
pub(crate) struct MaterialArg {
    emissive: RgbArg,
    ambient: RgbArg,
    diffuse: RgbArg,
    specular: RgbArg,
    shininess: ScalarArg,
    specular_model: String,
    reflectivity: Rgb,
    #[pyo3(default)]
    diffuse_model: Option<String>,
    #[pyo3(default)]
    roughness: Option<f64>,
    #[pyo3(default)]
    sigma: Option<f64>,
    #[pyo3(default)]
    b: Option<f64>,
    #[pyo3(default)]
    y: Option<f64>,
    #[pyo3(default)]
    alpha: Option<f64>,
    #[pyo3(default)]
    beta: Option<f64>,
}

/// A render's arguments, as the dict `phongtrace.render` validated and built (one key each).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct RenderArgs {
    camera: CameraArg,
    lights: Vec<LightArg>,
    materials: Vec<MaterialArg>,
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
    light_cutoff: f64,
    /// A spectral render's colours: the pairs `(M, L, 6)`, the lights' colours `(L, 3)`, the
    /// materials' emissive colours `(M, 3)` and the Smits bases under each light `(L, 7, 3)`,
    /// flattened (`None`: RGB).
    #[pyo3(default)]
    spectral: Option<SpectralArg>,
}

/// A render request in core terms.
pub(crate) struct Request {
    /// The world-space description.
    pub spec: RenderSpec,
    /// The BVH preset.
    pub quality: BuildQuality,
    /// Its name, for the stats.
    pub bvh: String,
    /// Worker threads (0 = one per core).
    pub threads: usize,
    /// `precision="f64"`: the reference path.
    pub f64: bool,
}

impl TryFrom<CameraArg> for CameraSpec {
    type Error = Error;

    fn try_from(c: CameraArg) -> Result<Self> {
        let bad = |what: &str, got: &(String, Vec<f64>)| {
            Error::value("camera", format!("has an unknown {what} {got:?}"))
        };
        let v3 = |v: &[f64]| [v[0], v[1], v[2]];
        let orientation = match (c.orientation.0.as_str(), c.orientation.1.as_slice()) {
            ("look_at", v) if v.len() == 6 => Orientation::LookAt {
                target: v3(v),
                up: v3(&v[3..]),
            },
            ("axes", v) if v.len() == 9 => Orientation::Axes {
                right: v3(v),
                down: v3(&v[3..]),
                forward: v3(&v[6..]),
            },
            _ => return Err(bad("orientation", &c.orientation)),
        };
        let projection = match (c.projection.0.as_str(), c.projection.1.as_slice()) {
            ("fov", &[fov]) => Projection::Fov(fov),
            ("intrinsics", &[fx, fy, cx, cy]) => Projection::Intrinsics { fx, fy, cx, cy },
            ("orthographic", &[view_height]) => Projection::Orthographic { view_height },
            _ => return Err(bad("projection", &c.projection)),
        };
        Ok(CameraSpec {
            eye: c.eye,
            orientation,
            projection,
            width: c.width,
            height: c.height,
        })
    }
}

/// `value`, which a light of `kind` must have.
fn need<T>(kind: &str, name: &str, value: Option<T>) -> Result<T> {
    value.ok_or_else(|| Error::value("light", format!("a {kind} light needs a {name}")))
}

impl TryFrom<LightArg> for LightSpec {
    type Error = Error;

    fn try_from(l: LightArg) -> Result<Self> {
        let k = l.kind.as_str();
        let kind = match k {
            "ambient" => LightKind::Ambient,
            "directional" => LightKind::Directional {
                direction: need(k, "direction", l.direction)?,
            },
            "point" => LightKind::Point {
                position: need(k, "position", l.position)?,
                attenuation: need(k, "attenuation", l.attenuation)?,
            },
            "spot" => LightKind::Spot {
                position: need(k, "position", l.position)?,
                direction: need(k, "direction", l.direction)?,
                attenuation: need(k, "attenuation", l.attenuation)?,
                cutoff_deg: need(k, "cutoff", l.cutoff)?,
                exponent: need(k, "exponent", l.exponent)?,
            },
            other => {
                return Err(Error::value(
                    "light",
                    format!("unknown kind {other:?}; expected ambient, directional, point or spot"),
                ))
            }
        };
        Ok(LightSpec {
            kind,
            intensity: l.intensity,
            cast_shadows: l.cast_shadows,
        })
    }
}

impl TryFrom<MaterialArg> for MaterialSpec {
    type Error = Error;

    fn try_from(m: MaterialArg) -> Result<Self> {
        let model = match m.specular_model.as_str() {
            "blinn" => SpecularModel::Blinn,
            "phong" => SpecularModel::Phong,
            "ggx" => SpecularModel::Ggx,
            other => {
                return Err(Error::value(
                    "specular_model",
                    format!("must be \"blinn\", \"phong\" or \"ggx\", got {other:?}"),
                ))
            }
        };
        let diffuse_model = match m.diffuse_model.as_deref().unwrap_or("lambert") {
            "lambert" => DiffuseModel::Lambert,
            "oren_nayar" => DiffuseModel::OrenNayar,
            "gooch" => DiffuseModel::Gooch,
            other => {
                return Err(Error::value(
                    "diffuse_model",
                    format!("must be \"lambert\", \"oren_nayar\" or \"gooch\", got {other:?}"),
                ))
            }
        };
        let defaults = MaterialSpec::default();
        let g = defaults.gooch;
        let (emissive, emissive_map) = m.emissive.split();
        let (ambient, ambient_map) = m.ambient.split();
        let (diffuse, diffuse_map) = m.diffuse.split();
        let (specular, specular_map) = m.specular.split();
        let (shininess, shininess_map) = match m.shininess {
            ScalarArg::Value(v) => (v, None),
            ScalarArg::Texture(TextureArg(t)) => {
                if t.image.channels() != 1 {
                    return Err(Error::value(
                        "shininess",
                        format!(
                            "takes a one-channel texture, got {} channels",
                            t.image.channels()
                        ),
                    ));
                }
                (t.scale[0], Some(t))
            }
        };
        Ok(MaterialSpec {
            emissive,
            ambient,
            diffuse,
            specular,
            shininess,
            model,
            reflectivity: m.reflectivity,
            diffuse_model,
            roughness: m.roughness.unwrap_or(defaults.roughness),
            sigma: m.sigma.unwrap_or(defaults.sigma),
            gooch: [
                m.b.unwrap_or(g[0]),
                m.y.unwrap_or(g[1]),
                m.alpha.unwrap_or(g[2]),
                m.beta.unwrap_or(g[3]),
            ],
            maps: Maps {
                emissive: emissive_map,
                ambient: ambient_map,
                diffuse: diffuse_map,
                specular: specular_map,
                shininess: shininess_map,
            },
        })
    }
}

impl From<&Material> for MaterialArg {
    fn from(m: &Material) -> Self {
        let s = MaterialSpec::from(m);
        let model = match s.model {
            SpecularModel::Blinn => "blinn",
            SpecularModel::Phong => "phong",
            SpecularModel::Ggx => "ggx",
        };
        let ggx = s.model == SpecularModel::Ggx;
        let (oren, gooch) = (
            s.diffuse_model == DiffuseModel::OrenNayar,
            s.diffuse_model == DiffuseModel::Gooch,
        );
        let diffuse_model = match s.diffuse_model {
            DiffuseModel::Lambert => "lambert",
            DiffuseModel::OrenNayar => "oren_nayar",
            DiffuseModel::Gooch => "gooch",
        };
        let tone = |i: usize| gooch.then_some(s.gooch[i]);
        MaterialArg {
            emissive: RgbArg::Value(s.emissive),
            ambient: RgbArg::Value(s.ambient),
            diffuse: RgbArg::Value(s.diffuse),
            specular: RgbArg::Value(s.specular),
            shininess: ScalarArg::Value(s.shininess),
            specular_model: model.to_string(),
            reflectivity: s.reflectivity,
            diffuse_model: Some(diffuse_model.to_string()),
            roughness: ggx.then_some(s.roughness),
            sigma: oren.then_some(s.sigma),
            b: tone(0),
            y: tone(1),
            alpha: tone(2),
            beta: tone(3),
        }
    }
}

/// The spectral table of `materials` rows from its flattened pairs and colours.
fn spectral(
    pairs: &[f32],
    colors: &[f32],
    emissive: &[f32],
    bases: &[f32],
    materials: usize,
) -> Result<Arc<Spectral>> {
    let lights = colors.len() / 3;
    if colors.len() % 3 != 0
        || pairs.len() != materials * lights * 6
        || emissive.len() != materials * 3
        || bases.len() != lights * 21
    {
        return Err(Error::value(
            "spectral",
            format!(
                "needs {materials} x {lights} x 6 pair values, {lights} x 3 light colours, {materials} x 3 emissive colours and {lights} x 7 x 3 basis colours, got {}, {}, {} and {}",
                pairs.len(),
                colors.len(),
                emissive.len(),
                bases.len()
            ),
        ));
    }
    let v = |c: &[f32]| Vec3A::new(c[0], c[1], c[2]);
    Ok(Arc::new(Spectral {
        lights,
        pairs: pairs.chunks_exact(6).map(|p| [v(p), v(&p[3..])]).collect(),
        colors: colors.chunks_exact(3).map(v).collect(),
        emissive: emissive.chunks_exact(3).map(v).collect(),
        bases: bases
            .chunks_exact(21)
            .map(|b| std::array::from_fn(|i| v(&b[3 * i..])))
            .collect(),
        ..Spectral::default()
    }))
}

/// `e` of reading an object the package passes: an attribute or key the object lacks means it
/// is of another type, so TypeError (with the same message).
fn wrong_type(py: Python<'_>, e: PyErr) -> PyErr {
    if e.is_instance_of::<PyAttributeError>(py) || e.is_instance_of::<PyKeyError>(py) {
        let error = PyTypeError::new_err(e.value(py).to_string());
        error.set_cause(py, Some(e));
        error
    } else {
        e
    }
}

/// A `phongtrace.Material` argument (`from_py_with`).
pub(crate) fn material(ob: &Bound<'_, PyAny>) -> PyResult<MaterialArg> {
    ob.extract().map_err(|e| wrong_type(ob.py(), e))
}

/// `Scene.render`'s and `Scene.explain`'s argument dict (`from_py_with`).
pub(crate) fn render_args(ob: &Bound<'_, PyAny>) -> PyResult<RenderArgs> {
    ob.extract().map_err(|e| wrong_type(ob.py(), e))
}

/// The BVH preset named `name`.
pub(crate) fn quality(name: &str) -> Result<BuildQuality> {
    BuildQuality::parse(name).ok_or_else(|| {
        Error::value(
            "bvh",
            format!(
                "unknown preset {name:?}; expected fastest, very_fast, fast, medium, slow or very_slow"
            ),
        )
    })
}

impl TryFrom<RenderArgs> for Request {
    type Error = Error;

    fn try_from(a: RenderArgs) -> Result<Self> {
        let packets = match a.layout.as_str() {
            "bvh2" => true,
            "cwbvh" => false,
            other => {
                return Err(Error::value(
                    "layout",
                    format!("must be \"bvh2\" or \"cwbvh\", got {other:?}"),
                ))
            }
        };
        let f64 = match a.precision.as_str() {
            "f32" => false,
            "f64" => true,
            other => {
                return Err(Error::value(
                    "precision",
                    format!("must be \"f32\" or \"f64\", got {other:?}"),
                ))
            }
        };
        let lights = a
            .lights
            .into_iter()
            .map(LightSpec::try_from)
            .collect::<Result<Vec<_>>>()?;
        let materials = a
            .materials
            .into_iter()
            .map(MaterialSpec::try_from)
            .collect::<Result<Vec<_>>>()?;
        let outputs = Outputs::parse(&a.outputs, lights.len())?;
        let sampler = Sampler::parse(&a.sampler).ok_or_else(|| {
            Error::value(
                "sampler",
                format!("must be \"stratified\" or \"random\", got {:?}", a.sampler),
            )
        })?;
        let options = Options {
            outputs,
            spp: a.spp,
            seed: a.seed,
            sampler,
            tolerance: a.tolerance,
            max_depth: a.max_depth,
            background: a.background,
            packets,
            light_cutoff: a.light_cutoff,
            spectral: a
                .spectral
                .map(|(pairs, colors, emissive, bases)| {
                    spectral(&pairs, &colors, &emissive, &bases, materials.len())
                })
                .transpose()?,
        };
        Ok(Request {
            spec: RenderSpec {
                camera: a.camera.try_into()?,
                lights,
                materials,
                options,
            },
            quality: quality(&a.bvh)?,
            bvh: a.bvh,
            threads: a.threads,
            f64,
        })
    }
}
