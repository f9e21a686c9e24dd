//! One tile's work: make its camera rays for a list of jobs (pixel, sample), trace them
//! together (a packet over a flat BVH), shade the hits (eight at a time in lanes, with each
//! bounce's mirror rays traced as one packet; or one at a time for per-term outputs), add the
//! colours to the pixels' sums, write the auxiliary outputs of centre rays, and write the tile's
//! film. Nothing here allocates per
//! pixel or returns `Result`.

use std::time::Instant;

use glam::Vec3A;
use obvhs::ray::Ray;

use crate::accel::geometry::Geometry;
use crate::accel::triangle::{new_ray, Hit};
use crate::render::adaptive::PixelSum;
use crate::render::film::Band;
use crate::render::lights::{Each, Region, Selection};
use crate::render::plan::{Plan, TERM_EMISSIVE};
use crate::render::sample;
use crate::render::shadows::TileShadows;
use crate::render::stats::Stats;
use crate::scene::camera::Camera;
use crate::shade::batch::{self as shade, Batch, ShadowLanes};
use crate::shade::kernel::Kernel;
use crate::shade::model::{self, saturate};
use crate::shade::point::{mirror_ray, surface, Ctx, HitOn, Prepared, Secondary, Surface};
use crate::shade::varying;

/// Side of a square tile in pixels; also the height of a band.
pub const TILE: usize = 8;
pub(crate) const TILE_PIXELS: usize = TILE * TILE;

/// One camera ray of a tile: sample `sample` of pixel `pixel`'s `spp`-sample pattern, or its
/// centre when `sample` is `CENTRE` (the auxiliary outputs' ray, which adds no colour).
#[derive(Clone, Copy, Default)]
pub(crate) struct Job {
    /// The pixel within the tile.
    pub(crate) pixel: u8,
    /// Index into the pixel's sample pattern, or `CENTRE`.
    pub(crate) sample: u32,
}

/// `Job::sample` of the pixel-centre ray.
pub(crate) const CENTRE: u32 = u32::MAX;

/// One tile's buffers, kept across the tiles of a band (no allocation per tile or pixel).
pub(crate) struct TileBuffers {
    rays: [Ray; TILE_PIXELS],
    hits: [Option<Hit>; TILE_PIXELS],
    /// Each pixel's colour samples so far.
    pub(crate) sums: [PixelSum; TILE_PIXELS],
    /// Sum of each term's samples, `slots` per pixel.
    pub(crate) terms: Vec<Vec3A>,
    /// One sample's terms.
    sample_terms: Vec<Vec3A>,
    /// A pass's shading batches and the job of each lane (`shade_batched`), and their shadow
    /// rays.
    batches: Vec<(Batch, Slots)>,
    shadows: TileShadows,
    /// The lights a pass shades (`render/lights.rs`).
    lights: Selection,
    /// The one-hit path's shaded hits, prepared (by job).
    prepared: [Option<Prepared>; TILE_PIXELS],
    /// The mirror rays of each bounce (`max_depth` of them once a pass has mirrors).
    waves: Vec<Wave>,
}

impl TileBuffers {
    /// Buffers for tiles with `slots` per-term accumulators per pixel (0 without terms).
    pub(crate) fn new(slots: usize) -> Self {
        TileBuffers {
            rays: [new_ray(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY); TILE_PIXELS],
            hits: [None; TILE_PIXELS],
            sums: [PixelSum::default(); TILE_PIXELS],
            terms: vec![Vec3A::ZERO; slots * TILE_PIXELS],
            sample_terms: vec![Vec3A::ZERO; slots],
            batches: Vec::with_capacity(TILE_PIXELS / shade::WIDTH),
            shadows: TileShadows::default(),
            lights: Selection::default(),
            prepared: [None; TILE_PIXELS],
            waves: Vec::new(),
        }
    }
}

/// Where a tile lies in its band, and whether its pyramid can see any geometry.
pub(crate) struct Tile {
    x0: usize,
    /// Pixels in the tile.
    pub(crate) count: usize,
    /// Row within the band and column within the tile of each pixel (row-major), so the hot
    /// loops look positions up instead of dividing by the tile's width.
    at: [(u8, u8); TILE_PIXELS],
    /// The tile's pyramid may meet geometry (else every ray misses).
    pub(crate) visible: bool,
}

impl Tile {
    /// The tile whose left column is `x0` in `band`, with its visibility: the pyramid of its
    /// outer pixel corners (every sample of every pixel is inside; the prism of their origins
    /// for an orthographic camera) against the geometry.
    /// `full` is the layout of a full-width tile and `forward` the view direction through the
    /// image centre, both made once per band.
    pub(crate) fn new(
        geometry: &Geometry,
        camera: &Camera,
        band: &Band,
        x0: usize,
        (full, forward): (&[(u8, u8); TILE_PIXELS], Vec3A),
    ) -> Tile {
        let tw = TILE.min(camera.width as usize - x0);
        let (xa, xb) = (x0 as f32, (x0 + tw) as f32);
        let (ya, yb) = (band.row0 as f32, (band.row0 + band.rows) as f32);
        Tile {
            x0,
            count: tw * band.rows,
            at: if tw == TILE {
                *full
            } else {
                Tile::layout(tw, band.rows)
            },
            visible: if camera.shift().is_some() {
                geometry.may_hit_prism(
                    [
                        camera.origin(xa, ya),
                        camera.origin(xb, ya),
                        camera.origin(xb, yb),
                        camera.origin(xa, yb),
                    ],
                    camera.forward(),
                )
            } else {
                geometry.may_hit_frustum(
                    camera.eye,
                    [
                        camera.plane_point(xa, ya),
                        camera.plane_point(xb, ya),
                        camera.plane_point(xb, yb),
                        camera.plane_point(xa, yb),
                    ],
                    forward,
                )
            },
        }
    }

    /// The positions of a `width x rows` tile's pixels, row-major.
    pub(crate) fn layout(width: usize, rows: usize) -> [(u8, u8); TILE_PIXELS] {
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
    pub(crate) fn pixel(&self, band: &Band, i: usize) -> (usize, usize) {
        let (r, c) = self.at[i];
        (band.row0 + r as usize, self.x0 + c as usize)
    }

    /// Index of the tile's pixel `i` within its band's buffers.
    #[inline(always)]
    pub(crate) fn offset(&self, i: usize, width: usize) -> usize {
        let (r, c) = self.at[i];
        r as usize * width + self.x0 + c as usize
    }
}

/// Film of a tile that sees only background (no phase of adaptive sampling): what the passes
/// would write, without making rays. The colour is the same sum of `spp` backgrounds over
/// `spp` as there, bit for bit; the aux outputs keep their miss values.
pub(crate) fn background_tile(
    plan: &Plan,
    band: &mut Band,
    tile: &Tile,
    width: usize,
    any_color: bool,
    stats: &mut Stats,
) {
    let outputs = &plan.outputs;
    let spp = if any_color { plan.spp } else { 0 };
    let mut sum = PixelSum::default();
    for _ in 0..spp {
        sum.add(plan.background);
    }
    let mean = sum.mean();
    let count = tile.count;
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

/// Up to a tile's worth of `jobs`: generate their camera rays, trace them, shade the hits
/// (background on a miss) into the pixels' sums, and write the auxiliary outputs if `aux`;
/// centre rays (`CENTRE`) add no colour.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_pass<K: Kernel>(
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
    } else {
        trace(ctx, &buf.rays[..n], &mut buf.hits[..n]);
    }
    let t1 = Instant::now();
    stats.trace += t1 - t0;
    stats.camera_rays += n as u64;
    if !k.terms() {
        shade_batched(ctx, band, tile, width, jobs, aux, buf, counts);
        stats.shade += t1.elapsed();
        stats.samples += jobs.iter().filter(|j| j.sample != CENTRE).count() as u64;
        return;
    }
    // Shade and accumulate, one hit at a time (per-term outputs and reflections): first each
    // shaded hit's point and material, which select the pass's lights, then the colours.
    let mut region = Region::empty(plan.light_cutoff > 0.0);
    for (j, job) in jobs.iter().enumerate() {
        buf.prepared[j] = match (&buf.hits[j], job.sample != CENTRE) {
            (Some(hit), true) => {
                let p = ctx.prepare(&buf.rays[j], hit, plan.cone.0);
                p.bound(&mut region);
                Some(p)
            }
            _ => None,
        };
    }
    let lights = &mut buf.lights;
    if !region.is_empty() {
        let hits = buf.prepared[..n].iter().flatten();
        region.cones(
            Each(hits.clone().map(|p| p.surf.at.normal)),
            Each(hits.map(|p| p.surf.at.to_eye)),
        );
        ctx.select(&region, lights, counts);
    }
    for (j, job) in jobs.iter().enumerate() {
        let i = job.pixel as usize;
        let shade = job.sample != CENTRE;
        let mut color = plan.background;
        if let Some(hit) = &buf.hits[j] {
            if k.terms() {
                buf.sample_terms.fill(Vec3A::ZERO);
            }
            let surf = match &buf.prepared[j] {
                Some(p) => {
                    color = ctx.shade(p, 0, &lights.lights, &mut buf.sample_terms, counts);
                    p.surf
                }
                None => surface(k, geometry, &buf.rays[j], hit),
            };
            if aux {
                write_auxiliary(ctx, band, tile.offset(i, width), (&buf.rays[j], hit), &surf);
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
        buf.sums[i].hits += u32::from(buf.hits[j].is_some());
        if k.terms() {
            for (acc, t) in buf.terms[i * slots..(i + 1) * slots]
                .iter_mut()
                .zip(&buf.sample_terms)
            {
                *acc = saturate(*acc + *t);
            }
        }
    }
    stats.shade += t1.elapsed();
    stats.samples += jobs.iter().filter(|j| j.sample != CENTRE).count() as u64;
}

/// The auxiliary outputs of one hit at band offset `p`.
#[inline(always)]
fn write_auxiliary<K: Kernel>(
    ctx: &Ctx<K>,
    band: &mut Band,
    p: usize,
    (ray, hit): (&Ray, &Hit),
    surf: &Surface,
) {
    let plan = ctx.plan;
    let o = &plan.outputs;
    if o.uv {
        let mesh = ctx.geometry.mesh(surf.instance);
        let bary = (f64::from(hit.u), f64::from(hit.v));
        if let Some([u, v]) = varying::uv_at(mesh, surf.face, bary) {
            band.uv[2 * p..2 * p + 2].copy_from_slice(&[u as f32, v as f32]);
        }
    }
    if o.albedo {
        let m = ctx.material(&HitOn {
            instance: surf.instance,
            face: surf.face,
            tri: &ctx.geometry.vertices(hit),
            bary: (hit.u, hit.v),
            dir: ray.direction,
            width: plan.cone.0 + plan.cone.1 * hit.t,
        });
        band.albedo[3 * p..3 * p + 3].copy_from_slice(&m.diffuse.to_array());
    }
    if o.depth {
        band.depth[p] = hit.t * plan.depth_scale;
    }
    if o.depth_z {
        // The cosine to the axis, clamped: rounding may put a unit dot product past 1.
        let cos = ray.direction.dot(plan.forward).clamp(0.0, 1.0);
        band.depth_z[p] = hit.t * plan.depth_scale * cos;
    }
    if o.position {
        let (origin, scale) = plan.world;
        let world = origin + surf.at.point.as_dvec3() / scale;
        band.position[3 * p..3 * p + 3].copy_from_slice(&world.as_vec3().to_array());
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

/// A batch and the job of each of its lanes.
type Slots = [usize; shade::WIDTH];

/// The batch that takes the pass's next hit: the last of the `count` in use, or, when it is
/// full, the next one of `all` (cleared; added if `all` has no more).
#[inline(always)]
fn next_lane<'a>(all: &'a mut Vec<(Batch, Slots)>, count: &mut usize) -> &'a mut (Batch, Slots) {
    if *count == 0 || all[*count - 1].0.len == shade::WIDTH {
        if *count == all.len() {
            all.push(Default::default());
        }
        all[*count].0.clear();
        *count += 1;
    }
    &mut all[*count - 1]
}

/// `run_pass`'s shading for kernels without per-term outputs: the hits' shading points eight
/// at a time through `shade::shade` (the same light sum as `Ctx::shade` over lanes), their
/// mirror rays bounce by bounce (`shade_hits`), then each job's colour into its pixel's sum, in
/// job order.
#[allow(clippy::too_many_arguments)]
fn shade_batched<K: Kernel>(
    ctx: &Ctx<K>,
    band: &mut Band,
    tile: &Tile,
    width: usize,
    jobs: &[Job],
    aux: bool,
    buf: &mut TileBuffers,
    counts: &mut Secondary,
) {
    let n = jobs.len();
    if ctx.k.reflections() && buf.waves.len() < ctx.plan.max_depth as usize {
        buf.waves
            .resize_with(ctx.plan.max_depth as usize, Default::default);
    }
    let centre = jobs
        .iter()
        .enumerate()
        .filter(|(_, j)| j.sample == CENTRE)
        .fold(0, |m, (i, _)| m | 1 << i);
    let level = Level {
        rays: &buf.rays[..n],
        hits: &buf.hits[..n],
        cone: Cone::All(ctx.plan.cone.0),
        depth: 0,
        skip: centre,
    };
    let aux = aux.then_some(Aux {
        band,
        tile,
        width,
        jobs,
    });
    let scratch = (&mut buf.batches, &mut buf.shadows, &mut buf.lights);
    let colors = shade_hits(ctx, level, aux, scratch, &mut buf.waves, counts);
    for (j, job) in jobs.iter().enumerate() {
        if job.sample != CENTRE {
            let sum = &mut buf.sums[job.pixel as usize];
            sum.add(colors[j]);
            sum.hits += u32::from(buf.hits[j].is_some());
        }
    }
}

/// One bounce of a tile's mirror rays: the rays (traced together), their hits, and the lights
/// of those hits, kept from tile to tile as the camera rays' are.
struct Wave {
    rays: [Ray; TILE_PIXELS],
    hits: [Option<Hit>; TILE_PIXELS],
    /// The entry of the bounce before (the job, for the first bounce) each ray leaves.
    parent: [u8; TILE_PIXELS],
    /// The width of each ray's cone at its origin.
    cone: [f32; TILE_PIXELS],
    lights: Selection,
}

impl Default for Wave {
    fn default() -> Self {
        Wave {
            rays: [new_ray(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY); TILE_PIXELS],
            hits: [None; TILE_PIXELS],
            parent: [0; TILE_PIXELS],
            cone: [0.0; TILE_PIXELS],
            lights: Selection::default(),
        }
    }
}

/// The width of the rays' cones at their origins.
#[derive(Clone, Copy)]
enum Cone<'a> {
    /// One for every ray (camera rays).
    All(f32),
    /// One per ray (mirror rays).
    Each(&'a [f32]),
}

/// The rays of one bounce and their hits.
struct Level<'a> {
    rays: &'a [Ray],
    hits: &'a [Option<Hit>],
    cone: Cone<'a>,
    /// 0 for camera rays.
    depth: u32,
    /// Entries that add no colour (bit per entry): centre rays.
    skip: u64,
}

impl Level<'_> {
    /// The width of ray `j`'s cone at its hit `t`.
    #[inline(always)]
    fn width(&self, plan: &Plan, j: usize, t: f32) -> f32 {
        let at = match self.cone {
            Cone::All(c) => c,
            Cone::Each(c) => c[j],
        };
        at + plan.cone.1 * t
    }
}

/// Where the camera rays' auxiliary outputs go.
struct Aux<'a, 'b> {
    band: &'a mut Band<'b>,
    tile: &'a Tile,
    width: usize,
    jobs: &'a [Job],
}

/// The colour of each entry of `level` (background on a miss): the hits' local colours in
/// batches, with the pass's shadow rays traced together between a recording and a shading pass
/// (`shadows.rs`; one at a time without packets), and for hits on mirrors the next bounce:
/// their mirror rays traced as one packet (`waves[0]`, its deeper bounces in the rest), shaded
/// the same way and blended in (`model::mirror_blend`), as `Ctx::shade` does one hit at a time.
fn shade_hits<K: Kernel>(
    ctx: &Ctx<K>,
    level: Level<'_>,
    mut aux: Option<Aux<'_, '_>>,
    (all, shadows, lights): (&mut Vec<(Batch, Slots)>, &mut TileShadows, &mut Selection),
    waves: &mut [Wave],
    counts: &mut Secondary,
) -> [Vec3A; TILE_PIXELS] {
    let (k, geometry, plan) = (ctx.k, ctx.geometry, ctx.plan);
    // The pass's batches, filled in place: the tile buffers keep them (and any lobe or
    // spectral storage a batch grew) from pass to pass, so no batch is built and moved per pass.
    let mut count = 0;
    // The hits on mirrors (bit per entry) and their reflectivity.
    let (mut mirrors, mut kr) = (0u64, [Vec3A::ZERO; TILE_PIXELS]);
    // Hits on a flat BVH are resolved into shading points in lanes, unless the auxiliary
    // outputs need each one's surface here.
    let flat = geometry.flat_bvh().filter(|_| aux.is_none());
    for (j, hit) in level.hits.iter().enumerate() {
        let Some(hit) = hit else {
            continue;
        };
        let ray = &level.rays[j];
        let skip = level.skip & (1 << j) != 0;
        let width = level.width(plan, j, hit.t);
        let reflects = if let Some(bvh) = flat {
            if skip {
                continue;
            }
            let (instance, face) = geometry.locate(hit.triangle);
            let normals = if k.smooth() {
                geometry.vertex_normals(instance, face)
            } else {
                None
            };
            let tri = bvh.vertices(hit);
            let varied = k.varying().then(|| {
                ctx.material(&HitOn {
                    instance,
                    face,
                    tri,
                    bary: (hit.u, hit.v),
                    dir: ray.direction,
                    width,
                })
            });
            let m = varied.as_ref().unwrap_or(&plan.materials[instance]);
            let (batch, slot) = next_lane(all, &mut count);
            slot[batch.len] = j;
            batch.push_hit(tri, (hit.u, hit.v), ray.direction, normals, m, plan.ambient);
            m.reflects().then_some(m.reflectivity)
        } else {
            let surf = surface(k, geometry, ray, hit);
            if let Some(a) = &mut aux {
                let p = a.tile.offset(a.jobs[j].pixel as usize, a.width);
                write_auxiliary(ctx, a.band, p, (ray, hit), &surf);
            }
            if skip {
                continue;
            }
            let varied = k.varying().then(|| {
                ctx.material(&HitOn {
                    instance: surf.instance,
                    face: surf.face,
                    tri: &geometry.vertices(hit),
                    bary: (hit.u, hit.v),
                    dir: ray.direction,
                    width,
                })
            });
            let m = varied.as_ref().unwrap_or(&plan.materials[surf.instance]);
            let at = &surf.at;
            let (batch, slot) = next_lane(all, &mut count);
            slot[batch.len] = j;
            batch.push(
                at.point,
                [at.normal, at.geometric],
                at.to_eye,
                m,
                plan.ambient,
            );
            m.reflects().then_some(m.reflectivity)
        };
        if let Some(r) = reflects.filter(|_| k.reflections()) {
            mirrors |= 1 << j;
            kr[j] = r;
        }
    }
    let batches = &mut all[..count];
    if !batches.is_empty() {
        // The lights that can reach the pass's hits (`lights.rs`), from the hits resolved in
        // place: exactly the shading points the lanes shade. Mirrors read them too.
        let mut region = Region::empty(plan.light_cutoff > 0.0);
        if plan.cull_lights || mirrors != 0 {
            for (batch, _) in batches.iter_mut() {
                batch.resolve(ctx.simd, k);
            }
        }
        if plan.cull_lights {
            Batch::bound_all(ctx.simd, batches, &mut region);
        }
        if level.depth == 0 {
            ctx.select(&region, lights, counts);
        } else {
            ctx.select_for(&region, lights, counts);
        }
    }
    let lights = &lights.lights;
    let packets = k.shadows() && plan.packets && plan.shadow_packets;
    if packets {
        shadows.clear(batches.len(), lights.len());
        for (b, (batch, _)) in batches.iter().enumerate() {
            let mut record = |light, lanes: &ShadowLanes, lit| {
                shadows.record(ctx, (b, light), lanes, lit, counts);
                lit
            };
            shade::record(ctx.simd, k, (plan, lights), batch, &mut record);
        }
        shadows.trace(geometry, |slot| {
            plan.positions[plan.lights[lights[slot] as usize].index]
        });
    }
    let mut colors = [plan.background; TILE_PIXELS];
    for (b, (batch, slot)) in batches.iter().enumerate() {
        // The recorded answers, or (`layout="cwbvh"`) each lit lane's ray alone.
        let mut replay = |light, _: &ShadowLanes, lit| shadows.unoccluded(b, light, lit);
        let mut single = |_, lanes: &ShadowLanes, lit: u32| {
            let (mut bits, mut rest) = (lit, lit);
            while rest != 0 {
                let lane = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                let (point, geometric, to_light, distance) = lanes.lane(lane);
                if ctx.occluded(point, geometric, to_light, distance, counts) {
                    bits &= !(1 << lane);
                }
            }
            bits
        };
        let occluded: &mut shade::Occluded = if packets { &mut replay } else { &mut single };
        let out = shade::shade(ctx.simd, k, (plan, lights), batch, occluded);
        for (l, &j) in slot[..batch.len].iter().enumerate() {
            colors[j] = saturate(Vec3A::new(out[0][l], out[1][l], out[2][l]));
        }
    }
    if mirrors == 0 {
        return colors;
    }
    // Mirror reflection: I = (1 - kr) I_local + kr I_reflected; past max_depth the reflected
    // ray counts as escaped (background).
    let Some((wave, deeper)) = waves
        .split_first_mut()
        .filter(|_| level.depth < plan.max_depth)
    else {
        let mut rest = mirrors;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            colors[j] = model::mirror_blend(colors[j], plan.background, kr[j]);
        }
        return colors;
    };
    let mut n = 0;
    for (batch, slot) in all[..count].iter() {
        for (l, &j) in slot[..batch.len].iter().enumerate() {
            if mirrors & (1 << j) != 0 {
                let t = level.hits[j].map_or(0.0, |h| h.t);
                wave.rays[n] = mirror_ray(&batch.shading_point(l));
                wave.parent[n] = j as u8;
                wave.cone[n] = level.width(plan, j, t);
                n += 1;
            }
        }
    }
    counts.reflection += n as u64;
    let Wave {
        rays,
        hits,
        parent,
        cone,
        lights: bounce_lights,
    } = wave;
    trace(ctx, &rays[..n], &mut hits[..n]);
    let next = Level {
        rays: &rays[..n],
        hits: &hits[..n],
        cone: Cone::Each(&cone[..n]),
        depth: level.depth + 1,
        skip: 0,
    };
    let reflected = shade_hits(
        ctx,
        next,
        None,
        (all, shadows, bounce_lights),
        deeper,
        counts,
    );
    for (e, &j) in parent[..n].iter().enumerate() {
        let j = j as usize;
        colors[j] = model::mirror_blend(colors[j], reflected[e], kr[j]);
    }
    colors
}

/// The closest hits of `rays`: one packet (`Geometry::closest_hits`, through the tree over
/// instances too; the same hits as `closest_hit` ray by ray), or one ray at a time over the
/// compressed wide BVH (`layout="cwbvh"`) or the BVH over instances.
fn trace<K: Kernel>(ctx: &Ctx<K>, rays: &[Ray], hits: &mut [Option<Hit>]) {
    let geometry = ctx.geometry;
    if ctx.plan.packets {
        geometry.closest_hits(rays, hits);
    } else if let Some(bvh) = geometry.flat_bvh() {
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = bvh.closest_hit(ray);
        }
    } else {
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = geometry.closest_hit(ray);
        }
    }
}

/// The film of a tile: the box-filtered mean of each pixel's samples, for the colour and the
/// per-term outputs, and the sample counts.
pub(crate) fn write_film(
    plan: &Plan,
    band: &mut Band,
    tile: &Tile,
    width: usize,
    buf: &TileBuffers,
) {
    let outputs = &plan.outputs;
    let slots = buf.sample_terms.len();
    for i in 0..tile.count {
        let p = tile.offset(i, width);
        let sum = &buf.sums[i];
        if outputs.color {
            band.color[3 * p..3 * p + 3].copy_from_slice(&sum.mean().to_array());
        }
        if outputs.sample_count {
            band.sample_count[p] = sum.taken as i32;
        }
        if outputs.alpha {
            band.alpha[p] = sum.hits as f32 / sum.taken.max(1) as f32;
        }
        let taken = sum.taken.max(1) as f32;
        for ((_, slot), out) in outputs.terms.iter().zip(band.terms.iter_mut()) {
            let t = buf.terms[i * slots + slot] / taken;
            out[3 * p..3 * p + 3].copy_from_slice(&t.to_array());
        }
    }
}
