//! The hot loop: row bands in parallel (rayon), 8x8 tiles within a band, trace -> shade -> film.
//!
//! Per tile: generate the tile's camera rays for one sample index, trace them all, shade them
//! all, accumulate; at 1 spp the single centre sample also gives depth, normal and ids. Above
//! 1 spp colour is the box-filtered mean of the samples and the auxiliary outputs come from one
//! extra pixel-centre ray, traced only when they were requested. Nothing here allocates per
//! pixel or returns `Result`; everything it reads was validated and fixed in `Plan` and
//! `Geometry`. Bands are disjoint, so the image does not depend on the thread count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use glam::Vec3A;
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::bvh::Hit;
use crate::camera::Camera;
use crate::effects::Plan;
use crate::error::{Error, Result};
use crate::image::{Band, Frame};
use crate::light::saturate;
use crate::material::reflect;
use crate::sample;
use crate::scene::Geometry;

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

/// Where the time of one render went, and how many rays it traced.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Seconds spent tracing, summed over threads.
    pub trace: Duration,
    /// Seconds spent shading, summed over threads.
    pub shade: Duration,
    /// Wall-clock seconds of the whole loop.
    pub wall: Duration,
    /// Camera rays traced.
    pub camera_rays: u64,
}

/// A shading point: everything shading needs from a hit.
#[derive(Clone, Copy, Debug)]
struct Surface {
    /// World-space position, from the barycentrics.
    point: Vec3A,
    /// Unit shading normal, flipped to face the viewer.
    normal: Vec3A,
    /// Unit direction toward the eye, `V = -d`.
    to_eye: Vec3A,
    instance: usize,
    face: usize,
}

/// Resolves a hit into a shading point (two-sided: both normals face the viewer).
#[inline(always)]
fn surface(geometry: &Geometry, ray: &Ray, hit: &Hit) -> Surface {
    let [v0, v1, v2] = *geometry.bvh.vertices(hit);
    let point = (1.0 - hit.u - hit.v) * v0 + hit.u * v1 + hit.v * v2;
    let to_eye = -ray.direction;
    let (instance, face) = geometry.locate(hit.triangle);
    // Geometric normal N_g = normalize((v1 - v0) x (v2 - v0)); never zero, degenerate
    // triangles are not in the BVH.
    let mut ng = (v1 - v0).cross(v2 - v0).normalize();
    if ng.dot(to_eye) < 0.0 {
        ng = -ng;
    }
    let mut normal = geometry.shading_normal(instance, face, hit).unwrap_or(ng);
    if normal.dot(to_eye) < 0.0 {
        normal = -normal;
    }
    Surface {
        point,
        normal,
        to_eye,
        instance,
        face,
    }
}

/// `I = ke + ka Ia + sum_i fspot_i fatten_i I_i B_i [kd (N.L_i) + ks spec_i^ns]`, saturated at
/// the largest f32 (every term is >= 0 and finite factors never make NaN).
#[inline(always)]
fn radiance(plan: &Plan, s: &Surface) -> Vec3A {
    let m = &plan.materials[s.instance];
    let mut color = m.emissive + m.ambient * plan.ambient;
    for light in &plan.lights {
        if let Some(inc) = light.incident(s.point) {
            let (diffuse, specular) = reflect(m, s.normal, inc.to_light, s.to_eye);
            color += inc.intensity * (diffuse + specular);
        }
    }
    saturate(color)
}

/// Renders one band: its tiles left to right, each sample index in turn.
fn render_band(geometry: &Geometry, camera: &Camera, plan: &Plan, band: &mut Band) -> Stats {
    let width = camera.width as usize;
    let mut stats = Stats::default();
    let mut rays = [Ray::new_inf(Vec3A::ZERO, Vec3A::Z); TILE_PIXELS];
    let mut hits = [None::<Hit>; TILE_PIXELS];
    let mut accum = [Vec3A::ZERO; TILE_PIXELS];
    let weight = 1.0 / plan.spp as f32;
    let outputs = plan.outputs;
    let centre_pass = plan.spp > 1 && outputs.any_auxiliary();
    for x0 in (0..width).step_by(TILE) {
        let tw = TILE.min(width - x0);
        let count = tw * band.rows;
        let pixel = |k: usize| (band.row0 + k / tw, x0 + k % tw);
        accum[..count].fill(Vec3A::ZERO);
        // The colour samples, then (above 1 spp, if needed) the centre ray for the aux outputs.
        let passes = plan.spp + u32::from(centre_pass);
        for s in 0..passes {
            let aux_pass = s == plan.spp || (plan.spp == 1 && outputs.any_auxiliary());
            let color_pass = s < plan.spp && outputs.color;
            if !aux_pass && !color_pass {
                continue;
            }
            // Generate: one camera ray per pixel of the tile.
            for (k, ray) in rays[..count].iter_mut().enumerate() {
                let (row, col) = pixel(k);
                let (dx, dy) = if s < plan.spp {
                    let p = sample::pattern(plan.seed, (row * width + col) as u64);
                    sample::offset(s, plan.spp, p)
                } else {
                    (0.5, 0.5)
                };
                *ray = camera.ray(col as f32 + dx, row as f32 + dy);
            }
            // Trace.
            let t0 = Instant::now();
            for (ray, hit) in rays[..count].iter().zip(hits.iter_mut()) {
                *hit = geometry.bvh.closest_hit(ray);
            }
            let t1 = Instant::now();
            stats.trace += t1 - t0;
            stats.camera_rays += count as u64;
            // Shade and write.
            for k in 0..count {
                let Some(hit) = &hits[k] else {
                    if color_pass {
                        accum[k] += plan.background * weight;
                    }
                    continue;
                };
                let surf = surface(geometry, &rays[k], hit);
                if color_pass {
                    accum[k] += radiance(plan, &surf) * weight;
                }
                if aux_pass {
                    let (row, col) = pixel(k);
                    let i = (row - band.row0) * width + col;
                    if outputs.depth {
                        band.depth[i] = hit.t * plan.depth_scale;
                    }
                    if outputs.normal {
                        band.normal[3 * i..3 * i + 3].copy_from_slice(&surf.normal.to_array());
                    }
                    if outputs.instance_id {
                        band.instance_id[i] = surf.instance as i32;
                    }
                    if outputs.primitive_id {
                        band.primitive_id[i] = surf.face as i32;
                    }
                }
            }
            stats.shade += t1.elapsed();
        }
        if outputs.color {
            for (k, c) in accum[..count].iter().enumerate() {
                let (row, col) = pixel(k);
                let i = (row - band.row0) * width + col;
                band.color[3 * i..3 * i + 3].copy_from_slice(&c.to_array());
            }
        }
    }
    stats
}

/// Renders a frame with the current rayon pool; `Err(Cancelled)` if `progress.cancel` was set.
pub fn render(
    geometry: &Geometry,
    camera: &Camera,
    plan: &Plan,
    progress: &Progress,
) -> Result<(Frame, Stats)> {
    let start = Instant::now();
    let mut frame = Frame::new(camera.width as usize, camera.height as usize, plan.outputs);
    let mut bands = frame.bands(TILE);
    let parts: Vec<Stats> = bands
        .par_iter_mut()
        .map(|band| {
            if progress.cancel.load(Ordering::Relaxed) {
                return Stats::default();
            }
            let s = render_band(geometry, camera, plan, band);
            progress.rows_done.fetch_add(band.rows, Ordering::Relaxed);
            s
        })
        .collect();
    drop(bands);
    if progress.cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    let mut stats = parts.into_iter().fold(Stats::default(), |mut a, s| {
        a.trace += s.trace;
        a.shade += s.shade;
        a.camera_rays += s.camera_rays;
        a
    });
    stats.wall = start.elapsed();
    Ok((frame, stats))
}

/// Runs `f` on a rayon pool of `threads` workers (0 = one per core); pools are kept per size.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    type Pools = Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>>;
    static POOLS: OnceLock<Pools> = OnceLock::new();
    let pool = {
        let mut pools = POOLS
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        match pools.iter().find(|(n, _)| *n == threads) {
            Some((_, p)) => p.clone(),
            None => {
                let p = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("phongtrace-{i}"))
                    .build()
                    .map(Arc::new);
                match p {
                    Ok(p) => {
                        pools.push((threads, p.clone()));
                        p
                    }
                    // No threads could be started: run on the caller's thread instead.
                    Err(_) => return f(),
                }
            }
        }
    };
    pool.install(f)
}
