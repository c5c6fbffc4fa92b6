//! Functional execution: every group runs to completion, one after another,
//! in one context. Results and counts are exact; no cycles are modelled.

use crate::batch::Batch;
use crate::exec::{Context, Env, ExecError};
use crate::kernel::Kernel;
use crate::stats::{Counts, Stats};
use shadercore_isa::{Program, ValidationError};
use shadercore_texture::Sampler;

/// The ALU lanes a core may have.
pub const LANES: std::ops::RangeInclusive<usize> = 8..=64;
/// The default cap on instructions one group may issue.
pub const DEFAULT_MAX_ISSUES: u64 = 1 << 24;

/// How to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunConfig {
    pub lanes: usize,
    /// Issues one group may make before it is stopped.
    pub max_issues: u64,
}

impl RunConfig {
    pub fn new(lanes: usize) -> Result<RunConfig, RunError> {
        if !LANES.contains(&lanes) {
            return Err(RunError::Lanes(lanes));
        }
        Ok(RunConfig { lanes, max_issues: DEFAULT_MAX_ISSUES })
    }
}

/// Per-fragment results.
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    /// The output registers written, such as `[0, 1, 2, 3]` for o0..o3.
    pub registers: Vec<u8>,
    /// `values[k][f]` is output `registers[k]` of fragment f.
    pub values: Vec<Vec<f32>>,
    /// Fragments discarded by `kill` (their outputs are meaningless).
    pub killed: Vec<bool>,
}

impl Outputs {
    /// The values of output register `o`, if the program writes it.
    pub fn register(&self, o: u8) -> Option<&[f32]> {
        self.registers.iter().position(|&r| r == o).map(|k| self.values[k].as_slice())
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    pub outputs: Outputs,
    pub stats: Stats,
}

/// Why a run could not complete.
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    Lanes(usize),
    Program(Vec<ValidationError>),
    Batch(String),
    /// A timing-model parameter is out of range, or the program does not fit.
    Config(String),
    /// The program samples texture `t` with sampler `s`, and the batch lacks one of them.
    MissingTexture {
        texture: u8,
        sampler: u8,
        missing_sampler: bool,
    },
    Exec(ExecError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Lanes(w) => write!(f, "lanes must be 8..=64, found {w}"),
            RunError::Program(errors) => {
                write!(f, "the program is not valid:")?;
                for e in errors {
                    write!(f, "\n  {e}")?;
                }
                Ok(())
            }
            RunError::Batch(msg) | RunError::Config(msg) => f.write_str(msg),
            RunError::MissingTexture { texture, sampler, missing_sampler: false } => {
                write!(f, "the program samples t{texture} (with s{sampler}), but the batch has no texture t{texture}")
            }
            RunError::MissingTexture { texture, sampler, missing_sampler: true } => {
                write!(f, "the program samples t{texture} with s{sampler}, but the batch has no sampler s{sampler}")
            }
            RunError::Exec(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

/// Binds the batch's textures and samplers, checking that the program has all it samples.
pub fn bind<'a>(kernel: &Kernel, batch: &'a Batch) -> Result<Env<'a>, RunError> {
    for &(t, s) in &kernel.texture_uses {
        if batch.textures[t as usize].is_none() {
            return Err(RunError::MissingTexture { texture: t, sampler: s, missing_sampler: false });
        }
        if batch.samplers[s as usize].is_none() {
            return Err(RunError::MissingTexture { texture: t, sampler: s, missing_sampler: true });
        }
    }
    let mut env = Env { textures: [None; 8], samplers: [Sampler::default(); 8] };
    for i in 0..8 {
        env.textures[i] = batch.textures[i].as_ref();
        env.samplers[i] = batch.samplers[i].unwrap_or_default();
    }
    Ok(env)
}

/// Runs `program` over every fragment of `batch`, W lanes at a time.
pub fn run_functional(program: &Program, batch: &Batch, config: &RunConfig) -> Result<RunResult, RunError> {
    if !LANES.contains(&config.lanes) {
        return Err(RunError::Lanes(config.lanes));
    }
    batch.check().map_err(RunError::Batch)?;
    let kernel = Kernel::compile(program, batch).map_err(RunError::Program)?;
    run_kernel(&kernel, batch, config)
}

/// Runs an already compiled kernel.
pub fn run_kernel(kernel: &Kernel, batch: &Batch, config: &RunConfig) -> Result<RunResult, RunError> {
    let env = bind(kernel, batch)?;
    let lanes = config.lanes;
    let n = batch.fragments;
    let mut outputs = Outputs {
        registers: kernel.outputs.clone(),
        values: vec![vec![0.0; n]; kernel.outputs.len()],
        killed: vec![false; n],
    };
    let mut counts = Counts::new(lanes);
    let mut ctx = Context::new(kernel, lanes, config.max_issues);
    let groups = n.div_ceil(lanes);
    for g in 0..groups {
        let first = g * lanes;
        let count = lanes.min(n - first);
        ctx.load(kernel, batch, g, first, count);
        while !ctx.finished() {
            ctx.step(kernel, &env, &mut counts).map_err(RunError::Exec)?;
        }
        ctx.store(kernel, &mut outputs.values, &mut outputs.killed);
    }
    let stats = Stats::from_counts(&counts, n, lanes, groups);
    Ok(RunResult { outputs, stats })
}
