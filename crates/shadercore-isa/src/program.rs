//! The assembled form of a shader program, and its canonical text (the disassembler).

use crate::op::{Opcode, OperandKind};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Per-fragment inputs `v0..v15` (read-only).
pub const INPUT_REGISTERS: u8 = 16;
/// Temporaries `r0..r63`.
pub const TEMP_REGISTERS: u8 = 64;
/// Outputs `o0..o7` (write-only).
pub const OUTPUT_REGISTERS: u8 = 8;
/// Entries of the constant buffer `cb0[0..255]`.
pub const CONSTANTS: u16 = 256;
/// Textures `t0..t7`.
pub const TEXTURES: u8 = 8;
/// Samplers `s0..s7`.
pub const SAMPLERS: u8 = 8;
/// Structured control flow may nest this deep (ifs and loops together).
pub const MAX_NESTING: usize = 64;
/// A program may hold at most this many instructions.
pub const MAX_INSTRUCTIONS: usize = 65_536;

/// A register file whose registers hold one f32 per lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegFile {
    /// `v`: per-fragment inputs, read-only.
    Input,
    /// `r`: temporaries.
    Temp,
    /// `o`: outputs, write-only.
    Output,
}

impl RegFile {
    /// The register letter.
    pub fn prefix(self) -> char {
        match self {
            RegFile::Input => 'v',
            RegFile::Temp => 'r',
            RegFile::Output => 'o',
        }
    }

    /// How many registers the file has.
    pub fn size(self) -> u8 {
        match self {
            RegFile::Input => INPUT_REGISTERS,
            RegFile::Temp => TEMP_REGISTERS,
            RegFile::Output => OUTPUT_REGISTERS,
        }
    }

    /// Its name, for messages.
    pub fn describe(self) -> &'static str {
        match self {
            RegFile::Input => "inputs are v0..v15",
            RegFile::Temp => "temporaries are r0..r63",
            RegFile::Output => "outputs are o0..o7",
        }
    }
}

/// One register.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Reg {
    pub file: RegFile,
    pub index: u8,
}

impl Reg {
    pub fn new(file: RegFile, index: u8) -> Reg {
        Reg { file, index }
    }

    /// The register `by` places further on in the same file.
    pub fn offset(self, by: u8) -> Reg {
        Reg { file: self.file, index: self.index + by }
    }
}

impl fmt::Display for Reg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}", self.file.prefix(), self.index)
    }
}

/// What a source operand reads.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SrcBase {
    /// A register (`v` or `r`).
    Reg(Reg),
    /// `cb0[i]`: the same value on every lane.
    Const(u8),
    /// An immediate, the same value on every lane. Modifiers are folded into it.
    Imm(f32),
}

impl PartialEq for SrcBase {
    fn eq(&self, other: &SrcBase) -> bool {
        match (self, other) {
            (SrcBase::Reg(a), SrcBase::Reg(b)) => a == b,
            (SrcBase::Const(a), SrcBase::Const(b)) => a == b,
            // Bitwise, so that -0.0 and 0.0 differ and NaN equals itself.
            (SrcBase::Imm(a), SrcBase::Imm(b)) => a.to_bits() == b.to_bits(),
            _ => false,
        }
    }
}
impl Eq for SrcBase {}

/// A source operand with its modifiers: the value read is `-|x|`, `|x|`, `-x` or `x`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Src {
    pub base: SrcBase,
    #[serde(default, skip_serializing_if = "is_false")]
    pub negate: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    pub abs: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Src {
    pub fn reg(reg: Reg) -> Src {
        Src { base: SrcBase::Reg(reg), negate: false, abs: false }
    }
    pub fn imm(value: f32) -> Src {
        Src { base: SrcBase::Imm(value), negate: false, abs: false }
    }
    pub fn constant(index: u8) -> Src {
        Src { base: SrcBase::Const(index), negate: false, abs: false }
    }
}

/// Writes an immediate so that parsing it gives back the same bits.
pub fn format_immediate(value: f32) -> String {
    if value.is_nan() {
        "nan".to_string()
    } else if value.is_infinite() {
        if value > 0.0 {
            "inf".to_string()
        } else {
            "-inf".to_string()
        }
    } else {
        // `{:?}` is the shortest text that round-trips, and always has a `.` or exponent.
        format!("{value:?}")
    }
}

impl fmt::Display for Src {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.negate {
            f.write_str("-")?;
        }
        if self.abs {
            f.write_str("|")?;
        }
        match self.base {
            SrcBase::Reg(r) => write!(f, "{r}")?,
            SrcBase::Const(i) => write!(f, "cb0[{i}]")?,
            SrcBase::Imm(v) => write!(f, "l({})", format_immediate(v))?,
        }
        if self.abs {
            f.write_str("|")?;
        }
        Ok(())
    }
}

/// One operand of an instruction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Operand {
    Dst(Reg),
    Src(Src),
    Tex(u8),
    Sampler(u8),
}

impl fmt::Display for Operand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Operand::Dst(r) => write!(f, "{r}"),
            Operand::Src(s) => write!(f, "{s}"),
            Operand::Tex(t) => write!(f, "t{t}"),
            Operand::Sampler(s) => write!(f, "s{s}"),
        }
    }
}

/// One instruction: an opcode and the operands its signature asks for.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Instruction {
    pub opcode: Opcode,
    pub operands: Vec<Operand>,
}

impl Instruction {
    pub fn new(opcode: Opcode, operands: Vec<Operand>) -> Instruction {
        Instruction { opcode, operands }
    }

    /// The destination register, if the opcode writes one.
    pub fn dst(&self) -> Option<Reg> {
        match self.operands.first() {
            Some(Operand::Dst(r)) if self.opcode.has_destination() => Some(*r),
            _ => None,
        }
    }

    /// The source operands, in order (texture and sampler operands excluded).
    pub fn srcs(&self) -> impl Iterator<Item = &Src> {
        self.operands.iter().filter_map(|o| match o {
            Operand::Src(s) => Some(s),
            _ => None,
        })
    }

    /// Every register this instruction reads, component by component.
    pub fn read_registers(&self) -> Vec<Reg> {
        let mut out = Vec::new();
        for (kind, operand) in self.opcode.operands().iter().zip(&self.operands) {
            let width = match kind {
                OperandKind::Src => 1,
                OperandKind::Src3 => 3,
                OperandKind::Coord2 => 2,
                _ => 0,
            };
            if let Operand::Src(Src { base: SrcBase::Reg(r), .. }) = operand {
                for k in 0..width {
                    out.push(r.offset(k));
                }
            }
        }
        out
    }

    /// Every register this instruction writes.
    pub fn written_registers(&self) -> Vec<Reg> {
        match (self.opcode.operands().first(), self.operands.first()) {
            (Some(OperandKind::Dst), Some(Operand::Dst(r))) => vec![*r],
            (Some(OperandKind::Dst4), Some(Operand::Dst(r))) => (0..4).map(|k| r.offset(k)).collect(),
            _ => Vec::new(),
        }
    }
}

impl fmt::Display for Instruction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.opcode.mnemonic())?;
        for (i, operand) in self.operands.iter().enumerate() {
            f.write_str(if i == 0 { " " } else { ", " })?;
            write!(f, "{operand}")?;
        }
        Ok(())
    }
}

/// What a binding directive names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BindingKind {
    /// `.in v0..v2 normal`
    In,
    /// `.const cb0[0..2] light_dir`
    Const,
    /// `.out o0..o3 color`
    Out,
    /// `.tex t0 albedo`
    Tex,
    /// `.sampler s0 linear`
    Sampler,
}

impl BindingKind {
    pub fn directive(self) -> &'static str {
        match self {
            BindingKind::In => ".in",
            BindingKind::Const => ".const",
            BindingKind::Out => ".out",
            BindingKind::Tex => ".tex",
            BindingKind::Sampler => ".sampler",
        }
    }

    pub fn from_directive(text: &str) -> Option<BindingKind> {
        Some(match text {
            ".in" => BindingKind::In,
            ".const" => BindingKind::Const,
            ".out" => BindingKind::Out,
            ".tex" => BindingKind::Tex,
            ".sampler" => BindingKind::Sampler,
            _ => return None,
        })
    }

    /// How many registers the kind's file has.
    pub fn file_size(self) -> u16 {
        match self {
            BindingKind::In => INPUT_REGISTERS as u16,
            BindingKind::Const => CONSTANTS,
            BindingKind::Out => OUTPUT_REGISTERS as u16,
            BindingKind::Tex => TEXTURES as u16,
            BindingKind::Sampler => SAMPLERS as u16,
        }
    }

    /// The register spelling for index `i`.
    pub fn register_name(self, i: u16) -> String {
        match self {
            BindingKind::In => format!("v{i}"),
            BindingKind::Const => format!("cb0[{i}]"),
            BindingKind::Out => format!("o{i}"),
            BindingKind::Tex => format!("t{i}"),
            BindingKind::Sampler => format!("s{i}"),
        }
    }
}

/// A name given to a register range, for people (listings) and scenes (binding by name).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Binding {
    pub kind: BindingKind,
    pub first: u16,
    pub count: u16,
    pub name: String,
}

impl Binding {
    pub fn contains(&self, kind: BindingKind, index: u16) -> bool {
        self.kind == kind && index >= self.first && index < self.first + self.count
    }
}

impl fmt::Display for Binding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let last = self.first + self.count - 1;
        let range = match self.kind {
            BindingKind::Const if self.count == 1 => format!("cb0[{}]", self.first),
            BindingKind::Const => format!("cb0[{}..{}]", self.first, last),
            _ if self.count == 1 => self.kind.register_name(self.first),
            _ => format!("{}..{}", self.kind.register_name(self.first), self.kind.register_name(last)),
        };
        write!(f, "{} {} {}", self.kind.directive(), range, self.name)
    }
}

/// An assembled shader program.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Program {
    /// From a `<name>:` header line, as in the lecture's listings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default)]
    pub bindings: Vec<Binding>,
    pub instructions: Vec<Instruction>,
}

impl Program {
    /// How many temporaries a context of this program needs: the highest `r` used, plus one.
    pub fn temp_registers(&self) -> u8 {
        self.instructions
            .iter()
            .flat_map(|i| i.read_registers().into_iter().chain(i.written_registers()))
            .filter(|r| r.file == RegFile::Temp)
            .map(|r| r.index + 1)
            .max()
            .unwrap_or(0)
    }

    /// The outputs the program writes, in index order.
    pub fn written_outputs(&self) -> Vec<u8> {
        let mut seen = [false; OUTPUT_REGISTERS as usize];
        for r in self.instructions.iter().flat_map(|i| i.written_registers()) {
            if r.file == RegFile::Output {
                seen[r.index as usize] = true;
            }
        }
        (0..OUTPUT_REGISTERS).filter(|&i| seen[i as usize]).collect()
    }

    /// The inputs the program reads, in index order.
    pub fn read_inputs(&self) -> Vec<u8> {
        let mut seen = [false; INPUT_REGISTERS as usize];
        for r in self.instructions.iter().flat_map(|i| i.read_registers()) {
            if r.file == RegFile::Input {
                seen[r.index as usize] = true;
            }
        }
        (0..INPUT_REGISTERS).filter(|&i| seen[i as usize]).collect()
    }

    /// The (texture, sampler) pairs the program samples, in first-use order.
    pub fn texture_uses(&self) -> Vec<(u8, u8)> {
        let mut out = Vec::new();
        for i in &self.instructions {
            let mut t = None;
            let mut s = None;
            for o in &i.operands {
                match o {
                    Operand::Tex(x) => t = Some(*x),
                    Operand::Sampler(x) => s = Some(*x),
                    _ => {}
                }
            }
            if let (Some(t), Some(s)) = (t, s) {
                if !out.contains(&(t, s)) {
                    out.push((t, s));
                }
            }
        }
        out
    }

    /// The highest constant index the program reads, plus one.
    pub fn constants_used(&self) -> u16 {
        let mut top = 0u16;
        for i in &self.instructions {
            for (kind, o) in i.opcode.operands().iter().zip(&i.operands) {
                if let Operand::Src(Src { base: SrcBase::Const(c), .. }) = o {
                    let width = if *kind == OperandKind::Src3 { 3 } else { 1 };
                    top = top.max(*c as u16 + width);
                }
            }
        }
        top
    }

    /// The binding that names `index` of `kind`, if any.
    pub fn binding_for(&self, kind: BindingKind, index: u16) -> Option<&Binding> {
        self.bindings.iter().find(|b| b.contains(kind, index))
    }
}

/// The disassembler: canonical text that assembles back to the same program.
impl fmt::Display for Program {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(name) = &self.name {
            writeln!(f, "<{name}>:")?;
        }
        for b in &self.bindings {
            writeln!(f, "{b}")?;
        }
        let mut depth = 0usize;
        for instr in &self.instructions {
            if matches!(instr.opcode, Opcode::Else | Opcode::Endif | Opcode::Endloop) {
                depth = depth.saturating_sub(1);
            }
            writeln!(f, "{:width$}{instr}", "", width = depth * 4)?;
            if matches!(instr.opcode, Opcode::If | Opcode::Else | Opcode::Loop) {
                depth += 1;
            }
        }
        Ok(())
    }
}
