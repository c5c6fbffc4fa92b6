//! Structured control flow: matching `if`/`else`/`endif` and `loop`/`endloop`,
//! and where the fetcher goes when no lane is left to run a block.

use crate::op::Opcode;
use crate::program::{Instruction, MAX_NESTING};

/// The jump targets of a well-formed program, indexed by pc.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Flow {
    /// `if`: its `else`, or its `endif` when there is none. `else`: its `endif`.
    /// `loop`: its `endloop`. `endloop`: its `loop`. `break`/`breakc`: the
    /// innermost loop's `endloop`. Other instructions: their own pc.
    pub target: Vec<u32>,
    /// Where to go when, after the instruction at this pc, no lane is active:
    /// the next `else`, `endif` or `endloop` that can make lanes active again,
    /// or the end of the program (`instructions.len()`).
    pub skip: Vec<u32>,
    /// The deepest nesting of blocks.
    pub max_depth: usize,
}

/// Why a program's blocks do not nest.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FlowError {
    /// The block opened at `open` is never closed.
    Unclosed { open: usize },
    /// `close` closes nothing.
    Unopened { close: usize },
    /// `close` is the wrong closer for the block opened at `open`.
    Mismatched { open: usize, close: usize },
    /// A second `else` at `at` for the `if` at `open`.
    DuplicateElse { open: usize, at: usize },
    /// `break` or `breakc` outside any loop.
    BreakOutsideLoop { at: usize },
    /// Blocks nest deeper than [`MAX_NESTING`] at `at`.
    TooDeep { at: usize },
}

#[derive(Clone, Copy)]
struct Open {
    pc: usize,
    opcode: Opcode,
    else_pc: Option<usize>,
}

/// Matches every block of `instructions`, collecting every error.
pub fn analyze(instructions: &[Instruction]) -> Result<Flow, Vec<FlowError>> {
    let n = instructions.len();
    let mut target: Vec<u32> = (0..n as u32).collect();
    let mut errors = Vec::new();
    let mut stack: Vec<Open> = Vec::new();
    let mut max_depth = 0;

    for (pc, instr) in instructions.iter().enumerate() {
        match instr.opcode {
            Opcode::If | Opcode::Loop => {
                stack.push(Open { pc, opcode: instr.opcode, else_pc: None });
                if stack.len() > MAX_NESTING {
                    errors.push(FlowError::TooDeep { at: pc });
                }
                max_depth = max_depth.max(stack.len());
            }
            Opcode::Else => match stack.last_mut() {
                Some(open) if open.opcode == Opcode::If => {
                    if open.else_pc.is_some() {
                        errors.push(FlowError::DuplicateElse { open: open.pc, at: pc });
                    } else {
                        target[open.pc] = pc as u32;
                        open.else_pc = Some(pc);
                    }
                }
                Some(open) => errors.push(FlowError::Mismatched { open: open.pc, close: pc }),
                None => errors.push(FlowError::Unopened { close: pc }),
            },
            Opcode::Endif | Opcode::Endloop => {
                let wants = if instr.opcode == Opcode::Endif { Opcode::If } else { Opcode::Loop };
                match stack.last().copied() {
                    Some(open) if open.opcode == wants => {
                        stack.pop();
                        if wants == Opcode::If {
                            match open.else_pc {
                                Some(e) => target[e] = pc as u32,
                                None => target[open.pc] = pc as u32,
                            }
                        } else {
                            target[open.pc] = pc as u32;
                            target[pc] = open.pc as u32;
                        }
                    }
                    Some(open) => {
                        errors.push(FlowError::Mismatched { open: open.pc, close: pc });
                        // Recover: treat it as closing the open block, so one slip gives one error.
                        stack.pop();
                    }
                    None => errors.push(FlowError::Unopened { close: pc }),
                }
            }
            _ => {}
        }
    }
    for open in stack.drain(..) {
        errors.push(FlowError::Unclosed { open: open.pc });
    }

    // Breaks: the innermost loop's endloop.
    let mut loops: Vec<usize> = Vec::new();
    for (pc, instr) in instructions.iter().enumerate() {
        match instr.opcode {
            Opcode::Loop => loops.push(pc),
            Opcode::Endloop => {
                loops.pop();
            }
            Opcode::Break | Opcode::Breakc => match loops.last() {
                Some(&l) => target[pc] = target[l],
                None => errors.push(FlowError::BreakOutsideLoop { at: pc }),
            },
            _ => {}
        }
    }
    if !errors.is_empty() {
        errors.sort_by_key(error_pc);
        return Err(errors);
    }

    // Skip targets: the marker that ends the innermost enclosing block part.
    let end = n as u32;
    let mut skip = vec![end; n];
    let mut markers: Vec<u32> = Vec::new();
    for (pc, instr) in instructions.iter().enumerate() {
        let enclosing = |m: &Vec<u32>| m.last().copied().unwrap_or(end);
        match instr.opcode {
            Opcode::If => {
                skip[pc] = target[pc];
                markers.push(target[pc]);
            }
            Opcode::Else => {
                markers.pop();
                skip[pc] = target[pc];
                markers.push(target[pc]);
            }
            Opcode::Loop => {
                skip[pc] = target[pc];
                markers.push(target[pc]);
            }
            Opcode::Endif | Opcode::Endloop => {
                markers.pop();
                skip[pc] = enclosing(&markers);
            }
            _ => skip[pc] = enclosing(&markers),
        }
    }
    Ok(Flow { target, skip, max_depth })
}

fn error_pc(e: &FlowError) -> usize {
    match *e {
        FlowError::Unclosed { open } => open,
        FlowError::Unopened { close } => close,
        FlowError::Mismatched { close, .. } => close,
        FlowError::DuplicateElse { at, .. } => at,
        FlowError::BreakOutsideLoop { at } => at,
        FlowError::TooDeep { at } => at,
    }
}
