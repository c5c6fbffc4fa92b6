//! `shadercore sweep` and `shadercore merge`: every point of a grid of core
//! parameters, run in parallel (rayon), one CSV row per point with all its
//! parameters and all its statistics, in a fixed order whatever the thread
//! count; rows are written within milliseconds of every earlier point being
//! done, so an interrupted sweep leaves complete rows that `--resume` keeps. `--shard K/N`
//! runs every N-th point for a batch scheduler, `merge` puts shards together.

use crate::tradeoff::FilterChoice;
use crate::{CoreArgs, Failure, Mode, PolicyArg, PrecisionArg, Rate, SchedulerArg, Settings};

use shadercore_core::cycle::{limits, run_cycle, CycleConfig, NoObserver, Scheduler, TexturePolicy};
use shadercore_core::{run_kernel, Batch, Kernel, Stats};
use shadercore_isa::Program;
use shadercore_texture::{Filter, MipMode};
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest grid a sweep accepts, in points (before `--shard`).
pub const MAX_POINTS: usize = 100_000;

/// How often the writing thread takes the finished rows: rows finished in
/// the last interval before an interruption are run again by `--resume`.
const ROW_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// The columns that identify a point, after `point`, `points` and `grid`.
pub const PARAM_COLUMNS: [&str; 24] = [
    "input",
    "batch",
    "mode",
    "precision",
    "filter",
    "scheduler",
    "policy",
    "lanes",
    "contexts",
    "tex_latency",
    "tex_rate",
    "divergence",
    "divergence_input",
    "divergence_seed",
    "register_file",
    "switch_cost",
    "launch_cost",
    "alu_latency",
    "max_issues",
    "cache",
    "sample_rate",
    "sampling",
    "sample_seed",
    "chunk_groups",
];

/// The statistics of a point.
pub const STAT_COLUMNS: [&str; 31] = [
    "fragments",
    "groups",
    "issued",
    "lane_ops",
    "simd_efficiency",
    "texels",
    "texture_requests",
    "branches_uniform",
    "branches_divergent",
    "killed",
    "helper_lanes",
    "taken_fraction",
    "resident_contexts",
    "registers_per_context",
    "cycles",
    "cycles_low",
    "cycles_high",
    "issue_utilization",
    "alu_utilization",
    "stall_texture_wait",
    "stall_texture_queue",
    "stall_alu_wait",
    "stall_drain",
    "stall_launch",
    "stall_switch",
    "cycles_per_fragment",
    "texels_per_fragment",
    "alu_per_sample",
    "predicted_utilization",
    "cache_hits",
    "cache_accesses",
];

/// Columns that hold text; every other column holds a number or nothing.
const TEXT_COLUMNS: [&str; 12] = [
    "grid",
    "input",
    "batch",
    "mode",
    "precision",
    "filter",
    "scheduler",
    "policy",
    "tex_rate",
    "divergence_input",
    "cache",
    "sampling",
];

/// The header row.
pub fn header() -> Vec<String> {
    ["point", "points", "grid"]
        .iter()
        .chain(PARAM_COLUMNS.iter())
        .chain(STAT_COLUMNS.iter())
        .map(|s| s.to_string())
        .collect()
}

const PREFIX: usize = 3;

/// A list of unsigned values: `8,16,32`, an inclusive range `1..16`, or `0..100:10`.
#[derive(Clone, Debug)]
pub struct UAxis(pub Vec<u64>);

fn parse_u(name: &str, text: &str, range: std::ops::RangeInclusive<u64>) -> Result<Vec<u64>, String> {
    let num = |s: &str| -> Result<u64, String> {
        s.trim().parse::<u64>().map_err(|_| format!("expected a whole number, found '{}'", s.trim()))
    };
    let check = |v: u64| -> Result<u64, String> {
        if range.contains(&v) {
            Ok(v)
        } else {
            Err(format!("{name} must be {}..={}, found {v}", range.start(), range.end()))
        }
    };
    let mut out = Vec::new();
    for item in items(text)? {
        if let Some((a, rest)) = item.split_once("..") {
            let (b, step) = match rest.split_once(':') {
                Some((b, s)) => (b, Some(s)),
                None => (rest, None),
            };
            let (a, b) = (check(num(a)?)?, check(num(b)?)?);
            let step = step.map(num).transpose()?.unwrap_or(1);
            if step == 0 {
                return Err(format!("'{item}': the step must be at least 1"));
            }
            if a > b {
                return Err(format!("'{item}' is empty: a range a..b needs a <= b (both ends included)"));
            }
            let mut v = a;
            while v <= b {
                out.push(v);
                v += step;
            }
        } else {
            out.push(check(num(item)?)?);
        }
    }
    no_repeats(&out)?;
    Ok(out)
}

/// The comma-separated items of a list, none empty.
fn items(text: &str) -> Result<Vec<&str>, String> {
    if text.trim().is_empty() {
        return Err("an empty list: expected values such as 1,2,4 or a range such as 1..16".into());
    }
    let list: Vec<&str> = text.split(',').map(str::trim).collect();
    if list.iter().any(|s| s.is_empty()) {
        return Err(format!("'{text}' has an empty item"));
    }
    Ok(list)
}

fn no_repeats<T: PartialEq + std::fmt::Debug>(v: &[T]) -> Result<(), String> {
    for (i, x) in v.iter().enumerate() {
        if v[..i].contains(x) {
            return Err(format!("{x:?} appears twice: every value of an axis must be different"));
        }
    }
    Ok(())
}

fn lanes_axis(t: &str) -> Result<UAxis, String> {
    let r = shadercore_core::LANES;
    parse_u("lanes", t, *r.start() as u64..=*r.end() as u64).map(UAxis)
}
fn contexts_axis(t: &str) -> Result<UAxis, String> {
    parse_u("contexts", t, limits::CONTEXTS).map(UAxis)
}
fn latency_axis(t: &str) -> Result<UAxis, String> {
    parse_u("tex_latency", t, limits::TEX_LATENCY).map(UAxis)
}

/// Texture rates: numbers, ranges, and `unbounded`.
#[derive(Clone, Debug)]
pub struct RateAxis(pub Vec<Option<u64>>);

fn rate_axis(t: &str) -> Result<RateAxis, String> {
    let mut out = Vec::new();
    for item in items(t)? {
        if item == "unbounded" {
            out.push(None);
        } else {
            out.extend(parse_u("tex_rate", item, limits::TEX_RATE)?.into_iter().map(Some));
        }
    }
    no_repeats(&out)?;
    Ok(RateAxis(out))
}

/// Fractions in [0, 1]: `0,0.25,0.5` or `0..1:0.125` (the step is required).
#[derive(Clone, Debug)]
pub struct FracAxis(pub Vec<f64>);

fn frac_axis(t: &str) -> Result<FracAxis, String> {
    let num = |s: &str| -> Result<f64, String> {
        match s.trim().parse::<f64>() {
            Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
            _ => Err(format!("expected a fraction in [0, 1], found '{}'", s.trim())),
        }
    };
    let mut out = Vec::new();
    for item in items(t)? {
        if let Some((a, rest)) = item.split_once("..") {
            let Some((b, s)) = rest.split_once(':') else {
                return Err(format!("'{item}': a range of fractions needs a step, such as 0..1:0.125"));
            };
            let (a, b) = (num(a)?, num(b)?);
            let step = s.trim().parse::<f64>().ok().filter(|s| *s > 0.0 && s.is_finite());
            let Some(step) = step else {
                return Err(format!("'{item}': the step must be a positive number, found '{}'", s.trim()));
            };
            if a > b {
                return Err(format!("'{item}' is empty: a range a..b:step needs a <= b"));
            }
            let n = ((b - a) / step + 1e-9).floor() as u64;
            if n > 10_000 {
                return Err(format!("'{item}' has more than 10000 values"));
            }
            // Rounded to 12 decimals, so that 0..1:0.1 gives 0.3 and not 0.30000000000000004.
            out.extend((0..=n).map(|k| ((a + k as f64 * step) * 1e12).round() / 1e12));
        } else {
            out.push(num(item)?);
        }
    }
    no_repeats(&out)?;
    Ok(FracAxis(out))
}

/// `K/N`: run the points i with i mod N = K − 1.
#[derive(Clone, Copy, Debug)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

fn parse_shard(t: &str) -> Result<Shard, String> {
    let bad = || format!("expected K/N with 1 <= K <= N <= {MAX_POINTS}, such as 2/8, found '{t}'");
    let (k, n) = t.split_once('/').ok_or_else(bad)?;
    let (k, n) = (k.trim().parse::<usize>().map_err(|_| bad())?, n.trim().parse::<usize>().map_err(|_| bad())?);
    if k == 0 || k > n || n > MAX_POINTS {
        return Err(bad());
    }
    Ok(Shard { k, n })
}

/// `shadercore sweep`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    /// A program (.sasm or assembled .json) or a scene (*.scene.json).
    pub input: PathBuf,
    /// The program's batch [default: the program's sibling NAME.batch.json].
    #[arg(long, value_name = "FILE")]
    pub batch: Option<PathBuf>,
    /// Lanes axis, 8..=64: a list 8,16,32,64, a range 8..64 (inclusive) or 8..64:8 [default: 8]
    #[arg(long, value_name = "LIST", value_parser = lanes_axis)]
    pub lanes: Option<UAxis>,
    /// Context slots axis, 1..=64, e.g. 1..16 [default: 4]
    #[arg(long, value_name = "LIST", value_parser = contexts_axis)]
    pub contexts: Option<UAxis>,
    /// Texture latency axis, 1..=100000, e.g. 100,400,1000 [default: 200]
    #[arg(long, value_name = "LIST", value_parser = latency_axis)]
    pub tex_latency: Option<UAxis>,
    /// Texture rate axis: texels per cycle 1..=65536 or 'unbounded' [default: unbounded]
    #[arg(long, value_name = "LIST", value_parser = rate_axis)]
    pub tex_rate: Option<RateAxis>,
    /// Scheduler axis: lrr, gto [default: gto]
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    pub scheduler: Vec<SchedulerArg>,
    /// Texture policy axis: scoreboard, stall-on-issue [default: scoreboard]
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    pub policy: Vec<PolicyArg>,
    /// Filter axis: as-is (the batch's or scene's samplers), nearest, bilinear, trilinear [default: as-is]
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub filter: Vec<String>,
    /// Fidelity mode axis: cycle, analytical, sampled, functional (no cycle figures) [default: cycle]
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    pub mode: Vec<Mode>,
    /// Precision axis: f32, f16, fast [default: f32]
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    pub precision: Vec<PrecisionArg>,
    /// Divergence axis, fractions in [0, 1] such as 0..1:0.125: each fragment's --divergence-input
    /// register is set to 1 with this probability (seeded) and to 0 otherwise [default: the batch's inputs]
    #[arg(long, value_name = "LIST", value_parser = frac_axis)]
    pub divergence: Option<FracAxis>,
    /// The input register --divergence sets, v0..v15
    #[arg(long, default_value = "v0", value_name = "vK")]
    pub divergence_input: String,
    /// The seed of --divergence's choice of fragments
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,
    /// A JSON file of core parameters (as for `run`); axes and flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Scalar registers per lane shared by the resident contexts, 1..=65536 [default: 256]
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u64).range(1..=65536))]
    pub register_file: Option<u64>,
    /// Cycles without issue when the fetcher switches context, 0..=10000 [default: 0]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(0..=10_000))]
    pub switch_cost: Option<u64>,
    /// Cycles to load a group into a free context slot, 0..=100000 [default: 0]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(0..=100_000))]
    pub launch_cost: Option<u64>,
    /// ALU result latency, 1..=1000 [default: 1]
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub alu_latency: Option<u64>,
    /// Instructions one group may issue before it is stopped as a runaway [default: 16777216]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_issues: Option<u64>,
    /// Sampled mode: the fraction of chunks simulated, (0, 1] [default: 0.05]
    #[arg(long, value_name = "F")]
    pub sample_rate: Option<f64>,
    /// Sampled mode: systematic or random [default: systematic]
    #[arg(long, value_enum, value_name = "HOW")]
    pub sampling: Option<crate::Sampling>,
    /// Sampled mode: the seed [default: 1]
    #[arg(long, value_name = "N")]
    pub sample_seed: Option<u64>,
    /// Sampled mode: groups per chunk [default: 16 x resident contexts, at least 32]
    #[arg(long, value_name = "G")]
    pub chunk_groups: Option<usize>,
    /// The CSV file: a header, then one row per point in grid order, each written as soon
    /// as every earlier point is done.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Also write the rows as JSON (at the end).
    #[arg(long, value_name = "FILE.json")]
    pub json: Option<PathBuf>,
    /// Also draw the plots as one SVG (at the end).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Keep the rows of an existing --out file whose parameters match a point of this
    /// sweep, and run only the others.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N: the points i (0-based, in grid order) with i mod N = K-1.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Worker threads [default: all cores]; results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
}

/// `shadercore merge`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct MergeArgs {
    /// The shards' CSV files (from `sweep --shard K/N`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The merged CSV, in grid order.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Also write the rows as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub json: Option<PathBuf>,
    /// Also draw the plots as one SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

/// One point of the grid, resolved.
struct Planned {
    /// Its index in the whole grid.
    index: usize,
    settings: Settings,
    filter: FilterChoice,
    divergence: Option<f64>,
    params: Vec<String>,
}

enum Source {
    Program {
        program: Program,
        batch: Box<Batch>,
        path: PathBuf,
    },
    /// One prepared scene per filter of the axis.
    Scene {
        prepared: Vec<(FilterChoice, shadercore_scene::render::Prepared)>,
    },
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Functional => "functional",
        Mode::Analytical => "analytical",
        Mode::Sampled => "sampled",
        Mode::Cycle => "cycle",
    }
}

/// An axis: its values, `None` meaning "not swept" (the configuration's or the default value).
fn axis<T: Clone>(v: Option<Vec<T>>) -> Vec<Option<T>> {
    match v {
        Some(list) => list.into_iter().map(Some).collect(),
        None => vec![None],
    }
}

fn enum_axis<T: Clone + PartialEq + std::fmt::Debug>(flag: &str, v: &[T]) -> Result<Vec<Option<T>>, Failure> {
    no_repeats(v).map_err(|e| Failure(format!("--{flag}: {e}")))?;
    Ok(if v.is_empty() { vec![None] } else { v.iter().cloned().map(Some).collect() })
}

/// The parameter columns of a point, from its resolved settings.
fn param_fields(
    input: &str,
    batch: &str,
    s: &Settings,
    filter: FilterChoice,
    div: Option<(f64, &str, u64)>,
) -> Vec<String> {
    let c = &s.cycle;
    vec![
        input.to_string(),
        batch.to_string(),
        mode_name(s.mode).into(),
        s.run.precision.name().into(),
        filter.name().into(),
        match c.scheduler {
            Scheduler::Gto => "gto",
            Scheduler::Lrr => "lrr",
        }
        .into(),
        match c.policy {
            TexturePolicy::Scoreboard => "scoreboard",
            TexturePolicy::StallOnIssue => "stall-on-issue",
        }
        .into(),
        s.run.lanes.to_string(),
        c.contexts.to_string(),
        c.tex_latency.to_string(),
        c.tex_rate.map_or("unbounded".into(), |r| r.to_string()),
        div.map_or(String::new(), |d| d.0.to_string()),
        div.map_or(String::new(), |d| d.1.to_string()),
        div.map_or(String::new(), |d| d.2.to_string()),
        c.register_file.to_string(),
        c.switch_cost.to_string(),
        c.launch_cost.to_string(),
        c.alu_latency.to_string(),
        s.run.max_issues.to_string(),
        c.cache.map_or("off".into(), |k| {
            format!("tile{}/sets{}/ways{}/hit{}/miss{}", k.tile, k.sets, k.ways, k.hit_latency, k.miss_latency)
        }),
        s.sample.rate.to_string(),
        if s.sample.random { "random" } else { "systematic" }.into(),
        s.sample.seed.to_string(),
        s.sample.chunk_groups.to_string(),
    ]
}

/// FNV-1a, 64 bits: the grid's identity in every row, so that `merge` refuses shards of different grids.
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// A uniform number in [0, 1) for fragment `i` (SplitMix64 of the seed and the index).
fn uniform(seed: u64, i: u64) -> f64 {
    let mut z = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(i).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// One CSV line (with its newline), quoted where a field needs it.
// Unreachable from input: a csv::Writer over a Vec<u8> cannot fail to write, and its
// bytes are UTF-8 fields joined by ASCII separators and quotes.
#[allow(clippy::expect_used)]
fn csv_line(fields: &[String]) -> String {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_record(fields).expect("writing to memory");
    String::from_utf8(w.into_inner().expect("writing to memory")).expect("fields are text")
}

/// Reads a CSV file's complete rows (those ending in a newline), with their line numbers.
/// Returns the rows and whether an incomplete last line was dropped.
/// CSV rows with their line numbers.
type Lines = Vec<(u64, Vec<String>)>;

fn read_rows(path: &Path) -> Result<(Lines, bool), Failure> {
    let bytes = std::fs::read(path).map_err(|e| Failure(format!("{}: cannot read: {e}", path.display())))?;
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let dropped = complete < bytes.len();
    let mut r = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(&bytes[..complete]);
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            Failure(format!("{}:{line}: not a CSV row: {e}", path.display()))
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        rows.push((line, rec.iter().map(str::to_string).collect()));
    }
    Ok((rows, dropped))
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

/// What one point measured.
struct Measured {
    stats: Stats,
    resident: usize,
    registers: u32,
    /// Cycles (measured, or estimated with its 95% interval).
    cycles: Option<(f64, f64, f64)>,
    stalls: [f64; 6],
    cache: Option<(u64, u64)>,
}

const STALL_NAMES: [&str; 6] = ["texture_wait", "texture_queue", "alu_wait", "drain", "launch", "switch"];

fn measure(kernel: &Kernel, batch: &Batch, s: &Settings) -> Result<Measured, shadercore_core::RunError> {
    let resident = s.cycle.resident_contexts(kernel);
    let registers = CycleConfig::registers_per_context(kernel);
    if s.mode == Mode::Cycle {
        let r = run_cycle(kernel, batch, &s.run, &s.cycle, &mut NoObserver)?;
        let st = r.cycle.stall_cycles;
        let c = r.cycle.cycles as f64;
        return Ok(Measured {
            stats: r.stats,
            resident,
            registers,
            cycles: Some((c, c, c)),
            stalls: [st.texture_wait, st.texture_queue, st.alu_wait, st.drain, st.launch, st.switch].map(|v| v as f64),
            cache: r.cycle.cache.map(|c| (c.hits, c.accesses)),
        });
    }
    let r = run_kernel(kernel, batch, &s.run)?;
    let estimate = match s.mode {
        Mode::Analytical => Some(shadercore_core::fidelity::analytical(kernel, &r.stats, &s.cycle)),
        Mode::Sampled => {
            Some(shadercore_core::fidelity::sampled(kernel, batch, &r.stats, &s.run, &s.cycle, &s.sample)?)
        }
        _ => None,
    };
    let stalls = match &estimate {
        Some(e) => STALL_NAMES.map(|k| e.stall_cycles.get(k).map_or(0.0, |v| v.value)),
        None => [0.0; 6],
    };
    Ok(Measured {
        stats: r.stats,
        resident,
        registers,
        cycles: estimate.map(|e| (e.cycles.value, e.cycles.low, e.cycles.high)),
        stalls,
        cache: None,
    })
}

/// Draws of a scene run one after another: counts and cycles add, intervals in quadrature.
fn combine(parts: Vec<Measured>, lanes: usize) -> Measured {
    let mut it = parts.into_iter();
    let Some(mut acc) = it.next() else {
        return Measured {
            stats: Stats::empty(lanes),
            resident: 0,
            registers: 0,
            cycles: None,
            stalls: [0.0; 6],
            cache: None,
        };
    };
    let rest: Vec<Measured> = it.collect();
    if rest.is_empty() {
        return acc;
    }
    let (mut lo2, mut hi2) = match acc.cycles {
        Some((v, l, h)) => ((v - l).powi(2), (h - v).powi(2)),
        None => (0.0, 0.0),
    };
    for m in rest {
        acc.stats.merge(&m.stats);
        acc.resident = acc.resident.max(m.resident);
        acc.registers = acc.registers.max(m.registers);
        if let (Some(a), Some((v, l, h))) = (&mut acc.cycles, m.cycles) {
            a.0 += v;
            lo2 += (v - l).powi(2);
            hi2 += (h - v).powi(2);
        }
        for (a, b) in acc.stalls.iter_mut().zip(m.stalls) {
            *a += b;
        }
        if let (Some(a), Some(b)) = (&mut acc.cache, m.cache) {
            a.0 += b.0;
            a.1 += b.1;
        }
    }
    if let Some(a) = &mut acc.cycles {
        *a = (a.0, a.0 - lo2.sqrt(), a.0 + hi2.sqrt());
    }
    acc
}

fn stat_fields(m: &Measured, s: &Settings, taken: Option<f64>) -> Vec<String> {
    let st = &m.stats;
    let frag = st.fragments as f64;
    let cycles = m.cycles.map(|c| c.0);
    let per = |x: f64| if frag > 0.0 { Some(x / frag) } else { None };
    let util = cycles.map(|c| if c > 0.0 { st.issued as f64 / c } else { 0.0 });
    let alu = cycles.map(|c| if c > 0.0 { st.lane_ops as f64 / (c * st.lanes as f64) } else { 0.0 });
    let q = st.texture_requests;
    // C + 1 = issues per sample; the prediction is the latency-hiding bound min(1, N(C+1)/(C+1+L)).
    let period = (q > 0).then(|| st.issued as f64 / q as f64);
    let predicted = match period {
        Some(p) => (m.resident as f64 * p / (p + s.cycle.tex_latency as f64)).min(1.0),
        None => 1.0,
    };
    let on = |x: f64| cycles.map(|_| x);
    vec![
        st.fragments.to_string(),
        st.groups.to_string(),
        st.issued.to_string(),
        st.lane_ops.to_string(),
        st.simd_efficiency.to_string(),
        st.texels.to_string(),
        q.to_string(),
        st.branches.uniform.to_string(),
        st.branches.divergent.to_string(),
        st.killed.to_string(),
        st.helper_lanes.to_string(),
        fmt_opt(taken),
        m.resident.to_string(),
        m.registers.to_string(),
        fmt_opt(cycles),
        fmt_opt(m.cycles.map(|c| c.1)),
        fmt_opt(m.cycles.map(|c| c.2)),
        fmt_opt(util),
        fmt_opt(alu),
        fmt_opt(on(m.stalls[0])),
        fmt_opt(on(m.stalls[1])),
        fmt_opt(on(m.stalls[2])),
        fmt_opt(on(m.stalls[3])),
        fmt_opt(on(m.stalls[4])),
        fmt_opt(on(m.stalls[5])),
        fmt_opt(cycles.and_then(per)),
        fmt_opt(per(st.texels as f64)),
        fmt_opt(period.map(|p| p - 1.0)),
        predicted.to_string(),
        m.cache.map_or(String::new(), |c| c.0.to_string()),
        m.cache.map_or(String::new(), |c| c.1.to_string()),
    ]
}

/// Overrides every non-comparison sampler of a batch with one filter.
fn filter_batch(b: &mut Batch, f: FilterChoice) {
    let (mag, min, mip) = match f {
        FilterChoice::AsIs => return,
        FilterChoice::Nearest => (Filter::Nearest, Filter::Nearest, MipMode::None),
        FilterChoice::Bilinear => (Filter::Bilinear, Filter::Bilinear, MipMode::None),
        FilterChoice::Trilinear => (Filter::Bilinear, Filter::Bilinear, MipMode::Linear),
    };
    for s in b.samplers.iter_mut().flatten() {
        if s.compare.is_none() {
            (s.mag, s.min, s.mip) = (mag, min, mip);
        }
    }
}

/// Runs one point: its statistics columns.
fn run_point(src: &Source, p: &Planned, div_input: usize, seed: u64) -> Result<Vec<String>, String> {
    let s = &p.settings;
    match src {
        Source::Program { program, batch, path } => {
            let mut owned = None;
            let mut taken = None;
            if p.filter != FilterChoice::AsIs || p.divergence.is_some() {
                let mut b = batch.clone();
                filter_batch(&mut b, p.filter);
                if let Some(d) = p.divergence {
                    let values: Vec<f32> =
                        (0..b.fragments).map(|i| if uniform(seed, i as u64) < d { 1.0 } else { 0.0 }).collect();
                    let n = values.iter().filter(|&&v| v == 1.0).count();
                    taken = Some(if b.fragments == 0 { 0.0 } else { n as f64 / b.fragments as f64 });
                    b.set_input(div_input, values);
                }
                owned = Some(b);
            }
            let batch = owned.as_ref().unwrap_or(batch);
            let kernel = Kernel::compile(program, batch).map_err(|errors| {
                let list: Vec<String> = errors.iter().map(|e| format!("{}: {e}", path.display())).collect();
                list.join("\n")
            })?;
            let m = measure(&kernel, batch, s).map_err(|e| format!("{}: {e}", path.display()))?;
            Ok(stat_fields(&m, s, taken))
        }
        Source::Scene { prepared } => {
            let prepared = &prepared
                .iter()
                .find(|(f, _)| *f == p.filter)
                .ok_or_else(|| format!("internal error: the scene was not prepared for filter {:?}", p.filter))?
                .1;
            let mut parts = Vec::new();
            for d in &prepared.draws {
                if d.fragments.is_empty() {
                    continue;
                }
                let program = prepared.programs[d.material]
                    .as_ref()
                    .ok_or("internal error: a draw's program was not compiled")?;
                let kernel = Kernel::compile(program, &d.batch).map_err(|e| format!("{e:?}"))?;
                parts.push(measure(&kernel, &d.batch, s).map_err(|e| e.to_string())?);
            }
            Ok(stat_fields(&combine(parts, s.run.lanes), s, None))
        }
    }
}

fn describe(header: &[String], params: &[String]) -> String {
    let names = &header[PREFIX..PREFIX + PARAM_COLUMNS.len()];
    let keep = [
        "mode",
        "precision",
        "filter",
        "scheduler",
        "policy",
        "lanes",
        "contexts",
        "tex_latency",
        "tex_rate",
        "divergence",
    ];
    names
        .iter()
        .zip(params)
        .filter(|(n, v)| keep.contains(&n.as_str()) && !v.is_empty())
        .map(|(n, v)| format!("{n}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn write_json_and_plot(
    header: &[String],
    rows: &[Vec<String>],
    json: Option<&Path>,
    plot: Option<&Path>,
) -> Result<(), Failure> {
    let svg = match plot {
        Some(_) => Some(crate::plot::sweep_svg(header, rows).map_err(Failure)?),
        None => None,
    };
    if let Some(p) = json {
        crate::write_file(p, rows_json(header, rows).as_bytes())?;
    }
    if let (Some(p), Some(svg)) = (plot, svg) {
        crate::write_file(p, svg.as_bytes())?;
    }
    Ok(())
}

/// The rows as a JSON array of objects, keys in column order; numbers as numbers, empty as null.
pub fn rows_json(header: &[String], rows: &[Vec<String>]) -> String {
    let mut out = String::from("[");
    for (i, row) in rows.iter().enumerate() {
        out.push_str(if i == 0 { "\n  {" } else { ",\n  {" });
        for (k, (name, v)) in header.iter().zip(row).enumerate() {
            if k > 0 {
                out.push_str(", ");
            }
            let value = if v.is_empty() {
                serde_json::Value::Null
            } else if TEXT_COLUMNS.contains(&name.as_str()) && !(name == "tex_rate" && v.parse::<u64>().is_ok()) {
                serde_json::Value::from(v.as_str())
            } else if let Ok(n) = v.parse::<u64>() {
                serde_json::Value::from(n)
            } else {
                v.parse::<f64>().ok().filter(|x| x.is_finite()).map_or(serde_json::Value::Null, serde_json::Value::from)
            };
            out.push_str(&serde_json::Value::from(name.as_str()).to_string());
            out.push_str(": ");
            out.push_str(&value.to_string());
        }
        out.push('}');
    }
    out.push_str(if rows.is_empty() { "]\n" } else { "\n]\n" });
    out
}

pub fn cmd_sweep(a: &SweepArgs) -> Result<(), Failure> {
    let started = std::time::Instant::now();
    // The axes, outermost first: the last (contexts) varies fastest.
    let modes = enum_axis("mode", &a.mode)?;
    let precisions = enum_axis("precision", &a.precision)?;
    let filters: Vec<FilterChoice> =
        a.filter.iter().map(|f| FilterChoice::parse("--filter", f).map_err(Failure)).collect::<Result<_, _>>()?;
    no_repeats(&filters).map_err(|e| Failure(format!("--filter: {e}")))?;
    let filters = if filters.is_empty() { vec![FilterChoice::AsIs] } else { filters };
    let schedulers = enum_axis("scheduler", &a.scheduler)?;
    let policies = enum_axis("policy", &a.policy)?;
    let rates = axis(a.tex_rate.clone().map(|r| r.0));
    let divs = axis(a.divergence.clone().map(|d| d.0));
    let lanes = axis(a.lanes.clone().map(|l| l.0));
    let latencies = axis(a.tex_latency.clone().map(|l| l.0));
    let contexts = axis(a.contexts.clone().map(|c| c.0));
    let sizes = [
        ("mode", modes.len()),
        ("precision", precisions.len()),
        ("filter", filters.len()),
        ("scheduler", schedulers.len()),
        ("policy", policies.len()),
        ("tex-rate", rates.len()),
        ("divergence", divs.len()),
        ("lanes", lanes.len()),
        ("tex-latency", latencies.len()),
        ("contexts", contexts.len()),
    ];
    let total = sizes.iter().try_fold(1usize, |acc, (_, n)| acc.checked_mul(*n).filter(|&t| t <= MAX_POINTS));
    let Some(total) = total else {
        let shown: Vec<String> = sizes.iter().filter(|(_, n)| *n > 1).map(|(k, n)| format!("{n} {k}")).collect();
        let product: f64 = sizes.iter().map(|(_, n)| *n as f64).product();
        return Err(Failure(format!(
            "the grid has {product} points ({}), more than the limit of {MAX_POINTS} points per sweep: \
             sweep fewer values, or run one sweep per value of an outer axis",
            shown.join(" x ")
        )));
    };
    let div_input = a
        .divergence_input
        .strip_prefix('v')
        .and_then(|k| k.parse::<usize>().ok())
        .filter(|&k| k < shadercore_isa::INPUT_REGISTERS as usize)
        .ok_or_else(|| {
            Failure(format!("--divergence-input: expected an input register v0..v15, found '{}'", a.divergence_input))
        })?;
    if let Some(p) = &a.plot {
        let varies = |n: usize| n > 1;
        if !(varies(contexts.len()) || varies(divs.len()) || varies(lanes.len())) {
            return Err(Failure(format!(
                "--plot {}: nothing to draw: the plots show utilization against --contexts, SIMD efficiency \
                 against --divergence and cycles per fragment against --lanes; sweep one of them over two values or more",
                p.display()
            )));
        }
    }

    // The input.
    let name = a.input.display().to_string();
    if let Err(e) = std::fs::metadata(&a.input) {
        return Err(Failure(format!("{name}: cannot read: {e}")));
    }
    let is_scene = name.ends_with(".scene.json");
    let (source, batch_name) = if is_scene {
        if a.batch.is_some() {
            return Err(Failure(format!("{name}: a scene makes its own batches: drop --batch")));
        }
        if a.divergence.is_some() {
            return Err(Failure(format!(
                "{name}: --divergence sets an input of a program's batch; a scene's fragments come from its rasterizer"
            )));
        }
        let scene = shadercore_scene::scene::load_scene(&a.input)?;
        let mut prepared = Vec::new();
        for &f in &filters {
            let s = crate::tradeoff::with_filter(&scene, f);
            let opts = shadercore_scene::render::RenderOptions {
                run: shadercore_core::RunConfig::new(8)?,
                cycle: None,
                raster: Default::default(),
            };
            // Shaded only: the batches take the fragments' values, and a sweep holds every filter's.
            prepared.push((f, shadercore_scene::render::prepare_to_shade_on(&s, &opts, None).map_err(Failure)?));
        }
        (Source::Scene { prepared }, String::new())
    } else {
        let batch_path = match &a.batch {
            Some(b) => b.clone(),
            None => {
                let sibling = a.input.with_extension("batch.json");
                if !sibling.exists() {
                    return Err(Failure(format!(
                        "{name}: no --batch given, and the default {} does not exist",
                        sibling.display()
                    )));
                }
                sibling
            }
        };
        let (program, batch, _) = crate::prepare(&a.input, &batch_path)?;
        (Source::Program { program, batch: Box::new(batch), path: a.input.clone() }, batch_path.display().to_string())
    };

    // Every point, resolved and checked before anything runs.
    let base = CoreArgs {
        config: a.config.clone(),
        register_file: a.register_file,
        switch_cost: a.switch_cost,
        launch_cost: a.launch_cost,
        alu_latency: a.alu_latency,
        max_issues: a.max_issues,
        sample_rate: a.sample_rate,
        sampling: a.sampling,
        sample_seed: a.sample_seed,
        chunk_groups: a.chunk_groups,
        ..CoreArgs::default()
    };
    let radix: Vec<usize> = sizes.iter().map(|(_, n)| *n).collect();
    let header = header();
    let mut points = Vec::with_capacity(total);
    for index in 0..total {
        let mut d = [0usize; 10];
        let mut rest = index;
        for k in (0..10).rev() {
            d[k] = rest % radix[k];
            rest /= radix[k];
        }
        let core = CoreArgs {
            mode: modes[d[0]],
            precision: precisions[d[1]],
            scheduler: schedulers[d[3]],
            policy: policies[d[4]],
            tex_rate: rates[d[5]].map(Rate),
            lanes: lanes[d[7]],
            tex_latency: latencies[d[8]],
            contexts: contexts[d[9]],
            ..base.clone()
        };
        let settings = crate::settings(&core).map_err(|Failure(e)| Failure(format!("point {index}: {e}")))?;
        let divergence = divs[d[6]];
        let params = param_fields(
            &name,
            &batch_name,
            &settings,
            filters[d[2]],
            divergence.map(|v| (v, a.divergence_input.as_str(), a.seed)),
        );
        points.push(Planned { index, settings, filter: filters[d[2]], divergence, params });
    }
    if let Source::Program { program, batch, path } = &source {
        // A program that does not fit the register file fails at every point: say so now.
        let kernel = Kernel::compile(program, batch).map_err(|e| Failure(format!("{}: {e:?}", path.display())))?;
        for p in &points {
            if p.settings.mode != Mode::Functional && p.settings.cycle.resident_contexts(&kernel) == 0 {
                return Err(Failure(format!(
                    "point {} ({}): a context needs {} registers per lane and the register file holds {}: no context fits",
                    p.index,
                    describe(&header, &p.params),
                    CycleConfig::registers_per_context(&kernel),
                    p.settings.cycle.register_file
                )));
            }
        }
    }
    let mut grid = 0xcbf2_9ce4_8422_2325u64;
    for p in &points {
        grid = fnv1a(p.params.join("\u{1f}").as_bytes(), grid);
        grid = fnv1a(b"\n", grid);
    }
    let grid = format!("{grid:016x}");
    let selected: Vec<Planned> = match a.shard {
        Some(Shard { k, n }) => points.into_iter().filter(|p| p.index % n == k - 1).collect(),
        None => points,
    };
    let row_of = |p: &Planned, stats: &[String]| -> Vec<String> {
        let mut r = vec![p.index.to_string(), total.to_string(), grid.clone()];
        r.extend(p.params.iter().cloned());
        r.extend(stats.iter().cloned());
        r
    };

    // Rows kept from an earlier run.
    let mut done: BTreeMap<usize, Vec<String>> = BTreeMap::new();
    if a.resume && a.out.exists() {
        let key_of: HashMap<String, usize> =
            selected.iter().enumerate().map(|(k, p)| (p.params.join("\u{1f}"), k)).collect();
        let (rows, _) = read_rows(&a.out)?;
        if let Some((_, h)) = rows.first() {
            if *h != header {
                return Err(Failure(format!(
                    "{}:1: --resume: the header is not this version's sweep header (found {} columns, expected {}); \
                     move the file away or choose another --out",
                    a.out.display(),
                    h.len(),
                    header.len()
                )));
            }
        }
        for (line, row) in rows.iter().skip(1) {
            if row.len() != header.len() {
                return Err(Failure(format!(
                    "{}:{line}: --resume: expected {} fields, found {}",
                    a.out.display(),
                    header.len(),
                    row.len()
                )));
            }
            let params = &row[PREFIX..PREFIX + PARAM_COLUMNS.len()];
            if let Some(&k) = key_of.get(&params.join("\u{1f}")) {
                done.insert(k, row[PREFIX + PARAM_COLUMNS.len()..].to_vec());
            }
        }
    }
    let kept = done.len();
    // Every row again at the end, in grid order, only for what needs them
    // there: a resumed file rewritten, the JSON, the plot. Kept for nothing,
    // building and freeing them was a serial 15 ms at the end of a
    // 2432-point sweep on two threads.
    let rows_at_end = kept > 0 || a.json.is_some() || a.plot.is_some();
    let todo: Vec<&Planned> =
        selected.iter().enumerate().filter(|(k, _)| !done.contains_key(k)).map(|(_, p)| p).collect();
    let todo_pos: Vec<usize> =
        selected.iter().enumerate().filter(|(k, _)| !done.contains_key(k)).map(|(k, _)| k).collect();

    // The output: the header and the kept rows first (atomically), then each new row as it completes in order.
    let mut first = csv_line(&header);
    for (&k, stats) in &done {
        first.push_str(&csv_line(&row_of(&selected[k], stats)));
    }
    crate::write_file(&a.out, first.as_bytes())?;
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&a.out)
        .map_err(|e| Failure(format!("{}: cannot write: {e}", a.out.display())))?;

    let threads = a.threads.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |t| t as usize);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure(format!("cannot start {threads} threads: {e}")))?;
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points, {elapsed} elapsed, ~{eta} left")
        {
            b.set_style(style);
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let first_fail = AtomicUsize::new(usize::MAX);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<Vec<String>, String>)>();
    let mut failure: Option<Failure> = None;
    std::thread::scope(|scope| {
        let (todo, source, first_fail, pool) = (&todo, &source, &first_fail, &pool);
        scope.spawn(move || {
            // Every thread takes the next point in grid order from one counter,
            // so that rows stream out and no thread waits while points remain.
            let next_point = AtomicUsize::new(0);
            pool.broadcast(|_| {
                let tx = tx.clone();
                loop {
                    let k = next_point.fetch_add(1, Ordering::Relaxed);
                    // After a failure only the points before it still run.
                    if k >= todo.len() || k > first_fail.load(Ordering::Relaxed) {
                        break;
                    }
                    let r = run_point(source, todo[k], div_input, a.seed);
                    if r.is_err() {
                        first_fail.fetch_min(k, Ordering::Relaxed);
                    }
                    let _ = tx.send((k, r));
                }
            });
            drop(tx);
        });
        let mut waiting: BTreeMap<usize, Result<Vec<String>, String>> = BTreeMap::new();
        let mut next = 0;
        let mut lines = String::new();
        // This thread looks at the channel every ROW_POLL instead of waiting
        // on it: a worker's send then wakes nobody (a wake-up per point was
        // a tenth of a sweep's CPU time on a 2-core VM), and what arrived is
        // written in one go.
        let mut open = true;
        while open {
            loop {
                match rx.try_recv() {
                    Ok((k, r)) => {
                        bar.inc(1);
                        waiting.insert(k, r);
                    }
                    Err(std::sync::mpsc::TryRecvError::Empty) => break,
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                        open = false;
                        break;
                    }
                }
            }
            while failure.is_none() {
                let Some(r) = waiting.remove(&next) else { break };
                let p = todo[next];
                match r {
                    Ok(stats) => {
                        lines.push_str(&csv_line(&row_of(p, &stats)));
                        if rows_at_end {
                            done.insert(todo_pos[next], stats);
                        }
                    }
                    Err(e) => {
                        failure = Some(Failure(format!("point {} ({}): {e}", p.index, describe(&header, &p.params))));
                    }
                }
                next += 1;
            }
            if !lines.is_empty() {
                if let Err(e) = file.write_all(lines.as_bytes()).and_then(|_| file.flush()) {
                    if failure.is_none() {
                        failure = Some(Failure(format!("{}: cannot write: {e}", a.out.display())));
                    }
                    first_fail.store(0, Ordering::Relaxed);
                }
                lines.clear();
            }
            if open {
                std::thread::sleep(ROW_POLL);
            }
        }
    });
    bar.finish_and_clear();
    if let Some(f) = failure {
        return Err(f);
    }
    if rows_at_end {
        // In grid order, as an uninterrupted run writes it.
        let rows: Vec<Vec<String>> = done.iter().map(|(&k, stats)| row_of(&selected[k], stats)).collect();
        if kept > 0 {
            let mut text = csv_line(&header);
            for r in &rows {
                text.push_str(&csv_line(r));
            }
            crate::write_file(&a.out, text.as_bytes())?;
        }
        write_json_and_plot(&header, &rows, a.json.as_deref(), a.plot.as_deref())?;
    }
    let shard = a.shard.map_or(String::new(), |s| format!(" (shard {}/{} of {total})", s.k, s.n));
    let resumed = if a.resume { format!("{kept} kept from the earlier run, ") } else { String::new() };
    println!(
        "{name}: {} points{shard}, {resumed}{} run on {threads} threads in {:.2} s; rows in {}",
        selected.len(),
        selected.len() - kept,
        started.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}

pub fn cmd_merge(a: &MergeArgs) -> Result<(), Failure> {
    let header = header();
    let mut by_point: BTreeMap<usize, (Vec<String>, String)> = BTreeMap::new();
    let mut grid: Option<(String, usize, String)> = None;
    for path in &a.files {
        let (rows, dropped) = read_rows(path)?;
        let file = path.display().to_string();
        if dropped {
            return Err(Failure(format!(
                "{file}:{}: the last row is incomplete (an interrupted sweep): finish it with `sweep ... --resume`",
                rows.last().map_or(1, |r| r.0 + 1)
            )));
        }
        let Some((_, h)) = rows.first() else {
            return Err(Failure(format!("{file}: empty: expected a sweep's CSV with its header")));
        };
        if *h != header {
            return Err(Failure(format!(
                "{file}:1: not this version's sweep header ({} columns, expected {} starting point,points,grid,input,...)",
                h.len(),
                header.len()
            )));
        }
        for (line, row) in rows.iter().skip(1) {
            let at = format!("{file}:{line}");
            if row.len() != header.len() {
                return Err(Failure(format!("{at}: expected {} fields, found {}", header.len(), row.len())));
            }
            let num = |i: usize| {
                row[i]
                    .parse::<usize>()
                    .map_err(|_| Failure(format!("{at}: {}: expected a whole number, found '{}'", header[i], row[i])))
            };
            let (point, points) = (num(0)?, num(1)?);
            match &grid {
                None => grid = Some((row[2].clone(), points, at.clone())),
                Some((g, n, first)) => {
                    if *g != row[2] || *n != points {
                        return Err(Failure(format!(
                            "{at}: from another sweep (grid {}, {points} points) than {first} (grid {g}, {n} points)",
                            row[2]
                        )));
                    }
                }
            }
            if point >= points {
                return Err(Failure(format!("{at}: point {point} of a grid of {points} points")));
            }
            if let Some((_, other)) = by_point.get(&point) {
                return Err(Failure(format!(
                    "{at}: point {point} is also in {other}: each point must come from one shard"
                )));
            }
            by_point.insert(point, (row.clone(), at));
        }
    }
    let points = grid.as_ref().map_or(0, |g| g.1);
    let missing: Vec<usize> = (0..points).filter(|i| !by_point.contains_key(i)).collect();
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(Failure(format!(
            "points {}{} ({} of {points}) are in no file: run their shards (or finish them with --resume) and merge again",
            shown.join(", "),
            if missing.len() > 10 { ", ..." } else { "" },
            missing.len()
        )));
    }
    let rows: Vec<Vec<String>> = by_point.into_values().map(|(r, _)| r).collect();
    let mut text = csv_line(&header);
    for r in &rows {
        text.push_str(&csv_line(r));
    }
    // Every output in memory first.
    let svg = match &a.plot {
        Some(_) => Some(crate::plot::sweep_svg(&header, &rows).map_err(Failure)?),
        None => None,
    };
    crate::write_file(&a.out, text.as_bytes())?;
    if let Some(p) = &a.json {
        crate::write_file(p, rows_json(&header, &rows).as_bytes())?;
    }
    if let (Some(p), Some(svg)) = (&a.plot, svg) {
        crate::write_file(p, svg.as_bytes())?;
    }
    println!("merged {} points from {} files into {}", rows.len(), a.files.len(), a.out.display());
    Ok(())
}
