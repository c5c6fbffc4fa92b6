//! The core's integration tests, one module per file, in one test binary (a
//! binary per file linked the crate again for each).
//! `cargo test -p shadercore-core --test integration executor_props::` runs
//! one module. That every file here is one of its modules is checked by the
//! CLI's tests (`every_test_file_is_a_module_of_its_package_s_binary`).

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
