//! Functional execution: every group runs to completion, one after another,
//! in one context. Results and counts are exact; no cycles are modelled.

use crate::batch::{Batch, Layout};
use crate::exec::{Context, Env, ExecError};
use crate::kernel::Kernel;
use crate::stats::{Counts, Stats};
use shadercore_isa::{Program, ValidationError};
use shadercore_texture::{Sampler, Texture, TextureKind};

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
    /// How the ALUs round (see [`Precision`]).
    pub precision: Precision,
}

/// The arithmetic precision of the ALUs: a speed/accuracy trade real shader
/// hardware makes too.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// IEEE single precision, as the ISA manual specifies every opcode.
    #[default]
    F32,
    /// Registers and arithmetic rounded to IEEE half after every instruction.
    F16,
    /// Approximate `rcp rsq sqrt exp2 log2 pow`, like GPU special-function units.
    Fast,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
            Precision::Fast => "fast",
        }
    }
}

impl RunConfig {
    pub fn new(lanes: usize) -> Result<RunConfig, RunError> {
        if !LANES.contains(&lanes) {
            return Err(RunError::Lanes(lanes));
        }
        Ok(RunConfig { lanes, max_issues: DEFAULT_MAX_ISSUES, precision: Precision::F32 })
    }
}

/// Per-fragment results.
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// The program samples a texture in a way its kind or sampler does not allow.
    Binding(String),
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
            RunError::Batch(msg) | RunError::Config(msg) | RunError::Binding(msg) => f.write_str(msg),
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

/// Checks that the batch has every texture and sampler the program samples,
/// and builds the mip chains that samplers with mip-maps need (only those:
/// a texture no mip sampler reads is never filtered down). For a run of
/// `batch.fragments` fragments; see [`prepare_textures_for`].
pub fn prepare_textures(kernel: &Kernel, batch: &Batch) -> Result<Vec<Option<Texture>>, RunError> {
    prepare_textures_for(kernel, batch, batch.fragments)
}

/// [`prepare_textures`] for runs that shade `fragments` fragments in all
/// with these copies (a screen's frames, say). A copy with a mip chain is
/// made for each run, so its bilinear footprint records would be built for
/// each run too: they are kept only where the run has at least twice as many
/// fragments as the chain has texels. Building a record costs about what it
/// then saves a lookup, so below that they would not pay for themselves
/// (the peer bench's 64 K fragments on a 256² texture ran 0.7x as fast).
pub fn prepare_textures_for(
    kernel: &Kernel,
    batch: &Batch,
    fragments: usize,
) -> Result<Vec<Option<Texture>>, RunError> {
    let mut prepared: Vec<Option<Texture>> = vec![None; 8];
    for (pc, op) in kernel.ops.iter().enumerate() {
        if op.opcode.class() != shadercore_isa::OpClass::Tex {
            continue;
        }
        let (t, s) = (op.tex, op.sampler);
        let Some(tex) = &batch.textures[t as usize] else {
            return Err(RunError::MissingTexture { texture: t, sampler: s, missing_sampler: false });
        };
        let Some(sampler) = &batch.samplers[s as usize] else {
            return Err(RunError::MissingTexture { texture: t, sampler: s, missing_sampler: true });
        };
        let cube = tex.kind() == TextureKind::Cube;
        if cube && sampler.compare.is_some() {
            return Err(RunError::Binding(format!(
                "instruction {pc} samples cube map t{t} with comparison sampler s{s}: comparison works on 2D depth textures only"
            )));
        }
        if (cube || sampler.compare.is_some()) && !op.coord3 {
            let what = if cube { "a cube map reads a direction" } else { "a comparison reads the reference" };
            return Err(RunError::Binding(format!(
                "instruction {pc} samples t{t} with s{s}: {what} from three coordinate registers c, c+1, c+2, and c+2 does not exist"
            )));
        }
        if sampler.uses_mips() && prepared[t as usize].is_none() {
            let mut copy = tex.clone();
            copy.build_mips();
            copy.set_footprint_records(fragments / 2 >= copy.bytes() / 16);
            prepared[t as usize] = Some(copy);
        }
    }
    Ok(prepared)
}

/// The textures a run samples: the prepared copies where mips were built, else the batch's.
pub fn environment<'a>(batch: &'a Batch, prepared: &'a [Option<Texture>]) -> Env<'a> {
    let mut env = Env { textures: [None; 8], samplers: [Sampler::default(); 8], collect_lines: false, tile: 1 };
    for (i, p) in prepared.iter().enumerate().take(8) {
        env.textures[i] = p.as_ref().or(batch.textures[i].as_ref());
        env.samplers[i] = batch.samplers[i].unwrap_or_default();
    }
    env
}

/// Helper lanes a layout loads, over all groups.
pub fn helper_lanes(layout: &Layout, batch: &Batch) -> u64 {
    if let Some(h) = &batch.quad_helpers {
        return h.iter().filter(|&&x| x).count() as u64;
    }
    match layout.quads {
        Some((w, h)) => {
            let (w, h) = (w as u64, h as u64);
            w.div_ceil(2) * 2 * h.div_ceil(2) * 2 - w * h
        }
        None => 0,
    }
}

/// The statistics of a whole run of `batch` from its summed counts (helper
/// fragments a rasterizer listed are not fragments).
fn run_stats(counts: &Counts, batch: &Batch, layout: &Layout) -> Stats {
    let listed_helpers = batch.quad_helpers.as_ref().map_or(0, |h| h.iter().filter(|&&x| x).count());
    Stats::from_counts(
        counts,
        batch.fragments - listed_helpers,
        layout.lanes,
        layout.groups,
        helper_lanes(layout, batch),
    )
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

/// The lanes a functional run of `kernel` executes at. Groups of W < 64
/// lanes (W dividing 64) of a kernel that [`Kernel::bundles`] run 64/W at a
/// time, side by side in one 64-lane context that counts each group's
/// issues as that group alone makes them ([`Context::bundling`]): the same
/// outputs and counts as W-lane groups, with 64/W times fewer instructions
/// to interpret. Every other run executes at W.
pub fn execution_lanes(kernel: &Kernel, config: &RunConfig) -> usize {
    let w = config.lanes;
    if w < 64 && 64 % w == 0 && kernel.bundles(config.max_issues) {
        64
    } else {
        w
    }
}

/// A context for a functional run of `config.lanes`-lane groups executed
/// at `exec_lanes` ([`execution_lanes`]), the groups of a bundle in
/// consecutive lanes (as [`Layout`] puts consecutive groups).
pub fn functional_context(kernel: &Kernel, config: &RunConfig, exec_lanes: usize) -> Context {
    let w = config.lanes;
    if exec_lanes == w {
        return Context::with_precision(kernel, w, config.max_issues, config.precision);
    }
    let masks: Vec<u64> = (0..exec_lanes / w).map(|k| ((1u64 << w) - 1) << (k * w)).collect();
    Context::bundling(kernel, exec_lanes, &masks, config.max_issues, config.precision)
}

/// Runs an already compiled kernel.
pub fn run_kernel(kernel: &Kernel, batch: &Batch, config: &RunConfig) -> Result<RunResult, RunError> {
    let mut outputs = Outputs::default();
    let stats = run_kernel_into(kernel, batch, config, &mut outputs)?;
    Ok(RunResult { outputs, stats })
}

/// [`run_kernel`] into `outputs`, reusing its columns' memory: a caller that
/// runs many batches (a sweep, a benchmark) allocates and zeroes them once.
/// The results are [`run_kernel`]'s whatever `outputs` held before: every
/// fragment's values and kill flag are written, and a batch with helper
/// fragments (which write nothing) has its columns cleared first. On an
/// error `outputs` holds no meaningful values.
pub fn run_kernel_into(
    kernel: &Kernel,
    batch: &Batch,
    config: &RunConfig,
    outputs: &mut Outputs,
) -> Result<Stats, RunError> {
    let prepared = prepare_textures(kernel, batch)?;
    let env = environment(batch, &prepared);
    let lanes = config.lanes;
    let n = batch.fragments;
    // The modelled groups (for the statistics), and those executed.
    let layout = Layout::new(batch, lanes);
    let exec_lanes = execution_lanes(kernel, config);
    let exec_layout = Layout::new(batch, exec_lanes);
    outputs.registers.clone_from(&kernel.outputs);
    outputs.values.resize_with(kernel.outputs.len(), Vec::new);
    // Helper fragments write nothing; every other fragment is written over.
    let written_over = batch.quad_helpers.is_none();
    for column in &mut outputs.values {
        reuse_column(column, n, written_over);
    }
    reuse_column(&mut outputs.killed, n, written_over);
    let mut counts = Counts::new(lanes);
    let mut ctx = functional_context(kernel, config, exec_lanes);
    for g in 0..exec_layout.groups {
        ctx.load(kernel, batch, &exec_layout, g);
        ctx.run_group(kernel, &env, &mut counts).map_err(RunError::Exec)?;
        ctx.store(kernel, &mut outputs.values, &mut outputs.killed);
    }
    Ok(run_stats(&counts, batch, &layout))
}

/// `column` as `n` values for a run to write: fresh columns come zeroed from
/// the allocator; a reused one keeps its values when `written_over` (the
/// run writes every one) and is zeroed otherwise.
fn reuse_column<T: Copy + Default>(column: &mut Vec<T>, n: usize, written_over: bool) {
    if column.len() != n {
        *column = vec![T::default(); n];
    } else if !written_over {
        column.fill(T::default());
    }
}

/// [`run_kernel`] on `pool`'s threads (on this thread without one): runs of
/// consecutive groups per task, each with its own context and counts, the
/// results put in place in group order. Outputs and statistics are
/// bit-identical to [`run_kernel`]'s whatever the thread count: each group
/// runs exactly as it would alone, and counts are integer sums.
pub fn run_kernel_on(
    kernel: &Kernel,
    batch: &Batch,
    config: &RunConfig,
    pool: Option<&rayon::ThreadPool>,
) -> Result<RunResult, RunError> {
    use rayon::prelude::*;
    let Some(pool) = pool.filter(|p| p.current_num_threads() > 1) else {
        return run_kernel(kernel, batch, config);
    };
    let prepared = prepare_textures(kernel, batch)?;
    let env = environment(batch, &prepared);
    let lanes = config.lanes;
    let n = batch.fragments;
    // The modelled groups (for the statistics), and those executed.
    let layout = Layout::new(batch, lanes);
    let exec_lanes = execution_lanes(kernel, config);
    let exec_layout = Layout::new(batch, exec_lanes);
    let groups = exec_layout.groups;
    // A few tasks per thread, to even out groups of unequal cost.
    let tasks = (8 * pool.current_num_threads()).clamp(1, groups.max(1));
    let per = groups.div_ceil(tasks).max(1);
    // Where each task's groups hold one range of fragments (list batches and
    // listed quads), the task writes its own slices of the output columns.
    let span = per * exec_layout.lanes_used();
    if exec_layout.quads.is_none() {
        let k = kernel.outputs.len();
        // Zeroed allocations, not clones of one: fresh pages are first
        // touched by the tasks that write them, in parallel. (A block that
        // reuses freed memory glibc zeroes here; zeroing it on the pool
        // instead measured no faster, 0.91-1.01x in three paired runs.)
        let mut values: Vec<Vec<f32>> = (0..k).map(|_| vec![0.0f32; n]).collect();
        let mut killed = vec![false; n];
        let mut columns: Vec<std::slice::ChunksMut<f32>> = values.iter_mut().map(|v| v.chunks_mut(span)).collect();
        let mut kills = killed.chunks_mut(span);
        // (task, its slice of each output column, its slice of the kill flags)
        type Share<'a> = (usize, Vec<&'a mut [f32]>, &'a mut [bool]);
        let shares: Vec<Share> = (0..tasks)
            .map(|t| {
                (
                    t,
                    columns.iter_mut().map(|c| c.next().unwrap_or_default()).collect(),
                    kills.next().unwrap_or_default(),
                )
            })
            .collect();
        let parts: Vec<Result<Counts, RunError>> = pool.install(|| {
            shares
                .into_par_iter()
                .with_max_len(1)
                .map(|(t, mut values, killed)| {
                    let mut ctx = functional_context(kernel, config, exec_lanes);
                    let mut counts = Counts::new(lanes);
                    for g in t * per..((t + 1) * per).min(groups) {
                        ctx.load(kernel, batch, &exec_layout, g);
                        ctx.run_group(kernel, &env, &mut counts).map_err(RunError::Exec)?;
                        ctx.store_from(kernel, &mut values, killed, t * span);
                    }
                    Ok(counts)
                })
                .collect()
        });
        let mut counts = Counts::new(lanes);
        for part in parts {
            counts.add(&part?);
        }
        let outputs = Outputs { registers: kernel.outputs.clone(), values, killed };
        return Ok(RunResult { outputs, stats: run_stats(&counts, batch, &layout) });
    }
    struct Part {
        counts: Counts,
        indices: Vec<usize>,
        values: Vec<f32>,
        killed: Vec<bool>,
    }
    let parts: Vec<Result<Part, RunError>> = pool.install(|| {
        (0..tasks)
            .into_par_iter()
            .with_max_len(1)
            .map(|t| {
                let mut ctx = functional_context(kernel, config, exec_lanes);
                let mut part =
                    Part { counts: Counts::new(lanes), indices: Vec::new(), values: Vec::new(), killed: Vec::new() };
                for g in t * per..((t + 1) * per).min(groups) {
                    ctx.load(kernel, batch, &exec_layout, g);
                    ctx.run_group(kernel, &env, &mut part.counts).map_err(RunError::Exec)?;
                    ctx.store_list(kernel, &mut part.indices, &mut part.values, &mut part.killed);
                }
                Ok(part)
            })
            .collect()
    });
    let k = kernel.outputs.len();
    let mut outputs = Outputs {
        registers: kernel.outputs.clone(),
        values: (0..k).map(|_| vec![0.0; n]).collect(),
        killed: vec![false; n],
    };
    let mut counts = Counts::new(lanes);
    for part in parts {
        let part = part?;
        counts.add(&part.counts);
        for (j, &i) in part.indices.iter().enumerate() {
            for (out, &v) in outputs.values.iter_mut().zip(&part.values[j * k..(j + 1) * k]) {
                out[i] = v;
            }
            outputs.killed[i] = part.killed[j];
        }
    }
    Ok(RunResult { outputs, stats: run_stats(&counts, batch, &layout) })
}

/// What a run of `kernel` on `batch` models, in words, for the statistics:
/// only the units the program uses are built.
pub fn modelled(kernel: &Kernel, batch: &Batch, cycle: Option<&crate::cycle::CycleConfig>) -> Vec<String> {
    let mut out = vec![match cycle {
        Some(c) => format!("cycle-level core ({} context slots, {:?} scheduler)", c.contexts, c.scheduler),
        None => "functional core (no timing)".to_string(),
    }];
    if kernel.texture_uses.is_empty() {
        out.push("no texture unit (the program does not sample)".into());
    }
    for &(t, s) in &kernel.texture_uses {
        if let (Some(tex), Some(sm)) = (&batch.textures[t as usize], &batch.samplers[s as usize]) {
            out.push(format!(
                "texture unit: t{t} ({}x{} {:?}{}) with s{s} ({})",
                tex.width(),
                tex.height(),
                tex.kind(),
                if sm.uses_mips() { ", mip chain built" } else { ", no mip chain" },
                sm.kind_name()
            ));
        }
    }
    let unused: Vec<String> = (0..8)
        .filter(|&t| batch.textures[t].is_some() && !kernel.texture_uses.iter().any(|u| u.0 as usize == t))
        .map(|t| format!("t{t}"))
        .collect();
    if !unused.is_empty() {
        out.push(format!("not built: {} (in the batch, never sampled)", unused.join(", ")));
    }
    if let Some(c) = cycle.and_then(|c| c.cache.as_ref()) {
        out.push(format!("texture cache ({} sets x {} ways of {}x{} texels)", c.sets, c.ways, c.tile, c.tile));
    }
    out
}
