//! The whole pipeline on generated valid programs and batches, differentially.
//!
//! From the bytes, [`crate::gen`] builds a program, a batch (a list of
//! fragments, an image or a quad list), a lane count W, a precision, an
//! instruction budget and a cycle-model configuration. Then:
//!
//! 1. the functional run and the cycle-level run agree: both fail with the
//!    same error (for the budget: both stop on it; which group is first may
//!    differ, as the cycle model interleaves groups), or both succeed with
//!    bit-identical outputs, killed flags and exact counts;
//! 2. on a list of fragments, the functional run agrees with the scalar
//!    interpreter of `shadercore-reference` (`interp.rs`), which runs each
//!    fragment alone with sequential control flow (no masks, no vectors) and
//!    recomputes the counts in a separate group-level walk: every output
//!    lane by lane (bit for bit; any NaN equals any NaN, as the executor
//!    property tests and the ISA manual leave NaN payloads unspecified), the
//!    killed flags, and every count; when the core stops on the budget, the
//!    group-level walk does too;
//! 3. the outputs do not depend on W: the runs at 8 and at 64 lanes give
//!    bit-identical outputs (a NaN is stored as the canonical NaN), unless
//!    one of them stops on the budget, which counts issues per group and so
//!    does depend on W.

use crate::gen;
use arbitrary::Unstructured;
use shadercore_core::cycle::{run_cycle_program, CycleConfig, NoObserver};
use shadercore_core::run::prepare_textures;
use shadercore_core::{run_functional, Batch, ExecError, Kernel, Outputs, RunConfig, RunError};
use shadercore_isa::{validate, Program};
use shadercore_reference::interp::{same_value, InterpError, Interpreter};
use shadercore_scene::screen::{render_screen, render_screen_cycle, Screen};

/// One generated case.
#[derive(Debug)]
pub struct Case {
    pub program: Program,
    pub batch: Batch,
    pub shape: gen::Shape,
    pub run: RunConfig,
    pub cycle: CycleConfig,
    /// For [`gen::Shape::Screen`]: the triangles (`batch` holds their uniforms).
    pub screen: Option<Screen>,
}

impl Case {
    pub fn generate(u: &mut Unstructured) -> arbitrary::Result<Case> {
        let program = gen::program(u)?;
        let (batch, shape) = gen::batch(u)?;
        let lanes = gen::lanes(u, shape)?;
        let run = RunConfig { lanes, max_issues: u.int_in_range(16u64..=3000)?, precision: gen::precision(u)? };
        let cycle = gen::cycle_config(u)?;
        let screen = match shape {
            gen::Shape::Screen => Some(gen::screen(u, batch.clone())?),
            _ => None,
        };
        Ok(Case { program, batch, shape, run, cycle, screen })
    }
}

/// The pipeline target: see the module documentation.
pub fn pipeline(data: &[u8]) {
    let mut u = Unstructured::new(data);
    if let Ok(case) = Case::generate(&mut u) {
        check(&case);
    }
}

/// Which comparisons a case reached (for the test that the generator reaches them all).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reached {
    /// Both modes finished and were compared.
    pub modes_compared: bool,
    /// Both modes stopped on the budget.
    pub budget: bool,
    /// Both modes refused the binding in the same words.
    pub refused: bool,
    /// Outputs and counts were compared with the scalar interpreter.
    pub interpreter: bool,
    /// Outputs at 8 and 64 lanes were compared.
    pub widths: bool,
    /// A screen was rendered in both modes, on a thread pool and at 8 and 64 lanes, and compared.
    pub screen: bool,
}

fn is_budget(e: &RunError) -> bool {
    matches!(e, RunError::Exec(ExecError::Budget { .. }))
}

/// Outputs equal bit for bit (NaN payloads included: outputs store the canonical NaN).
fn same_bits(a: &Outputs, b: &Outputs) -> bool {
    a.registers == b.registers
        && a.killed == b.killed
        && a.values.len() == b.values.len()
        && a.values
            .iter()
            .zip(&b.values)
            .all(|(x, y)| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()))
}

/// Checks every property of one case; panics with the case on a violation.
pub fn check(case: &Case) -> Reached {
    let mut reached = Reached::default();
    let Case { program, batch, shape, run, cycle, screen } = case;
    if let Err(e) = validate(program) {
        panic!("the generator made an invalid program: {e:?}\n{program}");
    }
    if let Some(screen) = screen {
        reached.screen = check_screen(program, screen, run, cycle);
        return reached;
    }
    let what = || format!("{shape:?} of {} fragments, {run:?}, {cycle:?}\n{program}", batch.fragments);
    let functional = run_functional(program, batch, run);
    let cycled = run_cycle_program(program, batch, run, cycle);

    // 1. Functional and cycle-level runs agree.
    match (&functional, &cycled) {
        (Ok(f), Ok(c)) => {
            assert!(same_bits(&f.outputs, &c.outputs), "functional and cycle outputs differ: {}", what());
            assert_eq!(f.stats, c.stats, "functional and cycle counts differ: {}", what());
            reached.modes_compared = true;
        }
        (Err(a), Err(b)) if is_budget(a) && is_budget(b) => reached.budget = true,
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string(), "different errors: {}", what());
            reached.refused = true;
        }
        (f, c) => {
            panic!("one mode failed: functional {:?}, cycle {:?}: {}", f.as_ref().err(), c.as_ref().err(), what())
        }
    }

    // 2. The scalar interpreter, lane by lane, on lists of fragments.
    if *shape == gen::Shape::List {
        let interp = Interpreter::with_precision(program, run.precision)
            .unwrap_or_else(|e| panic!("the interpreter rejects a valid program: {e}: {}", what()));
        match &functional {
            Ok(f) => {
                let group = interp
                    .group_run(batch, run.lanes, run.max_issues)
                    .unwrap_or_else(|e| panic!("the core finished, the group walk did not: {e}: {}", what()));
                let diff = group.diff_stats(&f.stats);
                assert!(diff.is_empty(), "counts differ from the interpreter's: {diff:#?}: {}", what());
                // A fragment executes at most what its group issued.
                let scalar = interp
                    .run_batch(batch, run.max_issues)
                    .unwrap_or_else(|e| panic!("the core finished, a fragment did not: {e}: {}", what()));
                for (fr, want) in scalar.iter().enumerate() {
                    assert_eq!(f.outputs.killed[fr], want.killed, "fragment {fr}: killed flag: {}", what());
                    assert_eq!(group.fragments[fr].killed, want.killed, "fragment {fr}: group walk's killed flag");
                    for (k, &o) in f.outputs.registers.iter().enumerate() {
                        let (got, exp) = (f.outputs.values[k][fr], want.outputs[o as usize]);
                        assert!(
                            same_value(got, exp),
                            "fragment {fr}: o{o} is {got:?} ({:#x}) on the core, {exp:?} ({:#x}) in the interpreter: {}",
                            got.to_bits(),
                            exp.to_bits(),
                            what()
                        );
                    }
                }
                reached.interpreter = true;
            }
            Err(e) if is_budget(e) => {
                let group = interp.group_run(batch, run.lanes, run.max_issues);
                assert!(
                    matches!(group, Err(InterpError::Budget { .. })),
                    "the core stopped on the budget, the group walk gave {:?}: {}",
                    group.map(|g| g.counts),
                    what()
                );
            }
            // Binding errors (a cube map with a comparison sampler): the interpreter does not check these.
            Err(_) => {}
        }
    }

    // 3. The outputs do not depend on W.
    if functional.is_ok() {
        let at = |lanes| run_functional(program, batch, &RunConfig { lanes, ..*run });
        if let (Ok(a), Ok(b)) = (at(8), at(64)) {
            // Any NaN equals any NaN here: the 8- and 64-lane executors are
            // different machine code, and the compiler may commute the
            // operands of a multiply or an add, which picks the other NaN's
            // payload (the ISA leaves NaN payloads unspecified).
            assert!(same_bits(&a.outputs, &b.outputs), "outputs at 8 and 64 lanes differ: {}", what());
            reached.widths = true;
        }
    }
    reached
}

/// One pool thread: the banded render's parallel path (bands handed out by
/// rayon, results gathered in order) on a fuzzer that keeps to one core.
fn pool() -> &'static rayon::ThreadPool {
    static POOL: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a thread pool"))
}

/// A screen render: functional on the current thread, functional on a thread
/// pool and streamed into the cycle-level core give bit-identical pixels and
/// equal counts (or the same error; for the budget: all stop on it), and the
/// pixels do not depend on W (8 and 64 lanes). Whether the comparisons ran.
fn check_screen(program: &Program, screen: &Screen, run: &RunConfig, cycle: &CycleConfig) -> bool {
    let what = || {
        format!(
            "screen {}x{}, positions {:?}, triangles {:?}, inputs {:?}, {run:?}, {cycle:?}\n{program}",
            screen.width, screen.height, screen.positions, screen.triangles, screen.inputs
        )
    };
    let kernel = Kernel::compile(program, &screen.uniforms)
        .unwrap_or_else(|e| panic!("a valid program does not compile: {e:?}: {}", what()));
    let prepared = match prepare_textures(&kernel, &screen.uniforms) {
        Ok(p) => p,
        // Binding errors (a cube map with a comparison sampler).
        Err(_) => return false,
    };
    let functional = render_screen(&kernel, screen, &prepared, run, None);
    let pooled = render_screen(&kernel, screen, &prepared, run, Some(pool()));
    let cycled = render_screen_cycle(&kernel, screen, &prepared, run, cycle, &mut NoObserver);
    match (&functional, &pooled, &cycled) {
        (Ok(f), Ok(p), Ok(c)) => {
            assert!(f.pixels == p.pixels, "pixels differ on a thread pool: {}", what());
            assert_eq!(f.stats, p.stats, "counts differ on a thread pool: {}", what());
            assert!(f.pixels == c.pixels, "functional and cycle pixels differ: {}", what());
            assert_eq!(f.stats, c.stats, "functional and cycle counts differ: {}", what());
        }
        (Err(a), Err(b), Err(c)) if is_budget(a) && is_budget(b) && is_budget(c) => return false,
        (Err(a), Err(b), Err(c)) => {
            assert_eq!(a.to_string(), b.to_string(), "different errors on a thread pool: {}", what());
            assert_eq!(a.to_string(), c.to_string(), "different errors: {}", what());
            return false;
        }
        (f, p, c) => panic!(
            "one render failed: functional {:?}, pooled {:?}, cycle {:?}: {}",
            f.as_ref().err(),
            p.as_ref().err(),
            c.as_ref().err(),
            what()
        ),
    }
    let at = |lanes| render_screen(&kernel, screen, &prepared, &RunConfig { lanes, ..*run }, None);
    match (at(8), at(64)) {
        (Ok(a), Ok(b)) => {
            assert!(a.pixels == b.pixels, "pixels at 8 and 64 lanes differ: {}", what());
            assert_eq!(a.stats.fragments, b.stats.fragments, "fragments at 8 and 64 lanes differ: {}", what());
            true
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random byte strings reach every comparison, on every batch shape, and
    /// the generated programs use every opcode and hold fused normalizes:
    /// the target tests what it claims.
    #[test]
    fn random_bytes_reach_every_check() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut total = Reached::default();
        let mut shapes = std::collections::BTreeSet::new();
        let mut opcodes = std::collections::BTreeSet::new();
        // Normalizes the core fuses (the generator writes the idiom).
        let mut normalizes = 0;
        for _ in 0..400 {
            let len = 64 + (next() % 700) as usize;
            let data: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            let case = Case::generate(&mut Unstructured::new(&data)).unwrap();
            opcodes.extend(case.program.instructions.iter().map(|i| i.opcode));
            if let Ok(kernel) = Kernel::compile(&case.program, &case.batch) {
                normalizes += kernel.blocks.fused_normalizes();
            }
            shapes.insert(format!("{:?}", case.shape));
            let r = check(&case);
            total.modes_compared |= r.modes_compared;
            total.budget |= r.budget;
            total.refused |= r.refused;
            total.interpreter |= r.interpreter;
            total.widths |= r.widths;
            total.screen |= r.screen;
        }
        let all = Reached {
            modes_compared: true,
            budget: true,
            refused: true,
            interpreter: true,
            widths: true,
            screen: true,
        };
        assert_eq!(total, all);
        assert_eq!(shapes.len(), 4, "{shapes:?}");
        let missing: Vec<_> = shadercore_isa::Opcode::ALL.iter().filter(|o| !opcodes.contains(o)).collect();
        assert!(missing.is_empty(), "never generated: {missing:?}");
        assert!(normalizes > 0, "no fused normalize was generated");
    }
}
