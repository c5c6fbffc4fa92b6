//! `shadercore_texture::sample_texture` (f32) and `Texture::build_mips`
//! against the f64 references `shadercore_reference::{mip, texture}`: mip
//! chains, LOD bias and clamps, nearest-mip and linear-mip (trilinear)
//! sampling, the three wrap modes per axis, cube maps, depth comparison, and
//! extreme inputs.
//!
//! # Tolerances (derived, not tuned)
//!
//! Write `maxabs` for the largest |texel| and `span[c]` for the largest
//! difference between two base texels of channel c (every mip level lies in
//! the base's range, since its texels are averages).
//!
//! * **Mip chains.** The f32 chain rounds every level to f32 once (the box
//!   sum itself is f64, ≤ 9 terms): a half-ulp, at most 2^-24 of the value.
//!   Averaging never amplifies an error, so level k is within
//!   `k · 2^-24 · maxabs` (+ `k · 2^-149` for denormals) of the exact f64
//!   chain, which is built here from the base alone; f64 rounding on both
//!   sides (≤ 1600 terms) adds below 2^-36 · maxabs. Each step alone must also
//!   be "within f32 rounding of an f64 average": level k is within
//!   2^-24 · |avg| (+ 2^-149, + 2^-36 · maxabs) of the f64 average of the f32
//!   level k - 1 texels it covers.
//! * **Coordinates.** The f32 code forms `x = fl(fl(u·size) - 0.5)`: two
//!   roundings, `|x - x_exact| ≤ 2^-23 (|u|·size + 0.5)` texels, and the
//!   bilinear fraction `x - floor(x)` is then exact. Bilinear reconstruction
//!   (and its blend across levels) is continuous and Lipschitz with constant
//!   `span` per texel, so the coordinate error costs at most
//!   `span · (e_u + e_v)` (with the base size, the largest of every level).
//!   For a cube, `s = fl(fl(fl(sc/ma) + 1)·½)` is within 2^-24 of the exact
//!   s, so `e ≤ 2^-21 (n + 1)` per axis on a face of n texels.
//! * **Arithmetic.** Bilinear lerps round about 8 times (2^-21 · maxabs, as in
//!   `filter_props.rs`), the level blend `(1-f)a + f·b` 4 more times
//!   (2^-22 · maxabs), and the chain error above (≤ 6 levels here, 6 ·
//!   2^-24 · maxabs): together below `2^-19 · maxabs`.
//! * **LOD.** λ is passed to `sample_texture` directly, so the f32 LOD
//!   differs from the f64 one only by the rounding of `λ + bias` and of the
//!   nearest-mip `lod + ½`: `ε_λ = 2^-22 (|λ| + |bias| + 1)` bounds both. The
//!   clamps are exact. Linear-mip blending is continuous in the LOD with
//!   slope ≤ span, so it costs `span · ε_λ`.
//!
//! # Discontinuities: where more than one answer is right
//!
//! The reference returns candidates (`texture::candidates`), and the f32
//! result must be within the tolerance of one of them:
//!
//! * nearest filtering at a texel boundary: the f32 `floor(fl(u·size))` can
//!   land in the neighbouring texel within `2^-20 (|u|·size + 1)` texels of
//!   the boundary (2^4 times the 2^-24 rounding), so any texel the position
//!   could fall in within that distance is accepted. A position that is
//!   exactly an integer (below 2^24) is exact in f32 as well and is *not* in
//!   doubt — except on cube faces, whose s and t are themselves rounded;
//! * the LOD near a discontinuity of the level choice — nearest-mip at
//!   k + ½ (⌈λ + ½⌉ − 1 rounds half down), and the magnification /
//!   minification switch at 0 when the two filters differ — where f32
//!   rounding of λ + bias may fall on the other side: the choices at
//!   LOD ± ε_λ are accepted too. Exactly at k + ½ with no bias nothing is
//!   rounded, and `nearest_mip_boundaries_are_exact` pins the level exactly;
//! * a comparison with the depth of a texel of level k > 0 (an average,
//!   rounded in f32, exact in f64): a tap within k · 2^-23 of the reference is
//!   accepted as passing or failing.
//!
//! Linear-mip at an integer λ is *not* a discontinuity: the pair of levels
//! changes there, but the blend weight of the new level is 0.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use shadercore_reference::mip as rmip;
use shadercore_reference::texture::{self as reference, Slack};
use shadercore_texture::{sample_texture, Compare, Filter, Image, MipMode, Sampler, Texture, Wrap};

/// `n` cases, or `PROPTEST_CASES` when set (for longer runs).
fn cases(n: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(n)
}

fn p2(k: i32) -> f64 {
    2f64.powi(k)
}

/// The arithmetic tolerance factor (see the module comment).
const ROUNDING: f64 = 1.0 / 524_288.0; // 2^-19

// ------------------------------------------------------------------ inputs

#[derive(Clone, Debug)]
struct Case {
    width: u32,
    height: u32,
    texels: Vec<[f32; 4]>,
}

impl Case {
    fn span(&self) -> [f64; 4] {
        span_of(&self.texels)
    }

    fn maxabs(&self) -> f64 {
        maxabs_of(&self.texels)
    }
}

fn span_of(texels: &[[f32; 4]]) -> [f64; 4] {
    std::array::from_fn(|c| {
        let lo = texels.iter().map(|t| t[c] as f64).fold(f64::INFINITY, f64::min);
        let hi = texels.iter().map(|t| t[c] as f64).fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    })
}

fn maxabs_of(texels: &[[f32; 4]]) -> f64 {
    texels.iter().flat_map(|t| t.iter()).fold(0.0f64, |m, &x| m.max((x as f64).abs()))
}

/// A side of 1..=max texels, often 1 and often odd.
fn side(max: u32) -> impl Strategy<Value = u32> {
    prop_oneof![
        1 => Just(1u32),
        4 => 1u32..=max,
        2 => (0..max.div_ceil(2)).prop_map(|k| 2 * k + 1),
    ]
}

fn texel() -> impl Strategy<Value = [f32; 4]> {
    let scale = prop_oneof![Just(1.0f32), Just(100.0f32)];
    (scale, prop::array::uniform4(-1.0f32..=1.0)).prop_map(|(scale, t)| {
        if scale == 1.0 {
            t.map(|x| x.abs())
        } else {
            t.map(|x| x * scale)
        }
    })
}

fn case(max: u32) -> impl Strategy<Value = Case> {
    (side(max), side(max)).prop_flat_map(|(width, height)| {
        prop::collection::vec(texel(), (width * height) as usize).prop_map(move |texels| Case { width, height, texels })
    })
}

fn filter() -> impl Strategy<Value = Filter> {
    prop_oneof![Just(Filter::Nearest), Just(Filter::Bilinear)]
}

fn wrap() -> impl Strategy<Value = Wrap> {
    prop_oneof![Just(Wrap::Repeat), Just(Wrap::Clamp), Just(Wrap::Mirror)]
}

fn mip_mode() -> impl Strategy<Value = MipMode> {
    prop_oneof![1 => Just(MipMode::None), 2 => Just(MipMode::Nearest), 3 => Just(MipMode::Linear)]
}

/// Bias 0 or in [-2, 2] (also in halves, to hit boundaries exactly), and the
/// default clamps or a random [min_lod, max_lod] within [-1, 8].
fn lod_controls() -> impl Strategy<Value = (f32, f32, f32)> {
    let bias = prop_oneof![2 => Just(0.0f32), 1 => -2.0f32..=2.0, 1 => (-4i32..=4).prop_map(|k| k as f32 * 0.5)];
    let clamps = prop_oneof![
        2 => Just((-1000.0f32, 1000.0f32)),
        1 => (-1.0f32..=8.0, -1.0f32..=8.0).prop_map(|(a, b)| (a.min(b), a.max(b))),
        1 => (-2i32..=16, 0i32..=8).prop_map(|(a, d)| (a as f32 * 0.5, (a + d) as f32 * 0.5)),
    ];
    (bias, clamps).prop_map(|(b, (lo, hi))| (b, lo, hi))
}

fn sampler() -> impl Strategy<Value = Sampler> {
    (filter(), filter(), mip_mode(), wrap(), wrap(), lod_controls()).prop_map(
        |(mag, min, mip, wrap_u, wrap_v, (lod_bias, min_lod, max_lod))| Sampler {
            mag,
            min,
            mip,
            wrap_u,
            wrap_v,
            lod_bias,
            min_lod,
            max_lod,
            compare: None,
        },
    )
}

/// λ in [-3, 12]: uniform, integers, half-integers, and just beside both.
fn lambda() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -3.0f32..=12.0,
        1 => (-3i32..=12).prop_map(|k| k as f32),
        1 => (-3i32..=11).prop_map(|k| k as f32 + 0.5),
        1 => ((-6i32..=24), prop_oneof![Just(-1e-6f32), Just(1e-6f32)]).prop_map(|(k, d)| k as f32 * 0.5 + d),
    ]
}

/// A coordinate in [-4, 4] for a base side of `size` texels: uniform, on
/// texel centres and boundaries of the base and of the next levels, and
/// just beside boundaries.
fn coordinate(size: u32) -> impl Strategy<Value = f32> {
    let n = size as i32;
    let half = (size / 2).max(1) as i32;
    prop_oneof![
        4 => -4.0f32..=4.0,
        1 => (-4 * n..=4 * n).prop_map(move |k| k as f32 / n as f32),
        1 => (-4 * n..4 * n).prop_map(move |k| (k as f32 + 0.5) / n as f32),
        1 => (-4 * half..=4 * half).prop_map(move |k| k as f32 / half as f32),
        1 => Just(0.0f32),
        1 => Just(1.0f32),
        1 => (-4 * n..4 * n, prop_oneof![Just(-1e-6f32), Just(1e-6f32), Just(-1e-3), Just(1e-3)])
            .prop_map(move |(k, d)| k as f32 / n as f32 + d),
    ]
}

// ------------------------------------------------------------------ checking

/// One texture under test, with its reference and the numbers the tolerances need.
struct Subject {
    tex: Texture,
    rtex: reference::Texture,
    span: [f64; 4],
    maxabs: f64,
    /// Base width and height (for a cube: the face size twice).
    width: u32,
    height: u32,
    cube: bool,
}

impl Subject {
    fn new(mut tex: Texture, span: [f64; 4], maxabs: f64) -> Subject {
        tex.build_mips();
        let rtex = reference::Texture::from_texture(&tex, true);
        let (width, height) = (tex.width(), tex.height());
        let cube = tex.kind() == shadercore_texture::TextureKind::Cube;
        Subject { tex, rtex, span, maxabs, width, height, cube }
    }

    fn from_case(c: &Case) -> Subject {
        Subject::new(Texture::new(c.width, c.height, c.texels.clone()).unwrap(), c.span(), c.maxabs())
    }
}

/// The LOD slack ε_λ (0 when λ + bias is not finite: then nothing is rounded).
fn lod_slack(lambda: f32, bias: f32) -> f64 {
    let (l, b) = (lambda as f64, bias as f64);
    if (l + b).is_finite() {
        p2(-22) * (l.abs() + b.abs() + 1.0)
    } else {
        0.0
    }
}

/// The coordinate error bound of one 2D axis, in texels (see the module comment).
fn axis_error(x: f32, size: u32) -> f64 {
    if x.is_nan() {
        p2(-24)
    } else if x.is_infinite() {
        0.0
    } else {
        p2(-23) * ((x as f64).abs() * size as f64 + 0.5)
    }
}

/// Checks one sample against the reference; `what` describes the case.
fn check(subject: &Subject, s: &Sampler, c: [f32; 3], lambda: f32, what: &str) -> Result<(), TestCaseError> {
    let got = sample_texture(&subject.tex, s, c, lambda);
    let rs = reference::Sampler::from(s);
    let c64 = c.map(|x| x as f64);
    let eps_lod = lod_slack(lambda, s.lod_bias);
    let (e_coord, slack) = if subject.cube {
        let n = subject.width as f64;
        (
            2.0 * p2(-21) * (n + 1.0),
            Slack { texel: [p2(-19) * (n + 1.0); 2], lod: eps_lod, exact_boundaries: false, ..Slack::NONE },
        )
    } else {
        // Nearest: within 2^-20 (|u|·size + 1) texels of a boundary (per axis).
        let doubt = |x: f32, n: u32| if x.is_finite() { p2(-20) * ((x as f64).abs() * n as f64 + 1.0) } else { 0.0 };
        let e = axis_error(c[0], subject.width) + axis_error(c[1], subject.height);
        (
            e,
            Slack {
                texel: [doubt(c[0], subject.width), doubt(c[1], subject.height)],
                lod: eps_lod,
                depth_per_level: p2(-23) * subject.maxabs.max(1.0),
                exact_boundaries: true,
            },
        )
    };
    let compare = s.compare.is_some() && !subject.cube;
    let span = if compare { [1.0, 1.0, 1.0, 0.0] } else { subject.span };
    let maxabs = if compare { 1.0 } else { subject.maxabs };
    let bilinear = s.mag == Filter::Bilinear || s.min == Filter::Bilinear;
    let linear = s.mip == MipMode::Linear;
    let tol: [f64; 4] = std::array::from_fn(|k| {
        span[k] * (if bilinear { e_coord } else { 0.0 } + if linear { eps_lod } else { 0.0 }) + ROUNDING * maxabs
    });
    let cands = reference::candidates(&subject.rtex, &rs, c64, lambda as f64, slack);
    let ok = cands.iter().any(|k| k.distance(got.rgba).iter().zip(&tol).all(|(d, t)| d <= t));
    prop_assert!(
        ok,
        "{what}: {}x{} {:?} at {:?} λ {:e}: got {:?}, expected one of {:?} within {:?}",
        subject.width,
        subject.height,
        s,
        c,
        lambda,
        got.rgba,
        cands,
        tol
    );
    // The reported LOD, the magnification flag and the texel count.
    let lod64 = rmip::final_lod(lambda as f64, rs.lod_bias, rs.min_lod, rs.max_lod);
    prop_assert!(
        got.lod as f64 == lod64 || (got.lod as f64 - lod64).abs() <= eps_lod,
        "{what}: LOD {} vs f64 {}",
        got.lod,
        lod64
    );
    prop_assert_eq!(got.minified, got.lod > 0.0, "{}: minified flag at LOD {}", what, got.lod);
    let filter = if got.minified { s.min } else { s.mag };
    let levels = if got.minified { rmip::levels_read(got.lod as f64, rs.mip, subject.rtex.levels()) } else { 1 };
    prop_assert_eq!(got.taps, filter.taps() * levels, "{}: taps at LOD {}", what, got.lod);
    Ok(())
}

// ------------------------------------------------------------------ properties

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(256), failure_persistence: None, ..ProptestConfig::default() })]

    /// Every level's every texel, both against the f64 chain from the base
    /// and against one f64 box step from the f32 level above.
    #[test]
    fn mip_chain_matches_the_f64_chain(c in case(40)) {
        let mut tex = Texture::new(c.width, c.height, c.texels.clone()).unwrap();
        tex.build_mips();
        let base = rmip::Level::from_f32(c.width, c.height, &c.texels);
        let want = rmip::chain(&base);
        let sizes = rmip::level_sizes(c.width, c.height);
        prop_assert_eq!(tex.levels(), sizes.len(), "{}x{}: number of levels", c.width, c.height);
        let maxabs = c.maxabs();
        for (k, level) in want.iter().enumerate() {
            let img = tex.level(0, k);
            prop_assert_eq!((img.width(), img.height()), sizes[k], "{}x{} level {}", c.width, c.height, k);
            let tol = k as f64 * (p2(-24) * maxabs + p2(-149)) + p2(-36) * maxabs;
            // One step from the f32 level above, in f64.
            let step = (k > 0).then(|| {
                let above = tex.level(0, k - 1);
                rmip::chain(&rmip::Level::from_f32(above.width(), above.height(), above.texels())).swap_remove(1)
            });
            for y in 0..img.height() {
                for x in 0..img.width() {
                    let got = img.texel(x, y);
                    let exact = level.at(x, y);
                    for ch in 0..4 {
                        let err = (got[ch] as f64 - exact[ch]).abs();
                        prop_assert!(
                            err <= tol,
                            "{}x{} level {} texel ({}, {}) channel {}: f32 {} vs f64 {} (error {:e} > {:e})",
                            c.width, c.height, k, x, y, ch, got[ch], exact[ch], err, tol
                        );
                    }
                    if let Some(step) = &step {
                        let avg = step.at(x, y);
                        for ch in 0..4 {
                            let err = (got[ch] as f64 - avg[ch]).abs();
                            let tol = p2(-24) * avg[ch].abs() + p2(-149) + p2(-36) * maxabs;
                            prop_assert!(
                                err <= tol,
                                "{}x{} level {} texel ({}, {}) channel {}: {} is not the f32 rounding of the \
                                 average {} of level {} (error {:e})",
                                c.width, c.height, k, x, y, ch, got[ch], avg[ch], k - 1, err
                            );
                        }
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(512), failure_persistence: None, ..ProptestConfig::default() })]

    /// Nearest-mip and linear-mip (trilinear, and nearest within levels),
    /// random wraps per axis, bias and clamps, at random coordinates and λ.
    #[test]
    fn sampling_matches_the_reference(
        (c, points) in case(40).prop_flat_map(|c| {
            let (w, h) = (c.width, c.height);
            (Just(c), prop::collection::vec((coordinate(w), coordinate(h), lambda()), 1..24))
        }),
        s in sampler(),
    ) {
        let subject = Subject::from_case(&c);
        for &(u, v, l) in &points {
            check(&subject, &s, [u, v, 0.0], l, "2D")?;
        }
    }

    /// Cube maps: random directions (with ties, zeros and axis-aligned ones),
    /// faces of 1..=8 texels, every filter and mip mode.
    #[test]
    fn cube_sampling_matches_the_reference(
        n in 1u32..=8,
        faces in prop::collection::vec(texel(), 6 * 64),
        dirs in prop::collection::vec((component(), component(), component(), lambda()), 1..24),
        s in sampler(),
    ) {
        let images: Vec<Image> = (0..6)
            .map(|f| Image::from_fn(n, n, |x, y| faces[f * 64 + (y * n + x) as usize]).unwrap())
            .collect();
        let all: Vec<[f32; 4]> = images.iter().flat_map(|i| i.texels().iter().copied()).collect();
        let tex = Texture::cube(images.try_into().unwrap()).unwrap();
        let subject = Subject::new(tex, span_of(&all), maxabs_of(&all));
        for &(x, y, z, l) in &dirs {
            check(&subject, &s, [x, y, z], l, "cube")?;
        }
    }

    /// Comparison sampling of depth textures, every op, random references
    /// (also exactly a texel's depth, and NaN).
    #[test]
    fn comparison_matches_the_reference(
        (w, h, depths, points) in (side(12), side(12)).prop_flat_map(|(w, h)| {
            let depth = prop_oneof![2 => 0.0f32..=1.0, 1 => (0u32..=8).prop_map(|k| k as f32 / 8.0)];
            let n = (w * h) as usize;
            (
                Just(w),
                Just(h),
                prop::collection::vec(depth, n),
                prop::collection::vec((coordinate(w), coordinate(h), reference_value(n), lambda()), 1..24),
            )
        }),
        s in sampler(),
        op in 0usize..8,
    ) {
        let tex = Texture::depth(w, h, &depths).unwrap();
        let texels: Vec<[f32; 4]> = depths.iter().map(|&d| [d, 0.0, 0.0, 1.0]).collect();
        let subject = Subject::new(tex, span_of(&texels), 1.0);
        let s = Sampler { compare: Some(Compare::NAMES[op].1), ..s };
        for &(u, v, r, l) in &points {
            let r = match r {
                RefValue::Texel(i) => depths[i],
                RefValue::Value(x) => x,
            };
            check(&subject, &s, [u, v, r], l, "compare")?;
            // The pass fraction is in [0, 1] and alpha is 1 (up to the lerps' rounding).
            let got = sample_texture(&subject.tex, &s, [u, v, r], l).rgba;
            prop_assert!(got[0] == got[1] && got[1] == got[2], "{:?}", got);
            let (f, a) = (got[0] as f64, got[3] as f64);
            prop_assert!((-ROUNDING..=1.0 + ROUNDING).contains(&f) && (a - 1.0).abs() <= ROUNDING, "{:?}", got);
        }
    }
}

/// A cube-direction component: uniform, 0, ±1, ±0.5 (for ties and edges).
fn component() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -1.0f32..=1.0,
        1 => Just(0.0f32),
        1 => prop_oneof![Just(1.0f32), Just(-1.0), Just(0.5), Just(-0.5)],
        1 => -100.0f32..=100.0,
    ]
}

#[derive(Clone, Copy, Debug)]
enum RefValue {
    /// Exactly the depth of texel i.
    Texel(usize),
    Value(f32),
}

fn reference_value(n: usize) -> impl Strategy<Value = RefValue> {
    prop_oneof![
        3 => (-0.1f32..=1.1).prop_map(RefValue::Value),
        2 => (0..n).prop_map(RefValue::Texel),
        1 => (0u32..=8).prop_map(|k| RefValue::Value(k as f32 / 8.0)),
        1 => Just(RefValue::Value(f32::NAN)),
    ]
}

// ------------------------------------------------------------------ extremes

/// Coordinates no sample may get wrong.
const EXTREME_COORDS: [f32; 9] = [1e7, -1e7, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 0.0, -0.0, 1.0, -1.0];
/// λ values no sample may get wrong (40 is far beyond the last level of any
/// texture here).
const EXTREME_LAMBDAS: [f32; 8] = [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -1e30, 1e30, 40.0, -40.0, -0.0];

fn same_bits(a: [f32; 4], b: [f32; 4]) -> bool {
    a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(256), failure_persistence: None, ..ProptestConfig::default() })]

    /// Extreme coordinates and LODs never panic and give defined results:
    ///
    /// * against the reference, which defines them: NaN reads as 0; ±∞
    ///   saturates the texel position (to 2^63 - 1 or -2^63) with a bilinear
    ///   fraction of 0, so exactly one texel per axis is read, wrapped; a
    ///   NaN λ (λ + bias NaN) is LOD 0 *before* the clamps (the bias is not
    ///   added); ±∞ and ±1e30 clamp to max_lod / min_lod; past the last
    ///   level the last level is read (nearest-mip and linear-mip alike).
    ///   At ±1e7 the f32 position has lost its sub-texel part (the
    ///   tolerance 2^-23 · 1e7 · size texels exceeds a texel), so bilinear
    ///   results there are only checked to lie within the texel range;
    ///   nearest ones are exact (1e7 · size is an integer, exact in f32);
    /// * bit for bit: NaN is coordinate 0; with clamp, +∞ reads like 1 and
    ///   -∞ like 0; λ = 40, 1e30 and +∞ give the same result, and so do
    ///   λ = -40, -1e30 and -∞; every result is finite (the texels are).
    #[test]
    fn extremes_are_defined(
        c in case(12),
        s in sampler(),
        iu in 0..EXTREME_COORDS.len(),
        iv in 0..EXTREME_COORDS.len(),
        il in 0..EXTREME_LAMBDAS.len(),
        other in -4.0f32..4.0,
        ordinary_lambda in lambda(),
        which in 0..4u8,
    ) {
        let subject = Subject::from_case(&c);
        let (u, v) = match which {
            0 | 3 => (EXTREME_COORDS[iu], EXTREME_COORDS[iv]),
            1 => (EXTREME_COORDS[iu], other),
            _ => (other, EXTREME_COORDS[iv]),
        };
        let l = if which == 3 { ordinary_lambda } else { EXTREME_LAMBDAS[il] };
        let got = sample_texture(&subject.tex, &s, [u, v, 0.0], l);
        prop_assert!(got.rgba.iter().all(|x| x.is_finite()), "{:?}", got);
        prop_assert!(got.lod.is_finite(), "LOD {}", got.lod);
        let huge = |x: f32| x.abs() == 1e7;
        let bilinear = s.mag == Filter::Bilinear || s.min == Filter::Bilinear;
        if bilinear && (huge(u) || huge(v)) {
            let range = c.span();
            let lo: [f64; 4] =
                std::array::from_fn(|k| c.texels.iter().map(|t| t[k] as f64).fold(f64::INFINITY, f64::min));
            for k in 0..4 {
                let x = got.rgba[k] as f64;
                prop_assert!(
                    x >= lo[k] - ROUNDING * c.maxabs() && x <= lo[k] + range[k] + ROUNDING * c.maxabs(),
                    "{:?} at ({:e}, {:e}) λ {}: {:?} outside the texel range", s, u, v, l, got.rgba
                );
            }
        } else {
            check(&subject, &s, [u, v, 0.0], l, "extreme")?;
        }
        let at = |u: f32, v: f32, l: f32| sample_texture(&subject.tex, &s, [u, v, 0.0], l).rgba;
        let u0 = if u.is_nan() { 0.0 } else { u };
        let v0 = if v.is_nan() { 0.0 } else { v };
        prop_assert!(same_bits(got.rgba, at(u0, v0, l)), "NaN must read as 0: {:?} at ({}, {})", s, u, v);
        let clamp_inf = |x: f32, w: Wrap| if w == Wrap::Clamp && x.is_infinite() { if x > 0.0 { 1.0 } else { 0.0 } } else { x };
        let (uc, vc) = (clamp_inf(u0, s.wrap_u), clamp_inf(v0, s.wrap_v));
        prop_assert!(same_bits(got.rgba, at(uc, vc, l)), "clamp: ±∞ must read like 1 / 0: {:?} at ({}, {})", s, u, v);
        for group in [[40.0f32, 1e30, f32::INFINITY], [-40.0f32, -1e30, f32::NEG_INFINITY]] {
            let first = at(u, v, group[0]);
            for &l in &group[1..] {
                prop_assert!(same_bits(first, at(u, v, l)), "{:?} at ({}, {}): λ {} vs {}", s, u, v, group[0], l);
            }
        }
    }

    /// Cube directions with infinite, NaN, zero, huge and tiny components:
    /// a zero, NaN or infinite direction reads face +x at its centre, bit for
    /// bit like the direction (1, 0, 0); everything else matches the reference.
    #[test]
    fn extreme_cube_directions_are_defined(
        n in 1u32..=4,
        faces in prop::collection::vec(texel(), 6 * 16),
        comps in prop::array::uniform3(prop_oneof![
            Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(f32::NAN), Just(0.0f32), Just(-0.0f32),
            Just(1e30f32), Just(-1e30f32), Just(1e-30f32), Just(1e-45f32), -1.0f32..=1.0,
        ]),
        s in sampler(),
        l in lambda(),
    ) {
        let images: Vec<Image> = (0..6)
            .map(|f| Image::from_fn(n, n, |x, y| faces[f * 16 + (y * n + x) as usize]).unwrap())
            .collect();
        let all: Vec<[f32; 4]> = images.iter().flat_map(|i| i.texels().iter().copied()).collect();
        let subject = Subject::new(Texture::cube(images.try_into().unwrap()).unwrap(), span_of(&all), maxabs_of(&all));
        let got = sample_texture(&subject.tex, &s, comps, l).rgba;
        prop_assert!(got.iter().all(|x| x.is_finite()), "{:?}", got);
        let degenerate = comps.iter().any(|x| !x.is_finite()) || comps.iter().all(|&x| x == 0.0);
        if degenerate {
            let centre = sample_texture(&subject.tex, &s, [1.0, 0.0, 0.0], l).rgba;
            prop_assert!(same_bits(got, centre), "{:?}: {:?} vs +x centre {:?}", comps, got, centre);
        }
        check(&subject, &s, comps, l, "cube extreme")?;
    }
}

// ------------------------------------------------------------------ pinned cases

/// A 16×16 texture whose levels are told apart by their texels: channel c of
/// base texel (x, y) is bit c of x, so channel c of texel x of level j is bit
/// c - j of x for c ≥ j and exactly 0.5 for c < j.
fn bits_texture() -> Texture {
    let img = Image::from_fn(16, 16, |x, _| std::array::from_fn(|c| ((x >> c) & 1) as f32)).unwrap();
    let mut t = Texture::from_image(img);
    t.build_mips();
    t
}

/// The value of texel x of level j of [`bits_texture`].
fn bits_level(j: u32, x: u32) -> [f32; 4] {
    std::array::from_fn(|c| if (c as u32) < j { 0.5 } else { ((x >> (c as u32 - j)) & 1) as f32 })
}

#[test]
fn bits_texture_levels_are_as_designed() {
    let t = bits_texture();
    for j in 0..t.levels() as u32 {
        let img = t.level(0, j as usize);
        for x in 0..img.width() {
            assert_eq!(img.texel(x, 0), bits_level(j, x), "level {j} texel {x}");
        }
    }
}

/// The nearest-mip sampler on [`bits_texture`] at u = 1.5/16 (texel 1 of
/// level 0, texel 0 of every level below): (rgba, minified) at λ, and the
/// value level j must give.
fn nearest_mip_at(l: f32) -> ([f32; 4], bool) {
    let s = Sampler { mip: MipMode::Nearest, ..Sampler::new(Filter::Nearest, Wrap::Repeat) };
    let r = sample_texture(&bits_texture(), &s, [1.5 / 16.0, 0.5, 0.0], l);
    (r.rgba, r.minified)
}

fn nearest_mip_level_value(j: u32) -> [f32; 4] {
    bits_level(j, if j == 0 { 1 } else { 0 })
}

/// Nearest-mip: ⌈λ + ½⌉ − 1, so λ = k + ½ exactly is level k (rounded half
/// down), two f32 steps above it level k + 1, and integers are level
/// centres. No rounding is involved at these λ, so there is no slack here.
/// (The f32 just above k + ½: see the ignored test below.)
#[test]
fn nearest_mip_boundaries_are_exact() {
    let (at, level_value) = (nearest_mip_at, nearest_mip_level_value);
    assert_eq!(at(0.0), (level_value(0), false));
    assert_eq!(at(0.5), (level_value(0), true));
    for k in 0..4u32 {
        let b = k as f32 + 0.5;
        assert_eq!(at(b).0, level_value(k), "λ = {b}");
        assert_eq!(at(f32::from_bits(b.to_bits() + 2)).0, level_value(k + 1), "λ two steps above {b}");
        assert_eq!(at(k as f32 + 1.0).0, level_value(k + 1), "λ = {}", k + 1);
        assert_eq!(at(f32::from_bits((k as f32 + 1.0).to_bits() - 1)).0, level_value(k + 1), "λ just below {}", k + 1);
    }
    // Past the last level (4): the last level.
    assert_eq!(at(4.6).0, level_value(4));
    assert_eq!(at(100.0).0, level_value(4));
}

/// The documented rule ⌈λ + ½⌉ − 1 gives level k + 1 for every λ > k + ½,
/// but the f32 code rounds `lod + 0.5` before the ceiling: for the f32 just
/// above k + ½ the sum is a tie that rounds to even, down onto k + 1, when
/// k + 1 is a power of two (λ = 0.50000006, 1.5000001, 3.5000002, ...), and
/// level k is read. (`(lod - 0.5).ceil()` is exact for every LOD.)
#[test]
fn nearest_mip_just_above_half_picks_the_upper_level() {
    for k in 0..4u32 {
        let b = k as f32 + 0.5;
        let above = f32::from_bits(b.to_bits() + 1);
        assert_eq!(nearest_mip_at(above).0, nearest_mip_level_value(k + 1), "λ = {above} (just above {b})");
    }
}

/// Trilinear: integer λ reads one level's value exactly but is counted as
/// two levels (8 texels) below the last level; at and past the last level one
/// level is read (4 texels); between levels the blend is (1 - f)·a + f·b.
#[test]
fn trilinear_levels_and_texel_counts() {
    let t = bits_texture();
    let s = Sampler::trilinear(Wrap::Repeat);
    let u = 0.125;
    for j in 1..=4u32 {
        let r = sample_texture(&t, &s, [u, 0.5, 0.0], j as f32);
        assert!(r.minified);
        assert_eq!(r.taps, if j < 4 { 8 } else { 4 }, "λ = {j}");
        // The reference at the same λ.
        let rtex = reference::Texture::from_texture(&t, true);
        let want = reference::sample(&rtex, &reference::Sampler::from(&s), [u as f64, 0.5, 0.0], j as f64);
        assert_eq!(want.taps, r.taps);
        for c in 0..4 {
            assert!((r.rgba[c] as f64 - want.rgba[c]).abs() < 1e-6, "λ = {j}: {:?} vs {:?}", r.rgba, want.rgba);
        }
    }
    // Halfway between levels 2 and 3 at the centre of level 3's texel 0
    // (u = 1/16: level 2 position 0.25 blends texels 3 and 0 by repeat).
    let r = sample_texture(&t, &s, [0.0625, 0.5, 0.0], 2.5);
    let rtex = reference::Texture::from_texture(&t, true);
    let want = reference::sample(&rtex, &reference::Sampler::from(&s), [0.0625, 0.5, 0.0], 2.5);
    for c in 0..4 {
        assert!((r.rgba[c] as f64 - want.rgba[c]).abs() < 1e-6, "{:?} vs {:?}", r.rgba, want.rgba);
    }
    assert_eq!(r.taps, 8);
    // Magnified (λ ≤ 0): level 0 only, with the mag filter.
    let r = sample_texture(&t, &s, [0.0625, 0.5, 0.0], -1.0);
    assert!(!r.minified);
    assert_eq!(r.taps, 4);
    // u = 1/16 is the edge between texels 0 and 1 of level 0: their average.
    assert_eq!(r.rgba, [0.5, 0.0, 0.0, 0.0]);
}

/// Bias and clamps: λ + bias, then max(·, min_lod), then min(·, max_lod).
/// Where λ + bias is exact in f32, shifting λ by the bias is bit-identical,
/// and clamping is the same as sampling at the bound.
#[test]
fn bias_and_clamps() {
    let t = bits_texture();
    let base = Sampler::trilinear(Wrap::Mirror);
    let c = [0.3f32, 0.7, 0.0];
    for &bias in &[-1.5f32, -0.25, 0.0, 0.75, 2.0] {
        for k in -8..=40 {
            let l = k as f32 * 0.125;
            let biased = sample_texture(&t, &Sampler { lod_bias: bias, ..base }, c, l);
            let shifted = sample_texture(&t, &base, c, l + bias);
            assert_eq!(biased, shifted, "bias {bias} at λ {l}");
        }
    }
    let clamped = Sampler { min_lod: 1.25, max_lod: 2.5, ..base };
    for k in -8..=40 {
        let l = k as f32 * 0.125;
        let got = sample_texture(&t, &clamped, c, l);
        let bound = l.clamp(1.25, 2.5);
        assert_eq!(got, sample_texture(&t, &base, c, bound), "λ {l}");
        assert_eq!(got.lod, bound);
    }
    // min_lod > 0 minifies even a magnified λ; max_lod ≤ 0 magnifies everything.
    let r = sample_texture(&t, &Sampler { min_lod: 0.5, ..base }, c, f32::NEG_INFINITY);
    assert!(r.minified && r.lod == 0.5);
    let r = sample_texture(&t, &Sampler { max_lod: 0.0, ..base }, c, f32::INFINITY);
    assert!(!r.minified && r.lod == 0.0);
    // min_lod > max_lod (only possible outside the batch format): max_lod wins.
    let r = sample_texture(&t, &Sampler { min_lod: 3.0, max_lod: 1.0, ..base }, c, 0.0);
    assert_eq!(r.lod, 1.0);
    // NaN λ: LOD 0, the bias not applied, then clamped.
    let r = sample_texture(&t, &Sampler { lod_bias: 2.0, ..base }, c, f32::NAN);
    assert_eq!(r.lod, 0.0);
    let r = sample_texture(&t, &Sampler { lod_bias: 2.0, min_lod: 1.0, ..base }, c, f32::NAN);
    assert_eq!(r.lod, 1.0);
}

/// Wrap modes on integer texel positions, the f32 code against OpenGL's formulas.
#[test]
fn wrap_index_matches_the_gl_formulas() {
    for size in (1..=9u32).chain([16, 64, 256, 1 << 14, 1000]) {
        for i in (-40i64..40).chain([i64::MIN, i64::MIN + 1, i64::MAX - 1, i64::MAX]) {
            for (w, r) in [
                (Wrap::Repeat, reference::Wrap::Repeat),
                (Wrap::Clamp, reference::Wrap::Clamp),
                (Wrap::Mirror, reference::Wrap::Mirror),
            ] {
                assert_eq!(shadercore_texture::wrap_index(i, size, w), reference::wrap(i, size, r), "{i} {size} {w:?}");
            }
        }
    }
}

/// Mirror at the texture's edges: u = -0.25 on 2 texels is texel 0 (mirrored
/// copy), 1.25 is texel 1, 2.25 texel 0 again.
#[test]
fn mirror_pins() {
    let img = Image::from_fn(2, 1, |x, _| [x as f32, 0.0, 0.0, 1.0]).unwrap();
    let t = Texture::from_image(img);
    let s = Sampler::new(Filter::Nearest, Wrap::Mirror);
    let at = |u: f32| sample_texture(&t, &s, [u, 0.5, 0.0], 0.0).rgba[0];
    assert_eq!(
        [at(-0.75), at(-0.25), at(0.25), at(0.75), at(1.25), at(1.75), at(2.25)],
        [1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]
    );
}

/// Comparison: each tap passes when `reference OP depth`; the filter averages
/// the 0/1 results; r = g = b = the fraction, a = 1.
#[test]
fn comparison_pins() {
    let t = Texture::depth(2, 1, &[0.25, 0.75]).unwrap();
    let at = |op: Compare, r: f32, u: f32| {
        let s = Sampler { compare: Some(op), ..Sampler::new(Filter::Bilinear, Wrap::Clamp) };
        sample_texture(&t, &s, [u, 0.5, r], 0.0).rgba
    };
    // Halfway between the two texels: one passes, one fails.
    assert_eq!(at(Compare::Less, 0.5, 0.5), [0.5, 0.5, 0.5, 1.0]);
    assert_eq!(at(Compare::Greater, 0.5, 0.5), [0.5, 0.5, 0.5, 1.0]);
    assert_eq!(at(Compare::LessEqual, 0.75, 0.5), [0.5, 0.5, 0.5, 1.0]);
    assert_eq!(at(Compare::Equal, 0.75, 0.75), [1.0, 1.0, 1.0, 1.0]);
    assert_eq!(at(Compare::NotEqual, f32::NAN, 0.5), [1.0, 1.0, 1.0, 1.0]);
    assert_eq!(at(Compare::GreaterEqual, f32::NAN, 0.5), [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(at(Compare::Always, 0.0, 0.5), [1.0, 1.0, 1.0, 1.0]);
    assert_eq!(at(Compare::Never, 0.0, 0.5), [0.0, 0.0, 0.0, 1.0]);
    // A quarter of the way: 0.75 of texel 0 (0.25 < 0.5 passes for Greater).
    assert_eq!(at(Compare::Greater, 0.5, 0.375), [0.75, 0.75, 0.75, 1.0]);
}
