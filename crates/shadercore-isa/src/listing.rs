//! The annotated listing that `shadercore asm` prints: each instruction with
//! its index and source line, its nesting, and what its operands are bound to.

use crate::asm::Assembled;
use crate::op::{OpClass, Opcode, OperandKind};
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

fn operand_note(program: &Program, kind: OperandKind, operand: &Operand) -> Option<String> {
    let (bkind, index) = match operand {
        Operand::Dst(r) | Operand::Src(Src { base: SrcBase::Reg(r), .. }) => match r.file {
            RegFile::Input => (BindingKind::In, r.index as u16),
            RegFile::Output => (BindingKind::Out, r.index as u16),
            RegFile::Temp => return None,
        },
        Operand::Src(Src { base: SrcBase::Const(c), .. }) => (BindingKind::Const, *c as u16),
        Operand::Src(_) => return None,
        Operand::Tex(t) => (BindingKind::Tex, *t as u16),
        Operand::Sampler(s) => (BindingKind::Sampler, *s as u16),
    };
    let width = match kind {
        OperandKind::Dst4 => 4,
        OperandKind::Src3 => 3,
        OperandKind::Coord2 => 2,
        _ => 1,
    };
    // A multi-register operand covered by one binding is shown as the whole range.
    if width > 1 {
        if let Some(b) = program.binding_for(bkind, index) {
            if b.contains(bkind, index + width - 1) {
                let last = match operand {
                    Operand::Src(Src { base: SrcBase::Const(c), .. }) => format!("cb0[{}]", *c as u16 + width - 1),
                    Operand::Dst(r) | Operand::Src(Src { base: SrcBase::Reg(r), .. }) => {
                        format!("{}{}", r.file.prefix(), r.index as u16 + width - 1)
                    }
                    _ => return None,
                };
                let name = if b.first == index && b.count == width {
                    b.name.clone()
                } else {
                    format!("{}[{}..{}]", b.name, index - b.first, index - b.first + width - 1)
                };
                return Some(format!("{}..{last}={name}", operand_base(operand)));
            }
        }
    }
    Some(format!("{operand}={}", bound_name(program, bkind, index)?))
}

/// The operand without modifiers.
fn operand_base(operand: &Operand) -> String {
    match operand {
        Operand::Src(s) => Src { base: s.base, negate: false, abs: false }.to_string(),
        other => other.to_string(),
    }
}

/// Renders the listing of an assembled program.
pub fn listing(assembled: &Assembled) -> String {
    let program = &assembled.program;
    let mut out = String::new();
    let name = program.name.as_deref().unwrap_or("program");
    let alu = program.instructions.iter().filter(|i| i.opcode.class() == OpClass::Alu).count();
    let tex = program.instructions.iter().filter(|i| i.opcode.class() == OpClass::Tex).count();
    let flow = program.instructions.len() - alu - tex;
    let _ = writeln!(
        out,
        "<{name}> from {}: {} instructions ({alu} alu, {tex} texture, {flow} control), {} temporaries, {} constants",
        assembled.file,
        program.instructions.len(),
        program.temp_registers(),
        program.constants_used()
    );
    let list = |regs: Vec<u8>, p: char| regs.iter().map(|i| format!("{p}{i}")).collect::<Vec<_>>().join(" ");
    let _ = writeln!(
        out,
        "  reads  {}",
        if program.read_inputs().is_empty() { "-".into() } else { list(program.read_inputs(), 'v') }
    );
    let _ = writeln!(
        out,
        "  writes {}",
        if program.written_outputs().is_empty() { "-".into() } else { list(program.written_outputs(), 'o') }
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
            .opcode
            .operands()
            .iter()
            .zip(&instr.operands)
            .filter_map(|(k, o)| operand_note(program, *k, o))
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
