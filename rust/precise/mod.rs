//! `precision="f64"`: the exact reference mode, every step of a render in double precision.
//!
//! The fast path stores triangles, lights and materials in f32; this mode measures what that
//! costs in accuracy (`pt.accuracy_report`). `geometry.rs` holds the f64 triangles and BVH;
//! this file the f64 plan (camera `ImagePlane`, lights and materials as the user gave them, placed
//! by `scene::place::place_f64`) and the render loop: rows in parallel, the fast path's sample
//! positions, and shading by the one model, `shade::model` over f64, with its f64 guards. The
//! two paths differ only by rounding. Per-term outputs and adaptive sampling are not part of
//! this mode.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use glam::DVec3;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::num::real::{Vector, V3};
use crate::render::plan::{Outputs, Spectral};
use crate::render::sample::{self, Sampler};
use crate::render::Progress;
use crate::scene::camera::ImagePlane;
use crate::scene::material::{Material, VARIED_KA};
use crate::shade::model::{self, lobe, Coefficients, Lobes, Occluder, Reach, ShadingPoint};
use crate::shade::point::Surface;
use crate::shade::varying::{self, At, Resolved, Varying};

mod geometry;

pub use geometry::PreciseGeometry;
use geometry::{Hit64, Ray64};

/// A material in f64 (as the user gave it).
#[derive(Clone, Copy, Debug)]
pub struct MaterialF64 {
    /// `ke`.
    pub emissive: DVec3,
    /// `ka`.
    pub ambient: DVec3,
    /// `kd`.
    pub diffuse: DVec3,
    /// `ks`.
    pub specular: DVec3,
    /// `ns`.
    pub shininess: f64,
    /// Phong `(R.V)^ns` instead of Blinn `(N.H)^ns`.
    pub phong: bool,
    /// `kr`.
    pub reflectivity: DVec3,
    /// Lobes beyond Blinn-Phong's (Oren-Nayar, Gooch, GGX), if any.
    pub lobes: Option<Lobes<V3<f64>>>,
    /// The material's row of a spectral render's pairs (its instance).
    pub row: u32,
    /// In a spectral render, which colours come from a texture or vertex colours
    /// (`Material::varied`).
    pub varied: u8,
}

/// A light in f64 render space (validated by the fast path's `Light` constructors first).
#[derive(Clone, Copy, Debug)]
pub enum LightF64 {
    /// `Ia` contribution.
    Ambient {
        /// Intensity.
        intensity: DVec3,
    },
    /// Light from `-to_light` at infinity.
    Directional {
        /// Unit vector toward the light.
        to_light: DVec3,
        /// Intensity.
        intensity: DVec3,
        /// Trace occlusion rays.
        shadows: bool,
    },
    /// Point or spot light (`cos_cutoff` -1 and `exponent` 0 for a point light).
    Local {
        /// Render-space position.
        position: DVec3,
        /// Unit spot axis (the way light travels).
        axis: DVec3,
        /// Intensity.
        intensity: DVec3,
        /// Render-space `(a, b, c)`.
        attenuation: DVec3,
        /// Cosine of the cutoff angle.
        cos_cutoff: f64,
        /// Spot exponent.
        exponent: f64,
        /// Is a spot light.
        spot: bool,
        /// Trace occlusion rays.
        shadows: bool,
    },
}

/// Everything a double-precision render needs besides the geometry.
pub struct PrecisePlan {
    /// Requested outputs (no per-term outputs).
    pub outputs: Outputs,
    /// The camera in render space (the fast path's basis, unrounded).
    pub camera: ImagePlane,
    /// Samples per pixel, their placement and seed.
    pub spp: u32,
    /// Sample placement.
    pub sampler: Sampler,
    /// Seed.
    pub seed: u64,
    /// Mirror bounces.
    pub max_depth: u32,
    /// Lights in scene order.
    pub lights: Vec<LightF64>,
    /// Material per instance.
    pub materials: Vec<MaterialF64>,
    /// What varies over each instance's surface (the fast path's `Plan::varying`).
    pub varying: Vec<Option<Varying>>,
    /// A camera sample's ray cone (`Plan::cone`).
    pub cone: (f64, f64),
    /// World position of render space's origin and the render-space length of a world unit.
    pub world: (DVec3, f64),
    /// Background colour.
    pub background: DVec3,
    /// A spectral render's colours (the fast path's `Plan::spectral`; `None`: RGB). Its table
    /// is f32, as the package computes it; geometry and shading stay f64.
    pub spectral: Option<Arc<Spectral>>,
}

/// Outputs of a double-precision render (unrequested ones empty).
#[derive(Debug, Default)]
pub struct PreciseFrame {
    /// `3 W H` linear RGB.
    pub color: Vec<f64>,
    /// `W H` world distances, infinite on a miss.
    pub depth: Vec<f64>,
    /// `3 W H` unit shading normals, zero on a miss.
    pub normal: Vec<f64>,
    /// `W H` instance ids, -1 on a miss.
    pub instance_id: Vec<i32>,
    /// `W H` face indices, -1 on a miss.
    pub primitive_id: Vec<i32>,
    /// `2 W H` texture coordinates, NaN on a miss or a mesh without them.
    pub uv: Vec<f64>,
    /// `3 W H` albedo (`kd` after textures and vertex colours), background on a miss.
    pub albedo: Vec<f64>,
    /// `W H` planar depths (along the viewing axis), inf on a miss.
    pub depth_z: Vec<f64>,
    /// `3 W H` world points, NaN on a miss.
    pub position: Vec<f64>,
    /// `W H` shares of the colour samples that hit.
    pub alpha: Vec<f64>,
    /// `W H` samples per pixel.
    pub sample_count: Vec<i32>,
    /// Camera, shadow and reflection rays traced.
    pub rays: [u64; 3],
}

/// Per-thread counts of shadow and reflection rays.
#[derive(Default)]
struct Counts {
    shadow: u64,
    reflection: u64,
}

impl PreciseGeometry {
    /// Resolves a hit into a shading point (`model::shading_point`, the fast path's rule).
    fn surface(&self, ray: &Ray64, hit: &Hit64) -> Surface<V3<f64>> {
        let tri = self.tris[hit.slot].map(V3::from);
        let (instance, face) = self.locate(self.ids[hit.slot]);
        let smooth = self.normals[instance].as_ref().map(|ns| {
            let f = self.meshes[instance].faces[face];
            (f.map(|i| V3::from(ns[i as usize])), true)
        });
        Surface {
            at: model::shading_point(tri, hit.u, hit.v, ray.dir.into(), smooth),
            instance,
            face,
        }
    }
}

/// Moves `p` off its surface along `n`: 2^-32 of the render space's unit radius (about 250x the
/// f64 rounding of a hit point there; the fast path's f32 offset is the same idea at 2^-16).
fn offset(p: DVec3, n: DVec3) -> DVec3 {
    p + n * (p.abs().max_element().max(1.0) * (1.0 / 4_294_967_296.0))
}

/// What `point` receives from `light` (`None` for ambient lights), and whether the light casts
/// shadows: `model::reach` for the f64 light descriptions.
fn reach(light: &LightF64, point: V3<f64>) -> Option<(Reach<V3<f64>>, bool)> {
    match *light {
        LightF64::Ambient { .. } => None,
        LightF64::Directional {
            to_light,
            intensity,
            shadows,
        } => Some((
            Reach {
                to_light: to_light.into(),
                intensity: intensity.into(),
                falloff: 1.0,
                distance: f64::INFINITY,
                valid: true,
            },
            shadows,
        )),
        LightF64::Local {
            position,
            axis,
            intensity,
            attenuation,
            cos_cutoff,
            exponent,
            spot,
            shadows,
        } => {
            let (to_light, r, mut f, mut valid) =
                model::toward(position.into(), point, attenuation.to_array(), true);
            if spot {
                let (fspot, inside) =
                    model::spot_falloff(to_light, axis.into(), cos_cutoff, exponent, valid);
                f *= fspot;
                valid = inside;
            }
            let intensity = V3::from(intensity).scale(f).min(f64::MAX);
            Some((
                Reach {
                    to_light,
                    intensity,
                    falloff: f,
                    distance: r,
                    valid,
                },
                shadows,
            ))
        }
    }
}

struct Shader<'a> {
    geometry: &'a PreciseGeometry,
    plan: &'a PrecisePlan,
    /// `Ia`, the sum of the ambient lights.
    ambient: V3<f64>,
}

/// Shadow queries in f64: one occlusion ray per lit point.
struct Shadows<'a> {
    geometry: &'a PreciseGeometry,
    counts: &'a mut Counts,
}

impl Occluder<V3<f64>> for Shadows<'_> {
    fn unoccluded(&mut self, p: &ShadingPoint<V3<f64>>, reach: &Reach<V3<f64>>, lit: u32) -> u32 {
        self.counts.shadow += 1;
        let (side, tmax) = model::shadow_ray(p.geometric, reach.to_light, reach.distance);
        let shadow = Ray64 {
            origin: offset(p.point.into(), side.into()),
            dir: reach.to_light.into(),
            tmax,
        };
        if self.geometry.occluded(&shadow) {
            0
        } else {
            lit
        }
    }
}

impl MaterialF64 {
    /// What `Spectral::pair_of` reads of the material: its row, what varies and the per-hit
    /// `kd` and `ks` (rounded to the table's f32).
    fn as_row(&self) -> Material {
        Material {
            diffuse: self.diffuse.as_vec3a(),
            specular: self.specular.as_vec3a(),
            row: self.row,
            varied: self.varied,
            ..Material::default()
        }
    }

    fn varied(&self, r: &Resolved) -> MaterialF64 {
        let a = DVec3::to_array;
        let ([ke, ka, kd, ks], ns) = r.apply(
            [
                a(&self.emissive),
                a(&self.ambient),
                a(&self.diffuse),
                a(&self.specular),
            ],
            self.shininess,
        );
        let d = DVec3::from_array;
        MaterialF64 {
            emissive: d(ke),
            ambient: d(ka),
            diffuse: d(kd),
            specular: d(ks),
            shininess: ns,
            ..*self
        }
    }
}

impl Shader<'_> {
    fn resolve(
        &self,
        s: &Surface<V3<f64>>,
        ray: &Ray64,
        hit: &Hit64,
        width: f64,
    ) -> Option<Resolved> {
        let v = self.plan.varying.get(s.instance)?.as_ref()?;
        let at = At {
            mesh: &self.geometry.meshes[s.instance],
            face: s.face,
            uv: (hit.u, hit.v),
            tri: self.geometry.tris[hit.slot],
            dir: ray.dir,
            width,
        };
        Some(varying::resolve(v, &at))
    }

    fn material(&self, s: &Surface<V3<f64>>, ray: &Ray64, hit: &Hit64, width: f64) -> MaterialF64 {
        let m = &self.plan.materials[s.instance];
        let Some(r) = self.resolve(s, ray, hit, width) else {
            return *m;
        };
        let mut v = m.varied(&r);
        // Spectral: as `shade::point` (`kd` and `ks` per hit through `Spectral::pair_of`).
        if let Some(sp) = self
            .plan
            .spectral
            .as_deref()
            .filter(|_| m.varied & VARIED_KA != 0)
        {
            v.ambient = Spectral::upsampled(v.ambient.as_vec3a(), &sp.ambient_bases).as_dvec3();
        }
        v
    }

    fn shade(
        &self,
        ray: &Ray64,
        hit: &Hit64,
        (depth, cone): (u32, f64),
        counts: &mut Counts,
    ) -> (DVec3, Surface<V3<f64>>) {
        let s = self.geometry.surface(ray, hit);
        let plan = self.plan;
        let width = cone + plan.cone.1 * hit.t;
        let m = &self.material(&s, ray, hit, width);
        let mut c = Coefficients {
            diffuse: m.diffuse.into(),
            specular: m.specular.into(),
            shininess: m.shininess,
            phong: u32::from(m.phong),
            glossy: u32::from(m.specular.max_element() > 0.0),
            lobes: m.lobes,
            paired: None,
        };
        let mut color = model::base(m.emissive.into(), m.ambient.into(), self.ambient);
        let mut shadows = Shadows {
            geometry: self.geometry,
            counts,
        };
        let row = plan.spectral.as_ref().map(|_| m.as_row());
        for (index, light) in plan.lights.iter().enumerate() {
            let Some((reach, cast)) = reach(light, s.at.point) else {
                continue;
            };
            if let (Some(sp), Some(row)) = (&plan.spectral, &row) {
                let [d, ks] = sp.pair_of(row, index);
                let w = sp.colors[index].as_dvec3();
                (c.diffuse, c.specular, c.paired) =
                    (d.as_dvec3().into(), ks.as_dvec3().into(), Some(w.into()));
            }
            // The reference shades with every lobe compiled in: its cost is not the point.
            let t = model::light_term::<{ lobe::ALL }, _, _, _>(
                true,
                cast,
                &s.at,
                &c,
                &reach,
                &mut shadows,
            );
            if let Some(t) = t {
                color = color.add(t.sum());
            }
        }
        let counts = shadows.counts;
        let mut color = model::saturate(color);
        if m.reflectivity.max_element() > 0.0 && plan.max_depth > 0 {
            let reflected = if depth < plan.max_depth {
                counts.reflection += 1;
                let mirror = Ray64 {
                    origin: offset(s.at.point.into(), s.at.geometric.into()),
                    dir: model::mirror_ray(&s.at).into(),
                    tmax: f64::INFINITY,
                };
                match self.geometry.closest_hit(&mirror) {
                    Some(h) => self.shade(&mirror, &h, (depth + 1, width), counts).0,
                    None => plan.background,
                }
            } else {
                plan.background
            };
            color = model::mirror_blend(color, reflected.into(), m.reflectivity.into());
        }
        (color.into(), s)
    }
}

/// Renders in double precision, rows in parallel on the current rayon pool;
/// `Err(Cancelled)` if `progress.cancel` was set.
pub fn render(
    geometry: &PreciseGeometry,
    plan: &PrecisePlan,
    progress: &Progress,
) -> Result<PreciseFrame> {
    let (w, h) = (plan.camera.width as usize, plan.camera.height as usize);
    let o = &plan.outputs;
    let take = |on: bool, len: usize| if on { len } else { 0 };
    let mut frame = PreciseFrame {
        color: vec![0.0; take(o.color, 3 * w * h)],
        depth: vec![f64::INFINITY; take(o.depth, w * h)],
        normal: vec![0.0; take(o.normal, 3 * w * h)],
        instance_id: vec![-1; take(o.instance_id, w * h)],
        primitive_id: vec![-1; take(o.primitive_id, w * h)],
        uv: vec![f64::NAN; take(o.uv, 2 * w * h)],
        depth_z: vec![f64::INFINITY; take(o.depth_z, w * h)],
        position: vec![f64::NAN; take(o.position, 3 * w * h)],
        alpha: vec![0.0; take(o.alpha, w * h)],
        albedo: plan.background.to_array().repeat(take(o.albedo, w * h)),
        sample_count: vec![plan.spp as i32; take(o.sample_count, w * h)],
        rays: [0; 3],
    };
    // Spectral: each material's `ambient` already holds its `ka Ia` (its ambient pairs).
    let ambient = match plan.spectral {
        Some(_) => V3([1.0; 3]),
        None => plan.lights.iter().fold(V3([0.0; 3]), |ia, l| match l {
            LightF64::Ambient { intensity } => ia.add((*intensity).into()),
            _ => ia,
        }),
    };
    let shader = Shader {
        geometry,
        plan,
        ambient,
    };
    let aux = o.any_auxiliary();
    let c = &plan.camera;
    let ray = |x: f64, y: f64| {
        let (origin, dir) = c.ray(x, y);
        Ray64 {
            origin,
            dir: V3::from(dir).normalize().into(),
            tmax: f64::INFINITY,
        }
    };
    let forward = c.forward;
    let rows: Vec<[u64; 3]> = (0..h)
        .into_par_iter()
        .map(|row| {
            let mut counts = Counts::default();
            let mut out = Vec::with_capacity(if o.color { 3 * w } else { 0 });
            let mut auxes = Vec::with_capacity(if aux { w } else { 0 });
            let mut alphas = Vec::with_capacity(if o.alpha { w } else { 0 });
            if progress.cancel.load(Ordering::Relaxed) {
                return ([0; 3], out, auxes, alphas);
            }
            for col in 0..w {
                if o.color || o.alpha {
                    let (mut sum, mut hits) = (DVec3::ZERO, 0u32);
                    for s in 0..plan.spp {
                        let p = sample::pattern(plan.seed, (row * w + col) as u64);
                        let (dx, dy) = sample::sampled_offset(plan.sampler, s, plan.spp, p);
                        let r = ray(col as f64 + f64::from(dx), row as f64 + f64::from(dy));
                        sum += match geometry.closest_hit(&r) {
                            Some(hit) => {
                                hits += 1;
                                shader.shade(&r, &hit, (0, plan.cone.0), &mut counts).0
                            }
                            None => plan.background,
                        };
                    }
                    if o.color {
                        out.extend((sum / f64::from(plan.spp)).to_array());
                    }
                    if o.alpha {
                        alphas.push(f64::from(hits) / f64::from(plan.spp));
                    }
                }
                if aux {
                    let r = ray(col as f64 + 0.5, row as f64 + 0.5);
                    auxes.push(geometry.closest_hit(&r).map(|hit| {
                        let s = geometry.surface(&r, &hit);
                        let width = plan.cone.0 + plan.cone.1 * hit.t;
                        let mesh = &geometry.meshes[s.instance];
                        let uv = varying::uv_at(mesh, s.face, (hit.u, hit.v));
                        let albedo = shader.material(&s, &r, &hit, width).diffuse;
                        (hit, s, uv, albedo)
                    }));
                }
            }
            progress.rows_done.fetch_add(1, Ordering::Relaxed);
            let sampled = o.color || o.alpha;
            let camera = u64::from(sampled) * w as u64 * u64::from(plan.spp) + auxes.len() as u64;
            (
                [camera, counts.shadow, counts.reflection],
                out,
                auxes,
                alphas,
            )
        })
        .collect::<Vec<_>>()
        .into_iter()
        .enumerate()
        .map(|(row, (rays, out, auxes, alphas))| {
            if o.color && !out.is_empty() {
                frame.color[3 * row * w..3 * (row + 1) * w].copy_from_slice(&out);
            }
            if o.alpha && !alphas.is_empty() {
                frame.alpha[row * w..(row + 1) * w].copy_from_slice(&alphas);
            }
            for (col, found) in auxes.into_iter().enumerate() {
                let Some((hit, s, uv, albedo)) = found else {
                    continue;
                };
                let p = row * w + col;
                if o.depth {
                    frame.depth[p] = hit.t / geometry.scale;
                }
                if o.depth_z {
                    let along = ray(col as f64 + 0.5, row as f64 + 0.5)
                        .dir
                        .dot(forward)
                        .clamp(0.0, 1.0);
                    frame.depth_z[p] = hit.t / geometry.scale * along;
                }
                if o.position {
                    let (origin, scale) = plan.world;
                    let world = origin + DVec3::from(s.at.point) / scale;
                    frame.position[3 * p..3 * p + 3].copy_from_slice(&world.to_array());
                }
                if o.normal {
                    frame.normal[3 * p..3 * p + 3].copy_from_slice(&s.at.normal.0);
                }
                if o.instance_id {
                    frame.instance_id[p] = s.instance as i32;
                }
                if o.primitive_id {
                    frame.primitive_id[p] = s.face as i32;
                }
                if let (true, Some(uv)) = (o.uv, uv) {
                    frame.uv[2 * p..2 * p + 2].copy_from_slice(&uv);
                }
                if o.albedo {
                    frame.albedo[3 * p..3 * p + 3].copy_from_slice(&albedo.to_array());
                }
            }
            rays
        })
        .collect();
    if progress.cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    for r in rows {
        for (total, n) in frame.rays.iter_mut().zip(r) {
            *total += n;
        }
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    #[test]
    fn lobe_power_guards_in_f64() {
        use crate::shade::model::lobe_power;
        assert_eq!(lobe_power(0.0, 0.0), 1.0);
        assert_eq!(lobe_power(-1e-7, 2.5), 0.0);
        assert_eq!(lobe_power(f64::NAN.max(0.3), 1.0), 0.3);
        assert_eq!(lobe_power(1e-200, 3.0), 0.0);
    }
}
