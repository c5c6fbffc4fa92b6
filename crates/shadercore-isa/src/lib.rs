//! The shadercore ISA: the opcode table, the assembled program form, the
//! assembler with its diagnostics, the disassembler and the annotated listing.
//!
//! Every register holds one f32 per lane; an instruction does the same scalar
//! operation on every active lane. The manual is `isa/README.md`.

pub mod asm;
pub mod check;
pub mod diag;
pub mod flow;
pub mod listing;
pub mod live;
pub mod op;
pub mod program;

pub use asm::{assemble, Assembled, SourceMap};
pub use check::{validate, ValidationError};
pub use diag::{Diagnostic, Diagnostics};
pub use flow::Flow;
pub use op::{OpClass, Opcode, OperandKind};
pub use program::*;
