//! Timing never changes results: on every shipped program and batch, cycle
//! mode under many core configurations gives outputs bit-identical to
//! functional mode and the same exact counts; and the outputs are the same
//! bits whatever the lane count.

use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver, Scheduler, TexturePolicy};
use shadercore_core::{run_kernel, Kernel, Outputs, RunConfig};
use std::path::Path;

fn shipped() -> Vec<(String, shadercore_isa::Program, shadercore_core::Batch)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("programs");
    let mut out = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for path in entries {
        if path.extension().is_some_and(|e| e == "sasm") {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let batch_path = dir.join(format!("{stem}.batch.json"));
            // The scene library (lib_*.sasm) ships scenes instead; tests/scenes.rs covers it.
            if let Some(name) = stem.strip_prefix("lib_") {
                assert!(dir.join(format!("scenes/{name}.scene.json")).exists(), "{stem}.sasm ships without its scene");
                continue;
            }
            assert!(batch_path.exists(), "{stem}.sasm ships without {stem}.batch.json");
            let src = std::fs::read_to_string(&path).unwrap();
            let program = shadercore_isa::assemble(&stem, &src).unwrap_or_else(|d| panic!("{d}")).program;
            let batch = shadercore_batch::load_batch(&batch_path).unwrap();
            out.push((stem, program, batch));
        }
    }
    assert!(out.len() >= 4);
    out
}

fn bits(o: &Outputs) -> Vec<Vec<u32>> {
    // NaN payloads are not part of the contract; every other bit is.
    o.values.iter().map(|c| c.iter().map(|x| if x.is_nan() { u32::MAX } else { x.to_bits() }).collect()).collect()
}

#[test]
fn cycle_mode_outputs_and_counts_equal_functional_mode() {
    let configs = [
        CycleConfig::default(),
        CycleConfig { contexts: 1, ..CycleConfig::default() },
        CycleConfig { contexts: 16, tex_latency: 1, scheduler: Scheduler::Lrr, ..CycleConfig::default() },
        CycleConfig { contexts: 7, tex_rate: Some(3), policy: TexturePolicy::StallOnIssue, ..CycleConfig::default() },
        CycleConfig {
            contexts: 5,
            switch_cost: 2,
            launch_cost: 9,
            alu_latency: 4,
            scheduler: Scheduler::Lrr,
            ..CycleConfig::default()
        },
        CycleConfig { contexts: 64, register_file: 64, tex_latency: 100_000, ..CycleConfig::default() },
    ];
    for (name, program, batch) in shipped() {
        let mut reference: Option<Vec<Vec<u32>>> = None;
        for lanes in [8, 13, 64] {
            let run = RunConfig::new(lanes).unwrap();
            let kernel = Kernel::compile(&program, &batch).unwrap();
            let functional = run_kernel(&kernel, &batch, &run).unwrap();
            let b = bits(&functional.outputs);
            match &reference {
                None => reference = Some(b.clone()),
                Some(r) => assert!(r == &b, "{name}: outputs at W={lanes} differ from W=8"),
            }
            for config in &configs {
                let cycle = run_cycle(&kernel, &batch, &run, config, &mut NoObserver).unwrap();
                assert!(bits(&cycle.outputs) == b, "{name} W={lanes} {config:?}: cycle outputs differ");
                assert_eq!(cycle.outputs.killed, functional.outputs.killed);
                assert_eq!(cycle.stats, functional.stats, "{name} W={lanes} {config:?}: counts differ");
                assert_eq!(cycle.cycle.cycles, cycle.stats.issued + cycle.cycle.stall_cycles.total());
                assert_eq!(cycle.cycle.context_issued.iter().sum::<u64>(), cycle.stats.issued);
            }
        }
    }
}

#[test]
fn the_lectures_branch_costs_what_its_active_lanes_say() {
    // programs/branchy.sasm: 3 instructions before the if-side (mov, sgt, if),
    // 3 on the x > 0 side, else, 2 on the other side, endif, 4 after.
    let (_, program, batch) = shipped().into_iter().find(|(n, _, _)| n == "branchy").unwrap();
    let x = batch.inputs[0].as_ref().unwrap();
    let (w, h) = batch.image_size.unwrap();
    assert!(w % 2 == 0 && h % 2 == 0, "the test assumes whole quads");
    // The image runs as 2x2 quads, row-major over the image, W/4 quads per group.
    let mut quads: Vec<[f32; 4]> = Vec::new();
    for qy in 0..h as usize / 2 {
        for qx in 0..w as usize / 2 {
            let at = |dx: usize, dy: usize| x[(2 * qy + dy) * w as usize + 2 * qx + dx];
            quads.push([at(0, 0), at(1, 0), at(0, 1), at(1, 1)]);
        }
    }
    for lanes in [8, 16, 64] {
        let (mut issued, mut lane_ops, mut divergent) = (0u64, 0u64, 0u64);
        let groups: Vec<Vec<f32>> = quads.chunks(lanes / 4).map(|g| g.concat()).collect();
        for group in &groups {
            let all = group.len() as u64;
            let taken = group.iter().filter(|&&v| v > 0.0).count() as u64;
            let other = all - taken;
            issued += 3 + 1 + 1 + 4 + if taken > 0 { 3 } else { 0 } + if other > 0 { 2 } else { 0 };
            // else and endif count the lanes of the enclosing block.
            lane_ops += 3 * all + 3 * taken + all + 2 * other + all + 4 * all;
            divergent += (taken > 0 && other > 0) as u64;
        }
        let r =
            run_kernel(&Kernel::compile(&program, &batch).unwrap(), &batch, &RunConfig::new(lanes).unwrap()).unwrap();
        assert_eq!(r.stats.issued, issued, "W={lanes}");
        assert_eq!(r.stats.lane_ops, lane_ops, "W={lanes}");
        assert_eq!(r.stats.branches.divergent, divergent, "W={lanes}");
        assert_eq!(r.stats.simd_efficiency, lane_ops as f64 / (issued as f64 * lanes as f64));
        assert!(divergent > 0, "the shipped batch must diverge");
    }
}

#[test]
fn eight_paths_on_eight_lanes_run_at_one_eighth() {
    let (_, program, batch) = shipped().into_iter().find(|(n, _, _)| n == "divergent8").unwrap();
    let r = run_kernel(&Kernel::compile(&program, &batch).unwrap(), &batch, &RunConfig::new(8).unwrap()).unwrap();
    let groups = (batch.fragments / 8) as u64;
    // Each of the 8 path bodies (3 instructions) runs with exactly one lane of eight.
    assert_eq!(r.stats.active_lanes_histogram[1], groups * 8 * 3);
    assert_eq!(r.stats.active_lanes_histogram[1..8].iter().sum::<u64>(), groups * 8 * 3);
    let body_efficiency = (groups * 8 * 3) as f64 / ((groups * 8 * 3) as f64 * 8.0);
    assert_eq!(body_efficiency, 1.0 / 8.0);
}

#[test]
fn analytical_and_sampled_estimates_track_the_cycle_count() {
    use shadercore_core::fidelity::{analytical, sampled, SampleConfig};
    for (name, program, batch) in shipped() {
        for config in [
            CycleConfig::default(),
            CycleConfig { contexts: 16, tex_latency: 400, ..CycleConfig::default() },
            CycleConfig { contexts: 8, scheduler: Scheduler::Lrr, tex_rate: Some(8), ..CycleConfig::default() },
        ] {
            let run = RunConfig::new(8).unwrap();
            let kernel = Kernel::compile(&program, &batch).unwrap();
            let truth = run_cycle(&kernel, &batch, &run, &config, &mut NoObserver).unwrap();
            let functional = run_kernel(&kernel, &batch, &run).unwrap();
            let t = truth.cycle.cycles as f64;
            let a = analytical(&kernel, &functional.stats, &config);
            // The closed form is a model: its error is reported, and bounded here loosely.
            let err = (a.cycles.value - t).abs() / t;
            assert!(err < 0.25, "{name} {config:?}: analytical {} vs {t} ({:.1}% off)", a.cycles.value, err * 100.0);
            for sample in [SampleConfig::default(), SampleConfig { rate: 0.3, random: true, seed: 7, chunk_groups: 32 }]
            {
                let s = sampled(&kernel, &batch, &functional.stats, &run, &config, &sample).unwrap();
                let err = (s.cycles.value - t).abs() / t;
                assert!(err < 0.05, "{name} {config:?} {sample:?}: sampled {:?} vs {t}", s.cycles);
                assert!(s.cycles.covers(t), "{name} {config:?} {sample:?}: the interval {:?} misses {t}", s.cycles);
            }
        }
    }
}
