//! The `shadercore` command line: assemble, disassemble and run shader programs
//! on the simulated core. Everything that touches files lives here and in the
//! batch crate; the core itself knows nothing of them.

mod filters;
mod plot;
mod sweep;
mod trace;
mod tradeoff;

use clap::{Parser, Subcommand};
use shadercore_core::cycle::{run_cycle, CycleConfig, CycleStats, NoObserver, Observer, Scheduler, TexturePolicy};
use shadercore_core::{run_kernel, Batch, Kernel, Outputs, RunConfig, Stats};
use shadercore_isa::{assemble, Program};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Large blocks on huge pages: a render's page faults and its unmapping at
/// exit took a third of its time on 4 KiB pages ([`shadercore_alloc`]).
#[global_allocator]
static ALLOCATOR: shadercore_alloc::HugePages = shadercore_alloc::HugePages;

/// Exit status for bad input (a malformed program, batch or file) or a failed run.
const EXIT_BAD_INPUT: u8 = 1;
// Status 2, a usage error (an unknown flag or subcommand, a bad flag value), is clap's own (`Cli::parse`).
/// Exit status of an internal error (a bug: a panic), reported without a backtrace.
const EXIT_INTERNAL: i32 = 3;

#[derive(Parser)]
#[command(name = "shadercore", version, about = "A simulator of a SIMD GPU shader core", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Assemble a program and print its annotated listing, or its errors.
    #[command(
        after_help = "Example:\n  shadercore asm programs/diffuse.sasm\n  shadercore asm programs/diffuse.sasm --json diffuse.json"
    )]
    Asm {
        /// The program (.sasm).
        program: PathBuf,
        /// Also write the assembled form as JSON (what `disasm` and `run` read).
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Print the canonical text of an assembled program (JSON from `asm --json`).
    #[command(after_help = "Example:\n  shadercore disasm diffuse.json")]
    Disasm {
        /// The assembled program (.json).
        program: PathBuf,
    },
    /// Run a program over a batch of fragments and print what the core did.
    #[command(
        after_help = "Examples:\n  shadercore run programs/diffuse.sasm --batch programs/diffuse.batch.json --lanes 8 --image diffuse.png\n  shadercore run programs/latency.sasm --batch programs/latency.batch.json --contexts 1\n  shadercore run programs/latency.sasm --batch programs/latency.batch.json --contexts 8 --tex-latency 400\n  shadercore run programs/diffuse.sasm --batch programs/diffuse.batch.json --mode functional --out result.json"
    )]
    Run {
        /// The program: assembly text (.sasm) or the assembled JSON form.
        program: PathBuf,
        /// The fragment batch (JSON; see README.md for the format).
        #[arg(long, value_name = "FILE")]
        batch: PathBuf,
        #[command(flatten)]
        core: CoreArgs,
        /// Write the outputs and statistics as JSON.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Write o0..o3 as an RGBA8 PNG (the batch needs width and height).
        #[arg(long, value_name = "FILE.png")]
        image: Option<PathBuf>,
        /// Write a Chrome trace (Perfetto, chrome://tracing) of the cycle-level run; 1 cycle = 1 µs.
        #[arg(long, value_name = "FILE.json")]
        trace: Option<PathBuf>,
        /// With --trace: record only the cycles A..B, for a run whose whole trace would pass the size limit.
        #[arg(long, value_name = "A..B", requires = "trace")]
        trace_window: Option<String>,
    },
    /// Watch the core: one group's issues with their lane masks, and a timeline of the contexts.
    #[command(
        after_help = "Examples:\n  shadercore trace programs/branchy.sasm --batch programs/branchy.batch.json --lanes 8 --group 0\n  shadercore trace programs/latency.sasm --batch programs/latency.batch.json --contexts 4 --tex-latency 20 --cycles 0..120\n\nIn the timeline each column is a cycle: I issues, T waits on a texture result,\nQ waits behind the texture unit's queue, A waits on an ALU result, . is ready\nbut another context issues, L launches a group, S the fetcher switches, blank: no group."
    )]
    Trace {
        /// The program: assembly text (.sasm) or the assembled JSON form.
        program: PathBuf,
        /// The fragment batch (JSON).
        #[arg(long, value_name = "FILE")]
        batch: PathBuf,
        #[command(flatten)]
        core: CoreArgs,
        /// The group whose issues are listed with their lane masks (image batches run as
        /// 2x2 quads: group 0 holds the first W/4 quads of the image).
        #[arg(long, default_value_t = 0, value_name = "G")]
        group: usize,
        /// The window of cycles the timeline shows, A..B (at most 400 cycles).
        #[arg(long, default_value = "0..100", value_name = "A..B")]
        cycles: String,
        /// Also write a Chrome trace of the whole run (Perfetto, chrome://tracing); 1 cycle = 1 µs.
        #[arg(long, value_name = "FILE.json")]
        trace: Option<PathBuf>,
        /// With --trace: record only the cycles A..B (any length; with the --cycles window),
        /// for a run whose whole trace would pass the size limit.
        #[arg(long, value_name = "A..B", requires = "trace")]
        trace_window: Option<String>,
    },
    /// Render a scene (camera, meshes, materials, lights) with its programs on the simulated core.
    #[command(
        after_help = "Examples:\n  shadercore render programs/scenes/phong.scene.json --image phong.png\n  shadercore render programs/scenes/textured.scene.json --image t.png --affine\n  shadercore render programs/scenes/phong.scene.json --image phong.png --mode functional --stats stats.json"
    )]
    Render {
        /// The scene (JSON; see README.md for the format).
        scene: PathBuf,
        /// Write the rendered image (RGBA8 PNG).
        #[arg(long, value_name = "FILE.png")]
        image: Option<PathBuf>,
        #[command(flatten)]
        core: CoreArgs,
        /// Write the statistics (core, rasterizer, what was modelled) as JSON.
        #[arg(long, value_name = "FILE.json")]
        stats: Option<PathBuf>,
        /// Write a Chrome trace of the cycle-level runs (Perfetto, chrome://tracing).
        #[arg(long, value_name = "FILE.json")]
        trace: Option<PathBuf>,
        /// With --trace: record only the cycles A..B of each draw (each draw's run starts at
        /// cycle 0), for a render whose whole trace would pass the size limit.
        #[arg(long, value_name = "A..B", requires = "trace")]
        trace_window: Option<String>,
        /// Interpolate varyings linearly in screen space, to show the lecture's "Affine" artifact.
        #[arg(long)]
        affine: bool,
        /// Threads that shade in functional mode [default: all cores]; results do not depend on it
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
        threads: Option<u64>,
    },
    /// Measure speed against accuracy: every combination of fidelity mode, precision and filter on a scene.
    #[command(
        after_help = "Example:\n  shadercore tradeoff programs/scenes/textured_diffuse.scene.json --precisions f32,f16,fast --filters as-is,nearest,trilinear\n  shadercore tradeoff programs/scenes/phong_512.scene.json --size 1024x1024 --modes analytical,sampled,cycle\n\nTimes are the median of --reps runs of the core's work (functional execution and the\ncycle model), excluding parsing and rasterization, which every mode shares. Cycle figures\nare compared with the cycle-level run of the same precision and filter; images with the\nf64 reference renderer of the shader library."
    )]
    Tradeoff {
        /// The scene (its programs must be in the shader library for the image error).
        scene: PathBuf,
        /// Fidelity modes to run [default: all four]
        #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
        modes: Vec<Mode>,
        /// Precisions to run [default: f32]
        #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
        precisions: Vec<PrecisionArg>,
        /// Filters to run: as-is (the scene's samplers), nearest, bilinear, trilinear [default: as-is]
        #[arg(long, value_delimiter = ',', value_name = "LIST")]
        filters: Vec<String>,
        /// Runs per combination; the table shows the median time
        #[arg(long, default_value_t = 3, value_name = "N")]
        reps: usize,
        /// Render at this size instead of the scene's, e.g. 1024x1024
        #[arg(long, value_name = "WxH")]
        size: Option<String>,
        #[command(flatten)]
        core: CoreArgs,
        /// Write the table as JSON.
        #[arg(long, value_name = "FILE.json")]
        json: Option<PathBuf>,
        /// Write the table as CSV.
        #[arg(long, value_name = "FILE.csv")]
        csv: Option<PathBuf>,
    },
    /// Shade screen-space triangles streaming, tile by tile, as a GPU (or Mesa's llvmpipe) does:
    /// generate the fragments, shade them, write the framebuffer.
    #[command(
        after_help = "Examples:\n  shadercore screen programs/peer/blinn_phong_spot.sasm programs/peer/blinn_phong_spot.screen.json --lanes 64 --image fb.png\n  shadercore screen programs/peer/diffuse_tex.sasm programs/peer/diffuse_tex.screen.json --lanes 64 --frames 20 --threads 1\n\nThe time printed covers rasterization, shading and the framebuffer writes of --frames frames;\nit excludes reading the files and encoding the PNG. Statistics are those of one frame."
    )]
    Screen {
        /// The program (.sasm or assembled .json).
        program: PathBuf,
        /// The screen file: triangles with per-vertex inputs, and the uniforms (see README.md).
        screen: PathBuf,
        #[command(flatten)]
        core: CoreArgs,
        /// Write the framebuffer (RGBA8 PNG, top row first).
        #[arg(long, value_name = "FILE.png")]
        image: Option<PathBuf>,
        /// Write the statistics and the timing as JSON.
        #[arg(long, value_name = "FILE.json")]
        stats: Option<PathBuf>,
        /// Frames to render (for timing); every frame is the same.
        #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=100_000))]
        frames: u64,
        /// Frames rendered first and left out of the timing, as a benchmark's warm-up frame
        /// (the Mesa peer's bench.c renders one): the framebuffer's first touch, the threads' start.
        #[arg(long, default_value_t = 0, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000))]
        warmup: u64,
        /// Threads that shade bands of the screen in parallel [default: all cores]
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
        threads: Option<u64>,
    },
    /// Compare nearest, bilinear and trilinear filtering: error against the footprint-average
    /// ground truth beside cost (texels per fragment, cycles).
    #[command(
        after_help = "Example:\n  shadercore filters programs/plane.sasm --batch programs/plane.batch.json --image filters.png\n\nHere --tex-rate defaults to 4 texels per cycle, so that a filter's texels show in its cycles.\nThe program's first `sample` must read its coordinates from inputs (v registers) and its\noutputs o0..o2 must be the sampled colour; the batch must be an image. The PNG shows\nnearest | bilinear | trilinear | ground truth."
    )]
    Filters {
        /// The program (.sasm or assembled .json).
        program: PathBuf,
        /// The batch (an image: "width" and "height").
        #[arg(long, value_name = "FILE")]
        batch: PathBuf,
        #[command(flatten)]
        core: CoreArgs,
        /// Write the four images side by side as a PNG.
        #[arg(long, value_name = "FILE.png")]
        image: Option<PathBuf>,
        /// Write the table as JSON.
        #[arg(long, value_name = "FILE.json")]
        json: Option<PathBuf>,
    },
    /// Run every point of a grid of core parameters in parallel: one CSV row per point with
    /// all its parameters and statistics, in grid order; optionally JSON and SVG plots.
    #[command(
        after_help = "Examples:\n  shadercore sweep programs/latency.sasm --contexts 1..16 --tex-latency 100,400,1000 --out sweep.csv --plot sweep.svg\n  shadercore sweep programs/divergence.sasm --divergence 0..1:0.0625 --lanes 8,16,32,64 --out div.csv --plot div.svg\n  shadercore sweep programs/scenes/phong.scene.json --lanes 8,16,32,64 --contexts 1,4,16 --out phong.csv\n  shadercore sweep programs/latency.sasm --contexts 1..64 --tex-latency 1..1000:9 --shard 3/8 --out part3.csv\n\nAxes take lists (8,16,32), inclusive ranges (1..16) and stepped ranges (0..1000:100). The grid\nruns mode, precision, filter, scheduler, policy, tex-rate, divergence, lanes, tex-latency,\ncontexts, the last varying fastest; at most 100000 points. Interrupted? The complete rows\nstay in --out; run the same command with --resume to finish."
    )]
    Sweep(Box<sweep::SweepArgs>),
    /// Merge the CSV files of a sharded sweep (`sweep --shard K/N`) into one, in grid order.
    #[command(after_help = "Example:\n  shadercore merge part*.csv --out all.csv --json all.json --plot all.svg")]
    Merge(sweep::MergeArgs),
}

/// The core's parameters, shared by `run`, `trace` and `filters`. A value given here
/// overrides the same field of `--config`.
#[derive(clap::Args, Clone, Debug, Default)]
struct CoreArgs {
    /// `cycle` (default): the cycle-level core, with cycles and stall reasons;
    /// `functional`: results and exact counts only, faster; `analytical`: plus a
    /// closed-form cycle estimate; `sampled`: plus cycle-level on a sample of groups
    #[arg(long, value_enum, value_name = "MODE")]
    mode: Option<Mode>,
    /// The ALUs' arithmetic [default: f32]
    #[arg(long, value_enum, value_name = "P")]
    precision: Option<PrecisionArg>,
    /// Sampled mode: the fraction of chunks of groups simulated cycle by cycle, (0, 1] [default: 0.05]
    #[arg(long, value_name = "F")]
    sample_rate: Option<f64>,
    /// Sampled mode: how chunks are chosen [default: systematic]
    #[arg(long, value_enum, value_name = "HOW")]
    sampling: Option<Sampling>,
    /// Sampled mode: the seed of the random sample (and of the systematic offset) [default: 1]
    #[arg(long, value_name = "N")]
    sample_seed: Option<u64>,
    /// Sampled mode: groups per chunk [default: 16 x resident contexts, at least 32]
    #[arg(long, value_name = "G")]
    chunk_groups: Option<usize>,
    /// A JSON file of parameters (keys as the flags, with '_' for '-'); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// ALU lanes sharing one instruction fetcher: 8..=64 [default: 8]
    #[arg(long, value_name = "W", value_parser = clap::value_parser!(u64).range(8..=64))]
    lanes: Option<u64>,
    /// Context slots: groups resident at once, 1..=64 (fewer if the register file is too small) [default: 4]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=64))]
    contexts: Option<u64>,
    /// Scalar registers per lane shared by the resident contexts, 1..=65536; a context
    /// needs one per temporary the program uses (highest r index + 1) [default: 256]
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u64).range(1..=65536))]
    register_file: Option<u64>,
    /// A sample issued in cycle t lets an instruction that reads its result issue in
    /// cycle t+1+L at the earliest: 1..=100000 [default: 200]
    #[arg(long, value_name = "L", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    tex_latency: Option<u64>,
    /// Texels the texture unit reads per cycle (1..=65536), or 'unbounded'; a request costs
    /// 1 texel per active lane for nearest, 4 for bilinear [default: unbounded]
    #[arg(long, value_name = "R", value_parser = parse_rate)]
    tex_rate: Option<Rate>,
    /// When a context waits for a texture result [default: scoreboard]
    #[arg(long, value_enum, value_name = "POLICY")]
    policy: Option<PolicyArg>,
    /// Which ready context issues [default: gto]
    #[arg(long, value_enum, value_name = "S")]
    scheduler: Option<SchedulerArg>,
    /// Cycles without issue when the fetcher switches to another context, 0..=10000 [default: 0]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(0..=10_000))]
    switch_cost: Option<u64>,
    /// Cycles to load a new group into a free context slot, 0..=100000 [default: 0]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(0..=100_000))]
    launch_cost: Option<u64>,
    /// An ALU instruction issued in cycle t lets one that reads its result issue in cycle
    /// t+C at the earliest, 1..=1000 [default: 1]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(1..=1000))]
    alu_latency: Option<u64>,
    /// Model a texture cache (tiled texels, set-associative, LRU): a request's latency is then
    /// --cache-hit-latency when all its lines hit, else --cache-miss-latency, not --tex-latency
    #[arg(long)]
    cache: bool,
    /// Cache tile side in texels (one tile per line), a power of two 1..=64 [default: 4]; implies --cache
    #[arg(long, value_name = "T")]
    cache_tile: Option<u32>,
    /// Cache sets, 1..=65536 [default: 64]; implies --cache
    #[arg(long, value_name = "N")]
    cache_sets: Option<u32>,
    /// Cache lines per set, 1..=64 [default: 4]; implies --cache
    #[arg(long, value_name = "N")]
    cache_ways: Option<u32>,
    /// Latency of a request whose lines all hit [default: 20]; implies --cache
    #[arg(long, value_name = "C")]
    cache_hit_latency: Option<u64>,
    /// Latency of a request with a missing line [default: 200]; implies --cache
    #[arg(long, value_name = "C")]
    cache_miss_latency: Option<u64>,
    /// Instructions one group may issue before it is stopped as a runaway [default: 16777216]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    max_issues: Option<u64>,
}

/// A texture rate: texels per cycle, or unbounded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Rate(Option<u64>);

fn parse_rate(text: &str) -> Result<Rate, String> {
    if text == "unbounded" {
        return Ok(Rate(None));
    }
    match text.parse::<u64>() {
        Ok(r) if (1..=65_536).contains(&r) => Ok(Rate(Some(r))),
        _ => Err(format!("expected texels per cycle, 1..=65536, or 'unbounded', found '{text}'")),
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum PolicyArg {
    /// Wait right after the sample until its result arrives.
    StallOnIssue,
    /// Keep issuing until an instruction reads (or overwrites) a pending register.
    Scoreboard,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum SchedulerArg {
    /// Loose round robin: priority starts after the context that issued last.
    Lrr,
    /// Greedy then oldest: stay with a context while it can issue, else the oldest ready one.
    Gto,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// Results and exact counts, no cycles.
    Functional,
    /// Functional, plus a closed-form cycle estimate from the counts.
    Analytical,
    /// Functional, plus the cycle-level model on a sample of groups, extrapolated with 95% intervals.
    Sampled,
    /// The full cycle-level model.
    Cycle,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum PrecisionArg {
    /// IEEE single precision.
    F32,
    /// Registers and arithmetic rounded to IEEE half after every instruction.
    F16,
    /// Approximate rcp, rsq, sqrt, exp2, log2, pow, as GPU special-function units.
    Fast,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Sampling {
    /// Every k-th chunk of groups.
    Systematic,
    /// A seeded random sample of chunks.
    Random,
}

/// An error already worded for the user.
struct Failure(String);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Failure {
        Failure(e.to_string())
    }
}

/// A panic is a bug, never the user's mistake: the hook prints one line naming it and
/// where it happened, no backtrace (whatever RUST_BACKTRACE says), and exits with
/// [`EXIT_INTERNAL`].
fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let place = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        eprintln!("shadercore: internal error (a bug, please report it){place}: {what}");
        std::process::exit(EXIT_INTERNAL);
    }));
}

fn main() -> ExitCode {
    shadercore_alloc::reuse_freed_memory();
    install_panic_hook();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Asm { program, json } => cmd_asm(&program, json.as_deref()),
        Command::Screen { program, screen, core, image, stats, frames, warmup, threads } => {
            cmd_screen(&program, &screen, &core, image.as_deref(), stats.as_deref(), (warmup, frames), threads)
        }
        Command::Disasm { program } => cmd_disasm(&program),
        Command::Run { program, batch, core, out, image, trace, trace_window } => cmd_run(
            &program,
            &batch,
            &core,
            out.as_deref(),
            image.as_deref(),
            trace.as_deref(),
            trace_window.as_deref(),
        ),
        Command::Trace { program, batch, core, group, cycles, trace, trace_window } => {
            cmd_trace(&program, &batch, &core, group, &cycles, trace.as_deref(), trace_window.as_deref())
        }
        Command::Render { scene, image, core, stats, trace, trace_window, affine, threads } => cmd_render(
            &scene,
            image.as_deref(),
            &core,
            stats.as_deref(),
            trace.as_deref(),
            trace_window.as_deref(),
            affine,
            threads,
        ),
        Command::Tradeoff { scene, modes, precisions, filters, reps, size, core, json, csv } => cmd_tradeoff(
            &scene,
            &modes,
            &precisions,
            &filters,
            reps,
            size.as_deref(),
            &core,
            json.as_deref(),
            csv.as_deref(),
        ),
        Command::Filters { program, batch, core, image, json } => {
            cmd_filters(&program, &batch, &core, image.as_deref(), json.as_deref())
        }
        Command::Sweep(args) => sweep::cmd_sweep(&args),
        Command::Merge(args) => sweep::cmd_merge(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("{message}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

fn read_text(path: &Path, what: &str) -> Result<String, Failure> {
    let bytes = std::fs::read(path).map_err(|e| Failure(format!("{}: cannot read the {what}: {e}", path.display())))?;
    String::from_utf8(bytes).map_err(|e| {
        // Name the place of the first byte that is not UTF-8, as for any other error in the file.
        let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let column = String::from_utf8_lossy(&good[line_start..]).chars().count() + 1;
        Failure(format!("{}:{line}:{column}: the {what} is not UTF-8 text", path.display()))
    })
}

fn assemble_file(path: &Path) -> Result<shadercore_isa::Assembled, Failure> {
    let source = read_text(path, "program")?;
    assemble(&path.display().to_string(), &source).map_err(|d| Failure(d.to_string()))
}

/// Loads a program from assembly text or from the assembled JSON form.
fn load_program(path: &Path) -> Result<Program, Failure> {
    if path.extension().is_some_and(|e| e == "json") {
        let text = read_text(path, "assembled program")?;
        let program: Program = serde_json::from_str(&text).map_err(|e| {
            let msg = e.to_string();
            let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
            Failure(format!("{}:{}:{}: not an assembled program: {msg}", path.display(), e.line(), e.column()))
        })?;
        if let Err(errors) = shadercore_isa::validate(&program) {
            let list: Vec<String> = errors.iter().map(|e| format!("{}: {e}", path.display())).collect();
            return Err(Failure(list.join("\n")));
        }
        Ok(program)
    } else {
        Ok(assemble_file(path)?.program)
    }
}

fn cmd_asm(path: &Path, json: Option<&Path>) -> Result<(), Failure> {
    let assembled = assemble_file(path)?;
    print!("{}", shadercore_isa::listing::listing(&assembled));
    if let Some(out) = json {
        let text = serde_json::to_string_pretty(&assembled.program)? + "\n";
        shadercore_batch::write_atomic(out, text.as_bytes())
            .map_err(|e| Failure(format!("{}: cannot write: {e}", out.display())))?;
    }
    Ok(())
}

fn cmd_disasm(path: &Path) -> Result<(), Failure> {
    let program = load_program(path)?;
    print!("{program}");
    Ok(())
}

/// The run's parameters: defaults, then the configuration file, then the flags.
struct Settings {
    mode: Mode,
    run: RunConfig,
    cycle: CycleConfig,
    sample: shadercore_core::fidelity::SampleConfig,
}

fn settings(args: &CoreArgs) -> Result<Settings, Failure> {
    settings_with(args, CycleConfig::default())
}

/// [`settings`] with other defaults under the file and the flags.
fn settings_with(args: &CoreArgs, d: CycleConfig) -> Result<Settings, Failure> {
    let file = match &args.config {
        Some(path) => shadercore_batch::config::load_core_config(path)?,
        None => Default::default(),
    };
    let mode = match args.mode {
        Some(m) => m,
        None => match file.mode.as_deref() {
            Some("functional") => Mode::Functional,
            Some("analytical") => Mode::Analytical,
            Some("sampled") => Mode::Sampled,
            _ => Mode::Cycle,
        },
    };
    let lanes = args.lanes.or(file.lanes).unwrap_or(8) as usize;
    let mut run = RunConfig::new(lanes)?;
    run.max_issues = args.max_issues.or(file.max_issues).unwrap_or(shadercore_core::run::DEFAULT_MAX_ISSUES);
    let cycle = CycleConfig {
        contexts: args.contexts.or(file.contexts).map_or(d.contexts, |v| v as usize),
        register_file: args
            .register_file
            .or(file.register_file)
            .map_or(d.register_file, |v| u32::try_from(v).unwrap_or(u32::MAX)),
        tex_latency: args.tex_latency.or(file.tex_latency).unwrap_or(d.tex_latency),
        tex_rate: args.tex_rate.map(|r| r.0).or(file.tex_rate).unwrap_or(d.tex_rate),
        policy: args
            .policy
            .map(|p| match p {
                PolicyArg::StallOnIssue => TexturePolicy::StallOnIssue,
                PolicyArg::Scoreboard => TexturePolicy::Scoreboard,
            })
            .or(file.policy)
            .unwrap_or(d.policy),
        scheduler: args
            .scheduler
            .map(|s| match s {
                SchedulerArg::Lrr => Scheduler::Lrr,
                SchedulerArg::Gto => Scheduler::Gto,
            })
            .or(file.scheduler)
            .unwrap_or(d.scheduler),
        switch_cost: args.switch_cost.or(file.switch_cost).unwrap_or(d.switch_cost),
        launch_cost: args.launch_cost.or(file.launch_cost).unwrap_or(d.launch_cost),
        alu_latency: args.alu_latency.or(file.alu_latency).unwrap_or(d.alu_latency),
        cache: {
            let flags = args.cache
                || args.cache_tile.is_some()
                || args.cache_sets.is_some()
                || args.cache_ways.is_some()
                || args.cache_hit_latency.is_some()
                || args.cache_miss_latency.is_some();
            match (flags, file.cache) {
                (false, None) => None,
                (_, base) => {
                    let b = base.unwrap_or_default();
                    Some(shadercore_texture::cache::CacheConfig {
                        tile: args.cache_tile.unwrap_or(b.tile),
                        sets: args.cache_sets.unwrap_or(b.sets),
                        ways: args.cache_ways.unwrap_or(b.ways),
                        hit_latency: args.cache_hit_latency.unwrap_or(b.hit_latency),
                        miss_latency: args.cache_miss_latency.unwrap_or(b.miss_latency),
                    })
                }
            }
        },
    };
    cycle.validate()?;
    run.precision = match args.precision {
        None | Some(PrecisionArg::F32) => shadercore_core::Precision::F32,
        Some(PrecisionArg::F16) => shadercore_core::Precision::F16,
        Some(PrecisionArg::Fast) => shadercore_core::Precision::Fast,
    };
    let mut sample = shadercore_core::fidelity::SampleConfig::default();
    if let Some(r) = args.sample_rate {
        if !(r > 0.0 && r <= 1.0) {
            return Err(Failure(format!("--sample-rate must be in (0, 1], found {r}")));
        }
        sample.rate = r;
    }
    sample.random = args.sampling == Some(Sampling::Random);
    sample.seed = args.sample_seed.unwrap_or(1);
    sample.chunk_groups = args.chunk_groups.unwrap_or(0);
    Ok(Settings { mode, run, cycle, sample })
}

/// Loads and compiles a program against a batch.
fn prepare(program_path: &Path, batch_path: &Path) -> Result<(Program, Batch, Kernel), Failure> {
    let program = load_program(program_path)?;
    let batch = shadercore_batch::load_batch(batch_path)?;
    batch.check().map_err(|e| Failure(format!("{}: {e}", batch_path.display())))?;
    let kernel = Kernel::compile(&program, &batch).map_err(|errors| {
        let list: Vec<String> =
            errors.iter().map(|e| format!("{}: {e} ({})", program_path.display(), batch_path.display())).collect();
        Failure(list.join("\n"))
    })?;
    Ok((program, batch, kernel))
}

/// Runs in the chosen mode; cycle statistics only in cycle mode.
/// What a run produced: outputs, exact counts, and cycle figures measured or estimated.
struct Executed {
    outputs: Outputs,
    stats: Stats,
    cycle: Option<CycleStats>,
    estimate: Option<shadercore_core::fidelity::CycleEstimate>,
}

fn execute(
    kernel: &Kernel,
    batch: &Batch,
    s: &Settings,
    observer: &mut impl Observer,
    program_path: &Path,
    batch_path: &Path,
) -> Result<Executed, Failure> {
    // A binding error is about the two files together: name both.
    let fail = |e: shadercore_core::RunError| match e {
        shadercore_core::RunError::MissingTexture { .. }
        | shadercore_core::RunError::Binding(_)
        | shadercore_core::RunError::Batch(_) => {
            Failure(format!("{}: {e} ({})", program_path.display(), batch_path.display()))
        }
        _ => Failure(format!("{}: {e}", program_path.display())),
    };
    match s.mode {
        Mode::Functional | Mode::Analytical | Mode::Sampled => {
            let r = run_kernel(kernel, batch, &s.run).map_err(fail)?;
            let estimate = match s.mode {
                Mode::Analytical => Some(shadercore_core::fidelity::analytical(kernel, &r.stats, &s.cycle)),
                Mode::Sampled => Some(
                    shadercore_core::fidelity::sampled(kernel, batch, &r.stats, &s.run, &s.cycle, &s.sample)
                        .map_err(fail)?,
                ),
                _ => None,
            };
            Ok(Executed { outputs: r.outputs, stats: r.stats, cycle: None, estimate })
        }
        Mode::Cycle => {
            let r = run_cycle(kernel, batch, &s.run, &s.cycle, observer).map_err(fail)?;
            Ok(Executed { outputs: r.outputs, stats: r.stats, cycle: Some(r.cycle), estimate: None })
        }
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    shadercore_batch::write_atomic(path, bytes).map_err(|e| Failure(format!("{}: cannot write: {e}", path.display())))
}

/// The subcommands that write a Chrome trace (`--trace FILE`, narrowed by `--trace-window A..B`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Traced {
    Run,
    Trace,
    Render,
}

impl Traced {
    /// How the subcommand is called to record a window of cycles.
    fn windowed_usage(self) -> &'static str {
        match self {
            Traced::Run => "shadercore run PROGRAM --batch BATCH --trace FILE --trace-window A..B",
            Traced::Trace => "shadercore trace PROGRAM --batch BATCH --trace FILE --trace-window A..B",
            Traced::Render => "shadercore render SCENE --trace FILE --trace-window A..B",
        }
    }
}

/// The error of a trace past [`trace::MAX_TRACE_EVENTS`]: how to narrow it with the
/// subcommand that was run (`window`: the `--trace-window` it was given, if any).
fn trace_too_large(command: Traced, window: Option<&str>) -> String {
    let limit = trace::MAX_TRACE_EVENTS;
    let usage = command.windowed_usage();
    match window {
        None => format!("the trace would hold more than {limit} events: record a window of cycles with `{usage}`"),
        Some(w) => format!(
            "--trace-window {w}: the trace would hold more than {limit} events: record a narrower window with `{usage}`"
        ),
    }
}

/// Parses `--trace-window A..B`.
fn parse_trace_window(text: &str) -> Result<std::ops::Range<u64>, Failure> {
    trace::parse_window(text).map_err(|e| Failure(e.replacen("--cycles", "--trace-window", 1)))
}

/// The one run of `run` and `trace`, in a trace: draw 0.
fn single_run(program: &Program) -> [Option<trace::TracedRun<'_>>; 1] {
    [Some(trace::TracedRun { name: "shadercore core".into(), program })]
}

fn chrome_bytes(
    rec: &trace::Recorder,
    runs: &[Option<trace::TracedRun>],
    slots: usize,
    command: Traced,
    window: Option<&str>,
) -> Result<Vec<u8>, Failure> {
    if rec.overflow {
        return Err(Failure(trace_too_large(command, window)));
    }
    let doc = trace::chrome_trace(rec, runs, slots).map_err(Failure)?;
    Ok((serde_json::to_string(&doc)? + "\n").into_bytes())
}

fn cmd_run(
    program_path: &Path,
    batch_path: &Path,
    core: &CoreArgs,
    out: Option<&Path>,
    image: Option<&Path>,
    trace_path: Option<&Path>,
    trace_window: Option<&str>,
) -> Result<(), Failure> {
    let s = settings(core)?;
    if trace_path.is_some() && s.mode != Mode::Cycle {
        return Err(Failure("--trace records cycles: it needs --mode cycle".into()));
    }
    let recorded = trace_window.map(parse_trace_window).transpose()?.unwrap_or(0..u64::MAX);
    let (program, batch, kernel) = prepare(program_path, batch_path)?;
    if image.is_some() && batch.image_size.is_none() {
        return Err(Failure(format!(
            "{}: --image needs a batch with \"width\" and \"height\", and this one gives only \"fragments\"",
            batch_path.display()
        )));
    }
    let Executed { outputs, stats, cycle, estimate } = if trace_path.is_some() {
        let mut rec = trace::Recorder::new(recorded, usize::MAX);
        let r = execute(&kernel, &batch, &s, &mut rec, program_path, batch_path)?;
        let slots = r.cycle.as_ref().map_or(1, |c| c.contexts);
        if let Some(path) = trace_path {
            write_file(path, &chrome_bytes(&rec, &single_run(&program), slots, Traced::Run, trace_window)?)?;
        }
        r
    } else {
        execute(&kernel, &batch, &s, &mut NoObserver, program_path, batch_path)?
    };
    // Build every output in memory first, so a failure leaves no file behind.
    let json_bytes = match out {
        Some(_) => {
            let mut doc = shadercore_batch::output_json(&outputs, &stats, cycle.as_ref());
            let modelled = shadercore_core::run::modelled(&kernel, &batch, (s.mode == Mode::Cycle).then_some(&s.cycle));
            if let Some(obj) = doc["stats"].as_object_mut() {
                obj.insert("modelled".into(), serde_json::json!(modelled));
                if let Some(e) = &estimate {
                    obj.insert("mode".into(), serde_json::json!(e.method));
                    obj.insert("estimate".into(), serde_json::json!(e));
                    obj.insert(
                        "exact".into(),
                        serde_json::json!(
                            "every count (issued, lane_ops, texels, ...) is exact, from functional execution"
                        ),
                    );
                }
            }
            Some(serde_json::to_string(&doc)? + "\n")
        }
        None => None,
    };
    let png_bytes = match (image, batch.image_size) {
        (Some(_), Some((w, h))) => {
            Some(shadercore_batch::image::encode_png(w, h, &shadercore_batch::outputs_rgba8(&outputs))?)
        }
        _ => None,
    };
    if let (Some(path), Some(bytes)) = (out, json_bytes) {
        write_file(path, bytes.as_bytes())?;
    }
    if let (Some(path), Some(bytes)) = (image, png_bytes) {
        write_file(path, &bytes)?;
    }
    print!("{}", stats_table(&program_path.display().to_string(), &stats, cycle.as_ref()));
    if let Some(e) = &estimate {
        print!("{}", estimate_table(e));
    }
    Ok(())
}

fn cmd_screen(
    program_path: &Path,
    screen_path: &Path,
    core: &CoreArgs,
    image: Option<&Path>,
    stats_path: Option<&Path>,
    (warmup, frames): (u64, u64),
    threads: Option<u64>,
) -> Result<(), Failure> {
    let s = settings(core)?;
    if !matches!(s.mode, Mode::Functional | Mode::Cycle) {
        return Err(Failure(
            "screen: --mode must be functional or cycle (the analytical and sampled estimates need a batch; use `run`)"
                .into(),
        ));
    }
    let program = load_program(program_path)?;
    let screen = shadercore_scene::screen::load_screen(screen_path)?;
    let kernel = Kernel::compile(&program, &screen.uniforms).map_err(|errors| {
        let list: Vec<String> = errors.iter().map(|e| format!("{}: {e}", program_path.display())).collect();
        Failure(list.join("\n"))
    })?;
    let fail = |e: shadercore_core::RunError| Failure(format!("{}: {e}", program_path.display()));
    // Every frame shades the screen's pixels with the same copies.
    let pixels = screen.width as usize * screen.height as usize;
    let fragments = pixels.saturating_mul((warmup + frames) as usize);
    let prepared = shadercore_core::run::prepare_textures_for(&kernel, &screen.uniforms, fragments).map_err(fail)?;
    // The cycle model is one simulated core, so it runs on one thread.
    let threads = match (s.mode, threads) {
        (Mode::Cycle, _) => 1,
        (_, Some(n)) => n as usize,
        (_, None) => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let pool = (threads > 1).then_some(&pool);
    // One framebuffer for every frame, as a GPU keeps its render target.
    let mut target = shadercore_scene::screen::CycleTarget::default();
    let frame = |target: &mut shadercore_scene::screen::CycleTarget| -> Result<(Stats, Option<CycleStats>), Failure> {
        if s.mode == Mode::Cycle {
            let mut observer = shadercore_core::cycle::NoObserver;
            let (stats, cycle) = shadercore_scene::screen::render_screen_cycle_into(
                &kernel,
                &screen,
                &prepared,
                &s.run,
                &s.cycle,
                &mut observer,
                target,
            )
            .map_err(fail)?;
            Ok((stats, Some(cycle)))
        } else {
            let stats = shadercore_scene::screen::render_screen_into(
                &kernel,
                &screen,
                &prepared,
                &s.run,
                pool,
                &mut target.pixels,
            )
            .map_err(fail)?;
            Ok((stats, None))
        }
    };
    for _ in 0..warmup {
        frame(&mut target)?;
    }
    let start = std::time::Instant::now();
    let mut run = frame(&mut target)?;
    for _ in 1..frames {
        run = frame(&mut target)?;
    }
    let seconds = start.elapsed().as_secs_f64();
    let (stats, cycle) = run;
    let framebuffer = target.pixels;
    let pixels = screen.width as f64 * screen.height as f64;
    let per_second = stats.fragments as f64 * frames as f64 / seconds;
    let png = match image {
        Some(_) => Some(shadercore_batch::image::encode_png(
            screen.width,
            screen.height,
            &shadercore_scene::screen::rgba_bytes(&framebuffer),
        )?),
        None => None,
    };
    let stats_bytes = match stats_path {
        Some(_) => {
            let mut doc = serde_json::json!({ "stats": serde_json::to_value(&stats)? });
            if let Some(c) = &cycle {
                doc["cycle"] = serde_json::to_value(c)?;
            }
            doc["timing"] = serde_json::json!({
                "frames": frames,
                "warmup_frames": warmup,
                "seconds": seconds,
                "threads": threads,
                "fragments_per_frame": stats.fragments,
                "fragments_per_second": per_second,
                "covers": "rasterization, shading and framebuffer writes; not file parsing or PNG encoding",
            });
            Some(serde_json::to_string_pretty(&doc)? + "\n")
        }
        None => None,
    };
    if let (Some(path), Some(bytes)) = (image, png) {
        write_file(path, &bytes)?;
    }
    if let (Some(path), Some(bytes)) = (stats_path, stats_bytes) {
        write_file(path, bytes.as_bytes())?;
    }
    print!("{}", stats_table(&program_path.display().to_string(), &stats, cycle.as_ref()));
    println!(
        "  {}x{}: {} fragments ({:.1}% of the pixels) per frame, {frames} frame(s) in {seconds:.3} s on {threads} thread(s){}",
        screen.width,
        screen.height,
        stats.fragments,
        100.0 * stats.fragments as f64 / pixels,
        if warmup > 0 { format!(", after {warmup} untimed warm-up frame(s)") } else { String::new() }
    );
    println!("fragments/s: {per_second:.0}");
    Ok(())
}

fn estimate_table(e: &shadercore_core::fidelity::CycleEstimate) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let iv = |x: &shadercore_core::fidelity::Estimate| {
        if x.low == x.high {
            format!("{:.0}", x.value)
        } else {
            format!("{:.0} (95% interval {:.0}..{:.0})", x.value, x.low, x.high)
        }
    };
    let _ = writeln!(t, "  {} estimate: {}", e.method, e.how);
    let _ = writeln!(t, "  cycles (est.)    {}", iv(&e.cycles));
    let _ = writeln!(t, "  issue util. est. {:.1}%", e.issue_utilization.value * 100.0);
    let stalls: Vec<String> = e.stall_cycles.iter().map(|(k, v)| format!("{k} {}", iv(v))).collect();
    let _ = writeln!(t, "  stalls (est.)    {}", stalls.join(", "));
    t
}

fn cmd_trace(
    program_path: &Path,
    batch_path: &Path,
    core: &CoreArgs,
    group: usize,
    cycles: &str,
    trace_path: Option<&Path>,
    trace_window: Option<&str>,
) -> Result<(), Failure> {
    let mut s = settings(core)?;
    s.mode = Mode::Cycle;
    let window = trace::parse_window(cycles)?;
    if window.end - window.start > trace::MAX_TIMELINE_CYCLES {
        return Err(Failure(format!(
            "--cycles {cycles}: the timeline shows at most {} cycles; use --trace FILE for the whole run",
            trace::MAX_TIMELINE_CYCLES
        )));
    }
    let (program, batch, kernel) = prepare(program_path, batch_path)?;
    let groups = batch.fragments.div_ceil(s.run.lanes);
    if group >= groups.max(1) {
        return Err(Failure(format!(
            "--group {group}: the batch has {groups} groups of {} lanes (0..{groups})",
            s.run.lanes
        )));
    }
    // The recorder keeps the timeline's window and, for --trace, the whole run or the --trace-window.
    let recorded = match (trace_path, trace_window) {
        (Some(_), Some(t)) => {
            let w = parse_trace_window(t)?;
            w.start.min(window.start)..w.end.max(window.end)
        }
        (Some(_), None) => 0..u64::MAX,
        (None, _) => window.clone(),
    };
    let mut rec = trace::Recorder::new(recorded, group);
    let Executed { stats, cycle, .. } = execute(&kernel, &batch, &s, &mut rec, program_path, batch_path)?;
    let cycle = cycle.ok_or_else(|| Failure("internal error: the trace did not run in cycle mode".into()))?;
    if let Some(path) = trace_path {
        write_file(path, &chrome_bytes(&rec, &single_run(&program), cycle.contexts, Traced::Trace, trace_window)?)?;
    }
    let quads = shadercore_core::batch::Layout::new(&batch, s.run.lanes).has_quads();
    print!("{}", trace::group_listing(&rec, &program, s.run.lanes, batch.fragments, quads));
    println!();
    rec.window = window;
    print!("{}", trace::timeline(&rec, cycle.contexts));
    println!();
    print!("{}", stats_table(&program_path.display().to_string(), &stats, Some(&cycle)));
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_render(
    scene_path: &Path,
    image: Option<&Path>,
    core: &CoreArgs,
    stats_path: Option<&Path>,
    trace_path: Option<&Path>,
    trace_window: Option<&str>,
    affine: bool,
    threads: Option<u64>,
) -> Result<(), Failure> {
    use shadercore_scene::raster::RasterOptions;
    use shadercore_scene::render::{compose_rgba8_on, prepare_to_shade_on, shade_on, RenderOptions};
    let s = settings(core)?;
    if matches!(s.mode, Mode::Analytical | Mode::Sampled) {
        return Err(Failure(
            "render runs --mode functional or cycle; use `tradeoff` to compare the other modes".into(),
        ));
    }
    if trace_path.is_some() && s.mode == Mode::Functional {
        return Err(Failure("--trace records cycles: it needs --mode cycle".into()));
    }
    let recorded = match (trace_path, trace_window) {
        (None, _) => 0..0,
        (Some(_), None) => 0..u64::MAX,
        (Some(_), Some(w)) => parse_trace_window(w)?,
    };
    let scene = shadercore_scene::scene::load_scene(scene_path)?;
    let options = RenderOptions {
        run: s.run,
        cycle: (s.mode == Mode::Cycle).then_some(s.cycle),
        raster: RasterOptions { affine, cull_back_faces: false },
    };
    let threads = threads.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |n| n as usize);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let start = std::time::Instant::now();
    // The batches take the fragments' values; compositing reads only the positions.
    let mut prepared = prepare_to_shade_on(&scene, &options, (threads > 1).then_some(&pool)).map_err(Failure)?;
    let preparing_seconds = start.elapsed().as_secs_f64();
    let mut rec = trace::Recorder::new(recorded, usize::MAX);
    let start = std::time::Instant::now();
    let mut rendered =
        shade_on(&scene, &prepared, &options, &mut rec, (threads > 1).then_some(&pool)).map_err(Failure)?;
    let shading_seconds = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let (w, h) = (prepared.width, prepared.height);
    // Composed only for an image, and straight to its bytes.
    let png = image.map(|_| compose_rgba8_on(&scene, &prepared, &rendered.outputs, (threads > 1).then_some(&pool)));
    // The fragments' positions, their batches and outputs are freed on a
    // thread of their own, while this one encodes and writes: blocks past
    // the heap's 32 MiB go back to the kernel, whose unmapping is serial
    // (left to the exit it was a twentieth of a two-thread render). What is
    // left reads only:
    let drawn: Vec<(usize, bool)> = prepared.draws.iter().map(|d| (d.material, !d.fragments.is_empty())).collect();
    let heavy = (std::mem::take(&mut prepared.draws), std::mem::take(&mut rendered.outputs));
    let freeing = std::thread::spawn(move || drop(heavy));
    let png = match png {
        Some(rgba) => Some(shadercore_batch::image::encode_png(w, h, &rgba)?),
        None => None,
    };
    let encoding_seconds = start.elapsed().as_secs_f64();
    let mut stats_value = serde_json::json!(rendered.stats);
    if let (Some(c), serde_json::Value::Object(obj)) = (&rendered.cycle, &mut stats_value) {
        if let serde_json::Value::Object(extra) = serde_json::json!(c) {
            obj.extend(extra);
        }
    }
    let doc = serde_json::json!({
        "stats": stats_value,
        "raster": prepared.raster,
        "modelled": prepared.modelled,
    });
    if let (Some(path), Some(bytes)) = (image, png) {
        write_file(path, &bytes)?;
    }
    if let Some(path) = stats_path {
        write_file(path, (serde_json::to_string_pretty(&doc)? + "\n").as_bytes())?;
    }
    if let Some(path) = trace_path {
        let slots = rendered.cycle.as_ref().map_or(1, |c| c.contexts);
        // One process per draw that ran (pid: the draw's index), its instructions from its material's program.
        let runs: Vec<Option<trace::TracedRun>> = drawn
            .iter()
            .enumerate()
            .map(|(k, &(material, shaded))| {
                let program = prepared.programs[material].as_ref().filter(|_| shaded)?;
                let m = &scene.materials[material];
                let material = if m.name.is_empty() { String::new() } else { format!(" (material \"{}\")", m.name) };
                Some(trace::TracedRun { name: format!("draw {k}: {}{material}", m.program_path.display()), program })
            })
            .collect();
        write_file(path, &chrome_bytes(&rec, &runs, slots, Traced::Render, trace_window)?)?;
    }
    let r = &prepared.raster;
    println!(
        "{}: {}x{}, {} draws; {} triangles ({} clipped by the near plane, {} culled, {} outside), \
         {} pixels covered, {} hidden by the depth test (never shaded), {} fragments shaded in {} quads with {} helper lanes",
        scene_path.display(),
        w,
        h,
        drawn.len(),
        r.triangles,
        r.clipped,
        r.culled,
        r.outside,
        r.pixels_covered,
        r.depth_rejected,
        r.fragments,
        r.quads,
        r.helper_lanes
    );
    println!("modelled: {}", prepared.modelled.join("; "));
    print!("{}", stats_table(&scene_path.display().to_string(), &rendered.stats, rendered.cycle.as_ref()));
    let used = if rendered.cycle.is_some() { 1 } else { threads };
    println!("shading: {shading_seconds:.4} s on {used} thread(s) (the core's work; not parsing, rasterizing or PNG encoding)");
    println!(
        "other work: {preparing_seconds:.4} s shadow maps, depth pre-pass, rasterization and binding, \
         {encoding_seconds:.4} s compositing and PNG encoding, on {threads} thread(s)"
    );
    // A thread that panicked freeing memory has nothing to report.
    let _ = freeing.join();
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_tradeoff(
    scene_path: &Path,
    modes: &[Mode],
    precisions: &[PrecisionArg],
    filters: &[String],
    reps: usize,
    size: Option<&str>,
    core: &CoreArgs,
    json: Option<&Path>,
    csv: Option<&Path>,
) -> Result<(), Failure> {
    use tradeoff::{FilterChoice, ModeName, Request};
    let s = settings(core)?;
    let mut scene = shadercore_scene::scene::load_scene(scene_path)?;
    use shadercore_scene::scene::MAX_IMAGE_SIDE as MAX_SIDE;
    if let Some(sz) = size {
        let parsed = sz.split_once('x').and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)));
        match parsed {
            Some((w, h)) if (1..=MAX_SIDE).contains(&(w as u64)) && (1..=MAX_SIDE).contains(&(h as u64)) => {
                scene.camera.width = w;
                scene.camera.height = h;
            }
            _ => {
                return Err(Failure(format!(
                    "--size: expected WxH with sides 1..={MAX_SIDE}, such as 1024x1024, found '{sz}'"
                )))
            }
        }
    }
    let modes: Vec<ModeName> = if modes.is_empty() {
        vec![ModeName::Functional, ModeName::Analytical, ModeName::Sampled, ModeName::Cycle]
    } else {
        modes
            .iter()
            .map(|m| match m {
                Mode::Functional => ModeName::Functional,
                Mode::Analytical => ModeName::Analytical,
                Mode::Sampled => ModeName::Sampled,
                Mode::Cycle => ModeName::Cycle,
            })
            .collect()
    };
    let precisions: Vec<shadercore_core::Precision> = if precisions.is_empty() {
        vec![shadercore_core::Precision::F32]
    } else {
        precisions
            .iter()
            .map(|p| match p {
                PrecisionArg::F32 => shadercore_core::Precision::F32,
                PrecisionArg::F16 => shadercore_core::Precision::F16,
                PrecisionArg::Fast => shadercore_core::Precision::Fast,
            })
            .collect()
    };
    let mut fs = Vec::new();
    for f in if filters.is_empty() { vec!["as-is".to_string()] } else { filters.to_vec() } {
        fs.push(FilterChoice::parse("--filters", &f).map_err(Failure)?);
    }
    let req = Request { modes, precisions, filters: fs, reps };
    let rows = tradeoff::tradeoff_scene(&scene, &req, s.run, s.cycle, s.sample).map_err(Failure)?;
    let json_text = serde_json::to_string_pretty(&rows)? + "\n";
    if let Some(p) = json {
        write_file(p, json_text.as_bytes())?;
    }
    if let Some(p) = csv {
        write_file(p, tradeoff::csv(&rows).as_bytes())?;
    }
    println!(
        "{}: {}x{}, {} lanes, {} contexts, texture latency {}; baseline: cycle mode, f32, the scene's filters",
        scene_path.display(),
        scene.camera.width,
        scene.camera.height,
        s.run.lanes,
        s.cycle.contexts,
        s.cycle.tex_latency
    );
    print!("{}", tradeoff::table(&rows));
    Ok(())
}

fn cmd_filters(
    program_path: &Path,
    batch_path: &Path,
    core: &CoreArgs,
    image: Option<&Path>,
    json: Option<&Path>,
) -> Result<(), Failure> {
    // A finite texture rate by default, so that a filter's texels show in its cycles.
    let s = settings_with(core, CycleConfig { tex_rate: Some(filters::DEFAULT_TEX_RATE), ..CycleConfig::default() })?;
    let (program, batch, _) = prepare(program_path, batch_path)?;
    let c = filters::compare(&program, &batch, &s.run, &s.cycle)
        .map_err(|e| Failure(format!("{}: {e}", program_path.display())))?;
    let png = match image {
        Some(_) => {
            let (w, h, rgba) = filters::side_by_side(&c);
            Some(shadercore_batch::image::encode_png(w, h, &rgba)?)
        }
        None => None,
    };
    let doc = serde_json::to_string_pretty(&c.rows)? + "\n";
    if let (Some(path), Some(bytes)) = (image, png) {
        write_file(path, &bytes)?;
    }
    if let Some(path) = json {
        write_file(path, doc.as_bytes())?;
    }
    println!(
        "{}: {}x{} fragments, {} lanes, {} contexts, texture latency {}, rate {}; ground truth: footprint average (f64)",
        program_path.display(),
        c.width,
        c.height,
        s.run.lanes,
        s.cycle.contexts,
        s.cycle.tex_latency,
        s.cycle.tex_rate.map_or("unbounded".to_string(), |r| format!("{r} texels/cycle"))
    );
    print!("{}", filters::table(&c.rows));
    Ok(())
}

fn stats_table(name: &str, s: &Stats, cycle: Option<&CycleStats>) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let mode = if cycle.is_some() { "cycle" } else { "functional" };
    let _ = writeln!(t, "{name}: {} fragments on {} lanes, {} groups ({mode} mode)", s.fragments, s.lanes, s.groups);
    if let Some(c) = cycle {
        let k = &c.config;
        let rate = k.tex_rate.map_or("unbounded".to_string(), |r| format!("{r} texels/cycle"));
        let residency = if c.residency_per_draw.is_empty() {
            format!("{} resident contexts ({} registers each)", c.contexts, c.registers_per_context)
        } else {
            // Draws whose programs need different registers fit different numbers of contexts.
            let draws: Vec<String> = c
                .residency_per_draw
                .iter()
                .map(|[n, r]| format!("{n} ({r} register{} each)", if *r == 1 { "" } else { "s" }))
                .collect();
            format!("resident contexts per draw: {}", draws.join(", "))
        };
        let _ = writeln!(
            t,
            "  core             {residency}, {:?}, {:?}, texture latency {}, rate {rate}",
            k.scheduler, k.policy, k.tex_latency
        );
        let _ = writeln!(t, "  cycles           {}", c.cycles);
        let _ = writeln!(t, "  issue util.      {:.1}%  (issued / cycles)", c.issue_utilization * 100.0);
        let _ = writeln!(t, "  ALU util.        {:.1}%  (lane ops / (cycles x lanes))", c.alu_utilization * 100.0);
        let st = &c.stall_cycles;
        let _ = writeln!(
            t,
            "  stall cycles     {} = texture wait {}, texture queue {}, ALU wait {}, drain {}, launch {}, switch {}",
            st.total(),
            st.texture_wait,
            st.texture_queue,
            st.alu_wait,
            st.drain,
            st.launch,
            st.switch
        );
        let per: Vec<String> = c.context_issued.iter().map(|n| n.to_string()).collect();
        let _ = writeln!(t, "  issued/context   {}", per.join(" "));
        if let (Some(cs), Some(cc)) = (&c.cache, &k.cache) {
            let _ = writeln!(
                t,
                "  texture cache    {} sets x {} ways of {}x{} texels; {} of {} lines hit ({:.1}%), {} of {} requests missed",
                cc.sets,
                cc.ways,
                cc.tile,
                cc.tile,
                cs.hits,
                cs.accesses,
                100.0 * cs.hits as f64 / cs.accesses.max(1) as f64,
                cs.requests_missed,
                cs.requests
            );
        }
    }
    let _ = writeln!(t, "  issued           {}", s.issued);
    let _ = writeln!(t, "  lane ops         {}", s.lane_ops);
    let _ = writeln!(t, "  SIMD efficiency  {:.1}%", s.simd_efficiency * 100.0);
    let _ = writeln!(t, "  branches         {} uniform, {} divergent", s.branches.uniform, s.branches.divergent);
    let _ = writeln!(t, "  texture          {} requests, {} texels", s.texture_requests, s.texels);
    if !s.samples.is_empty() {
        let kinds: Vec<String> = s.samples.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let mut lods: Vec<(i32, String)> =
            s.lod_histogram.iter().map(|(k, v)| (k.parse::<i32>().unwrap_or(-1), format!("{k}:{v}"))).collect();
        lods.sort();
        let lods: Vec<String> = lods.into_iter().map(|(_, s)| s).collect();
        let _ = writeln!(t, "  lane samples     {}; by LOD {}", kinds.join(", "), lods.join(" "));
    }
    if s.helper_lanes > 0 {
        let _ = writeln!(t, "  helper lanes     {} ({} lane ops)", s.helper_lanes, s.helper_lane_ops);
    }
    if s.killed > 0 {
        let _ = writeln!(t, "  killed           {} fragments", s.killed);
    }
    let hist: Vec<String> =
        s.active_lanes_histogram.iter().enumerate().filter(|(_, &n)| n > 0).map(|(k, n)| format!("{k}:{n}")).collect();
    let _ = writeln!(t, "  active lanes     {}", hist.join(" "));
    let ops: Vec<String> = s.opcodes.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let _ = writeln!(t, "  opcodes          {}", ops.join(", "));
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn the_trace_size_error_names_the_subcommand_run_and_a_window_flag_it_takes() {
        for (command, name) in [(Traced::Run, "run"), (Traced::Trace, "trace"), (Traced::Render, "render")] {
            let message = trace_too_large(command, None);
            assert!(message.starts_with("the trace would hold more than 2000000 events"), "{message}");
            let usage = command.windowed_usage();
            assert!(message.ends_with(&format!("`{usage}`")), "{message}");
            assert!(usage.starts_with(&format!("shadercore {name} ")), "{usage}");
            // The advice is a command line the subcommand accepts, once its placeholders are filled in.
            let args = usage.split_whitespace().map(|w| if w == "A..B" { "1000..5000" } else { w });
            let cli = Cli::try_parse_from(args).unwrap_or_else(|e| panic!("{usage}: {e}"));
            let window = match cli.command {
                Command::Run { trace_window, .. } if command == Traced::Run => trace_window,
                Command::Trace { trace_window, .. } if command == Traced::Trace => trace_window,
                Command::Render { trace_window, .. } if command == Traced::Render => trace_window,
                _ => panic!("{usage}: parsed as another subcommand"),
            };
            assert_eq!(window.as_deref(), Some("1000..5000"));
            let narrower = trace_too_large(command, Some("0..99999999"));
            assert!(narrower.starts_with("--trace-window 0..99999999: the trace would hold more than"), "{narrower}");
            assert!(narrower.contains("a narrower window") && narrower.ends_with(&format!("`{usage}`")), "{narrower}");
        }
    }

    /// Set in the environment of the child the panic-hook test starts: the payload kind to panic with.
    const PANIC_CHILD: &str = "SHADERCORE_TEST_PANIC_HOOK_CHILD";
    const PANIC_TEST: &str = "tests::the_panic_hook_prints_one_line_without_a_backtrace_and_exits_with_status_3";

    /// Panics with `payload` if there is one; returns the line of that panic.
    fn deliberate_panic<M: std::any::Any + Send>(payload: Option<M>) -> u32 {
        let line = line!() + 2;
        if let Some(p) = payload {
            std::panic::panic_any(p);
        }
        line
    }

    /// No path of the CLI panics on purpose, so the test runs itself again as a child
    /// that installs main()'s hook and panics; the parent checks what the child printed.
    #[test]
    fn the_panic_hook_prints_one_line_without_a_backtrace_and_exits_with_status_3() {
        if let Ok(kind) = std::env::var(PANIC_CHILD) {
            install_panic_hook();
            match kind.as_str() {
                "str" => deliberate_panic(Some("a deliberate panic with a &str payload")),
                _ => deliberate_panic(Some(format!("a deliberate panic with a {} payload", "String"))),
            };
            unreachable!("the hook exits the process");
        }
        let line = deliberate_panic::<()>(None);
        for (kind, what) in
            [("str", "a deliberate panic with a &str payload"), ("string", "a deliberate panic with a String payload")]
        {
            let exe = std::env::current_exe().unwrap();
            let out = std::process::Command::new(exe)
                // --nocapture: the hook's eprintln! must reach the real stderr, not the harness's buffer.
                .args(["--exact", PANIC_TEST, "--nocapture", "--test-threads", "1"])
                .env(PANIC_CHILD, kind)
                .env("RUST_BACKTRACE", "1")
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(EXIT_INTERNAL), "{kind}: {}\n{stderr}", out.status);
            assert_eq!(
                stderr,
                format!("shadercore: internal error (a bug, please report it) at {}:{line}: {what}\n", file!()),
                "{kind}"
            );
            for banned in ["stack backtrace", "RUST_BACKTRACE", "panicked"] {
                assert!(!stderr.contains(banned), "{kind}: '{banned}' in\n{stderr}");
            }
        }
    }
}
