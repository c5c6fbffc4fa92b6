//! The vector core against the scalar interpreter of `shadercore-reference`,
//! on random well-formed programs and random inputs full of special values.
//!
//! Every program is generated as a tree and lowered to instructions:
//! straight-line ALU code with random operands (registers, constants past the
//! end of cb0, immediates, `-`/`|x|` modifiers), `sample` on two small
//! textures with four samplers, nested `if`/`else`/`endif`, `kill` inside
//! ifs, and loops that always end: each loop owns a counter register that no
//! random instruction writes (r60..r63, with r56..r59 for the test), counts
//! its iterations and leaves through `breakc` after 1..=4 of them, while the
//! body may hold further random `break`s and `breakc`s.
//!
//! Each case runs at a random W in 8..=64 on 1..200 fragments and checks:
//! every written output bit for bit (any NaN equals any NaN: payloads are not
//! specified), the killed flags, and every count of the statistics against the
//! interpreter's group-level walk (which must also agree with its own
//! one-fragment-at-a-time results).

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::run::{execution_lanes, run_kernel_on};
use shadercore_core::{run_functional, run_kernel_into, Batch, Kernel, Outputs, RunConfig};
use shadercore_isa::{validate, Opcode, Program};
use shadercore_reference::interp::{Interpreter, DEFAULT_BUDGET};

use shadercore_texture::{Filter, Sampler, Texture, Wrap};

use crate::common;
use common::{
    batch, batch_of, forward_program, program, quad_batch, straight_program, straight_program_with, with_blocky_inputs,
};

/// A NaN whose payload the core never stores (it stores one canonical NaN).
const LEFTOVER: u32 = 0x7fa5_a5a5;

/// Another run's outputs for `n` fragments: all eight output columns, every
/// value [`LEFTOVER`], and kill flags alternating from `killed_first`.
fn leftovers(n: usize, killed_first: bool) -> Outputs {
    Outputs {
        registers: vec![9],
        values: vec![vec![f32::from_bits(LEFTOVER); n]; 8],
        killed: (0..n).map(|f| (f % 2 == 0) == killed_first).collect(),
    }
}

/// No value of another run's was left in `outputs` (the interpreter check
/// takes any NaN for any NaN, so it cannot tell).
fn no_leftovers(outputs: &Outputs) -> Result<(), TestCaseError> {
    for (k, column) in outputs.values.iter().enumerate() {
        if let Some(f) = column.iter().position(|v| v.to_bits() == LEFTOVER) {
            return Err(TestCaseError::fail(format!("output column {k}, fragment {f}: another run's value was left")));
        }
    }
    Ok(())
}

/// A pool of two threads, so that a run splits its groups between tasks.
fn two_threads() -> &'static rayon::ThreadPool {
    static POOL: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a thread pool"))
}

/// Runs `program` on the core at `lanes` and compares everything with the interpreter.
fn check(program: &Program, batch: &Batch, lanes: usize) -> Result<(), TestCaseError> {
    if let Err(e) = validate(program) {
        return Err(TestCaseError::fail(format!("the generator made an invalid program: {e:?}\n{program}")));
    }
    let run = run_functional(program, batch, &RunConfig::new(lanes).unwrap())
        .map_err(|e| TestCaseError::fail(format!("run failed: {e}\n{program}")))?;
    let interp = Interpreter::new(program).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let scalar = interp.run_batch(batch, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let group = interp.group_run(batch, lanes, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    common::outputs_match_the_interpreter(&format!("W = {lanes}"), &run.outputs, &scalar, &group, batch, program)?;
    // Into columns of the right length holding another run's leftovers: the
    // same outputs and counts, as the interpreter has them.
    let n = batch.fragments;
    let mut dirty = leftovers(n, false);
    let kernel = Kernel::compile(program, batch).unwrap();
    let stats = run_kernel_into(&kernel, batch, &RunConfig::new(lanes).unwrap(), &mut dirty).unwrap();
    common::outputs_match_the_interpreter(&format!("W = {lanes}, reused"), &dirty, &scalar, &group, batch, program)?;
    no_leftovers(&dirty)?;
    prop_assert!(stats == run.stats, "W = {}: counts of the reused run differ", lanes);
    // On two threads, each writing its own slices of the output columns.
    let pooled = run_kernel_on(&kernel, batch, &RunConfig::new(lanes).unwrap(), Some(two_threads())).unwrap();
    common::outputs_match_the_interpreter(
        &format!("W = {lanes}, two threads"),
        &pooled.outputs,
        &scalar,
        &group,
        batch,
        program,
    )?;
    prop_assert!(pooled.stats == run.stats, "W = {}: counts on two threads differ", lanes);
    let config = RunConfig::new(lanes).unwrap();
    let label = format!("W = {lanes}");
    common::packed_run_matches_the_interpreter(&label, &kernel, batch, &config, &run.stats, &scalar, &group, program)?;
    let diff = group.diff_stats(&run.stats);
    prop_assert!(
        diff.is_empty(),
        "W = {}, {} fragments: counts differ: {:#?}\n{}",
        lanes,
        batch.fragments,
        diff,
        program
    );
    Ok(())
}

/// A bundled functional run at `lanes` against the cycle-level core, which
/// runs every W-lane group in a context of its own: the same outputs and counts.
fn check_bundled_against_the_cycle_core(program: &Program, batch: &Batch, lanes: usize) -> Result<(), TestCaseError> {
    let config = RunConfig::new(lanes).unwrap();
    let kernel = Kernel::compile(program, batch).unwrap();
    prop_assert_eq!(execution_lanes(&kernel, &config), 64, "the run is bundled");
    let functional = run_functional(program, batch, &config).unwrap();
    let cycle = run_cycle(&kernel, batch, &config, &CycleConfig::default(), &mut NoObserver).unwrap();
    prop_assert_eq!(&functional.stats, &cycle.stats);
    common::same_outputs("bundled functional against cycle", &functional.outputs, &cycle.outputs)?;
    // Into columns holding another run's leftovers (helper fragments write none of theirs).
    let n = batch.fragments;
    let mut reused = leftovers(n, true);
    run_kernel_into(&kernel, batch, &config, &mut reused).unwrap();
    no_leftovers(&reused)?;
    common::same_outputs("reused functional against cycle", &reused, &cycle.outputs)
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn core_matches_the_scalar_interpreter(program in program(), batch in batch(), lanes in 8usize..=64) {
        check(&program, &batch, lanes)?;
    }

    /// Without control flow, groups of 8, 16 and 32 lanes run 64/W to a
    /// 64-lane context; every count must still be the W-lane walk's.
    #[test]
    fn bundled_groups_count_as_the_interpreter_walks_them(
        program in straight_program(),
        batch in batch(),
        lanes in prop::sample::select(vec![8usize, 16, 32]),
    ) {
        let config = RunConfig::new(lanes).unwrap();
        let kernel = Kernel::compile(&program, &batch).unwrap();
        prop_assert_eq!(execution_lanes(&kernel, &config), 64, "the run is bundled");
        check(&program, &batch, lanes)?;
    }

    /// The same on quads (an image, a rasterizer's list with helper lanes),
    /// with derivatives, against the cycle-level core, which runs every
    /// W-lane group in a context of its own.
    #[test]
    fn bundled_quads_count_as_the_cycle_core_runs_them(
        program in straight_program_with(&[Opcode::Ddx, Opcode::Ddy]),
        batch in quad_batch(),
        lanes in prop::sample::select(vec![8usize, 16, 32]),
    ) {
        check_bundled_against_the_cycle_core(&program, &batch, lanes)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]

    /// Image batches, whose whole groups move in one or two runs a column
    /// (a group in one quad row, or chunk by chunk where it wraps) and whose
    /// edge groups lane by lane: every pixel's outputs and kill flag are the
    /// interpreter's for the fragment alone, fresh and into another run's
    /// leftovers. No `sample`: on an image its LOD comes from the quad.
    #[test]
    fn image_groups_store_every_pixel_as_the_interpreter_computes_it(
        program in forward_program().prop_map(|mut p| {
            p.instructions.retain(|i| i.opcode != Opcode::Sample);
            p
        }),
        batch in (4u32..72, 1u32..9).prop_flat_map(|(w, h)| batch_of((w * h) as usize).prop_map(move |mut b| {
            b.image_size = Some((w, h));
            b
        })),
        lanes in prop::sample::select(vec![8usize, 16, 24, 32, 40, 64]),
    ) {
        prop_assume!(validate(&program).is_ok());
        let config = RunConfig::new(lanes).unwrap();
        let interp = Interpreter::new(&program).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let scalar = interp.run_batch(&batch, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let kernel = Kernel::compile(&program, &batch).unwrap();
        let fresh = run_functional(&program, &batch, &config).unwrap();
        let n = batch.fragments;
        let mut reused = leftovers(n, lanes % 16 == 0);
        run_kernel_into(&kernel, &batch, &config, &mut reused).unwrap();
        no_leftovers(&reused)?;
        // On two threads, each a run of groups whose fragments it lists.
        let pooled = run_kernel_on(&kernel, &batch, &config, Some(two_threads())).unwrap();
        prop_assert!(pooled.stats == fresh.stats, "W = {}: counts on two threads differ", lanes);
        for (label, outputs) in [("fresh", &fresh.outputs), ("reused", &reused), ("two threads", &pooled.outputs)] {
            prop_assert_eq!(&outputs.registers, &program.written_outputs());
            for (f, want) in scalar.iter().enumerate() {
                prop_assert_eq!(outputs.killed[f], want.killed, "{} W = {}, fragment {}: killed\n{}", label, lanes, f, program);
                for (k, &o) in outputs.registers.iter().enumerate() {
                    let (got, want) = (outputs.values[k][f], want.outputs[o as usize]);
                    prop_assert!(
                        got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                        "{} W = {}, fragment {}: o{} is {:?}, the interpreter's {:?}\n{}", label, lanes, f, o, got, want, program
                    );
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// With `if`/`else`/`endif` and `kill` (no loops), bundled groups jump
    /// apart and meet again; every count must still be the W-lane walk's.
    /// The conditions read inputs that are constant over runs of 4 to 32
    /// fragments, so some groups of a bundle skip a side that others run.
    #[test]
    fn bundled_branches_count_as_the_interpreter_walks_them(
        program in forward_program(),
        batch in with_blocky_inputs(batch()),
        lanes in prop::sample::select(vec![8usize, 16, 32]),
    ) {
        let config = RunConfig::new(lanes).unwrap();
        let kernel = Kernel::compile(&program, &batch).unwrap();
        prop_assert_eq!(execution_lanes(&kernel, &config), 64, "the run is bundled");
        check(&program, &batch, lanes)?;
    }

    /// The same on quads (helper lanes too), against the cycle-level core.
    #[test]
    fn bundled_branchy_quads_count_as_the_cycle_core_runs_them(
        program in forward_program(),
        batch in with_blocky_inputs(quad_batch()),
        lanes in prop::sample::select(vec![8usize, 16, 32]),
    ) {
        check_bundled_against_the_cycle_core(&program, &batch, lanes)?;
    }
}

/// Hand-written programs for the corner cases of the counting rules, at several widths.
#[test]
fn counting_corner_cases() {
    let programs = [
        // Every lane of the then-part is killed: the else issues with only the else lanes.
        "if v0\nkill\nelse\nmov o0, l(1.0)\nendif\nmov o1, l(2.0)\n",
        // Every lane killed: the rest is skipped.
        "if l(1.0)\nkill\nendif\nmov o0, l(1.0)\n",
        // break leaves the loop with no active lane; breakc on a divergent condition.
        "mov r0, l(0.0)\nloop\nadd r0, r0, l(1.0)\nif v0\nbreak\nendif\nbreakc r0\nendloop\nmov o0, r0\n",
        // A kill inside a loop inside an if, with an else.
        "mov r0, l(0.0)\nif v1\nloop\nadd r0, r0, l(1.0)\nsge r1, r0, l(3.0)\nbreakc r1\nif v0\nkill\nendif\nendloop\nelse\nmov r0, l(5.0)\nendif\nmov o0, r0\n",
        // No lane takes the if: the fetcher goes straight to the else.
        "if l(0.0)\nmov o0, l(1.0)\nelse\nmov o0, l(2.0)\nendif\n",
        // Nested divergent ifs with sampling in both sides.
        "if v0\nif v1\nsample o0, v2, t0, s0\nelse\nsample o0, v2, t1, s3\nendif\nelse\nkill\nendif\n",
    ];
    let n = 150;
    let mut batch = Batch::new(n);
    batch.set_input(0, (0..n).map(|f| if f % 3 == 0 { 1.0 } else { 0.0 }).collect());
    batch.set_input(1, (0..n).map(|f| if f % 5 < 2 { 0.0 } else { f32::NAN }).collect());
    batch.set_input(2, (0..n).map(|f| f as f32 * 0.01).collect());
    batch.set_input(3, (0..n).map(|f| 1.0 - f as f32 * 0.02).collect());
    batch.textures[0] = Some(Texture::new(2, 2, vec![[0.0, 0.25, 0.5, 1.0]; 4]).unwrap());
    batch.textures[1] = Some(Texture::new(1, 3, vec![[1.0, 2.0, 3.0, 4.0]; 3]).unwrap());
    batch.samplers[0] = Some(Sampler::default());
    batch.samplers[3] = Some(Sampler::new(Filter::Nearest, Wrap::Clamp));
    for text in programs {
        let program = shadercore_isa::assemble("case.sasm", text).unwrap().program;
        for lanes in [8, 9, 32, 64] {
            if let Err(e) = check(&program, &batch, lanes) {
                panic!("{e}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    /// Depth comparison (a shadow map) through the core's `sample`, which
    /// takes eight lanes at a time where it can, against the scalar texture
    /// unit lane by lane: a list of quads whose coordinates shrink or stretch
    /// the map (so that quads' LODs, from their coarse derivatives, fall on
    /// both sides of 0, and a sampler whose `min` and `mag` differ filters
    /// neighbouring quads differently), any comparison, filters and wraps,
    /// NaN depths and infinite references. Every output bit for bit.
    #[test]
    fn depth_comparison_matches_the_scalar_sampler(
        (tw, th) in (1u32..12, 1u32..12),
        depths in prop::collection::vec(prop_oneof![9 => 0.0f32..1.0, 1 => Just(f32::NAN)], 144),
        quads in 1usize..40,
        steps in prop::collection::vec((0.002f32..0.5, 0.002f32..0.5), 40),
        reference in prop::collection::vec(prop_oneof![9 => 0.0f32..1.0, 1 => Just(f32::INFINITY)], 160),
        mag in prop_oneof![Just(Filter::Nearest), Just(Filter::Bilinear)],
        min in prop_oneof![Just(Filter::Nearest), Just(Filter::Bilinear)],
        wrap in prop_oneof![Just(Wrap::Clamp), Just(Wrap::Repeat), Just(Wrap::Mirror)],
        op in prop::sample::select(shadercore_texture::Compare::NAMES.map(|(_, op)| op).to_vec()),
        lanes in prop_oneof![prop::sample::select(vec![8usize, 16, 64]), 8usize..=64],
    ) {
        let n = 4 * quads;
        // Quad q's lanes 0..4 at (x, y), (x + du, y), (x, y + dv), (x + du, y + dv).
        let corner = |f: usize| {
            let (q, k) = (f / 4, f % 4);
            let (du, dv) = steps[q];
            let (x, y) = (q as f32 * 0.37 - 2.0, q as f32 * 0.23 - 1.0);
            (x + (k % 2) as f32 * du, y + (k / 2) as f32 * dv)
        };
        let mut batch = Batch::new(n);
        batch.quad_helpers = Some(vec![false; n]);
        batch.set_input(0, (0..n).map(|f| corner(f).0).collect());
        batch.set_input(1, (0..n).map(|f| corner(f).1).collect());
        batch.set_input(2, reference[..n].to_vec());
        let tex = Texture::depth(tw, th, &depths[..(tw * th) as usize]).unwrap();
        let sampler = Sampler { mag, min, wrap_u: wrap, wrap_v: wrap, compare: Some(op), ..Sampler::default() };
        batch.textures[0] = Some(tex.clone());
        batch.samplers[0] = Some(sampler);
        let program = shadercore_isa::assemble("case.sasm", "sample o0, v0, t0, s0\n").unwrap().program;
        let run = run_functional(&program, &batch, &RunConfig::new(lanes).unwrap()).unwrap();
        for (f, &r) in reference[..n].iter().enumerate() {
            // The core's coarse derivatives: the quad's lanes 1 and 2 less its lane 0.
            let (b, (u, v)) = (f / 4 * 4, corner(f));
            let ((u0, v0), (u1, v1), (u2, v2)) = (corner(b), corner(b + 1), corner(b + 2));
            let footprint = shadercore_texture::Footprint { dudx: u1 - u0, dvdx: v1 - v0, dudy: u2 - u0, dvdy: v2 - v0 };
            let lambda = shadercore_texture::lod_from_derivatives(footprint, tw, th);
            let want = shadercore_texture::sample_texture(&tex, &sampler, [u, v, r], lambda).rgba;
            for (k, want) in want.into_iter().enumerate() {
                let got = run.outputs.values[k][f];
                prop_assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "W = {}, fragment {}, channel {}: {:?}, the scalar sampler's {:?}", lanes, f, k, got, want
                );
            }
        }
    }
}
