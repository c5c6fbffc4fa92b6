#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Replays every stored fuzz input through the fuzz targets' entry points, on
//! stable and without libFuzzer: the minimised corpus in `fuzz/corpus/<target>/`
//! and the inputs of past findings in `fuzz/regressions/<target>/`. A target
//! panics when one of its oracle properties fails, which fails its test here.

use std::path::{Path, PathBuf};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The files of `fuzz/<kind>/<target>/`, sorted (none if the folder is absent).
fn inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    let dir = fuzz_dir().join(kind).join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else { return Vec::new() };
    let mut files: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).filter(|p| p.is_file()).collect();
    files.sort();
    files
}

fn replay(target: &str, run: fn(&[u8])) {
    let corpus = inputs("corpus", target);
    assert!(!corpus.is_empty(), "fuzz/corpus/{target}/ holds no inputs");
    for path in corpus.iter().chain(&inputs("regressions", target)) {
        let data = std::fs::read(path).unwrap();
        if let Err(e) = std::panic::catch_unwind(|| run(&data)) {
            let message =
                e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!("{}: {}", path.display(), message.unwrap_or_default());
        }
    }
}

#[test]
fn asm() {
    replay("asm", shadercore_fuzz::asm);
}

#[test]
fn batch() {
    replay("batch", shadercore_fuzz::batch);
}

#[test]
fn scene() {
    replay("scene", shadercore_fuzz::scene);
}

#[test]
fn png() {
    replay("png", shadercore_fuzz::png);
}

#[test]
fn pipeline() {
    replay("pipeline", shadercore_fuzz::pipeline);
}
