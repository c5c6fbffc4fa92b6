//! The core's integration tests, one module per file, in one test binary (a
//! binary per file linked the crate again for each).
//! `cargo test -p shadercore-core --test integration executor_props::` runs
//! one module.

// Test code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod cube_coordinates;
mod cycle_stretches;
mod derivatives;
mod executor_props;
mod math_props;
mod precision;
mod special_values;
mod timing_theory;

/// With `autotests = false` a file in `tests/` that no `mod` line names is
/// never compiled, so its tests would silently not run.
#[test]
fn every_test_file_is_a_module_of_this_binary() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let main = include_str!("main.rs");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stem = path.file_stem().unwrap().to_str().unwrap().to_owned();
        if path.extension().is_some_and(|e| e == "rs") && stem != "main" {
            assert!(main.contains(&format!("\nmod {stem};\n")), "{} is not declared in tests/main.rs", path.display());
        }
    }
}
