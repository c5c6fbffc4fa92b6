//! Snapshot tests of the assembler's diagnostics and listings (insta):
//! every `asm_errors/*.sasm` must fail with the pinned messages, and every
//! `asm_listings/*.sasm` must assemble to the pinned listing and round-trip.

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use shadercore_isa::{assemble, listing::listing};
use std::fs;

#[test]
fn error_messages() {
    insta::glob!("asm_errors/*.sasm", |path| {
        let source = fs::read_to_string(path).unwrap();
        let name = format!("asm_errors/{}", path.file_name().unwrap().to_string_lossy());
        let diagnostics = match assemble(&name, &source) {
            Ok(_) => panic!("{name} assembled, but it is in asm_errors/"),
            Err(d) => d,
        };
        insta::assert_snapshot!(diagnostics.to_string());
    });
}

#[test]
fn listings_and_round_trip() {
    insta::glob!("asm_listings/*.sasm", |path| {
        let source = fs::read_to_string(path).unwrap();
        let name = format!("asm_listings/{}", path.file_name().unwrap().to_string_lossy());
        let assembled = assemble(&name, &source).unwrap_or_else(|d| panic!("{d}"));
        let text = assembled.program.to_string();
        let again = assemble("disassembly", &text).unwrap_or_else(|d| panic!("{d}"));
        assert_eq!(again.program, assembled.program, "disassembly does not round-trip:\n{text}");
        insta::assert_snapshot!(format!("{}\n--- disassembly ---\n{text}", listing(&assembled)));
    });
}
