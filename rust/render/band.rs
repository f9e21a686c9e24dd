//! One band of rows (8 high): its tiles left to right, each through the pass (`Phase`) the
//! render is in: the tile's colour samples, then (above 1 spp, if requested) one centre ray per
//! pixel for the auxiliary outputs, then the film, or the sums kept for the next pass.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::accel::geometry::Geometry;
use crate::num::simd::Simd;
use crate::render::adaptive::Phase;
use crate::render::film::Band;
use crate::render::lights::LightTree;
use crate::render::plan::Plan;
use crate::render::stats::Stats;
use crate::render::tile::{
    background_tile, run_pass, write_film, Job, Tile, TileBuffers, CENTRE, TILE, TILE_PIXELS,
};
use crate::scene::camera::Camera;
use crate::shade::kernel::Kernel;
use crate::shade::point::{Ctx, Secondary};

/// Renders one band's pass `phase` with kernel `k`; stops between tiles when `cancel` is set.
pub(crate) fn render_band<K: Kernel>(
    k: K,
    geometry: &Geometry,
    camera: &Camera,
    (plan, lights): (&Plan, &LightTree),
    band: &mut Band,
    mut phase: Phase,
    cancel: &AtomicBool,
) -> Stats {
    let ctx = Ctx {
        k,
        geometry,
        plan,
        simd: Simd::detect(),
        lights,
    };
    let width = camera.width as usize;
    let mut stats = Stats::default();
    let mut counts = Secondary::default();
    // Per-term accumulators: one allocation per band, only when terms were requested.
    let slots = if k.terms() { plan.term_count } else { 0 };
    let mut buf = TileBuffers::new(slots);
    let outputs = &plan.outputs;
    let any_color = outputs.any_samples() || k.terms();
    let aux = outputs.any_auxiliary();
    let samples = phase.samples(plan);
    // Pixel positions of the band's full-width tiles, made once (only a last, narrower tile
    // needs its own).
    let full = Tile::layout(TILE, band.rows);
    let forward = camera.plane_point(0.5 * width as f32, 0.5 * camera.height as f32);
    let mut active = [0u8; TILE_PIXELS];
    let mut jobs = [Job::default(); TILE_PIXELS];
    for x0 in (0..width).step_by(TILE) {
        // A cancelled render stops within a tile (the caller discards the frame).
        if cancel.load(Ordering::Relaxed) {
            break;
        }
        let tile = Tile::new(geometry, camera, band, x0, (&full, forward));
        if !tile.visible && phase.is_whole() {
            // Every ray of the tile misses: each pixel is the mean of `spp` backgrounds.
            background_tile(plan, band, &tile, width, any_color, &mut stats);
            continue;
        }
        // The pixels this pass samples, and their sums so far.
        let mut n = 0;
        for i in 0..tile.count {
            let terms = &mut buf.terms[i * slots..(i + 1) * slots];
            let (sum, take) = phase.start(tile.offset(i, width), terms);
            buf.sums[i] = sum;
            if take {
                active[n] = i as u8;
                n += 1;
            }
        }
        if any_color && n > 0 {
            let aux = plan.spp == 1 && aux;
            let mut run = |jobs: &[Job], buf: &mut TileBuffers| {
                run_pass(
                    &ctx,
                    camera,
                    band,
                    &tile,
                    jobs,
                    aux,
                    buf,
                    &mut stats,
                    &mut counts,
                );
            };
            let order = &plan.order;
            if phase.by_pixel() {
                by_pixel(&active[..n], samples.clone(), order, &mut jobs, |jobs| {
                    run(jobs, &mut buf)
                });
            } else {
                // Sample by sample, one ray per pixel of the tile.
                for s in samples.clone() {
                    for (job, &i) in jobs.iter_mut().zip(&active[..n]) {
                        *job = Job {
                            pixel: i,
                            sample: order[s as usize],
                        };
                    }
                    run(&jobs[..n], &mut buf);
                }
            }
        }
        if phase.keeps_sums() {
            // The film is written after the next pass.
            for i in 0..tile.count {
                let terms = &buf.terms[i * slots..(i + 1) * slots];
                phase.keep(tile.offset(i, width), buf.sums[i], terms);
            }
            continue;
        }
        if aux && (plan.spp > 1 || !any_color) {
            for (i, job) in jobs[..tile.count].iter_mut().enumerate() {
                *job = Job {
                    pixel: i as u8,
                    sample: CENTRE,
                };
            }
            let jobs = &jobs[..tile.count];
            run_pass(
                &ctx,
                camera,
                band,
                &tile,
                jobs,
                true,
                &mut buf,
                &mut stats,
                &mut counts,
            );
        }
        write_film(plan, band, &tile, width, &buf);
    }
    stats.shadow_rays = counts.shadow;
    stats.reflection_rays = counts.reflection;
    stats.light_selections = counts.selections;
    stats.lights_shaded = counts.selected;
    stats.cutoff_bound = counts.cutoff_bound;
    stats
}

/// The `samples` of each pixel of `active`, pixel by pixel, in batches of a tile's worth of
/// jobs handed to `run`.
fn by_pixel(
    active: &[u8],
    samples: Range<u32>,
    order: &[u32],
    jobs: &mut [Job; TILE_PIXELS],
    mut run: impl FnMut(&[Job]),
) {
    let mut filled = 0;
    for &i in active {
        for s in samples.clone() {
            jobs[filled] = Job {
                pixel: i,
                sample: order[s as usize],
            };
            filled += 1;
            if filled == TILE_PIXELS {
                run(jobs);
                filled = 0;
            }
        }
    }
    if filled > 0 {
        run(&jobs[..filled]);
    }
}
