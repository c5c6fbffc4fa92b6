//! Oracles for testing shadercore, written independently of the code they check.
//!
//! * [`filter`]: nearest and bilinear texture filtering in f64, written as a
//!   tent-filter weighted sum rather than the four-texel lerp of
//!   `shadercore-texture`.
//! * [`mip`]: mip chains (every level straight from the base, as separable
//!   f64 weights), LOD from quad derivatives, bias and clamps, and the
//!   nearest-mip and linear-mip level choice.
//! * [`texture`]: the texture unit's whole `sample` in f64 (wrap modes per
//!   axis incl. mirrored repeat, mip levels, cube faces, depth comparison),
//!   with the candidate results f32 rounding may legitimately pick.
//! * [`shading`]: the lecture's diffuse shader in f64 (glam `DVec3`).
//! * [`peer`]: the Mesa peer benchmark's seven shaders in f64 (bench.c's `ref_pixel`).
//! * [`interp`]: a scalar interpreter of [`shadercore_isa::Program`] that runs
//!   one fragment at a time, and a group-level SIMT walk over the block
//!   structure that reproduces the counts the vector core reports.

/// The glam version the [`shading`] API uses, for callers without their own.
pub use glam;

pub mod filter;
pub mod footprint;
pub mod interp;
pub mod lighting;
pub mod mip;
pub mod peer;
pub mod scenes;
pub mod shading;
pub mod texture;
