//! The CLI's integration tests, one module per file, in one test binary: a
//! binary per file linked the whole workspace again for each (CI's build
//! time). `cargo test --test integration cli::` runs one module.

mod common;

mod cli;
mod determinism;
mod diffuse_reference;
mod durability;
mod errors;
mod modes;
mod peer;
mod render;
mod scenes;
mod screen;
mod stability;
mod sweep;
mod textures;
mod trace;
