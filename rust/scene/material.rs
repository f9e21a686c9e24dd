//! Materials: the coefficients of the model (`ke ka kd ks ns kr`) and the lobe, validated.
//!
//! `brdf` evaluates the model (`shade::model`) for one unit light divided by `N.L`, so
//! `f_r cos(theta_in)` is what the renderer adds per unit of light. All directions are unit
//! vectors pointing away from the surface.

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::scene::texture::Texture;
use crate::shade::model::{self, Coefficients, Occluder, Reach, ShadingPoint};

/// Which specular lobe a material uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpecularModel {
    /// `(N.H)^ns` with the halfway vector `H = normalize(L + V)`.
    Blinn,
    /// `(R.V)^ns` with the mirror direction `R = 2 (N.L) N - L`.
    Phong,
}

/// Reflection coefficients of a surface, RGB per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// `ke`: light the surface emits on its own.
    pub emissive: Vec3A,
    /// `ka`: fraction of the ambient light reflected.
    pub ambient: Vec3A,
    /// `kd`: Lambertian (diffuse) reflection.
    pub diffuse: Vec3A,
    /// `ks`: specular reflection.
    pub specular: Vec3A,
    /// `ns`: the specular exponent (0 gives a constant lobe where lit).
    pub shininess: f32,
    /// The specular lobe.
    pub model: SpecularModel,
    /// `kr`: mirror reflectivity in [0, 1]; the colour is `(1 - kr) local + kr reflected`.
    pub reflectivity: Vec3A,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            emissive: Vec3A::ZERO,
            ambient: Vec3A::splat(0.1),
            diffuse: Vec3A::splat(0.7),
            specular: Vec3A::splat(0.2),
            shininess: 32.0,
            model: SpecularModel::Blinn,
            reflectivity: Vec3A::ZERO,
        }
    }
}

impl Material {
    /// Checks that every coefficient is finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("emissive", self.emissive),
            ("ambient", self.ambient),
            ("diffuse", self.diffuse),
            ("specular", self.specular),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v.min_element() >= 0.0) {
                return Err(Error::value(
                    name,
                    format!("must be finite and >= 0, got {:?}", v.to_array()),
                ));
            }
        }
        let kr = self.reflectivity;
        if !(kr.is_finite() && kr.min_element() >= 0.0 && kr.max_element() <= 1.0) {
            return Err(Error::value(
                "reflectivity",
                format!("must be in [0, 1], got {:?}", kr.to_array()),
            ));
        }
        if !(self.shininess.is_finite() && self.shininess >= 0.0) {
            return Err(Error::value(
                "shininess",
                format!("must be finite and >= 0, got {}", self.shininess),
            ));
        }
        Ok(())
    }

    /// True when the specular term can be non-zero.
    pub fn has_specular(&self) -> bool {
        self.specular.max_element() > 0.0
    }

    /// The coefficients the model reads, in f32.
    #[inline(always)]
    pub fn coefficients(&self) -> Coefficients<Vec3A> {
        Coefficients {
            diffuse: self.diffuse,
            specular: self.specular,
            shininess: self.shininess,
            phong: u32::from(self.model == SpecularModel::Phong),
            glossy: u32::from(self.has_specular()),
        }
    }

    /// True when the material mirrors any light (`kr > 0` in some channel).
    pub fn reflects(&self) -> bool {
        self.reflectivity.max_element() > 0.0
    }
}

/// Textures in place of a material's constants, each optional: the coefficient at a point is
/// `texture(uv) * scale` (`shade/varying.rs`); a one-channel texture gives grey, and `shininess`
/// reads channel 0.
#[derive(Clone, Debug, Default)]
pub struct Maps {
    /// `ke`.
    pub emissive: Option<Texture>,
    /// `ka`.
    pub ambient: Option<Texture>,
    /// `kd`.
    pub diffuse: Option<Texture>,
    /// `ks`.
    pub specular: Option<Texture>,
    /// `ns`.
    pub shininess: Option<Texture>,
}

impl Maps {
    /// The slot names, in `slots()` order.
    pub const NAMES: [&'static str; 5] =
        ["emissive", "ambient", "diffuse", "specular", "shininess"];

    /// Every slot, in the order `emissive, ambient, diffuse, specular, shininess`.
    #[inline]
    pub fn slots(&self) -> [Option<&Texture>; 5] {
        [
            self.emissive.as_ref(),
            self.ambient.as_ref(),
            self.diffuse.as_ref(),
            self.specular.as_ref(),
            self.shininess.as_ref(),
        ]
    }

    /// The textures present.
    pub fn iter(&self) -> impl Iterator<Item = &Texture> {
        self.slots().into_iter().flatten()
    }

    /// True when no coefficient is textured.
    pub fn is_empty(&self) -> bool {
        self.iter().next().is_none()
    }

    /// The names of the textured slots.
    pub fn names(&self) -> Vec<&'static str> {
        Self::NAMES
            .iter()
            .zip(self.slots())
            .filter(|(_, t)| t.is_some())
            .map(|(n, _)| *n)
            .collect()
    }
}

/// The model as a BRDF: `f_r(w_in -> w_out) = [kd (N.L) + ks spec^ns] / (N.L)` with `L = w_in`,
/// `V = w_out` (`shade::model::light_term` for a unit light); zero when either direction is on
/// or below the surface.
pub fn brdf(m: &Material, w_in: Vec3A, w_out: Vec3A, n: Vec3A) -> Vec3A {
    let n_dot_l = n.dot(w_in);
    if n_dot_l <= 0.0 || n.dot(w_out) <= 0.0 {
        return Vec3A::ZERO;
    }
    let at = ShadingPoint {
        point: Vec3A::ZERO,
        normal: n,
        geometric: n,
        to_eye: w_out,
    };
    let unit = Reach {
        to_light: w_in,
        intensity: Vec3A::ONE,
        distance: f32::INFINITY,
        valid: true,
    };
    match model::light_term(true, false, &at, &m.coefficients(), &unit, &mut Unshadowed) {
        // Grazing light (N.L near the smallest float) saturates instead of overflowing to inf.
        Some(t) => (t.sum() / n_dot_l).min(Vec3A::splat(f32::MAX)),
        None => Vec3A::ZERO,
    }
}

/// No shadows: every lit lane stays lit.
struct Unshadowed;

impl Occluder<Vec3A> for Unshadowed {
    fn unoccluded(&mut self, _: &ShadingPoint<Vec3A>, _: &Reach<Vec3A>, lit: u32) -> u32 {
        lit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat(model: SpecularModel) -> Material {
        Material {
            diffuse: Vec3A::splat(0.5),
            specular: Vec3A::splat(0.25),
            shininess: 2.0,
            model,
            ..Material::default()
        }
    }

    #[test]
    fn brdf_is_zero_below_the_surface() {
        let m = mat(SpecularModel::Blinn);
        assert_eq!(brdf(&m, -Vec3A::Z, Vec3A::Z, Vec3A::Z), Vec3A::ZERO);
        assert_eq!(brdf(&m, Vec3A::Z, -Vec3A::Z, Vec3A::Z), Vec3A::ZERO);
        assert!(brdf(&m, Vec3A::Z, Vec3A::Z, Vec3A::Z).x > 0.5);
    }
}
