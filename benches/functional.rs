//! Functional-mode throughput (fragments/s) of the shipped programs at
//! W = 8, 16, 32, 64, beside a hand-written native Rust version of the same
//! math measured in the same run. Compare the ratios, not the absolute
//! numbers: these machines are shared and noisy. The simulator runs into
//! output columns allocated once ([`run_kernel_into`]), as the native
//! version writes into buffers of its own.
//!
//! Run: `cargo bench --bench functional` (add `-- --quick` for a fast pass).

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shadercore_core::math::vector as vm;
use shadercore_core::{run_kernel, run_kernel_into, Batch, Kernel, Outputs, RunConfig};
use shadercore_isa::assemble;
use shadercore_texture::{Filter, Sampler, Texture, Wrap};
use std::hint::black_box;
use std::time::Duration;
use wide::f32x8;

const FRAGMENTS: usize = 1 << 16;

/// A deterministic stream of numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn program(name: &str) -> shadercore_isa::Program {
    let path = format!("{}/../programs/{name}", env!("CARGO_MANIFEST_DIR"));
    let source = std::fs::read_to_string(&path).expect("shipped program");
    assemble(&path, &source).expect("shipped program assembles").program
}

/// Unit normals facing the viewer, uvs over a few repeats, positions on a sphere of radius 2.
fn batch(rng: &mut Lcg) -> Batch {
    let mut b = Batch::new(FRAGMENTS);
    let mut cols: Vec<Vec<f32>> = (0..6).map(|_| Vec::with_capacity(FRAGMENTS)).collect();
    let mut uv: Vec<Vec<f32>> = (0..2).map(|_| Vec::with_capacity(FRAGMENTS)).collect();
    for _ in 0..FRAGMENTS {
        let (x, y) = (rng.next() * 1.4 - 0.7, rng.next() * 1.4 - 0.7);
        let z = (1.0 - x * x - y * y).sqrt();
        for (k, c) in [x, y, z].into_iter().enumerate() {
            cols[k].push(c);
            cols[k + 3].push(2.0 * c);
        }
        uv[0].push(rng.next() * 4.0);
        uv[1].push(rng.next() * 4.0);
    }
    for (k, c) in cols.into_iter().enumerate() {
        b.set_input(k, c);
    }
    let [u, v] = [uv[0].clone(), uv[1].clone()];
    b.set_input(6, u);
    b.set_input(7, v);
    b
}

fn diffuse_batch(rng: &mut Lcg) -> Batch {
    let mut b = batch(rng);
    // The diffuse listing reads uv from v4, v5 (and the normal from v0..v2).
    let u = b.inputs[6].take().unwrap();
    let v = b.inputs[7].take().unwrap();
    b.inputs[3] = None;
    b.set_input(4, u);
    b.set_input(5, v);
    let texels = (0..64 * 64).map(|_| [rng.next(), rng.next(), rng.next(), 1.0]).collect();
    b.textures[0] = Some(Texture::new(64, 64, texels).unwrap());
    b.samplers[0] = Some(Sampler::new(Filter::Bilinear, Wrap::Repeat));
    let l = [-0.4f32, 0.5, 0.77];
    let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    b.constants = l.iter().map(|c| c / n).collect();
    b
}

fn blinn_batch(rng: &mut Lcg) -> Batch {
    let mut b = batch(rng);
    b.constants = vec![
        3.0, 4.0, 5.0, 0.0, 0.0, 6.0, 0.8, 0.3, 0.2, 1.0, 1.0, 1.0, 32.0, 0.1, 0.1, 0.1, 0.9, 0.9, 0.9, 0.8, 0.8, 0.8,
    ];
    b
}

/// The diffuse shader written directly: sample, then kd * clamp(n.l, 0, 1).
fn native_diffuse(b: &Batch, out: &mut [Vec<f32>; 4]) {
    let [nx, ny, nz] = [0, 1, 2].map(|k| b.inputs[k].as_deref().unwrap());
    let (u, v) = (b.inputs[4].as_deref().unwrap(), b.inputs[5].as_deref().unwrap());
    let tex = b.textures[0].as_ref().unwrap();
    let sampler = b.samplers[0].unwrap();
    let l = [b.constants[0], b.constants[1], b.constants[2]];
    for i in 0..b.fragments {
        let kd = shadercore_texture::sample(tex, sampler, u[i], v[i]);
        let cos = (nx[i] * l[0] + ny[i] * l[1] + nz[i] * l[2]).clamp(0.0, 1.0);
        out[0][i] = kd[0] * cos;
        out[1][i] = kd[1] * cos;
        out[2][i] = kd[2] * cos;
        out[3][i] = 1.0;
    }
}

/// Blinn-Phong with a point light, hand-written over 8-lane `wide` vectors.
fn native_blinn(b: &Batch, out: &mut [Vec<f32>; 4]) {
    let col = |k: usize| b.inputs[k].as_deref().unwrap();
    let (nx, ny, nz, px, py, pz) = (col(0), col(1), col(2), col(3), col(4), col(5));
    let c = |i: usize| f32x8::splat(b.constants[i]);
    let load = |s: &[f32], i: usize| f32x8::new(s[i..i + 8].try_into().unwrap());
    let one = f32x8::splat(1.0);
    let zero = f32x8::splat(0.0);
    for i in (0..b.fragments).step_by(8) {
        let (nx, ny, nz) = (load(nx, i), load(ny, i), load(nz, i));
        let (px, py, pz) = (load(px, i), load(py, i), load(pz, i));
        let inv = one / (nx * nx + ny * ny + nz * nz).sqrt();
        let (nx, ny, nz) = (nx * inv, ny * inv, nz * inv);
        let (lx, ly, lz) = (c(0) - px, c(1) - py, c(2) - pz);
        let inv = one / (lx * lx + ly * ly + lz * lz).sqrt();
        let (lx, ly, lz) = (lx * inv, ly * inv, lz * inv);
        let (vx, vy, vz) = (c(3) - px, c(4) - py, c(5) - pz);
        let inv = one / (vx * vx + vy * vy + vz * vz).sqrt();
        let (hx, hy, hz) = (vx * inv + lx, vy * inv + ly, vz * inv + lz);
        let inv = one / (hx * hx + hy * hy + hz * hz).sqrt();
        let (hx, hy, hz) = (hx * inv, hy * inv, hz * inv);
        let diff = (nx * lx + ny * ly + nz * lz).max(zero).min(one);
        let spec = vm::pow((nx * hx + ny * hy + nz * hz).max(zero).min(one), c(12));
        for (ch, column) in out.iter_mut().enumerate().take(3) {
            let rgb = (c(16 + ch) * diff + c(13 + ch)) * c(6 + ch) + c(19 + ch) * spec * c(9 + ch);
            column[i..i + 8].copy_from_slice(&rgb.to_array());
        }
        out[3][i..i + 8].copy_from_slice(&one.to_array());
    }
}

fn bench_program(c: &mut Criterion, name: &str, file: &str, b: &Batch, native: fn(&Batch, &mut [Vec<f32>; 4])) {
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(FRAGMENTS as u64));
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    let kernel = Kernel::compile(&program(file), b).unwrap();
    let mut outputs = Outputs::default();
    for lanes in [8, 16, 32, 64] {
        let config = RunConfig::new(lanes).unwrap();
        group.bench_with_input(BenchmarkId::new("shadercore", lanes), &lanes, |bench, _| {
            bench.iter(|| black_box(run_kernel_into(&kernel, b, &config, &mut outputs).unwrap()))
        });
    }
    let mut out: [Vec<f32>; 4] = std::array::from_fn(|_| vec![0.0; FRAGMENTS]);
    // Same math on both sides: the baseline must produce the simulator's image.
    native(b, &mut out);
    let sim = run_kernel(&kernel, b, &RunConfig::new(8).unwrap()).unwrap().outputs;
    for (ch, column) in out.iter().enumerate() {
        let sim = sim.register(ch as u8).unwrap();
        let worst = column.iter().zip(sim).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "{name}: native o{ch} differs from the simulator by {worst}");
    }
    group.bench_function("native", |bench| bench.iter(|| native(black_box(b), &mut out)));
    group.finish();
}

fn functional(c: &mut Criterion) {
    let mut rng = Lcg(7);
    let diffuse = diffuse_batch(&mut rng);
    bench_program(c, "diffuse", "diffuse.sasm", &diffuse, native_diffuse);
    let blinn = blinn_batch(&mut rng);
    bench_program(c, "blinn_phong_point", "blinn_phong_point.sasm", &blinn, native_blinn);
    unused_texture(c, &blinn, &mut rng);
}

/// A run models only what the program uses: the same ALU-only program with
/// and without a (large, mip-mapped) texture in the batch that it never samples.
fn unused_texture(c: &mut Criterion, b: &Batch, rng: &mut Lcg) {
    let mut group = c.benchmark_group("unused_texture");
    group.throughput(Throughput::Elements(FRAGMENTS as u64));
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    let kernel = Kernel::compile(&program("blinn_phong_point.sasm"), b).unwrap();
    let mut with = b.clone();
    let texels = (0..1024 * 1024).map(|_| [rng.next(), rng.next(), rng.next(), 1.0]).collect();
    with.textures[0] = Some(Texture::new(1024, 1024, texels).unwrap());
    with.samplers[0] = Some(Sampler::trilinear(Wrap::Repeat));
    let config = RunConfig::new(16).unwrap();
    group.bench_function("without", |bench| bench.iter(|| black_box(run_kernel(&kernel, b, &config).unwrap())));
    group.bench_function("with", |bench| bench.iter(|| black_box(run_kernel(&kernel, &with, &config).unwrap())));
    group.finish();
}

criterion_group!(benches, functional);
criterion_main!(benches);
