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
    }
}
