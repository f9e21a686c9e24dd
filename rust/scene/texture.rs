//! Textures as data: a validated image of linear texel values with its mip pyramid, and how it
//! is looked up (wrap mode, filter, a colour factor and a uv transform).
//!
//! Made once, before a render (`Image::new` validates and builds the pyramid); `Texture::sample`
//! is the per-hit lookup the shader calls, for the f32 renderer and the f64 reference alike, so it
//! computes in f64, never allocates and never fails.
//!
//! Conventions (OBJ/OpenGL): u to the right, v up, (0, 0) the image's bottom-left corner, so the
//! centre of texel (row r, column c) of an H x W image is `u = (c + 0.5) / W`,
//! `v = 1 - (r + 0.5) / H`; row 0 of the stored data is the image's top row. Wrap modes extend
//! the image to the whole plane (repeat: period 1; clamp: the edge texels; mirror: mirrored
//! repeat, period 2). Both axes are handled alike, in image units from the top-left corner:
//! `u` across, `s = 1 - v` down. Nearest takes the cell `[k, k + 1)` of the extended image that
//! holds the point; bilinear first moves the coordinate into [0, 1] with the wrap mode, which gives
//! the values of the extended image, because it is periodic (and for mirror symmetric about
//! every integer), or constant outside [0, 1] (clamp), and bilinear filtering is continuous.

use std::fmt;
use std::sync::Arc;

use crate::error::{Error, Result};

/// How coordinates outside [0, 1] map onto the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// The image tiles the plane (the fractional part of the coordinate).
    Repeat,
    /// The edge texels extend outwards.
    Clamp,
    /// Mirrored repeat: the image, then its mirror image, period 2.
    Mirror,
}

impl Wrap {
    /// Every name `parse` accepts, in declaration order.
    pub const NAMES: [&'static str; 3] = ["repeat", "clamp", "mirror"];

    /// The wrap mode called `name` (`"repeat"`, `"clamp"` or `"mirror"`).
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "repeat" => Some(Wrap::Repeat),
            "clamp" => Some(Wrap::Clamp),
            "mirror" => Some(Wrap::Mirror),
            _ => None,
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Wrap::Repeat => "repeat",
            Wrap::Clamp => "clamp",
            Wrap::Mirror => "mirror",
        }
    }

    /// The coordinate `t` moved into [0, 1] where the image has the same value (0 if not finite).
    #[inline]
    fn reduce(self, t: f64) -> f64 {
        if !t.is_finite() {
            return 0.0;
        }
        match self {
            // t - floor(t) is in [0, 1]: it rounds to 1.0 only for tiny negative t.
            Wrap::Repeat => t - t.floor(),
            Wrap::Clamp => t.clamp(0.0, 1.0),
            // Period 2, then fold [1, 2] back onto [0, 1].
            Wrap::Mirror => {
                let r = t - 2.0 * (0.5 * t).floor();
                if r > 1.0 {
                    2.0 - r
                } else {
                    r
                }
            }
        }
    }

    /// The stored index of the texel whose cell `[k, k + 1)` of the extended row of `n` (`size`
    /// as f64) holds `t n`, for `t` in image units (0 if not finite).
    #[inline]
    fn cell(self, t: f64, n: usize, size: f64) -> usize {
        let t = if t.is_finite() { t } else { 0.0 };
        match self {
            // fract(t) rounds to 1.0 only for tiny negative t, which is in the last cell.
            Wrap::Repeat => (((t - t.floor()) * size) as usize).min(n - 1),
            Wrap::Clamp => ((t.clamp(0.0, 1.0) * size) as usize).min(n - 1),
            // Cells 0..2n of one period, n..2n the mirror image; 2n (rounded) is cell -1, i.e. 0.
            Wrap::Mirror => {
                let k = ((t - 2.0 * (0.5 * t).floor()) * size) as usize;
                if k < n {
                    k
                } else {
                    (2 * n - 1).saturating_sub(k)
                }
            }
        }
    }

    /// The stored index of texel `i - 1` of a row of `n`, for `i` in `0..=n + 1` (so texels -1
    /// to `n` of the extended row: after `reduce`, lookups never reach further).
    #[inline]
    fn texel(self, i: usize, n: usize) -> usize {
        if i == 0 {
            // texel -1
            match self {
                Wrap::Repeat => n - 1,
                Wrap::Clamp | Wrap::Mirror => 0,
            }
        } else if i > n {
            // texel n
            match self {
                Wrap::Repeat => 0,
                Wrap::Clamp | Wrap::Mirror => n - 1,
            }
        } else {
            i - 1
        }
    }
}

/// How texels are combined into the value at a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// The texel whose cell contains the point.
    Nearest,
    /// The 4 texels around the point, weighted by distance to their centres.
    Bilinear,
    /// Bilinear in the two mip levels that bracket the pixel's footprint, blended.
    Trilinear,
}

impl Filter {
    /// Every name `parse` accepts, in declaration order.
    pub const NAMES: [&'static str; 3] = ["nearest", "bilinear", "trilinear"];

    /// The filter called `name` (`"nearest"`, `"bilinear"` or `"trilinear"`).
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "nearest" => Some(Filter::Nearest),
            "bilinear" => Some(Filter::Bilinear),
            "trilinear" => Some(Filter::Trilinear),
            _ => None,
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Filter::Nearest => "nearest",
            Filter::Bilinear => "bilinear",
            Filter::Trilinear => "trilinear",
        }
    }
}

/// One level of the pyramid: `width * height * channels` texel values, top row first.
struct Level {
    width: usize,
    height: usize,
    /// `width` and `height` as f64, converted once rather than per lookup.
    size: [f64; 2],
    data: Vec<f32>,
}

/// Linear texel values, row 0 = the image's TOP row, with its mip pyramid (level 0 = the image).
pub struct Image {
    channels: usize,
    /// Level 0 is the image; each next one halves both sizes (rounded down, at least 1) down to 1x1.
    levels: Vec<Level>,
    /// `0.5 log2(W H)` of level 0, the size term of the mip level.
    half_log2_area: f64,
}

impl fmt::Debug for Image {
    // The sizes, not the texels.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Image")
            .field("width", &self.width())
            .field("height", &self.height())
            .field("channels", &self.channels)
            .field("levels", &self.levels.len())
            .finish()
    }
}

/// Box-filter taps of one axis of a level halved from `n` texels to `max(n / 2, 1)`: for each
/// new texel, the old ones it covers and their weights (the length of overlap over `n / m`).
/// Exact for odd `n`: the 3 texels of `n = 3` have weights 1/3 each, `n = 5` gives
/// (2, 2, 1) / 5 and (1, 2, 2) / 5.
fn box_taps(n: usize) -> Vec<Vec<(usize, f64)>> {
    let m = (n / 2).max(1);
    // New texel i covers [i n, (i + 1) n] and old texel j covers [j m, (j + 1) m], in units of
    // 1/m old texels, so overlaps are integers and each new texel's weights add up to 1.
    (0..m)
        .map(|i| {
            let (lo, hi) = (i * n, (i + 1) * n);
            (lo / m..hi.div_ceil(m))
                .map(|j| {
                    let overlap = hi.min((j + 1) * m) - lo.max(j * m);
                    (j, overlap as f64 / n as f64)
                })
                .collect()
        })
        .collect()
}

impl Level {
    fn new(width: usize, height: usize, data: Vec<f32>) -> Level {
        Level {
            width,
            height,
            size: [width as f64, height as f64],
            data,
        }
    }

    /// The next level of the pyramid: a 2x2 box average in linear values (exact for odd sizes).
    fn halve(&self, channels: usize) -> Level {
        let (cols, rows) = (box_taps(self.width), box_taps(self.height));
        let mut data = Vec::with_capacity(cols.len() * rows.len() * channels);
        for row in &rows {
            for col in &cols {
                let mut sum = [0.0f64; 3];
                for &(r, wr) in row {
                    for &(c, wc) in col {
                        let at = (r * self.width + c) * channels;
                        for (k, s) in sum[..channels].iter_mut().enumerate() {
                            *s += wr * wc * f64::from(self.data[at + k]);
                        }
                    }
                }
                data.extend(sum[..channels].iter().map(|&s| s as f32));
            }
        }
        Level::new(cols.len(), rows.len(), data)
    }
}

impl Image {
    /// channels is 1 or 3; data is width*height*channels linear values, row-major, top row first.
    pub fn new(width: usize, height: usize, channels: usize, data: Vec<f32>) -> Result<Image> {
        if width == 0 || height == 0 {
            return Err(Error::value(
                "texture",
                format!("must have at least one texel, got {width} x {height}"),
            ));
        }
        if channels != 1 && channels != 3 {
            return Err(Error::value(
                "texture",
                format!("must have 1 or 3 channels, got {channels}"),
            ));
        }
        let expected = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(channels));
        if expected != Some(data.len()) {
            return Err(Error::value(
                "texture",
                format!(
                    "must hold {width} x {height} x {channels} values, got {}",
                    data.len()
                ),
            ));
        }
        if let Some(i) = data.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            let texel = i / channels;
            return Err(Error::value(
                "texture",
                format!(
                    "must hold finite values >= 0, texel (row {}, column {}) channel {} is {}",
                    texel / width,
                    texel % width,
                    i % channels,
                    data[i]
                ),
            ));
        }
        let mut levels = vec![Level::new(width, height, data)];
        while let Some(last) = levels.last().filter(|l| l.width > 1 || l.height > 1) {
            let next = last.halve(channels);
            levels.push(next);
        }
        Ok(Image {
            channels,
            levels,
            half_log2_area: 0.5 * ((width as f64) * (height as f64)).log2(),
        })
    }

    /// Width of the image (level 0) in texels.
    pub fn width(&self) -> usize {
        self.levels[0].width
    }

    /// Height of the image (level 0) in texels.
    pub fn height(&self) -> usize {
        self.levels[0].height
    }

    /// Values per texel: 1 (grey) or 3 (RGB).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Number of mip levels, the image included (1 for a 1x1 image).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Bytes held by all levels (for stats: a texture used many times is stored once).
    pub fn bytes(&self) -> usize {
        self.levels
            .iter()
            .map(|l| l.data.len() * std::mem::size_of::<f32>())
            .sum()
    }

    /// Width, height and values of `level` (0 = the image), top row first.
    pub fn level(&self, level: usize) -> Option<(usize, usize, &[f32])> {
        self.levels
            .get(level)
            .map(|l| (l.width, l.height, l.data.as_slice()))
    }

    /// Texel `index` (row-major) of `level` as RGB (a grey texel in all three).
    #[inline]
    fn fetch(&self, level: &Level, index: usize) -> [f64; 3] {
        if self.channels == 3 {
            let t = &level.data[3 * index..3 * index + 3];
            [f64::from(t[0]), f64::from(t[1]), f64::from(t[2])]
        } else {
            [f64::from(level.data[index]); 3]
        }
    }

    /// The texel whose cell of the extended image holds `(u, s)` (s = 1 - v: down from the top).
    #[inline]
    fn nearest(&self, level: &Level, u: f64, s: f64, wrap: Wrap) -> [f64; 3] {
        let col = wrap.cell(u, level.width, level.size[0]);
        let row = wrap.cell(s, level.height, level.size[1]);
        self.fetch(level, row * level.width + col)
    }

    /// Bilinear interpolation between the 4 texel centres around `(u, s)`, both reduced to [0, 1]
    /// (s = 1 - v: down from the top).
    #[inline]
    fn bilinear(&self, level: &Level, u: f64, s: f64, wrap: Wrap) -> [f64; 3] {
        // x = u W - 0.5, y = s H - 0.5; texels floor(x), floor(x) + 1, weight fract(x). x + 1 is
        // in [0.5, W + 0.5], so truncating it is floor(x) + 1, the index Wrap::texel reads.
        let (x1, y1) = (u * level.size[0] + 0.5, s * level.size[1] + 0.5);
        let (i, j) = (
            (x1 as usize).min(level.width),
            (y1 as usize).min(level.height),
        );
        let (fx, fy) = (snap(x1 - i as f64), snap(y1 - j as f64));
        let (c0, c1) = (wrap.texel(i, level.width), wrap.texel(i + 1, level.width));
        let (r0, r1) = (wrap.texel(j, level.height), wrap.texel(j + 1, level.height));
        let w = level.width;
        let (t00, t01) = (
            self.fetch(level, r0 * w + c0),
            self.fetch(level, r0 * w + c1),
        );
        let (t10, t11) = (
            self.fetch(level, r1 * w + c0),
            self.fetch(level, r1 * w + c1),
        );
        std::array::from_fn(|k| {
            let top = (1.0 - fx) * t00[k] + fx * t01[k];
            let bottom = (1.0 - fx) * t10[k] + fx * t11[k];
            (1.0 - fy) * top + fy * bottom
        })
    }
}

/// A bilinear weight `f` in [0, 1] rounded to a multiple of 2^-32: a texel centre computed as
/// `(c + 0.5) / W` and scaled back by W can be off by an ulp or so (up to W 2^-53), and then
/// reproduces its texel exactly all the same, for sizes below 2^18. The rounding moves a value
/// by at most 2^-33 of the difference between texels (GPUs round these weights to 8 bits).
#[inline]
fn snap(f: f64) -> f64 {
    // At 2^20 the spacing of f64 is 2^-32: adding and subtracting it rounds to that grid.
    const GRID: f64 = (1u64 << 20) as f64;
    (f + GRID) - GRID
}

/// An image with how it is looked up (cheap to clone: the image is shared).
#[derive(Clone, Debug)]
pub struct Texture {
    /// The texels and their pyramid.
    pub image: Arc<Image>,
    /// How coordinates outside [0, 1] map onto the image.
    pub wrap: Wrap,
    /// How texels are combined.
    pub filter: Filter,
    /// RGB factor applied to every sample (MTL: Kd times map_Kd).
    pub scale: [f64; 3],
    /// uv' = uv * uv_scale + uv_offset before the lookup (MTL -s / -o).
    pub uv_scale: [f64; 2],
    /// Added after `uv_scale` (MTL -o).
    pub uv_offset: [f64; 2],
}

impl Texture {
    /// The filtered value at `uv` times `scale` (a one-channel image gives its value in all three).
    ///
    /// `footprint` is log2 of the pixel's footprint width in uv units (before uv_scale), from a ray
    /// cone; only Trilinear reads it (f64::NEG_INFINITY = level 0). Never NaN for finite uv; for
    /// non-finite uv it returns the value at uv (0, 0).
    #[inline]
    pub fn sample(&self, uv: [f64; 2], footprint: f64) -> [f64; 3] {
        let uv = if uv[0].is_finite() && uv[1].is_finite() {
            uv
        } else {
            [0.0, 0.0]
        };
        let u = uv[0] * self.uv_scale[0] + self.uv_offset[0];
        let s = 1.0 - (uv[1] * self.uv_scale[1] + self.uv_offset[1]);
        let (image, wrap) = (&*self.image, self.wrap);
        let value = match self.filter {
            Filter::Nearest => image.nearest(&image.levels[0], u, s, wrap),
            Filter::Bilinear => {
                image.bilinear(&image.levels[0], wrap.reduce(u), wrap.reduce(s), wrap)
            }
            Filter::Trilinear => {
                // Level lambda = footprint + 0.5 log2(W H) + 0.5 log2|s_u s_v| (Akenine-Moller
                // et al., Ray Tracing Gems ch. 20), clamped to the pyramid (NaN -> level 0).
                let scale = (self.uv_scale[0] * self.uv_scale[1]).abs().log2();
                let lambda = footprint + image.half_log2_area + 0.5 * scale;
                let top = (image.levels.len() - 1) as f64;
                let lambda = if lambda > 0.0 { lambda.min(top) } else { 0.0 };
                let fine = lambda as usize;
                let t = lambda - fine as f64;
                let (u, s) = (wrap.reduce(u), wrap.reduce(s));
                let a = image.bilinear(&image.levels[fine], u, s, wrap);
                if t == 0.0 {
                    a
                } else {
                    let b = image.bilinear(&image.levels[fine + 1], u, s, wrap);
                    std::array::from_fn(|k| (1.0 - t) * a[k] + t * b[k])
                }
            }
        };
        std::array::from_fn(|k| value[k] * self.scale[k])
    }

    /// True when sample reads `footprint` (Trilinear): callers skip the ray-cone computation otherwise.
    #[inline]
    pub fn needs_footprint(&self) -> bool {
        self.filter == Filter::Trilinear
    }
}

#[cfg(test)]
#[path = "texture_tests.rs"]
mod tests;
