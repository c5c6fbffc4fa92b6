//! The annotated listing that `shadercore asm` prints: each instruction with
//! its index and source line, its nesting, and what its operands are bound to.

use crate::asm::Assembled;
use crate::op::{OpClass, Opcode};
use crate::program::*;
use std::fmt::Write;

/// The name a binding gives one register, such as `normal.y` or `light_dir[1]`.
fn bound_name(program: &Program, kind: BindingKind, index: u16) -> Option<String> {
    let b = program.binding_for(kind, index)?;
    if b.count == 1 {
        return Some(b.name.clone());
    }
    let k = index - b.first;
    Some(if b.count <= 4 {
        format!("{}.{}", b.name, ["x", "y", "z", "w"][k as usize])
    } else {
        format!("{}[{k}]", b.name)
    })
}

fn operand_note(program: &Program, operand: &Operand) -> Option<String> {
    let (kind, index) = match operand {
        Operand::Dst(r)
        | Operand::Src(Src {
            base: SrcBase::Reg(r),
            ..
        }) => match r.file {
            RegFile::Input => (BindingKind::In, r.index as u16),
            RegFile::Output => (BindingKind::Out, r.index as u16),
            RegFile::Temp => return None,
        },
        Operand::Src(Src {
            base: SrcBase::Const(c),
            ..
        }) => (BindingKind::Const, *c as u16),
        Operand::Src(_) => return None,
        Operand::Tex(t) => (BindingKind::Tex, *t as u16),
        Operand::Sampler(s) => (BindingKind::Sampler, *s as u16),
    };
    Some(format!("{operand}={}", bound_name(program, kind, index)?))
}

/// Renders the listing of an assembled program.
pub fn listing(assembled: &Assembled) -> String {
    let program = &assembled.program;
    let mut out = String::new();
    let name = program.name.as_deref().unwrap_or("program");
    let alu = program
        .instructions
        .iter()
        .filter(|i| i.opcode.class() == OpClass::Alu)
        .count();
    let tex = program
        .instructions
        .iter()
        .filter(|i| i.opcode.class() == OpClass::Tex)
        .count();
    let flow = program.instructions.len() - alu - tex;
    let _ = writeln!(
        out,
        "<{name}> from {}: {} instructions ({alu} alu, {tex} texture, {flow} control), {} temporaries, {} constants",
        assembled.file,
        program.instructions.len(),
        program.temp_registers(),
        program.constants_used()
    );
    let list = |regs: Vec<u8>, p: char| {
        regs.iter()
            .map(|i| format!("{p}{i}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(
        out,
        "  reads  {}",
        if program.read_inputs().is_empty() {
            "-".into()
        } else {
            list(program.read_inputs(), 'v')
        }
    );
    let _ = writeln!(
        out,
        "  writes {}",
        if program.written_outputs().is_empty() {
            "-".into()
        } else {
            list(program.written_outputs(), 'o')
        }
    );
    for b in &program.bindings {
        let _ = writeln!(out, "  {b}");
    }
    let _ = writeln!(out, "   pc  line  instruction");
    let mut depth = 0usize;
    for (pc, instr) in program.instructions.iter().enumerate() {
        if matches!(instr.opcode, Opcode::Else | Opcode::Endif | Opcode::Endloop) {
            depth = depth.saturating_sub(1);
        }
        let text = format!("{:w$}{instr}", "", w = depth * 2);
        let notes: Vec<String> = instr
            .operands
            .iter()
            .filter_map(|o| operand_note(program, o))
            .collect();
        let line = assembled.source_map.lines.get(pc).copied().unwrap_or(0);
        if notes.is_empty() {
            let _ = writeln!(out, "{pc:>5}  {line:>4}  {text}");
        } else {
            let _ = writeln!(out, "{pc:>5}  {line:>4}  {text:<36} ; {}", notes.join(", "));
        }
        if matches!(instr.opcode, Opcode::If | Opcode::Else | Opcode::Loop) {
            depth += 1;
        }
    }
    out
}
