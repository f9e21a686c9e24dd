//! Shading one hit at a time: the kernels with per-term outputs (their mirror rays recurse one
//! ray at a time), and the shading points the auxiliary outputs read. Colour-only kernels with
//! mirrors shade in batches and trace each bounce of a tile together (`render/tile.rs`).
//!
//! The sum is `model.rs`'s, in f32; `batch.rs` runs the same formulas eight hits at a time for
//! every other kernel. Per-term outputs split the sum into its parts (emissive, ambient,
//! diffuse, specular, reflected, one per light), weighted so the parts add up to the colour.

use glam::Vec3A;
use obvhs::ray::Ray;

use crate::accel::geometry::Geometry;
use crate::accel::triangle::{new_ray, offset_origin, Hit};
use crate::num::simd::Simd;
use crate::render::lights::{Each, LightTree, Region, Selection};
use crate::render::plan::{
    Plan, Spectral, TERM_AMBIENT, TERM_DIFFUSE, TERM_EMISSIVE, TERM_LIGHT0, TERM_REFLECTED,
    TERM_SPECULAR,
};
use crate::scene::light::Light;
use crate::scene::material::{Material, SpecularModel, VARIED_KA};
use crate::shade::kernel::Kernel;
use crate::shade::model::{self, Coefficients, Occluder, Reach, ShadingPoint};
use crate::shade::varying::{self, At, Resolved};

/// A shading point and the face it lies on (`Vec3A` here; `V3<f64>` in `precise/`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Surface<V = Vec3A> {
    /// Position, normals and `V` in render space.
    pub(crate) at: ShadingPoint<V>,
    /// Instance index.
    pub(crate) instance: usize,
    /// Face index within the instance's mesh.
    pub(crate) face: usize,
}

impl Surface {
    /// The unit shading normal.
    #[inline(always)]
    pub(crate) fn normal(&self) -> Vec3A {
        self.at.normal
    }
}

/// Resolves a hit into a shading point (`model::shading_point`, two-sided).
#[inline(always)]
pub(crate) fn surface<K: Kernel>(k: K, geometry: &Geometry, ray: &Ray, hit: &Hit) -> Surface {
    let tri = geometry.vertices(hit);
    let (instance, face) = geometry.locate(hit.triangle);
    let smooth = if k.smooth() {
        geometry.vertex_normals(instance, face).map(|ns| (ns, true))
    } else {
        None
    };
    Surface {
        at: model::shading_point(tri, hit.u, hit.v, ray.direction, smooth),
        instance,
        face,
    }
}

/// The mirror ray of a shading point (`model::mirror_ray`), leaving the surface on the
/// viewer's side.
#[inline(always)]
pub(crate) fn mirror_ray(at: &ShadingPoint<Vec3A>) -> Ray {
    new_ray(
        offset_origin(at.point, at.geometric),
        model::mirror_ray(at),
        0.0,
        f32::INFINITY,
    )
}

/// A hit as texture lookups read it: the instance and face, the face's render-space vertices,
/// the barycentrics, the unit ray direction and the ray cone's width at the hit.
#[derive(Clone, Copy)]
pub(crate) struct HitOn<'a> {
    pub(crate) instance: usize,
    pub(crate) face: usize,
    pub(crate) tri: &'a [Vec3A; 3],
    pub(crate) bary: (f32, f32),
    pub(crate) dir: Vec3A,
    pub(crate) width: f32,
}

/// What shading counts per band: secondary rays and the lights selected per tile pass; and
/// the selections of mirror hits, one per bounce, kept to reuse.
#[derive(Default)]
pub(crate) struct Secondary {
    /// Occlusion rays traced.
    pub(crate) shadow: u64,
    /// Mirror rays traced.
    pub(crate) reflection: u64,
    /// Tile passes that selected their lights, and the lights they selected in all.
    pub(crate) selections: u64,
    pub(crate) selected: u64,
    /// The largest bound of what the light cutoff skipped at one tile pass or mirror hit.
    pub(crate) cutoff_bound: f32,
    /// Each bounce's selection (`Ctx::mirror`).
    bounces: Vec<Selection>,
}

/// A hit ready to shade: its shading point, its material there, and the width of its ray's
/// cone at the hit.
#[derive(Clone, Copy)]
pub(crate) struct Prepared {
    pub(crate) surf: Surface,
    pub(crate) material: Material,
    pub(crate) width: f32,
}

impl Prepared {
    /// Its material's `kd` and `ks`, as a light's `Region` takes them.
    pub(crate) fn lobes(&self) -> (Vec3A, Vec3A) {
        (self.material.diffuse, self.material.specular)
    }

    /// Its material's `ns` and whether its lobe is Phong's.
    /// Adds the hit to `region` (lobes beyond Blinn-Phong's through `Material::bounds`).
    pub(crate) fn bound(&self, region: &mut Region) {
        let point = self.surf.at.point;
        if self.material.extended() {
            region.add_bounded(point, self.material.bounds());
        } else {
            region.add(point, self.lobes(), self.lobe());
        }
    }

    pub(crate) fn lobe(&self) -> (f32, bool) {
        let m = &self.material;
        (m.shininess, m.model == SpecularModel::Phong)
    }
}

/// Everything shading reads, bundled so the recursion passes one reference.
pub(crate) struct Ctx<'a, K: Kernel> {
    /// The kernel's effects.
    pub(crate) k: K,
    /// The traced scene.
    pub(crate) geometry: &'a Geometry,
    /// Lights, materials and options.
    pub(crate) plan: &'a Plan,
    /// The compiled copy of the eight-lane code.
    pub(crate) simd: Simd,
    /// The tree the tiles select their lights from, built once per render.
    pub(crate) lights: &'a LightTree,
}

/// Shadow queries of the one-hit path: one occlusion ray per lit point.
struct Shadows<'a, 'c, K: Kernel> {
    ctx: &'a Ctx<'c, K>,
    counts: &'a mut Secondary,
}

impl<K: Kernel> Occluder<Vec3A> for Shadows<'_, '_, K> {
    #[inline(always)]
    fn unoccluded(&mut self, p: &ShadingPoint<Vec3A>, reach: &Reach<Vec3A>, lit: u32) -> u32 {
        let blocked = self.ctx.occluded(
            p.point,
            p.geometric,
            reach.to_light,
            reach.distance,
            self.counts,
        );
        if blocked {
            0
        } else {
            lit
        }
    }
}

impl<K: Kernel> Ctx<'_, K> {
    /// What varies at the hit `h` (`varying::resolve`), if the kernel resolves textures and
    /// the instance has any.
    #[inline(always)]
    pub(crate) fn resolve(&self, h: &HitOn) -> Option<Resolved> {
        if !self.k.varying() {
            return None;
        }
        let v = self.plan.varying_of(h.instance)?;
        let at = At {
            mesh: self.geometry.mesh(h.instance),
            face: h.face,
            uv: (f64::from(h.bary.0), f64::from(h.bary.1)),
            tri: h.tri.map(|p| p.as_dvec3()),
            dir: h.dir.as_dvec3(),
            width: f64::from(h.width),
        };
        Some(varying::resolve(v, &at))
    }

    /// The material at the hit `h`: the instance's, with what varies there put in.
    #[inline(always)]
    pub(crate) fn material(&self, h: &HitOn) -> Material {
        let m = &self.plan.materials[h.instance];
        match self.resolve(h) {
            Some(r) => {
                let mut v = r.material(m);
                // Spectral: `kd` and `ks` known per hit are upsampled (Smits) under each light
                // (`Spectral::pair_of`), `ka Ia` here at once, over the ambient lights.
                if let Some(sp) = self
                    .plan
                    .spectral
                    .as_deref()
                    .filter(|_| m.varied & VARIED_KA != 0)
                {
                    v.ambient = Spectral::upsampled(v.ambient, &sp.ambient_bases);
                }
                v
            }
            None => *m,
        }
    }

    /// True when something lies between `point` and the light at `distance` along `to_light`
    /// (any hit, early exit); counts the ray.
    #[inline(always)]
    pub(crate) fn occluded(
        &self,
        point: Vec3A,
        geometric: Vec3A,
        to_light: Vec3A,
        distance: f32,
        counts: &mut Secondary,
    ) -> bool {
        counts.shadow += 1;
        self.geometry
            .occluded(&self.shadow_ray(point, geometric, to_light, distance))
    }

    /// The occlusion ray from `point` (geometric normal `geometric`, facing the viewer) toward
    /// a light at `distance` along `to_light`: from the offset origin on the light's side, ending
    /// short of the light.
    #[inline(always)]
    pub(crate) fn shadow_ray(
        &self,
        point: Vec3A,
        geometric: Vec3A,
        to_light: Vec3A,
        distance: f32,
    ) -> Ray {
        occlusion_ray(point, geometric, to_light, distance)
    }

    /// The lights that can light some hit of `region` (all of them for benchmarks of the
    /// baseline, `Plan::cull_lights` false), into `out`; counts a tile pass.
    pub(crate) fn select(&self, region: &Region, out: &mut Selection, counts: &mut Secondary) {
        self.select_for(region, out, counts);
        counts.selections += 1;
        counts.selected += out.lights.len() as u64;
    }

    /// `select` without counting a tile pass (mirror hits).
    pub(crate) fn select_for(&self, region: &Region, out: &mut Selection, counts: &mut Secondary) {
        let plan = self.plan;
        if plan.cull_lights {
            self.lights.select(
                &plan.lights,
                region,
                plan.light_cutoff,
                self.k.typed_lights(),
                out,
            );
            counts.cutoff_bound = counts.cutoff_bound.max(out.bound);
        } else {
            self.lights.every(self.k.typed_lights(), out);
        }
    }

    /// A hit's shading point and its material; `cone` is the width of the ray's cone at its
    /// origin (0 for a camera ray).
    #[inline(always)]
    pub(crate) fn prepare(&self, ray: &Ray, hit: &Hit, cone: f32) -> Prepared {
        let s = surface(self.k, self.geometry, ray, hit);
        let plan = self.plan;
        let width = cone + plan.cone.1 * hit.t;
        let material = if self.k.varying() {
            self.material(&HitOn {
                instance: s.instance,
                face: s.face,
                tri: &self.geometry.vertices(hit),
                bary: (hit.u, hit.v),
                dir: ray.direction,
                width,
            })
        } else {
            plan.materials[s.instance]
        };
        Prepared {
            surf: s,
            material,
            width,
        }
    }

    /// Radiance toward the viewer at a prepared hit, summed over `lights` (indices into
    /// `Plan::lights`, in summation order); `terms` (when the kernel accumulates them) gets each
    /// term's share, weighted so the terms sum to the returned colour.
    pub(crate) fn shade(
        &self,
        hit: &Prepared,
        depth: u32,
        lights: &[u32],
        terms: &mut [Vec3A],
        counts: &mut Secondary,
    ) -> Vec3A {
        let (s, m, width) = (&hit.surf, &hit.material, hit.width);
        let plan = self.plan;
        let mut c = m.coefficients();
        if !self.k.varying() {
            c.lobes = None;
        }
        let spectral = plan.spectral.as_deref().filter(|_| self.k.varying());
        let mut color = model::base(m.emissive, m.ambient, plan.ambient);
        // Reflection rays shade with an empty `terms`: only the camera ray's hit splits terms.
        let track = self.k.terms() && !terms.is_empty();
        if track {
            terms[TERM_EMISSIVE] += m.emissive;
            terms[TERM_AMBIENT] += m.ambient * plan.ambient;
            for a in &plan.ambients {
                if let Light::Ambient { intensity } = a.light {
                    terms[TERM_LIGHT0 + a.index] += match spectral {
                        Some(sp) if m.varied & VARIED_KA != 0 => {
                            m.ambient * sp.ambient_share[a.index]
                        }
                        Some(sp) => sp.pair(m.row, a.index)[0],
                        None => m.ambient * intensity,
                    };
                }
            }
        }
        let mut shadows = Shadows { ctx: self, counts };
        // The light loop compiled for this hit's lobes (`model::with_lobes`; none in kernels
        // that do not resolve coefficients per hit).
        let set = if self.k.varying() {
            model::lobe_set(&c.lobes)
        } else {
            0
        };
        color = model::with_lobes!(set, M => {
            let tracked = if track { Some(&mut *terms) } else { None };
            self.sum_lights::<M>((s, m, c), spectral, lights, (color, tracked), &mut shadows)
        });
        let counts = shadows.counts;
        let mut color = model::saturate(color);
        // Mirror reflection: I = (1 - kr) I_local + kr I_reflected; past max_depth the
        // reflected ray counts as escaped (background).
        if self.k.reflections() && m.reflects() {
            let reflected = if depth < plan.max_depth {
                self.mirror(s, (depth, width), counts)
            } else {
                plan.background
            };
            let kr = m.reflectivity;
            if track {
                for t in terms.iter_mut() {
                    *t *= Vec3A::ONE - kr;
                }
                terms[TERM_REFLECTED] += kr * reflected;
            }
            color = model::mirror_blend(color, reflected, kr);
        }
        color
    }

    /// `color` plus the hit's terms of `lights`, compiled with the lobe set `M`; `terms`, if
    /// given, gets each term's share.
    // Not inlined in debug builds: eight inlined copies of the loop, whose stack slots an
    // unoptimised build does not share, overflow a worker's stack. (Optimised builds inline it,
    // so the loop keeps the kernel's target features.)
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn sum_lights<const M: u8>(
        &self,
        (s, m, mut c): (&Surface, &Material, Coefficients<Vec3A>),
        spectral: Option<&Spectral>,
        lights: &[u32],
        (mut color, mut terms): (Vec3A, Option<&mut [Vec3A]>),
        shadows: &mut Shadows<'_, '_, K>,
    ) -> Vec3A {
        let plan = self.plan;
        for &i in lights {
            let l = &plan.lights[i as usize];
            let Some(reach) = model::reach(&l.light, s.at.point, true) else {
                continue;
            };
            let cast = self.k.shadows() && l.cast_shadows;
            let spec = self.k.specular();
            if let Some(sp) = spectral {
                let [d, ks] = sp.pair_of(m, l.index);
                (c.diffuse, c.specular, c.paired) = (d, ks, Some(sp.colors[l.index]));
            }
            let Some(t) = model::light_term::<M, _, _, _>(spec, cast, &s.at, &c, &reach, shadows)
            else {
                continue;
            };
            let sum = t.sum();
            color += sum;
            if let Some(terms) = terms.as_deref_mut() {
                terms[TERM_DIFFUSE] += t.diffuse;
                terms[TERM_SPECULAR] += t.specular.unwrap_or(Vec3A::ZERO);
                terms[TERM_LIGHT0 + l.index] += sum;
            }
        }
        color
    }

    /// Traces the mirror ray and shades what it sees (background on a miss); its cone starts
    /// `width` wide (a flat mirror's: curvature is not followed).
    fn mirror(&self, s: &Surface, (depth, width): (u32, f32), counts: &mut Secondary) -> Vec3A {
        counts.reflection += 1;
        let ray = mirror_ray(&s.at);
        let Some(hit) = self.geometry.closest_hit(&ray) else {
            return self.plan.background;
        };
        let hit = self.prepare(&ray, &hit, width);
        // The mirror hit's own lights: a region of one point.
        let mut region = Region::empty(self.plan.light_cutoff > 0.0);
        let at = &hit.surf.at;
        hit.bound(&mut region);
        region.cones(
            Each(std::iter::once(at.normal)),
            Each(std::iter::once(at.to_eye)),
        );
        let d = depth as usize;
        if counts.bounces.len() <= d {
            counts.bounces.resize_with(d + 1, Selection::default);
        }
        let mut lights = std::mem::take(&mut counts.bounces[d]);
        self.select_for(&region, &mut lights, counts);
        let color = self.shade(&hit, depth + 1, &lights.lights, &mut [], counts);
        counts.bounces[d] = lights;
        color
    }
}

/// `Ctx::shadow_ray` (it needs nothing of the context); `batch::RayLanes` makes eight at once.
#[inline(always)]
pub(crate) fn occlusion_ray(point: Vec3A, geometric: Vec3A, to_light: Vec3A, distance: f32) -> Ray {
    let (side, tmax) = model::shadow_ray(geometric, to_light, distance);
    new_ray(offset_origin(point, side), to_light, 0.0, tmax)
}
