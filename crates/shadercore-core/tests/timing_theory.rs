//! The cycle-level model checked against closed-form theory: latency hiding
//! (Little's law), the texture unit's throughput bound, divergence and
//! occupancy. These are what make the model usable for experiments.

use shadercore_core::cycle::{run_cycle, CycleConfig, CycleResult, NoObserver, Scheduler, StallReason, TexturePolicy};
use shadercore_core::{run_kernel, Batch, Kernel, RunConfig};
use shadercore_isa::assemble;
use shadercore_texture::{Filter, Sampler, Texture, Wrap};

/// `blocks` repetitions of: one `sample`, then `c` ALU instructions that read
/// its result (the last of them writes the output, so nothing else issues).
fn latency_program(c: usize, blocks: usize) -> String {
    let mut s = String::new();
    for _ in 0..blocks {
        s.push_str("sample r0, v0, t0, s0\n");
        for k in 0..c {
            let dst = if k + 1 == c { "o0" } else { "r1" };
            s.push_str(&format!("add {dst}, r0, r1\n"));
        }
    }
    s
}

fn texture_batch(fragments: usize) -> Batch {
    let mut b = Batch::new(fragments);
    b.set_input(0, (0..fragments).map(|i| (i % 7) as f32 / 7.0).collect());
    b.textures[0] = Some(Texture::new(1, 1, vec![[0.5, 0.25, 1.0, 1.0]]).unwrap());
    b.samplers[0] = Some(Sampler::new(Filter::Nearest, Wrap::Repeat));
    b
}

fn run(src: &str, batch: &Batch, lanes: usize, config: &CycleConfig) -> CycleResult {
    let program = assemble("t.sasm", src).unwrap().program;
    let kernel = Kernel::compile(&program, batch).unwrap();
    let result = run_cycle(&kernel, batch, &RunConfig::new(lanes).unwrap(), config, &mut NoObserver).unwrap();
    // Every cycle either issues or has a named reason.
    assert_eq!(result.cycle.cycles, result.stats.issued + result.cycle.stall_cycles.total());
    // Timing never changes results.
    let functional = run_kernel(&kernel, batch, &RunConfig::new(lanes).unwrap()).unwrap();
    assert_eq!(functional.outputs, result.outputs);
    assert_eq!(functional.stats, result.stats);
    result
}

/// Measured issue utilization in the steady state: the ramp-up before every
/// context has issued, and the drain at the end, are excluded by running long
/// enough that they are under a tenth of a percent.
/// The ideal: min(1, N·(C+1)/(C+1+L)). Greedy-then-oldest reaches it.
fn ideal(n: usize, l: u64, c: usize) -> f64 {
    let period = (c + 1) as f64;
    (n as f64 * period / (period + l as f64)).min(1.0)
}

/// Loose round robin keeps identical contexts in lockstep: all of them reach
/// their `sample` within N cycles, so the fetcher idles max(0, L + 1 − N)
/// cycles per round of N·(C+1) issues (the effect Narasiman et al. 2011 call
/// "all warps arrive at the long-latency operation at the same time").
fn lockstep(n: usize, l: u64, c: usize) -> f64 {
    let work = (n * (c + 1)) as f64;
    work / (work + (l as f64 + 1.0 - n as f64).max(0.0))
}

fn steady_utilization(n: usize, l: u64, c: usize, scheduler: Scheduler, rate: Option<u64>) -> (f64, f64) {
    let lanes = 8;
    let period = (c + 1) as f64;
    // A request of 8 texels at R per cycle takes ceil(8/R) cycles in the unit,
    // so even unqueued its result comes ceil(8/R) - 1 cycles later than L + 1.
    let l_eff = l + rate.map_or(0, |r| (lanes as u64).div_ceil(r).max(1) - 1);
    // Round robin's lockstep holds only while the texture unit does not
    // serialize the requests; a binding rate staggers the contexts.
    let bound_latency = match (scheduler, rate) {
        (Scheduler::Lrr, None) => lockstep(n, l_eff, c),
        _ => ideal(n, l_eff, c),
    };
    let bound = match rate {
        Some(r) => bound_latency.min(period * r as f64 / lanes as f64),
        None => bound_latency,
    };
    let blocks = 8;
    let transient = (l as f64 + n as f64 * period) * 2.0;
    // Enough groups that the transient is at most 0.1% of the run.
    let cycles_per_group = blocks as f64 * period / bound;
    let groups = ((transient * 1000.0 / cycles_per_group).ceil() as usize).max(4 * n);
    let batch = texture_batch(groups * lanes);
    let config = CycleConfig {
        contexts: n,
        register_file: 4096,
        tex_latency: l,
        tex_rate: rate,
        policy: TexturePolicy::Scoreboard,
        scheduler,
        ..CycleConfig::default()
    };
    let r = run(&latency_program(c, blocks), &batch, lanes, &config);
    assert_eq!(r.cycle.contexts, n);
    (r.cycle.issue_utilization, bound)
}

// Split so that the test harness runs the parts of this, the longest test of
// the crate, at once. Round robin switches contexts at every issue, so no
// stretch of ALU issues runs in one go and its runs take about three times as long.
const CONTEXT_COUNTS: [usize; 8] = [1, 2, 3, 5, 8, 13, 16, 32];

#[test]
fn latency_hiding_follows_littles_law_under_greedy_then_oldest() {
    latency_hiding_follows_littles_law(Scheduler::Gto, &CONTEXT_COUNTS);
}

#[test]
fn latency_hiding_follows_littles_law_under_loose_round_robin_up_to_13_contexts() {
    latency_hiding_follows_littles_law(Scheduler::Lrr, &CONTEXT_COUNTS[..6]);
}

#[test]
fn latency_hiding_follows_littles_law_under_loose_round_robin_from_16_contexts() {
    latency_hiding_follows_littles_law(Scheduler::Lrr, &CONTEXT_COUNTS[6..]);
}

/// The sweep N = 1..32, L = 20..1000, C = 1..64: greedy-then-oldest follows
/// min(1, N·(C+1)/(C+1+L)); loose round robin its lockstep form.
fn latency_hiding_follows_littles_law(scheduler: Scheduler, context_counts: &[usize]) {
    for &n in context_counts {
        for &l in &[20, 100, 333, 1000] {
            for &c in &[1, 3, 7, 20, 64] {
                let (measured, predicted) = steady_utilization(n, l, c, scheduler, None);
                let error = (measured - predicted).abs() / predicted;
                assert!(
                    error <= 0.01,
                    "{scheduler:?} N={n} L={l} C={c}: utilization {measured:.5}, theory {predicted:.5} ({:.2}% off)",
                    error * 100.0
                );
            }
        }
    }
}

#[test]
fn lockstep_round_robin_never_beats_the_ideal() {
    for &n in &[1, 2, 4, 8, 16, 32, 64] {
        for &l in &[1, 20, 100, 1000] {
            for &c in &[1, 7, 64] {
                assert!(lockstep(n, l, c) <= ideal(n, l, c) + 1e-12, "N={n} L={l} C={c}");
            }
        }
    }
}

#[test]
fn texture_rate_bounds_the_issue_rate() {
    // A request of 8 lanes × 1 texel at R texels per cycle: at most R/8 requests,
    // so at most (C+1)·R/8 issues, per cycle. In these cases that bound binds.
    for scheduler in [Scheduler::Gto, Scheduler::Lrr] {
        for &(n, l, c, r) in &[(16, 100, 3, 1), (32, 50, 1, 2), (8, 20, 15, 1), (32, 400, 7, 1), (64, 100, 1, 4)] {
            let (measured, predicted) = steady_utilization(n, l, c, scheduler, Some(r));
            let error = (measured - predicted).abs() / predicted;
            assert!(
                error <= 0.01,
                "{scheduler:?} N={n} L={l} C={c} R={r}: utilization {measured:.5}, theory {predicted:.5}"
            );
        }
    }
}

#[test]
fn a_result_is_usable_exactly_latency_plus_one_cycles_after_issue() {
    struct Issues(Vec<(u64, u32)>);
    impl shadercore_core::cycle::Observer for Issues {
        fn issue(&mut self, cycle: u64, _: usize, _: usize, issue: &shadercore_core::Issue) {
            self.0.push((cycle, issue.pc));
        }
    }
    let batch = texture_batch(8);
    let program = assemble("t.sasm", "sample r0, v0, t0, s0\nmov r5, l(1)\nadd o0, r0, r5\n").unwrap().program;
    let kernel = Kernel::compile(&program, &batch).unwrap();
    for l in [1, 2, 200, 100_000] {
        for policy in [TexturePolicy::Scoreboard, TexturePolicy::StallOnIssue] {
            let config = CycleConfig { contexts: 1, tex_latency: l, policy, ..CycleConfig::default() };
            let mut seen = Issues(Vec::new());
            run_cycle(&kernel, &batch, &RunConfig::new(8).unwrap(), &config, &mut seen).unwrap();
            // Scoreboard: the independent mov issues right after; stall-on-issue waits.
            let mov_at = if policy == TexturePolicy::Scoreboard { 1 } else { 1 + l };
            assert_eq!(seen.0, vec![(0, 0), (mov_at, 1), ((1 + l).max(mov_at + 1), 2)], "L={l} {policy:?}");
        }
    }
}

#[test]
fn stall_reasons_name_every_idle_cycle() {
    let batch = texture_batch(8 * 3);
    let src = latency_program(2, 2);
    // One context: every idle cycle waits on a texture; three groups, no tail.
    let r = run(&src, &batch, 8, &CycleConfig { contexts: 1, tex_latency: 50, ..CycleConfig::default() });
    let s = r.cycle.stall_cycles;
    assert_eq!(s.texture_wait, 3 * 2 * 50);
    assert_eq!(s.drain + s.launch + s.switch + s.texture_queue + s.alu_wait, 0);
    // Four slots for three groups: one is empty from the start, so idle cycles are the drain.
    let r = run(&src, &batch, 8, &CycleConfig { contexts: 4, tex_latency: 50, ..CycleConfig::default() });
    assert!(r.cycle.stall_cycles.drain > 0 && r.cycle.stall_cycles.texture_wait == 0);
    // Launch cost: each of three groups pays it in one slot.
    let r =
        run(&src, &batch, 8, &CycleConfig { contexts: 1, tex_latency: 50, launch_cost: 7, ..CycleConfig::default() });
    assert_eq!(r.cycle.stall_cycles.launch, 3 * 7);
    // Switch cost under round robin with two contexts that alternate.
    let r = run(
        &src,
        &texture_batch(16),
        8,
        &CycleConfig {
            contexts: 2,
            tex_latency: 1,
            switch_cost: 3,
            scheduler: Scheduler::Lrr,
            ..CycleConfig::default()
        },
    );
    assert!(r.cycle.stall_cycles.switch > 0);
    assert_eq!(r.cycle.stall_cycles.switch % 3, 0);
    let _ = StallReason::Drain;
}

/// k sequential `if`s on the fragment's path number (lane mod k), each with a
/// body of `m` instructions: every body runs with exactly W/k lanes active.
fn k_way_program(k: usize, m: usize) -> String {
    let mut s = String::new();
    for j in 0..k {
        s.push_str(&format!("seq r0, v0, l({j})\nif r0\n"));
        for _ in 0..m {
            s.push_str("add r1, r1, l(1)\n");
        }
        s.push_str("endif\n");
    }
    s.push_str("mov o0, r1\n");
    s
}

#[test]
fn k_way_divergence_runs_at_one_kth_efficiency() {
    let m = 5;
    for lanes in [8, 16, 32, 64] {
        for k in [1, 2, 4, 8] {
            let groups = 6;
            let n = groups * lanes;
            let mut batch = Batch::new(n);
            batch.set_input(0, (0..n).map(|i| (i % k) as f32).collect());
            let r = run(&k_way_program(k, m), &batch, lanes, &CycleConfig::default());
            let s = &r.stats;
            let (g, w, k64, m64) = (groups as u64, lanes as u64, k as u64, m as u64);
            // seq, if, endif on all lanes; each body on W/k lanes; the final mov on all.
            assert_eq!(s.issued, g * (k64 * (3 + m64) + 1), "W={lanes} k={k}");
            assert_eq!(s.lane_ops, g * (k64 * 3 * w + k64 * m64 * w / k64 + w), "W={lanes} k={k}");
            // The divergent region alone: its issues have W/k active lanes, efficiency exactly 1/k.
            let body_issues = s.active_lanes_histogram[lanes / k];
            let expected_body = g * k64 * m64 + if k == 1 { g * (k64 * 3 + 1) } else { 0 };
            assert_eq!(body_issues, expected_body, "W={lanes} k={k}");
            let region_efficiency = (body_issues * (w / k64)) as f64 / (body_issues * w) as f64;
            assert_eq!(region_efficiency, 1.0 / k as f64);
            assert_eq!(s.branches.divergent, if k == 1 { 0 } else { g * k64 });
        }
    }
}

#[test]
fn occupancy_follows_the_register_file() {
    // With F registers per lane and a program needing R, min(N, F/R) contexts
    // are resident, and utilization follows the latency formula for that many.
    let (lanes, l, c, blocks) = (8, 100, 3, 8);
    for r in [4u32, 8, 16, 32, 64] {
        // The latency program on r0..r3 only (the sample's four), then a touch of
        // r{R-1} so the program needs exactly R temporaries.
        let mut src = latency_program(c, blocks);
        src.push_str(&format!("mov r{}, l(0)\n", r - 1));
        let config = CycleConfig { contexts: 16, register_file: 64, tex_latency: l, ..CycleConfig::default() };
        let resident = (16usize).min(64 / r as usize);
        let period = (c + 1) as f64;
        let work = blocks as f64 * period + 1.0;
        // Steady state per context: `blocks` rounds of (C+1) issues + L, plus the extra mov.
        let predicted = (resident as f64 * work / (work + blocks as f64 * l as f64)).min(1.0);
        let batch = texture_batch(lanes * resident * 400);
        let result = run(&src, &batch, lanes, &config);
        assert_eq!(result.cycle.contexts, resident, "R={r}");
        assert_eq!(result.cycle.registers_per_context, r);
        let u = result.cycle.issue_utilization;
        assert!(
            (u - predicted).abs() / predicted <= 0.01,
            "R={r}: resident {resident}, utilization {u:.4}, theory {predicted:.4}"
        );
    }
}

#[test]
fn a_program_that_does_not_fit_is_an_error() {
    let batch = texture_batch(8);
    let program = assemble("t.sasm", "mov r63, l(1)\nmov o0, r63\n").unwrap().program;
    let kernel = Kernel::compile(&program, &batch).unwrap();
    let config = CycleConfig { register_file: 32, ..CycleConfig::default() };
    let err = run_cycle(&kernel, &batch, &RunConfig::new(8).unwrap(), &config, &mut NoObserver).unwrap_err();
    assert_eq!(err.to_string(), "the program needs 64 registers per context, more than the register file's 32");
}

#[test]
fn skipping_idle_stretches_makes_cost_follow_issues_not_cycles() {
    // The same program at L = 100 and L = 100000 issues the same instructions;
    // the simulated cycles differ by ~1000x. (Wall time is measured in the bench.)
    let batch = texture_batch(8 * 64);
    let src = latency_program(4, 4);
    let short = run(&src, &batch, 8, &CycleConfig { tex_latency: 100, ..CycleConfig::default() });
    let long = run(&src, &batch, 8, &CycleConfig { tex_latency: 100_000, ..CycleConfig::default() });
    assert_eq!(short.stats.issued, long.stats.issued);
    assert!(long.cycle.cycles > 500 * short.cycle.cycles / 2);
}

#[test]
fn an_empty_program_takes_no_cycles() {
    let batch = texture_batch(20);
    let program = assemble("empty.sasm", "; nothing\n").unwrap().program;
    let kernel = Kernel::compile(&program, &batch).unwrap();
    let r = run_cycle(&kernel, &batch, &RunConfig::new(8).unwrap(), &CycleConfig::default(), &mut NoObserver).unwrap();
    assert_eq!((r.cycle.cycles, r.stats.issued), (0, 0));
}
