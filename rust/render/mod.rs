//! The render loop: bands of 8 rows in parallel (rayon), 8x8 tiles within a band, each tile
//! traced and shaded together, then its film written.
//!
//! ```text
//!  render (kernel chosen for plan.effects)
//!   └ render_with: bands in parallel, one pass (or two: adaptive.rs)
//!      └ band.rs: tiles left to right; per tile its pass's samples, centre rays, film
//!         └ tile.rs: camera rays (lanes) -> trace (packet) -> shade (shade/) -> sums
//! ```
//! Above 1 spp colour is the box-filtered mean of the samples and the auxiliary outputs come
//! from one extra pixel-centre ray, traced only when they were requested. Everything the loop
//! reads was validated and fixed in `Plan` and `Geometry`; bands are disjoint, so the image
//! does not depend on the thread count. `render` picks a `Fixed` kernel compiled for exactly
//! the plan's effects (`shade/kernel.rs`); `render_with` takes any kernel (`General` is the
//! benchmark baseline of the specialisation).

mod adaptive;
mod band;
pub mod film;
pub mod lights;
#[cfg(test)]
mod lights_tests;
pub mod plan;
mod pool;
pub mod sample;
mod shadows;
mod stats;
mod tile;

use std::sync::atomic::Ordering;
use std::time::Instant;

use glam::Vec3A;
use rayon::prelude::*;

use crate::accel::geometry::Geometry;
use crate::error::{Error, Result};
use crate::render::adaptive::{refine_mask, Phase, PixelSum};
use crate::render::band::render_band;
use crate::render::film::{split, Band, Frame};
use crate::render::lights::LightTree;
use crate::render::plan::Plan;
pub use crate::render::pool::{spawn_on_threads, with_threads};
pub use crate::render::stats::{Progress, Stats};
pub use crate::render::tile::TILE;
use crate::scene::camera::Camera;
pub use crate::shade::kernel::{Fixed, General, Kernel};

/// Renders a frame with kernel `k` on the current rayon pool.
pub fn render_with<K: Kernel>(
    k: K,
    geometry: &Geometry,
    camera: &Camera,
    plan: &Plan,
    progress: &Progress,
) -> Result<(Frame, Stats)> {
    let start = Instant::now();
    // The trees for rays traced one at a time, where a frame traces many (a single ray goes
    // through the packet tree otherwise): `layout="cwbvh"`, the one-hit path's shadow and mirror
    // rays, shadow rays one at a time, and shadow rays through instances.
    let shadows = k.shadows();
    if !plan.packets
        || (k.terms() && (shadows || k.reflections()))
        || (shadows && (!plan.shadow_packets || geometry.shared_mesh_count() > 0))
    {
        geometry.single_rays();
    }
    let (width, height) = (camera.width as usize, camera.height as usize);
    let mut frame = Frame::new(width, height, &plan.outputs, plan.background.to_array());
    let mut bands = frame.bands(TILE);
    let cancelled = || progress.cancel.load(Ordering::Relaxed);
    let lights = LightTree::build(&plan.lights, geometry.bounds());
    let any_color = plan.outputs.any_samples() || k.terms();
    let run = |bands: &mut [Band], phases: Vec<Phase>, share: fn(usize) -> usize| -> Vec<Stats> {
        bands
            .par_iter_mut()
            .zip(phases)
            .map(|(band, phase)| {
                if cancelled() {
                    return Stats::default();
                }
                let s = render_band(
                    k,
                    geometry,
                    camera,
                    (plan, &lights),
                    band,
                    phase,
                    &progress.cancel,
                );
                progress
                    .rows_done
                    .fetch_add(share(band.rows), Ordering::Relaxed);
                s
            })
            .collect()
    };
    let parts: Vec<Stats> = match plan.tolerance {
        Some(tolerance) if any_color && plan.base < plan.spp => {
            // Adaptive: the base samples everywhere, then the rest where the image needs them.
            // The sums live frame-wide between the passes (the decision looks across tiles);
            // each pass reports half of a band's rows as progress.
            let slots = if k.terms() { plan.term_count } else { 0 };
            let mut sums = vec![PixelSum::default(); width * height];
            let mut terms = vec![Vec3A::ZERO; width * height * slots];
            let (rows, n) = (TILE * width, bands.len());
            let base = sums
                .chunks_mut(rows)
                .zip(split(&mut terms, rows * slots, n))
                .map(|(sums, terms)| Phase::Base { sums, terms })
                .collect();
            let mut parts = run(&mut bands, base, |rows| rows / 2);
            if cancelled() {
                return Err(Error::Cancelled);
            }
            let refine = refine_mask(&sums, width, tolerance);
            let rest = sums
                .chunks_mut(rows)
                .zip(split(&mut terms, rows * slots, n))
                .zip(refine.chunks(rows))
                .map(|((sums, terms), refine)| Phase::Refine {
                    sums,
                    terms,
                    refine,
                })
                .collect();
            parts.extend(run(&mut bands, rest, |rows| rows - rows / 2));
            parts
        }
        _ => {
            let all = bands.iter().map(|_| Phase::All).collect();
            run(&mut bands, all, |rows| rows)
        }
    };
    drop(bands);
    if progress.cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    let mut stats = Stats::default();
    for s in &parts {
        stats.add(s);
    }
    stats.wall = start.elapsed();
    Ok((frame, stats))
}

/// Renders a frame with the kernel specialised for `plan.effects`;
/// `Err(Cancelled)` if `progress.cancel` was set.
pub fn render(
    geometry: &Geometry,
    camera: &Camera,
    plan: &Plan,
    progress: &Progress,
) -> Result<(Frame, Stats)> {
    // One `if` per effect picks one of the 64 monomorphised kernels.
    macro_rules! pick {
        ($($done:ident)*; $flag:ident $($rest:ident)*) => {
            if plan.effects.$flag { pick!($($done)* true_; $($rest)*) } else { pick!($($done)* false_; $($rest)*) }
        };
        ($($b:ident)*;) => { pick!(@run $($b)*) };
        (@run $a:ident $b:ident $c:ident $d:ident $e:ident $f:ident) => {
            render_with(Fixed::<{ pick!(@v $a) }, { pick!(@v $b) }, { pick!(@v $c) }, { pick!(@v $d) }, { pick!(@v $e) }, { pick!(@v $f) }>, geometry, camera, plan, progress)
        };
        (@v true_) => { true };
        (@v false_) => { false };
    }
    pick!(; specular shadows reflections terms smooth varying)
}
