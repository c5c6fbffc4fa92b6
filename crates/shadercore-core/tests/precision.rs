//! Precision modes (`RunConfig::precision`): the vector core against the
//! scalar interpreter in every precision, f16 rounding specifics, the fast
//! special functions' accuracy and special values, and f32 left unchanged.
//!
//! The program and batch generator is the one executor_props.rs uses
//! (tests/common), whose special values include the f16 and fast-function edges. Each case
//! runs in a random precision at a random W and checks every output bit for
//! bit (any NaN equals any NaN) against `Interpreter::with_precision`, the
//! killed flags, the counts, and that cycle mode computes the same outputs.
//!
//! `cargo test --release -p shadercore-core --test integration precision:: -- --ignored`
//! adds the exhaustive sweeps: f16 rounding against the `half` crate on all
//! 2^32 f32 values, and the fast functions' error over every normal f32
//! (they print the table the ISA manual's Precision section quotes).

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::math::{f16, fast};
use shadercore_core::{run_functional, run_kernel, Batch, Kernel, Precision, RunConfig};
use shadercore_isa::{validate, Program};
use shadercore_reference::interp::{same_value, Interpreter, DEFAULT_BUDGET};
use wide::f32x8;

type Unary = fn(f32) -> f32;
type Exact = fn(f64) -> f64;
type VectorUnary = fn(f32x8) -> f32x8;
/// A function, its exact value, its bound, and which inputs the bound covers.
type BoundCase = (&'static str, Unary, Exact, f64, fn(f32) -> bool);

use shadercore_texture::{Filter, Sampler, Texture, Wrap};

use crate::common;
use common::{batch, program};

const PRECISIONS: [Precision; 3] = [Precision::F32, Precision::F16, Precision::Fast];

fn config(lanes: usize, precision: Precision) -> RunConfig {
    RunConfig { precision, ..RunConfig::new(lanes).unwrap() }
}

/// Runs `program` on the core at `lanes` in `precision` and compares
/// everything with the interpreter in the same precision, and cycle mode's
/// outputs with functional mode's.
fn check(program: &Program, batch: &Batch, lanes: usize, precision: Precision) -> Result<(), TestCaseError> {
    if let Err(e) = validate(program) {
        return Err(TestCaseError::fail(format!("the generator made an invalid program: {e:?}\n{program}")));
    }
    let run_config = config(lanes, precision);
    let run = run_functional(program, batch, &run_config)
        .map_err(|e| TestCaseError::fail(format!("run failed: {e}\n{program}")))?;
    let interp = Interpreter::with_precision(program, precision).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let scalar = interp.run_batch(batch, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let group = interp.group_run(batch, lanes, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let kernel = Kernel::compile(program, batch).unwrap();
    let cycle = run_cycle(&kernel, batch, &run_config, &CycleConfig::default(), &mut NoObserver)
        .map_err(|e| TestCaseError::fail(format!("cycle run failed: {e}\n{program}")))?;
    let label = format!("{precision:?}, W = {lanes}");
    common::outputs_match_the_interpreter(&label, &run.outputs, &scalar, &group, batch, program)?;
    common::packed_run_matches_the_interpreter(
        &label,
        &kernel,
        batch,
        &run_config,
        &run.stats,
        &scalar,
        &group,
        program,
    )?;
    common::same_outputs(&format!("{label}: functional against cycle"), &run.outputs, &cycle.outputs)?;
    let diff = group.diff_stats(&run.stats);
    prop_assert!(diff.is_empty(), "{:?}, W = {}: counts differ: {:#?}\n{}", precision, lanes, diff, program);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn core_matches_the_interpreter_in_every_precision(
        program in program(),
        batch in batch(),
        lanes in 8usize..=64,
        precision in prop::sample::select(PRECISIONS.to_vec()),
    ) {
        check(&program, &batch, lanes, precision)?;
    }
}

/// One `normalize` (`dp3 t, a, a; rsq t, t; mul x, a.x, t; mul y, a.y, t;
/// mul z, a.z, t`): a from the inputs or the temporaries, t, x, y and z any
/// temporaries (so they may overlap a and one another). `miss` makes it a
/// near miss that must not fuse: 0 a modifier on a source, 1 two components
/// swapped, 2 a `mul` by another register than t, 3 `rsq` writing another
/// register, 4 `rsq` reading another, 5 `dp3` of a with another vector.
fn normalize_text(a: &str, [t, x, y, z]: [u8; 4], miss: Option<u8>) -> String {
    let (file, base) = a.split_at(1);
    let base: u8 = base.parse().unwrap();
    let comp = |k: u8| format!("{file}{}", base + k);
    let other = (t + 1) % 6;
    let neg = if miss == Some(0) { "-" } else { "" };
    let (first, second) = if miss == Some(1) { (comp(1), comp(0)) } else { (comp(0), comp(1)) };
    let by = if miss == Some(2) { format!("r{other}") } else { format!("r{t}") };
    let rsq = match miss {
        Some(3) => format!("rsq r{other}, r{t}"),
        Some(4) => format!("rsq r{t}, r{other}"),
        _ => format!("rsq r{t}, r{t}"),
    };
    let b = if miss == Some(5) { "v4".to_string() } else { a.to_string() };
    format!(
        "dp3 r{t}, {a}, {b}\n{rsq}\nmul r{x}, {first}, r{t}\nmul r{y}, {neg}{second}, r{t}\nmul r{z}, {}, {by}\n",
        comp(2)
    )
}

/// A program around a `normalize` (and, sometimes, a second one right after
/// it), which `Kernel::compile` fuses into one instruction each: the whole
/// inside a divergent `if` or not, with more work after it, and each of t,
/// x, y and z of the first either read after the `if` (moved to an output)
/// or dead there (overwritten), so that the five writes mix blends and whole
/// writes under a divergent mask. Returns the text and how many normalizes
/// fuse.
fn normalize_program() -> impl Strategy<Value = (String, usize)> {
    let reg = || prop_oneof![(0u8..4).prop_map(|i| format!("v{i}")), (0u8..6).prop_map(|i| format!("r{i}"))];
    let regs = || prop::array::uniform4(0u8..6);
    let miss = prop_oneof![3 => Just(None), 1 => (0u8..6).prop_map(Some)];
    let second = prop::option::weighted(0.3, (reg(), regs()));
    (reg(), regs(), any::<bool>(), miss, any::<bool>(), prop::array::uniform4(any::<bool>()), second).prop_map(
        |(a, r, divergent, miss, after, live, second)| {
            let mut text = String::new();
            for i in 0..8 {
                text += &format!("mov r{i}, v{}\n", (i + 3) % 8);
            }
            if divergent {
                text += "if v7\n";
            }
            text += &normalize_text(&a, r, miss);
            let mut fused = usize::from(miss.is_none());
            if let Some((a2, r2)) = &second {
                text += &normalize_text(a2, *r2, None);
                fused += 1;
            }
            if after {
                text += &format!("add r{}, r{}, r{}\n", r[1], r[1], r[0]);
            }
            if divergent {
                text += "endif\n";
            }
            // t, x, y, z of the first: read after the `if`, or dead there.
            let [t, x, y, z] = r;
            let mut o = 0;
            for (reg, live) in [x, y, z, t].into_iter().zip(live) {
                if live {
                    text += &format!("mov o{o}, r{reg}\n");
                    o += 1;
                }
            }
            for (reg, live) in [x, y, z, t].into_iter().zip(live) {
                if !live {
                    text += &format!("mov r{reg}, l(2.0)\n");
                }
            }
            // The second normalize's results, so that they are checked too.
            if let Some((_, [t2, x2, _, z2])) = second {
                text += &format!("add o{o}, r{x2}, r{z2}\nmov o7, r{t2}\n");
            }
            (text, fused)
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    /// A fused `normalize` computes what its five instructions compute, in
    /// every precision, at every width (often a bundled one, and packed),
    /// whatever registers it overlaps and whichever of its writes are whole,
    /// and exactly the normalizes fuse.
    #[test]
    fn fused_normalize_matches_the_interpreter(
        (text, fuses) in normalize_program(),
        batch in batch(),
        lanes in prop_oneof![prop::sample::select(vec![8usize, 16, 32, 64]), 8usize..=64],
        precision in prop::sample::select(PRECISIONS.to_vec()),
    ) {
        let program = assemble(&text);
        let kernel = Kernel::compile(&program, &batch).unwrap();
        prop_assert_eq!(kernel.blocks.fused_normalizes(), fuses, "fused\n{}", text);
        check(&program, &batch, lanes, precision)?;
    }
}

// ---------------------------------------------------------------------------
// Running small programs in every mode.

fn assemble(text: &str) -> Program {
    shadercore_isa::assemble("case.sasm", text).unwrap_or_else(|d| panic!("{d:?}\n{text}")).program
}

/// `program` on `batch` in `precision`: the outputs `values[k][f]`, after
/// checking that cycle mode and the interpreter agree with functional mode.
fn outputs(text: &str, batch: &Batch, precision: Precision) -> Vec<Vec<f32>> {
    let program = assemble(text);
    for lanes in [8, 13] {
        if let Err(e) = check(&program, batch, lanes, precision) {
            panic!("{e}");
        }
    }
    run_functional(&program, batch, &config(8, precision)).unwrap().outputs.values
}

fn column(values: &[f32]) -> Batch {
    let mut b = Batch::new(values.len());
    b.set_input(0, values.to_vec());
    b
}

fn assert_bits(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len());
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(same_value(*g, *w), "{what}[{i}]: got {g:e} ({:#x}), want {w:e} ({:#x})", g.to_bits(), w.to_bits());
    }
}

/// `max`, `min` and `clmp` with uniform bounds, which `Kernel::compile`
/// runs as a compare and a select where that gives the IEEE bits
/// (`kernel::select_bound`): every special bound, on either side, folded
/// through a modifier or not, against every special input, at widths of one,
/// two and eight chunks and in every precision, agree with the interpreter.
#[test]
fn uniform_bounds_of_min_max_clmp_match_the_interpreter() {
    // ±3e-8 and 65520 are finite and nonzero in f32 but ±0 and Inf in f16.
    let specials =
        [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1.0, -1.0, 0.5, 1e-45, -1e-45, 3e-8, -3e-8, 65520.0];
    let mut inputs = Batch::new(64);
    inputs.set_input(0, (0..64).map(|f| specials[f % specials.len()]).collect());
    let programs = [
        "max o0, v0, cb0[0]",
        "max o0, cb0[0], v0",
        "max o0, v0, -cb0[0]",
        "min o0, v0, cb0[0]",
        "min o0, cb0[0], v0",
        "min o0, -cb0[0], v0",
        "clmp o0, v0, cb0[0], cb0[1]",
        "clmp o0, v0, -cb0[1], cb0[0]",
    ];
    for text in programs {
        let program = assemble(text);
        assert!(Kernel::compile(&program, &inputs).is_ok());
        for &b in &specials {
            for &c in &specials {
                let mut batch = inputs.clone();
                batch.constants = vec![b, c];
                for precision in PRECISIONS {
                    for lanes in [8, 16, 64] {
                        if let Err(e) = check(&program, &batch, lanes, precision) {
                            panic!("cb0 = [{b:e}, {c:e}]: {e}");
                        }
                    }
                }
            }
        }
    }
}

const TWO_M24: f32 = 5.960_464_5e-8; // the smallest f16 denormal
const TWO_M14: f32 = 6.103_515_6e-5; // the smallest normal f16

// ---------------------------------------------------------------------------
// F16.

#[test]
fn f16_rounds_inputs_to_the_nearest_half() {
    let inputs = [
        65_504.0,          // the largest f16: stays
        65_520.0,          // halfway to 65536: ties to even, overflows
        65_519.996,        // just below halfway: the largest f16
        -65_520.0,         // -Inf
        1e-8,              // below half the smallest denormal: 0
        -1e-8,             // -0
        TWO_M24,           // the smallest denormal: kept
        TWO_M24 / 2.0,     // exactly halfway to 0: ties to even, 0
        3e-8,              // just above halfway: 2^-24
        1.5 * TWO_M24,     // halfway between 1 and 2 quanta: 2 (even)
        TWO_M14,           // the smallest normal
        1000.0 * TWO_M24,  // a denormal f16, exactly
        1.000_1,           // 1 + 2^-10 is the next f16 after 1
        2049.0,            // f16 spacing is 2 at 2048: ties to 2048
        2051.0,            // ties to 2052 (even mantissa)
        f32::INFINITY,     // stays
        f32::NAN,          // stays NaN
        f32::from_bits(1), // an f32 denormal: 0
    ];
    let want = [
        65_504.0,
        f32::INFINITY,
        65_504.0,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        TWO_M24,
        0.0,
        TWO_M24,
        2.0 * TWO_M24,
        TWO_M14,
        1000.0 * TWO_M24,
        1.0,
        2048.0,
        2052.0,
        f32::INFINITY,
        f32::NAN,
        0.0,
    ];
    let got = &outputs("mov o0, v0\n", &column(&inputs), Precision::F16)[0];
    assert_bits("mov o0, v0", got, &want);
    assert!(got[5].is_sign_negative(), "-1e-8 underflows to -0");
    // In f32 the same program passes every value through.
    assert_bits("f32", &outputs("mov o0, v0\n", &column(&inputs), Precision::F32)[0], &inputs);
    // And every result agrees with the half crate's conversion.
    for (x, g) in inputs.iter().zip(got) {
        assert!(same_value(*g, half::f16::from_f32(*x).to_f32()));
    }
}

#[test]
fn f16_rounds_every_result() {
    // 255² = 65025 → 65024 (spacing 32); 256² = 65536 overflows; 2^-12 squared
    // is the smallest denormal, 2^-13 squared underflows to 0.
    let b = column(&[255.0, 256.0, 2.441_406_3e-4, 1.220_703_1e-4, -256.0]);
    let got = &outputs("mul o0, v0, v0\n", &b, Precision::F16)[0];
    assert_bits("mul", got, &[65_024.0, f32::INFINITY, TWO_M24, 0.0, f32::INFINITY]);
    // Sums: a light of 1e5 is already Inf as a constant; 60000 + 60000 overflows.
    let got = &outputs("add o0, v0, v0\nadd o1, v0, l(100000.0)\n", &column(&[60_000.0, 1.0]), Precision::F16);
    assert_bits("add", &got[0], &[f32::INFINITY, 2.0]);
    assert_bits("add imm", &got[1], &[f32::INFINITY, f32::INFINITY]);
    // Inf - Inf in f16 is NaN, as in f32.
    let got = &outputs("mul r0, v0, v0\nsub o0, r0, r0\n", &column(&[300.0]), Precision::F16)[0];
    assert!(got[0].is_nan());
}

#[test]
fn f16_fused_looking_sequences_round_at_each_step() {
    // a = 1 + 2^-10 (an f16); a·a = 1 + 2^-9 + 2^-20 exactly (in f32).
    // mul then sub: the product is rounded to f16 (1 + 2^-9), so the
    // difference is 0; madd rounds once, at the end: 2^-20 (an f16 denormal).
    let text = "mul r0, v0, v0\nsub o0, r0, l(1.001953125)\nmadd o1, v0, v0, l(-1.001953125)\n";
    let b = column(&[1.000_976_6]);
    let h = outputs(text, &b, Precision::F16);
    assert_bits("mul+sub f16", &h[0], &[0.0]);
    assert_bits("madd f16", &h[1], &[9.536_743e-7]);
    let s = outputs(text, &b, Precision::F32);
    assert_bits("mul+sub f32", &s[0], &[9.536_743e-7]);
    assert_bits("madd f32", &s[1], &[9.536_743e-7]);
    // dp3 also rounds once at the end in f16: (x+y)+z of f32 products.
    let text = "dp3 o0, v0, v0\nmul r0, v0, v0\nmul r1, v1, v1\nmul r2, v2, v2\nadd r0, r0, r1\nadd o1, r0, r2\n";
    let mut b = Batch::new(1);
    for k in 0..3 {
        b.set_input(k, vec![1.000_976_6]);
    }
    let h = outputs(text, &b, Precision::F16);
    // Exact: 3·(1 + 2^-9 + 2^-20) = 3.005859..., which rounds to 3.0058594 (spacing 2^-9 near 3).
    assert_bits("dp3 f16", &h[0], &[3.005_859_4]);
    // Step by step: each square → 1.0019531, the sum → 2.0039062, then 3.0058594.
    assert_bits("muls and adds f16", &h[1], &[3.005_859_4]);
}

#[test]
fn f16_rounds_constants_immediates_and_samples() {
    let mut b = Batch::new(2);
    b.set_input(0, vec![1.0, 0.0]);
    b.constants = vec![0.1, 70_000.0, 1e-8];
    b.textures[0] = Some(Texture::new(1, 1, vec![[0.1, 1e-8, 70_000.0, 0.3]]).unwrap());
    b.samplers[0] = Some(Sampler::new(Filter::Nearest, Wrap::Repeat));
    // An immediate condition of 1e-8 is 0 in f16: the if-part is skipped.
    let text = "mov o0, cb0[0]\nmov o1, cb0[1]\nmov o2, l(3.14159)\nmov o3, l(5.0)\nif cb0[2]\nmov o3, l(7.0)\nendif\n\
                mov r0, l(0.5)\nmov r1, l(0.5)\nsample r4, r0, t0, s0\nmov o4, r4\nmov o5, r5\nmov o6, r6\nmov o7, r7\n";
    let h = outputs(text, &b, Precision::F16);
    assert_bits("cb0[0]", &h[0], &[0.099_975_586; 2]);
    assert_bits("cb0[1]", &h[1], &[f32::INFINITY; 2]);
    assert_bits("l(3.14159)", &h[2], &[3.140_625; 2]);
    assert_bits("if on 1e-8", &h[3], &[5.0; 2]);
    assert_bits("sample", &h[4], &[0.099_975_586; 2]);
    assert_bits("sample", &h[5], &[0.0; 2]);
    assert_bits("sample", &h[6], &[f32::INFINITY; 2]);
    assert_bits("sample", &h[7], &[0.300_048_83; 2]);
    let s = outputs(text, &b, Precision::F32);
    assert_bits("f32 cb0[0]", &s[0], &[0.1; 2]);
    assert_bits("f32 if on 1e-8", &s[3], &[7.0; 2]);
    assert_bits("f32 sample", &s[6], &[70_000.0; 2]);
}

#[test]
fn f16_masked_off_lanes_keep_their_values() {
    // Lanes with v1 = 0 keep r0 = v0 (rounded when loaded); the others get v0·3.
    let mut b = Batch::new(4);
    b.set_input(0, vec![1.000_1, 1.000_1, 2.0, 2.0]);
    b.set_input(1, vec![0.0, 1.0, 0.0, 1.0]);
    let text = "mov r0, v0\nif v1\nmul r0, r0, l(3.0001)\nendif\nmov o0, r0\n";
    let h = outputs(text, &b, Precision::F16);
    assert_bits("masked", &h[0], &[1.0, 3.0, 2.0, 6.0]);
}

/// Every f16 boundary: each f16 value, the midpoints between neighbours and
/// the f32 values on either side of them, and the same negated.
fn f16_boundaries() -> Vec<f32> {
    let mut v = Vec::new();
    for h in 0u16..0x7c00 {
        let x = half::f16::from_bits(h).to_f32();
        let next = half::f16::from_bits(h + 1).to_f32();
        let mid = ((x as f64 + next as f64) / 2.0) as f32;
        for y in [x, mid, f32::from_bits(mid.to_bits() - 1), f32::from_bits(mid.to_bits() + 1)] {
            v.push(y);
            v.push(-y);
        }
    }
    v.extend([f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -f32::NAN, f32::from_bits(0x7f80_0001), f32::MAX]);
    v
}

#[test]
fn f16_vector_rounding_is_the_half_crates() {
    let xs = f16_boundaries();
    for chunk in xs.chunks(8) {
        let mut lanes = [0.0f32; 8];
        lanes[..chunk.len()].copy_from_slice(chunk);
        let got = f16::vector::round(f32x8::from(lanes)).to_array();
        let via = f16::vector::round_via_half(f32x8::from(lanes)).to_array();
        for i in 0..8 {
            let want = half::f16::from_f32(lanes[i]).to_f32();
            assert_eq!(got[i].to_bits(), want.to_bits(), "round({:e} = {:#x})", lanes[i], lanes[i].to_bits());
            assert_eq!(via[i].to_bits(), want.to_bits());
            assert_eq!(f16::scalar::round(lanes[i]).to_bits(), want.to_bits());
        }
    }
}

#[test]
#[ignore = "exhaustive: run with --release -- --ignored"]
fn f16_vector_rounding_exhaustive() {
    let mut bad = 0u64;
    let mut b = 0u64;
    while b < 1 << 32 {
        let xs: [f32; 8] = std::array::from_fn(|i| f32::from_bits((b + i as u64) as u32));
        let got = f16::vector::round(f32x8::from(xs)).to_array();
        for i in 0..8 {
            if got[i].to_bits() != half::f16::from_f32(xs[i]).to_f32().to_bits() {
                bad += 1;
            }
        }
        b += 8;
    }
    assert_eq!(bad, 0, "f32 values whose rounding differs from the half crate's");
}

// ---------------------------------------------------------------------------
// Fast special functions.

/// The bounds the ISA manual states (measured by `fast_error_sweep`, rounded up).
const RCP_BOUND: f64 = 6.7e-6;
const RSQ_BOUND: f64 = 6.6e-4;
const SQRT_BOUND: f64 = 6.6e-4;
const EXP2_BOUND: f64 = 4.4e-4;
const LOG2_BOUND: f64 = 5.1e-5;
/// pow(a, b): EXP2_BOUND + POW_SLOPE·|b·log2 a|.
const POW_SLOPE: f64 = 3.6e-5;

fn rel(got: f32, exact: f64) -> f64 {
    if exact == 0.0 {
        (got as f64).abs()
    } else {
        ((got as f64) - exact).abs() / exact.abs()
    }
}

/// A deterministic stream of f32 bit patterns (xorshift).
fn patterns(n: usize, seed: u64) -> impl Iterator<Item = u32> {
    let mut s = seed;
    (0..n).map(move |_| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 16) as u32
    })
}

/// A sampled sweep: `n` random positive normal f32 (uniform over the bit
/// patterns, so over the exponents), plus the edges; the worst relative error.
fn worst(n: usize, keep: impl Fn(f32) -> bool, f: fn(f32) -> f32, exact: fn(f64) -> f64) -> (f64, f32) {
    let mut worst = (0.0, 0.0);
    let edges = [f32::MIN_POSITIVE, 1.0, 1.5, 2.0, 4.0 - 1e-6, f32::MAX, 0.5];
    for x in patterns(n, 0x9e37_79b9_7f4a_7c15).map(|b| f32::from_bits(b & 0x7fff_ffff)).chain(edges) {
        if !x.is_normal() || !keep(x) {
            continue;
        }
        let e = rel(f(x), exact(x as f64));
        if e > worst.0 {
            worst = (e, x);
        }
    }
    worst
}

#[test]
fn fast_functions_are_within_their_bounds() {
    let n = 400_000;
    let normal_result = |x: f32| x < 8.5e37; // 1/x normal
    let cases: [BoundCase; 5] = [
        ("rcp", fast::scalar::rcp, |x| 1.0 / x, RCP_BOUND, normal_result),
        ("rsq", fast::scalar::rsq, |x| 1.0 / x.sqrt(), RSQ_BOUND, |_| true),
        ("sqrt", fast::scalar::sqrt, f64::sqrt, SQRT_BOUND, |_| true),
        ("log2", fast::scalar::log2, f64::log2, LOG2_BOUND, |_| true),
        ("exp2", fast::scalar::exp2, f64::exp2, EXP2_BOUND, |_| true),
    ];
    for (name, f, exact, bound, keep) in cases {
        let (e, at) = if name == "exp2" {
            // exp2 over arguments with normal results, [-126, 128).
            let mut w = (0.0, 0.0);
            for b in patterns(n, 7) {
                let x = -126.0 + 254.0 * (b as f32 / u32::MAX as f32);
                if x >= 128.0 {
                    continue;
                }
                let e = rel(f(x), exact(x as f64));
                if e > w.0 {
                    w = (e, x);
                }
            }
            w
        } else {
            worst(n, keep, f, exact)
        };
        assert!(e <= bound, "{name}: relative error {e:e} at {at:e} is above the stated {bound:e}");
        // The bound is not loose either: the sweep comes within a factor 2 of it.
        assert!(e > bound / 2.0, "{name}: the worst sampled error {e:e} is far below the stated {bound:e}");
    }
    // Denormal inputs of rsq, sqrt and log2 are as accurate (they are rescaled).
    for b in patterns(20_000, 3) {
        let x = f32::from_bits((b & 0x007f_ffff).max(1));
        assert!(rel(fast::scalar::rsq(x), 1.0 / (x as f64).sqrt()) <= RSQ_BOUND);
        assert!(rel(fast::scalar::sqrt(x), (x as f64).sqrt()) <= SQRT_BOUND);
        assert!(rel(fast::scalar::log2(x), (x as f64).log2()) <= LOG2_BOUND);
    }
    // pow: the exp2 bound plus the log2 error magnified by |b·log2 a|.
    for (ba, bb) in patterns(200_000, 11).zip(patterns(200_000, 13)) {
        let a = (2.0f64.powf(-20.0 + 23.0 * (ba as f64 / u32::MAX as f64))) as f32;
        let b = (-200.0 + 400.0 * (bb as f64 / u32::MAX as f64)) as f32;
        let y = b as f64 * (a as f64).log2();
        if y.abs() > 125.0 {
            continue;
        }
        let bound = EXP2_BOUND + POW_SLOPE * y.abs();
        let e = rel(fast::scalar::pow(a, b), (a as f64).powf(b as f64));
        assert!(e <= bound, "pow({a:e}, {b:e}): relative error {e:e}, bound {bound:e}");
    }
}

#[test]
#[ignore = "exhaustive: run with --release -- --ignored --nocapture"]
fn fast_error_sweep() {
    fn sweep(name: &str, lo: u32, hi: u32, f: fn(f32x8) -> f32x8, exact: fn(f64) -> f64) -> f64 {
        let mut w = (0.0, 0.0f32);
        let mut b = lo as u64;
        while b < hi as u64 {
            let xs: [f32; 8] = std::array::from_fn(|i| f32::from_bits((b + i as u64).min(hi as u64 - 1) as u32));
            let r = f(f32x8::from(xs)).to_array();
            for i in 0..8 {
                let e = rel(r[i], exact(xs[i] as f64));
                if e > w.0 {
                    w = (e, xs[i]);
                }
            }
            b += 8;
        }
        println!("{name:>24}: max relative error {:.3e} at {:e}", w.0, w.1);
        w.0
    }
    let normal = f32::MIN_POSITIVE.to_bits();
    let top = f32::MAX.to_bits() + 1;
    let v = fast::vector::rcp;
    assert!(sweep("rcp (normal results)", normal, 8.507_059e37f32.to_bits(), v, |x| 1.0 / x) <= RCP_BOUND);
    sweep("rcp (all normal inputs)", normal, top, v, |x| 1.0 / x);
    assert!(sweep("rsq", normal, top, fast::vector::rsq, |x| 1.0 / x.sqrt()) <= RSQ_BOUND);
    assert!(sweep("rsq (denormals)", 1, normal, fast::vector::rsq, |x| 1.0 / x.sqrt()) <= RSQ_BOUND);
    assert!(sweep("sqrt", normal, top, fast::vector::sqrt, f64::sqrt) <= SQRT_BOUND);
    assert!(sweep("sqrt (denormals)", 1, normal, fast::vector::sqrt, f64::sqrt) <= SQRT_BOUND);
    assert!(sweep("exp2 [0, 128)", 0, 128f32.to_bits(), fast::vector::exp2, f64::exp2) <= EXP2_BOUND);
    let (lo, hi) = ((-0.0f32).to_bits(), (-126.0f32).to_bits() + 1);
    assert!(sweep("exp2 [-126, 0)", lo, hi, fast::vector::exp2, f64::exp2) <= EXP2_BOUND);
    assert!(sweep("log2", normal, top, fast::vector::log2, f64::log2) <= LOG2_BOUND);
    assert!(sweep("log2 (denormals)", 1, normal, fast::vector::log2, f64::log2) <= LOG2_BOUND);
    // pow on a 4000 × 4000 grid: a log-uniform in [2^-20, 8], b in [-200, 200].
    let (mut worst, mut small) = (0.0f64, 0.0f64);
    let n = 4000;
    for i in 1..=n {
        let a = 2f64.powf(-20.0 + 23.0 * i as f64 / n as f64) as f32;
        for j in 0..=n {
            let b = (-200.0 + 400.0 * j as f64 / n as f64) as f32;
            let y = b as f64 * (a as f64).log2();
            if y.abs() > 125.0 {
                continue;
            }
            let e = rel(fast::scalar::pow(a, b), (a as f64).powf(b as f64));
            assert!(e <= EXP2_BOUND + POW_SLOPE * y.abs(), "pow({a:e}, {b:e}): {e:e}");
            worst = worst.max(e / (EXP2_BOUND + POW_SLOPE * y.abs()));
            if y.abs() <= 16.0 {
                small = small.max(e);
            }
        }
    }
    println!("{:>24}: at most {worst:.3} of the bound; max relative error {small:.3e} where |b·log2 a| <= 16", "pow");
    assert!(small <= 1e-3);
}

fn fast_edge_values() -> Vec<f32> {
    let mut v = vec![
        0.0,
        -0.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7f80_0001),
        f32::from_bits(1),
        f32::from_bits(0x8000_0001),
        f32::from_bits(0x007f_ffff),
        f32::MIN_POSITIVE,
        f32::MAX,
        f32::MIN,
        1.0,
        -1.0,
        f32::from_bits(0x0020_0000), // 2^-128
        5.877_472e-39,               // 2^-127
        8.507_059e37,                // 2^126
        1.701_412e38,                // 2^127
        1.844_674_4e19,              // 2^64
        5.421_011e-20,               // 2^-64
        128.0,
        127.999_99,
        -150.0,
        -149.5,
        -149.0,
        -126.0,
        0.5,
    ];
    v.extend((-160..=130).map(|k| k as f32));
    v.extend(patterns(4000, 5).map(f32::from_bits));
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2048, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn fast_vector_equals_fast_scalar(
        a in prop::array::uniform8(prop_oneof![2 => any::<u32>().prop_map(f32::from_bits), 1 => prop::sample::select(fast_edge_values()), 1 => -300.0f32..300.0]),
        b in prop::array::uniform8(prop_oneof![2 => any::<u32>().prop_map(f32::from_bits), 1 => prop::sample::select(fast_edge_values()), 1 => -300.0f32..300.0]),
    ) {
        let unary: [(VectorUnary, Unary, &str); 5] = [
            (fast::vector::rcp, fast::scalar::rcp, "rcp"),
            (fast::vector::rsq, fast::scalar::rsq, "rsq"),
            (fast::vector::sqrt, fast::scalar::sqrt, "sqrt"),
            (fast::vector::exp2, fast::scalar::exp2, "exp2"),
            (fast::vector::log2, fast::scalar::log2, "log2"),
        ];
        for (v, s, name) in unary {
            let got = v(f32x8::from(a)).to_array();
            for i in 0..8 {
                let want = s(a[i]);
                prop_assert!(got[i].to_bits() == want.to_bits() || (got[i].is_nan() && want.is_nan()),
                    "{}({:e}): vector {:e}, scalar {:e}", name, a[i], got[i], want);
            }
        }
        let got = fast::vector::pow(f32x8::from(a), f32x8::from(b)).to_array();
        for i in 0..8 {
            let want = fast::scalar::pow(a[i], b[i]);
            prop_assert!(got[i].to_bits() == want.to_bits(), "pow({:e}, {:e}): vector {:e}, scalar {:e}", a[i], b[i], got[i], want);
        }
    }
}

#[test]
fn fast_special_values_are_the_f32_ones() {
    use shadercore_core::math::scalar as f32s;
    let inf = f32::INFINITY;
    let same = |got: f32, want: f32, what: &str| {
        assert!(
            same_value(got, want),
            "{what}: fast {got:e} ({:#x}), want {want:e} ({:#x})",
            got.to_bits(),
            want.to_bits()
        )
    };
    // The manual's list, explicitly.
    same(fast::scalar::rcp(0.0), inf, "rcp(+0)");
    same(fast::scalar::rcp(-0.0), -inf, "rcp(-0)");
    same(fast::scalar::rcp(inf), 0.0, "rcp(+Inf)");
    same(fast::scalar::rcp(-inf), -0.0, "rcp(-Inf)");
    same(fast::scalar::rcp(f32::from_bits(1)), inf, "rcp(2^-149)");
    same(fast::scalar::rcp(f32::from_bits(0x0020_0000)), inf, "rcp(2^-128)");
    same(fast::scalar::rsq(0.0), inf, "rsq(+0)");
    same(fast::scalar::rsq(-0.0), -inf, "rsq(-0)");
    same(fast::scalar::rsq(inf), 0.0, "rsq(+Inf)");
    same(fast::scalar::sqrt(0.0), 0.0, "sqrt(+0)");
    same(fast::scalar::sqrt(-0.0), -0.0, "sqrt(-0)");
    same(fast::scalar::sqrt(inf), inf, "sqrt(+Inf)");
    same(fast::scalar::exp2(-inf), 0.0, "exp2(-Inf)");
    same(fast::scalar::exp2(inf), inf, "exp2(+Inf)");
    same(fast::scalar::exp2(128.0), inf, "exp2(128)");
    same(fast::scalar::exp2(-150.0), 0.0, "exp2(-150)");
    same(fast::scalar::exp2(-149.0), f32::from_bits(1), "exp2(-149)");
    same(fast::scalar::log2(0.0), -inf, "log2(+0)");
    same(fast::scalar::log2(-0.0), -inf, "log2(-0)");
    same(fast::scalar::log2(inf), inf, "log2(+Inf)");
    same(fast::scalar::log2(1.0), 0.0, "log2(1)");
    same(fast::scalar::pow(0.0, 0.0), 1.0, "pow(0, 0)");
    same(fast::scalar::pow(f32::NAN, 0.0), 1.0, "pow(NaN, 0)");
    same(fast::scalar::pow(1.0, f32::NAN), 1.0, "pow(1, NaN)");
    same(fast::scalar::pow(0.0, 3.0), 0.0, "pow(0, 3)");
    same(fast::scalar::pow(-0.0, -1.0), inf, "pow(-0, -1)");
    same(fast::scalar::pow(2.0, 3.0), 8.0, "pow(2, 3)");
    same(fast::scalar::pow(4.0, 0.5), 2.0, "pow(4, 0.5)");
    for k in -149..=127 {
        same(fast::scalar::exp2(k as f32), f32s::exp2(k as f32), "exp2 of an integer");
        let p = f32s::exp2(k as f32);
        same(fast::scalar::log2(p), k as f32, "log2 of a power of two");
    }
    // Against the f32 definitions: every special input gives the f32 result's
    // class (NaN, ±Inf, ±0) and, where finite and normal, a close value.
    let class = |x: f32| {
        if x.is_nan() {
            0
        } else if x.is_infinite() {
            if x > 0.0 {
                1
            } else {
                2
            }
        } else if x == 0.0 {
            if x.is_sign_positive() {
                3
            } else {
                4
            }
        } else {
            5
        }
    };
    let specials = [0.0, -0.0, inf, -inf, f32::NAN, -1.0, -f32::from_bits(1), f32::MIN, 1.0, 2.0, 0.5, 128.0, -150.0];
    let unary: [(Unary, Unary, &str); 5] = [
        (fast::scalar::rcp, |x| 1.0 / x, "rcp"),
        (fast::scalar::rsq, f32s::rsq, "rsq"),
        (fast::scalar::sqrt, f32::sqrt, "sqrt"),
        (fast::scalar::exp2, f32s::exp2, "exp2"),
        (fast::scalar::log2, f32s::log2, "log2"),
    ];
    for (f, g, name) in unary {
        for &x in &specials {
            assert_eq!(class(f(x)), class(g(x)), "{name}({x:e}): fast {:e}, f32 {:e}", f(x), g(x));
        }
    }
    for &a in &specials {
        for &b in &specials {
            let (f, g) = (fast::scalar::pow(a, b), f32s::pow(a, b));
            assert_eq!(class(f), class(g), "pow({a:e}, {b:e}): fast {f:e}, f32 {g:e}");
        }
    }
}

#[test]
fn fast_changes_only_the_special_functions() {
    // The same inputs through every opcode: fast differs from f32 only in
    // rcp rsq sqrt exp2 log2 pow, and there within the bounds.
    let xs: Vec<f32> = (1..200).map(|i| i as f32 * 0.173).collect();
    let mut b = column(&xs);
    b.set_input(1, xs.iter().map(|x| x * 0.37 - 1.0).collect());
    let text = "rcp o0, v0\nrsq o1, v0\nsqrt o2, v0\nexp2 o3, v1\nlog2 o4, v0\npow o5, v0, v1\n\
                madd o6, v0, v1, v0\ndp3 o7, v0, v0\n";
    let f = outputs(text, &b, Precision::Fast);
    let s = outputs(text, &b, Precision::F32);
    let bounds = [RCP_BOUND, RSQ_BOUND, SQRT_BOUND, EXP2_BOUND, LOG2_BOUND];
    for (k, bound) in bounds.iter().enumerate() {
        let mut differs = false;
        for i in 0..xs.len() {
            let e = rel(f[k][i], s[k][i] as f64);
            assert!(e <= bound + 3e-7, "o{k}[{i}]: fast {:e}, f32 {:e}", f[k][i], s[k][i]);
            differs |= f[k][i] != s[k][i];
        }
        assert!(differs, "o{k}: fast never differs from f32");
    }
    for i in 0..xs.len() {
        let y = (xs[i] as f64 * 0.37 - 1.0) * (xs[i] as f64).log2();
        assert!(rel(f[5][i], s[5][i] as f64) <= EXP2_BOUND + POW_SLOPE * y.abs() + 1e-6);
    }
    assert_bits("madd", &f[6], &s[6]);
    assert_bits("dp3", &f[7], &s[7]);
}

// ---------------------------------------------------------------------------
// F32 unchanged.

fn shipped(name: &str) -> (Program, Batch) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs");
    let text = std::fs::read_to_string(dir.join(format!("{name}.sasm"))).unwrap();
    let program = shadercore_isa::assemble(name, &text).unwrap().program;
    let batch = shadercore_batch::load_batch(&dir.join(format!("{name}.batch.json"))).unwrap();
    (program, batch)
}

const SHIPPED: [&str; 6] = ["diffuse", "blinn_phong_point", "branchy", "divergent8", "procedural", "plane"];

#[test]
fn f32_results_are_unchanged() {
    for name in SHIPPED {
        let (program, batch) = shipped(name);
        let kernel = Kernel::compile(&program, &batch).unwrap();
        for lanes in [8, 16, 64] {
            let default = run_kernel(&kernel, &batch, &RunConfig::new(lanes).unwrap()).unwrap();
            assert_eq!(RunConfig::new(lanes).unwrap().precision, Precision::F32, "F32 is the default");
            let f32 = run_kernel(&kernel, &batch, &config(lanes, Precision::F32)).unwrap();
            assert_eq!(default, f32, "{name} at W = {lanes}");
            let cycle =
                run_cycle(&kernel, &batch, &config(lanes, Precision::F32), &CycleConfig::default(), &mut NoObserver)
                    .unwrap();
            for (a, b) in cycle.outputs.values.iter().zip(&default.outputs.values) {
                assert_eq!(
                    a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                );
            }
        }
    }
}

#[test]
fn other_precisions_do_change_shipped_results() {
    let (program, batch) = shipped("blinn_phong_point");
    let f32 = run_functional(&program, &batch, &config(8, Precision::F32)).unwrap().outputs.values;
    for p in [Precision::F16, Precision::Fast] {
        let r = run_functional(&program, &batch, &config(8, p)).unwrap().outputs.values;
        let (mut differ, mut worst) = (0, 0.0f64);
        for (a, b) in r[..3].iter().zip(&f32[..3]) {
            for (x, y) in a.iter().zip(b) {
                assert!(x.is_finite(), "{p:?}: a non-finite colour {x}");
                differ += (x != y) as usize;
                worst = worst.max((x - y).abs() as f64);
            }
        }
        assert!(differ > 0, "{p:?} changes nothing");
        // Colours of order 1: f16 keeps about 3 decimal digits, fast about 3-4.
        assert!(worst < 2e-2, "{p:?}: colours differ from f32 by up to {worst}");
    }
}
