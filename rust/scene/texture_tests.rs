//! Unit tests of `texture.rs`: texel centres, wrap modes, filters, the pyramid, errors.

use super::*;

fn image(width: usize, height: usize, channels: usize, data: &[f32]) -> Arc<Image> {
    Arc::new(Image::new(width, height, channels, data.to_vec()).unwrap())
}

fn texture(image: &Arc<Image>, wrap: Wrap, filter: Filter) -> Texture {
    Texture {
        image: image.clone(),
        wrap,
        filter,
        scale: [1.0; 3],
        uv_scale: [1.0, 1.0],
        uv_offset: [0.0, 0.0],
    }
}

/// The uv of the centre of texel (row, col) of an H x W image.
fn centre(row: usize, col: usize, width: usize, height: usize) -> [f64; 2] {
    [
        (col as f64 + 0.5) / width as f64,
        1.0 - (row as f64 + 0.5) / height as f64,
    ]
}

/// A W x H grey image whose texel (r, c) is `1 + c + 10 r`.
fn numbered(width: usize, height: usize) -> Arc<Image> {
    let data: Vec<f32> = (0..height)
        .flat_map(|r| (0..width).map(move |c| (1 + c + 10 * r) as f32))
        .collect();
    image(width, height, 1, &data)
}

const WRAPS: [Wrap; 3] = [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror];

#[test]
fn names_round_trip() {
    for (i, name) in Wrap::NAMES.iter().enumerate() {
        assert_eq!(Wrap::parse(name).unwrap().name(), *name);
        assert_eq!(Wrap::parse(name), Some(WRAPS[i]));
    }
    for name in Filter::NAMES {
        assert_eq!(Filter::parse(name).unwrap().name(), name);
    }
    assert_eq!(Wrap::parse("Repeat"), None);
    assert_eq!(Filter::parse("linear"), None);
}

#[test]
fn texel_centres_reproduce_texels_with_nearest_and_bilinear() {
    // Sizes whose reciprocals are not exact in binary (3, 7, 49) as well as powers of two.
    for (w, h) in [(3, 7), (49, 5), (4, 4), (1, 3), (13, 1)] {
        let img = numbered(w, h);
        for filter in [Filter::Nearest, Filter::Bilinear] {
            for wrap in WRAPS {
                let tex = texture(&img, wrap, filter);
                for r in 0..h {
                    for c in 0..w {
                        let want = (1 + c + 10 * r) as f64;
                        let got = tex.sample(centre(r, c, w, h), f64::NEG_INFINITY);
                        assert_eq!(
                            got, [want; 3],
                            "{w}x{h} {filter:?} {wrap:?} texel ({r}, {c})"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn rgb_texels_keep_their_channels_and_scale_multiplies() {
    let img = image(2, 1, 3, &[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let mut tex = texture(&img, Wrap::Clamp, Filter::Nearest);
    tex.scale = [2.0, 1.0, 0.5];
    let got = tex.sample([0.75, 0.5], f64::NEG_INFINITY);
    let want = [
        2.0 * f64::from(0.4f32),
        f64::from(0.5f32),
        0.5 * f64::from(0.6f32),
    ];
    assert_eq!(got, want);
}

#[test]
fn nearest_wrap_modes_at_and_beyond_the_edges() {
    // One row of 4 texels 1 2 3 4; u = 1.125 is the first eighth past the right edge.
    let img = numbered(4, 1);
    let at = |wrap, u: f64| texture(&img, wrap, Filter::Nearest).sample([u, 0.5], 0.0)[0];
    for (u, repeat, clamp, mirror) in [
        (0.0, 1.0, 1.0, 1.0),
        (0.999, 4.0, 4.0, 4.0),
        (1.125, 1.0, 4.0, 4.0),
        (1.375, 2.0, 4.0, 3.0),
        (-0.125, 4.0, 1.0, 1.0),
        (-0.375, 3.0, 1.0, 2.0),
        (2.125, 1.0, 4.0, 1.0),
        (-1.875, 1.0, 1.0, 1.0),
        (-0.875, 1.0, 1.0, 4.0),
        (1e300, 1.0, 4.0, 1.0),
    ] {
        assert_eq!(at(Wrap::Repeat, u), repeat, "repeat at u = {u}");
        assert_eq!(at(Wrap::Clamp, u), clamp, "clamp at u = {u}");
        assert_eq!(at(Wrap::Mirror, u), mirror, "mirror at u = {u}");
    }
}

#[test]
fn bilinear_wrap_modes_blend_across_the_edge() {
    // Halfway between the last texel's centre (u = 7/8) and the next one (u = 9/8).
    let img = numbered(4, 1);
    let at = |wrap| texture(&img, wrap, Filter::Bilinear).sample([1.0, 0.5], 0.0)[0];
    assert_eq!(at(Wrap::Repeat), 2.5); // texels 4 and 1
    assert_eq!(at(Wrap::Clamp), 4.0);
    assert_eq!(at(Wrap::Mirror), 4.0); // texel 4 and its mirror image
    let at = |wrap| texture(&img, wrap, Filter::Bilinear).sample([0.0, 0.5], 0.0)[0];
    assert_eq!(at(Wrap::Repeat), 2.5);
    assert_eq!(at(Wrap::Clamp), 1.0);
    assert_eq!(at(Wrap::Mirror), 1.0);
    // v: the rows of a 1 x 2 column (row 0 = top = 1, row 1 = 11) at the bottom edge v = 0.
    let img = numbered(1, 2);
    let at = |wrap| texture(&img, wrap, Filter::Bilinear).sample([0.5, 0.0], 0.0)[0];
    assert_eq!(at(Wrap::Repeat), 6.0);
    assert_eq!(at(Wrap::Clamp), 11.0);
}

#[test]
fn bilinear_of_a_linear_ramp_is_exact() {
    // Texel (r, c) = 1 + c + 10 r is linear in the texel centre's position, so bilinear gives
    // 1 + x + 10 y with x = u W - 0.5, y = (1 - v) H - 0.5 inside the centres' hull.
    let (w, h) = (7, 5);
    let tex = texture(&numbered(w, h), Wrap::Clamp, Filter::Bilinear);
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..1000 {
        let (x, y) = (next() * (w - 1) as f64, next() * (h - 1) as f64);
        let uv = [(x + 0.5) / w as f64, 1.0 - (y + 0.5) / h as f64];
        let got = tex.sample(uv, 0.0)[0];
        let want = 1.0 + x + 10.0 * y;
        assert!(
            (got - want).abs() <= 1e-6 * want,
            "at ({x}, {y}): {got} vs {want}"
        );
    }
}

#[test]
fn pyramid_of_a_constant_image_is_constant_down_to_1x1() {
    for (w, h) in [(8, 8), (5, 3), (1, 7), (6, 1), (9, 2)] {
        let img = Image::new(w, h, 3, vec![0.25; w * h * 3]).unwrap();
        assert_eq!(img.levels(), 1 + w.max(h).ilog2() as usize, "{w}x{h}");
        let (lw, lh, last) = img.level(img.levels() - 1).unwrap();
        assert_eq!((lw, lh), (1, 1));
        for l in 0..img.levels() {
            let (_, _, data) = img.level(l).unwrap();
            assert!(
                data.iter().all(|&v| (v - 0.25).abs() < 1e-7),
                "{w}x{h} level {l}"
            );
        }
        assert_eq!(last.len(), 3);
    }
}

#[test]
fn pyramid_levels_halve_and_average() {
    // 2x2: one more level, the mean.
    let img = image(2, 2, 1, &[1.0, 2.0, 3.0, 6.0]);
    assert_eq!(img.levels(), 2);
    assert_eq!(img.level(1).unwrap(), (1, 1, &[3.0f32][..]));
    assert_eq!(img.bytes(), 5 * 4);
    // Odd sizes: 3 texels -> 1 (their mean); 5 -> 2 with weights (2, 2, 1) / 5 and (1, 2, 2) / 5,
    // so the mean of the image is kept.
    let img = image(3, 1, 1, &[1.0, 2.0, 6.0]);
    assert_eq!(img.level(1).unwrap(), (1, 1, &[3.0f32][..]));
    let img = image(5, 1, 1, &[5.0, 10.0, 5.0, 0.0, 10.0]);
    let (w, h, data) = img.level(1).unwrap();
    assert_eq!((w, h), (2, 1));
    assert!(
        (data[0] - 7.0).abs() < 1e-6 && (data[1] - 5.0).abs() < 1e-6,
        "{data:?}"
    );
    // Sizes of a non-square pyramid.
    let img = Image::new(10, 3, 1, vec![1.0; 30]).unwrap();
    let sizes: Vec<_> = (0..img.levels())
        .map(|l| img.level(l).map(|(w, h, _)| (w, h)).unwrap())
        .collect();
    assert_eq!(sizes, [(10, 3), (5, 1), (2, 1), (1, 1)]);
}

#[test]
fn trilinear_picks_and_blends_levels() {
    // 4x4 image whose mean is 17.5; level 1 is 2x2, level 2 the 1x1 mean.
    let img = numbered(4, 4);
    let tex = texture(&img, Wrap::Repeat, Filter::Trilinear);
    let bilinear = texture(&img, Wrap::Repeat, Filter::Bilinear);
    let mut seed = 7u64;
    for _ in 0..200 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let uv = [
            (seed >> 40) as f64 / 1e6 - 3.0,
            (seed >> 20 & 0xfffff) as f64 / 1e5 - 5.0,
        ];
        // Footprint -inf (and anything below level 0) is level 0, i.e. bilinear.
        assert_eq!(tex.sample(uv, f64::NEG_INFINITY), bilinear.sample(uv, 0.0));
        assert_eq!(tex.sample(uv, -2.0), bilinear.sample(uv, 0.0));
        // A footprint as wide as the image (log2 1 = 0 -> lambda = log2 4 = 2) is the mean.
        assert!((tex.sample(uv, 0.0)[0] - 17.5).abs() < 1e-6);
        assert!((tex.sample(uv, f64::INFINITY)[0] - 17.5).abs() < 1e-6);
        assert_eq!(tex.sample(uv, f64::NAN), bilinear.sample(uv, 0.0));
    }
    // Halfway between level 1 (lambda = 1: footprint -1) and level 2.
    let (_, _, level1) = img.level(1).unwrap();
    let at = centre(0, 0, 2, 2);
    let want = 0.5 * f64::from(level1[0]) + 0.5 * 17.5;
    assert!((tex.sample(at, -0.5)[0] - want).abs() < 1e-6);
    // uv_scale 2 x 2 shrinks the texture on the surface: one level coarser for the same footprint.
    let mut scaled = tex.clone();
    scaled.uv_scale = [2.0, 2.0];
    let at_scaled = [at[0] / 2.0, at[1] / 2.0];
    assert!((scaled.sample(at_scaled, -2.0)[0] - f64::from(level1[0])).abs() < 1e-6);
    assert!(tex.needs_footprint() && !bilinear.needs_footprint());
}

#[test]
fn a_1x1_image_is_its_texel_everywhere() {
    let img = image(1, 1, 3, &[0.5, 0.25, 1.0]);
    assert_eq!(img.levels(), 1);
    for filter in [Filter::Nearest, Filter::Bilinear, Filter::Trilinear] {
        for wrap in WRAPS {
            let tex = texture(&img, wrap, filter);
            for uv in [
                [0.0, 0.0],
                [0.5, 0.5],
                [1.0, 1.0],
                [-3.7, 12.2],
                [1e300, -1e300],
            ] {
                for footprint in [f64::NEG_INFINITY, 0.0, 5.0] {
                    assert_eq!(tex.sample(uv, footprint), [0.5, 0.25, 1.0]);
                }
            }
        }
    }
}

#[test]
fn non_square_images_put_row_0_at_the_top() {
    // 3 wide, 2 high: the top-left texel is at u small, v large.
    let img = numbered(3, 2);
    let tex = texture(&img, Wrap::Clamp, Filter::Nearest);
    assert_eq!(tex.sample([0.1, 0.9], 0.0)[0], 1.0);
    assert_eq!(tex.sample([0.9, 0.9], 0.0)[0], 3.0);
    assert_eq!(tex.sample([0.1, 0.1], 0.0)[0], 11.0);
    assert_eq!(tex.sample([0.5, 0.1], 0.0)[0], 12.0);
}

#[test]
fn uv_transform_then_lookup() {
    let img = numbered(4, 1);
    let mut tex = texture(&img, Wrap::Repeat, Filter::Nearest);
    tex.uv_scale = [2.0, 1.0];
    tex.uv_offset = [0.25, 0.0];
    // u = 0.1 -> 0.45 -> texel 1 (value 2).
    assert_eq!(tex.sample([0.1, 0.5], 0.0)[0], 2.0);
}

#[test]
fn non_finite_uv_samples_the_origin_and_nothing_is_nan() {
    let img = numbered(5, 3);
    for filter in [Filter::Nearest, Filter::Bilinear, Filter::Trilinear] {
        for wrap in WRAPS {
            let tex = texture(&img, wrap, filter);
            let origin = tex.sample([0.0, 0.0], 0.0);
            for uv in [
                [f64::NAN, 0.3],
                [0.2, f64::INFINITY],
                [f64::NEG_INFINITY, f64::NAN],
            ] {
                assert_eq!(tex.sample(uv, 0.0), origin, "{wrap:?} {filter:?} {uv:?}");
            }
            for uv in [
                [f64::MAX, -f64::MAX],
                [-1e-300, 1e-300],
                [-0.0, 1.0 - 1e-17],
            ] {
                let got = tex.sample(uv, 0.0);
                assert!(
                    got.iter().all(|v| v.is_finite()),
                    "{wrap:?} {filter:?} {uv:?}"
                );
            }
            // A transform that overflows is looked up at 0 as well.
            let mut big = tex.clone();
            big.uv_scale = [f64::MAX, f64::MAX];
            assert!(big.sample([10.0, -10.0], 0.0).iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn bad_images_are_refused_with_the_reason() {
    let err = |w, h, c, data: Vec<f32>| Image::new(w, h, c, data).unwrap_err().to_string();
    assert_eq!(
        err(0, 2, 1, vec![]),
        "texture must have at least one texel, got 0 x 2"
    );
    assert_eq!(
        err(2, 1, 4, vec![0.0; 8]),
        "texture must have 1 or 3 channels, got 4"
    );
    assert_eq!(
        err(2, 2, 3, vec![0.0; 11]),
        "texture must hold 2 x 2 x 3 values, got 11"
    );
    let mut data = vec![0.5; 12];
    data[3 * 3 + 1] = f32::NAN;
    assert_eq!(
        err(2, 2, 3, data),
        "texture must hold finite values >= 0, texel (row 1, column 1) channel 1 is NaN"
    );
    let mut data = vec![0.5; 6];
    data[2] = -1.0;
    assert!(err(3, 2, 1, data).contains("texel (row 0, column 2) channel 0 is -1"));
    assert!(err(1, 1, 1, vec![f32::INFINITY]).contains("is inf"));
    assert!(err(usize::MAX, 2, 3, vec![]).contains("values, got 0"));
}
