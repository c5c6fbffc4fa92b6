//! Loading a batch: NumPy columns beside the JSON form of the same batch.
//!
//! Writes a batch of 8 float32 input columns as eight `.npy` files, as one
//! uncompressed `.npz` and (for the smaller size only: 16 M fragments of JSON
//! would be 2.8 GB of text) as JSON, then times `load_batch` on each.
//! Criterion's throughput is the f32 payload (fragments × 8 × 4 bytes) per
//! second, so the figures compare directly; the files are read from the page
//! cache after the first iteration, so "npy" measures memory speed;
//! "fs_read_baseline" reads the same bytes with `std::fs::read`, the floor.
//!
//! Run: `cargo bench --bench batch_load` (needs about 2 GB of free disk in the
//! temporary folder and 3 GB of memory).

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use npyz::WriterBuilder;
use std::hint::black_box;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

const COLUMNS: usize = 8;

fn column(n: usize, k: usize) -> Vec<f32> {
    let mut s = 0x9e37_79b9u32.wrapping_mul(k as u32 + 1);
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1 << 24) as f32 * 2.0 - 1.0
        })
        .collect()
}

fn npy_file(path: &Path, data: &[f32]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = npyz::WriteOptions::new().default_dtype().shape(&[data.len() as u64]).writer(file).begin_nd().unwrap();
    w.extend(data.iter().copied()).unwrap();
    w.finish().unwrap();
}

const UNIFORMS: &str = r#""constants": {"cb0": [0.5, 0.25]}, "samplers": {"s0": {"filter": "bilinear"}}"#;

/// Writes the batch in every form into `dir`: `npy.json`, `npz.json` and, if `json`, `batch.json`.
fn write_forms(dir: &Path, n: usize, json: bool) {
    std::fs::create_dir_all(dir).unwrap();
    let cols: Vec<Vec<f32>> = (0..COLUMNS).map(|k| column(n, k)).collect();
    let mut inputs = Vec::new();
    let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(std::fs::File::create(dir.join("f.npz")).unwrap()));
    let stored = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(n * 4 > u32::MAX as usize / 2);
    for (k, c) in cols.iter().enumerate() {
        npy_file(&dir.join(format!("v{k}.npy")), c);
        inputs.push(format!(r#""v{k}": {{"npy": "v{k}.npy"}}"#));
        zip.start_file(format!("v{k}.npy"), stored).unwrap();
        zip.write_all(&std::fs::read(dir.join(format!("v{k}.npy"))).unwrap()).unwrap();
    }
    zip.finish().unwrap();
    let doc = |inputs: &str| format!(r#"{{"fragments": {n}, "inputs": {{{inputs}}}, {UNIFORMS}}}"#);
    std::fs::write(dir.join("npy.json"), doc(&inputs.join(", "))).unwrap();
    std::fs::write(dir.join("npz.json"), doc(r#""npz": "f.npz""#)).unwrap();
    if json {
        // As Python's json.dumps writes float32 values turned into floats: the shortest f64 digits.
        let mut text = format!(r#"{{"fragments": {n}, {UNIFORMS}, "inputs": {{"#);
        for (k, c) in cols.iter().enumerate() {
            text.push_str(&format!(r#"{}"v{k}": ["#, if k > 0 { ", " } else { "" }));
            for (i, x) in c.iter().enumerate() {
                text.push_str(if i > 0 { ", " } else { "" });
                text.push_str(&(*x as f64).to_string());
            }
            text.push(']');
        }
        text.push_str("}}");
        std::fs::write(dir.join("batch.json"), text).unwrap();
    }
}

fn load(path: PathBuf) -> shadercore_core::Batch {
    shadercore_batch::load_batch(&path).unwrap()
}

fn batch_load(c: &mut Criterion) {
    let root = std::env::temp_dir().join(format!("shadercore-batch-load-{}", std::process::id()));
    for (n, label, json) in [(1usize << 20, "1M", true), (16 << 20, "16M", false)] {
        let dir = root.join(label);
        write_forms(&dir, n, json);
        let npy = load(dir.join("npy.json"));
        if json {
            let from_json = load(dir.join("batch.json"));
            assert!(npy.inputs == from_json.inputs, "the forms load the same values");
            let bytes = std::fs::metadata(dir.join("batch.json")).unwrap().len();
            eprintln!("{label}: batch.json is {:.0} MB for {} MB of f32", bytes as f64 / 1e6, (n * COLUMNS * 4) >> 20);
        }
        assert!(npy.inputs == load(dir.join("npz.json")).inputs);
        drop(npy);
        let mut group = c.benchmark_group(format!("batch_load/{label}x{COLUMNS}"));
        group.throughput(Throughput::Bytes((n * COLUMNS * 4) as u64));
        group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
        // The floor: the same bytes read into fresh buffers with std::fs::read.
        group.bench_function("fs_read_baseline", |b| {
            b.iter(|| {
                let files: Vec<Vec<u8>> =
                    (0..COLUMNS).map(|k| std::fs::read(dir.join(format!("v{k}.npy"))).unwrap()).collect();
                black_box(files)
            })
        });
        group.bench_function("npy", |b| b.iter(|| black_box(load(dir.join("npy.json")))));
        group.bench_function("npz", |b| b.iter(|| black_box(load(dir.join("npz.json")))));
        if json {
            group.bench_function("json", |b| b.iter(|| black_box(load(dir.join("batch.json")))));
        }
        group.finish();
        std::fs::remove_dir_all(&dir).ok();
    }
    std::fs::remove_dir_all(&root).ok();
}

criterion_group!(benches, batch_load);
criterion_main!(benches);
