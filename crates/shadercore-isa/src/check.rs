//! Operand rules, shared by the assembler (which adds spans) and by
//! [`validate`], which checks a program that arrived as JSON.

use crate::flow::{self, Flow, FlowError};
use crate::op::OperandKind;
use crate::program::*;

/// Checks that `operand` fits `kind`; the error says what was expected.
pub fn check_operand(kind: OperandKind, operand: &Operand) -> Result<(), String> {
    let fits_run = |r: Reg, width: u8| -> Result<(), String> {
        if r.index as u16 + width as u16 > r.file.size() as u16 {
            let last = Reg { file: r.file, index: r.file.size() - 1 };
            if width == 1 {
                Err(format!("{r} does not exist: {}", r.file.describe()))
            } else {
                Err(format!(
                    "{r} starts {width} consecutive registers, {r}..{}{}, but the file ends at {last}",
                    r.file.prefix(),
                    r.index as u16 + width as u16 - 1
                ))
            }
        } else {
            Ok(())
        }
    };
    match (kind, operand) {
        (OperandKind::Dst | OperandKind::Dst4, Operand::Dst(r)) => {
            if r.file == RegFile::Input {
                return Err(format!("{r} is a read-only input: write to r0..r63 or o0..o7"));
            }
            fits_run(*r, if kind == OperandKind::Dst4 { 4 } else { 1 })
        }
        (OperandKind::Src | OperandKind::Src3, Operand::Src(s)) => {
            let width = if kind == OperandKind::Src3 { 3 } else { 1 };
            match s.base {
                SrcBase::Reg(r) if r.file == RegFile::Output => {
                    Err(format!("{r} is a write-only output: read v, r, cb0[i] or an immediate"))
                }
                SrcBase::Reg(r) => fits_run(r, width),
                SrcBase::Const(c) if c as u16 + width as u16 > CONSTANTS => Err(format!(
                    "cb0[{c}] starts {width} consecutive constants, but cb0 ends at cb0[{}]",
                    CONSTANTS - 1
                )),
                SrcBase::Imm(_) if s.negate || s.abs => {
                    Err("modifiers on an immediate must be folded into its value".to_string())
                }
                _ => Ok(()),
            }
        }
        (OperandKind::Coord2, Operand::Src(s)) => match s.base {
            SrcBase::Reg(r) if r.file != RegFile::Output && !s.negate && !s.abs => fits_run(r, 2),
            _ => Err(format!("expected {}, found {s}", kind.describe())),
        },
        (OperandKind::Tex, Operand::Tex(t)) if *t < TEXTURES => Ok(()),
        (OperandKind::Sampler, Operand::Sampler(s)) if *s < SAMPLERS => Ok(()),
        (kind, found) => Err(format!("expected {}, found {found}", kind.describe())),
    }
}

/// Why a program is not well formed, without source positions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ValidationError {
    /// The instruction's index, or `None` for the program as a whole.
    pub pc: Option<usize>,
    pub message: String,
}

impl std::fmt::Display for ValidationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.pc {
            Some(pc) => write!(f, "instructions[{pc}]: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// Describes a flow error in words, for both the assembler and [`validate`].
pub fn describe_flow_error(e: &FlowError, program: &[Instruction]) -> (usize, String) {
    let name = |pc: usize| program[pc].opcode.mnemonic();
    match *e {
        FlowError::Unclosed { open } => (
            open,
            format!(
                "this '{}' is never closed: expected '{}'",
                name(open),
                if name(open) == "loop" { "endloop" } else { "endif" }
            ),
        ),
        FlowError::Unopened { close } => (close, format!("'{}' without a matching opener", name(close))),
        FlowError::Mismatched { open, close } => {
            (close, format!("'{}' cannot close the '{}' at instruction {open}", name(close), name(open)))
        }
        FlowError::DuplicateElse { open, at } => (at, format!("second 'else' for the 'if' at instruction {open}")),
        FlowError::BreakOutsideLoop { at } => (at, format!("'{}' outside any loop", name(at))),
        FlowError::TooDeep { at } => (at, format!("blocks nest deeper than {MAX_NESTING} levels")),
    }
}

/// Checks a program from any source: operand kinds and ranges, block nesting, limits.
pub fn validate(program: &Program) -> Result<Flow, Vec<ValidationError>> {
    let mut errors = Vec::new();
    if program.instructions.len() > MAX_INSTRUCTIONS {
        errors.push(ValidationError {
            pc: None,
            message: format!("{} instructions, more than the limit of {MAX_INSTRUCTIONS}", program.instructions.len()),
        });
        return Err(errors);
    }
    for (pc, instr) in program.instructions.iter().enumerate() {
        let kinds = instr.opcode.operands();
        if kinds.len() != instr.operands.len() {
            errors.push(ValidationError {
                pc: Some(pc),
                message: format!("'{}' takes {} operands, found {}", instr.opcode, kinds.len(), instr.operands.len()),
            });
            continue;
        }
        for (i, (kind, operand)) in kinds.iter().zip(&instr.operands).enumerate() {
            if let Err(message) = check_operand(*kind, operand) {
                errors.push(ValidationError { pc: Some(pc), message: format!("operand {}: {message}", i + 1) });
            }
        }
    }
    for b in &program.bindings {
        if b.count == 0 || b.first as u32 + b.count as u32 > b.kind.file_size() as u32 {
            errors.push(ValidationError {
                pc: None,
                message: format!("binding '{}' covers registers that do not exist", b.name),
            });
        }
    }
    match flow::analyze(&program.instructions) {
        Ok(flow) if errors.is_empty() => Ok(flow),
        Ok(_) => Err(errors),
        Err(flow_errors) => {
            for e in &flow_errors {
                let (pc, message) = describe_flow_error(e, &program.instructions);
                errors.push(ValidationError { pc: Some(pc), message });
            }
            Err(errors)
        }
    }
}
