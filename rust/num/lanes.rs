//! Eight f32 lanes, the vector type of all eight-wide code, in two implementations with
//! identical IEEE results: `Avx` (one AVX register) and `Portable` (plain Rust loops).
//!
//! Data flow: the camera makes its rays eight at a time over `Lanes` (`scene/camera.rs`), the
//! packet traversal tests 8 rays or 8 triangles at once (`accel/packet.rs`), and the shading
//! model runs on eight hits through `Real` (`num/real.rs`, `shade/batch.rs`). Each caller
//! compiles its code twice, over `Avx` inside a `#[target_feature(enable = "avx2")]` function
//! and over `Portable`, and `num/simd.rs` picks one at run time.
//!
//! Every operation is one correctly rounded IEEE operation per lane (no FMA, no approximate
//! reciprocal), so code written once over `Lanes` computes bit for bit what the scalar code
//! computes. Comparisons return masks (all bits set or clear per lane); `min(a, b)` is
//! `a < b ? a : b` and `max(a, b)` is `a > b ? a : b`, the semantics of `minps`/`maxps`.
//!
//! `Avx`'s methods are `#[inline(always)]` wrappers of intrinsics; they are only ever called
//! from code inlined into a `#[target_feature(enable = "avx2")]` function that runs after
//! `is_x86_feature_detected!("avx2")` (`num::simd::Simd`), which is what makes them sound.

use glam::Vec3A;

/// Eight lanes of f32 with the operations the eight-wide code needs.
pub(crate) trait Lanes: Copy {
    fn splat(x: f32) -> Self;
    fn load(a: &[f32; 8]) -> Self;
    fn store(self, a: &mut [f32; 8]);
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    fn abs(self) -> Self;
    fn lt(self, o: Self) -> Self;
    fn le(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self;
    fn eq(self, o: Self) -> Self;
    fn and(self, o: Self) -> Self;
    fn or(self, o: Self) -> Self;
    /// `self & !o`.
    fn and_not(self, o: Self) -> Self;
    /// Per lane `if mask { a } else { b }`.
    fn select(mask: Self, a: Self, b: Self) -> Self;
    /// Bit `l` set when lane `l`'s sign bit is (for masks: the lane is true).
    fn bits(self) -> u32;
    /// Correctly rounded square root.
    fn sqrt(self) -> Self;
    /// Nearest integer, ties to even.
    fn round(self) -> Self;
    /// For positive normal `x = m 2^e` with `m` in [1, 2): `(e, m)`, `e` as a float.
    fn split_exponent(self) -> (Self, Self);
    /// `2^n` for integer-valued `n` in [-126, 127] (bit-built, exact).
    fn pow2i(self) -> Self;
    /// The float whose bits are `self`'s plus `steps` truncated toward zero (as `steps as i32`
    /// for `|steps| < 2^31`), wrapping: a move by that many units in the last place.
    fn step_bits(self, steps: Self) -> Self;
    /// Eight points transposed: lane `l` of `[x, y, z]` holds `p[l]`'s coordinates.
    fn transpose(p: [Vec3A; 8]) -> [Self; 3];
}

/// The portable lanes: loops over an array, which LLVM vectorises for whatever the target has.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable([f32; 8]);

impl Portable {
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Portable(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }

    #[inline(always)]
    fn mask(self, o: Self, f: impl Fn(f32, f32) -> bool) -> Self {
        self.map2(o, |a, b| f32::from_bits(if f(a, b) { u32::MAX } else { 0 }))
    }

    #[inline(always)]
    fn bitwise(self, o: Self, f: impl Fn(u32, u32) -> u32) -> Self {
        self.map2(o, |a, b| f32::from_bits(f(a.to_bits(), b.to_bits())))
    }
}

impl Lanes for Portable {
    #[inline(always)]
    fn splat(x: f32) -> Self {
        Portable([x; 8])
    }
    #[inline(always)]
    fn load(a: &[f32; 8]) -> Self {
        Portable(*a)
    }
    #[inline(always)]
    fn store(self, a: &mut [f32; 8]) {
        *a = self.0;
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.map2(o, |a, b| a + b)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.map2(o, |a, b| a - b)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.map2(o, |a, b| a * b)
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.map2(o, |a, b| a / b)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.map2(o, |a, b| if a < b { a } else { b })
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.map2(o, |a, b| if a > b { a } else { b })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map2(self, |a, _| a.abs())
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        self.mask(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        self.mask(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        self.mask(o, |a, b| a > b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self {
        self.mask(o, |a, b| a == b)
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self.bitwise(o, |a, b| a & b)
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self.bitwise(o, |a, b| a | b)
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        self.bitwise(o, |a, b| a & !b)
    }
    #[inline(always)]
    fn select(mask: Self, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| {
            if mask.0[l].to_bits() >> 31 != 0 {
                a.0[l]
            } else {
                b.0[l]
            }
        }))
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        let mut m = 0;
        for l in 0..8 {
            m |= (self.0[l].to_bits() >> 31) << l;
        }
        m
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map2(self, |a, _| a.sqrt())
    }
    #[inline(always)]
    fn round(self) -> Self {
        self.map2(self, |a, _| a.round_ties_even())
    }
    #[inline(always)]
    fn split_exponent(self) -> (Self, Self) {
        let e = self.map2(self, |a, _| {
            ((a.to_bits() >> 23) & 0xff) as i32 as f32 - 127.0
        });
        let m = self.map2(self, |a, _| {
            f32::from_bits((a.to_bits() & 0x007f_ffff) | 0x3f80_0000)
        });
        (e, m)
    }
    #[inline(always)]
    fn pow2i(self) -> Self {
        self.map2(self, |n, _| f32::from_bits(((n as i32 + 127) as u32) << 23))
    }
    #[inline(always)]
    fn step_bits(self, steps: Self) -> Self {
        self.map2(steps, |a, s| {
            f32::from_bits((a.to_bits() as i32).wrapping_add(s as i32) as u32)
        })
    }
    #[inline(always)]
    fn transpose(p: [Vec3A; 8]) -> [Self; 3] {
        [0, 1, 2].map(|k| Portable(std::array::from_fn(|l| p[l][k])))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Lanes;
    use glam::Vec3A;
    use std::arch::x86_64::*;

    /// One AVX register of 8 f32.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx(__m256);

    // SAFETY (every method): the intrinsics need AVX; `Avx` values are only made in code that
    // runs inside a `#[target_feature(enable = "avx2")]` function (`packet::trace_avx2` and
    // its kind in `scene/camera.rs` and `shade/batch.rs`), which is called only after
    // `is_x86_feature_detected!("avx2")` returned true. Loads and stores go through
    // references to `[f32; 8]` (unaligned forms, 32 bytes in bounds).
    impl Lanes for Avx {
        #[inline(always)]
        fn splat(x: f32) -> Self {
            Avx(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        fn load(a: &[f32; 8]) -> Self {
            Avx(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f32; 8]) {
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            Avx(unsafe { _mm256_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            Avx(unsafe { _mm256_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            Avx(unsafe { _mm256_mul_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            Avx(unsafe { _mm256_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // minps returns the second operand unless the first is smaller: a < b ? a : b.
            Avx(unsafe { _mm256_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Avx(unsafe { _mm256_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn eq(self, o: Self) -> Self {
            Avx(unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            Avx(unsafe { _mm256_and_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            Avx(unsafe { _mm256_or_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn and_not(self, o: Self) -> Self {
            // andnot_ps(a, b) = !a & b.
            Avx(unsafe { _mm256_andnot_ps(o.0, self.0) })
        }
        #[inline(always)]
        fn select(mask: Self, a: Self, b: Self) -> Self {
            Avx(unsafe { _mm256_blendv_ps(b.0, a.0, mask.0) })
        }
        #[inline(always)]
        fn bits(self) -> u32 {
            unsafe { _mm256_movemask_ps(self.0) as u32 }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx(unsafe { _mm256_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn round(self) -> Self {
            Avx(unsafe {
                _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(self.0)
            })
        }
        #[inline(always)]
        fn split_exponent(self) -> (Self, Self) {
            unsafe {
                let bits = _mm256_castps_si256(self.0);
                let biased =
                    _mm256_and_si256(_mm256_srli_epi32::<23>(bits), _mm256_set1_epi32(0xff));
                let e = _mm256_sub_ps(_mm256_cvtepi32_ps(biased), _mm256_set1_ps(127.0));
                let m = _mm256_or_si256(
                    _mm256_and_si256(bits, _mm256_set1_epi32(0x007f_ffff)),
                    _mm256_set1_epi32(0x3f80_0000),
                );
                (Avx(e), Avx(_mm256_castsi256_ps(m)))
            }
        }
        #[inline(always)]
        fn pow2i(self) -> Self {
            unsafe {
                let n = _mm256_add_epi32(_mm256_cvtps_epi32(self.0), _mm256_set1_epi32(127));
                Avx(_mm256_castsi256_ps(_mm256_slli_epi32::<23>(n)))
            }
        }
        #[inline(always)]
        fn step_bits(self, steps: Self) -> Self {
            unsafe {
                let bits = _mm256_castps_si256(self.0);
                let steps = _mm256_cvttps_epi32(steps.0);
                Avx(_mm256_castsi256_ps(_mm256_add_epi32(bits, steps)))
            }
        }
        /// Points `l` and `l + 4` side by side in one register per `l < 4`, then a 4x4
        /// transpose within each 128-bit half: 4 inserts and 7 shuffles instead of 24 scalar
        /// stores read back as 3 vectors, which makes the 4M-triangle knot's packet trace
        /// (one leaf transposed per visit) about 8% faster.
        #[inline(always)]
        fn transpose(p: [Vec3A; 8]) -> [Self; 3] {
            let m = |l: usize| __m128::from(p[l]);
            unsafe {
                // Written out: `array::map` here is left a call, and `_mm256_set_m128` with it.
                let r = [
                    _mm256_set_m128(m(4), m(0)),
                    _mm256_set_m128(m(5), m(1)),
                    _mm256_set_m128(m(6), m(2)),
                    _mm256_set_m128(m(7), m(3)),
                ];
                // [x0 x1 y0 y1 | x4 x5 y4 y5], [z0 z1 w0 w1 | z4 z5 w4 w5], and for 2, 3 and 6, 7.
                let (a, b) = (
                    _mm256_unpacklo_ps(r[0], r[1]),
                    _mm256_unpackhi_ps(r[0], r[1]),
                );
                let (c, d) = (
                    _mm256_unpacklo_ps(r[2], r[3]),
                    _mm256_unpackhi_ps(r[2], r[3]),
                );
                [
                    Avx(_mm256_shuffle_ps::<0x44>(a, c)),
                    Avx(_mm256_shuffle_ps::<0xEE>(a, c)),
                    Avx(_mm256_shuffle_ps::<0x44>(b, d)),
                ]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn portable_and_avx_agree_bit_for_bit() {
        let a = [1.5, -0.0, 0.0, f32::INFINITY, -3.25, 1e-40, f32::NAN, 7.0];
        let b = [
            1.5,
            0.0,
            -2.0,
            1.0,
            f32::NEG_INFINITY,
            -1e-40,
            2.0,
            f32::NAN,
        ];
        let run = |a: &[f32; 8], b: &[f32; 8]| -> Vec<u32> {
            fn all<V: Lanes>(a: &[f32; 8], b: &[f32; 8]) -> Vec<u32> {
                // Opaque inputs: with constants the optimiser folds the portable copy at compile
                // time, where NaN results carry another sign than the CPU's default NaN.
                let (a, b) = (std::hint::black_box(a), std::hint::black_box(b));
                let (x, y) = (V::load(a), V::load(b));
                let outs = [
                    x.add(y),
                    x.sub(y),
                    x.mul(y),
                    x.div(y),
                    x.min(y),
                    x.max(y),
                    x.abs(),
                    x.lt(y),
                    x.le(y),
                    x.gt(y),
                    x.eq(y),
                    x.lt(y).and(x.le(y)),
                    x.lt(y).or(x.eq(y)),
                    x.le(y).and_not(x.lt(y)),
                    V::select(x.lt(y), x, y),
                    x.abs().sqrt(),
                    x.round(),
                    x.abs().split_exponent().0,
                    x.abs().split_exponent().1,
                    V::load(&[-126.0, -1.0, 0.0, 1.0, 127.0, 3.0, -20.0, 5.0]).pow2i(),
                    x.step_bits(V::load(&[255.9, -255.9, 3.0, -1.0, 0.5, -0.5, 256.0, -7.0])),
                ];
                let mut r = Vec::new();
                for o in outs {
                    let mut s = [0.0; 8];
                    o.store(&mut s);
                    r.extend(s.map(f32::to_bits));
                    r.push(o.bits());
                }
                r
            }
            let portable = all::<Portable>(a, b);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                assert_eq!(all::<Avx>(a, b), portable);
            }
            portable
        };
        let r = run(&a, &b);
        // Transposed points, in both copies: lane l of axis k is p[l][k].
        let p: [Vec3A; 8] =
            std::array::from_fn(|l| Vec3A::new(l as f32, 10.0 + l as f32, -0.5 * l as f32));
        fn transposed<V: Lanes>(p: [Vec3A; 8]) -> [[f32; 8]; 3] {
            let mut out = [[0.0; 8]; 3];
            for (o, v) in out.iter_mut().zip(V::transpose(std::hint::black_box(p))) {
                v.store(o);
            }
            out
        }
        let want: [[f32; 8]; 3] = std::array::from_fn(|k| std::array::from_fn(|l| p[l][k]));
        assert_eq!(transposed::<Portable>(p), want);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[target_feature(enable = "avx2")]
            unsafe fn avx(p: [Vec3A; 8]) -> [[f32; 8]; 3] {
                transposed::<Avx>(p)
            }
            // SAFETY: the CPU has AVX2 (checked above).
            assert_eq!(unsafe { avx(p) }, want);
        }
        // min/max follow `a < b ? a : b`: with a NaN the second operand.
        assert_eq!(r[4 * 9 + 6], 2.0f32.to_bits());
        assert!(f32::from_bits(r[4 * 9 + 7]).is_nan());
    }
}
