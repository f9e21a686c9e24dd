//! Materials: the coefficients of the model (`ke ka kd ks ns kr`) and the lobes, validated.
//!
//! `brdf` evaluates the model (`shade::model`) for one unit light divided by `N.L`, so
//! `f_r cos(theta_in)` is what the renderer adds per unit of light. All directions are unit
//! vectors pointing away from the surface.

use glam::Vec3A;

use crate::error::{Error, Result};
use crate::scene::texture::Texture;
use crate::shade::model::{self, lobe, Coefficients, Lobes, Occluder, Reach, ShadingPoint};

/// Which specular lobe a material uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpecularModel {
    /// `(N.H)^ns` with the halfway vector `H = normalize(L + V)`.
    Blinn,
    /// `(R.V)^ns` with the mirror direction `R = 2 (N.L) N - L`.
    Phong,
    /// The GGX microfacet lobe `F D G / (4 (N.L)(N.V))` of `alpha = roughness` (`model::ggx`).
    Ggx,
}

/// `Material::row` of a material outside a spectral render.
pub const NO_ROW: u32 = u32::MAX;
/// `Material::varied`: `kd` is known only per hit (a texture, vertex colours).
pub const VARIED_KD: u8 = 1;
/// `Material::varied`: `ks` is known only per hit.
pub const VARIED_KS: u8 = 2;
/// `Material::varied`: `ka` is known only per hit (and `ambient` already holds `ka Ia`).
pub const VARIED_KA: u8 = 4;

/// Which diffuse lobe a material uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiffuseModel {
    /// `kd (N.L)`.
    Lambert,
    /// Oren-Nayar's rough diffuse surface of slope deviation `sigma` (`model::oren_nayar`).
    OrenNayar,
    /// Gooch's cool-to-warm tones (`model::light_term`), lit on both sides.
    Gooch,
}

/// Gooch et al. 1998's parameters: `k_cool = (0, 0, b) + alpha kd`, `k_warm = (y, y, 0) + beta kd`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gooch {
    /// Blue of the cool tone.
    pub b: f32,
    /// Yellow of the warm tone.
    pub y: f32,
    /// Share of `kd` in the cool tone.
    pub alpha: f32,
    /// Share of `kd` in the warm tone.
    pub beta: f32,
}

impl Default for Gooch {
    /// The paper's values: `b = y = 0.4`, `alpha = 0.2`, `beta = 0.6`.
    fn default() -> Self {
        Gooch {
            b: 0.4,
            y: 0.4,
            alpha: 0.2,
            beta: 0.6,
        }
    }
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
    /// The diffuse lobe.
    pub diffuse_model: DiffuseModel,
    /// GGX's `alpha`, in (0, 1] (read with `SpecularModel::Ggx`).
    pub roughness: f32,
    /// Oren-Nayar's `sigma` in radians, >= 0 (read with `DiffuseModel::OrenNayar`).
    pub sigma: f32,
    /// Gooch's parameters (read with `DiffuseModel::Gooch`).
    pub gooch: Gooch,
    /// The material's row of a spectral render's pairs (`render::plan::Spectral`): its
    /// instance; `NO_ROW` in RGB renders.
    pub row: u32,
    /// In a spectral render, which colours come from a texture or vertex colours (`VARIED_KD`,
    /// `VARIED_KS`, `VARIED_KA`; set per instance by `Plan::with_varying`): their pairs are
    /// upsampled per hit.
    pub varied: u8,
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
            diffuse_model: DiffuseModel::Lambert,
            roughness: 0.5,
            sigma: 0.0,
            gooch: Gooch::default(),
            row: NO_ROW,
            varied: 0,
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
        if self.model == SpecularModel::Ggx && !(self.roughness > 0.0 && self.roughness <= 1.0) {
            return Err(Error::value(
                "roughness",
                format!("must be in (0, 1], got {}", self.roughness),
            ));
        }
        if !(self.sigma.is_finite() && self.sigma >= 0.0) {
            return Err(Error::value(
                "sigma",
                format!("must be finite and >= 0 (radians), got {}", self.sigma),
            ));
        }
        let g = self.gooch;
        for (name, v) in [("b", g.b), ("y", g.y), ("alpha", g.alpha), ("beta", g.beta)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::value(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// True when a lobe beyond Blinn-Phong's is used (the kernels that resolve coefficients
    /// per hit shade it).
    pub fn extended(&self) -> bool {
        self.diffuse_model != DiffuseModel::Lambert || self.model == SpecularModel::Ggx
    }

    /// Oren-Nayar's `A` and `B` for `sigma`.
    pub fn oren_ab(&self) -> (f32, f32) {
        let s2 = self.sigma * self.sigma;
        (1.0 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09))
    }

    /// The lobes of `model::light_term` for one hit (`None` for Blinn-Phong's alone).
    pub fn lobes(&self) -> Option<Lobes<Vec3A>> {
        if !self.extended() {
            return None;
        }
        let g = self.gooch;
        Some(Lobes {
            oren: u32::from(self.diffuse_model == DiffuseModel::OrenNayar),
            gooch: u32::from(self.diffuse_model == DiffuseModel::Gooch),
            ggx: u32::from(self.model == SpecularModel::Ggx),
            oren_ab: self.oren_ab(),
            alpha: self.roughness,
            cool: Vec3A::new(0.0, 0.0, g.b),
            warm: Vec3A::new(g.y, g.y, 0.0),
            tone_kd: (g.alpha, g.beta),
        })
    }

    /// What bounds a light's term on this material for the light cutoff (`render::lights`):
    /// `kd` and `ks` as bounds of the diffuse and specular factors, `ns` and whether the lobe
    /// may not be bounded by the half-vector cone, and whether it is lit only on the front
    /// (`N.L > 0`; false for Gooch's, so lights behind the normals are not culled).
    pub fn bounds(&self) -> ((Vec3A, Vec3A), (f32, bool), bool) {
        if !self.extended() {
            return (
                (self.diffuse, self.specular),
                (self.shininess, self.model == SpecularModel::Phong),
                true,
            );
        }
        let kd = match self.diffuse_model {
            DiffuseModel::Lambert => self.diffuse,
            // (N.L)(A + B sin(a) tan(b) cos) <= A + B.
            DiffuseModel::OrenNayar => {
                let (a, b) = self.oren_ab();
                self.diffuse * (a + b).max(1.0)
            }
            DiffuseModel::Gooch => {
                let g = self.gooch;
                Vec3A::new(g.y, g.y, g.b) + self.diffuse * g.alpha.max(g.beta)
            }
        };
        let ks = match self.model {
            // F D G / (4 N.V) <= max(ks, 1) / (pi a^2) * 1/2 * 1/a.
            SpecularModel::Ggx => {
                let a = self.roughness.max(1e-12);
                let peak = 1.0 / (2.0 * std::f32::consts::PI * a * a * a);
                (self.specular.max(Vec3A::ONE) * peak).min(Vec3A::splat(f32::MAX))
            }
            _ => self.specular,
        };
        let ns = if self.model == SpecularModel::Ggx {
            0.0
        } else {
            self.shininess
        };
        (
            (kd, ks),
            (ns, self.model != SpecularModel::Blinn),
            self.diffuse_model != DiffuseModel::Gooch,
        )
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
            lobes: self.lobes(),
            paired: None,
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
/// `V = w_out` (`shade::model::light_term` for a unit light, with the material's lobes); zero
/// when either direction is on or below the surface (Gooch's tones light `N.L <= 0` too, which
/// no BRDF times `N.L` can say: there it is 0 as well).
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
        falloff: 1.0,
        distance: f32::INFINITY,
        valid: true,
    };
    let c = m.coefficients();
    match model::light_term::<{ lobe::ALL }, _, _, _>(true, false, &at, &c, &unit, &mut Unshadowed)
    {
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
