//! Lights: their validated descriptions, in the space the caller gives (render space once
//! placed).
//!
//! Directions given by users are the way light travels; a directional light stores the
//! opposite, the unit vector toward the light. What a shading point receives from a light
//! (`fspot fatten I` along `L`) is `shade::model::reach`: point and spot lights attenuate by
//! `1 / (a + b r + c r^2)` (all-zero coefficients: no attenuation), a spot light lights only
//! inside its cone, with falloff `((-L).S)^e`. Ambient lights carry no direction: the plan sums
//! them once into `Ia`.

use glam::{DVec3, Vec3A};

use crate::error::{Error, Result};

/// A light source; every vector is in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Uniform light from everywhere, reflected by `ka`.
    Ambient {
        /// RGB intensity.
        intensity: Vec3A,
    },
    /// Parallel light from infinitely far away.
    Directional {
        /// Unit vector toward the light (minus the travel direction).
        to_light: Vec3A,
        /// RGB intensity.
        intensity: Vec3A,
    },
    /// Light from one point in every direction.
    Point {
        /// Position of the light.
        position: Vec3A,
        /// RGB intensity.
        intensity: Vec3A,
        /// `(a, b, c)` of `1 / (a + b r + c r^2)`.
        attenuation: [f32; 3],
    },
    /// A point light limited to a cone.
    Spot {
        /// Position of the light.
        position: Vec3A,
        /// Unit axis `S` of the cone (the way light travels).
        axis: Vec3A,
        /// RGB intensity.
        intensity: Vec3A,
        /// `(a, b, c)` of `1 / (a + b r + c r^2)`.
        attenuation: [f32; 3],
        /// Cosine of the half-angle of the cone.
        cos_cutoff: f32,
        /// Exponent `e` of `((-L).S)^e`.
        exponent: f32,
    },
}

fn check3(name: &str, v: [f64; 3], nonneg: bool) -> Result<DVec3> {
    let ok = v.iter().all(|c| c.is_finite() && (!nonneg || *c >= 0.0));
    if ok {
        Ok(DVec3::from_array(v))
    } else {
        let what = if nonneg {
            "three finite numbers >= 0"
        } else {
            "three finite numbers"
        };
        Err(Error::value(name, format!("must be {what}, got {v:?}")))
    }
}

fn unit_direction(name: &str, v: [f64; 3]) -> Result<Vec3A> {
    let d = check3(name, v, false)?;
    if d.length() == 0.0 {
        return Err(Error::value(name, "must not be the zero vector"));
    }
    let d = d.normalize();
    Ok(Vec3A::new(d.x as f32, d.y as f32, d.z as f32))
}

/// `v` in f32, refusing values the f32 core cannot hold (a light far beyond the geometry).
fn f32x3(name: &str, v: DVec3) -> Result<Vec3A> {
    let f = Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
    if f.is_finite() {
        Ok(f)
    } else {
        Err(Error::value(
            name,
            format!(
                "must fit float32 (within about 3.4e38 of the geometry, in its units), got {:?}",
                v.to_array()
            ),
        ))
    }
}

impl Light {
    /// Validated ambient light.
    pub fn ambient(intensity: [f64; 3]) -> Result<Self> {
        Ok(Light::Ambient {
            intensity: f32x3("intensity", check3("intensity", intensity, true)?)?,
        })
    }

    /// Validated directional light; `direction` is the way light travels.
    pub fn directional(direction: [f64; 3], intensity: [f64; 3]) -> Result<Self> {
        Ok(Light::Directional {
            to_light: -unit_direction("direction", direction)?,
            intensity: f32x3("intensity", check3("intensity", intensity, true)?)?,
        })
    }

    /// Validated point light.
    pub fn point(position: [f64; 3], intensity: [f64; 3], attenuation: [f64; 3]) -> Result<Self> {
        Ok(Light::Point {
            position: f32x3("position", check3("position", position, false)?)?,
            intensity: f32x3("intensity", check3("intensity", intensity, true)?)?,
            attenuation: f32x3("attenuation", check3("attenuation", attenuation, true)?)?
                .to_array(),
        })
    }

    /// Validated spot light; `cutoff_deg` is the half-angle of the cone, in [0, 180].
    pub fn spot(
        position: [f64; 3],
        direction: [f64; 3],
        intensity: [f64; 3],
        attenuation: [f64; 3],
        cutoff_deg: f64,
        exponent: f64,
    ) -> Result<Self> {
        if !(cutoff_deg.is_finite() && (0.0..=180.0).contains(&cutoff_deg)) {
            return Err(Error::value(
                "cutoff",
                format!("must be in [0, 180] degrees, got {cutoff_deg}"),
            ));
        }
        if !(exponent.is_finite() && exponent >= 0.0) {
            return Err(Error::value(
                "exponent",
                format!("must be finite and >= 0, got {exponent}"),
            ));
        }
        Ok(Light::Spot {
            position: f32x3("position", check3("position", position, false)?)?,
            axis: unit_direction("direction", direction)?,
            intensity: f32x3("intensity", check3("intensity", intensity, true)?)?,
            attenuation: f32x3("attenuation", check3("attenuation", attenuation, true)?)?
                .to_array(),
            cos_cutoff: cutoff_deg.to_radians().cos() as f32,
            exponent: exponent as f32,
        })
    }
}

/// A light as the scene gives it: the light, whether it casts shadows, its index in the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneLight {
    /// The light.
    pub light: Light,
    /// Trace an occlusion ray toward it from each lit point.
    pub cast_shadows: bool,
    /// Position in the scene's light list (for `light:<index>` outputs).
    pub index: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_parameters() {
        assert!(Light::directional([0.0; 3], [1.0; 3]).is_err());
        assert!(Light::point([0.0; 3], [1.0; 3], [-1.0, 0.0, 0.0]).is_err());
        assert!(Light::spot(
            [0.0; 3],
            [0.0, 0.0, 1.0],
            [1.0; 3],
            [1.0, 0.0, 0.0],
            200.0,
            1.0
        )
        .is_err());
        assert!(Light::ambient([f64::NAN, 0.0, 0.0]).is_err());
    }
}
