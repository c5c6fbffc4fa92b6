//! `shadercore_texture::sample` (f32) against the f64 tent-filter reference in
//! `shadercore_reference::filter`, on random textures of 1..=9 texels a side,
//! both filters and both wrap modes.
//!
//! Tolerances (derived, not tuned):
//!
//! * Bilinear: the f32 code computes `x = fl(fl(u*w) - 0.5)`; each rounding
//!   is at most 2^-24 of its result, so `|x - x_exact| <= 2^-23 (|u| w + 0.5)`
//!   texels, and `s = x - floor(x)` is then exact. Bilinear filtering is
//!   continuous (across cells, wraps and clamps) and Lipschitz with constant
//!   `span` (the largest difference between two texel values of a channel)
//!   per texel of movement along an axis, so coordinate rounding costs at most
//!   `span * (e_x + e_y)`. The two levels of lerps, `(1-s)a + s b`, round
//!   about eight times in all, each by at most 2^-24 of a value no larger than
//!   `maxabs` (the largest |texel|): `8 * 2^-24 * maxabs = 2^-21 * maxabs`.
//!   For |u|, |v| <= 4 and sizes <= 9 the bound is below 9e-6 * span + 5e-7
//!   * maxabs.
//! * Nearest returns a stored texel, so it must match the reference exactly,
//!   except within rounding distance of a texel boundary, where the f32
//!   `floor(fl(u*w))` can legitimately land in the neighbouring texel (u*w is
//!   rounded up onto the integer, or a boundary value like 1/3 is not
//!   representable). There (within 2^-20 (|u| w + 1) texels of an integer on
//!   an axis, far wider than the 2^-24 |u| w rounding) any texel the point
//!   could fall in is accepted; elsewhere exactly one is.

use proptest::prelude::*;
use shadercore_reference::filter::{self as reference, TexRef};
use shadercore_texture::{sample, Filter, Sampler, Texture, Wrap};

#[derive(Clone, Debug)]
struct Case {
    width: u32,
    height: u32,
    texels: Vec<[f32; 4]>,
}

impl Case {
    fn texture(&self) -> Texture {
        Texture::new(self.width, self.height, self.texels.clone()).unwrap()
    }

    fn reference(&self) -> TexRef<'_> {
        TexRef::new(self.width, self.height, &self.texels)
    }

    /// Per channel: (min, max) over the texels.
    fn range(&self) -> [(f32, f32); 4] {
        let mut r = [(f32::INFINITY, f32::NEG_INFINITY); 4];
        for t in &self.texels {
            for c in 0..4 {
                r[c].0 = r[c].0.min(t[c]);
                r[c].1 = r[c].1.max(t[c]);
            }
        }
        r
    }

    fn maxabs(&self) -> f64 {
        self.texels.iter().flat_map(|t| t.iter()).fold(0.0f64, |m, &x| m.max((x as f64).abs()))
    }
}

fn texture_case() -> impl Strategy<Value = Case> {
    // Texel values: the usual [0, 1], or a wider signed range.
    let scale = prop_oneof![Just(1.0f32), Just(100.0f32)];
    (1u32..=9, 1u32..=9, scale).prop_flat_map(|(width, height, scale)| {
        let texel = prop::array::uniform4(-1.0f32..=1.0).prop_map(move |t| {
            if scale == 1.0 {
                t.map(|x| x.abs())
            } else {
                t.map(|x| x * scale)
            }
        });
        prop::collection::vec(texel, (width * height) as usize).prop_map(move |texels| Case { width, height, texels })
    })
}

fn sampler() -> impl Strategy<Value = Sampler> {
    (prop_oneof![Just(Filter::Nearest), Just(Filter::Bilinear)], prop_oneof![Just(Wrap::Repeat), Just(Wrap::Clamp)])
        .prop_map(|(filter, wrap)| Sampler::new(filter, wrap))
}

/// A coordinate in [-4, 4] for an axis of `size` texels: uniform, or placed
/// on texel centres, boundaries and just beside boundaries.
fn coordinate(size: u32) -> impl Strategy<Value = f32> {
    let n = size as i32;
    prop_oneof![
        3 => -4.0f32..=4.0,
        1 => (-4 * n..=4 * n).prop_map(move |k| k as f32 / n as f32),
        1 => (-4 * n..4 * n).prop_map(move |k| (k as f32 + 0.5) / n as f32),
        1 => (-4 * n..4 * n, prop_oneof![Just(-1e-6f32), Just(1e-6f32), Just(-1e-3), Just(1e-3)])
            .prop_map(move |(k, d)| k as f32 / n as f32 + d),
    ]
}

fn case_and_points() -> impl Strategy<Value = (Case, Sampler, Vec<(f32, f32)>)> {
    (texture_case(), sampler()).prop_flat_map(|(case, s)| {
        let (w, h) = (case.width, case.height);
        (Just(case), Just(s), prop::collection::vec((coordinate(w), coordinate(h)), 1..40))
    })
}

/// Values no filtering may get wrong: far away, infinite, NaN, the unit square's edges.
const EXTREMES: [f32; 13] = [
    1e7,
    -1e7,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    0.0,
    -0.0,
    1.0,
    -1.0,
    f32::MAX,
    f32::MIN,
    16_777_216.0,
    1e-45,
];

fn wrap_of(s: Sampler) -> reference::Wrap {
    s.wrap_u.into()
}

/// `n` cases, or `PROPTEST_CASES` when set (for longer runs).
fn cases(n: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(512), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn sample_agrees_with_the_f64_reference((case, s, points) in case_and_points()) {
        let tex = case.texture();
        let r = case.reference();
        let range = case.range();
        let maxabs = case.maxabs();
        for &(u, v) in &points {
            let got = sample(&tex, s, u, v);
            let (u64_, v64) = (u as f64, v as f64);
            match s.mag {
                Filter::Bilinear => {
                    let want = reference::bilinear(r, wrap_of(s), u64_, v64);
                    let e_coord = 2f64.powi(-23)
                        * ((u64_.abs() * case.width as f64 + 0.5)
                            + (v64.abs() * case.height as f64 + 0.5));
                    for c in 0..4 {
                        let span = (range[c].1 - range[c].0) as f64;
                        let tol = span * e_coord + 2f64.powi(-21) * maxabs;
                        let err = (got[c] as f64 - want[c]).abs();
                        prop_assert!(
                            err <= tol,
                            "{}x{} {:?} at ({:e}, {:e}) channel {}: f32 {} vs f64 {} (error {:e} > tolerance {:e})",
                            case.width, case.height, s, u, v, c, got[c], want[c], err, tol
                        );
                    }
                }
                Filter::Nearest => {
                    let got64 = got.map(|x| x as f64);
                    let eps = 2f64.powi(-20)
                        * (u64_.abs().max(v64.abs()) * case.width.max(case.height) as f64 + 1.0);
                    if reference::near_boundary(r, u64_, v64, eps) {
                        let candidates = reference::nearest_candidates(r, wrap_of(s), u64_, v64, eps);
                        prop_assert!(
                            candidates.contains(&got64),
                            "{}x{} {:?} at ({:e}, {:e}) (on a texel boundary): {:?} is none of {:?}",
                            case.width, case.height, s, u, v, got, candidates
                        );
                    } else {
                        let want = reference::nearest(r, wrap_of(s), u64_, v64);
                        prop_assert_eq!(
                            got64, want,
                            "{}x{} {:?} at ({:e}, {:e})", case.width, case.height, s, u, v
                        );
                    }
                }
            }
        }
    }

    /// Extreme coordinates never panic and give a value within the texture's
    /// range per channel. At the listed extremes the bilinear fraction is 0 or
    /// exactly 0.5 (the coordinate is an integer number of texels after f32
    /// rounding, or at an edge, or not finite and replaced by 0), so the f32
    /// convex combination is exact enough to stay inside [min, max] with no
    /// slack; nearest must return one of the stored texels verbatim.
    #[test]
    fn extreme_coordinates_stay_in_range(
        case in texture_case(),
        s in sampler(),
        iu in 0..EXTREMES.len(),
        iv in 0..EXTREMES.len(),
        other in -4.0f32..4.0,
        which in 0..3u8,
    ) {
        let tex = case.texture();
        let (u, v) = match which {
            0 => (EXTREMES[iu], EXTREMES[iv]),
            1 => (EXTREMES[iu], other),
            _ => (other, EXTREMES[iv]),
        };
        let got = sample(&tex, s, u, v);
        let range = case.range();
        if which == 0 || s.mag == Filter::Nearest {
            for c in 0..4 {
                prop_assert!(
                    got[c] >= range[c].0 && got[c] <= range[c].1,
                    "{:?} at ({:e}, {:e}) channel {}: {} outside [{}, {}]",
                    s, u, v, c, got[c], range[c].0, range[c].1
                );
            }
        } else {
            // One axis at an ordinary coordinate: a general lerp, which may
            // round a few ulp past the range (see the module comment).
            let slack = 2f64.powi(-21) * case.maxabs();
            for c in 0..4 {
                let x = got[c] as f64;
                prop_assert!(
                    x >= range[c].0 as f64 - slack && x <= range[c].1 as f64 + slack,
                    "{:?} at ({:e}, {:e}) channel {}: {} outside [{}, {}]",
                    s, u, v, c, got[c], range[c].0, range[c].1
                );
            }
        }
        if s.mag == Filter::Nearest {
            prop_assert!(case.texels.contains(&got), "{:?} at ({:e}, {:e}): {:?} is not a texel", s, u, v, got);
        }
    }

    /// Any f32 bit pattern at all: no panic, a finite value, within the range
    /// up to the lerp's rounding slack.
    #[test]
    fn any_bit_pattern_is_safe(case in texture_case(), s in sampler(), bu in any::<u32>(), bv in any::<u32>()) {
        let tex = case.texture();
        let (u, v) = (f32::from_bits(bu), f32::from_bits(bv));
        let got = sample(&tex, s, u, v);
        let range = case.range();
        let slack = 2f64.powi(-21) * case.maxabs();
        for c in 0..4 {
            let x = got[c] as f64;
            prop_assert!(
                x >= range[c].0 as f64 - slack && x <= range[c].1 as f64 + slack,
                "{:?} at ({:e}, {:e}) channel {}: {} outside [{}, {}]",
                s, u, v, c, got[c], range[c].0, range[c].1
            );
        }
    }
}

/// The documented rule for NaN: it reads as coordinate 0.
#[test]
fn nan_reads_as_zero() {
    let texels: Vec<[f32; 4]> = (0..12).map(|i| [i as f32, 1.0, 2.0, 3.0]).collect();
    let tex = Texture::new(4, 3, texels).unwrap();
    for filter in [Filter::Nearest, Filter::Bilinear] {
        for wrap in [Wrap::Repeat, Wrap::Clamp] {
            let s = Sampler::new(filter, wrap);
            assert_eq!(sample(&tex, s, f32::NAN, 0.4), sample(&tex, s, 0.0, 0.4), "{s:?}");
            assert_eq!(sample(&tex, s, 0.7, f32::NAN), sample(&tex, s, 0.7, 0.0), "{s:?}");
        }
    }
}

/// Hand-checked values: the lecture's bilinear formula on a 2x2 texture.
#[test]
fn hand_checked() {
    let texels = vec![[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0]];
    let tex = Texture::new(2, 2, texels.clone()).unwrap();
    let r = TexRef::new(2, 2, &texels);
    let s = Sampler::new(Filter::Bilinear, Wrap::Clamp);
    // The centre of the texture: a quarter of each texel.
    assert_eq!(sample(&tex, s, 0.5, 0.5), [0.5, 0.5, 0.0, 1.0]);
    assert_eq!(reference::bilinear(r, reference::Wrap::Clamp, 0.5, 0.5), [0.5, 0.5, 0.0, 1.0]);
    // A quarter of the way from the first centre to the second, in the top row.
    assert_eq!(sample(&tex, s, 0.375, 0.25), [0.25, 0.0, 0.0, 1.0]);
    assert_eq!(reference::bilinear(r, reference::Wrap::Clamp, 0.375, 0.25), [0.25, 0.0, 0.0, 1.0]);
}
