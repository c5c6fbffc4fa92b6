//! Snapshot tests of the assembler's diagnostics and listings (insta):
//! every `asm_errors/*.sasm` must fail with the pinned messages, and every
//! `asm_listings/*.sasm` must assemble to the pinned listing and round-trip.

use shadercore_isa::{assemble, listing::listing};
use std::fs;
use std::path::Path;

/// Runs `check` on every `*.sasm` of `dir` (under this file's directory), in
/// name order, with the snapshot named `{test}@{file}` as `insta::glob!`
/// names it. Written out so that insta needs no glob feature, which would
/// build a regex engine into every test build.
fn for_each_sasm(dir: &str, check: impl Fn(&Path)) {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(dir);
    let mut paths: Vec<_> = fs::read_dir(&base)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "sasm"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no .sasm files in {}", base.display());
    for path in &paths {
        let mut settings = insta::Settings::clone_current();
        settings.set_snapshot_suffix(path.file_name().unwrap().to_string_lossy());
        settings.set_input_file(path);
        settings.bind(|| check(path));
    }
}

#[test]
fn error_messages() {
    for_each_sasm("asm_errors", |path| {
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
    for_each_sasm("asm_listings", |path| {
        let source = fs::read_to_string(path).unwrap();
        let name = format!("asm_listings/{}", path.file_name().unwrap().to_string_lossy());
        let assembled = assemble(&name, &source).unwrap_or_else(|d| panic!("{d}"));
        let text = assembled.program.to_string();
        let again = assemble("disassembly", &text).unwrap_or_else(|d| panic!("{d}"));
        assert_eq!(again.program, assembled.program, "disassembly does not round-trip:\n{text}");
        insta::assert_snapshot!(format!("{}\n--- disassembly ---\n{text}", listing(&assembled)));
    });
}
