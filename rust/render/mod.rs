//! The hot loop: row bands in parallel (rayon), 8x8 tiles within a band, trace -> shade -> film.
//!
//! Per tile: generate the tile's camera rays for one sample index (eight at a time in SIMD lanes,
//! `Camera::rays`), trace them all (one packet over a flat BVH), shade them all, accumulate; at
//! 1 spp the single centre sample also gives depth, normal and ids. Shading runs eight hits at a
//! time in lanes (`shade.rs`); kernels with per-term outputs or reflections shade one hit at a
//! time (`Ctx::shade`, the same sum, recursive for mirrors). Above
//! 1 spp colour is the box-filtered mean of the samples and the auxiliary outputs come from one
//! extra pixel-centre ray, traced only when they were requested. Nothing here allocates per
//! pixel or returns `Result`; everything it reads was validated and fixed in `Plan` and
//! `Geometry`. Bands are disjoint, so the image does not depend on the thread count.
//!
//! Kernels: `render` picks a `Fixed` kernel, compiled for exactly the `Effects` of the plan
//! (each flag a const generic, so an absent effect's code is not in the loop at all), and
//! iterates the lights by type. `General` is the same code with the flags read at run time and
//! one mixed light list; it exists as the benchmark baseline of the specialisation.

pub mod film;
pub mod plan;
pub mod sample;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use glam::Vec3A;
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::accel::bvh::{new_ray, Hit};
use crate::accel::geometry::Geometry;
use crate::error::{Error, Result};
use crate::num::real::V3;
use crate::num::simd::Simd;
use crate::render::film::{split, Band, Frame};
use crate::render::plan::{Plan, TERM_EMISSIVE};
use crate::scene::camera::Camera;
use crate::shade::batch::{self as shade, Batch};
pub use crate::shade::kernel::{Fixed, General, Kernel};
use crate::shade::model::saturate;
use crate::shade::point::{surface, Ctx, Secondary, Surface};

/// Side of a square tile in pixels; also the height of a band.
pub const TILE: usize = 8;
const TILE_PIXELS: usize = TILE * TILE;

/// Shared with the caller while a render runs: rows finished so far, and a cancel request.
#[derive(Debug, Default)]
pub struct Progress {
    /// Image rows completed.
    pub rows_done: AtomicUsize,
    /// Set to stop the render at the next band.
    pub cancel: AtomicBool,
}

/// Where the time of one render went, and how many rays of each kind it traced.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Seconds spent tracing camera rays, summed over threads.
    pub trace: Duration,
    /// Seconds spent shading (including shadow and reflection rays), summed over threads.
    pub shade: Duration,
    /// Wall-clock seconds of the whole loop.
    pub wall: Duration,
    /// Camera rays traced.
    pub camera_rays: u64,
    /// Occlusion rays traced toward shadow-casting lights.
    pub shadow_rays: u64,
    /// Mirror reflection rays traced.
    pub reflection_rays: u64,
    /// Colour samples taken (camera rays that were shaded into the colour).
    pub samples: u64,
}

impl Stats {
    fn add(&mut self, other: &Stats) {
        self.trace += other.trace;
        self.shade += other.shade;
        self.camera_rays += other.camera_rays;
        self.shadow_rays += other.shadow_rays;
        self.reflection_rays += other.reflection_rays;
        self.samples += other.samples;
    }
}

/// One camera ray of a tile: sample `sample` of pixel `pixel`'s `spp`-sample pattern, or its
/// centre when `sample` is `CENTRE` (the auxiliary outputs' ray, which adds no colour).
#[derive(Clone, Copy, Default)]
struct Job {
    pixel: u8,
    sample: u32,
}

/// `Job::sample` of the pixel-centre ray.
const CENTRE: u32 = u32::MAX;

/// What one pixel's colour samples add up to so far (kept between the passes of adaptive
/// sampling; the per-term sums are kept beside it).
#[derive(Clone, Copy, Debug)]
pub struct PixelSum {
    /// Sum of the colour samples.
    sum: Vec3A,
    /// Per-channel smallest and largest sample.
    lo: Vec3A,
    hi: Vec3A,
    /// Samples taken.
    taken: u32,
}

impl Default for PixelSum {
    fn default() -> Self {
        PixelSum {
            sum: Vec3A::ZERO,
            lo: Vec3A::INFINITY,
            hi: Vec3A::NEG_INFINITY,
            taken: 0,
        }
    }
}

impl PixelSum {
    /// Adds one colour sample.
    #[inline(always)]
    fn add(&mut self, color: Vec3A) {
        self.sum += color;
        self.lo = self.lo.min(color);
        self.hi = self.hi.max(color);
        self.taken += 1;
    }

    /// The mean of the samples taken.
    fn mean(&self) -> Vec3A {
        self.sum / self.taken.max(1) as f32
    }
}

/// Which of a band's samples `render_band` takes, and where the sums between passes live.
enum Phase<'a> {
    /// Every sample, then the film (no adaptive sampling).
    All,
    /// Adaptive sampling's first pass: the base samples of every pixel, sums kept in `sums`.
    Base {
        sums: &'a mut [PixelSum],
        terms: &'a mut [Vec3A],
    },
    /// Its second pass: the remaining samples where `refine` is set, then the film.
    Refine {
        sums: &'a mut [PixelSum],
        terms: &'a mut [Vec3A],
        refine: &'a [bool],
    },
}

/// One tile's buffers, kept across the tiles of a band (no allocation per tile or pixel).
struct TileBuffers {
    rays: [Ray; TILE_PIXELS],
    hits: [Option<Hit>; TILE_PIXELS],
    sums: [PixelSum; TILE_PIXELS],
    /// Sum of each term's samples, `slots` per pixel.
    terms: Vec<Vec3A>,
    /// One sample's terms.
    sample_terms: Vec<Vec3A>,
}

/// Renders one band: its tiles left to right; per tile the colour samples of `phase` pass by
/// pass, then (above 1 spp, if needed) the centre ray for the auxiliary outputs.
fn render_band<K: Kernel>(
    k: K,
    geometry: &Geometry,
    camera: &Camera,
    plan: &Plan,
    band: &mut Band,
    mut phase: Phase,
    cancel: &AtomicBool,
) -> Stats {
    let ctx = Ctx {
        k,
        geometry,
        plan,
        simd: Simd::detect(),
    };
    let width = camera.width as usize;
    let mut stats = Stats::default();
    let mut counts = Secondary::default();
    // Per-term accumulators: one allocation per band, only when terms were requested.
    let slots = if k.terms() { plan.term_count } else { 0 };
    let mut buf = TileBuffers {
        rays: [new_ray(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY); TILE_PIXELS],
        hits: [None; TILE_PIXELS],
        sums: [PixelSum::default(); TILE_PIXELS],
        terms: vec![Vec3A::ZERO; slots * TILE_PIXELS],
        sample_terms: vec![Vec3A::ZERO; slots],
    };
    let outputs = &plan.outputs;
    let any_color = outputs.color || k.terms() || outputs.sample_count;
    let aux = outputs.any_auxiliary();
    let samples = match phase {
        Phase::All => 0..plan.spp,
        Phase::Base { .. } => 0..plan.base,
        Phase::Refine { .. } => plan.base..plan.spp,
    };
    let forward = camera.plane_point(0.5 * width as f32, 0.5 * camera.height as f32);
    // Pixel positions of the band's full-width tiles, made once (only a last, narrower tile
    // needs its own).
    let full = Tile::layout(TILE, band.rows);
    let mut active = [0u8; TILE_PIXELS];
    let mut jobs = [Job::default(); TILE_PIXELS];
    for x0 in (0..width).step_by(TILE) {
        // A cancelled render stops within a tile (the caller discards the frame).
        if cancel.load(Ordering::Relaxed) {
            break;
        }
        let tw = TILE.min(width - x0);
        let count = tw * band.rows;
        // The tile's pyramid: its outer pixel corners, so every sample of every pixel is inside.
        let (xa, xb) = (x0 as f32, (x0 + tw) as f32);
        let (ya, yb) = (band.row0 as f32, (band.row0 + band.rows) as f32);
        let tile = Tile {
            x0,
            at: if tw == TILE {
                full
            } else {
                Tile::layout(tw, band.rows)
            },
            visible: geometry.may_hit_frustum(
                camera.eye,
                [
                    camera.plane_point(xa, ya),
                    camera.plane_point(xb, ya),
                    camera.plane_point(xb, yb),
                    camera.plane_point(xa, yb),
                ],
                forward,
            ),
        };
        if !tile.visible && matches!(phase, Phase::All) {
            // Every ray of the tile misses: each pixel is the mean of `spp` backgrounds.
            background_tile(plan, band, &tile, count, width, any_color, &mut stats);
            continue;
        }
        // The pixels this phase samples, and their sums so far.
        let mut n = 0;
        for i in 0..count {
            let p = tile.offset(i, width);
            let (sum, take) = match &phase {
                Phase::All | Phase::Base { .. } => (PixelSum::default(), true),
                Phase::Refine { sums, refine, .. } => (sums[p], refine[p]),
            };
            buf.sums[i] = sum;
            match &phase {
                Phase::Refine { terms, .. } if slots > 0 => buf.terms[i * slots..(i + 1) * slots]
                    .copy_from_slice(&terms[p * slots..(p + 1) * slots]),
                _ => buf.terms[i * slots..(i + 1) * slots].fill(Vec3A::ZERO),
            }
            if take {
                active[n] = i as u8;
                n += 1;
            }
        }
        if any_color && n > 0 {
            let mut run = |jobs: &[Job], buf: &mut TileBuffers, band: &mut Band| {
                let aux = plan.spp == 1 && aux;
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
            if let Phase::Refine { .. } = phase {
                // Pixel by pixel, all its remaining samples together: a few scattered pixels
                // still make full batches of rays, and rays of one pixel are the most coherent.
                let mut filled = 0;
                for &i in &active[..n] {
                    for s in samples.clone() {
                        jobs[filled] = Job {
                            pixel: i,
                            sample: plan.order[s as usize],
                        };
                        filled += 1;
                        if filled == TILE_PIXELS {
                            run(&jobs, &mut buf, band);
                            filled = 0;
                        }
                    }
                }
                if filled > 0 {
                    run(&jobs[..filled], &mut buf, band);
                }
            } else {
                // Sample by sample, one ray per pixel of the tile.
                for s in samples.clone() {
                    for (job, &i) in jobs.iter_mut().zip(&active[..n]) {
                        *job = Job {
                            pixel: i,
                            sample: plan.order[s as usize],
                        };
                    }
                    run(&jobs[..n], &mut buf, band);
                }
            }
        }
        if let Phase::Base { sums, terms } = &mut phase {
            // Keep the sums for the refining pass; the film is written after it.
            for i in 0..count {
                let p = tile.offset(i, width);
                sums[p] = buf.sums[i];
                terms[p * slots..(p + 1) * slots]
                    .copy_from_slice(&buf.terms[i * slots..(i + 1) * slots]);
            }
            continue;
        }
        if aux && (plan.spp > 1 || !any_color) {
            for (i, job) in jobs[..count].iter_mut().enumerate() {
                *job = Job {
                    pixel: i as u8,
                    sample: CENTRE,
                };
            }
            let jobs = &jobs[..count];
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
        // Film: the box-filtered mean of each pixel's samples, for the colour and the terms.
        for i in 0..count {
            let p = tile.offset(i, width);
            let sum = &buf.sums[i];
            if outputs.color {
                band.color[3 * p..3 * p + 3].copy_from_slice(&sum.mean().to_array());
            }
            if outputs.sample_count {
                band.sample_count[p] = sum.taken as i32;
            }
            let taken = sum.taken.max(1) as f32;
            for ((_, slot), out) in outputs.terms.iter().zip(band.terms.iter_mut()) {
                let t = buf.terms[i * slots + slot] / taken;
                out[3 * p..3 * p + 3].copy_from_slice(&t.to_array());
            }
        }
    }
    stats.shadow_rays = counts.shadow;
    stats.reflection_rays = counts.reflection;
    stats
}

/// Film of a tile that sees only background (no phase of adaptive sampling): what the passes
/// would write, without making rays. The colour is the same sum of `spp` backgrounds over
/// `spp` as there, bit for bit; the aux outputs keep their miss values.
fn background_tile(
    plan: &Plan,
    band: &mut Band,
    tile: &Tile,
    count: usize,
    width: usize,
    any_color: bool,
    stats: &mut Stats,
) {
    let outputs = &plan.outputs;
    let spp = if any_color { plan.spp } else { 0 };
    let sum = PixelSum {
        sum: (0..spp).fold(Vec3A::ZERO, |s, _| s + plan.background),
        taken: spp,
        ..PixelSum::default()
    };
    let mean = sum.mean();
    for i in 0..count {
        let p = tile.offset(i, width);
        if outputs.color {
            band.color[3 * p..3 * p + 3].copy_from_slice(&mean.to_array());
        }
        if outputs.sample_count {
            band.sample_count[p] = spp as i32;
        }
        // The background counts as emitted: every other term is 0 here.
        for ((_, slot), out) in outputs.terms.iter().zip(band.terms.iter_mut()) {
            let t = if *slot == TERM_EMISSIVE {
                mean
            } else {
                Vec3A::ZERO
            };
            out[3 * p..3 * p + 3].copy_from_slice(&t.to_array());
        }
    }
    let centre = outputs.any_auxiliary() && (plan.spp > 1 || !any_color);
    stats.camera_rays += (count * (spp as usize + usize::from(centre))) as u64;
    stats.samples += (count * spp as usize) as u64;
}

/// Where a tile lies in its band, and whether its pyramid can see any geometry.
struct Tile {
    x0: usize,
    /// Row within the band and column within the tile of each pixel (row-major), so the hot
    /// loops look positions up instead of dividing by the tile's width.
    at: [(u8, u8); TILE_PIXELS],
    visible: bool,
}

impl Tile {
    /// The positions of a `width x rows` tile's pixels, row-major.
    fn layout(width: usize, rows: usize) -> [(u8, u8); TILE_PIXELS] {
        let mut at = [(0, 0); TILE_PIXELS];
        for r in 0..rows {
            for c in 0..width {
                at[r * width + c] = (r as u8, c as u8);
            }
        }
        at
    }

    /// Image row and column of the tile's pixel `i`.
    #[inline(always)]
    fn pixel(&self, band: &Band, i: usize) -> (usize, usize) {
        let (r, c) = self.at[i];
        (band.row0 + r as usize, self.x0 + c as usize)
    }

    /// Index of the tile's pixel `i` within its band's buffers.
    #[inline(always)]
    fn offset(&self, i: usize, width: usize) -> usize {
        let (r, c) = self.at[i];
        r as usize * width + self.x0 + c as usize
    }
}

/// Up to a tile's worth of `jobs`: generate their camera rays, trace them, shade the hits
/// (background on a miss) into the pixels' sums, and write the auxiliary outputs if `aux`;
/// centre rays (`CENTRE`) add no colour.
#[allow(clippy::too_many_arguments)]
fn run_pass<K: Kernel>(
    ctx: &Ctx<K>,
    camera: &Camera,
    band: &mut Band,
    tile: &Tile,
    jobs: &[Job],
    aux: bool,
    buf: &mut TileBuffers,
    stats: &mut Stats,
    counts: &mut Secondary,
) {
    let (k, geometry, plan) = (ctx.k, ctx.geometry, ctx.plan);
    let width = camera.width as usize;
    let slots = buf.sample_terms.len();
    let n = jobs.len();
    // Generate one camera ray per job and trace them, unless the tile's pyramid misses the
    // scene's bounds: then every ray misses (about 70% of the bunny benchmark's tiles) and none
    // is made.
    if tile.visible {
        let (mut xs, mut ys) = ([0.0; TILE_PIXELS], [0.0; TILE_PIXELS]);
        for ((x, y), job) in xs.iter_mut().zip(&mut ys).zip(jobs) {
            let (row, col) = tile.pixel(band, job.pixel as usize);
            let (dx, dy) = if job.sample == CENTRE || plan.spp == 1 {
                (0.5, 0.5)
            } else {
                let p = sample::pattern(plan.seed, (row * width + col) as u64);
                sample::sampled_offset(plan.sampler, job.sample, plan.spp, p)
            };
            (*x, *y) = (col as f32 + dx, row as f32 + dy);
        }
        camera.rays(ctx.simd, &xs[..n], &ys[..n], &mut buf.rays[..n]);
    }
    let t0 = Instant::now();
    if !tile.visible {
        buf.hits[..n].fill(None);
    } else if let (Some(bvh), true) = (geometry.flat_bvh(), plan.packets) {
        // One packet: the rays are coherent (`Bvh::closest_hits`, the same hits as
        // `closest_hit` ray by ray).
        bvh.closest_hits(&buf.rays[..n], &mut buf.hits[..n]);
    } else if let Some(bvh) = geometry.flat_bvh() {
        // `layout="cwbvh"`: one ray at a time over the compressed wide BVH.
        for (ray, hit) in buf.rays[..n].iter().zip(buf.hits.iter_mut()) {
            *hit = bvh.closest_hit(ray);
        }
    } else {
        // Shared meshes: every ray through the BVH over instances.
        for (ray, hit) in buf.rays[..n].iter().zip(buf.hits.iter_mut()) {
            *hit = geometry.closest_hit(ray);
        }
    }
    let t1 = Instant::now();
    stats.trace += t1 - t0;
    stats.camera_rays += n as u64;
    if !k.terms() && !k.reflections() {
        shade_lanes(ctx, band, tile, width, jobs, aux, buf, counts);
        stats.shade += t1.elapsed();
        stats.samples += jobs.iter().filter(|j| j.sample != CENTRE).count() as u64;
        return;
    }
    // Shade and accumulate, one hit at a time (per-term outputs and reflections).
    for (j, job) in jobs.iter().enumerate() {
        let i = job.pixel as usize;
        let shade = job.sample != CENTRE;
        let mut color = plan.background;
        if let Some(hit) = &buf.hits[j] {
            if k.terms() {
                buf.sample_terms.fill(Vec3A::ZERO);
            }
            let surf = if shade {
                let (c, surf) = ctx.shade(&buf.rays[j], hit, 0, &mut buf.sample_terms, counts);
                color = c;
                surf
            } else {
                surface(k, geometry, &buf.rays[j], hit)
            };
            if aux {
                write_auxiliary(plan, band, tile.offset(i, width), hit, &surf);
            }
        } else if k.terms() {
            // The background is light from infinity: it counts as emitted, so the terms sum
            // to the colour on misses too.
            buf.sample_terms.fill(Vec3A::ZERO);
            buf.sample_terms[TERM_EMISSIVE] = plan.background;
        }
        if !shade {
            continue;
        }
        buf.sums[i].add(color);
        if k.terms() {
            for (acc, t) in buf.terms[i * slots..(i + 1) * slots]
                .iter_mut()
                .zip(&buf.sample_terms)
            {
                *acc += *t;
            }
        }
    }
    stats.shade += t1.elapsed();
    stats.samples += jobs.iter().filter(|j| j.sample != CENTRE).count() as u64;
}

/// The auxiliary outputs of one hit at band offset `p`.
#[inline(always)]
fn write_auxiliary(plan: &Plan, band: &mut Band, p: usize, hit: &Hit, surf: &Surface) {
    let o = &plan.outputs;
    if o.depth {
        band.depth[p] = hit.t * plan.depth_scale;
    }
    if o.normal {
        band.normal[3 * p..3 * p + 3].copy_from_slice(&surf.normal().to_array());
    }
    if o.instance_id {
        band.instance_id[p] = surf.instance as i32;
    }
    if o.primitive_id {
        band.primitive_id[p] = surf.face as i32;
    }
}

/// `run_pass`'s shading for kernels without per-term outputs or reflections: the hits'
/// shading points eight at a time through `shade::shade` (the same light sum as `Ctx::shade`
/// over lanes), then each job's colour into its pixel's sum, in job order.
#[allow(clippy::too_many_arguments)]
fn shade_lanes<K: Kernel>(
    ctx: &Ctx<K>,
    band: &mut Band,
    tile: &Tile,
    width: usize,
    jobs: &[Job],
    aux: bool,
    buf: &mut TileBuffers,
    counts: &mut Secondary,
) {
    let (k, geometry, plan) = (ctx.k, ctx.geometry, ctx.plan);
    let mut colors = [plan.background; TILE_PIXELS];
    let mut batch = Batch::default();
    // The job of each lane.
    let mut slot = [0usize; shade::WIDTH];
    let mut flush =
        |batch: &mut Batch, slot: &[usize; shade::WIDTH], colors: &mut [Vec3A; TILE_PIXELS]| {
            let mut occluded = |point, geometric, to_light, distance| {
                ctx.occluded(point, geometric, to_light, distance, counts)
            };
            let out = shade::shade(ctx.simd, k, plan, batch, &mut occluded);
            for (l, &j) in slot[..batch.len].iter().enumerate() {
                colors[j] = Vec3A::from(saturate(V3([out[0][l], out[1][l], out[2][l]])));
            }
            batch.clear();
        };
    // Hits on a flat BVH are resolved into shading points in lanes, unless the auxiliary
    // outputs need each one's surface here.
    let flat = geometry.flat_bvh().filter(|_| !aux);
    for (j, job) in jobs.iter().enumerate() {
        let Some(hit) = &buf.hits[j] else {
            continue;
        };
        let ray = &buf.rays[j];
        if let Some(bvh) = flat {
            if job.sample == CENTRE {
                continue;
            }
            let (instance, face) = geometry.locate(hit.triangle);
            let normals = if k.smooth() {
                geometry.vertex_normals(instance, face)
            } else {
                None
            };
            let m = &plan.materials[instance];
            batch.push_hit(
                bvh.vertices(hit),
                (hit.u, hit.v),
                ray.direction,
                normals,
                m,
                plan.ambient,
            );
        } else {
            let surf = surface(k, geometry, ray, hit);
            if aux {
                write_auxiliary(
                    plan,
                    band,
                    tile.offset(job.pixel as usize, width),
                    hit,
                    &surf,
                );
            }
            if job.sample == CENTRE {
                continue;
            }
            let m = &plan.materials[surf.instance];
            let at = &surf.at;
            batch.push(
                at.point.into(),
                [at.normal.into(), at.geometric.into()],
                at.to_eye.into(),
                m,
                plan.ambient,
            );
        }
        slot[batch.len - 1] = j;
        if batch.len == shade::WIDTH {
            flush(&mut batch, &slot, &mut colors);
        }
    }
    if batch.len > 0 {
        flush(&mut batch, &slot, &mut colors);
    }
    for (j, job) in jobs.iter().enumerate() {
        if job.sample != CENTRE {
            buf.sums[job.pixel as usize].add(colors[j]);
        }
    }
}

/// Adaptive sampling's decision, per pixel of a `width`-wide image: refine where the base
/// samples spread by more than `tolerance` in some channel, or where the pixel's mean differs
/// by more than that from a neighbour's (a thin edge or highlight can slip between one
/// pixel's base samples and still show in its neighbours').
fn refine_mask(sums: &[PixelSum], width: usize, tolerance: f32) -> Vec<bool> {
    let height = sums.len() / width.max(1);
    let differs = |a: Vec3A, b: Vec3A| (a - b).abs().max_element() > tolerance;
    // Each mean once: every pixel compares itself with up to 8 neighbours.
    let means: Vec<Vec3A> = sums.par_iter().map(PixelSum::mean).collect();
    (0..sums.len())
        .into_par_iter()
        .map(|p| {
            let s = &sums[p];
            if (s.hi - s.lo).max_element() > tolerance {
                return true;
            }
            let (row, col) = (p / width, p % width);
            let rows = row.saturating_sub(1)..(row + 2).min(height);
            rows.into_iter().any(|r| {
                let cols = col.saturating_sub(1)..(col + 2).min(width);
                cols.into_iter()
                    .any(|c| differs(means[p], means[r * width + c]))
            })
        })
        .collect()
}

/// Renders a frame with kernel `k` on the current rayon pool.
pub fn render_with<K: Kernel>(
    k: K,
    geometry: &Geometry,
    camera: &Camera,
    plan: &Plan,
    progress: &Progress,
) -> Result<(Frame, Stats)> {
    let start = Instant::now();
    let (width, height) = (camera.width as usize, camera.height as usize);
    let mut frame = Frame::new(width, height, &plan.outputs);
    let mut bands = frame.bands(TILE);
    let cancelled = || progress.cancel.load(Ordering::Relaxed);
    let any_color = plan.outputs.color || k.terms() || plan.outputs.sample_count;
    let run = |bands: &mut [Band], phases: Vec<Phase>, share: fn(usize) -> usize| -> Vec<Stats> {
        bands
            .par_iter_mut()
            .zip(phases)
            .map(|(band, phase)| {
                if cancelled() {
                    return Stats::default();
                }
                let s = render_band(k, geometry, camera, plan, band, phase, &progress.cancel);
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
    // One `if` per effect picks one of the 32 monomorphised kernels.
    macro_rules! pick {
        ($($done:ident)*; $flag:ident $($rest:ident)*) => {
            if plan.effects.$flag { pick!($($done)* true_; $($rest)*) } else { pick!($($done)* false_; $($rest)*) }
        };
        ($($b:ident)*;) => { pick!(@run $($b)*) };
        (@run $a:ident $b:ident $c:ident $d:ident $e:ident) => {
            render_with(Fixed::<{ pick!(@v $a) }, { pick!(@v $b) }, { pick!(@v $c) }, { pick!(@v $d) }, { pick!(@v $e) }>, geometry, camera, plan, progress)
        };
        (@v true_) => { true };
        (@v false_) => { false };
    }
    pick!(; specular shadows reflections terms smooth)
}

/// The rayon pool of `threads` workers (0 = one per core), made on first use and kept per size;
/// `None` when no threads could be started.
fn pool(threads: usize) -> Option<Arc<rayon::ThreadPool>> {
    type Pools = Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>>;
    static POOLS: OnceLock<Pools> = OnceLock::new();
    let mut pools = POOLS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(n, _)| *n == threads) {
        return Some(p.clone());
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("phongtrace-{i}"))
        .build()
        .map(Arc::new)
        .ok()?;
    pools.push((threads, p.clone()));
    Some(p)
}

/// Runs `f` on the pool of `threads` workers (0 = one per core) and waits for it; on the
/// caller's thread if no threads could be started.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    match pool(threads) {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Starts `f` on a worker of the pool of `threads` workers and returns at once (on a thread of
/// its own if no pool could be started). Inside `f`, `with_threads(threads, ..)` runs in place:
/// a render started this way wakes one worker, not a thread that then wakes the pool.
pub fn spawn_on_threads(threads: usize, f: impl FnOnce() + Send + 'static) {
    match pool(threads) {
        Some(p) => p.spawn(f),
        None => {
            std::thread::spawn(f);
        }
    }
}
