//! The ISA crate's integration tests, one module per file, in one test binary (one link of the
//! workspace instead of one per file). `cargo test -p shadercore-isa --test
//! integration asm_props::` runs one module.

// Test code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod asm_props;
mod asm_snapshots;
mod manual;
