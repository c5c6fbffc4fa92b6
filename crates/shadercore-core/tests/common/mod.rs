//! Shared by executor_props.rs and precision.rs: random well-formed programs
//! (straight-line ALU code, `sample`, nested `if`/`else`, `kill` in ifs, loops
//! that always end) and random batches full of special values, including the
//! f16 and fast-function edges.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use shadercore_core::run::run_kernel_on;
use shadercore_core::{Batch, Kernel, Outputs, RunConfig, Stats};
use shadercore_isa::{Instruction, OpClass, Opcode, Operand, OperandKind, Program, Reg, RegFile, Src, SrcBase};
use shadercore_reference::interp::{inputs_of, same_value, Fragment, GroupRun};
use shadercore_texture::{Filter, Sampler, Texture, Wrap};

/// Loop counters and their test registers: never the destination of a random instruction.
const COUNTER: u8 = 60;
const COUNTER_TEST: u8 = 56;
const MAX_LOOP_DEPTH: usize = 4;

/// The ISA table's ALU opcodes but the derivatives, which are 0 without quads
/// (the tests that want them ask for them with [`straight_program_with`]).
fn alu_ops() -> Vec<Opcode> {
    let derivative = |o: &Opcode| matches!(o, Opcode::Ddx | Opcode::Ddy);
    Opcode::ALL.iter().copied().filter(|o| o.class() == OpClass::Alu && !derivative(o)).collect()
}

/// Values that exercise the edge cases of every opcode.
fn special_f32() -> impl Strategy<Value = f32> {
    let special = prop::sample::select(vec![
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        0.5,
        -0.5,
        2.0,
        3.0,
        0.25,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        f32::from_bits(0x7fc0_1234),
        f32::MIN_POSITIVE,
        f32::from_bits(1),
        f32::MAX,
        f32::MIN,
        128.0,
        -150.0,
        1e-20,
        1e20,
        0.999_999_94,
        // f16 edges: the largest f16, the overflow threshold and just below
        // it, underflow to 0, the smallest denormal and the halfway ties.
        65_504.0,
        65_520.0,
        65_519.996,
        -65_520.0,
        1e-8,
        5.960_464_5e-8,
        2.980_232_2e-8,
        8.940_697e-8,
        6.103_515_6e-5,
        1.000_1,
        2049.0,
        // fast-function edges: where rcp overflows, the rescaling thresholds.
        f32::from_bits(0x0020_0000),
        5.877_472e-39,
        8.507_059e37,
        1.701_412e38,
        1.844_674_4e19,
        5.421_011e-20,
    ]);
    prop_oneof![
        4 => special,
        3 => -4.0f32..4.0,
        1 => any::<u32>().prop_map(f32::from_bits),
    ]
}

fn reg(file: RegFile, index: u8) -> Reg {
    Reg::new(file, index)
}

/// A readable register, biased towards the few that the program writes and reads most.
fn read_reg(width: u8) -> impl Strategy<Value = Reg> {
    let top_v = 16 - width + 1;
    let top_r = 64 - width + 1;
    prop_oneof![
        3 => (0u8..6).prop_map(|i| reg(RegFile::Input, i)),
        4 => (0u8..8).prop_map(|i| reg(RegFile::Temp, i)),
        1 => (0..top_v).prop_map(|i| reg(RegFile::Input, i)),
        1 => (0..top_r).prop_map(|i| reg(RegFile::Temp, i)),
    ]
}

fn src(width: u8) -> impl Strategy<Value = Src> {
    prop_oneof![
        5 => (read_reg(width), any::<bool>(), any::<bool>())
            .prop_map(|(r, negate, abs)| Src { base: SrcBase::Reg(r), negate, abs }),
        // cb0 holds 0..6 entries: indices up to 9 also read past its end.
        1 => (0u8..10, any::<bool>(), any::<bool>())
            .prop_map(|(c, negate, abs)| Src { base: SrcBase::Const(c), negate, abs }),
        2 => special_f32().prop_map(Src::imm),
    ]
}

fn dst() -> impl Strategy<Value = Reg> {
    prop_oneof![
        4 => (0u8..8).prop_map(|i| reg(RegFile::Temp, i)),
        1 => (0u8..COUNTER_TEST).prop_map(|i| reg(RegFile::Temp, i)),
        2 => (0u8..8).prop_map(|i| reg(RegFile::Output, i)),
    ]
}

fn dst4() -> impl Strategy<Value = Reg> {
    prop_oneof![
        3 => (0u8..6).prop_map(|i| reg(RegFile::Temp, i)),
        1 => (0u8..=COUNTER_TEST - 4).prop_map(|i| reg(RegFile::Temp, i)),
        2 => (0u8..=4).prop_map(|i| reg(RegFile::Output, i)),
    ]
}

fn operand(kind: OperandKind) -> BoxedStrategy<Operand> {
    match kind {
        OperandKind::Dst => dst().prop_map(Operand::Dst).boxed(),
        OperandKind::Dst4 => dst4().prop_map(Operand::Dst).boxed(),
        OperandKind::Src => src(1).prop_map(Operand::Src).boxed(),
        OperandKind::Src3 => src(3).prop_map(Operand::Src).boxed(),
        OperandKind::Coord2 => read_reg(2).prop_map(|r| Operand::Src(Src::reg(r))).boxed(),
        OperandKind::Tex => (0u8..2).prop_map(Operand::Tex).boxed(),
        OperandKind::Sampler => (0u8..4).prop_map(Operand::Sampler).boxed(),
    }
}

fn instruction(op: Opcode) -> impl Strategy<Value = Instruction> {
    let operands: Vec<BoxedStrategy<Operand>> = op.operands().iter().map(|&k| operand(k)).collect();
    operands.prop_map(move |ops| Instruction::new(op, ops))
}

/// A program as a tree; lowered by [`lower`].
#[derive(Clone, Debug)]
enum Node {
    Op(Instruction),
    If(Src, Vec<Node>, Option<Vec<Node>>),
    Loop { trips: u8, test_at_end: bool, body: Vec<Node> },
    Breakc(Src),
    Break,
    Kill,
}

fn node() -> impl Strategy<Value = Node> {
    let leaf = prop_oneof![
        8 => prop::sample::select(alu_ops()).prop_flat_map(instruction).prop_map(Node::Op),
        2 => instruction(Opcode::Sample).prop_map(Node::Op),
        1 => src(1).prop_map(Node::Breakc),
        1 => Just(Node::Break),
        1 => Just(Node::Kill),
    ];
    leaf.prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            2 => (src(1), prop::collection::vec(inner.clone(), 0..6), prop::option::of(prop::collection::vec(inner.clone(), 0..6)))
                .prop_map(|(c, t, e)| Node::If(c, t, e)),
            1 => (1u8..=4, any::<bool>(), prop::collection::vec(inner, 0..6))
                .prop_map(|(trips, test_at_end, body)| Node::Loop { trips, test_at_end, body }),
        ]
    })
}

fn imm(x: f32) -> Operand {
    Operand::Src(Src::imm(x))
}

/// `max_loops`: loops nested deeper are lowered as their bodies (0: no loops,
/// and no `break`/`breakc`).
fn lower(nodes: &[Node], out: &mut Vec<Instruction>, loop_depth: usize, max_loops: usize, in_if: bool) {
    for n in nodes {
        match n {
            Node::Op(i) => out.push(i.clone()),
            Node::If(c, t, e) => {
                out.push(Instruction::new(Opcode::If, vec![Operand::Src(*c)]));
                lower(t, out, loop_depth, max_loops, true);
                if let Some(e) = e {
                    out.push(Instruction::new(Opcode::Else, vec![]));
                    lower(e, out, loop_depth, max_loops, true);
                }
                out.push(Instruction::new(Opcode::Endif, vec![]));
            }
            Node::Loop { body, .. } if loop_depth >= max_loops => lower(body, out, loop_depth, max_loops, in_if),
            Node::Loop { trips, test_at_end, body } => {
                let counter = reg(RegFile::Temp, COUNTER + loop_depth as u8);
                let test = reg(RegFile::Temp, COUNTER_TEST + loop_depth as u8);
                let exit_test = [
                    Instruction::new(
                        Opcode::Add,
                        vec![Operand::Dst(counter), Operand::Src(Src::reg(counter)), imm(1.0)],
                    ),
                    Instruction::new(
                        Opcode::Sge,
                        vec![Operand::Dst(test), Operand::Src(Src::reg(counter)), imm(*trips as f32)],
                    ),
                    Instruction::new(Opcode::Breakc, vec![Operand::Src(Src::reg(test))]),
                ];
                out.push(Instruction::new(Opcode::Mov, vec![Operand::Dst(counter), imm(0.0)]));
                out.push(Instruction::new(Opcode::Loop, vec![]));
                if !test_at_end {
                    out.extend(exit_test.iter().cloned());
                }
                lower(body, out, loop_depth + 1, max_loops, in_if);
                if *test_at_end {
                    out.extend(exit_test.iter().cloned());
                }
                out.push(Instruction::new(Opcode::Endloop, vec![]));
            }
            Node::Breakc(c) if loop_depth > 0 => out.push(Instruction::new(Opcode::Breakc, vec![Operand::Src(*c)])),
            Node::Break if loop_depth > 0 => out.push(Instruction::new(Opcode::Break, vec![])),
            Node::Kill if in_if => out.push(Instruction::new(Opcode::Kill, vec![])),
            Node::Breakc(_) | Node::Break | Node::Kill => {}
        }
    }
}

pub fn program() -> impl Strategy<Value = Program> {
    program_with_loops(MAX_LOOP_DEPTH)
}

/// [`program`] without loops: `if`/`else`/`endif` and `kill` besides ALU
/// instructions and `sample`s, which functional runs bundle ([`shadercore_core::Kernel::bundles`]).
pub fn forward_program() -> impl Strategy<Value = Program> {
    program_with_loops(0)
}

fn program_with_loops(max_loops: usize) -> impl Strategy<Value = Program> {
    prop::collection::vec(node(), 1..10).prop_map(move |nodes| {
        let mut instructions = Vec::new();
        lower(&nodes, &mut instructions, 0, max_loops, false);
        Program { name: None, bindings: Vec::new(), instructions }
    })
}

/// A program without control flow or `kill`: ALU instructions and `sample`s.
pub fn straight_program() -> impl Strategy<Value = Program> {
    straight_program_with(&[])
}

/// [`straight_program`] with some instructions of `extra` too (such as the derivatives).
pub fn straight_program_with(extra: &'static [Opcode]) -> impl Strategy<Value = Program> {
    let ops: Vec<Opcode> = alu_ops().into_iter().chain(extra.iter().copied()).collect();
    let op = prop_oneof![
        8 => prop::sample::select(ops).prop_flat_map(instruction),
        2 => instruction(Opcode::Sample),
    ];
    prop::collection::vec(op, 1..40).prop_map(|instructions| Program { name: None, bindings: Vec::new(), instructions })
}

fn texture(width: u32, height: u32) -> impl Strategy<Value = Texture> {
    prop::collection::vec(prop::array::uniform4(-2.0f32..2.0), (width * height) as usize)
        .prop_map(move |t| Texture::new(width, height, t).unwrap())
}

/// A batch: inputs (some registers absent, reading 0), cb0, two textures, four samplers.
pub fn batch() -> impl Strategy<Value = Batch> {
    (1usize..200).prop_flat_map(batch_of)
}

/// [`batch`] as an image of `w × h` fragments, or as a rasterizer's list of
/// quads (every fourth fragment starting a quad, some lanes helpers).
pub fn quad_batch() -> impl Strategy<Value = Batch> {
    prop_oneof![
        (1u32..14, 1u32..14).prop_flat_map(|(w, h)| {
            batch_of((w * h) as usize).prop_map(move |mut b| {
                b.image_size = Some((w, h));
                b
            })
        }),
        (1usize..40).prop_flat_map(|quads| {
            (batch_of(4 * quads), prop::collection::vec(prop::bool::weighted(0.2), 4 * quads)).prop_map(
                |(mut b, helpers)| {
                    b.quad_helpers = Some(helpers);
                    b
                },
            )
        }),
    ]
}

/// Replaces some input columns of each batch `batches` makes with values
/// constant over runs of 4, 8, 16 or 32 fragments (0, -0, 1 or NaN), so
/// that conditions on them are coherent in some groups and not in others:
/// the bundle goes on while some of its groups jump.
pub fn with_blocky_inputs(batches: impl Strategy<Value = Batch>) -> impl Strategy<Value = Batch> {
    let column = (0usize..4, prop::sample::select(vec![4usize, 8, 16, 32]), prop::collection::vec(0u8..4, 1..64));
    (batches, prop::collection::vec(column, 1..4)).prop_map(|(mut b, columns)| {
        for (k, run, values) in columns {
            let value = |f: usize| [0.0, -0.0, 1.0, f32::NAN][values[(f / run) % values.len()] as usize];
            b.set_input(k, (0..b.fragments).map(value).collect());
        }
        b
    })
}

pub fn batch_of(n: usize) -> impl Strategy<Value = Batch> {
    (
        prop::collection::vec(prop::option::weighted(0.8, prop::collection::vec(special_f32(), n)), 16),
        prop::collection::vec(special_f32(), 0..6),
        texture(3, 2),
        prop_oneof![texture(1, 1), texture(5, 4), texture(1, 7)],
    )
        .prop_map(move |(inputs, constants, t0, t1)| {
            let mut b = Batch::new(n);
            for (k, column) in inputs.into_iter().enumerate() {
                if let Some(c) = column {
                    b.set_input(k, c);
                }
            }
            b.constants = constants;
            b.textures[0] = Some(t0);
            b.textures[1] = Some(t1);
            let mut s = 0;
            for filter in [Filter::Bilinear, Filter::Nearest] {
                for wrap in [Wrap::Repeat, Wrap::Clamp] {
                    b.samplers[s] = Some(Sampler::new(filter, wrap));
                    s += 1;
                }
            }
            b
        })
}

/// The core's outputs against the scalar interpreter's, fragment by fragment:
/// the written registers, the killed flags, and every output bit for bit
/// (any NaN equals any NaN). Killed fragments keep the outputs they had at
/// the kill on both sides (stricter than the documented "meaningless", and
/// it catches writes to lanes that should be masked off). Also checks that
/// the interpreter's two walks agree. `label` names the configuration.
pub fn outputs_match_the_interpreter(
    label: &str,
    outputs: &Outputs,
    scalar: &[Fragment],
    group: &GroupRun,
    batch: &Batch,
    program: &Program,
) -> Result<(), TestCaseError> {
    prop_assert_eq!(&outputs.registers, &program.written_outputs());
    for (f, want) in scalar.iter().enumerate() {
        let inputs = inputs_of(batch, f);
        prop_assert_eq!(
            outputs.killed[f],
            want.killed,
            "{}, fragment {} (inputs {:?}): killed flag\n{}",
            label,
            f,
            inputs,
            program
        );
        for (k, &o) in outputs.registers.iter().enumerate() {
            let (got, want) = (outputs.values[k][f], want.outputs[o as usize]);
            prop_assert!(
                same_value(got, want),
                "{}, fragment {} (inputs {:?}): o{} is {:?} ({:#x}) on the core, {:?} ({:#x}) in the interpreter\n{}",
                label,
                f,
                inputs,
                o,
                got,
                got.to_bits(),
                want,
                want.to_bits(),
                program
            );
        }
        prop_assert_eq!(group.fragments[f].killed, want.killed);
        for o in 0..8 {
            prop_assert!(same_value(group.fragments[f].outputs[o], want.outputs[o]), "group walk vs scalar o{}", o);
        }
    }
    Ok(())
}

/// `kernel` run again with every run that has a plan packed wherever that
/// leaves fewer chunks ([`Kernel::pack_every_run`]): its outputs against
/// the scalar interpreter's, and its counts equal to `stats` (the unpacked
/// run's, which the caller holds to the interpreter's walk).
#[allow(clippy::too_many_arguments)]
pub fn packed_run_matches_the_interpreter(
    label: &str,
    kernel: &Kernel,
    batch: &Batch,
    config: &RunConfig,
    stats: &Stats,
    scalar: &[Fragment],
    group: &GroupRun,
    program: &Program,
) -> Result<(), TestCaseError> {
    let mut packing = kernel.clone();
    packing.pack_every_run();
    let packed = run_kernel_on(&packing, batch, config, None)
        .map_err(|e| TestCaseError::fail(format!("{label}, packed: run failed: {e}\n{program}")))?;
    outputs_match_the_interpreter(&format!("{label}, packed"), &packed.outputs, scalar, group, batch, program)?;
    prop_assert!(&packed.stats == stats, "{}: counts of the packed run differ", label);
    Ok(())
}

/// Two runs' outputs are the same: the same registers, the same killed
/// flags, and every value bit for bit (any NaN equals any NaN), reporting the
/// first one that differs. `what` names the two runs.
pub fn same_outputs(what: &str, a: &Outputs, b: &Outputs) -> Result<(), TestCaseError> {
    prop_assert_eq!(&a.registers, &b.registers, "{}: registers", what);
    prop_assert_eq!(&a.killed, &b.killed, "{}: killed flags", what);
    for (k, (x, y)) in a.values.iter().zip(&b.values).enumerate() {
        prop_assert_eq!(x.len(), y.len(), "{}: o{} column lengths", what, a.registers[k]);
        if let Some(f) = x.iter().zip(y).position(|(p, q)| !same_value(*p, *q)) {
            prop_assert!(false, "{}: o{} of fragment {}: {:?} against {:?}", what, a.registers[k], f, x[f], y[f]);
        }
    }
    Ok(())
}
