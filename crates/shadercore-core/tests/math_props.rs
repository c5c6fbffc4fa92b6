//! The ISA's arithmetic: the vector functions equal the scalar specification
//! bit for bit, and the scalar specification is accurate against f64.

use proptest::prelude::*;
use shadercore_core::math::{scalar, vector};
use wide::f32x8;

/// f32 bit patterns: anything, with the special values over-represented.
fn f32_bits() -> impl Strategy<Value = f32> {
    let special = prop::sample::select(vec![
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        0.5,
        2.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7fc0_1234), // a NaN with a payload
        f32::from_bits(0xffa0_0001), // a signalling NaN
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        f32::from_bits(1), // the smallest denormal
        f32::from_bits(0x8000_0001),
        f32::from_bits(0x007f_ffff), // the largest denormal
        f32::MAX,
        f32::MIN,
        128.0,
        127.999_99,
        -150.0,
        -149.5,
        -126.0,
        0.999_999_94,
        1.000_000_1,
        8_388_608.0,
        -8_388_608.5,
        16_777_216.0,
    ]);
    prop_oneof![
        2 => any::<u32>().prop_map(f32::from_bits),
        1 => special,
        1 => -300.0f32..300.0,
    ]
}

fn lanes() -> impl Strategy<Value = [f32; 8]> {
    prop::array::uniform8(f32_bits())
}

fn bits(x: [f32; 8]) -> [u32; 8] {
    x.map(f32::to_bits)
}

fn check_unary(name: &str, xs: [f32; 8], v: fn(f32x8) -> f32x8, s: fn(f32) -> f32) {
    let got = v(f32x8::from(xs)).to_array();
    let want = xs.map(s);
    assert_eq!(bits(got), bits(want), "{name}({xs:?}): vector {got:?}, scalar {want:?}");
}

/// Compares bit for bit; with `any_nan`, every NaN equals every NaN.
fn check_binary(
    name: &str,
    a: [f32; 8],
    b: [f32; 8],
    v: fn(f32x8, f32x8) -> f32x8,
    s: fn(f32, f32) -> f32,
    any_nan: bool,
) {
    let got = v(f32x8::from(a), f32x8::from(b)).to_array();
    let want: [f32; 8] = std::array::from_fn(|i| s(a[i], b[i]));
    let canon = |x: [f32; 8]| x.map(|x| if any_nan && x.is_nan() { f32::NAN.to_bits() } else { x.to_bits() });
    assert_eq!(canon(got), canon(want), "{name}({a:?}, {b:?}): vector {got:?}, scalar {want:?}");
}

/// `n` cases, or `PROPTEST_CASES` when set (for longer runs).
fn cases(n: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(2048), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn vector_equals_scalar_unary(xs in lanes()) {
        check_unary("exp2", xs, vector::exp2, scalar::exp2);
        check_unary("log2", xs, vector::log2, scalar::log2);
        check_unary("fract", xs, vector::fract, scalar::fract);
        check_unary("rsq", xs, vector::rsq, scalar::rsq);
        check_unary("floor", xs, vector::floor, f32::floor);
    }

    #[test]
    fn vector_equals_scalar_binary(a in lanes(), b in lanes(), mix in any::<u8>()) {
        // Make some lanes equal (or equal up to sign), where min/max must
        // break ties (signed zeros) and NaN handling the same way.
        let mut b = b;
        for i in 0..8 {
            match (mix >> i) & 1 {
                1 if i % 2 == 0 => b[i] = a[i],
                1 => b[i] = -a[i],
                _ => {}
            }
        }
        check_binary("min", a, b, vector::min, scalar::min, false);
        check_binary("max", a, b, vector::max, scalar::max, false);
        // pow: bit for bit except NaN payloads (see `pow_nan_payload`).
        check_binary("pow", a, b, vector::pow, scalar::pow, true);
    }

    /// Every lane of the vector result is computed independently.
    #[test]
    fn lanes_are_independent(xs in lanes(), lane in 0usize..8, x in f32_bits()) {
        let mut ys = xs;
        ys[lane] = x;
        let a = vector::exp2(f32x8::from(xs)).to_array();
        let b = vector::exp2(f32x8::from(ys)).to_array();
        for i in (0..8).filter(|&i| i != lane) {
            prop_assert_eq!(a[i].to_bits(), b[i].to_bits());
        }
    }
}

/// The error of `got` in units in the last place of the exact value `exact`
/// (the ulp of f32 numbers in exact's binade; denormals have ulp 2^-149).
fn ulps(got: f32, exact: f64) -> f64 {
    let e = ((exact.abs().to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let ulp = 2f64.powi(e.max(-126) - 23);
    (got as f64 - exact).abs() / ulp
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(20_000), failure_persistence: None, ..ProptestConfig::default() })]

    /// exp2 over inputs whose results are normal f32 numbers.
    #[test]
    fn exp2_within_2_ulp(x in prop_oneof![
        -126.0f32..128.0,
        -1.0f32..1.0,
        // every bit pattern in [-126, 128)
        (0u32..0x4300_0000).prop_map(f32::from_bits),
        (0x8000_0000u32..=0xc2fc_0000).prop_map(f32::from_bits),
    ]) {
        let got = scalar::exp2(x);
        let exact = (x as f64).exp2();
        prop_assert!(ulps(got, exact) <= 2.0, "exp2({:e}) = {:e}, exact {:e}: {} ulp", x, got, exact, ulps(got, exact));
    }

    /// log2 over every positive normal f32.
    #[test]
    fn log2_within_2_ulp(x in prop_oneof![
        (0x0080_0000u32..0x7f80_0000).prop_map(f32::from_bits),
        (0x3f00_0000u32..0x4000_0000).prop_map(f32::from_bits), // [0.5, 2)
        (0x3f7f_0000u32..0x3f81_0000).prop_map(f32::from_bits), // around 1
    ]) {
        let got = scalar::log2(x);
        let exact = (x as f64).log2();
        prop_assert!(ulps(got, exact) <= 2.0, "log2({:e}) = {:e}, exact {:e}: {} ulp", x, got, exact, ulps(got, exact));
    }

    /// pow(a, b) = exp2(b * log2(a)) for a in (0, 1], b in [0, 128].
    ///
    /// The bound: log2 is within 2 ulp (relative 2^-22) and the product
    /// `y = b * log2(a)` rounds once more (2^-24), so `y` is off by at most
    /// `|y| * 5 * 2^-24`; exp2 turns an absolute error dy into a relative one
    /// of `ln 2 * dy`, and adds its own 2 ulp (2^-22). Hence
    /// `rel <= ln2 * 5 * 2^-24 * |y| + 2^-22 <= 2.1e-7 * |y| + 2.4e-7`,
    /// checked as `2.5e-7 * (|y| + 1)`. Results below f32::MIN_POSITIVE
    /// (|y| > 126) are checked against the same bound in absolute terms,
    /// relative to MIN_POSITIVE, since denormals carry fewer digits.
    #[test]
    fn pow_relative_error(
        a in prop_oneof![
            (1u32..=0x3f80_0000).prop_map(f32::from_bits),
            0.0f32..=1.0,
            0.99f32..=1.0,
        ].prop_filter("base in (0, 1]", |&a| a > 0.0),
        b in prop_oneof![0.0f32..=128.0, 0.0f32..=1.0, prop::sample::select(vec![0.0f32, 1.0, 2.0, 0.5, 128.0])],
    ) {
        let got = scalar::pow(a, b) as f64;
        let y = b as f64 * (a as f64).log2();
        let exact = y.exp2();
        let bound = 2.5e-7 * (y.abs() + 1.0);
        let err = (got - exact).abs() / exact.max(f32::MIN_POSITIVE as f64);
        prop_assert!(err <= bound, "pow({:e}, {:e}) = {:e}, exact {:e}: relative error {:e} > {:e}", a, b, got, exact, err, bound);
    }
}

/// `math.rs` promises that vector and scalar "agree bit for bit"; for pow they
/// do except for the payload of a NaN result. With a NaN exponent carrying a
/// payload and a negative base (log2 gives the canonical NaN), the scalar
/// `b * log2(a)` keeps b's payload and the vector one returns the canonical
/// NaN. Rust does not specify which NaN payload an operation propagates
/// (RFC 3514), so only canonicalising NaN results would make this exact.
#[test]
fn pow_nan_payload() {
    let a = std::hint::black_box(-247.439_12f32);
    let b = std::hint::black_box(f32::from_bits(0x7fc0_1234));
    let scalar = scalar::pow(a, b);
    let vector = vector::pow(f32x8::splat(a), f32x8::splat(b)).to_array()[0];
    assert_eq!(
        scalar.to_bits(),
        vector.to_bits(),
        "pow(-247.43912, NaN(0x7fc01234)): scalar {:#x}, vector {:#x}",
        scalar.to_bits(),
        vector.to_bits()
    );
}

#[test]
fn exp2_and_log2_edges() {
    assert_eq!(scalar::exp2(0.0), 1.0);
    assert_eq!(scalar::exp2(128.0), f32::INFINITY);
    assert_eq!(scalar::exp2(-151.0), 0.0);
    assert_eq!(scalar::exp2(f32::NEG_INFINITY), 0.0);
    assert!(scalar::exp2(f32::NAN).is_nan());
    assert_eq!(scalar::log2(1.0), 0.0);
    assert_eq!(scalar::log2(0.0), f32::NEG_INFINITY);
    assert_eq!(scalar::log2(-0.0), f32::NEG_INFINITY);
    assert_eq!(scalar::log2(f32::INFINITY), f32::INFINITY);
    assert!(scalar::log2(-1.0).is_nan());
    assert_eq!(scalar::pow(0.0, 0.0), 1.0);
    assert_eq!(scalar::pow(f32::NAN, 0.0), 1.0);
    assert_eq!(scalar::pow(1.0, f32::NAN), 1.0);
    for k in -126..=127 {
        assert_eq!(scalar::exp2(k as f32), 2f32.powi(k), "exp2({k})");
        assert_eq!(scalar::log2(2f32.powi(k)), k as f32, "log2(2^{k})");
    }
}
