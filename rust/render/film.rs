//! The film: one buffer per requested output, and the disjoint row bands the workers fill.
//!
//! Data flow: `render::render` allocates a `Frame` for the plan's outputs and splits it into
//! `Band`s one tile high, the unit of parallel work; the tile loop (`render/band.rs`,
//! `render/tile.rs`) writes each tile's pixels into its band; the finished `Frame` goes back
//! to the caller, and `python/` hands its buffers to NumPy.
//!
//! Buffers are plain row-major `Vec`s (row 0 at the top) so that hand-over needs no copy. An
//! output that is not requested has an empty buffer and costs nothing.

use crate::render::plan::Outputs;
use rayon::prelude::*;

/// The rendered arrays; unrequested ones are empty.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// `3 W H` linear RGB.
    pub color: Vec<f32>,
    /// `W H` distances, infinite on a miss.
    pub depth: Vec<f32>,
    /// `3 W H` unit normals, zero on a miss.
    pub normal: Vec<f32>,
    /// `W H` instance ids, -1 on a miss.
    pub instance_id: Vec<i32>,
    /// `W H` face indices within their mesh, -1 on a miss.
    pub primitive_id: Vec<i32>,
    /// `2 W H` texture coordinates, NaN on a miss or a mesh without them.
    pub uv: Vec<f32>,
    /// `3 W H` diffuse coefficients after textures and vertex colours, background on a miss.
    pub albedo: Vec<f32>,
    /// `W H` planar depths, infinite on a miss.
    pub depth_z: Vec<f32>,
    /// `3 W H` world points, NaN on a miss.
    pub position: Vec<f32>,
    /// `W H` shares of the colour samples that hit.
    pub alpha: Vec<f32>,
    /// `W H` colour samples taken per pixel.
    pub sample_count: Vec<i32>,
    /// Per-term outputs, `3 W H` linear RGB each, named as requested.
    pub terms: Vec<(String, Vec<f32>)>,
}

/// The rows `[row0, row0 + rows)` of every buffer, for one worker.
pub struct Band<'a> {
    /// First row of the band.
    pub row0: usize,
    /// Number of rows.
    pub rows: usize,
    /// Colour of the band's pixels (empty if not requested).
    pub color: &'a mut [f32],
    /// Depth of the band's pixels.
    pub depth: &'a mut [f32],
    /// Normals of the band's pixels.
    pub normal: &'a mut [f32],
    /// Instance ids of the band's pixels.
    pub instance_id: &'a mut [i32],
    /// Face indices of the band's pixels.
    pub primitive_id: &'a mut [i32],
    /// Texture coordinates of the band's pixels.
    pub uv: &'a mut [f32],
    /// Albedo of the band's pixels.
    pub albedo: &'a mut [f32],
    /// Planar depth of the band's pixels.
    pub depth_z: &'a mut [f32],
    /// World points of the band's pixels.
    pub position: &'a mut [f32],
    /// Coverage of the band's pixels.
    pub alpha: &'a mut [f32],
    /// Samples taken at the band's pixels.
    pub sample_count: &'a mut [i32],
    /// Per-term outputs of the band's pixels, in `Outputs::terms` order.
    pub terms: Vec<&'a mut [f32]>,
}

/// `n` consecutive slices of `per` elements each (all empty when `buf` is empty).
pub fn split<T>(buf: &mut [T], per: usize, n: usize) -> Vec<&mut [T]> {
    if buf.is_empty() {
        return (0..n).map(|_| <&mut [T]>::default()).collect();
    }
    buf.chunks_mut(per).collect()
}

/// `len` copies of `value`, written by the current rayon pool's threads: a 1080p colour buffer
/// is 25 MB, and filling it on one thread would cost about 5% of a bunny frame at 2 threads.
fn filled<T: Copy + Send + Sync>(value: T, len: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(len);
    v.par_extend(rayon::iter::repeat_n(value, len));
    v
}

impl Frame {
    /// Allocates the requested buffers, filled with their miss values (`background` is the
    /// albedo's).
    pub fn new(width: usize, height: usize, outputs: &Outputs, background: [f32; 3]) -> Self {
        let n = width * height;
        let take = |on: bool, len: usize| if on { len } else { 0 };
        Frame {
            width,
            height,
            color: filled(0.0, take(outputs.color, 3 * n)),
            depth: filled(f32::INFINITY, take(outputs.depth, n)),
            normal: filled(0.0, take(outputs.normal, 3 * n)),
            instance_id: filled(-1, take(outputs.instance_id, n)),
            primitive_id: filled(-1, take(outputs.primitive_id, n)),
            uv: filled(f32::NAN, take(outputs.uv, 2 * n)),
            depth_z: filled(f32::INFINITY, take(outputs.depth_z, n)),
            position: filled(f32::NAN, take(outputs.position, 3 * n)),
            alpha: filled(0.0, take(outputs.alpha, n)),
            albedo: if outputs.albedo {
                let mut a = Vec::with_capacity(3 * n);
                a.par_extend(rayon::iter::repeat_n(background, n).flatten_iter());
                a
            } else {
                Vec::new()
            },
            sample_count: filled(0, take(outputs.sample_count, n)),
            terms: outputs
                .terms
                .iter()
                .map(|(name, _)| (name.clone(), filled(0.0, 3 * n)))
                .collect(),
        }
    }

    /// Splits every buffer into bands of `band_rows` rows (the last may be shorter).
    pub fn bands(&mut self, band_rows: usize) -> Vec<Band<'_>> {
        let w = self.width;
        let n = self.height.div_ceil(band_rows);
        let color = split(&mut self.color, 3 * w * band_rows, n);
        let depth = split(&mut self.depth, w * band_rows, n);
        let normal = split(&mut self.normal, 3 * w * band_rows, n);
        let instance_id = split(&mut self.instance_id, w * band_rows, n);
        let primitive_id = split(&mut self.primitive_id, w * band_rows, n);
        let sample_count = split(&mut self.sample_count, w * band_rows, n);
        let mut uv = split(&mut self.uv, 2 * w * band_rows, n).into_iter();
        let mut albedo = split(&mut self.albedo, 3 * w * band_rows, n).into_iter();
        let mut depth_z = split(&mut self.depth_z, w * band_rows, n).into_iter();
        let mut position = split(&mut self.position, 3 * w * band_rows, n).into_iter();
        let mut alpha = split(&mut self.alpha, w * band_rows, n).into_iter();
        let mut terms: Vec<std::vec::IntoIter<&mut [f32]>> = self
            .terms
            .iter_mut()
            .map(|(_, t)| split(t, 3 * w * band_rows, n).into_iter())
            .collect();
        let parts = color
            .into_iter()
            .zip(depth)
            .zip(normal)
            .zip(instance_id)
            .zip(primitive_id)
            .zip(sample_count);
        parts
            .enumerate()
            .map(
                |(i, (((((color, depth), normal), instance_id), primitive_id), sample_count))| {
                    Band {
                        row0: i * band_rows,
                        rows: band_rows.min(self.height - i * band_rows),
                        color,
                        depth,
                        normal,
                        instance_id,
                        primitive_id,
                        uv: uv.next().unwrap_or_default(),
                        albedo: albedo.next().unwrap_or_default(),
                        depth_z: depth_z.next().unwrap_or_default(),
                        position: position.next().unwrap_or_default(),
                        alpha: alpha.next().unwrap_or_default(),
                        sample_count,
                        terms: terms
                            .iter_mut()
                            .map(|t| t.next().unwrap_or_default())
                            .collect(),
                    }
                },
            )
            .collect()
    }
}

/// 8-bit codes of linear values through a table over their float bits (how the viewer makes a
/// frame's colour 8-bit, `phongtrace/viewer/image.py`, which builds the table): a value is
/// clamped to [0, 1] by its bits (NaN and negative values, whose patterns lie above +inf's, to
/// 0), its bucket is `bits >> shift`, and its code is the bucket's `first` code, plus one from
/// the bucket's `step` pattern on. A table shorter than `1.0`'s bucket is the caller's error.
pub fn codes_by_table(linear: &[f32], (first, step, shift): (&[u8], &[u32], u32), out: &mut [u8]) {
    const ONE: u32 = 0x3f80_0000;
    const INFINITY: u32 = 0x7f80_0000;
    debug_assert!(first.len() > (ONE >> shift) as usize && step.len() == first.len());
    let code = |v: f32| {
        let bits = v.to_bits();
        let clamped = if bits > INFINITY { 0 } else { bits.min(ONE) };
        let bucket = (clamped >> shift) as usize;
        first[bucket] + u8::from(clamped >= step[bucket])
    };
    const CHUNK: usize = 1 << 15;
    out.par_chunks_mut(CHUNK)
        .zip(linear.par_chunks(CHUNK))
        .for_each(|(out, linear)| {
            for (o, &v) in out.iter_mut().zip(linear) {
                *o = code(v);
            }
        });
}
