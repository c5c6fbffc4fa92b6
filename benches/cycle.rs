//! Cycle mode beside functional mode, in the same run, on the shipped
//! programs and batches; and the cost of a huge texture latency, which the
//! idle-stretch skipping should make about the same as a small one.
//!
//! Run: `cargo bench --bench cycle`. Criterion reports fragments/s; the
//! issued-instructions-per-second figure is fragments/s × issues per fragment,
//! printed once per program at the start.

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::{run_kernel, Kernel, RunConfig};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn load(name: &str) -> (Kernel, shadercore_core::Batch) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../programs");
    let src = std::fs::read_to_string(dir.join(format!("{name}.sasm"))).unwrap();
    let program = shadercore_isa::assemble(name, &src).unwrap().program;
    let batch = shadercore_batch::load_batch(&dir.join(format!("{name}.batch.json"))).unwrap();
    let kernel = Kernel::compile(&program, &batch).unwrap();
    (kernel, batch)
}

fn modes(c: &mut Criterion) {
    for name in ["diffuse", "blinn_phong_point", "branchy", "divergent8"] {
        let (kernel, batch) = load(name);
        let mut group = c.benchmark_group(format!("modes/{name}"));
        group.throughput(Throughput::Elements(batch.fragments as u64));
        group.sample_size(10).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2));
        let run = RunConfig::new(8).unwrap();
        let config = CycleConfig::default();
        let issued = run_kernel(&kernel, &batch, &run).unwrap().stats.issued;
        eprintln!("{name}: {:.3} issued instructions per fragment at W=8", issued as f64 / batch.fragments as f64);
        group.bench_function("functional", |b| b.iter(|| black_box(run_kernel(&kernel, &batch, &run).unwrap())));
        group.bench_function("cycle", |b| {
            b.iter(|| black_box(run_cycle(&kernel, &batch, &run, &config, &mut NoObserver).unwrap()))
        });
        group.finish();
    }
}

fn latency(c: &mut Criterion) {
    let (kernel, batch) = load("diffuse");
    let mut group = c.benchmark_group("tex_latency/diffuse");
    group.throughput(Throughput::Elements(batch.fragments as u64));
    group.sample_size(10).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2));
    let run = RunConfig::new(8).unwrap();
    for l in [100u64, 100_000] {
        let config = CycleConfig { tex_latency: l, contexts: 16, ..CycleConfig::default() };
        group.bench_with_input(BenchmarkId::from_parameter(l), &l, |b, _| {
            b.iter(|| black_box(run_cycle(&kernel, &batch, &run, &config, &mut NoObserver).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, modes, latency);
criterion_main!(benches);
