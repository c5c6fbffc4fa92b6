//! Fidelity modes between functional and cycle-level: `analytical`, a closed
//! form of the cycle count from the exact counts (the Little's-law model of
//! the timing rules), and `sampled`, the cycle-level model on a sample of
//! chunks of groups, extrapolated with a 95% confidence interval. Both run
//! the program functionally for its outputs and exact counts, so outputs are
//! identical in every mode; only how the cycle statistics are obtained differs.

use crate::batch::{Batch, Layout};
use crate::cycle::{run_cycle_prepared, CycleConfig, NoObserver, Scheduler};
use crate::kernel::Kernel;
use crate::run::{RunConfig, RunError};
use crate::stats::Stats;
use serde::Serialize;
use std::collections::BTreeMap;

/// A value with its 95% confidence interval (equal bounds for a closed form).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub low: f64,
    pub high: f64,
}

impl Estimate {
    pub fn exact(value: f64) -> Estimate {
        Estimate { value, low: value, high: value }
    }

    pub fn covers(&self, truth: f64) -> bool {
        self.low <= truth && truth <= self.high
    }
}

/// How to sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SampleConfig {
    /// The fraction of chunks simulated cycle by cycle, in (0, 1].
    pub rate: f64,
    /// Random (seeded) rather than systematic (every k-th chunk) sampling.
    pub random: bool,
    pub seed: u64,
    /// Groups per chunk; 0 chooses 16 × resident contexts (at least 32).
    pub chunk_groups: usize,
}

impl Default for SampleConfig {
    fn default() -> SampleConfig {
        SampleConfig { rate: 0.05, random: false, seed: 1, chunk_groups: 0 }
    }
}

/// Cycle statistics estimated without simulating every cycle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CycleEstimate {
    /// "analytical" or "sampled".
    pub method: &'static str,
    /// How the figures were obtained, in words.
    pub how: String,
    pub cycles: Estimate,
    pub issue_utilization: Estimate,
    pub alu_utilization: Estimate,
    /// Cycles without an issue, by reason (as the cycle-level stall_cycles).
    pub stall_cycles: BTreeMap<String, Estimate>,
    pub contexts: usize,
    /// Sampled: chunks simulated, of how many, and groups per chunk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample: Option<SampleInfo>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleInfo {
    pub chunks_simulated: usize,
    pub chunks: usize,
    pub chunk_groups: usize,
    pub groups_simulated: usize,
}

fn utilizations(stats: &Stats, cycles: Estimate, lanes: usize) -> (Estimate, Estimate) {
    let issued = stats.issued as f64;
    let ops = stats.lane_ops as f64 / lanes as f64;
    let inv = |c: f64, x: f64| if c > 0.0 { x / c } else { 0.0 };
    (
        Estimate { value: inv(cycles.value, issued), low: inv(cycles.high, issued), high: inv(cycles.low, issued) },
        Estimate { value: inv(cycles.value, ops), low: inv(cycles.high, ops), high: inv(cycles.low, ops) },
    )
}

/// The closed form, from the exact counts of a functional run.
///
/// With G groups, I issues, Q texture requests, X texels, N resident
/// contexts, latency L (plus the extra cycles a request of X/Q texels spends
/// in a unit of rate R) and per-group averages i = I/G, q = Q/G:
/// greedy-then-oldest overlaps N groups, each taking i + q·L alone, so the
/// latency bound is (G/N)(i + q·L); loose round robin keeps the contexts in
/// lockstep, I + (G/N)·q·max(0, L + 1 − N). The issue bound is I (plus switch
/// costs), the texture bound X/R. The estimate is the largest bound plus one
/// exposed latency at the end (the drain).
pub fn analytical(kernel: &Kernel, stats: &Stats, config: &CycleConfig) -> CycleEstimate {
    let g = stats.groups.max(1) as f64;
    let issued = stats.issued as f64;
    let q_total = stats.texture_requests as f64;
    let n = config.resident_contexts(kernel).max(1) as f64;
    let per_request = if q_total > 0.0 { stats.texels as f64 / q_total } else { 0.0 };
    let unit_cycles = match config.tex_rate {
        Some(r) => (per_request / r as f64).ceil().max(1.0),
        None => 1.0,
    };
    let l = config.tex_latency as f64 + unit_cycles - 1.0;
    let (i, q) = (issued / g, q_total / g);
    let launch = config.launch_cost as f64;
    // Round robin stays in lockstep only while the texture unit does not
    // serialize the requests (the timing theory tests show a finite rate
    // staggers the contexts as greedy-then-oldest does).
    let t_latency = match (config.scheduler, config.tex_rate) {
        (Scheduler::Lrr, None) => issued + (g / n) * (q * (l + 1.0 - n).max(0.0) + launch),
        _ => (g / n) * (i + q * l + launch),
    };
    let switches = match config.scheduler {
        Scheduler::Gto => q_total + g,
        Scheduler::Lrr if n > 1.0 => issued,
        Scheduler::Lrr => 0.0,
    };
    let switch = switches * config.switch_cost as f64;
    let t_issue = issued + switch;
    let t_texture = config.tex_rate.map_or(0.0, |r| stats.texels as f64 / r as f64);
    let tail = if q_total > 0.0 { l } else { 0.0 };
    let bound = t_issue.max(t_latency).max(t_texture);
    let cycles = (bound + tail).max(issued);
    let idle = cycles - issued;
    let queue = (t_texture - t_issue.max(t_latency)).max(0.0).min(idle);
    let mut stalls = BTreeMap::new();
    stalls.insert("switch".to_string(), Estimate::exact(switch.min(idle)));
    stalls.insert("texture_queue".to_string(), Estimate::exact(queue));
    stalls.insert("drain".to_string(), Estimate::exact(tail.min(idle - queue - switch.min(idle)).max(0.0)));
    let launch_total = (g * launch / n).min(idle);
    stalls.insert("launch".to_string(), Estimate::exact(launch_total));
    let used: f64 = stalls.values().map(|e| e.value).sum();
    stalls.insert("texture_wait".to_string(), Estimate::exact((idle - used).max(0.0)));
    stalls.insert("alu_wait".to_string(), Estimate::exact(0.0));
    let cycles_e = Estimate::exact(cycles);
    let (iu, au) = utilizations(stats, cycles_e, stats.lanes);
    CycleEstimate {
        method: "analytical",
        how: format!(
            "closed form from the exact counts: max(issue bound {t_issue:.0}, latency bound {t_latency:.0}, texture \
             bound {t_texture:.0}) + drain {tail:.0}; no interval (a model, not a sample)"
        ),
        cycles: cycles_e,
        issue_utilization: iu,
        alu_utilization: au,
        stall_cycles: stalls,
        contexts: n as usize,
        sample: None,
    }
}

/// Student's t for a two-sided 95% interval with `df` degrees of freedom.
fn t95(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        31..=60 => 2.0,
        61..=120 => 1.98,
        _ => 1.96,
    }
}

/// splitmix64: a small deterministic generator for the random sample.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The sampled estimate: chunks of consecutive groups simulated cycle by
/// cycle, each warm (started `warm` groups earlier, the warm-up's own cost,
/// simulated alone, subtracted); the chunks' costs are extrapolated to all
/// groups by a ratio estimator with a 95% interval (Student's t,
/// finite-population correction); one mean drain is added for the end of the run.
pub fn sampled(
    kernel: &Kernel,
    batch: &Batch,
    stats: &Stats,
    run: &RunConfig,
    config: &CycleConfig,
    sample: &SampleConfig,
) -> Result<CycleEstimate, RunError> {
    if !(sample.rate > 0.0 && sample.rate <= 1.0) {
        return Err(RunError::Config(format!("sample rate must be in (0, 1], found {}", sample.rate)));
    }
    let layout = Layout::new(batch, run.lanes);
    let groups = layout.groups;
    let n_ctx = config.resident_contexts(kernel).max(1);
    let k = if sample.chunk_groups > 0 { sample.chunk_groups } else { (16 * n_ctx).max(32) };
    let chunks = groups.div_ceil(k).max(1);
    // At least three chunks (or all there are), so that an interval can be estimated.
    let want = ((chunks as f64 * sample.rate).ceil() as usize).max(3).min(chunks);
    let picked: Vec<usize> = if sample.random {
        // A seeded partial Fisher-Yates shuffle.
        let mut ids: Vec<usize> = (0..chunks).collect();
        let mut s = sample.seed;
        for i in 0..want {
            let j = i + (splitmix(&mut s) % (chunks - i) as u64) as usize;
            ids.swap(i, j);
        }
        let mut p = ids[..want].to_vec();
        p.sort_unstable();
        p
    } else {
        let step = chunks as f64 / want as f64;
        let offset = (splitmix(&mut sample.seed.clone()) % 1000) as f64 / 1000.0 * step;
        let mut p: Vec<usize> = (0..want).map(|j| ((offset + j as f64 * step) as usize).min(chunks - 1)).collect();
        p.dedup();
        p
    };
    let reasons = ["texture_wait", "texture_queue", "alu_wait", "launch", "switch"];
    let mut ys = Vec::with_capacity(picked.len());
    let mut gs = Vec::with_capacity(picked.len());
    let mut per_reason: Vec<Vec<f64>> = vec![Vec::new(); reasons.len()];
    let mut drains = Vec::new();
    let mut simulated = 0;
    // Each chunk is measured warm: the simulation starts `warm` groups earlier,
    // and the cost of the warm-up alone (simulated separately) is subtracted,
    // so neither the cold start nor the warm-up's drain biases the chunk.
    let warm = (k / 2).max(n_ctx);
    let prepared = crate::run::prepare_textures(kernel, batch)?;
    let stall_vector =
        |s: &crate::cycle::StallCycles| [s.texture_wait, s.texture_queue, s.alu_wait, s.launch, s.switch];
    for &c in &picked {
        let range = c * k..((c + 1) * k).min(groups);
        let from = range.start.saturating_sub(warm);
        simulated += range.end - from;
        let whole = run_cycle_prepared(kernel, batch, &prepared, run, config, &mut NoObserver, Some(from..range.end))?;
        let (pre_cycles, pre_stalls, pre_drain) = if from < range.start {
            simulated += range.start - from;
            let pre =
                run_cycle_prepared(kernel, batch, &prepared, run, config, &mut NoObserver, Some(from..range.start))?;
            (pre.cycle.cycles, stall_vector(&pre.cycle.stall_cycles), pre.cycle.stall_cycles.drain)
        } else {
            (0, [0; 5], 0)
        };
        let s = whole.cycle.stall_cycles;
        ys.push((whole.cycle.cycles - s.drain) as f64 - (pre_cycles - pre_drain) as f64);
        gs.push(range.len() as f64);
        for ((v, x), p) in per_reason.iter_mut().zip(stall_vector(&s)).zip(pre_stalls) {
            v.push(x as f64 - p as f64);
        }
        drains.push(s.drain as f64);
    }
    let n = ys.len();
    let big_g = groups as f64;
    let fpc = 1.0 - n as f64 / chunks as f64;
    let ratio_estimate = |y: &[f64]| -> Estimate {
        let sy: f64 = y.iter().sum();
        let sg: f64 = gs.iter().sum();
        let r = sy / sg;
        let value = big_g * r;
        if n < 2 || fpc <= 0.0 {
            return Estimate { value, low: value, high: value };
        }
        let gbar = sg / n as f64;
        let se2: f64 = y.iter().zip(&gs).map(|(y, g)| (y - r * g).powi(2)).sum::<f64>() / (n - 1) as f64;
        let var = big_g * big_g * fpc * se2 / (n as f64 * gbar * gbar);
        let half = t95(n - 1) * var.sqrt();
        Estimate { value, low: value - half, high: value + half }
    };
    let drain_mean = drains.iter().sum::<f64>() / n as f64;
    let steady = ratio_estimate(&ys);
    // Beyond the sampling error, the run's start and end are modelled, not
    // sampled: widen the interval by one group's unoverlapped time (its issues
    // plus its texture latencies), a bound on how much they can be off.
    let gcount = stats.groups.max(1) as f64;
    let end_effect = stats.issued as f64 / gcount + stats.texture_requests as f64 / gcount * config.tex_latency as f64;
    let cycles = Estimate {
        value: steady.value + drain_mean,
        low: steady.low + drain_mean - end_effect,
        high: steady.high + drain_mean + end_effect,
    };
    let mut stalls = BTreeMap::new();
    for (name, v) in reasons.iter().zip(&per_reason) {
        stalls.insert(name.to_string(), ratio_estimate(v));
    }
    stalls.insert("drain".to_string(), Estimate::exact(drain_mean));
    let (iu, au) = utilizations(stats, cycles, run.lanes);
    Ok(CycleEstimate {
        method: "sampled",
        how: format!(
            "cycle-level on {n} of {chunks} chunks of {k} groups ({} sampling, rate {}), each after a warm-up of {warm} \
             groups whose own cost is subtracted; extrapolated by a ratio estimator with a 95% interval (widened by one group's unoverlapped time for the \
             run's ends), plus the mean drain",
            if sample.random { "random" } else { "systematic" },
            sample.rate
        ),
        cycles,
        issue_utilization: iu,
        alu_utilization: au,
        stall_cycles: stalls,
        contexts: n_ctx,
        sample: Some(SampleInfo { chunks_simulated: n, chunks, chunk_groups: k, groups_simulated: simulated }),
    })
}
