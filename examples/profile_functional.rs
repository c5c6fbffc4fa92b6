//! Runs one shipped program many times in functional mode, for profilers:
//! `cargo build --release --example profile_functional` then
//! `perf record target/release/examples/profile_functional blinn_phong_point 8 200`.

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use shadercore_core::{run_kernel, Kernel, RunConfig};
use std::path::Path;

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "blinn_phong_point".into());
    let lanes: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(8);
    let reps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let mode = args.next().unwrap_or_else(|| "functional".into());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("programs");
    let src = std::fs::read_to_string(dir.join(format!("{name}.sasm"))).expect("program");
    let program = shadercore_isa::assemble(&name, &src).expect("assembles").program;
    let batch = shadercore_batch::load_batch(&dir.join(format!("{name}.batch.json"))).expect("batch");
    let kernel = Kernel::compile(&program, &batch).expect("compiles");
    let run = RunConfig::new(lanes).expect("lanes");
    let config = shadercore_core::CycleConfig::default();
    let start = std::time::Instant::now();
    let mut issued = 0;
    for _ in 0..reps {
        issued += if mode == "cycle" {
            shadercore_core::cycle::run_cycle(&kernel, &batch, &run, &config, &mut shadercore_core::cycle::NoObserver)
                .expect("runs")
                .stats
                .issued
        } else {
            run_kernel(&kernel, &batch, &run).expect("runs").stats.issued
        };
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{name} W={lanes} {mode}: {:.2} M fragments/s, {:.1} M issues/s",
        (batch.fragments * reps) as f64 / secs / 1e6,
        issued as f64 / secs / 1e6
    );
}
