//! Which ALU writes may fill every lane of their destination, not only the
//! running ones: those whose destination is dead in every lane that is not
//! running there.
//!
//! A lane that is off at an instruction comes back, if ever, where the
//! structure says: a lane that skipped the `then` part of an `if` at the
//! `else` part (or the `endif`), a lane that skipped the `else` part at the
//! `endif`, a lane that left a loop after the `endloop`, and a killed or
//! empty lane never (a killed lane's outputs are still stored, so outputs
//! count as read at the end). If the destination is dead at each of those
//! places for the blocks around the write (every path from there writes it
//! before it reads it), no lane that is off can ever see what the write put
//! there, so the executor may store the whole vector instead of blending it
//! into the old values. Registers another lane reads (the sources of `ddx`
//! and `ddy`, the coordinates a `sample` takes its derivatives from) never
//! qualify: a running lane may read them from a lane that is off.

use crate::flow::Flow;
use crate::op::{OpClass, Opcode};
use crate::program::{Instruction, Reg, RegFile};

/// The writable registers as bits: `r0..r63` at 0..63, `o0..o7` at 64..71.
type Regs = u128;

fn bit(r: Reg) -> Regs {
    match r.file {
        RegFile::Temp => 1 << r.index,
        RegFile::Output => 1 << (64 + r.index as u32),
        RegFile::Input => 0,
    }
}

const OUTPUTS: Regs = 0xff << 64;

/// What an instruction reads, with the third coordinate of a texture access
/// (a cube map or a depth comparison reads it; the binding decides, so it
/// counts as read wherever it exists).
fn reads(instr: &Instruction) -> Regs {
    let mut regs = instr.read_registers();
    if instr.opcode.class() == OpClass::Tex {
        if let Some(&c) = regs.first() {
            if c.index + 2 < c.file.size() {
                regs.push(c.offset(2));
            }
        }
    }
    regs.into_iter().fold(0, |acc, r| acc | bit(r))
}

fn writes(instr: &Instruction) -> Regs {
    instr.written_registers().into_iter().fold(0, |acc, r| acc | bit(r))
}

/// Registers a lane's instruction may read from another lane.
fn read_across_lanes(instructions: &[Instruction]) -> Regs {
    instructions
        .iter()
        .filter(|i| matches!(i.opcode, Opcode::Ddx | Opcode::Ddy) || i.opcode.class() == OpClass::Tex)
        .fold(0, |acc, i| acc | reads(i))
}

/// Where a lane goes after each instruction (pc `instructions.len()` is the end).
fn successors_of<'a>(instructions: &'a [Instruction], flow: &'a Flow) -> impl Fn(usize) -> [usize; 2] + 'a {
    let exit = instructions.len();
    move |pc: usize| -> [usize; 2] {
        let t = flow.target[pc] as usize;
        match instructions[pc].opcode {
            // The lanes that do not take it start at the else part (the
            // instruction after `else`), or at `endif`.
            Opcode::If if instructions[t].opcode == Opcode::Else => [pc + 1, t + 1],
            Opcode::If => [pc + 1, t],
            // Lanes reach `else` only from the then part: on to `endif`.
            Opcode::Else => [t, t],
            Opcode::Endloop => [t + 1, pc + 1],
            Opcode::Break => [t + 1, t + 1],
            Opcode::Breakc => [pc + 1, t + 1],
            Opcode::Kill => [pc + 1, exit],
            _ => [pc + 1, pc + 1],
        }
    }
}

/// Per pc from 0 to `instructions.len()` (the end), the writable registers
/// some path from there reads before writing them (outputs count as read at
/// the end), as bits: `r0..r63` at 0..63, `o0..o7` at 64..71.
pub fn live_registers(instructions: &[Instruction], flow: &Flow) -> Vec<u128> {
    let n = instructions.len();
    let successors = successors_of(instructions, flow);
    let (reads, writes): (Vec<Regs>, Vec<Regs>) = instructions.iter().map(|i| (reads(i), writes(i))).unzip();
    let mut live: Vec<Regs> = vec![0; n + 1];
    live[n] = OUTPUTS;
    let mut changed = true;
    while changed {
        changed = false;
        for pc in (0..n).rev() {
            let out = successors(pc).iter().fold(0, |acc, &s| acc | live[s]);
            let new = reads[pc] | (out & !writes[pc]);
            if new != live[pc] {
                live[pc] = new;
                changed = true;
            }
        }
    }
    live
}

/// The registers of a set of [`live_registers`] or [`read_across`], in
/// order: `r0..r63`, then `o0..o7`.
pub fn registers(set: u128) -> impl Iterator<Item = Reg> {
    let temps = (0..64u8).map(|i| Reg::new(RegFile::Temp, i));
    let outputs = (0..8u8).map(|i| Reg::new(RegFile::Output, i));
    temps.chain(outputs).filter(move |&r| set & bit(r) != 0)
}

/// The writable registers an instruction may read from another lane (the
/// sources of `ddx` and `ddy`, the coordinates of texture accesses), as bits
/// of [`live_registers`].
pub fn read_across(instructions: &[Instruction]) -> u128 {
    read_across_lanes(instructions)
}

/// Per pc, whether the instruction is an ALU write whose destination may be
/// written in every lane (see the module's comment). `flow` is the program's
/// [`crate::flow::analyze`].
pub fn whole_writes(instructions: &[Instruction], flow: &Flow) -> Vec<bool> {
    let n = instructions.len();
    let exit = n;
    let successors = successors_of(instructions, flow);
    let writes: Vec<Regs> = instructions.iter().map(writes).collect();
    // live[pc]: the registers some path from pc reads before writing them.
    let live = live_registers(instructions, flow);
    debug_assert_eq!(live[exit], OUTPUTS);
    let shared = read_across_lanes(instructions);
    // Walking the program in order: per open block, the registers live where
    // the lanes that are off come back, in it and in every block around it
    // (where `if` and `else` send the lanes that skip a part, and past the
    // loop). The end, where killed lanes go, is under them all.
    let mut open: Vec<Regs> = Vec::new();
    let mut whole = vec![false; n];
    for (pc, instr) in instructions.iter().enumerate() {
        let around = open.last().copied().unwrap_or(OUTPUTS);
        match instr.opcode {
            Opcode::If => open.push(around | live[successors(pc)[1]]),
            Opcode::Else => {
                open.pop();
                let around = open.last().copied().unwrap_or(OUTPUTS);
                open.push(around | live[successors(pc)[0]]);
            }
            Opcode::Loop => open.push(around | live[flow.target[pc] as usize + 1]),
            Opcode::Endif | Opcode::Endloop => {
                open.pop();
            }
            _ => {}
        }
        let awaited = open.last().copied().unwrap_or(OUTPUTS);
        let dst = writes[pc];
        whole[pc] = instr.opcode.class() == OpClass::Alu && dst != 0 && dst & (awaited | shared) == 0;
    }
    whole
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{assemble, flow::analyze};

    fn whole(text: &str) -> Vec<bool> {
        let program = match assemble("t.sasm", text) {
            Ok(a) => a.program,
            Err(d) => panic!("{d}"),
        };
        let flow = match analyze(&program.instructions) {
            Ok(f) => f,
            Err(e) => panic!("{e:?}"),
        };
        whole_writes(&program.instructions, &flow)
    }

    #[test]
    fn live_registers_are_those_read_before_written() {
        let program = assemble("t.sasm", "mul r1, v0, l(2.0)\nif v1\n  add r2, r1, l(1.0)\nendif\nmov o0, r2\n")
            .map(|a| a.program)
            .unwrap_or_else(|d| panic!("{d}"));
        let flow = analyze(&program.instructions).unwrap_or_else(|e| panic!("{e:?}"));
        let live = live_registers(&program.instructions, &flow);
        let (r1, r2) = (1u128 << 1, 1u128 << 2);
        // o1..o7 are stored at the end without a write; o0 is written last.
        let others = OUTPUTS & !(1 << 64);
        // r2 is read after endif by the lanes that skipped the then part too.
        assert_eq!(live, [r2 | others, r1 | r2 | others, r1 | others, r2 | others, r2 | others, OUTPUTS]);
        let named: Vec<Reg> = registers(live[2]).collect();
        let mut want = vec![Reg::new(RegFile::Temp, 1)];
        want.extend((1..8).map(|i| Reg::new(RegFile::Output, i)));
        assert_eq!(named, want);
    }

    #[test]
    fn then_part_temporaries_dead_at_the_else_are_whole() {
        let w = whole(
            "slt r0, v0, l(0.5)\n\
             if r0\n\
               mul r1, v0, l(2.0)\n\
               add r2, r1, l(1.0)\n\
             else\n\
               mov r2, l(3.0)\n\
             endif\n\
             mov o0, r2\n",
        );
        // r0 and r1 at the top level or dead; r2 in the then part is written
        // again by the else lanes first; r2 in the else part is read after
        // endif by the then lanes; outputs never.
        assert_eq!(w, [true, false, true, true, false, false, false, false]);
    }

    #[test]
    fn a_value_read_after_the_block_stays_masked() {
        let w = whole("mov r1, l(0.0)\nif v0\n  mov r1, l(1.0)\nendif\nmov o0, r1\n");
        assert_eq!(w, [true, false, false, false, false]);
    }

    #[test]
    fn loops_keep_what_the_lanes_that_left_read_after() {
        let w = whole(
            "mov r0, l(0.0)\n\
             loop\n\
               add r0, r0, l(1.0)\n\
               mul r3, r0, l(2.0)\n\
               sge r1, r3, v0\n\
               breakc r1\n\
             endloop\n\
             mov o0, r0\n",
        );
        // r0 is read after the loop; r3 and r1 are written before they are read.
        assert_eq!(w, [true, false, false, true, true, false, false, false]);
    }

    #[test]
    fn registers_other_lanes_read_never_qualify() {
        let w = whole("mov r0, v0\nif v1\n  mul r1, v0, l(2.0)\n  ddx r2, r1\n  mov o0, r2\nendif\n");
        assert_eq!(w, [true, false, false, true, false, false]);
        let w = whole("mul r0, v0, l(2.0)\nmov r1, v1\nsample r4, r0, t0, s0\nmov o0, r4\n");
        assert_eq!(w, [false, false, false, false]);
    }

    #[test]
    fn nested_blocks_check_every_place_a_lane_comes_back() {
        // r1 is dead at the inner else but read after the outer endif.
        let w = whole(
            "mov r1, l(0.0)\n\
             if v0\n\
               if v1\n\
                 mov r1, l(1.0)\n\
               else\n\
                 mov r2, l(2.0)\n\
               endif\n\
             endif\n\
             mov o0, r1\n",
        );
        assert_eq!(w, [true, false, false, false, false, true, false, false, false]);
    }
}
