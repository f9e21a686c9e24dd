//! Placement: a render as described in world space (camera, lights with their shadow flags,
//! materials, options) and a built `Geometry` -> what the kernels take.
//!
//! Render space is the geometry's (`Geometry::to_render_space`: world minus the bounds centre,
//! times a power of two), so f32 positions keep their precision beside the geometry wherever it
//! sits in the world. `place` moves the eye, the target and the lights there in f64 and rounds
//! each value to f32 once, in the core constructors (`Camera::new`, `Light::point`, ...), and
//! fixes the `Plan` with its `depth_scale`; `place_f64` builds the double-precision twin
//! (`PrecisePlan`) from the same numbers, never rounded. Both validate in world space first, so
//! a message names the value as the user gave it; `RenderSpec::validate` is that check alone,
//! for callers that want to refuse a render before building its geometry.
//!
//! This is the last step of the description (`scene/`), although it reads the built geometry's
//! frame: everything that allocates or validates happens here or earlier, `render/` only traces.

use glam::{DVec3, Vec3A};

use crate::accel::geometry::Geometry;
use crate::error::{Error, Result};
use crate::num::real::V3;
use crate::precise::{LightF64, MaterialF64, PrecisePlan};
use crate::render::plan::{Options, Plan, SceneLight};
pub use crate::scene::camera::CameraSpec;
use crate::scene::camera::{Camera, ImagePlane};
use crate::scene::light::Light;
use crate::scene::material::{DiffuseModel, Gooch, Maps, Material, SpecularModel};
use crate::shade::model::Lobes;
use crate::shade::varying::Varying;

/// What kind of light, with the world-space values only that kind has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightKind {
    /// Uniform light from everywhere.
    Ambient,
    /// Parallel light travelling along `direction`.
    Directional {
        /// The way light travels.
        direction: [f64; 3],
    },
    /// Light from one point in every direction.
    Point {
        /// Position of the light.
        position: [f64; 3],
        /// `(a, b, c)` of `1 / (a + b r + c r^2)`, for world distances `r`.
        attenuation: [f64; 3],
    },
    /// A point light limited to a cone around `direction`.
    Spot {
        /// Position of the light.
        position: [f64; 3],
        /// Axis of the cone (the way light travels).
        direction: [f64; 3],
        /// `(a, b, c)` of `1 / (a + b r + c r^2)`, for world distances `r`.
        attenuation: [f64; 3],
        /// Half-angle of the cone, in degrees.
        cutoff_deg: f64,
        /// Exponent `e` of `((-L).S)^e`.
        exponent: f64,
    },
}

/// A light as described, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSpec {
    /// The kind and its position, direction, attenuation, cone.
    pub kind: LightKind,
    /// RGB intensity.
    pub intensity: [f64; 3],
    /// Trace occlusion rays toward it (ignored for ambient lights).
    pub cast_shadows: bool,
}

/// A material as described, in f64 (`Material` is its f32 form, `MaterialF64` its f64 one),
/// with the textures that replace some of its constants.
#[derive(Clone, Debug)]
pub struct MaterialSpec {
    /// `ke`.
    pub emissive: [f64; 3],
    /// `ka`.
    pub ambient: [f64; 3],
    /// `kd`.
    pub diffuse: [f64; 3],
    /// `ks`.
    pub specular: [f64; 3],
    /// `ns`.
    pub shininess: f64,
    /// The specular lobe.
    pub model: SpecularModel,
    /// `kr`.
    pub reflectivity: [f64; 3],
    /// The diffuse lobe.
    pub diffuse_model: DiffuseModel,
    /// GGX's `alpha`.
    pub roughness: f64,
    /// Oren-Nayar's `sigma` (radians).
    pub sigma: f64,
    /// Gooch's `b, y, alpha, beta`.
    pub gooch: [f64; 4],
    /// Textures in place of constants (a textured slot's constant is not read).
    pub maps: Maps,
}

/// One render as described in world space: camera, lights in scene order, one material per
/// instance, and the options.
#[derive(Clone, Debug)]
pub struct RenderSpec {
    /// The camera.
    pub camera: CameraSpec,
    /// The lights; light `i` is `light:<i>` among the outputs.
    pub lights: Vec<LightSpec>,
    /// Material of each instance, by instance id.
    pub materials: Vec<MaterialSpec>,
    /// Outputs, samples, depth, background, camera-ray layout.
    pub options: Options,
}

impl Default for MaterialSpec {
    /// `Material::default()`'s coefficients.
    fn default() -> Self {
        MaterialSpec {
            emissive: [0.0; 3],
            ambient: [0.1; 3],
            diffuse: [0.7; 3],
            specular: [0.2; 3],
            shininess: 32.0,
            model: SpecularModel::Blinn,
            reflectivity: [0.0; 3],
            diffuse_model: DiffuseModel::Lambert,
            roughness: 0.5,
            sigma: 0.0,
            gooch: [0.4, 0.4, 0.2, 0.6],
            maps: Maps::default(),
        }
    }
}

impl MaterialSpec {
    /// The validated f32 material (each coefficient rounded once).
    pub fn material(&self) -> Result<Material> {
        let f = |v: [f64; 3]| Vec3A::new(v[0] as f32, v[1] as f32, v[2] as f32);
        let m = Material {
            emissive: f(self.emissive),
            ambient: f(self.ambient),
            diffuse: f(self.diffuse),
            specular: f(self.specular),
            shininess: self.shininess as f32,
            model: self.model,
            reflectivity: f(self.reflectivity),
            diffuse_model: self.diffuse_model,
            roughness: self.roughness as f32,
            sigma: self.sigma as f32,
            gooch: Gooch {
                b: self.gooch[0] as f32,
                y: self.gooch[1] as f32,
                alpha: self.gooch[2] as f32,
                beta: self.gooch[3] as f32,
            },
            row: crate::scene::material::NO_ROW,
            varied: 0,
        };
        m.validate()?;
        Ok(m)
    }

    /// The same numbers in f64, as the reference mode takes them.
    fn material_f64(&self) -> MaterialF64 {
        let d = DVec3::from_array;
        MaterialF64 {
            emissive: d(self.emissive),
            ambient: d(self.ambient),
            diffuse: d(self.diffuse),
            specular: d(self.specular),
            shininess: self.shininess,
            phong: self.model == SpecularModel::Phong,
            reflectivity: d(self.reflectivity),
            lobes: self.lobes_f64(),
            row: crate::scene::material::NO_ROW,
            varied: 0,
        }
    }

    /// The lobes beyond Blinn-Phong's in f64 (`Material::lobes` for the reference mode).
    fn lobes_f64(&self) -> Option<Lobes<V3<f64>>> {
        let oren = self.diffuse_model == DiffuseModel::OrenNayar;
        let gooch = self.diffuse_model == DiffuseModel::Gooch;
        let ggx = self.model == SpecularModel::Ggx;
        if !(oren || gooch || ggx) {
            return None;
        }
        let s2 = self.sigma * self.sigma;
        let [b, y, alpha, beta] = self.gooch;
        Some(Lobes {
            oren: u32::from(oren),
            gooch: u32::from(gooch),
            ggx: u32::from(ggx),
            oren_ab: (1.0 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)),
            alpha: self.roughness,
            cool: V3([0.0, 0.0, b]),
            warm: V3([y, y, 0.0]),
            tone_kd: (alpha, beta),
        })
    }
}

impl From<&Material> for MaterialSpec {
    /// The f32 coefficients, widened exactly.
    fn from(m: &Material) -> Self {
        let f = |v: Vec3A| v.to_array().map(f64::from);
        MaterialSpec {
            emissive: f(m.emissive),
            ambient: f(m.ambient),
            diffuse: f(m.diffuse),
            specular: f(m.specular),
            shininess: f64::from(m.shininess),
            model: m.model,
            reflectivity: f(m.reflectivity),
            diffuse_model: m.diffuse_model,
            roughness: f64::from(m.roughness),
            sigma: f64::from(m.sigma),
            gooch: [m.gooch.b, m.gooch.y, m.gooch.alpha, m.gooch.beta].map(f64::from),
            maps: Maps::default(),
        }
    }
}

impl LightSpec {
    /// The validated core light in the render space of `geometry`, or in world space (`None`).
    pub fn light(&self, geometry: Option<&Geometry>) -> Result<Light> {
        let at = |p: [f64; 3]| geometry.map_or(p, |g| g.to_render_space(p));
        let fall = |a: [f64; 3]| geometry.map_or(a, |g| g.attenuation_to_render_space(a));
        match self.kind {
            LightKind::Ambient => Light::ambient(self.intensity),
            LightKind::Directional { direction } => Light::directional(direction, self.intensity),
            LightKind::Point {
                position,
                attenuation,
            } => Light::point(at(position), self.intensity, fall(attenuation)),
            LightKind::Spot {
                position,
                direction,
                attenuation,
                cutoff_deg,
                exponent,
            } => Light::spot(
                at(position),
                direction,
                self.intensity,
                fall(attenuation),
                cutoff_deg,
                exponent,
            ),
        }
    }

    /// The light in f64 render space (validate with `light` first).
    fn light_f64(&self, g: &Geometry) -> LightF64 {
        let d = DVec3::from_array;
        let (intensity, shadows) = (d(self.intensity), self.cast_shadows);
        let local = |position, axis, attenuation, cos_cutoff, exponent, spot| LightF64::Local {
            position: d(g.to_render_space(position)),
            axis,
            intensity,
            attenuation: d(g.attenuation_to_render_space(attenuation)),
            cos_cutoff,
            exponent,
            spot,
            shadows,
        };
        match self.kind {
            LightKind::Ambient => LightF64::Ambient { intensity },
            LightKind::Directional { direction } => LightF64::Directional {
                to_light: -d(direction).normalize(),
                intensity,
                shadows,
            },
            LightKind::Point {
                position,
                attenuation,
            } => local(position, DVec3::ZERO, attenuation, -1.0, 0.0, false),
            LightKind::Spot {
                position,
                direction,
                attenuation,
                cutoff_deg,
                exponent,
            } => local(
                position,
                d(direction).normalize_or_zero(),
                attenuation,
                cutoff_deg.to_radians().cos(),
                exponent,
                true,
            ),
        }
    }
}

impl RenderSpec {
    /// Checks the camera, the lights and the materials in world space, and that there is one
    /// material per instance of a scene of `instances`: the checks that need no geometry.
    pub fn validate(&self, instances: usize) -> Result<()> {
        Camera::new(&self.camera)?;
        for light in &self.lights {
            light.light(None)?;
        }
        for m in &self.materials {
            m.material()?;
        }
        if self.materials.len() != instances {
            return Err(Error::value(
                "materials",
                format!(
                    "need one per instance ({instances}), got {}",
                    self.materials.len()
                ),
            ));
        }
        Ok(())
    }

    /// `validate`, and what the f64 reference mode does not offer: adaptive sampling and
    /// per-term outputs.
    pub fn validate_f64(&self, instances: usize) -> Result<()> {
        if self.options.tolerance.is_some() {
            return Err(Error::value(
                "tolerance",
                "must not be given with precision=\"f64\": the reference mode samples every pixel uniformly",
            ));
        }
        self.validate(instances)?;
        let terms = &self.options.outputs.terms;
        if !terms.is_empty() {
            let names: Vec<&String> = terms.iter().map(|(n, _)| n).collect();
            return Err(Error::value(
                "outputs",
                format!("per-term outputs are not available with precision=\"f64\", got {names:?}"),
            ));
        }
        Ok(())
    }
}

/// Places `spec` in the render space of `geometry`: the render-space camera, and the plan
/// (lights placed, materials in f32, `depth_scale` set) that `render::render` takes.
pub fn place(spec: &RenderSpec, geometry: &Geometry) -> Result<(Camera, Plan)> {
    spec.validate(geometry.instance_count())?;
    // The camera's axes are the world's (render space only moves and scales), so only the
    // eye and orthographic lengths are placed.
    let camera = Camera::of(&image_plane(&spec.camera, geometry)?)?;
    let lights = spec
        .lights
        .iter()
        .enumerate()
        .map(|(index, l)| {
            Ok(SceneLight {
                light: l.light(Some(geometry))?,
                cast_shadows: l.cast_shadows,
                index,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let materials = spec
        .materials
        .iter()
        .map(MaterialSpec::material)
        .collect::<Result<Vec<_>>>()?;
    let varying = spec
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| Varying::of(&m.maps, geometry.mesh(i)))
        .collect();
    let mut plan = Plan::new(
        spec.options.clone(),
        &lights,
        materials,
        geometry.has_normals(),
    )?
    .with_varying(varying);
    plan.depth_scale = (1.0 / geometry.scale()) as f32;
    plan.forward = camera.forward();
    plan.world = (geometry.origin(), geometry.scale());
    // A sample's cone: the pixel's, shared among sqrt(spp) x sqrt(spp) samples.
    let (width, spread) = camera.pixel_cone();
    let share = f64::from(plan.spp).sqrt();
    plan.cone = ((width / share) as f32, (spread / share) as f32);
    Ok((camera, plan))
}

/// The image plane of `camera` in the render space of `geometry`.
fn image_plane(camera: &CameraSpec, geometry: &Geometry) -> Result<ImagePlane> {
    ImagePlane::new(camera, |p| geometry.to_render_space(p), geometry.scale())
}

/// The double-precision twin of `place`: the `PrecisePlan` of `spec` over the render space of
/// `geometry` (the frame `PreciseGeometry::build` is given), from the described f64 numbers;
/// and the fast path's `Plan`, which `spec` must also pass (its `explain` names the effects).
pub fn place_f64(spec: &RenderSpec, geometry: &Geometry) -> Result<(PrecisePlan, Plan)> {
    spec.validate_f64(geometry.instance_count())?;
    let (_, plan) = place(spec, geometry)?;
    let d = DVec3::from_array;
    // The camera of `place`, kept in f64.
    let camera = image_plane(&spec.camera, geometry)?;
    let precise = PrecisePlan {
        outputs: plan.outputs.clone(),
        camera,
        spp: plan.spp,
        sampler: plan.sampler,
        seed: plan.seed,
        max_depth: plan.max_depth,
        lights: spec.lights.iter().map(|l| l.light_f64(geometry)).collect(),
        materials: spec
            .materials
            .iter()
            .zip(&plan.materials)
            .map(|(m, fast)| {
                let mut f = m.material_f64();
                if plan.spectral.is_some() {
                    // The fast plan's spectral rows, what varies per hit, `ke` and `ka Ia`
                    // (`Plan::new`, `Plan::with_varying`).
                    (f.row, f.varied, f.emissive, f.ambient) = (
                        fast.row,
                        fast.varied,
                        fast.emissive.as_dvec3(),
                        fast.ambient.as_dvec3(),
                    );
                }
                f
            })
            .collect(),
        varying: plan.varying.clone(),
        spectral: plan.spectral.clone(),
        world: (geometry.origin(), geometry.scale()),
        // The fast path's cone, so both resolve the same mip levels.
        cone: (f64::from(plan.cone.0), f64::from(plan.cone.1)),
        background: d(spec.options.background),
    };
    Ok((precise, plan))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::DMat4;

    use super::*;
    use crate::accel::bvh::BuildQuality;
    use crate::render::plan::Outputs;
    use crate::render::{render, Progress};
    use crate::scene::instance::Instance;
    use crate::scene::mesh::Mesh;

    /// A 2x2 square in the plane z = 0, centred on `centre`.
    fn square_at(centre: DVec3) -> Geometry {
        let v = [
            -1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 1.0, 0.0, -1.0, 1.0, 0.0,
        ];
        let mesh = Arc::new(Mesh::new(&v, &[0, 1, 2, 0, 2, 3], None).unwrap());
        let instance = Instance {
            mesh,
            world_from_object: DMat4::from_translation(centre),
        };
        Geometry::build(&[instance], BuildQuality::Fast).unwrap()
    }

    /// Looking down -z at `centre` from 5 units away, with a point and a spot light.
    fn spec_at(centre: DVec3) -> RenderSpec {
        let p = |v: DVec3| (centre + v).to_array();
        RenderSpec {
            camera: CameraSpec::look_at(
                p(DVec3::new(0.0, 0.0, 5.0)),
                p(DVec3::ZERO),
                [0.0, 1.0, 0.0],
                30.0,
                9,
                9,
            ),
            lights: vec![
                LightSpec {
                    kind: LightKind::Ambient,
                    intensity: [0.1; 3],
                    cast_shadows: false,
                },
                LightSpec {
                    kind: LightKind::Point {
                        position: p(DVec3::new(0.0, 0.0, 2.0)),
                        attenuation: [1.0, 0.5, 0.25],
                    },
                    intensity: [1.0; 3],
                    cast_shadows: true,
                },
                LightSpec {
                    kind: LightKind::Spot {
                        position: p(DVec3::new(1.0, 0.0, 3.0)),
                        direction: [0.0, 0.0, -1.0],
                        attenuation: [1.0, 0.0, 0.0],
                        cutoff_deg: 40.0,
                        exponent: 2.0,
                    },
                    intensity: [0.5; 3],
                    cast_shadows: false,
                },
            ],
            materials: vec![MaterialSpec {
                model: SpecularModel::Phong,
                ..MaterialSpec::default()
            }],
            options: Options {
                outputs: Outputs::parse(&["color", "depth"], 3).unwrap(),
                ..Options::default()
            },
        }
    }

    #[test]
    fn placed_scenes_render_the_world_distances_wherever_they_are() {
        for centre in [DVec3::ZERO, DVec3::new(3e5, -1e5, 2e5)] {
            let g = square_at(centre);
            let spec = spec_at(centre);
            let (camera, plan) = place(&spec, &g).unwrap();
            assert_eq!(plan.depth_scale, (1.0 / g.scale()) as f32);
            let eye = g.to_render_space(spec.camera.eye).map(|c| c as f32);
            assert_eq!(camera.eye.to_array(), eye);
            assert_eq!(
                (plan.ambients.len(), plan.points.len(), plan.spots.len()),
                (1, 1, 1)
            );
            let point = plan.points[0];
            assert!(point.cast_shadows && point.index == 1);
            let Light::Point {
                position,
                attenuation,
                ..
            } = point.light
            else {
                panic!("{point:?}")
            };
            let world = g.to_render_space((centre + DVec3::new(0.0, 0.0, 2.0)).to_array());
            assert_eq!(position.to_array(), world.map(|c| c as f32));
            // a + b r + c r^2 is the same number for a world distance r and its render length.
            let (r, rs) = (2.0, 2.0 * g.scale());
            let f = |k: [f64; 3], r: f64| k[0] + k[1] * r + k[2] * r * r;
            let a = attenuation.map(f64::from);
            assert!((f(a, rs) - f([1.0, 0.5, 0.25], r)).abs() < 1e-6);
            // The centre pixel sees the square 5 world units away, lit.
            let (frame, _) = render(&g, &camera, &plan, &Progress::default()).unwrap();
            let centre_px = 4 * 9 + 4;
            assert!((frame.depth[centre_px] - 5.0).abs() < 1e-5, "{centre}");
            assert!(frame.color[3 * centre_px] > 0.2, "{centre}");
        }
    }

    #[test]
    fn a_camera_far_from_the_geometry_keeps_its_world_space_direction() {
        // Beside a square 1e6 away, eye and target 1e-9 apart are one f32 point in render
        // space; the direction is taken from the world-space description, so it is exact.
        let g = square_at(DVec3::new(1e6, 0.0, 0.0));
        let mut spec = spec_at(DVec3::ZERO);
        spec.camera = CameraSpec::look_at([1e-9, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], 30.0, 9, 9);
        let (camera, _) = place(&spec, &g).unwrap();
        assert_eq!(camera.forward(), Vec3A::NEG_X);
    }

    #[test]
    fn descriptions_are_checked_in_world_space_with_their_names() {
        let g = square_at(DVec3::ZERO);
        let mut spec = spec_at(DVec3::ZERO);
        spec.materials.push(MaterialSpec::default());
        let e = place(&spec, &g).unwrap_err().to_string();
        assert_eq!(e, "materials: need one per instance (1), got 2");
        let mut spec = spec_at(DVec3::ZERO);
        spec.lights[1].kind = LightKind::Point {
            position: [0.0, f64::INFINITY, 0.0],
            attenuation: [1.0, 0.0, 0.0],
        };
        let e = place(&spec, &g).unwrap_err().to_string();
        assert!(
            e.starts_with("position must be three finite numbers"),
            "{e}"
        );
        let mut spec = spec_at(DVec3::ZERO);
        spec.materials[0].diffuse = [0.5, -1.0, 0.5];
        assert!(spec
            .validate(1)
            .unwrap_err()
            .to_string()
            .starts_with("diffuse"));
    }

    #[test]
    fn the_f64_plan_is_the_same_description_unrounded() {
        let centre = DVec3::new(1e5, 0.0, 0.0);
        let g = square_at(centre);
        let spec = spec_at(centre);
        let (camera, plan) = place(&spec, &g).unwrap();
        let (precise, checked) = place_f64(&spec, &g).unwrap();
        assert_eq!(checked.explain(), plan.explain());
        let c = &precise.camera;
        assert_eq!(c.eye.as_vec3a(), camera.eye);
        let axis = (c.top_left + 4.5 * c.du + 4.5 * c.dv).normalize();
        assert!((axis - DVec3::NEG_Z).length() < 1e-12);
        assert_eq!((c.width, c.height), (9, 9));
        assert!(precise.materials[0].phong && precise.lights.len() == 3);
        match precise.lights[1] {
            LightF64::Local {
                position,
                attenuation,
                spot,
                shadows,
                ..
            } => {
                assert!(!spot && shadows);
                let world = centre + DVec3::new(0.0, 0.0, 2.0);
                assert_eq!(
                    position,
                    DVec3::from_array(g.to_render_space(world.to_array()))
                );
                assert_eq!(attenuation.y, 0.5 / g.scale());
            }
            other => panic!("{other:?}"),
        }
        let mut adaptive = spec.clone();
        adaptive.options.tolerance = Some(0.1);
        adaptive.options.spp = 4;
        let refusal = |spec: &RenderSpec| match place_f64(spec, &g) {
            Ok(_) => panic!("placed"),
            Err(e) => e.to_string(),
        };
        let e = refusal(&adaptive);
        assert!(e.starts_with("tolerance must not be given"), "{e}");
        let mut terms = spec.clone();
        terms.options.outputs = Outputs::parse(&["color", "diffuse"], 3).unwrap();
        assert_eq!(
            refusal(&terms),
            "outputs: per-term outputs are not available with precision=\"f64\", got [\"diffuse\"]"
        );
    }
}
