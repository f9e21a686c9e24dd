//! Adaptive sampling: a first pass takes the base samples of every pixel, the decision marks
//! the pixels whose samples (or whose neighbours' means) differ by more than the tolerance, and
//! a second pass takes the rest of the budget there, exactly the samples the uniform render
//! would have taken. `Phase` tells the band loop which pass it runs; the sums live frame-wide
//! between the passes because the decision looks across tiles.

use std::ops::Range;

use glam::Vec3A;
use rayon::prelude::*;

use crate::render::plan::Plan;

/// What one pixel's colour samples add up to so far (kept between the passes of adaptive
/// sampling; the per-term sums are kept beside it).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PixelSum {
    /// Sum of the colour samples.
    pub(crate) sum: Vec3A,
    /// Per-channel smallest and largest sample.
    pub(crate) lo: Vec3A,
    pub(crate) hi: Vec3A,
    /// Samples taken.
    pub(crate) taken: u32,
    /// Of those, samples whose ray hit geometry (the `alpha` output).
    pub(crate) hits: u32,
}

impl Default for PixelSum {
    fn default() -> Self {
        PixelSum {
            sum: Vec3A::ZERO,
            lo: Vec3A::INFINITY,
            hi: Vec3A::NEG_INFINITY,
            taken: 0,
            hits: 0,
        }
    }
}

impl PixelSum {
    /// Adds one colour sample; the sum saturates at the largest float, as every colour does.
    #[inline(always)]
    pub(crate) fn add(&mut self, color: Vec3A) {
        self.sum = (self.sum + color).min(Vec3A::splat(f32::MAX));
        self.lo = self.lo.min(color);
        self.hi = self.hi.max(color);
        self.taken += 1;
    }

    /// The mean of the samples taken; where the sum saturated, the largest sample (itself
    /// near the largest float), so a pixel of saturated samples stays saturated, not inf.
    pub(crate) fn mean(&self) -> Vec3A {
        let mean = self.sum / self.taken.max(1) as f32;
        Vec3A::select(self.sum.cmpge(Vec3A::splat(f32::MAX)), self.hi, mean)
    }
}

/// Which of a band's samples `render_band` takes, and where the sums between passes live.
pub(crate) enum Phase<'a> {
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

impl Phase<'_> {
    /// The indices into each pixel's sample order that this pass takes.
    pub(crate) fn samples(&self, plan: &Plan) -> Range<u32> {
        match self {
            Phase::All => 0..plan.spp,
            Phase::Base { .. } => 0..plan.base,
            Phase::Refine { .. } => plan.base..plan.spp,
        }
    }

    /// True for the one pass of a render without adaptive sampling.
    pub(crate) fn is_whole(&self) -> bool {
        matches!(self, Phase::All)
    }

    /// True when the pass samples pixel by pixel (the refining pass: a few scattered pixels
    /// still make full batches of rays, and rays of one pixel are the most coherent).
    pub(crate) fn by_pixel(&self) -> bool {
        matches!(self, Phase::Refine { .. })
    }

    /// The sums pixel `p` (an offset in the band) starts this pass with, its per-term sums
    /// written into `terms`, and whether it takes samples in this pass.
    pub(crate) fn start(&self, p: usize, terms: &mut [Vec3A]) -> (PixelSum, bool) {
        match self {
            Phase::Refine {
                sums,
                terms: kept,
                refine,
            } => {
                let slots = terms.len();
                terms.copy_from_slice(&kept[p * slots..(p + 1) * slots]);
                (sums[p], refine[p])
            }
            Phase::All | Phase::Base { .. } => {
                terms.fill(Vec3A::ZERO);
                (PixelSum::default(), true)
            }
        }
    }

    /// True when the pass keeps its sums for the next one (`keep`) instead of writing the film.
    pub(crate) fn keeps_sums(&self) -> bool {
        matches!(self, Phase::Base { .. })
    }

    /// Keeps pixel `p`'s sums (the first pass); does nothing in the other passes.
    pub(crate) fn keep(&mut self, p: usize, sum: PixelSum, terms: &[Vec3A]) {
        if let Phase::Base { sums, terms: kept } = self {
            let slots = terms.len();
            sums[p] = sum;
            kept[p * slots..(p + 1) * slots].copy_from_slice(terms);
        }
    }
}

/// Adaptive sampling's decision, per pixel of a `width`-wide image: refine where the base
/// samples spread by more than `tolerance` in some channel, or where the pixel's mean differs
/// by more than that from a neighbour's (a thin edge or highlight can slip between one
/// pixel's base samples and still show in its neighbours').
pub(crate) fn refine_mask(sums: &[PixelSum], width: usize, tolerance: f32) -> Vec<bool> {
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
