//! Coefficients that vary over a surface: textures and vertex colours, resolved at a shading
//! point once, for every path (the eight-lane kernels, the one-hit path of per-term outputs and
//! mirrors, the f64 reference), which then shade with the resolved constants.
//!
//! At a hit with barycentrics `(u, v)` on a face with per-vertex texture coordinates `t_i` and
//! colours `c_i`, the point's `uv = (1 - u - v) t_0 + u t_1 + v t_2` and colour likewise. Each
//! map of the material (`Maps`) then replaces its constant by `texture(uv) * scale`, and the
//! vertex colour multiplies `kd` (textured or not). A mesh without texture coordinates samples
//! its maps at uv (0, 0) (OpenGL's default texture coordinate).
//!
//! Trilinear filtering needs the pixel's footprint on the surface: a ray cone (Akenine-Moller
//! et al., Ray Tracing Gems ch. 20, 2019), whose width at distance `t` is `cone.0 + cone.1 t`
//! for a camera ray (`Plan::cone`: `spread * t` for a perspective camera, a pixel for an
//! orthographic one) and grows on along a mirror ray. In uv units its log2 is
//! `0.5 log2(t_a / p_a) + log2(width) - log2|N_g . d|`, with `t_a` and `p_a` the doubled uv and
//! render-space areas of the face; `Texture::sample` adds the texture's own size. All of it in
//! f64, so the f32 kernels and the f64 reference resolve the same values.

use glam::{DVec3, Vec3A};

use crate::scene::material::{Maps, Material, VARIED_KA, VARIED_KD, VARIED_KS};
use crate::scene::mesh::Mesh;

/// What a surface needs at a shading point beyond the hit: set per instance by `Plan`.
#[derive(Clone, Debug, Default)]
pub struct Varying {
    /// The material's textures.
    pub maps: Maps,
    /// Some map filters with mip levels (the ray cone is computed).
    pub footprint: bool,
    /// The mesh has vertex colours.
    pub colors: bool,
}

impl Varying {
    /// Which coefficients are known only per hit (`Material::varied`): `kd` with a diffuse map
    /// or vertex colours, `ks` and `ka` with their maps.
    pub fn varied(&self) -> u8 {
        let bit = |on: bool, b: u8| if on { b } else { 0 };
        bit(self.maps.diffuse.is_some() || self.colors, VARIED_KD)
            | bit(self.maps.specular.is_some(), VARIED_KS)
            | bit(self.maps.ambient.is_some(), VARIED_KA)
    }

    /// The varying part of an instance with `maps` on `mesh`; `None` when nothing varies (no
    /// map, no vertex colours), so that instance shades with its constants.
    pub fn of(maps: &Maps, mesh: &Mesh) -> Option<Varying> {
        if maps.is_empty() && mesh.colors.is_none() {
            return None;
        }
        Some(Varying {
            maps: maps.clone(),
            footprint: maps.iter().any(|t| t.needs_footprint()),
            colors: mesh.colors.is_some(),
        })
    }
}

/// A hit as `resolve` reads it: the instance's mesh and face, the barycentrics, the
/// render-space vertices, the unit ray direction and the ray cone's width at the hit.
#[derive(Clone, Copy, Debug)]
pub struct At<'a> {
    /// The instance's mesh (texture coordinates and colours).
    pub mesh: &'a Mesh,
    /// Face index in `mesh`.
    pub face: usize,
    /// Barycentrics `(u, v)` of the hit.
    pub uv: (f64, f64),
    /// The face's vertices in render space.
    pub tri: [DVec3; 3],
    /// Unit ray direction.
    pub dir: DVec3,
    /// Width of the ray cone at the hit (render-space length).
    pub width: f64,
}

/// What varies at a point: the interpolated texture coordinate (if the mesh has them), the
/// values of the maps, the vertex colour.
#[derive(Clone, Copy, Debug, Default)]
pub struct Resolved {
    /// `(u, v)` at the point; `None` when the mesh has no texture coordinates.
    pub uv: Option<[f64; 2]>,
    /// The maps' values `texture(uv) * scale` (shininess in channel 0), `None` where constant;
    /// in the order `emissive, ambient, diffuse, specular, shininess`.
    pub values: [Option<[f64; 3]>; 5],
    /// The vertex colour (multiplies `kd`).
    pub tint: Option<[f64; 3]>,
}

/// `(1 - u - v) a + u b + v c` per component.
#[inline(always)]
fn blend<const N: usize>([a, b, c]: [[f64; N]; 3], (u, v): (f64, f64)) -> [f64; N] {
    let w = 1.0 - u - v;
    std::array::from_fn(|i| w * a[i] + u * b[i] + v * c[i])
}

/// log2 of the ray cone's width in uv units at a hit on the face (see the module doc);
/// `-inf` on a face whose texture coordinates have no area (level 0), `+inf` at grazing view.
#[inline]
pub fn footprint(uvs: [[f64; 2]; 3], tri: [DVec3; 3], dir: DVec3, width: f64) -> f64 {
    let (e1, e2) = (
        [uvs[1][0] - uvs[0][0], uvs[1][1] - uvs[0][1]],
        [uvs[2][0] - uvs[0][0], uvs[2][1] - uvs[0][1]],
    );
    let t_a = (e1[0] * e2[1] - e1[1] * e2[0]).abs();
    let cross = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    let p_a = cross.length();
    // |N_g . d| = |cross . d| / p_a.
    let cos = cross.dot(dir).abs() / p_a;
    0.5 * (t_a / p_a).log2() + width.log2() - cos.log2()
}

/// The varying coefficients of `varying` at the hit `at`.
#[inline]
pub fn resolve(varying: &Varying, at: &At) -> Resolved {
    let mesh = at.mesh;
    let f = mesh.faces[at.face];
    let uvs = face_uvs(mesh, at.face);
    let uv = uvs.map(|t| blend(t, at.uv));
    let tint = mesh
        .colors
        .as_ref()
        .map(|c| blend(f.map(|i| c[i as usize].as_dvec3().to_array()), at.uv));
    let mut values = [None; 5];
    if !varying.maps.is_empty() {
        let lod = match uvs {
            Some(t) if varying.footprint => footprint(t, at.tri, at.dir, at.width),
            _ => f64::NEG_INFINITY,
        };
        let point = uv.unwrap_or([0.0, 0.0]);
        for (value, map) in values.iter_mut().zip(varying.maps.slots()) {
            *value = map.map(|t| t.sample(point, lod));
        }
    }
    Resolved { uv, values, tint }
}

/// The texture coordinates of a face's vertices, if the mesh has them.
#[inline(always)]
fn face_uvs(mesh: &Mesh, face: usize) -> Option<[[f64; 2]; 3]> {
    let f = mesh.faces[face];
    let t = mesh.uvs.as_ref()?;
    Some(f.map(|i| t[i as usize].as_dvec2().to_array()))
}

/// The texture coordinate at barycentrics `bary` of `mesh`'s face `face` (the `uv` output,
/// whether or not anything is textured); `None` for a mesh without them.
pub fn uv_at(mesh: &Mesh, face: usize, bary: (f64, f64)) -> Option<[f64; 2]> {
    face_uvs(mesh, face).map(|t| blend(t, bary))
}

/// The coefficient of one slot: the map's value where there is one, else the constant.
#[inline(always)]
fn pick(constant: [f64; 3], value: Option<[f64; 3]>) -> [f64; 3] {
    value.unwrap_or(constant)
}

impl Resolved {
    /// The material's `[ke, ka, kd, ks]` and `ns` with what varies put in: each map's value in
    /// place of its constant, `kd` times the vertex colour. In f64, for both precisions.
    #[inline]
    pub fn apply(&self, [ke, ka, kd, ks]: [[f64; 3]; 4], ns: f64) -> ([[f64; 3]; 4], f64) {
        let [e, a, d, s, n] = self.values;
        let mut kd = pick(kd, d);
        if let Some(c) = self.tint {
            kd = std::array::from_fn(|i| kd[i] * c[i]);
        }
        let ns = n.map_or(ns, |v| v[0]);
        ([pick(ke, e), pick(ka, a), kd, pick(ks, s)], ns)
    }

    /// `m` with what varies put in (`apply` in f64, each value rounded to f32 once and
    /// saturated at the largest f32: a texel times a huge `scale` is never inf).
    #[inline]
    pub fn material(&self, m: &Material) -> Material {
        let w = |v: Vec3A| v.to_array().map(f64::from);
        let ([ke, ka, kd, ks], ns) = self.apply(
            [w(m.emissive), w(m.ambient), w(m.diffuse), w(m.specular)],
            f64::from(m.shininess),
        );
        let max = f64::from(f32::MAX);
        let f = |v: [f64; 3]| Vec3A::from_array(v.map(|c| c.min(max) as f32));
        Material {
            emissive: f(ke),
            ambient: f(ka),
            diffuse: f(kd),
            specular: f(ks),
            shininess: ns.min(max) as f32,
            ..*m
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::scene::texture::{Filter, Image, Texture, Wrap};

    fn texture(value: [f32; 3], filter: Filter) -> Texture {
        Texture {
            image: Arc::new(Image::new(1, 1, 3, value.to_vec()).unwrap()),
            wrap: Wrap::Repeat,
            filter,
            scale: [2.0, 1.0, 1.0],
            uv_scale: [1.0, 1.0],
            uv_offset: [0.0, 0.0],
        }
    }

    /// A right triangle in z = 0 with legs 2, uvs over the unit square's lower half, and a
    /// red-green-blue vertex colour each.
    fn mesh() -> Mesh {
        let v = [0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0, 0.0];
        let uv = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
        let c = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        Mesh::new(&v, &[0, 1, 2], None)
            .unwrap()
            .with_attributes(Some(&uv), Some(&c))
            .unwrap()
    }

    fn at(mesh: &Mesh, dir: DVec3) -> At<'_> {
        At {
            mesh,
            face: 0,
            uv: (0.25, 0.5),
            tri: [DVec3::ZERO, DVec3::X * 2.0, DVec3::Y * 2.0],
            dir,
            width: 0.01,
        }
    }

    #[test]
    fn texture_coordinates_and_colours_interpolate_with_the_barycentrics() {
        let m = mesh();
        let v = Varying::of(&Maps::default(), &m).unwrap();
        let r = resolve(&v, &at(&m, -DVec3::Z));
        assert_eq!(r.uv, Some([0.25, 0.5]));
        assert_eq!(r.tint, Some([0.25, 0.25, 0.5]));
        assert_eq!(r.values, [None; 5]);
        // No maps and no colours: nothing varies.
        let plain = Mesh::new(&[0.0; 9], &[0, 1, 2], None).unwrap();
        assert!(Varying::of(&Maps::default(), &plain).is_none());
    }

    #[test]
    fn maps_replace_constants_and_colours_tint_kd() {
        let m = mesh();
        let maps = Maps {
            diffuse: Some(texture([0.5, 0.5, 0.5], Filter::Bilinear)),
            ..Maps::default()
        };
        let v = Varying::of(&maps, &m).unwrap();
        assert!(!v.footprint);
        let r = resolve(&v, &at(&m, -DVec3::Z));
        assert_eq!(r.values[2], Some([1.0, 0.5, 0.5]));
        let constants = [[0.1; 3], [0.2; 3], [0.7; 3], [0.3; 3]];
        let ([ke, ka, kd, ks], ns) = r.apply(constants, 8.0);
        assert_eq!((ke, ka, ks, ns), ([0.1; 3], [0.2; 3], [0.3; 3], 8.0));
        assert_eq!(kd, [0.25, 0.125, 0.25]);
        let trilinear = Maps {
            specular: Some(texture([1.0; 3], Filter::Trilinear)),
            ..Maps::default()
        };
        assert!(Varying::of(&trilinear, &m).unwrap().footprint);
    }

    #[test]
    fn the_footprint_follows_the_ray_cone() {
        let uvs = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let tri = [DVec3::ZERO, DVec3::X * 2.0, DVec3::Y * 2.0];
        // uv area / world area = 1/4: a world width of 0.01 is 0.005 in uv, seen head on.
        let head_on = footprint(uvs, tri, -DVec3::Z, 0.01);
        assert!((head_on - 0.005f64.log2()).abs() < 1e-12, "{head_on}");
        // At 60 degrees from the normal the footprint is twice as wide: one level up.
        let d = DVec3::new(0.0, 3f64.sqrt() / 2.0, -0.5);
        assert!((footprint(uvs, tri, d, 0.01) - head_on - 1.0).abs() < 1e-12);
        assert_eq!(
            footprint([[0.0; 2]; 3], tri, -DVec3::Z, 0.01),
            f64::NEG_INFINITY
        );
    }
}
