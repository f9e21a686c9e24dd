//! A tile's shadow rays traced together: shading records each batch's occlusion rays toward
//! each shadow-casting light, the rays toward one light are traced as packets
//! (`Geometry::occluded_many`: the answers of single rays), and a second shading pass reads
//! the answers back.
//!
//! Why record and replay rather than trace inside shading: a batch holds eight hits, and a
//! packet of eight shadow rays is too small to pay for its traversal; the tile's up to 64 hits
//! give rays that start close together and end at one light (or run along one direction), as
//! coherent as its camera rays. The recording pass shades too (its colours are dropped), so a
//! ray is made exactly where the replay asks for its answer: the same lanes, the same light,
//! the same ray (`Ctx::shadow_ray`), so the image is the one single rays give, bit for bit.

use glam::Vec3A;
use obvhs::ray::Ray;

use crate::accel::geometry::Geometry;
use crate::shade::batch::ShadowLanes;
use crate::shade::kernel::Kernel;
use crate::shade::point::{Ctx, Secondary};

/// The recorded shadow rays of one tile pass and, once traced, their answers.
#[derive(Default)]
pub(crate) struct TileShadows {
    /// Per light of the pass (its place in the pass's list of lights): the rays toward it, and
    /// the batch and lane each came from.
    rays: Vec<Vec<Ray>>,
    from: Vec<Vec<(u8, u8)>>,
    /// Per batch and light (`batch * lights + light`): the lanes whose ray is blocked.
    blocked: Vec<u32>,
    /// Scratch for one light's answers.
    answers: Vec<bool>,
}

impl TileShadows {
    /// Empties the record for a pass of `batches` batches over `lights` lights.
    pub(crate) fn clear(&mut self, batches: usize, lights: usize) {
        self.rays.resize_with(lights, Vec::new);
        self.from.resize_with(lights, Vec::new);
        for (rays, from) in self.rays.iter_mut().zip(&mut self.from) {
            rays.clear();
            from.clear();
        }
        self.blocked.clear();
        self.blocked.resize(batches * lights, 0);
    }

    /// Records the occlusion rays of the `lit` lanes of batch `batch` toward the pass's light
    /// `light`, and counts them.
    pub(crate) fn record<K: Kernel>(
        &mut self,
        ctx: &Ctx<K>,
        (batch, light): (usize, usize),
        lanes: &ShadowLanes,
        lit: u32,
        counts: &mut Secondary,
    ) {
        let mut rest = lit;
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let ray = match lanes.rays() {
                Some(rays) => rays.ray(lane),
                None => {
                    let (point, geometric, to_light, distance) = lanes.lane(lane);
                    ctx.shadow_ray(point, geometric, to_light, distance)
                }
            };
            self.rays[light].push(ray);
            self.from[light].push((batch as u8, lane as u8));
            counts.shadow += 1;
        }
    }

    /// Traces every recorded ray, each light's together; `position(light)` is where the pass's
    /// light `light` sits, for point and spot lights (their rays' shared end).
    pub(crate) fn trace(&mut self, geometry: &Geometry, position: impl Fn(usize) -> Option<Vec3A>) {
        let lights = self.rays.len();
        for (light, (rays, from)) in self.rays.iter().zip(&self.from).enumerate() {
            if rays.is_empty() {
                continue;
            }
            self.answers.clear();
            self.answers.resize(rays.len(), false);
            geometry.occluded_many(rays, position(light), &mut self.answers);
            for (&(batch, lane), &blocked) in from.iter().zip(&self.answers) {
                self.blocked[batch as usize * lights + light] |= u32::from(blocked) << lane;
            }
        }
    }

    /// Of the `lit` lanes of batch `batch`, those whose ray toward the pass's light `light`
    /// reaches it.
    #[inline(always)]
    pub(crate) fn unoccluded(&self, batch: usize, light: usize, lit: u32) -> u32 {
        lit & !self.blocked[batch * self.rays.len() + light]
    }
}
