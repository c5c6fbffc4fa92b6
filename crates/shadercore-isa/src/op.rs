//! The opcode table: the single source of truth for the ISA.
//!
//! Every opcode is one row of [`for_each_op!`]. The [`Opcode`] enum, the
//! mnemonic lookup used by the parser, the operand signatures the parser
//! checks, the disassembler's spelling, and the test that `isa/README.md`
//! documents every opcode are all generated from these rows (the design of
//! wasmtime's Pulley `for_each_op!`).

use serde::{Deserialize, Serialize};

/// Calls `$m!` with every row of the opcode table.
///
/// A row is `(Variant, "mnemonic", [aliases], [operand kinds], class, "summary")`.
/// The operand kinds are [`OperandKind`] variants, in the order they are written.
#[macro_export]
macro_rules! for_each_op {
    ($m:ident) => {
        $m! {
            (Mov,    "mov",    [],          [Dst, Src],                 Alu,  "d = a"),
            (Add,    "add",    [],          [Dst, Src, Src],            Alu,  "d = a + b"),
            (Sub,    "sub",    [],          [Dst, Src, Src],            Alu,  "d = a - b"),
            (Mul,    "mul",    [],          [Dst, Src, Src],            Alu,  "d = a * b"),
            (Madd,   "madd",   ["mad"],     [Dst, Src, Src, Src],       Alu,  "d = a * b + c, rounded after the multiply and after the add (not fused)"),
            (Min,    "min",    [],          [Dst, Src, Src],            Alu,  "d = the smaller of a and b; a NaN operand yields the other"),
            (Max,    "max",    [],          [Dst, Src, Src],            Alu,  "d = the larger of a and b; a NaN operand yields the other"),
            (Clmp,   "clmp",   ["clamp"],   [Dst, Src, Src, Src],       Alu,  "d = min(max(a, b), c); a NaN gives b, like GPU saturate"),
            (Rcp,    "rcp",    [],          [Dst, Src],                 Alu,  "d = 1 / a"),
            (Rsq,    "rsq",    [],          [Dst, Src],                 Alu,  "d = 1 / sqrt(a)"),
            (Sqrt,   "sqrt",   [],          [Dst, Src],                 Alu,  "d = sqrt(a)"),
            (Exp2,   "exp2",   ["exp"],     [Dst, Src],                 Alu,  "d = 2 to the power a"),
            (Log2,   "log2",   ["log"],     [Dst, Src],                 Alu,  "d = the base-2 logarithm of a"),
            (Pow,    "pow",    [],          [Dst, Src, Src],            Alu,  "d = a to the power b, as exp2(b * log2(a)); pow(a, 0) = 1 and pow(1, b) = 1"),
            (Sin,    "sin",    [],          [Dst, Src],                 Alu,  "d = the sine of a (radians)"),
            (Cos,    "cos",    [],          [Dst, Src],                 Alu,  "d = the cosine of a (radians)"),
            (Dp3,    "dp3",    [],          [Dst, Src3, Src3],          Alu,  "d = a.x*b.x + a.y*b.y + a.z*b.z, each source three consecutive registers"),
            (Floor,  "floor",  [],          [Dst, Src],                 Alu,  "d = the largest integer not greater than a"),
            (Fract,  "fract",  ["frc"],     [Dst, Src],                 Alu,  "d = a - floor(a), kept below 1"),
            (Slt,    "slt",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a < b else 0.0"),
            (Sge,    "sge",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a >= b else 0.0"),
            (Sgt,    "sgt",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a > b else 0.0"),
            (Sle,    "sle",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a <= b else 0.0"),
            (Seq,    "seq",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a == b else 0.0"),
            (Sne,    "sne",    [],          [Dst, Src, Src],            Alu,  "d = 1.0 if a != b else 0.0"),
            (Sample, "sample", [],          [Dst4, Coord2, Tex, Sampler], Tex, "d..d+3 = r, g, b, a of texture t filtered by sampler s at (u, v) = (c, c+1); a cube map or a depth comparison also reads c+2"),
            (SampleL, "sample_l", [],       [Dst4, Coord2, Src, Tex, Sampler], Tex, "like sample, at the explicit level of detail b instead of one from derivatives"),
            (SampleB, "sample_b", [],       [Dst4, Coord2, Src, Tex, Sampler], Tex, "like sample, with b added to the level of detail from derivatives"),
            (Ddx,    "ddx",    ["deriv_rtx"], [Dst, Src],               Alu,  "d = a's difference across the lane's 2x2 quad, right pixel minus left (0 without quads)"),
            (Ddy,    "ddy",    ["deriv_rty"], [Dst, Src],               Alu,  "d = a's difference across the lane's 2x2 quad, bottom pixel minus top (0 without quads)"),
            (If,     "if",     [],          [Src],                      Flow, "open a conditional block for the lanes where a is not zero"),
            (Else,   "else",   [],          [],                         Flow, "switch the block to the lanes that did not take the if"),
            (Endif,  "endif",  [],          [],                         Flow, "close the conditional block"),
            (Loop,   "loop",   [],          [],                         Flow, "open a loop; it repeats until every lane has left it"),
            (Break,  "break",  [],          [],                         Flow, "the active lanes leave the innermost loop"),
            (Breakc, "breakc", [],          [Src],                      Flow, "the active lanes where a is not zero leave the innermost loop"),
            (Endloop,"endloop",[],          [],                         Flow, "go back to the loop's start while any lane is still in the loop"),
            (Kill,   "kill",   ["discard"], [],                         Flow, "discard the active lanes' fragments; they stop executing"),
        }
    };
}

/// What an operand position accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperandKind {
    /// A writable register: `r0..r63` or `o0..o7`.
    Dst,
    /// Four consecutive writable registers starting here (the texel's r, g, b, a).
    Dst4,
    /// A readable value: `v`, `r`, `cb0[i]` or an immediate, with `-` and `|x|`.
    Src,
    /// Like [`OperandKind::Src`], but three consecutive registers or constants (x, y, z).
    Src3,
    /// Two consecutive readable registers (`v` or `r`): the texture coordinates u, v.
    Coord2,
    /// A texture `t0..t7`.
    Tex,
    /// A sampler `s0..s7`.
    Sampler,
}

impl OperandKind {
    /// What the operand looks like, for error messages.
    pub fn describe(self) -> &'static str {
        match self {
            OperandKind::Dst => "a destination register (r0..r63 or o0..o7)",
            OperandKind::Dst4 => "a destination register with three more after it (r0..r60 or o0..o4)",
            OperandKind::Src => "a source (v0..v15, r0..r63, cb0[0..255], or an immediate such as l(1.0))",
            OperandKind::Src3 => "a three-component source (v0..v13, r0..r61, cb0[0..253], or an immediate)",
            OperandKind::Coord2 => "a coordinate register pair (v0..v14 or r0..r62)",
            OperandKind::Tex => "a texture (t0..t7)",
            OperandKind::Sampler => "a sampler (s0..s7)",
        }
    }
}

/// Which part of the core executes an opcode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum OpClass {
    /// Arithmetic on the ALU lanes.
    Alu,
    /// A request to the texture unit.
    Tex,
    /// Structured control flow: changes the lane masks and the program counter.
    Flow,
}

macro_rules! define_opcodes {
    ($( ($variant:ident, $mnemonic:literal, [$($alias:literal),*], [$($kind:ident),*], $class:ident, $summary:literal) ),* $(,)?) => {
        /// An opcode of the shadercore ISA.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum Opcode {
            $( #[doc = $summary] $variant, )*
        }

        impl Opcode {
            /// Every opcode, in table order.
            pub const ALL: &'static [Opcode] = &[$(Opcode::$variant),*];

            /// The canonical spelling, as the disassembler writes it.
            pub const fn mnemonic(self) -> &'static str {
                match self { $(Opcode::$variant => $mnemonic,)* }
            }

            /// Other spellings the assembler accepts.
            pub const fn aliases(self) -> &'static [&'static str] {
                match self { $(Opcode::$variant => &[$($alias),*],)* }
            }

            /// The operands, in the order they are written.
            pub const fn operands(self) -> &'static [OperandKind] {
                match self { $(Opcode::$variant => &[$(OperandKind::$kind),*],)* }
            }

            /// Which unit executes it.
            pub const fn class(self) -> OpClass {
                match self { $(Opcode::$variant => OpClass::$class,)* }
            }

            /// One line of semantics, as in the manual.
            pub const fn summary(self) -> &'static str {
                match self { $(Opcode::$variant => $summary,)* }
            }

            /// Looks up a mnemonic or alias (case-insensitive).
            pub fn from_mnemonic(text: &str) -> Option<Opcode> {
                let lower = text.to_ascii_lowercase();
                match lower.as_str() {
                    $( $mnemonic $(| $alias)* => Some(Opcode::$variant), )*
                    _ => None,
                }
            }
        }
    };
}

for_each_op!(define_opcodes);

impl Opcode {
    /// Every spelling the assembler accepts, with the opcode it names.
    pub fn spellings() -> impl Iterator<Item = (&'static str, Opcode)> {
        Opcode::ALL
            .iter()
            .flat_map(|&op| std::iter::once((op.mnemonic(), op)).chain(op.aliases().iter().map(move |&a| (a, op))))
    }

    /// Whether the first operand is written.
    pub fn has_destination(self) -> bool {
        matches!(self.operands().first(), Some(OperandKind::Dst | OperandKind::Dst4))
    }
}

impl std::fmt::Display for Opcode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.mnemonic())
    }
}
