//! Lights, and what a shading point sees of each.
//!
//! Directions given by users are the way light travels; `incident` returns the opposite, the unit
//! vector `L` from the shading point toward the light, with the factor
//! `fspot * fatten * I` that multiplies the reflected terms:
//! - point and spot: `fatten = 1 / (a + b r + c r^2)`, `r = |position - x|`;
//!   `attenuation = (0, 0, 0)` means no attenuation (`fatten = 1`), and a light exactly at the
//!   shading point (`r = 0`) contributes nothing, since `L` is undefined there;
//! - spot: `fspot = ((-L).S)^e` where `(-L).S >= cos(cutoff)`, else 0 (the light is skipped);
//! - directional: `fatten = fspot = 1`.
//!
//! `fatten` and `fspot * fatten * I` saturate at the largest f32 (3.4e38) instead of overflowing,
//! so a colour is always finite and never NaN (`0 * inf`).
//!
//! Ambient lights carry no direction: `scene.rs` sums them once into `Ia`.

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

/// What a shading point receives from one light.
#[derive(Clone, Copy, Debug)]
pub struct Incident {
    /// Unit direction from the point toward the light.
    pub to_light: Vec3A,
    /// `fspot * fatten * I`, RGB.
    pub intensity: Vec3A,
    /// Distance to the light (infinite for directional lights), for shadow rays.
    pub distance: f32,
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

fn unit(name: &str, v: [f64; 3]) -> Result<Vec3A> {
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
            to_light: -unit("direction", direction)?,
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
            axis: unit("direction", direction)?,
            intensity: f32x3("intensity", check3("intensity", intensity, true)?)?,
            attenuation: f32x3("attenuation", check3("attenuation", attenuation, true)?)?
                .to_array(),
            cos_cutoff: cutoff_deg.to_radians().cos() as f32,
            exponent: exponent as f32,
        })
    }

    /// What point `x` receives from this light, or `None` where it receives nothing
    /// (ambient lights, outside a spot's cone, a light exactly at `x`).
    #[inline(always)]
    pub fn incident(&self, x: Vec3A) -> Option<Incident> {
        match *self {
            Light::Ambient { .. } => None,
            Light::Directional {
                to_light,
                intensity,
            } => Some(Incident {
                to_light,
                intensity,
                distance: f32::INFINITY,
            }),
            Light::Point {
                position,
                intensity,
                attenuation,
            } => toward(position, x, attenuation).map(|(l, r, f)| Incident {
                to_light: l,
                intensity: saturate(intensity * f),
                distance: r,
            }),
            Light::Spot {
                position,
                axis,
                intensity,
                attenuation,
                cos_cutoff,
                exponent,
            } => {
                let (l, r, f) = toward(position, x, attenuation)?;
                // fspot = ((-L).S)^e inside the cone (-L).S >= cos(cutoff), else no light.
                let cos = -l.dot(axis);
                if cos < cos_cutoff {
                    return None;
                }
                let fspot = cos.clamp(0.0, 1.0).powf(exponent);
                Some(Incident {
                    to_light: l,
                    intensity: saturate(intensity * (f * fspot)),
                    distance: r,
                })
            }
        }
    }
}

/// Clamps each channel to the largest f32: products of huge but finite factors stay finite.
#[inline(always)]
pub fn saturate(v: Vec3A) -> Vec3A {
    v.min(Vec3A::splat(f32::MAX))
}

/// Unit direction from `x` to `position`, the distance, and `fatten`; `None` at `r = 0`.
#[inline(always)]
fn toward(position: Vec3A, x: Vec3A, [a, b, c]: [f32; 3]) -> Option<(Vec3A, f32, f32)> {
    let d = position - x;
    let r = d.length();
    if r <= 0.0 {
        return None;
    }
    // fatten = 1 / (a + b r + c r^2); all-zero coefficients mean no attenuation. The
    // clamp keeps 1/denom finite when denom is subnormal, so `0 * fatten` is never NaN.
    let denom = a + r * (b + r * c);
    let fatten = if denom > 0.0 {
        (1.0 / denom).min(f32::MAX)
    } else {
        1.0
    };
    Some((d / r, r, fatten))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_light_attenuates() {
        let l = Light::point([0.0, 0.0, 2.0], [1.0; 3], [1.0, 0.5, 0.25]).unwrap();
        let inc = l.incident(Vec3A::ZERO).unwrap();
        assert!((inc.to_light - Vec3A::Z).length() < 1e-7);
        // 1 / (1 + 0.5 * 2 + 0.25 * 4) = 1/3
        assert!((inc.intensity.x - 1.0 / 3.0).abs() < 1e-6);
        assert!(l.incident(Vec3A::new(0.0, 0.0, 2.0)).is_none());
    }

    #[test]
    fn spot_cone_and_falloff() {
        let l = Light::spot(
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0; 3],
            [1.0, 0.0, 0.0],
            45.0,
            2.0,
        )
        .unwrap();
        let on_axis = l.incident(Vec3A::ZERO).unwrap();
        assert!((on_axis.intensity.x - 1.0).abs() < 1e-6);
        // 30 degrees off axis: cos^2 = 0.75.
        let x = Vec3A::new((30f32).to_radians().tan(), 0.0, 0.0);
        assert!((l.incident(x).unwrap().intensity.x - 0.75).abs() < 1e-5);
        assert!(l.incident(Vec3A::new(2.0, 0.0, 0.0)).is_none());
    }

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
