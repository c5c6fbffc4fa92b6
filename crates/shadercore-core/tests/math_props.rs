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
        check_unary("sin", xs, vector::sin, scalar::sin);
        check_unary("cos", xs, vector::cos, scalar::cos);
    }

    /// sin and cos over the arguments that matter most (and the thresholds
    /// of the range reduction), vector against scalar.
    #[test]
    fn sin_cos_vector_equals_scalar(xs in prop::array::uniform8(prop_oneof![
        -20.0f32..20.0,
        -9000.0f32..9000.0,
        -2e7f32..2e7,
        prop::sample::select(vec![8192.0f32, 8192.001, -8192.0, 16_777_215.0, 16_777_216.0, -16_777_215.0,
            std::f32::consts::FRAC_PI_4, std::f32::consts::PI, 0.0, -0.0]),
    ])) {
        check_unary("sin", xs, vector::sin, scalar::sin);
        check_unary("cos", xs, vector::cos, scalar::cos);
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

/// The error of `got` against `exact` in units of 2^-24 (half an ulp of 1): the
/// absolute error that sin and cos are bounded by, since their results lie in [-1, 1].
fn abs_units(got: f32, exact: f64) -> f64 {
    (got as f64 - exact).abs() * 16_777_216.0
}

/// Bounds of sin and cos against f64, as the ISA manual states them: within
/// [`SIN_ULP`] ulp for |a| ≤ π/4 (no range reduction), and an absolute error
/// within [`SIN_ABS`]·2^-24 for |a| ≤ 8192, where the reduction is exact.
const SIN_ULP: f64 = 2.0;
const SIN_ABS: f64 = 2.0;

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(20_000), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn sin_cos_within_2_ulp_on_the_first_octant(x in prop_oneof![
        -std::f32::consts::FRAC_PI_4..std::f32::consts::FRAC_PI_4,
        (0u32..0x3f49_0fdb).prop_map(f32::from_bits), // every bit pattern in [0, π/4)
    ]) {
        let (s, c) = (scalar::sin(x), scalar::cos(x));
        let (es, ec) = ((x as f64).sin(), (x as f64).cos());
        prop_assert!(ulps(s, es) <= SIN_ULP, "sin({:e}) = {:e}, exact {:e}: {} ulp", x, s, es, ulps(s, es));
        prop_assert!(ulps(c, ec) <= SIN_ULP, "cos({:e}) = {:e}, exact {:e}: {} ulp", x, c, ec, ulps(c, ec));
    }

    #[test]
    fn sin_cos_absolute_error_up_to_8192(x in prop_oneof![-8192.0f32..=8192.0, -10.0f32..10.0]) {
        let (s, c) = (scalar::sin(x), scalar::cos(x));
        let (es, ec) = ((x as f64).sin(), (x as f64).cos());
        prop_assert!(abs_units(s, es) <= SIN_ABS, "sin({:e}) = {:e}, exact {:e}", x, s, es);
        prop_assert!(abs_units(c, ec) <= SIN_ABS, "cos({:e}) = {:e}, exact {:e}", x, c, ec);
    }
}

/// The largest errors of sin and cos over every f32 in [-8192, 8192] (in ulp
/// on [0, π/4], in 2^-24 elsewhere): `cargo test --release -p shadercore-core
/// --test integration math_props:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn sin_cos_exhaustive_sweep() {
    let (mut ulp_max, mut abs_max, mut far_max) = (0f64, 0f64, 0f64);
    for bits in 0u32..=8192f32.to_bits() {
        let x = f32::from_bits(bits);
        for (got, exact) in [(scalar::sin(x), (x as f64).sin()), (scalar::cos(x), (x as f64).cos())] {
            abs_max = abs_max.max(abs_units(got, exact));
            if x <= std::f32::consts::FRAC_PI_4 {
                ulp_max = ulp_max.max(ulps(got, exact));
            }
        }
    }
    for bits in (8192f32.to_bits() + 1..=16_777_215f32.to_bits()).step_by(97) {
        let x = f32::from_bits(bits);
        far_max = far_max.max(abs_units(scalar::sin(x), (x as f64).sin()));
        far_max = far_max.max(abs_units(scalar::cos(x), (x as f64).cos()));
    }
    println!("sin/cos: {ulp_max} ulp on [0, pi/4]; {abs_max} x 2^-24 on [0, 8192]; {far_max} x 2^-24 on (8192, 2^24)");
    assert!(ulp_max <= SIN_ULP && abs_max <= SIN_ABS);
}

#[test]
fn sin_cos_edges() {
    assert_eq!(scalar::sin(0.0).to_bits(), 0f32.to_bits());
    assert_eq!(scalar::sin(-0.0).to_bits(), (-0f32).to_bits());
    assert_eq!(scalar::cos(0.0), 1.0);
    assert_eq!(scalar::cos(-0.0), 1.0);
    for x in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
        assert!(scalar::sin(x).is_nan() && scalar::cos(x).is_nan(), "sin/cos({x})");
    }
    assert_eq!(scalar::sin(16_777_216.0), 0.0);
    assert_eq!(scalar::cos(-3e38), 0.0);
    // Odd and even, exactly.
    for x in [0.3f32, 1.0, 2.5, 100.0, 8191.0, 1e6] {
        assert_eq!(scalar::sin(-x).to_bits(), (-scalar::sin(x)).to_bits(), "sin(-{x})");
        assert_eq!(scalar::cos(-x).to_bits(), scalar::cos(x).to_bits(), "cos(-{x})");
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

/// Every f32 through the vector exp2, log2, sin and cos, and the fast
/// precision's exp2 and log2, against the scalar specification, bit for bit:
/// the proptests above sample the space, this covers it (`cargo test
/// --release -p shadercore-core --test integration math_props:: -- --ignored`,
/// about five minutes; with `RUSTFLAGS=""` it checks the SSE2 build).
#[test]
#[ignore]
fn transcendentals_vector_equal_scalar_exhaustive() {
    use shadercore_core::math::fast;
    type Pair = (&'static str, fn(f32x8) -> f32x8, fn(f32) -> f32);
    let functions: [Pair; 6] = [
        ("exp2", vector::exp2, scalar::exp2),
        ("log2", vector::log2, scalar::log2),
        ("sin", vector::sin, scalar::sin),
        ("cos", vector::cos, scalar::cos),
        ("fast exp2", fast::vector::exp2, fast::scalar::exp2),
        ("fast log2", fast::vector::log2, fast::scalar::log2),
    ];
    for (name, v, s) in functions {
        for base in (0..=u32::MAX).step_by(8) {
            let xs: [f32; 8] = std::array::from_fn(|k| f32::from_bits(base + k as u32));
            let got = bits(v(f32x8::from(xs)).to_array());
            let want = bits(xs.map(s));
            assert_eq!(got, want, "{name} of the bits {:08x?}", bits(xs));
        }
    }
}
