//! Pixel sample positions: the centre at 1 spp, correlated multi-jittered samples above.
//!
//! Kensler (2013), "Correlated Multi-Jittered Sampling" (Pixar TM 13-01): `spp` samples on an
//! `m x n` grid with `m n = spp` (`m` the largest divisor of `spp` up to its square root, see
//! `grid`), each jittered inside its cell and stratified in x and y alike; permutations come
//! from a hash of the pixel and the seed, so the pattern depends only on (seed, pixel, sample),
//! never on threads or tile order.
//!
//! `Sampler::Random` (independent uniform positions, the baseline stratification is measured
//! against) and the sample order of adaptive sampling (`adaptive_order`) live here too.
//!
//! Data flow: `python/` parses the user's sampler name (`Sampler::parse`) into the `Plan`
//! (`render/plan.rs`, which also takes `adaptive_order` once per render); the tile loop
//! (`render/tile.rs`) asks `sampled_offset` for each camera ray's position in its pixel, and
//! `precise.rs` asks the same functions, so both precisions sample the same points.

/// How sample positions are spread over a pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sampler {
    /// Correlated multi-jittered: stratified in 2D and in x and y alone.
    #[default]
    Stratified,
    /// Independent uniform positions (no stratification): the baseline.
    Random,
}

impl Sampler {
    /// Parses the user-facing name.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "stratified" => Some(Self::Stratified),
            "random" => Some(Self::Random),
            _ => None,
        }
    }
}

/// The order adaptive sampling takes the `spp` samples of a pixel's pattern in, and how many
/// of them (the first `base`) every pixel gets before it decides where to spend the rest.
///
/// The base samples are `m` of the pattern's `m x n` cells (`grid`), one in each column
/// and each in another row (n-rooks), so they are stratified in x and in y on their own; the
/// refining samples are the rest of the same pattern. A pixel that is refined therefore gets
/// exactly the samples of a uniform `spp` render. Fewer than 4 base samples cannot tell an edge
/// from noise, so a budget below 16 is taken whole.
pub fn adaptive_order(spp: u32) -> (Vec<u32>, u32) {
    let (m, n) = grid(spp);
    if m < 4 {
        return ((0..spp).collect(), spp);
    }
    // Column c, row c n / m: distinct rows since n >= m.
    let mut base: Vec<u32> = (0..m).map(|c| (c * n / m) * m + c).collect();
    base.sort_unstable();
    let count = m;
    let rest: Vec<u32> = (0..spp)
        .filter(|s| base.binary_search(s).is_err())
        .collect();
    base.extend(rest);
    (base, count)
}

/// The `m x n` cell grid of a `spp`-sample pattern: `m n = spp` exactly, `m <= n`, as square as
/// the divisors of `spp` allow (a prime `spp` gives `1 x spp`, still stratified in x and y). A
/// grid with cells left over would leave them in its last row, every pixel alike: a bias.
pub fn grid(spp: u32) -> (u32, u32) {
    let mut m = (spp as f64).sqrt() as u32;
    while m > 1 && spp % m != 0 {
        m -= 1;
    }
    let m = m.max(1);
    (m, spp / m)
}

/// Kensler's hashed permutation of `i` in `0..len` with pattern `p`.
fn permute(mut i: u32, len: u32, p: u32) -> u32 {
    let mut w = len - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dcb303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e501cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860a3df);
        i &= w;
        i ^= i >> 5;
        if i < len {
            break;
        }
    }
    (i.wrapping_add(p)) % len
}

/// Kensler's hashed float in `[0, 1)`.
fn randfloat(mut i: u32, p: u32) -> f32 {
    i ^= p;
    i ^= i >> 17;
    i ^= i >> 10;
    i = i.wrapping_mul(0xb36534e5);
    i ^= i >> 12;
    i ^= i >> 21;
    i = i.wrapping_mul(0x93fc4795);
    i ^= 0xdf6e307f;
    i ^= i >> 17;
    i = i.wrapping_mul(1 | p >> 18);
    (i >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The pattern id of one pixel: a 32-bit mix of the seed and the pixel index.
pub fn pattern(seed: u64, pixel: u64) -> u32 {
    // SplitMix64 finaliser.
    let mut z = seed ^ pixel.wrapping_mul(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    (z ^ (z >> 31)) as u32
}

/// Offset in `[0, 1)^2` inside the pixel of sample `s` of `spp` (the centre when `spp == 1`).
pub fn offset(s: u32, spp: u32, p: u32) -> (f32, f32) {
    if spp == 1 {
        return (0.5, 0.5);
    }
    let (m, n) = grid(spp);
    let sx = permute(s % m, m, p.wrapping_mul(0xa511e9b3));
    let sy = permute(s / m, n, p.wrapping_mul(0x63d83595));
    let jx = randfloat(s, p.wrapping_mul(0xa399d265));
    let jy = randfloat(s, p.wrapping_mul(0x711ad6a5));
    let x = ((s % m) as f32 + (sy as f32 + jx) / n as f32) / m as f32;
    let y = ((s / m) as f32 + (sx as f32 + jy) / m as f32) / n as f32;
    (x.min(1.0 - f32::EPSILON), y.min(1.0 - f32::EPSILON))
}

/// Offset of sample `s` of `spp` with `sampler` (the centre when `spp == 1`, for both).
pub fn sampled_offset(sampler: Sampler, s: u32, spp: u32, p: u32) -> (f32, f32) {
    match sampler {
        _ if spp == 1 => (0.5, 0.5),
        Sampler::Stratified => offset(s, spp, p),
        Sampler::Random => (
            randfloat(s, p.wrapping_mul(0x2c1b3c6d)),
            randfloat(s, p.wrapping_mul(0x297a2d39)),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_stratified_in_both_axes() {
        for spp in [2u32, 4, 7, 8, 12, 16, 32, 64, 128] {
            let (m, n) = grid(spp);
            assert_eq!(m * n, spp);
            let (m, n) = (m as usize, n as usize);
            let mut cols = vec![0; spp as usize];
            let mut rows = vec![0; spp as usize];
            let mut cells = vec![0; spp as usize];
            for s in 0..spp {
                let (x, y) = offset(s, spp, pattern(7, 123));
                assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                cols[(x * spp as f32) as usize] += 1;
                rows[(y * spp as f32) as usize] += 1;
                cells[(y * n as f32) as usize * m + (x * m as f32) as usize] += 1;
            }
            assert!(cols.iter().all(|&c| c == 1), "spp {spp}: x strata {cols:?}");
            assert!(rows.iter().all(|&c| c == 1), "spp {spp}: y strata {rows:?}");
            assert!(cells.iter().all(|&c| c == 1), "spp {spp}: cells {cells:?}");
        }
    }

    #[test]
    fn centre_at_one_sample_and_deterministic() {
        assert_eq!(offset(0, 1, 99), (0.5, 0.5));
        assert_eq!(offset(3, 8, pattern(1, 2)), offset(3, 8, pattern(1, 2)));
        assert_ne!(offset(3, 8, pattern(1, 2)), offset(3, 8, pattern(2, 2)));
    }

    #[test]
    fn random_samples_are_in_the_pixel_and_not_stratified() {
        let p = pattern(3, 5);
        let xs: Vec<f32> = (0..64)
            .map(|s| sampled_offset(Sampler::Random, s, 64, p).0)
            .collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        // 64 independent positions leave some of 64 x-strata empty (all filled has odds 64!/64^64).
        let mut cols = [0; 64];
        for x in &xs {
            cols[(x * 64.0) as usize] += 1;
        }
        assert!(cols.contains(&0));
        assert_eq!(sampled_offset(Sampler::Random, 0, 1, p), (0.5, 0.5));
    }

    #[test]
    fn adaptive_order_is_a_permutation_with_n_rooks_base() {
        for spp in [2u32, 7, 8, 10, 16, 50, 64, 128, 256] {
            let (order, base) = adaptive_order(spp);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..spp).collect::<Vec<_>>(), "spp {spp}");
            let (m, _) = grid(spp);
            if m < 4 {
                assert_eq!(base, spp);
                continue;
            }
            assert_eq!(base, m, "spp {spp}");
            // One base sample per column of cells, and no two in the same row.
            let cols: Vec<u32> = order[..base as usize].iter().map(|s| s % m).collect();
            let mut rows: Vec<u32> = order[..base as usize].iter().map(|s| s / m).collect();
            let mut c = cols.clone();
            c.sort_unstable();
            assert_eq!(c, (0..m).collect::<Vec<_>>());
            rows.dedup();
            assert_eq!(rows.len() as u32, base);
        }
    }
}
