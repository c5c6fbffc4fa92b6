//! The Mesa peer shaders (issue 7, `programs/peer/`): shading throughput
//! (fragments/s) of the simulator's functional run at W = 8 and 64, beside a
//! hand-written native version of each shader's math over 8-lane `wide`
//! vectors (f32x8; the ISA's `wide` math functions are f32x8), measured in the
//! same run. Both sides shade the same 256×256 image batch (64K fragments of
//! bench.c's attributes, precomputed in structure-of-arrays form) into SoA
//! outputs; nothing is rasterized or encoded. The native `diffuse_tex` samples
//! through the same texture unit code (`shadercore_texture::sample_texture`,
//! with the LOD from the 2×2 quad's uv differences), so its ratio measures the
//! interpreter's overhead around an identical texture filter.
//!
//! Before timing, each native version is checked against the simulator's
//! outputs (within 1e-5, or the branch side they pick must agree).
//!
//! The simulator runs into output columns allocated once
//! ([`run_kernel_into`]), as the native version writes into buffers of its own.
//!
//! Run: `cargo bench --bench peer` (add `-- --quick` for a fast pass); the
//! ratio interpreter/native is the fragments/s of `shadercore/W` over `native`.

// Test, bench and example code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use shadercore_core::math::vector as vm;
use shadercore_core::{run_kernel, run_kernel_into, Batch, Kernel, Outputs, RunConfig};
use shadercore_isa::assemble;
use shadercore_reference::peer::{self, Shader};
use shadercore_texture::{Footprint, Sampler, Texture, Wrap};
use std::hint::black_box;
use std::time::Duration;
use wide::f32x8;

const SIDE: u32 = 256;
const FRAGMENTS: usize = (SIDE * SIDE) as usize;

fn program(name: &str) -> shadercore_isa::Program {
    let path = format!("{}/../programs/peer/{name}.sasm", env!("CARGO_MANIFEST_DIR"));
    let source = std::fs::read_to_string(&path).expect("shipped program");
    assemble(&path, &source).expect("shipped program assembles").program
}

/// bench.c's attributes at the pixel centres of a SIDE×SIDE framebuffer (top row
/// first, as image batches are), its uniforms for that size, and for
/// diffuse_tex its texture with a trilinear, repeating sampler.
fn batch(shader: Shader) -> Batch {
    let mut b = Batch::new(FRAGMENTS);
    b.image_size = Some((SIDE, SIDE));
    for (k, c) in peer::attribute_columns(SIDE, SIDE).into_iter().enumerate() {
        b.set_input(k, c);
    }
    b.constants = shader.constants(SIDE, SIDE);
    if shader == Shader::DiffuseTex {
        let texels = peer::texture_rgba8().chunks(4).map(|t| std::array::from_fn(|c| t[c] as f32 / 255.0)).collect();
        b.textures[0] = Some(Texture::new(peer::TEX_SIZE, peer::TEX_SIZE, texels).unwrap());
        b.samplers[0] = Some(Sampler::trilinear(Wrap::Repeat));
    }
    b
}

type Out = [Vec<f32>; 4];

#[inline(always)]
fn load(s: &[f32], i: usize) -> f32x8 {
    f32x8::new(s[i..i + 8].try_into().unwrap())
}

#[inline(always)]
fn store(out: &mut Out, i: usize, rgb: [f32x8; 3]) {
    for (ch, v) in rgb.into_iter().enumerate() {
        out[ch][i..i + 8].copy_from_slice(&v.to_array());
    }
    out[3][i..i + 8].copy_from_slice(&[1.0; 8]);
}

fn col(b: &Batch, k: usize) -> &[f32] {
    b.inputs[k].as_deref().unwrap()
}

fn normalize(x: f32x8, y: f32x8, z: f32x8) -> (f32x8, f32x8, f32x8) {
    let inv = vm::rsq((x * x + y * y) + z * z);
    (x * inv, y * inv, z * inv)
}

fn clamp01(x: f32x8) -> f32x8 {
    vm::min(vm::max(x, f32x8::splat(0.0)), f32x8::splat(1.0))
}

/// kd = texture(tex, uv).rgb (trilinear; LOD from the quad), times clamp(dot(l, normalize(n)), 0, 1).
fn native_diffuse_tex(b: &Batch, tex: &Texture, out: &mut Out) {
    let (nx, ny, nz, u, v) = (col(b, 3), col(b, 4), col(b, 5), col(b, 6), col(b, 7));
    let sampler = b.samplers[0].unwrap();
    let c = |i: usize| f32x8::splat(b.constants[i]);
    let w = SIDE as usize;
    let mut kd = [[0.0f32; 8]; 3];
    for i in (0..FRAGMENTS).step_by(8) {
        for lane in 0..8 {
            let f = i + lane;
            let q = ((f / w) & !1) * w + ((f % w) & !1); // the quad's top-left pixel
            let fp = Footprint {
                dudx: u[q + 1] - u[q],
                dvdx: v[q + 1] - v[q],
                dudy: u[q + w] - u[q],
                dvdy: v[q + w] - v[q],
            };
            let lambda = shadercore_texture::lod_from_derivatives(fp, tex.width(), tex.height());
            let rgba = shadercore_texture::sample_texture(tex, &sampler, [u[f], v[f], 0.0], lambda).rgba;
            for (k, c) in kd.iter_mut().zip(rgba) {
                k[lane] = c;
            }
        }
        let (x, y, z) = normalize(load(nx, i), load(ny, i), load(nz, i));
        let cos = clamp01((c(0) * x + c(1) * y) + c(2) * z);
        store(out, i, kd.map(|k| f32x8::from(k) * cos));
    }
}

fn native_blinn_phong_spot(b: &Batch, out: &mut Out) {
    let c = |i: usize| f32x8::splat(b.constants[i]);
    let (wx, wy, wz, nx, ny, nz) = (col(b, 0), col(b, 1), col(b, 2), col(b, 3), col(b, 4), col(b, 5));
    let inv_range = f32x8::splat(1.0) / (c(21) - c(22));
    for i in (0..FRAGMENTS).step_by(8) {
        let (px, py, pz) = (load(wx, i), load(wy, i), load(wz, i));
        let (nx, ny, nz) = normalize(load(nx, i), load(ny, i), load(nz, i));
        let (lx, ly, lz) = normalize(c(0) - px, c(1) - py, c(2) - pz);
        let (vx, vy, vz) = normalize(c(6) - px, c(7) - py, c(8) - pz);
        let (hx, hy, hz) = normalize(lx + vx, ly + vy, lz + vz);
        let t = clamp01(((c(3) * -lx + c(4) * -ly) + c(5) * -lz - c(22)) * inv_range);
        let spot = (t * t) * (f32x8::splat(3.0) - f32x8::splat(2.0) * t);
        let diff = clamp01((nx * lx + ny * ly) + nz * lz);
        let spec = vm::pow(clamp01((hx * nx + hy * ny) + hz * nz), f32x8::splat(32.0));
        let rgb = [0, 1, 2].map(|k| c(12 + k) * c(15 + k) + (spot * c(9 + k)) * (c(15 + k) * diff + c(18 + k) * spec));
        store(out, i, rgb);
    }
}

/// branchX() and the branch; the taken side runs only when a lane of the 8 takes it.
fn native_branchy(b: &Batch, out: &mut Out, heavy: bool) {
    let c = |i: usize| f32x8::splat(b.constants[i]);
    let (wx, u, v) = (col(b, 0), col(b, 6), col(b, 7));
    let (half, zero) = (f32x8::splat(0.5), f32x8::splat(0.0));
    let k = |x: f32| f32x8::splat(x);
    for i in (0..FRAGMENTS).step_by(8) {
        let fx = vm::fract(load(u, i) * c(0) * half) - half;
        let fy = vm::fract(load(v, i) * c(1) * half) - half;
        let mag = clamp01(load(wx, i) * k(0.25) + half) * half + k(0.25);
        let p = fx * fy;
        let sign = vm::bool(p.simd_gt(zero)) - vm::bool(p.simd_lt(zero));
        let x = sign * mag;
        let taken = x.simd_gt(zero);
        let mut refl = c(4);
        if taken.any() {
            let mut y = vm::pow(x, c(2)) * c(3);
            if heavy {
                y += vm::sin(x * k(7.0)) * k(0.05) + vm::cos(x * k(5.0)) * k(0.05);
                y += vm::exp2(x * k(-3.0)) * k(0.05) + vm::log2(x + k(1.0)) * k(0.05);
                y += x.sqrt() * k(0.05) * vm::pow(x + half, k(1.3));
            }
            refl = taken.select(y + c(4), refl);
        }
        store(out, i, [refl; 3]);
    }
}

fn native_passthrough(b: &Batch, out: &mut Out) {
    let (nx, u, v) = (col(b, 3), col(b, 6), col(b, 7));
    for i in (0..FRAGMENTS).step_by(8) {
        store(
            out,
            i,
            [vm::fract(load(u, i)), vm::fract(load(v, i)), load(nx, i) * f32x8::splat(0.5) + f32x8::splat(0.5)],
        );
    }
}

fn native(shader: Shader, b: &Batch, tex: Option<&Texture>, out: &mut Out) {
    match shader {
        Shader::DiffuseTex => native_diffuse_tex(b, tex.unwrap(), out),
        Shader::BlinnPhongSpot => native_blinn_phong_spot(b, out),
        Shader::BranchyBlock4 | Shader::BranchyPixel => native_branchy(b, out, false),
        Shader::BranchyHeavyBlock4 | Shader::BranchyHeavyPixel => native_branchy(b, out, true),
        Shader::Passthrough => native_passthrough(b, out),
    }
}

fn bench_shader(c: &mut Criterion, shader: Shader) {
    let b = batch(shader);
    let kernel = Kernel::compile(&program(shader.name()), &b).unwrap();
    let tex = b.textures[0].clone().map(|mut t| {
        t.build_mips();
        t
    });
    let mut out: Out = std::array::from_fn(|_| vec![0.0; FRAGMENTS]);
    // Same math on both sides: the baseline must produce the simulator's image.
    native(shader, &b, tex.as_ref(), &mut out);
    let sim = run_kernel(&kernel, &b, &RunConfig::new(8).unwrap()).unwrap().outputs;
    for (ch, column) in out.iter().enumerate() {
        let sim = sim.register(ch as u8).unwrap();
        let worst = column.iter().zip(sim).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{}: native o{ch} differs from the simulator by {worst}", shader.name());
    }
    let mut group = c.benchmark_group(shader.name());
    group.throughput(Throughput::Elements(FRAGMENTS as u64));
    group.sample_size(10).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2));
    // Into output columns allocated once, as the native version writes into `out`.
    let mut outputs = Outputs::default();
    for lanes in [8, 64] {
        let config = RunConfig::new(lanes).unwrap();
        group.bench_with_input(BenchmarkId::new("shadercore", lanes), &lanes, |bench, _| {
            bench.iter(|| black_box(run_kernel_into(&kernel, &b, &config, &mut outputs).unwrap()))
        });
    }
    group.bench_function("native", |bench| bench.iter(|| native(shader, black_box(&b), tex.as_ref(), &mut out)));
    group.finish();
}

fn peer_benches(c: &mut Criterion) {
    let only = std::env::var("PEER_SHADERS").ok();
    for shader in Shader::ALL {
        if only.as_deref().is_none_or(|o| o.split(',').any(|s| s == shader.name())) {
            bench_shader(c, shader);
        }
    }
}

criterion_group!(benches, peer_benches);
criterion_main!(benches);
