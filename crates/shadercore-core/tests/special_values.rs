//! Pins every special value that `isa/README.md` documents.
//!
//! Each test assembles a tiny program, puts the special inputs in `v`
//! registers (one fragment per lane, so they go through the vector code) and
//! compares the outputs bit for bit: `+0` and `-0` differ, and any NaN
//! matches a NaN.

use shadercore_core::{run_functional, Batch, RunConfig, RunResult};
use shadercore_isa::assemble;
use shadercore_texture::{Filter, Sampler, Texture, Wrap};

const NAN: f32 = f32::NAN;
const INF: f32 = f32::INFINITY;
/// The smallest positive denormal, 2^-149.
const DENORM_MIN: f32 = 1.0e-45;
/// 0.99999994, the largest f32 below 1.
const BELOW_ONE: f32 = 0.999_999_94;

fn pow2(k: i32) -> f32 {
    2f64.powi(k) as f32
}

fn run(src: &str, inputs: &[Vec<f32>], constants: &[f32]) -> RunResult {
    let program = assemble("t.sasm", src).unwrap_or_else(|d| panic!("{d}")).program;
    let n = inputs.first().map_or(1, Vec::len);
    let mut batch = Batch::new(n);
    for (k, column) in inputs.iter().enumerate() {
        batch.set_input(k, column.clone());
    }
    batch.constants = constants.to_vec();
    run_functional(&program, &batch, &RunConfig::new(8).unwrap()).unwrap()
}

/// Runs `src` and returns o0.
fn o0(src: &str, inputs: &[Vec<f32>], constants: &[f32]) -> Vec<f32> {
    run(src, inputs, constants).outputs.register(0).expect("the program writes o0").to_vec()
}

/// Bitwise equality, except that every NaN equals every NaN.
fn same(got: f32, want: f32) -> bool {
    if want.is_nan() {
        got.is_nan()
    } else {
        got.to_bits() == want.to_bits()
    }
}

fn show(x: f32) -> String {
    format!("{x:e} ({:#010x})", x.to_bits())
}

/// `op o0, v0` on each x: cases are (x, expected).
fn check_unary(op: &str, cases: &[(f32, f32)]) {
    let xs: Vec<f32> = cases.iter().map(|c| c.0).collect();
    let got = o0(&format!("{op} o0, v0"), &[xs], &[]);
    for (&(x, want), &g) in cases.iter().zip(&got) {
        assert!(same(g, want), "{op}({}) = {}, expected {}", show(x), show(g), show(want));
    }
}

/// `op o0, v0, v1` on each (a, b): cases are (a, b, expected).
fn check_binary(op: &str, cases: &[(f32, f32, f32)]) {
    let a: Vec<f32> = cases.iter().map(|c| c.0).collect();
    let b: Vec<f32> = cases.iter().map(|c| c.1).collect();
    let got = o0(&format!("{op} o0, v0, v1"), &[a, b], &[]);
    for (&(a, b, want), &g) in cases.iter().zip(&got) {
        assert!(same(g, want), "{op}({}, {}) = {}, expected {}", show(a), show(b), show(g), show(want));
    }
}

/// `op o0, v0, v1, v2` on each (a, b, c).
fn check_ternary(op: &str, cases: &[(f32, f32, f32, f32)]) {
    let a: Vec<f32> = cases.iter().map(|c| c.0).collect();
    let b: Vec<f32> = cases.iter().map(|c| c.1).collect();
    let c: Vec<f32> = cases.iter().map(|c| c.2).collect();
    let got = o0(&format!("{op} o0, v0, v1, v2"), &[a, b, c], &[]);
    for (&(a, b, c, want), &g) in cases.iter().zip(&got) {
        assert!(same(g, want), "{op}({}, {}, {}) = {}, expected {}", show(a), show(b), show(c), show(g), show(want));
    }
}

/// The distance from `got` to `exact`, in units of the f32 spacing at `exact`.
fn ulps(got: f32, exact: f64) -> f64 {
    let e = exact as f32;
    let spacing = (f32::from_bits(e.abs().to_bits() + 1) - e.abs()) as f64;
    (got as f64 - exact).abs() / spacing
}

// ---------------------------------------------------------------- operands

#[test]
fn modifiers_on_registers_only_touch_the_sign_bit() {
    let xs = vec![0.0, -0.0, 2.0, -2.0, NAN, -INF, DENORM_MIN, -DENORM_MIN];
    let neg = o0("mov o0, -v0", std::slice::from_ref(&xs), &[]);
    let abs = o0("mov o0, |v0|", std::slice::from_ref(&xs), &[]);
    let nabs = o0("mov o0, -|v0|", std::slice::from_ref(&xs), &[]);
    for (k, &x) in xs.iter().enumerate() {
        if x.is_nan() {
            // A NaN stays a NaN; outputs store it as the canonical NaN, whatever its sign.
            for got in [neg[k], abs[k], nabs[k]] {
                assert_eq!(got.to_bits(), 0x7fc0_0000, "a modified NaN is stored as the canonical NaN");
            }
            continue;
        }
        assert_eq!(neg[k].to_bits(), (-x).to_bits(), "-x of {}", show(x));
        assert_eq!(abs[k].to_bits(), x.abs().to_bits(), "|x| of {}", show(x));
        assert_eq!(nabs[k].to_bits(), (-x.abs()).to_bits(), "-|x| of {}", show(x));
    }
}

#[test]
fn modifiers_on_constants() {
    let got = o0("mov r0, -cb0[0]\nmov r1, |cb0[1]|\nadd o0, r0, r1", &[vec![0.0]], &[3.0, -5.0]);
    assert_eq!(got[0], 2.0);
    let z = o0("mov o0, -cb0[0]", &[vec![0.0]], &[0.0]);
    assert_eq!(z[0].to_bits(), (-0.0f32).to_bits());
    // A constant past the end of the buffer reads 0.
    let past = o0("mov o0, cb0[200]", &[vec![0.0]], &[1.0]);
    assert_eq!(past[0].to_bits(), 0);
}

#[test]
fn immediates_and_folded_modifiers() {
    let cases: &[(&str, f32)] = &[
        ("l(1.5)", 1.5),
        ("1.5", 1.5),
        ("-1.5", -1.5),
        ("+1.5", 1.5),
        (".25", 0.25),
        ("1e3", 1000.0),
        ("2", 2.0),
        ("l(-0.0)", -0.0),
        ("-l(0.0)", -0.0),
        ("-0", -0.0),
        ("|l(-2.0)|", 2.0),
        ("-|l(3.0)|", -3.0),
        ("-|-3.0|", -3.0),
        ("inf", INF),
        ("-inf", -INF),
        ("l(inf)", INF),
        ("infinity", INF),
        ("nan", NAN),
        ("l(NaN)", NAN),
        ("-nan", NAN),
        ("1e39", INF),
    ];
    for &(text, want) in cases {
        let src = format!("mov o0, {text}");
        let program = assemble("t.sasm", &src).unwrap().program;
        let got = o0(&src, &[vec![0.0]], &[]);
        assert!(same(got[0], want), "{text} gives {}, expected {}", show(got[0]), show(want));
        // Folded: the assembled immediate carries no modifiers.
        let text_back = program.to_string();
        assert!(
            !text_back.contains("-l(") && !text_back.contains("|l("),
            "modifiers on {text} were not folded: {text_back}"
        );
    }
    // A NaN immediate is the canonical positive quiet NaN, whatever its spelling.
    for text in ["nan", "-nan", "-|nan|", "l(-NaN)"] {
        let got = o0(&format!("mov o0, {text}"), &[vec![0.0]], &[]);
        assert_eq!(got[0].to_bits(), f32::NAN.to_bits(), "{text}");
    }
}

#[test]
fn registers_start_at_zero_in_every_group() {
    // 20 fragments on 8 lanes: three groups; r0 and o0 are read before any
    // write only through the accumulation, so every group must start from 0.
    let xs: Vec<f32> = (0..20).map(|i| i as f32).collect();
    let got = o0("add r0, r0, v0\nadd o0, r0, l(0.5)", std::slice::from_ref(&xs), &[]);
    for (k, &x) in xs.iter().enumerate() {
        assert_eq!(got[k], x + 0.5);
    }
    // An input the batch does not give reads 0.
    let got = o0("add o0, v0, v3", &[vec![1.0, 2.0]], &[]);
    assert_eq!(got, vec![1.0, 2.0]);
}

// ---------------------------------------------------------------- denormals

#[test]
fn denormals_pass_through_mov() {
    let xs = [
        DENORM_MIN,
        -DENORM_MIN,
        pow2(-130),
        f32::MIN_POSITIVE / 2.0,
        f32::from_bits(0x007f_ffff),
        -f32::from_bits(0x0040_0001),
    ];
    check_unary("mov", &xs.map(|x| (x, x)));
}

#[test]
fn denormals_are_kept_by_arithmetic() {
    check_binary(
        "mul",
        &[
            (pow2(-140), 0.5, pow2(-141)),
            (f32::MIN_POSITIVE, 0.5, f32::from_bits(0x0040_0000)),
            (DENORM_MIN, 1.0, DENORM_MIN),
            (DENORM_MIN, 0.5, 0.0),
            (DENORM_MIN, -0.5, -0.0),
            (pow2(-140), pow2(20), pow2(-120)),
            (f32::from_bits(0x0000_0003), 3.0, f32::from_bits(0x0000_0009)),
        ],
    );
    check_binary("add", &[(DENORM_MIN, DENORM_MIN, f32::from_bits(2)), (pow2(-127), pow2(-127), pow2(-126))]);
    check_binary("sub", &[(f32::MIN_POSITIVE, DENORM_MIN, f32::from_bits(0x007f_ffff))]);
}

#[test]
fn add_sub_mul_signed_zeros_and_infinities() {
    check_binary(
        "add",
        &[
            (0.0, -0.0, 0.0),
            (-0.0, -0.0, -0.0),
            (1.0, -1.0, 0.0),
            (INF, -INF, NAN),
            (INF, 1.0, INF),
            (NAN, 1.0, NAN),
            (f32::MAX, f32::MAX, INF),
        ],
    );
    check_binary("sub", &[(2.0, 2.0, 0.0), (-0.0, 0.0, -0.0), (INF, INF, NAN)]);
    check_binary("mul", &[(0.0, -1.0, -0.0), (0.0, INF, NAN), (-2.0, INF, -INF), (NAN, 0.0, NAN)]);
}

// ---------------------------------------------------------------- madd, dp3

#[test]
fn madd_is_not_fused() {
    let a = 1.0 + pow2(-12);
    let b = a;
    let c = -(1.0 + pow2(-11));
    let product = a * b; // rounded to f32
    let unfused = product + c; // rounded again
    let exact = a as f64 * b as f64 + c as f64;
    assert_ne!(unfused as f64, exact, "the test values must tell the two apart");
    assert_ne!(a.mul_add(b, c).to_bits(), unfused.to_bits());
    for op in ["madd", "mad"] {
        let got = o0(&format!("{op} o0, v0, v1, v2"), &[vec![a], vec![b], vec![c]], &[]);
        assert_eq!(got[0].to_bits(), unfused.to_bits(), "{op} is fused");
        assert_ne!(got[0] as f64, exact);
    }
    // The multiply's rounding also shows with uniform operands.
    let got = o0("madd o0, v0, cb0[0], cb0[1]", &[vec![a]], &[b, c]);
    assert_eq!(got[0].to_bits(), unfused.to_bits());
}

#[test]
fn madd_special_values() {
    check_ternary(
        "madd",
        &[
            (0.0, -1.0, 0.0, 0.0),   // -0 + +0
            (0.0, -1.0, -0.0, -0.0), // -0 + -0
            (INF, 0.0, 1.0, NAN),
            (f32::MAX, 2.0, -f32::MAX, INF), // the product overflows first
            (NAN, 1.0, 1.0, NAN),
        ],
    );
}

#[test]
fn dp3_adds_x_and_y_first_then_z() {
    let big = pow2(24);
    // (2^24 + 1) rounds to 2^24, so (x + y) + z is 0; x + (y + z) would be 1.
    let inputs = [vec![big], vec![1.0], vec![-big], vec![1.0], vec![1.0], vec![1.0]];
    let got = o0("dp3 o0, v0, v3", &inputs, &[]);
    assert_eq!(got[0].to_bits(), ((big + 1.0) - big).to_bits());
    assert_eq!(got[0], 0.0);
    // z, y, x order would differ as well: (-2^24 + 1) + 2^24 = 1.
    assert_eq!((-big + 1.0) + big, 1.0);
    // The same with a uniform vector and an immediate (which fills x, y, z).
    let got = o0("dp3 o0, v0, cb0[0]", &inputs[..3], &[1.0, 1.0, 1.0]);
    assert_eq!(got[0], 0.0);
    let got = o0("dp3 o0, v0, l(1.0)", &inputs[..3], &[]);
    assert_eq!(got[0], 0.0);
    // A modifier applies to all three components.
    let got = o0("dp3 o0, v0, -cb0[0]", &[vec![1.0], vec![2.0], vec![3.0]], &[1.0, 10.0, 100.0]);
    assert_eq!(got[0], -321.0);
    // Each product is rounded before the sum: a.x*b.x = 1 + 2^-11 + 2^-24 rounds to 1 + 2^-11.
    let a = 1.0 + pow2(-12);
    let got = o0("dp3 o0, v0, v3", &[vec![a], vec![0.0], vec![-(1.0 + pow2(-11))], vec![a], vec![0.0], vec![1.0]], &[]);
    assert_eq!(got[0].to_bits(), 0);
}

#[test]
fn dp3_special_values() {
    let got = o0(
        "dp3 o0, v0, v3",
        &[
            vec![INF, 0.0, NAN, -0.0],
            vec![0.0, 0.0, 0.0, -0.0],
            vec![0.0, 0.0, 0.0, 0.0],
            vec![1.0, -1.0, 1.0, 1.0],
            vec![1.0, 1.0, 1.0, 1.0],
            vec![1.0, 1.0, 1.0, 1.0],
        ],
        &[],
    );
    assert_eq!(got[0], INF);
    // (-0 + 0) + 0 = +0
    assert_eq!(got[1].to_bits(), 0);
    assert!(got[2].is_nan());
    // (-0 + -0) + 0 = +0
    assert_eq!(got[3].to_bits(), 0);
}

// ---------------------------------------------------------------- min, max, clmp

#[test]
fn max_ignores_a_nan_and_orders_zeros() {
    check_binary(
        "max",
        &[
            (NAN, 1.0, 1.0),
            (1.0, NAN, 1.0),
            (NAN, -INF, -INF),
            (-INF, NAN, -INF),
            (NAN, NAN, NAN),
            (0.0, -0.0, 0.0),
            (-0.0, 0.0, 0.0),
            (-0.0, -0.0, -0.0),
            (3.0, 3.0, 3.0),
            (-1.0, 2.0, 2.0),
            (INF, 1.0, INF),
            (DENORM_MIN, 0.0, DENORM_MIN),
        ],
    );
}

#[test]
fn min_ignores_a_nan_and_orders_zeros() {
    check_binary(
        "min",
        &[
            (NAN, 2.0, 2.0),
            (2.0, NAN, 2.0),
            (NAN, INF, INF),
            (NAN, NAN, NAN),
            (0.0, -0.0, -0.0),
            (-0.0, 0.0, -0.0),
            (0.0, 0.0, 0.0),
            (-1.0, 2.0, -1.0),
            (-INF, 1.0, -INF),
            (-DENORM_MIN, -0.0, -DENORM_MIN),
        ],
    );
}

#[test]
fn clmp_special_values() {
    for op in ["clmp", "clamp"] {
        check_ternary(
            op,
            &[
                (NAN, 0.0, 1.0, 0.0),
                (NAN, -1.0, 1.0, -1.0),
                (2.0, 0.0, 1.0, 1.0),
                (-2.0, 0.0, 1.0, 0.0),
                (0.5, 0.0, 1.0, 0.5),
                (-0.0, 0.0, 1.0, 0.0), // max(-0, +0) = +0
                (INF, 0.0, 1.0, 1.0),
                (-INF, 0.0, 1.0, 0.0),
                (0.5, NAN, 1.0, 0.5), // a NaN bound is ignored
                (2.0, 0.0, NAN, 2.0),
                (0.5, 1.0, 0.0, 0.0), // b > c: the upper bound wins
                (NAN, 1.0, 0.0, 0.0),
            ],
        );
    }
    // The lecture's form, with immediate bounds.
    let got = o0("clmp o0, v0, l(0.0), l(1.0)", &[vec![NAN, -0.0, 0.25, 7.0, -INF]], &[]);
    assert_eq!(got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), [0, 0, 0.25f32.to_bits(), 1.0f32.to_bits(), 0]);
}

// ---------------------------------------------------------------- rcp, rsq, sqrt

#[test]
fn rcp_special_values() {
    check_unary(
        "rcp",
        &[
            (0.0, INF),
            (-0.0, -INF),
            (INF, 0.0),
            (-INF, -0.0),
            (NAN, NAN),
            (2.0, 0.5),
            (3.0, 1.0 / 3.0),
            (DENORM_MIN, INF),       // 2^149 overflows
            (pow2(-127), pow2(127)), // a denormal with a finite reciprocal
            (pow2(127), pow2(-127)), // the result is a denormal, kept
            (-pow2(-128), -INF),     // 2^128 overflows too
        ],
    );
}

#[test]
fn rsq_special_values() {
    check_unary(
        "rsq",
        &[
            (0.0, INF),
            (-0.0, -INF),
            (INF, 0.0),
            (-1.0, NAN),
            (-INF, NAN),
            (-DENORM_MIN, NAN),
            (NAN, NAN),
            (4.0, 0.5),
            (pow2(-148), pow2(74)),                // a denormal
            (DENORM_MIN, 1.0 / DENORM_MIN.sqrt()), // two roundings: sqrt, then divide
            (2.0, 1.0 / 2f32.sqrt()),
        ],
    );
}

#[test]
fn sqrt_special_values() {
    check_unary(
        "sqrt",
        &[
            (0.0, 0.0),
            (-0.0, -0.0),
            (INF, INF),
            (-INF, NAN),
            (-1.0, NAN),
            (NAN, NAN),
            (4.0, 2.0),
            (2.0, 2f32.sqrt()),
            (pow2(-148), pow2(-74)),
            (DENORM_MIN, DENORM_MIN.sqrt()),
        ],
    );
}

// ---------------------------------------------------------------- exp2, log2

#[test]
fn exp2_special_values() {
    for op in ["exp2", "exp"] {
        check_unary(
            op,
            &[
                (INF, INF),
                (-INF, 0.0),
                (NAN, NAN),
                (128.0, INF),
                (1000.0, INF),
                (-150.0, 0.0),
                (-1000.0, 0.0),
                (-149.0, DENORM_MIN),
                (-140.0, pow2(-140)),
                (-126.0, f32::MIN_POSITIVE),
                (0.0, 1.0),
                (-0.0, 1.0),
                (1.0, 2.0),
                (10.0, 1024.0),
                (-1.0, 0.5),
                (127.0, pow2(127)),
            ],
        );
    }
    // Just below the limits.
    let got = o0("exp2 o0, v0", &[vec![127.5, 127.999_99, -149.9]], &[]);
    assert!(got[0].is_finite() && got[0] > 2.0e38);
    assert!(got[1].is_finite());
    assert!(got[2] == 0.0 || got[2] == DENORM_MIN);
}

#[test]
fn exp2_within_2_ulp() {
    let xs: Vec<f32> = (-2520..=2540).map(|i| i as f32 * 0.05).collect();
    let got = o0("exp2 o0, v0", std::slice::from_ref(&xs), &[]);
    for (&x, &g) in xs.iter().zip(&got) {
        let exact = (x as f64).exp2();
        assert!(ulps(g, exact) <= 2.0, "exp2({x}) = {g}, exact {exact}");
    }
}

#[test]
fn log2_special_values() {
    for op in ["log2", "log"] {
        check_unary(
            op,
            &[
                (0.0, -INF),
                (-0.0, -INF),
                (-1.0, NAN),
                (-INF, NAN),
                (-DENORM_MIN, NAN),
                (NAN, NAN),
                (INF, INF),
                (1.0, 0.0),
                (2.0, 1.0),
                (8.0, 3.0),
                (0.5, -1.0),
                (pow2(127), 127.0),
                (f32::MIN_POSITIVE, -126.0),
                (DENORM_MIN, -149.0),
                (pow2(-140), -140.0),
            ],
        );
    }
}

#[test]
fn log2_of_denormals_within_2_ulp() {
    let xs = vec![
        DENORM_MIN,
        f32::from_bits(3),
        f32::from_bits(12_345),
        3.0e-42,
        1.0e-40,
        pow2(-140) * 1.3,
        f32::MIN_POSITIVE * 0.75,
        f32::from_bits(0x007f_ffff),
    ];
    let got = o0("log2 o0, v0", std::slice::from_ref(&xs), &[]);
    for (&x, &g) in xs.iter().zip(&got) {
        let exact = (x as f64).log2();
        assert!(ulps(g, exact) <= 2.0, "log2({}) = {g}, exact {exact}", show(x));
    }
}

#[test]
fn log2_within_2_ulp() {
    let xs: Vec<f32> = (1..=4000).map(|i| i as f32 * 0.013 + 1.0e-3).collect();
    let got = o0("log2 o0, v0", std::slice::from_ref(&xs), &[]);
    for (&x, &g) in xs.iter().zip(&got) {
        let exact = (x as f64).log2();
        assert!(ulps(g, exact) <= 2.0, "log2({x}) = {g}, exact {exact}");
    }
}

// ---------------------------------------------------------------- pow

#[test]
fn pow_to_the_zero_is_one() {
    let bases = [NAN, INF, -INF, 0.0, -0.0, -2.0, 5.0, DENORM_MIN];
    let mut cases = Vec::new();
    for &a in &bases {
        cases.push((a, 0.0, 1.0));
        cases.push((a, -0.0, 1.0));
    }
    check_binary("pow", &cases);
}

#[test]
fn one_to_any_power_is_one() {
    check_binary("pow", &[(1.0, NAN, 1.0), (1.0, INF, 1.0), (1.0, -INF, 1.0), (1.0, 1.0e30, 1.0), (1.0, -3.0, 1.0)]);
}

#[test]
fn pow_of_zero_and_negative_bases() {
    check_binary(
        "pow",
        &[
            (0.0, 2.0, 0.0),
            (0.0, 0.5, 0.0),
            (0.0, INF, 0.0),
            (0.0, -1.0, INF),
            (0.0, -0.5, INF),
            (0.0, -INF, INF),
            (-0.0, 3.0, 0.0),  // +0, not -0
            (-0.0, -1.0, INF), // +Inf, not -Inf
            (-2.0, 2.0, NAN),  // even an integer power of a negative base
            (-8.0, 1.0 / 3.0, NAN),
            (-1.0, 1.0, NAN),
            (-INF, 2.0, NAN),
            (NAN, 1.0, NAN),
            (2.0, NAN, NAN),
        ],
    );
}

#[test]
fn pow_other_cases() {
    check_binary(
        "pow",
        &[
            (2.0, 3.0, 8.0),
            (4.0, 0.5, 2.0),
            (2.0, -1.0, 0.5),
            (INF, 2.0, INF),
            (INF, -1.0, 0.0),
            (2.0, INF, INF),
            (0.5, INF, 0.0),
            (2.0, -INF, 0.0),
            (0.5, -INF, INF),
            (2.0, 128.0, INF),
            (2.0, -150.0, 0.0),
        ],
    );
    // pow is exp2(b * log2(a)): the product is rounded before exp2.
    let a = [3.0f32, 10.0, 0.3, 1.7];
    let b = [1.0f32, 2.5, 7.0, -3.0];
    let got = o0("pow o0, v0, v1", &[a.to_vec(), b.to_vec()], &[]);
    let e = o0("log2 r0, v0\nmul r0, r0, v1\nexp2 o0, r0", &[a.to_vec(), b.to_vec()], &[]);
    for k in 0..a.len() {
        assert_eq!(got[k].to_bits(), e[k].to_bits(), "pow({}, {})", a[k], b[k]);
    }
}

// ---------------------------------------------------------------- floor, fract

#[test]
fn floor_special_values() {
    check_unary(
        "floor",
        &[
            (-0.0, -0.0),
            (0.0, 0.0),
            (0.5, 0.0),
            (-0.5, -1.0),
            (2.5, 2.0),
            (-2.5, -3.0),
            (NAN, NAN),
            (INF, INF),
            (-INF, -INF),
            (DENORM_MIN, 0.0),
            (-DENORM_MIN, -1.0),
            (1.0e10, 1.0e10),
        ],
    );
}

#[test]
fn fract_special_values() {
    for op in ["fract", "frc"] {
        check_unary(
            op,
            &[
                (2.5, 0.5),
                (-2.25, 0.75),
                (0.0, 0.0),
                (-0.0, 0.0), // -0 - (-0) = +0
                (-1.0e-10, BELOW_ONE),
                (-DENORM_MIN, BELOW_ONE),
                (-pow2(-25), BELOW_ONE),
                (BELOW_ONE, BELOW_ONE),
                (DENORM_MIN, DENORM_MIN),
                (1.0e10, 0.0),
                (-1.0e10, 0.0),
                (-3.0, 0.0),
                (INF, NAN),
                (-INF, NAN),
                (NAN, NAN),
            ],
        );
    }
    // fract never returns 1, whatever the input.
    let xs: Vec<f32> = (0..2000).map(|i| -(i as f32) * 1.0e-9 - 1.0e-12).collect();
    for g in o0("fract o0, v0", &[xs], &[]) {
        assert!((0.0..1.0).contains(&g), "fract gave {g}");
    }
}

// ---------------------------------------------------------------- comparisons

#[test]
fn comparisons_with_nan_are_false_except_sne() {
    let ops = [("slt", 0.0), ("sge", 0.0), ("sgt", 0.0), ("sle", 0.0), ("seq", 0.0), ("sne", 1.0)];
    for (op, want) in ops {
        check_binary(op, &[(NAN, 1.0, want), (1.0, NAN, want), (NAN, NAN, want), (NAN, INF, want), (-INF, NAN, want)]);
    }
}

#[test]
fn comparisons_results_and_signed_zeros() {
    check_binary("slt", &[(-0.0, 0.0, 0.0), (1.0, 2.0, 1.0), (2.0, 1.0, 0.0), (-INF, INF, 1.0)]);
    check_binary("sge", &[(-0.0, 0.0, 1.0), (1.0, 2.0, 0.0), (2.0, 2.0, 1.0)]);
    check_binary("sgt", &[(0.0, -0.0, 0.0), (2.0, 1.0, 1.0), (INF, INF, 0.0)]);
    check_binary("sle", &[(0.0, -0.0, 1.0), (3.0, 2.0, 0.0)]);
    check_binary("seq", &[(0.0, -0.0, 1.0), (INF, INF, 1.0), (1.0, 2.0, 0.0)]);
    check_binary("sne", &[(0.0, -0.0, 0.0), (INF, INF, 0.0), (1.0, 2.0, 1.0)]);
}

// ---------------------------------------------------------------- control flow

#[test]
fn if_takes_lanes_that_are_not_zero_nan_included() {
    let xs = vec![NAN, -0.0, 0.0, 1.0, -1.0, INF, DENORM_MIN, -DENORM_MIN];
    let got = o0("if v0\nmov o0, l(1.0)\nelse\nmov o0, l(2.0)\nendif", &[xs], &[]);
    assert_eq!(got, vec![1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
}

#[test]
fn breakc_leaves_where_not_zero_nan_included() {
    let src = "loop\n\
               breakc v0\n\
               add r0, r0, l(1.0)\n\
               sge r1, r0, l(3.0)\n\
               breakc r1\n\
               endloop\n\
               mov o0, r0";
    let got = o0(src, &[vec![NAN, -0.0, 0.0, 1.0]], &[]);
    assert_eq!(got, vec![0.0, 3.0, 3.0, 0.0]);
}

#[test]
fn the_budget_stops_a_runaway_loop() {
    let program = assemble("t.sasm", "loop\nadd r0, r0, l(1.0)\nendloop\nmov o0, r0").unwrap().program;
    let mut config = RunConfig::new(8).unwrap();
    config.max_issues = 100;
    let mut batch = Batch::new(3);
    batch.set_input(0, vec![0.0; 3]);
    let err = run_functional(&program, &batch, &config).unwrap_err();
    assert!(err.to_string().contains("100"), "{err}");
    // A group may issue exactly the budget, and not one more.
    let program = assemble("t.sasm", "loop\nadd r0, r0, l(1.0)\nsge r1, r0, l(3.0)\nbreakc r1\nendloop\nmov o0, r0")
        .unwrap()
        .program;
    // loop, 3 × (add, sge, breakc, endloop), mov: after the last breakc the
    // fetcher goes to endloop, which issues once more and leaves.
    let issued = run_functional(&program, &batch, &RunConfig::new(8).unwrap()).unwrap().stats.issued;
    assert_eq!(issued, 1 + 3 * 4 + 1);
    config.max_issues = issued;
    assert!(run_functional(&program, &batch, &config).is_ok());
    config.max_issues = issued - 1;
    assert!(run_functional(&program, &batch, &config).is_err());
}

#[test]
fn counting_rules_for_active_lanes() {
    // 6 fragments on 8 lanes; lanes 0..3 take the if, lanes 3..6 do not.
    let src = "if v0\n\
               mov o0, l(1.0)\n\
               else\n\
               mov o0, l(2.0)\n\
               mov o0, l(3.0)\n\
               endif\n\
               mov o1, l(0.0)";
    let r = run(src, &[vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0]], &[]);
    let s = &r.stats;
    // if: 6, mov: 3, else: 6 (the enclosing block), 2 × mov: 3, endif: 6, mov: 6.
    assert_eq!(s.issued, 7);
    assert_eq!(s.lane_ops, 6 + 3 + 6 + 3 + 3 + 6 + 6);
    assert_eq!(s.simd_efficiency, 33.0 / (7.0 * 8.0));
    assert_eq!(s.branches.divergent, 1);

    // A uniform if: the empty side is skipped, but else and endif issue.
    let r = run(src, &[vec![1.0; 6]], &[]);
    // if, mov, else, endif, mov.
    assert_eq!(r.stats.issued, 5);
    assert_eq!(r.stats.lane_ops, 5 * 6);
    assert_eq!(r.stats.branches.uniform, 1);
    let r = run(src, &[vec![0.0; 6]], &[]);
    // if, else, mov, mov, endif, mov.
    assert_eq!(r.stats.issued, 6);

    // Loops: lane k runs k + 1 iterations; endloop counts the lanes that
    // entered and are still alive, even those that have left the loop.
    let src = "loop\n\
               add r0, r0, l(1.0)\n\
               sgt r1, r0, v0\n\
               breakc r1\n\
               endloop\n\
               mov o0, r0";
    let r = run(src, &[vec![0.0, 1.0, 2.0, 3.0]], &[]);
    let s = &r.stats;
    // loop (4), then 4 iterations of add, sgt, breakc with 4, 3, 2, 1 lanes,
    // endloop after the first 3 iterations (4 lanes each; after the fourth
    // breakc no lane is left, so the fetcher goes to endloop once more: 4),
    // then mov (4).
    assert_eq!(s.issued, 1 + 4 * 3 + 4 + 1);
    assert_eq!(s.lane_ops, 4 + 3 * (4 + 3 + 2 + 1) + 4 * 4 + 4);
    assert_eq!(r.outputs.register(0).unwrap(), &[1.0, 2.0, 3.0, 4.0]);

    // kill: the killed lanes stop; endif counts the lanes still alive.
    let src = "if v0\nkill\nendif\nmov o0, l(1.0)";
    let r = run(src, &[vec![1.0, 0.0, 1.0, 0.0]], &[]);
    let s = &r.stats;
    // if (4), kill (2), endif (2), mov (2).
    assert_eq!(s.issued, 4);
    assert_eq!(s.lane_ops, 4 + 2 + 2 + 2);
    assert_eq!(s.killed, 2);
    assert_eq!(r.outputs.killed, vec![true, false, true, false]);
}

// ---------------------------------------------------------------- sample

fn texture_batch(n: usize, filter: Filter, wrap: Wrap) -> Batch {
    // 2 × 2 texels, row-major from the top-left: red = x, green = y.
    let texels = vec![[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0]];
    let mut batch = Batch::new(n);
    batch.textures[0] = Some(Texture::new(2, 2, texels).unwrap());
    batch.samplers[0] = Some(Sampler::new(filter, wrap));
    batch
}

fn sample(filter: Filter, wrap: Wrap, uv: &[(f32, f32)]) -> (Vec<[f32; 4]>, RunResult) {
    let program =
        assemble("t.sasm", "sample r0, v0, t0, s0\nmov o0, r0\nmov o1, r1\nmov o2, r2\nmov o3, r3").unwrap().program;
    let mut batch = texture_batch(uv.len(), filter, wrap);
    batch.set_input(0, uv.iter().map(|p| p.0).collect());
    batch.set_input(1, uv.iter().map(|p| p.1).collect());
    let r = run_functional(&program, &batch, &RunConfig::new(8).unwrap()).unwrap();
    let o = |k| r.outputs.register(k).unwrap().to_vec();
    let (a, b, c, d) = (o(0), o(1), o(2), o(3));
    let rgba = (0..uv.len()).map(|i| [a[i], b[i], c[i], d[i]]).collect();
    (rgba, r)
}

#[test]
fn sample_nearest_conventions() {
    let (t, r) = sample(
        Filter::Nearest,
        Wrap::Repeat,
        &[
            (0.25, 0.25),
            (0.75, 0.25),
            (0.25, 0.75),
            (0.5, 0.5),    // a texel edge belongs to the texel right and below
            (1.0, 1.0),    // repeat: wraps to texel (0, 0)
            (-0.25, 0.25), // repeat: texel 1
            (NAN, NAN),    // acts as (0, 0)
        ],
    );
    assert_eq!(t[0], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[1], [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[2], [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(t[3], [1.0, 1.0, 0.0, 1.0]);
    assert_eq!(t[4], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[5], [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[6], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(r.stats.texels, 7);
    assert_eq!(r.stats.texture_requests, 1);

    let (t, _) = sample(Filter::Nearest, Wrap::Clamp, &[(1.0, 1.0), (-0.25, 0.25), (INF, -INF), (5.0, 0.1)]);
    assert_eq!(t[0], [1.0, 1.0, 0.0, 1.0]);
    assert_eq!(t[1], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[2], [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[3], [1.0, 0.0, 0.0, 1.0]);
}

#[test]
fn sample_bilinear_conventions() {
    let (t, r) = sample(
        Filter::Bilinear,
        Wrap::Clamp,
        &[
            (0.25, 0.25), // texel (0, 0)'s centre: exactly that texel
            (0.75, 0.75),
            (0.5, 0.5), // the middle: the average of all four
            (0.5, 0.25),
            (0.375, 0.25), // s = 0.25
            (0.0, 0.0),    // clamp: the corner texel
            (NAN, 0.25),   // NaN acts as 0
        ],
    );
    assert_eq!(t[0], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[1], [1.0, 1.0, 0.0, 1.0]);
    assert_eq!(t[2], [0.5, 0.5, 0.0, 1.0]);
    assert_eq!(t[3], [0.5, 0.0, 0.0, 1.0]);
    assert_eq!(t[4], [0.25, 0.0, 0.0, 1.0]);
    assert_eq!(t[5], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[6], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(r.stats.texels, 7 * 4);

    // Repeat: at (0, 0) the four nearest centres are the four texels of the
    // tiled plane around the corner, so the result is their average.
    let (t, _) = sample(Filter::Bilinear, Wrap::Repeat, &[(0.0, 0.0), (NAN, NAN)]);
    assert_eq!(t[0], [0.5, 0.5, 0.0, 1.0]);
    assert_eq!(t[1], t[0]);
}

#[test]
fn sample_fetches_only_for_active_lanes() {
    let program =
        assemble("t.sasm", "mov r0, l(7.0)\nif v2\nsample r0, v0, t0, s0\nendif\nmov o0, r0").unwrap().program;
    let mut batch = texture_batch(4, Filter::Bilinear, Wrap::Clamp);
    batch.set_input(0, vec![0.75; 4]);
    batch.set_input(1, vec![0.25; 4]);
    batch.set_input(2, vec![1.0, 0.0, 0.0, 1.0]);
    let r = run_functional(&program, &batch, &RunConfig::new(8).unwrap()).unwrap();
    assert_eq!(r.outputs.register(0).unwrap(), &[1.0, 7.0, 7.0, 1.0]);
    assert_eq!(r.stats.texels, 2 * 4);
    assert_eq!(r.stats.texture_requests, 1);
}

// ---------------------------------------------------------------- more pins

#[test]
fn exp2_of_integers_and_log2_of_powers_of_two_are_exact() {
    let ks: Vec<f32> = (-149..=127).map(|k| k as f32).collect();
    let e = o0("exp2 o0, v0", std::slice::from_ref(&ks), &[]);
    for (&k, &g) in ks.iter().zip(&e) {
        assert_eq!(g.to_bits(), pow2(k as i32).to_bits(), "exp2({k})");
    }
    let xs: Vec<f32> = ks.iter().map(|&k| pow2(k as i32)).collect();
    let l = o0("log2 o0, v0", &[xs], &[]);
    for (&k, &g) in ks.iter().zip(&l) {
        assert_eq!(g.to_bits(), k.to_bits(), "log2(2^{k})");
    }
}

#[test]
fn rcp_of_denormals_overflows_up_to_2_pow_minus_128() {
    let at = pow2(-128);
    let above = f32::from_bits(at.to_bits() + 1);
    let got = o0("rcp o0, v0", &[vec![at, above, -at]], &[]);
    assert_eq!(got[0], INF);
    assert!(got[1].is_finite() && got[1] > 3.0e38);
    assert_eq!(got[2], -INF);
}

#[test]
fn pow_to_the_first_power_need_not_be_exact() {
    let got = o0("pow o0, v0, l(1.0)", &[vec![100.0, 2.0, 0.25]], &[]);
    assert_ne!(got[0], 100.0);
    assert_eq!(got[0], 99.999_99);
    assert_eq!(got[1], 2.0);
    assert_eq!(got[2], 0.25);
}

#[test]
fn comparisons_see_denormals() {
    check_binary("slt", &[(0.0, DENORM_MIN, 1.0), (-DENORM_MIN, -0.0, 1.0)]);
    check_binary("sgt", &[(DENORM_MIN, 0.0, 1.0)]);
    check_binary("seq", &[(DENORM_MIN, 0.0, 0.0)]);
}

#[test]
fn issues_with_no_active_lane() {
    // Every lane takes the if and is killed: the fetcher goes to the else
    // and then to the endif, and both count 0 lanes.
    let src = "if v0\nkill\nelse\nmov o0, l(2.0)\nendif\nmov o0, l(3.0)";
    let r = run(src, &[vec![1.0; 8]], &[]);
    let s = &r.stats;
    assert_eq!(s.issued, 4); // if, kill, else, endif
    assert_eq!(s.lane_ops, 8 + 8);
    assert_eq!(s.active_lanes_histogram[0], 2);
    assert_eq!(s.killed, 8);
    assert!(r.outputs.killed.iter().all(|&k| k));

    // Every lane killed inside a loop: endloop counts 0 and the loop ends.
    let src = "loop\nkill\nendloop\nmov o0, l(1.0)";
    let r = run(src, &[vec![1.0; 5]], &[]);
    assert_eq!(r.stats.issued, 3); // loop, kill, endloop
    assert_eq!(r.stats.lane_ops, 5 + 5);
}

#[test]
fn a_missing_texture_or_sampler_fails_before_the_run() {
    let program = assemble("t.sasm", "sample o0, v0, t1, s2").unwrap().program;
    let mut batch = Batch::new(1);
    batch.set_input(0, vec![0.0]);
    let config = RunConfig::new(8).unwrap();
    assert!(run_functional(&program, &batch, &config).is_err());
    batch.textures[1] = Some(Texture::new(1, 1, vec![[1.0; 4]]).unwrap());
    assert!(run_functional(&program, &batch, &config).is_err());
    batch.samplers[2] = Some(Sampler::default());
    let r = run_functional(&program, &batch, &config).unwrap();
    assert_eq!(r.stats.texels, 4, "the default sampler is bilinear");
}

#[test]
fn bilinear_with_infinite_coordinates() {
    let (t, _) = sample(Filter::Bilinear, Wrap::Clamp, &[(INF, 0.25), (-INF, 0.75), (INF, INF)]);
    assert_eq!(t[0], [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(t[1], [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(t[2], [1.0, 1.0, 0.0, 1.0]);
}

/// The fenced code block of the manual whose first line is `first`.
fn manual_listing(first: &str) -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../isa/README.md");
    let text = std::fs::read_to_string(path).unwrap();
    let mut blocks = text.split("```").skip(1).step_by(2);
    blocks
        .find_map(|b| {
            let body = b.split_once('\n')?.1;
            body.starts_with(first).then(|| body.to_string())
        })
        .unwrap_or_else(|| panic!("the manual has no listing starting with {first}"))
}

#[test]
fn the_manuals_branch_example_counts_as_it_says() {
    let src = manual_listing("<branch>:");
    let x = vec![1.0, -1.0, 2.0, 0.0, -3.0, 0.5, -0.0, NAN];
    // exponent 2, Ks 3, Ka 0.25
    let r = run(&src, std::slice::from_ref(&x), &[2.0, 3.0, 0.25]);
    let s = &r.stats;
    assert_eq!(s.issued, 10);
    assert_eq!(s.lane_ops, 59);
    assert_eq!(s.simd_efficiency, 0.7375);
    assert_eq!(s.branches.divergent, 1);
    let refl = r.outputs.register(0).unwrap();
    for (k, &x) in x.iter().enumerate() {
        let want = if x > 0.0 { x * x * 3.0 + 0.25 } else { 0.25 };
        assert_eq!(refl[k], want, "x = {x}");
    }
    let r = run(&src, &[vec![1.0; 8]], &[2.0, 3.0, 0.25]);
    assert_eq!(r.stats.issued, 8);
    assert_eq!(r.stats.simd_efficiency, 1.0);
}

#[test]
fn the_manuals_diffuse_listing_is_the_program() {
    let from_manual = assemble("manual", &manual_listing("<diffuseShader>:")).unwrap().program;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../programs/diffuse.sasm");
    let file = assemble("diffuse.sasm", &std::fs::read_to_string(path).unwrap()).unwrap().program;
    assert_eq!(from_manual, file);
}

#[test]
fn program_text_conventions() {
    // CRLF, both comment styles, case-insensitive mnemonics and registers,
    // L(...), aliases; the header first, after comments and empty lines.
    let src = "; a comment\r\n\r\n<t>: \r\n.in v0 x\r\nMOV R0, V0 ; copy\r\nMAD o0, r0, L(2.0), 1 // 2x + 1\r\n";
    let got = o0(src, &[vec![3.0]], &[]);
    assert_eq!(got[0], 7.0);
    assert!(assemble("t.sasm", "mov o0, v0\n<late>:").is_err());
    assert!(assemble("t.sasm", ".in v0 x\n<late>:").is_err());
    assert!(assemble("t.sasm", "<a>:\n<b>:").is_err());
    assert!(assemble("t.sasm", "mov v0, r0").is_err());
    assert!(assemble("t.sasm", "mov r0, o0").is_err());
    assert!(assemble("t.sasm", "sample r0, cb0[0], t0, s0").is_err());
    assert!(assemble("t.sasm", "sample r61, v0, t0, s0").is_err());
    assert!(assemble("t.sasm", "dp3 r0, v14, v0").is_err());
    assert!(assemble("t.sasm", "loop1:").is_err());
    assert!(assemble("t.sasm", ".in v0 _ok\n.in v1 9bad").is_err());
    assert!(assemble("t.sasm", ".in v0 _ok\n.const cb0[0] _ok").is_ok());
}
