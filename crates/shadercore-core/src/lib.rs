//! The simulated shader core.
//!
//! A program ([`shadercore_isa::Program`]) is compiled into a [`Kernel`] whose
//! operands are slots of a structure-of-arrays register file; a [`Context`]
//! holds one group of W fragments and steps through the kernel under lane
//! masks, each instruction running across all lanes as `wide` vectors.
//! [`run_functional`] runs every group to completion and reports exact counts.
//! The core knows nothing of files or the command line.

pub mod batch;
pub mod cycle;
pub mod exec;
pub mod fidelity;
pub mod kernel;
mod pack;
pub use shadercore_math as math;
pub mod run;
pub mod stats;

pub use batch::Batch;
pub use cycle::{
    run_cycle, run_cycle_program, CycleConfig, CycleResult, CycleStats, Scheduler, StallReason, TexturePolicy,
};
pub use exec::{Context, Env, ExecError, Issue};
pub use kernel::Kernel;
pub use run::{run_functional, run_kernel, run_kernel_into, Outputs, Precision, RunConfig, RunError, RunResult, LANES};
pub use stats::{Counts, Stats};
