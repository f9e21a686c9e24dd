//! Pixel sample positions: the centre at 1 spp, correlated multi-jittered samples above.
//!
//! Kensler (2013), "Correlated Multi-Jittered Sampling" (Pixar TM 13-01): `spp` samples on an
//! `m x n` grid (`m = floor(sqrt(spp))`, `n = ceil(spp / m)`), each jittered inside its cell and
//! stratified in x and y alike; permutations come from a hash of the pixel and the seed, so the
//! pattern depends only on (seed, pixel, sample), never on threads or tile order. When
//! `spp < m n` (not a rectangle) the first `spp` samples of the grid are taken.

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
    let m = (spp as f32).sqrt() as u32;
    let n = spp.div_ceil(m);
    let sx = permute(s % m, m, p.wrapping_mul(0xa511e9b3));
    let sy = permute(s / m, n, p.wrapping_mul(0x63d83595));
    let jx = randfloat(s, p.wrapping_mul(0xa399d265));
    let jy = randfloat(s, p.wrapping_mul(0x711ad6a5));
    let x = ((s % m) as f32 + (sy as f32 + jx) / n as f32) / m as f32;
    let y = ((s / m) as f32 + (sx as f32 + jy) / m as f32) / n as f32;
    (x.min(1.0 - f32::EPSILON), y.min(1.0 - f32::EPSILON))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_stratified_in_both_axes() {
        for spp in [4u32, 16, 64] {
            let m = (spp as f32).sqrt() as usize;
            let mut cols = vec![0; spp as usize];
            let mut cells = vec![0; spp as usize];
            for s in 0..spp {
                let (x, y) = offset(s, spp, pattern(7, 123));
                assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                cols[(x * spp as f32) as usize] += 1;
                cells[(y * m as f32) as usize * m + (x * m as f32) as usize] += 1;
            }
            assert!(cols.iter().all(|&c| c == 1), "x strata {cols:?}");
            assert!(cells.iter().all(|&c| c == 1), "cells {cells:?}");
        }
    }

    #[test]
    fn centre_at_one_sample_and_deterministic() {
        assert_eq!(offset(0, 1, 99), (0.5, 0.5));
        assert_eq!(offset(3, 8, pattern(1, 2)), offset(3, 8, pattern(1, 2)));
        assert_ne!(offset(3, 8, pattern(1, 2)), offset(3, 8, pattern(2, 2)));
    }
}
