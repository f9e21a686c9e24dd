//! What a render calls for, decided once before the loop: outputs, lights, samples, effects.
//!
//! `Plan::new` validates the render options against the scene, sums the ambient lights into
//! `Ia`, splits the other lights by type (so a scene without spot lights never runs a cone test
//! and one with only directional lights never computes an attenuation) and derives `Effects`:
//! which optional terms any part of the scene needs. `render.rs` picks a kernel compiled for
//! exactly those effects; nothing here is re-derived per pixel.

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::render::sample::Sampler;
use crate::scene::light::Light;
pub use crate::scene::light::SceneLight;
use crate::scene::material::{Material, VARIED_KD, VARIED_KS};
use crate::shade::varying::Varying;

/// The largest accepted samples per pixel.
pub const MAX_SPP: u32 = 1 << 16;
/// The largest accepted reflection depth.
pub const MAX_DEPTH: u32 = 16;

/// Slots of the per-term accumulators: the fixed terms, then one per light.
pub const TERM_EMISSIVE: usize = 0;
/// Slot of the ambient term `ka Ia`.
pub const TERM_AMBIENT: usize = 1;
/// Slot of the summed diffuse terms.
pub const TERM_DIFFUSE: usize = 2;
/// Slot of the summed specular terms.
pub const TERM_SPECULAR: usize = 3;
/// Slot of the mirror-reflected term `kr * reflected`.
pub const TERM_REFLECTED: usize = 4;
/// First per-light slot; light `i` of the scene uses `TERM_LIGHT0 + i`.
pub const TERM_LIGHT0: usize = 5;

/// Which per-pixel arrays a render fills.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Outputs {
    /// Linear RGB, `(H, W, 3)` f32.
    pub color: bool,
    /// Distance along the unit camera ray, `(H, W)` f32.
    pub depth: bool,
    /// World-space shading normal facing the viewer, `(H, W, 3)` f32.
    pub normal: bool,
    /// Instance id, `(H, W)` i32.
    pub instance_id: bool,
    /// Face index within its mesh, `(H, W)` i32.
    pub primitive_id: bool,
    /// Texture coordinates at the hit, `(H, W, 2)` f32 (NaN on a miss or a mesh without them).
    pub uv: bool,
    /// `kd` at the hit after textures and vertex colours, `(H, W, 3)` f32 (background on a miss).
    pub albedo: bool,
    /// Distance along the camera's viewing axis (planar depth), `(H, W)` f32 (inf on a miss).
    pub depth_z: bool,
    /// World point of the hit, `(H, W, 3)` f32 (NaN on a miss).
    pub position: bool,
    /// Fraction of the colour samples that hit geometry, `(H, W)` f32.
    pub alpha: bool,
    /// Colour samples taken at each pixel, `(H, W)` i32 (varies under adaptive sampling).
    pub sample_count: bool,
    /// Per-term RGB outputs, as `(name, accumulator slot)`, in the order requested.
    pub terms: Vec<(String, usize)>,
}

impl Outputs {
    /// The fixed output names users may request (plus `light:<index>`).
    pub const NAMES: [&'static str; 16] = [
        "color",
        "depth",
        "depth_z",
        "position",
        "alpha",
        "normal",
        "instance_id",
        "primitive_id",
        "uv",
        "albedo",
        "sample_count",
        "emissive",
        "ambient",
        "diffuse",
        "specular",
        "reflected",
    ];

    /// Parses output names; `lights` is the number of lights in the scene (for `light:<i>`).
    pub fn parse<S: AsRef<str>>(names: &[S], lights: usize) -> Result<Self> {
        let mut o = Outputs::default();
        for name in names {
            let name = name.as_ref();
            let term = match name {
                "color" => {
                    o.color = true;
                    None
                }
                "depth" => {
                    o.depth = true;
                    None
                }
                "normal" => {
                    o.normal = true;
                    None
                }
                "instance_id" => {
                    o.instance_id = true;
                    None
                }
                "primitive_id" => {
                    o.primitive_id = true;
                    None
                }
                "uv" => {
                    o.uv = true;
                    None
                }
                "depth_z" => {
                    o.depth_z = true;
                    None
                }
                "position" => {
                    o.position = true;
                    None
                }
                "alpha" => {
                    o.alpha = true;
                    None
                }
                "albedo" => {
                    o.albedo = true;
                    None
                }
                "sample_count" => {
                    o.sample_count = true;
                    None
                }
                "emissive" => Some(TERM_EMISSIVE),
                "ambient" => Some(TERM_AMBIENT),
                "diffuse" => Some(TERM_DIFFUSE),
                "specular" => Some(TERM_SPECULAR),
                "reflected" => Some(TERM_REFLECTED),
                other => match other.strip_prefix("light:").map(str::parse::<usize>) {
                    Some(Ok(i)) if i < lights => Some(TERM_LIGHT0 + i),
                    Some(_) => {
                        return Err(Error::value(
                            "outputs",
                            format!("{other:?} names no light; the scene has {lights} (light:0 .. light:{})", lights.max(1) - 1),
                        ))
                    }
                    None => {
                        return Err(Error::value(
                            "outputs",
                            format!("unknown output {other:?}; expected some of {:?} or \"light:<index>\"", Self::NAMES),
                        ))
                    }
                },
            };
            if let Some(slot) = term {
                if !o.terms.iter().any(|(_, s)| *s == slot) {
                    o.terms.push((name.to_string(), slot));
                }
            }
        }
        if !(o.color || o.any_auxiliary() || o.sample_count || o.alpha || !o.terms.is_empty()) {
            return Err(Error::value("outputs", "must name at least one output"));
        }
        Ok(o)
    }

    /// True when anything besides colour terms is requested (taken from the pixel-centre ray).
    pub fn any_auxiliary(&self) -> bool {
        self.depth
            || self.normal
            || self.instance_id
            || self.primitive_id
            || self.uv
            || self.albedo
            || self.depth_z
            || self.position
    }

    /// True when colour samples are taken (for the colour itself or what counts them).
    pub fn any_samples(&self) -> bool {
        self.color || self.sample_count || self.alpha || !self.terms.is_empty()
    }
}

/// Render options besides the scene and camera.
#[derive(Clone, Debug)]
pub struct Options {
    /// Requested outputs.
    pub outputs: Outputs,
    /// Samples per pixel (1 = the pixel centre only).
    pub spp: u32,
    /// Seed of the sample pattern.
    pub seed: u64,
    /// How samples are placed in a pixel.
    pub sampler: Sampler,
    /// Adaptive sampling: `spp` is a budget, spent beyond a first share only on pixels whose
    /// samples differ by more than this in some channel. `None`: every pixel gets `spp`.
    pub tolerance: Option<f64>,
    /// Mirror bounces followed from a camera ray (0 = none).
    pub max_depth: u32,
    /// Colour of rays that hit nothing.
    pub background: [f64; 3],
    /// Trace camera rays in packets over the binary tree (true) or one at a time over the
    /// CWBVH (false): the same hits, different time.
    pub packets: bool,
    /// Skip a light at a tile whose largest possible term there is below this (0: only the
    /// lights that cannot reach the tile are skipped, which changes nothing).
    pub light_cutoff: f64,
    /// A spectral render's colours (`None`: RGB).
    pub spectral: Option<std::sync::Arc<Spectral>>,
}

/// A spectral render's colours, integrated over its wavelengths beforehand (the model is linear
/// in every spectrum and its geometric factors do not depend on the wavelength, so each term is
/// a geometric weight times one linear-sRGB colour per material and light).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Spectral {
    /// Scene lights (the stride of `pairs`).
    pub lights: usize,
    /// Per material row and scene light, `row * lights + index`: the colours of `kd I` and
    /// `ks I` (ambient lights: `ka Ia` and 0).
    pub pairs: Vec<[Vec3A; 2]>,
    /// Per scene light, its own colour `I` (Fresnel's and Gooch's terms read it).
    pub colors: Vec<Vec3A>,
    /// Per material row, the colour of its `ke` (it may lie outside the sRGB gamut, so it is
    /// not a material's constant, which is `>= 0`).
    pub emissive: Vec<Vec3A>,
    /// Per scene light, the colour of each Smits basis (white, cyan, magenta, yellow, red,
    /// green, blue) under it: a colour known only per hit (a texel, a vertex colour) is its
    /// upsampling's weights times these (`upsampled`).
    pub bases: Vec<[Vec3A; 7]>,
    /// The sum of `bases` over the ambient lights (set by `Plan::new`).
    pub ambient_bases: [Vec3A; 7],
    /// Per scene light, its share of the ambient lights' luminance (set by `Plan::new`): how a
    /// per-hit `ka Ia` is split among the `light:<index>` outputs of several ambient lights.
    pub ambient_share: Vec<f32>,
}

/// The weights of Smits 1999's seven bases (white, cyan, magenta, yellow, red, green, blue) for
/// the colour `c`: white for the smallest channel, then the complement of the smallest primary
/// and the largest primary; linear within each channel ordering (`spectrum._smits_weights`).
pub fn smits_weights(c: Vec3A) -> [f32; 7] {
    const W: usize = 0;
    const C: usize = 1;
    const M: usize = 2;
    const Y: usize = 3;
    const R: usize = 4;
    const G: usize = 5;
    const B: usize = 6;
    let (r, g, b) = (c.x, c.y, c.z);
    let mut w = [0.0; 7];
    if r <= g && r <= b {
        w[W] = r;
        if g <= b {
            (w[C], w[B]) = (g - r, b - g);
        } else {
            (w[C], w[G]) = (b - r, g - b);
        }
    } else if g <= r && g <= b {
        w[W] = g;
        if r <= b {
            (w[M], w[B]) = (r - g, b - r);
        } else {
            (w[M], w[R]) = (b - g, r - b);
        }
    } else {
        w[W] = b;
        if r <= g {
            (w[Y], w[G]) = (r - b, g - r);
        } else {
            (w[Y], w[R]) = (g - b, r - g);
        }
    }
    w
}

impl Spectral {
    /// The colour under `bases` of the upsampled `rgb`: `sum_b w_b(rgb) bases[b]`.
    #[inline]
    pub fn upsampled(rgb: Vec3A, bases: &[Vec3A; 7]) -> Vec3A {
        let w = smits_weights(rgb);
        w.iter().zip(bases).map(|(w, b)| *b * *w).sum()
    }

    /// The pair of material `m` under scene light `light`: its row's, or, for a coefficient
    /// known only per hit (`Material::varied`), its upsampling under the light.
    #[inline]
    pub fn pair_of(&self, m: &Material, light: usize) -> [Vec3A; 2] {
        let [mut d, mut s] = self.pair(m.row, light);
        if m.varied & VARIED_KD != 0 {
            d = Self::upsampled(m.diffuse, &self.bases[light]);
        }
        if m.varied & VARIED_KS != 0 {
            s = Self::upsampled(m.specular, &self.bases[light]);
        }
        [d, s]
    }

    /// The table with the ambient lights' sums (`ambients`: their scene indices).
    fn with_ambients(mut self, ambients: &[usize]) -> Spectral {
        let luminance = |c: Vec3A| c.dot(Vec3A::new(0.2126, 0.7152, 0.0722)).max(0.0);
        let total: f32 = ambients.iter().map(|&a| luminance(self.colors[a])).sum();
        self.ambient_bases = [Vec3A::ZERO; 7];
        self.ambient_share = vec![0.0; self.lights];
        for &a in ambients {
            for b in 0..7 {
                self.ambient_bases[b] += self.bases[a][b];
            }
            self.ambient_share[a] = if total > 0.0 {
                luminance(self.colors[a]) / total
            } else {
                1.0 / ambients.len() as f32
            };
        }
        self
    }

    /// The pair of material `row` under scene light `light`.
    #[inline(always)]
    pub fn pair(&self, row: u32, light: usize) -> [Vec3A; 2] {
        self.pairs[row as usize * self.lights + light]
    }

    /// Checks the table's shape against `materials` rows and `lights`, and that it is finite.
    pub fn validate(&self, materials: usize, lights: usize) -> Result<()> {
        if self.lights != lights
            || self.pairs.len() != materials * lights
            || self.colors.len() != lights
            || self.emissive.len() != materials
            || self.bases.len() != lights
        {
            return Err(Error::value(
                "spectral",
                format!(
                    "needs pairs for {materials} materials x {lights} lights, {lights} light colours and {materials} emissive colours, got {} pairs over {} lights, {} and {}",
                    self.pairs.len(),
                    self.lights,
                    self.colors.len(),
                    self.emissive.len()
                ),
            ));
        }
        let finite = self
            .pairs
            .iter()
            .flatten()
            .chain(&self.colors)
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::value("spectral", "colours must be finite"));
        }
        Ok(())
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            outputs: Outputs {
                color: true,
                ..Outputs::default()
            },
            spp: 1,
            seed: 0,
            sampler: Sampler::Stratified,
            tolerance: None,
            max_depth: 1,
            background: [0.0; 3],
            packets: true,
            light_cutoff: 0.0,
            spectral: None,
        }
    }
}

/// The optional work a render does; each is off unless some part of the scene needs it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Effects {
    /// Some material has `ks > 0` and some light can light a surface: the lobe's `pow` runs.
    pub specular: bool,
    /// Some light casts shadows: occlusion rays are traced.
    pub shadows: bool,
    /// Some material has `kr > 0` and `max_depth > 0`: reflection rays are traced.
    pub reflections: bool,
    /// Per-term or per-light outputs were requested.
    pub terms: bool,
    /// Some instance has vertex normals: they are interpolated.
    pub smooth: bool,
    /// Some instance has textures or vertex colours: coefficients are resolved per hit.
    pub varying: bool,
}

/// Everything the per-pixel loop needs to know, fixed for one render.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Requested outputs.
    pub outputs: Outputs,
    /// Samples per pixel (1 = the pixel centre only).
    pub spp: u32,
    /// Seed of the sample pattern.
    pub seed: u64,
    /// How samples are placed in a pixel.
    pub sampler: Sampler,
    /// Adaptive sampling's threshold on the spread of a pixel's first samples (see `Options`).
    pub tolerance: Option<f32>,
    /// The order of each pixel's samples (indices into its `spp`-sample pattern).
    pub order: Vec<u32>,
    /// Samples every pixel takes; the rest of `order` only where adaptive sampling refines.
    pub base: u32,
    /// Camera rays in packets (see `Options::packets`).
    pub packets: bool,
    /// With `packets`, shadow rays in packets too (`render/shadows.rs`); benchmarks set it
    /// false to time the single-ray shadows beside the same camera packets.
    pub shadow_packets: bool,
    /// Lights looked up per tile in a `LightTree` built per render (always, but for
    /// benchmarks timing every light at every hit).
    pub cull_lights: bool,
    /// `Options::light_cutoff`.
    pub light_cutoff: f32,
    /// Per scene light (by index): where it sits if it is a point or spot light, in render
    /// space (the shared end of its shadow rays).
    pub positions: Vec<Option<Vec3A>>,
    /// Mirror bounces followed from a camera ray.
    pub max_depth: u32,
    /// `Ia`: the sum of all ambient intensities.
    pub ambient: Vec3A,
    /// Ambient lights, for their `light:<index>` outputs.
    pub ambients: Vec<SceneLight>,
    /// Every non-ambient light, in scene order (the general kernel's list).
    pub lights: Vec<SceneLight>,
    /// The directional lights of `lights`.
    pub directional: Vec<SceneLight>,
    /// The point lights of `lights`.
    pub points: Vec<SceneLight>,
    /// The spot lights of `lights`.
    pub spots: Vec<SceneLight>,
    /// Material of each instance.
    pub materials: Vec<Material>,
    /// A spectral render's colours (`None`: RGB).
    pub spectral: Option<std::sync::Arc<Spectral>>,
    /// What varies over each instance's surface (textures, vertex colours); `None` where
    /// nothing does. Empty when no instance varies.
    pub varying: Vec<Option<Varying>>,
    /// A camera sample's ray cone, the footprint of trilinear filtering: its width at the
    /// camera and its spread per unit distance (`Camera::pixel_cone`, over `sqrt(spp)` above
    /// one sample); the width at distance `t` is `cone.0 + cone.1 t`.
    pub cone: (f32, f32),
    /// Colour of rays that hit nothing.
    pub background: Vec3A,
    /// World length of one render-space unit (`1 / Geometry::scale`), for the depth output.
    pub depth_scale: f32,
    /// Unit viewing axis of the camera (render and world space share directions): `depth_z`.
    pub forward: Vec3A,
    /// World position of render space's origin and the render-space length of a world unit:
    /// the `position` output is `origin + p / scale` in f64.
    pub world: (glam::DVec3, f64),
    /// The effects the kernel simulates.
    pub effects: Effects,
    /// Accumulator slots per sample when `effects.terms` (5 fixed + one per light).
    pub term_count: usize,
}

impl Plan {
    /// Validates options and materials and fixes the plan; `smooth` says whether any
    /// instance has vertex normals.
    pub fn new(
        options: Options,
        lights: &[SceneLight],
        materials: Vec<Material>,
        smooth: bool,
    ) -> Result<Self> {
        let Options {
            outputs,
            spp,
            seed,
            sampler,
            tolerance,
            max_depth,
            background,
            packets,
            light_cutoff,
            spectral,
        } = options;
        let mut materials = materials;
        if spp == 0 || spp > MAX_SPP {
            return Err(Error::value(
                "spp",
                format!("must be in 1..={MAX_SPP}, got {spp}"),
            ));
        }
        if let Some(t) = tolerance {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::value(
                    "tolerance",
                    format!("must be a finite number >= 0, got {t}"),
                ));
            }
            if spp < 2 {
                return Err(Error::value(
                    "tolerance",
                    format!("needs a sample budget spp >= 2 to adapt, got spp={spp}"),
                ));
            }
        }
        if !(light_cutoff.is_finite() && light_cutoff >= 0.0) {
            return Err(Error::value(
                "light_cutoff",
                format!("must be a finite number >= 0, got {light_cutoff}"),
            ));
        }
        if max_depth > MAX_DEPTH {
            return Err(Error::value(
                "max_depth",
                format!("must be in 0..={MAX_DEPTH}, got {max_depth}"),
            ));
        }
        if !background.iter().all(|c| c.is_finite()) {
            return Err(Error::value(
                "background",
                format!("must be three finite numbers, got {background:?}"),
            ));
        }
        for m in &materials {
            m.validate()?;
        }
        let (order, base) = match tolerance {
            Some(_) => crate::render::sample::adaptive_order(spp),
            None => ((0..spp).collect(), spp),
        };
        let mut ambient = Vec3A::ZERO;
        let (mut ambients, mut direct) = (Vec::new(), Vec::new());
        let (mut directional, mut points, mut spots) = (Vec::new(), Vec::new(), Vec::new());
        let mut positions = vec![None; lights.iter().map(|l| l.index + 1).max().unwrap_or(0)];
        for l in lights {
            if let Light::Point { position, .. } | Light::Spot { position, .. } = l.light {
                positions[l.index] = Some(position);
            }
            match l.light {
                Light::Ambient { intensity } => {
                    ambient += intensity;
                    ambients.push(*l);
                    continue;
                }
                Light::Directional { .. } => directional.push(*l),
                Light::Point { .. } => points.push(*l),
                Light::Spot { .. } => spots.push(*l),
            }
            direct.push(*l);
        }
        let spectral = match spectral {
            Some(sp) => {
                sp.validate(materials.len(), positions.len())?;
                let indices: Vec<usize> = ambients.iter().map(|a: &SceneLight| a.index).collect();
                // The caller's table is not shared yet: no copy of its pairs.
                let table = std::sync::Arc::unwrap_or_clone(sp);
                Some(std::sync::Arc::new(table.with_ambients(&indices)))
            }
            None => None,
        };
        if let Some(sp) = &spectral {
            // Each material reads its instance's row; `ka Ia` is the sum of its ambient pairs.
            for (row, m) in materials.iter_mut().enumerate() {
                m.row = row as u32;
                m.emissive = sp.emissive[row];
                m.ambient = ambients.iter().map(|a| sp.pair(m.row, a.index)[0]).sum();
            }
            ambient = Vec3A::ONE;
        }
        let effects = Effects {
            specular: !direct.is_empty() && materials.iter().any(Material::has_specular),
            shadows: direct.iter().any(|l| l.cast_shadows),
            reflections: max_depth > 0 && materials.iter().any(Material::reflects),
            terms: !outputs.terms.is_empty(),
            smooth,
            // Per-hit coefficients: lobes beyond Blinn-Phong's and spectral pairs are read in
            // the kernels that resolve textures.
            varying: spectral.is_some() || materials.iter().any(Material::extended),
        };
        // One slot per light index (indices come from the caller; size for the largest).
        let term_count = TERM_LIGHT0 + lights.iter().map(|l| l.index + 1).max().unwrap_or(0);
        Ok(Plan {
            outputs,
            spp,
            seed,
            sampler,
            tolerance: tolerance.map(|t| t as f32),
            order,
            base,
            packets,
            shadow_packets: true,
            cull_lights: true,
            light_cutoff: light_cutoff as f32,
            positions,
            max_depth,
            ambient,
            ambients,
            lights: direct,
            directional,
            points,
            spots,
            materials,
            spectral,
            varying: Vec::new(),
            cone: (0.0, 0.0),
            background: Vec3A::new(
                background[0] as f32,
                background[1] as f32,
                background[2] as f32,
            ),
            depth_scale: 1.0,
            forward: Vec3A::NEG_Z,
            world: (glam::DVec3::ZERO, 1.0),
            effects,
            term_count,
        })
    }

    /// The plan with what varies over each instance's surface (`Varying::of`, one per
    /// instance): turns on `effects.varying` if any does, and `effects.specular` if a specular
    /// map can light what a constant `ks = 0` would not.
    pub fn with_varying(mut self, varying: Vec<Option<Varying>>) -> Self {
        let any = varying.iter().any(Option::is_some);
        self.effects.varying |= any;
        let spec_map = varying.iter().flatten().any(|v| v.maps.specular.is_some());
        self.effects.specular |= spec_map && !self.lights.is_empty();
        if self.spectral.is_some() {
            // Spectral: what varies per hit is upsampled there (`Spectral::pair_of`).
            for (m, v) in self.materials.iter_mut().zip(&varying) {
                m.varied = v.as_ref().map_or(0, Varying::varied);
            }
        }
        self.varying = if any { varying } else { Vec::new() };
        self
    }

    /// The varying part of `instance`'s surface, if the kernel resolves any and it has one.
    #[inline(always)]
    pub fn varying_of(&self, instance: usize) -> Option<&Varying> {
        self.varying.get(instance).and_then(Option::as_ref)
    }

    /// The distinct texture images the plan reads (by identity) and their bytes.
    pub fn texture_storage(&self) -> (usize, usize) {
        let mut seen: Vec<*const crate::scene::texture::Image> = Vec::new();
        let mut bytes = 0;
        for t in self.varying.iter().flatten().flat_map(|v| v.maps.iter()) {
            let p = std::sync::Arc::as_ptr(&t.image);
            if !seen.contains(&p) {
                seen.push(p);
                bytes += t.image.bytes();
            }
        }
        (seen.len(), bytes)
    }

    /// What `explain` says of textures and vertex colours.
    fn explain_varying(&self) -> String {
        let described: Vec<String> = self
            .varying
            .iter()
            .enumerate()
            .filter_map(|(i, v)| {
                let v = v.as_ref()?;
                let mut parts: Vec<String> = crate::scene::material::Maps::NAMES
                    .iter()
                    .zip(v.maps.slots())
                    .filter_map(|(name, t)| {
                        let t = t?;
                        let im = &t.image;
                        Some(format!(
                            "{name} {}x{} {}",
                            im.width(),
                            im.height(),
                            t.filter.name()
                        ))
                    })
                    .collect();
                if v.colors {
                    parts.push("vertex colours".into());
                }
                Some(format!("instance {i}: {}", parts.join(", ")))
            })
            .collect();
        if described.is_empty() {
            "no material has a texture and no mesh has vertex colours".into()
        } else {
            described.join("; ")
        }
    }

    /// What `explain` says of the lobes: how many materials use each model beyond Blinn-Phong.
    fn explain_models(&self) -> String {
        use crate::scene::material::{DiffuseModel, SpecularModel};
        let n = |f: &dyn Fn(&Material) -> bool| self.materials.iter().filter(|m| f(m)).count();
        let parts: Vec<String> = [
            (
                "oren_nayar",
                n(&|m| m.diffuse_model == DiffuseModel::OrenNayar),
            ),
            ("gooch", n(&|m| m.diffuse_model == DiffuseModel::Gooch)),
            ("ggx", n(&|m| m.model == SpecularModel::Ggx)),
        ]
        .iter()
        .filter(|(_, k)| *k > 0)
        .map(|(name, k)| format!("{name} on {k} of {} materials", self.materials.len()))
        .collect();
        if parts.is_empty() {
            "every material is lambert with blinn or phong".into()
        } else {
            format!(
                "{} (in the kernel that resolves coefficients per hit; each batch runs the \
                 light loop compiled for the lobes its hits use)",
                parts.join(", ")
            )
        }
    }

    /// Each effect the renderer knows, whether this plan simulates it, and why.
    pub fn explain(&self) -> Vec<(&'static str, bool, String)> {
        let count = |n: usize, what: &str| format!("the scene has {n} {what}");
        let casting = self.lights.iter().filter(|l| l.cast_shadows).count();
        let reflective = self.materials.iter().filter(|m| m.reflects()).count();
        let specular = self.materials.iter().filter(|m| m.has_specular()).count();
        let e = self.effects;
        vec![
            (
                "ambient",
                self.ambient != Vec3A::ZERO,
                count(self.ambients.len(), "ambient lights"),
            ),
            (
                "directional lights",
                !self.directional.is_empty(),
                count(self.directional.len(), "directional lights"),
            ),
            (
                "point lights",
                !self.points.is_empty(),
                count(self.points.len(), "point lights (attenuation)"),
            ),
            (
                "spot lights",
                !self.spots.is_empty(),
                count(self.spots.len(), "spot lights (cone test)"),
            ),
            (
                "light culling",
                self.cull_lights && !self.lights.is_empty(),
                format!(
                    "each tile shades only those of the {} lights that can reach its hits (a tree over the lights; exact)",
                    self.lights.len()
                ),
            ),
            (
                "light cutoff",
                self.light_cutoff > 0.0,
                if self.light_cutoff > 0.0 {
                    format!(
                        "a light whose largest term at a tile is below {} is skipped; stats[\"cutoff_bound\"] bounds the error",
                        self.light_cutoff
                    )
                } else {
                    "light_cutoff is 0".to_string()
                },
            ),
            (
                "specular",
                e.specular,
                if self.lights.is_empty() {
                    "no light can light a surface".to_string()
                } else {
                    format!(
                        "{specular} of {} materials have ks > 0",
                        self.materials.len()
                    )
                },
            ),
            (
                "emissive",
                self.materials.iter().any(|m| m.emissive != Vec3A::ZERO),
                format!(
                    "{} of {} materials have ke > 0",
                    self.materials
                        .iter()
                        .filter(|m| m.emissive != Vec3A::ZERO)
                        .count(),
                    self.materials.len()
                ),
            ),
            (
                "smooth normals",
                e.smooth,
                if e.smooth {
                    "some meshes have vertex normals".to_string()
                } else {
                    "no mesh has vertex normals (flat shading)".to_string()
                },
            ),
            ("textures", !self.varying.is_empty(), self.explain_varying()),
            (
                "brdf models",
                self.materials.iter().any(Material::extended),
                self.explain_models(),
            ),
            (
                "spectral",
                self.spectral.is_some(),
                match &self.spectral {
                    Some(sp) => format!(
                        "spectra integrated per material and light beforehand ({} x {} colours); the kernels that resolve coefficients per hit read them",
                        self.materials.len(),
                        sp.lights
                    ),
                    None => "no material or light holds a Spectrum (RGB)".to_string(),
                },
            ),
            (
                "shadows",
                e.shadows,
                format!("{casting} of {} lights cast shadows", self.lights.len()),
            ),
            (
                "reflections",
                e.reflections,
                if self.max_depth == 0 {
                    "max_depth is 0".to_string()
                } else {
                    format!(
                        "{reflective} of {} materials have reflectivity > 0",
                        self.materials.len()
                    )
                },
            ),
            (
                "supersampling",
                self.spp > 1,
                match self.sampler {
                    Sampler::Stratified => format!("spp = {} (stratified)", self.spp),
                    Sampler::Random => format!("spp = {} (random)", self.spp),
                },
            ),
            (
                "adaptive sampling",
                self.tolerance.is_some(),
                match self.tolerance {
                    Some(t) => format!(
                        "{} samples per pixel, up to {} where they or their neighbours differ by more than {t}",
                        self.base, self.spp
                    ),
                    None => "no tolerance given".to_string(),
                },
            ),
            (
                "per-term outputs",
                e.terms,
                if e.terms {
                    format!(
                        "requested: {:?}",
                        self.outputs
                            .terms
                            .iter()
                            .map(|(n, _)| n)
                            .collect::<Vec<_>>()
                    )
                } else {
                    "none requested".to_string()
                },
            ),
        ]
    }
}
