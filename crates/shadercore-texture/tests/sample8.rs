//! The eight-lane fast paths (bilinear or nearest within levels, any mip
//! mode) against the lane-by-lane sampler they stand in for: every lane's colour, taps, LOD and
//! minification bit-identical, on power-of-two textures of any shape, every
//! wrap and mip mode, and coordinates well past the texture (including NaN,
//! ±Inf and values beyond the ±2^30-texel window, where it must decline).

use proptest::prelude::*;
use shadercore_texture::{
    lod_from_derivatives, lod_from_derivatives8, sample8, sample8_applies, sample8_compare_applies,
    sample8_compare_into, sample8_into, sample_texture, Compare, Filter, Footprint, Footprints8, MipMode, Sampler,
    Samples8, Texture, Wrap,
};

fn texture(log_w: u32, log_h: u32, seed: u32) -> Texture {
    let (w, h) = (1u32 << log_w, 1u32 << log_h);
    let texels = (0..w * h)
        .map(|i| {
            let x = i.wrapping_mul(2_654_435_761).wrapping_add(seed);
            [(x & 0xff) as f32 / 255.0, (x >> 8 & 0xff) as f32 / 255.0, (x >> 16 & 0xff) as f32 / 64.0 - 2.0, 1.0]
        })
        .collect();
    let mut t = Texture::new(w, h, texels).unwrap();
    t.build_mips();
    t
}

fn coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => -3.0f32..3.0,
        1 => -1e6f32..1e6,
        1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(1e12f32), Just(0.0f32), Just(1.0f32)],
    ]
}

fn wrap() -> impl Strategy<Value = Wrap> {
    prop_oneof![Just(Wrap::Repeat), Just(Wrap::Clamp), Just(Wrap::Mirror)]
}

fn filter() -> impl Strategy<Value = Filter> {
    prop_oneof![Just(Filter::Nearest), Just(Filter::Bilinear)]
}

fn mip() -> impl Strategy<Value = MipMode> {
    prop_oneof![Just(MipMode::None), Just(MipMode::Nearest), Just(MipMode::Linear)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn eight_lanes_equal_lane_by_lane(
        log_w in 0u32..7, log_h in 0u32..7, seed in any::<u32>(),
        filter in prop_oneof![Just(Filter::Bilinear), Just(Filter::Nearest)],
        wrap_u in wrap(), wrap_v in wrap(), mip in mip(),
        bias in prop_oneof![Just(0.0f32), -2.0f32..2.0],
        u in prop::array::uniform8(coordinate()), v in prop::array::uniform8(coordinate()),
        lambda in prop::array::uniform8(prop_oneof![-3.0f32..12.0, Just(f32::NAN), Just(f32::NEG_INFINITY)]),
        fractions in prop::array::uniform8(0.0f32..1.0),
        mask in any::<u8>(),
        spread in 0u8..3,
        clamps in prop_oneof![Just(None), (-2.0f32..4.0, 0.0f32..8.0).prop_map(Some)],
        records in any::<bool>(),
    ) {
        // A quad's lanes share their LOD, and neighbouring quads often fall
        // on one level pair: then all lanes read the same levels and the
        // sampler takes its shared-level path.
        let lambda = match spread {
            0 => [lambda[0]; 8],
            1 => std::array::from_fn(|l| lambda[0].floor() + fractions[l]),
            _ => lambda,
        };
        let mut tex = texture(log_w, log_h, seed);
        // With and without the bilinear footprint records (both paths).
        tex.set_footprint_records(records);
        let (min_lod, max_lod) = match clamps {
            Some((lo, span)) => (lo, lo + span),
            None => (Sampler::default().min_lod, Sampler::default().max_lod),
        };
        // The drawn wraps, then the same texture with them swapped: another
        // set of footprint records where they differ.
        for (wrap_u, wrap_v) in [(wrap_u, wrap_v), (wrap_v, wrap_u)] {
            let sampler = Sampler {
                mag: filter, min: filter, mip, wrap_u, wrap_v, lod_bias: bias, min_lod, max_lod,
                ..Sampler::default()
            };
            prop_assert!(sample8_applies(&tex, &sampler));
            let in_window = |x: f32| x.is_nan() || x.abs() < 1e5;
            let expect_some = (0..8).filter(|l| mask >> l & 1 != 0).all(|l| in_window(u[l]) && in_window(v[l]));
            // Into samples another call left behind, as the core reuses one:
            // the other lanes, at other coordinates and LODs.
            let mut reused = Samples8::default();
            let (lambda2, u2, v2) = (lambda.map(|x| x + 1.5), v.map(|x| x * 0.75), u);
            sample8_into(&tex, &sampler, &u2, &v2, &lambda2, !mask, &mut reused);
            let into = sample8_into(&tex, &sampler, &u, &v, &lambda, mask, &mut reused);
            let fresh = sample8(&tex, &sampler, &u, &v, &lambda, mask);
            prop_assert_eq!(into, fresh.is_some());
            if let Some(r) = &fresh {
                for l in (0..8).filter(|l| mask >> l & 1 != 0) {
                    let got = [reused.rgba[0][l], reused.rgba[1][l], reused.rgba[2][l], reused.rgba[3][l]];
                    let want = [r.rgba[0][l], r.rgba[1][l], r.rgba[2][l], r.rgba[3][l]];
                    prop_assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "reused, lane {}", l);
                    let stats = |s: &Samples8| (s.taps[l], s.lod[l].to_bits(), s.minified[l]);
                    prop_assert_eq!(stats(&reused), stats(r), "reused, lane {}", l);
                }
                prop_assert_eq!(reused.shared, r.shared);
            }
            match fresh {
                None => prop_assert!(!expect_some, "declined lanes inside the window"),
                Some(r) => {
                    for l in (0..8).filter(|l| mask >> l & 1 != 0) {
                        let want = sample_texture(&tex, &sampler, [u[l], v[l], 0.0], lambda[l]);
                        let got = [r.rgba[0][l], r.rgba[1][l], r.rgba[2][l], r.rgba[3][l]];
                        prop_assert_eq!(got.map(f32::to_bits), want.rgba.map(f32::to_bits), "lane {}", l);
                        prop_assert_eq!(r.taps[l], want.taps);
                        prop_assert_eq!(r.lod[l].to_bits(), want.lod.to_bits());
                        prop_assert_eq!(r.minified[l], want.minified);
                    }
                    // Lanes said to share their levels share taps, minification and LOD bucket.
                    if r.shared {
                        let active: Vec<usize> = (0..8).filter(|l| mask >> l & 1 != 0).collect();
                        for &l in &active {
                            let (a, b) = (active[0], l);
                            prop_assert_eq!(r.taps[a], r.taps[b]);
                            prop_assert_eq!(r.minified[a], r.minified[b]);
                            if r.minified[a] {
                                prop_assert_eq!(r.lod[a].floor().to_bits(), r.lod[b].floor().to_bits());
                            }
                        }
                    }
                }
            }
        }
    }
}

/// A depth texture of `w` × `h` texels: depths in steps of 1/255, so that
/// references land on them exactly, and with `nan` a NaN every 7 texels.
fn depth_texture(w: u32, h: u32, seed: u32, nan: bool) -> Texture {
    let depths: Vec<f32> = (0..w * h)
        .map(|i| {
            let x = i.wrapping_mul(2_654_435_761).wrapping_add(seed);
            if nan && i % 7 == 3 {
                f32::NAN
            } else {
                (x >> 8 & 0xff) as f32 / 255.0
            }
        })
        .collect();
    Texture::depth(w, h, &depths).unwrap()
}

fn compare() -> impl Strategy<Value = Compare> {
    prop::sample::select(Compare::NAMES.map(|(_, op)| op).to_vec())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// Depth comparison on eight lanes (shadow maps) against lane by lane:
    /// every lane's value, taps, LOD and minification bit-identical, for
    /// every comparison and either filter each way (so lanes on both sides
    /// of LOD 0 can take different filters in one call), on sides of any
    /// length under clamp and of powers of two under every wrap, with
    /// references on the texels' depths, NaN and ±Inf, and coordinates past
    /// the ±2^30-texel window, where it declines.
    #[test]
    fn eight_comparisons_equal_lane_by_lane(
        (w, h) in prop_oneof![(1u32..40, 1u32..40), (0u32..6, 0u32..6).prop_map(|(a, b)| (1 << a, 1 << b))],
        seed in any::<u32>(), nan in any::<bool>(),
        wrap_u in wrap(), wrap_v in wrap(), op in compare(), mag in filter(), min in filter(),
        bias in prop_oneof![Just(0.0f32), -2.0f32..2.0],
        u in prop::array::uniform8(coordinate()), v in prop::array::uniform8(coordinate()),
        reference in prop::array::uniform8(prop_oneof![
            4 => 0.0f32..1.0,
            4 => (0u32..256).prop_map(|k| k as f32 / 255.0),
            1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(-0.0f32)],
        ]),
        lambda in prop::array::uniform8(prop_oneof![Just(0.0f32), -3.0f32..3.0, Just(f32::NAN)]),
        mask in any::<u8>(),
    ) {
        let tex = depth_texture(w, h, seed, nan);
        let sampler = Sampler {
            mag, min, wrap_u, wrap_v, compare: Some(op), lod_bias: bias,
            ..Sampler::default()
        };
        let covered = |size: u32, wrap: Wrap| wrap == Wrap::Clamp || size.is_power_of_two();
        prop_assert_eq!(sample8_compare_applies(&tex, &sampler), covered(w, wrap_u) && covered(h, wrap_v));
        if !sample8_compare_applies(&tex, &sampler) {
            return Ok(());
        }
        // Into samples another call left behind, as the core reuses one.
        let mut r = Samples8::default();
        let (u2, v2, lambda2) = (v, u, lambda.map(|x| x + 1.5));
        sample8_compare_into(&tex, &sampler, &u2, &v2, &reference, &lambda2, !mask, &mut r);
        let sampled = sample8_compare_into(&tex, &sampler, &u, &v, &reference, &lambda, mask, &mut r);
        let in_window = |x: f32| x.is_nan() || x.abs() < 1e7;
        let expect = (0..8).filter(|l| mask >> l & 1 != 0).all(|l| in_window(u[l]) && in_window(v[l]));
        prop_assert_eq!(sampled, expect);
        if !sampled {
            return Ok(());
        }
        for l in (0..8).filter(|l| mask >> l & 1 != 0) {
            let want = sample_texture(&tex, &sampler, [u[l], v[l], reference[l]], lambda[l]);
            let got = [r.rgba[0][l], r.rgba[1][l], r.rgba[2][l], r.rgba[3][l]];
            prop_assert_eq!(got.map(f32::to_bits), want.rgba.map(f32::to_bits), "lane {}", l);
            prop_assert_eq!((r.taps[l], r.lod[l].to_bits(), r.minified[l]), (want.taps, want.lod.to_bits(), want.minified));
        }
        if r.shared {
            let first = mask.trailing_zeros() as usize;
            for l in (0..8).filter(|l| mask >> l & 1 != 0) {
                prop_assert_eq!(r.lod[l].to_bits(), r.lod[first].to_bits());
            }
        }
    }
}

/// Comparison on a mip chain or a cube map takes the lane-by-lane path, as
/// does a side that is not a power of two unless it clamps; either filter
/// each way is served.
#[test]
fn comparison_declines_what_it_does_not_cover() {
    let tex = depth_texture(6, 5, 1, false);
    let s = Sampler {
        mag: Filter::Bilinear,
        min: Filter::Bilinear,
        compare: Some(Compare::LessEqual),
        ..Sampler::default()
    };
    assert!(sample8_compare_applies(&tex, &Sampler { wrap_u: Wrap::Clamp, wrap_v: Wrap::Clamp, ..s }));
    assert!(!sample8_compare_applies(&tex, &Sampler { wrap_u: Wrap::Repeat, wrap_v: Wrap::Clamp, ..s }));
    let clamp = Sampler { wrap_u: Wrap::Clamp, wrap_v: Wrap::Clamp, ..s };
    assert!(sample8_compare_applies(&tex, &Sampler { min: Filter::Nearest, ..clamp }));
    assert!(sample8_compare_applies(&tex, &Sampler { mag: Filter::Nearest, ..clamp }));
    assert!(sample8_compare_applies(&tex, &Sampler { mag: Filter::Nearest, min: Filter::Nearest, ..clamp }));
    assert!(!sample8_compare_applies(&tex, &Sampler { compare: None, ..clamp }));
    // A colour texture compares its red channel; with a mip chain it declines.
    assert!(sample8_compare_applies(&Texture::new(4, 4, vec![[0.5; 4]; 16]).unwrap(), &clamp));
    assert!(!sample8_compare_applies(&texture(2, 2, 1), &clamp));
}

/// Sides that are not powers of two, and different filters within and
/// between levels, take the lane-by-lane path.
#[test]
fn declines_what_it_does_not_cover() {
    let mut odd = Texture::new(3, 4, vec![[0.5; 4]; 12]).unwrap();
    odd.build_mips();
    let s = Sampler { mag: Filter::Bilinear, min: Filter::Bilinear, ..Sampler::default() };
    assert!(sample8(&odd, &s, &[0.3; 8], &[0.3; 8], &[0.0; 8], 0xff).is_none());
    let n = Sampler { mag: Filter::Nearest, min: Filter::Nearest, ..s };
    assert!(sample8(&odd, &n, &[0.3; 8], &[0.3; 8], &[0.0; 8], 0xff).is_none());
    let tex = texture(2, 2, 1);
    assert!(!sample8_applies(&tex, &Sampler { min: Filter::Nearest, ..s }));
    assert!(!sample8_applies(&tex, &Sampler { mag: Filter::Nearest, ..s }));
}

fn derivative() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -0.1f32..0.1,
        1 => -1e4f32..1e4,
        1 => prop_oneof![Just(0.0f32), Just(-0.0f32), Just(f32::NAN), Just(f32::INFINITY), Just(1e-30f32), Just(1e20f32)],
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// Eight quads' LODs at once, against one quad at a time.
    #[test]
    fn eight_footprints_equal_one_by_one(
        dudx in prop::array::uniform8(derivative()), dvdx in prop::array::uniform8(derivative()),
        dudy in prop::array::uniform8(derivative()), dvdy in prop::array::uniform8(derivative()),
        log_w in 0u32..15, log_h in 0u32..15,
    ) {
        let (w, h) = (1u32 << log_w, 1u32 << log_h);
        let got = lod_from_derivatives8(&Footprints8 { dudx, dvdx, dudy, dvdy }, w, h);
        for q in 0..8 {
            let want = lod_from_derivatives(Footprint { dudx: dudx[q], dvdx: dvdx[q], dudy: dudy[q], dvdy: dvdy[q] }, w, h);
            prop_assert_eq!(got[q].to_bits(), want.to_bits(), "quad {}", q);
        }
    }
}
