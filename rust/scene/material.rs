//! Materials and the pure Blinn-Phong / Phong terms.
//!
//! The local model per light (README "Conventions"):
//! `kd (N.L) + ks spec^ns` with `spec = N.H` (Blinn, `H = normalize(L + V)`) or `spec = R.V`
//! (Phong, `R = 2 (N.L) N - L`), both clamped at 0 before the power, and the whole term zero where
//! `N.L <= 0`. `brdf` returns the same term divided by `N.L`, so `f_r cos(theta_in)` is what the
//! renderer adds per unit of light. All directions are unit vectors pointing away from the surface.

use glam::Vec3A;

use crate::error::{Error, Result};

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

    /// True when the material mirrors any light (`kr > 0` in some channel).
    pub fn reflects(&self) -> bool {
        self.reflectivity.max_element() > 0.0
    }
}

/// `x^ns` for `x` clamped to `[0, 1]`; results below the smallest normal f32 become 0.
///
/// The clamp keeps `(-1e-7)^2.5` from being NaN; flushing subnormals keeps shininess 1e4 from
/// taking the slow subnormal path in the multiplications that follow. `0^0 = 1` (documented).
#[inline(always)]
pub fn lobe_power(x: f32, ns: f32) -> f32 {
    let p = x.clamp(0.0, 1.0).powf(ns);
    if p < f32::MIN_POSITIVE {
        0.0
    } else {
        p
    }
}

/// The specular cosine before the power: `N.H` (Blinn) or `R.V` (Phong), not yet clamped.
///
/// `L == -V` has no halfway vector; it returns 0 there (such a light is behind the surface
/// whenever the viewer is in front, so the term is masked anyway).
#[inline(always)]
pub fn specular_cosine(model: SpecularModel, n: Vec3A, l: Vec3A, v: Vec3A, n_dot_l: f32) -> f32 {
    match model {
        SpecularModel::Blinn => {
            // Half vector H = normalize(L + V); N.H = N.(L + V) / |L + V|.
            let h = l + v;
            let len2 = h.length_squared();
            if len2 > 1e-12 {
                n.dot(h) / len2.sqrt()
            } else {
                0.0
            }
        }
        SpecularModel::Phong => {
            // Mirror direction R = 2 (N.L) N - L.
            (2.0 * n_dot_l * n - l).dot(v)
        }
    }
}

/// The two reflected parts for one unit light: `(kd (N.L), ks spec^ns)`, zero where `N.L <= 0`.
#[inline(always)]
pub fn reflect(m: &Material, n: Vec3A, l: Vec3A, v: Vec3A) -> (Vec3A, Vec3A) {
    let n_dot_l = n.dot(l);
    if n_dot_l <= 0.0 {
        return (Vec3A::ZERO, Vec3A::ZERO);
    }
    let diffuse = m.diffuse * n_dot_l;
    let spec = lobe_power(specular_cosine(m.model, n, l, v, n_dot_l), m.shininess);
    (diffuse, m.specular * spec)
}

/// The model as a BRDF: `f_r(w_in -> w_out) = [kd (N.L) + ks spec^ns] / (N.L)` with `L = w_in`,
/// `V = w_out`; zero when either direction is on or below the surface.
pub fn brdf(m: &Material, w_in: Vec3A, w_out: Vec3A, n: Vec3A) -> Vec3A {
    let n_dot_l = n.dot(w_in);
    if n_dot_l <= 0.0 || n.dot(w_out) <= 0.0 {
        return Vec3A::ZERO;
    }
    let (d, s) = reflect(m, n, w_in, w_out);
    (d + s) / n_dot_l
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
    fn blinn_closed_form() {
        let n = Vec3A::Z;
        let l = Vec3A::new(1.0, 0.0, 1.0).normalize();
        let v = Vec3A::Z;
        let (d, s) = reflect(&mat(SpecularModel::Blinn), n, l, v);
        let ndl = std::f32::consts::FRAC_1_SQRT_2;
        // H bisects 0 and 45 degrees: N.H = cos(22.5 deg).
        let ndh = (std::f32::consts::PI / 8.0).cos();
        assert!((d.x - 0.5 * ndl).abs() < 1e-6);
        assert!((s.x - 0.25 * ndh * ndh).abs() < 1e-6);
    }

    #[test]
    fn phong_closed_form() {
        let n = Vec3A::Z;
        let l = Vec3A::new(1.0, 0.0, 1.0).normalize();
        let v = Vec3A::new(-1.0, 0.0, 1.0).normalize();
        // R is the mirror of L, which is exactly V.
        let (_, s) = reflect(&mat(SpecularModel::Phong), n, l, v);
        assert!((s.x - 0.25).abs() < 1e-6);
    }

    #[test]
    fn unlit_from_behind_and_guarded_powers() {
        let (d, s) = reflect(&mat(SpecularModel::Blinn), Vec3A::Z, -Vec3A::Z, Vec3A::Z);
        assert_eq!((d, s), (Vec3A::ZERO, Vec3A::ZERO));
        assert_eq!(lobe_power(-1e-7, 2.5), 0.0);
        assert_eq!(lobe_power(0.0, 0.0), 1.0);
        assert_eq!(lobe_power(0.5, 1e4), 0.0);
        assert_eq!(
            specular_cosine(SpecularModel::Blinn, Vec3A::Z, Vec3A::X, -Vec3A::X, 0.0),
            0.0
        );
    }

    #[test]
    fn brdf_is_zero_below_the_surface() {
        let m = mat(SpecularModel::Blinn);
        assert_eq!(brdf(&m, -Vec3A::Z, Vec3A::Z, Vec3A::Z), Vec3A::ZERO);
        assert_eq!(brdf(&m, Vec3A::Z, -Vec3A::Z, Vec3A::Z), Vec3A::ZERO);
        assert!(brdf(&m, Vec3A::Z, Vec3A::Z, Vec3A::Z).x > 0.5);
    }
}
