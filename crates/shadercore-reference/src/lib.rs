//! Oracles for testing shadercore, written independently of the code they check.
//!
//! * [`filter`]: nearest and bilinear texture filtering in f64, written as a
//!   tent-filter weighted sum rather than the four-texel lerp of
//!   `shadercore-texture`.
//! * [`shading`]: the lecture's diffuse shader in f64 (glam `DVec3`).
//! * [`interp`]: a scalar interpreter of [`shadercore_isa::Program`] that runs
//!   one fragment at a time, and a group-level SIMT walk over the block
//!   structure that reproduces the counts the vector core reports.

/// The glam version the [`shading`] API uses, for callers without their own.
pub use glam;

pub mod filter;
pub mod footprint;
pub mod interp;
pub mod shading;
