//! What a render calls for, decided once before the loop: outputs, lights, samples.
//!
//! `Plan::new` validates the render options against the scene and splits the lights into the
//! summed ambient intensity `Ia` and the list the per-pixel loop evaluates. The loop reads the
//! plan and never re-derives any of it per pixel.

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::light::Light;
use crate::material::Material;

/// The largest accepted samples per pixel.
pub const MAX_SPP: u32 = 1 << 16;

/// Which per-pixel arrays a render fills.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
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
}

impl Outputs {
    /// The output names users may request, in the order of the fields.
    pub const NAMES: [&'static str; 5] =
        ["color", "depth", "normal", "instance_id", "primitive_id"];

    /// Parses a list of output names.
    pub fn parse<S: AsRef<str>>(names: &[S]) -> Result<Self> {
        let mut o = Outputs::default();
        for name in names {
            match name.as_ref() {
                "color" => o.color = true,
                "depth" => o.depth = true,
                "normal" => o.normal = true,
                "instance_id" => o.instance_id = true,
                "primitive_id" => o.primitive_id = true,
                other => {
                    return Err(Error::value(
                        "outputs",
                        format!(
                            "unknown output {other:?}; expected some of {:?}",
                            Self::NAMES
                        ),
                    ))
                }
            }
        }
        if o == Outputs::default() {
            return Err(Error::value("outputs", "must name at least one output"));
        }
        Ok(o)
    }

    /// True when anything besides colour is requested (taken from the pixel-centre ray).
    pub fn any_auxiliary(&self) -> bool {
        self.depth || self.normal || self.instance_id || self.primitive_id
    }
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
    /// `Ia`: the sum of all ambient intensities.
    pub ambient: Vec3A,
    /// The lights evaluated per shading point (ambient lights removed).
    pub lights: Vec<Light>,
    /// Material of each instance.
    pub materials: Vec<Material>,
    /// Colour of pixels whose ray hits nothing.
    pub background: Vec3A,
    /// World length of one render-space unit (`1 / Geometry::scale`), for the depth output.
    pub depth_scale: f32,
}

impl Plan {
    /// Validates options and materials and fixes the plan.
    pub fn new(
        outputs: Outputs,
        spp: u32,
        seed: u64,
        lights: &[Light],
        materials: Vec<Material>,
        background: [f64; 3],
    ) -> Result<Self> {
        if spp == 0 || spp > MAX_SPP {
            return Err(Error::value(
                "spp",
                format!("must be in 1..={MAX_SPP}, got {spp}"),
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
        let mut ambient = Vec3A::ZERO;
        let mut direct = Vec::with_capacity(lights.len());
        for light in lights {
            match light {
                Light::Ambient { intensity } => ambient += *intensity,
                other => direct.push(*other),
            }
        }
        Ok(Plan {
            outputs,
            spp,
            seed,
            ambient,
            lights: direct,
            materials,
            background: Vec3A::new(
                background[0] as f32,
                background[1] as f32,
                background[2] as f32,
            ),
            depth_scale: 1.0,
        })
    }
}
