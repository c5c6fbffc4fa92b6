//! The core's integration tests, one module per file, in one test binary (a
//! binary per file linked the crate again for each).
//! `cargo test -p shadercore-core --test integration executor_props::` runs
//! one module.

mod common;

mod cube_coordinates;
mod cycle_stretches;
mod derivatives;
mod executor_props;
mod math_props;
mod precision;
mod special_values;
mod timing_theory;
