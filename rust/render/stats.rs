//! What a render reports while it runs (`Progress`: rows done, a cancel request) and when it
//! ends (`Stats`: time per phase and rays by kind), summed over bands.

use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Duration;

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
    /// Tile passes that shaded hits, and the lights they shaded in all (`render/lights.rs`).
    pub light_selections: u64,
    pub lights_shaded: u64,
    /// The largest bound, over tile passes and mirror hits, of what the light cutoff skipped.
    pub cutoff_bound: f32,
}

impl Stats {
    /// Adds another part's counts and times (not its wall clock).
    pub(crate) fn add(&mut self, other: &Stats) {
        self.trace += other.trace;
        self.shade += other.shade;
        self.camera_rays += other.camera_rays;
        self.shadow_rays += other.shadow_rays;
        self.reflection_rays += other.reflection_rays;
        self.samples += other.samples;
        self.light_selections += other.light_selections;
        self.lights_shaded += other.lights_shaded;
        self.cutoff_bound = self.cutoff_bound.max(other.cutoff_bound);
    }

    /// The mean number of lights a tile pass shaded (0 if none shaded a hit).
    pub fn lights_per_tile(&self) -> f64 {
        self.lights_shaded as f64 / self.light_selections.max(1) as f64
    }
}
