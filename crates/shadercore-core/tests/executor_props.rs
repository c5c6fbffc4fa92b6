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
use shadercore_core::{run_functional, Batch, RunConfig};
use shadercore_isa::{validate, Instruction, Opcode, Operand, OperandKind, Program, Reg, RegFile, Src, SrcBase};
use shadercore_reference::interp::{same_value, Interpreter, DEFAULT_BUDGET};
use shadercore_texture::{Filter, Sampler, Texture, Wrap};

/// Loop counters and their test registers: never the destination of a random instruction.
const COUNTER: u8 = 60;
const COUNTER_TEST: u8 = 56;
const MAX_LOOP_DEPTH: usize = 4;

const ALU_OPS: &[Opcode] = &[
    Opcode::Mov,
    Opcode::Add,
    Opcode::Sub,
    Opcode::Mul,
    Opcode::Madd,
    Opcode::Min,
    Opcode::Max,
    Opcode::Clmp,
    Opcode::Rcp,
    Opcode::Rsq,
    Opcode::Sqrt,
    Opcode::Exp2,
    Opcode::Log2,
    Opcode::Pow,
    Opcode::Dp3,
    Opcode::Floor,
    Opcode::Fract,
    Opcode::Slt,
    Opcode::Sge,
    Opcode::Sgt,
    Opcode::Sle,
    Opcode::Seq,
    Opcode::Sne,
];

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
        8 => prop::sample::select(ALU_OPS).prop_flat_map(instruction).prop_map(Node::Op),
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

fn lower(nodes: &[Node], out: &mut Vec<Instruction>, loop_depth: usize, in_if: bool) {
    for n in nodes {
        match n {
            Node::Op(i) => out.push(i.clone()),
            Node::If(c, t, e) => {
                out.push(Instruction::new(Opcode::If, vec![Operand::Src(*c)]));
                lower(t, out, loop_depth, true);
                if let Some(e) = e {
                    out.push(Instruction::new(Opcode::Else, vec![]));
                    lower(e, out, loop_depth, true);
                }
                out.push(Instruction::new(Opcode::Endif, vec![]));
            }
            Node::Loop { body, .. } if loop_depth >= MAX_LOOP_DEPTH => lower(body, out, loop_depth, in_if),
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
                lower(body, out, loop_depth + 1, in_if);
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

fn program() -> impl Strategy<Value = Program> {
    prop::collection::vec(node(), 1..10).prop_map(|nodes| {
        let mut instructions = Vec::new();
        lower(&nodes, &mut instructions, 0, false);
        Program { name: None, bindings: Vec::new(), instructions }
    })
}

fn texture(width: u32, height: u32) -> impl Strategy<Value = Texture> {
    prop::collection::vec(prop::array::uniform4(-2.0f32..2.0), (width * height) as usize)
        .prop_map(move |t| Texture::new(width, height, t).unwrap())
}

/// A batch: inputs (some registers absent, reading 0), cb0, two textures, four samplers.
fn batch() -> impl Strategy<Value = Batch> {
    (1usize..200).prop_flat_map(|n| {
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
    })
}

/// Runs `program` on the core at `lanes` and compares everything with the interpreter.
#[allow(clippy::needless_range_loop)] // f indexes the core's, the interpreter's and the batch's columns
fn check(program: &Program, batch: &Batch, lanes: usize) -> Result<(), TestCaseError> {
    if let Err(e) = validate(program) {
        return Err(TestCaseError::fail(format!("the generator made an invalid program: {e:?}\n{program}")));
    }
    let run = run_functional(program, batch, &RunConfig::new(lanes).unwrap())
        .map_err(|e| TestCaseError::fail(format!("run failed: {e}\n{program}")))?;
    let interp = Interpreter::new(program).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let scalar = interp.run_batch(batch, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let group = interp.group_run(batch, lanes, DEFAULT_BUDGET).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    prop_assert_eq!(&run.outputs.registers, &program.written_outputs());
    for f in 0..batch.fragments {
        let inputs = shadercore_reference::interp::inputs_of(batch, f);
        prop_assert_eq!(
            run.outputs.killed[f],
            scalar[f].killed,
            "W = {}, fragment {} (inputs {:?}): killed flag\n{}",
            lanes,
            f,
            inputs,
            program
        );
        // Killed fragments keep the outputs they had at the kill, on both
        // sides (stricter than the documented "meaningless", and it catches
        // writes to lanes that should be masked off).
        for (k, &o) in run.outputs.registers.iter().enumerate() {
            let got = run.outputs.values[k][f];
            let want = scalar[f].outputs[o as usize];
            prop_assert!(
                same_value(got, want),
                "W = {}, fragment {} (inputs {:?}): o{} is {:?} ({:#x}) on the core, {:?} ({:#x}) in the interpreter\n{}",
                lanes,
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
        // The interpreter's two walks agree with each other.
        prop_assert_eq!(group.fragments[f].killed, scalar[f].killed);
        for o in 0..8 {
            prop_assert!(
                same_value(group.fragments[f].outputs[o], scalar[f].outputs[o]),
                "group walk vs scalar o{}",
                o
            );
        }
    }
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

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn core_matches_the_scalar_interpreter(program in program(), batch in batch(), lanes in 8usize..=64) {
        check(&program, &batch, lanes)?;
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
