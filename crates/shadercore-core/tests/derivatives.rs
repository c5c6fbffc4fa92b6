//! Image batches run as 2×2 quads: `ddx`/`ddy`, helper lanes at odd edges,
//! the implicit LOD of `sample` from the quad's coordinates, and the
//! explicit (`sample_l`) and biased (`sample_b`) forms, checked against the
//! f64 texture reference (`shadercore_reference::texture`).
//!
//! Every input here is chosen so that the f32 arithmetic involved is exact:
//! slopes, offsets and texture coordinates are small dyadic rationals, so the
//! differences of a quad, the helper lanes' linear extrapolation
//! `2·near − far` and, for power-of-two scales, the LOD `0.5·log2(k²)` (log2
//! is exact on powers of two) are all exact, and the tests compare bit for
//! bit. Where they cannot be (a scale k that is not a power of two), the
//! tolerance is stated at the check.

use shadercore_core::{run_functional, Batch, RunConfig, RunResult};
use shadercore_isa::assemble;
use shadercore_reference::texture as reference;
use shadercore_texture::{Image, Sampler, Texture, Wrap};
use std::collections::BTreeMap;

fn run(src: &str, batch: &Batch, lanes: usize) -> RunResult {
    let program = assemble("t.sasm", src).unwrap_or_else(|d| panic!("{d}")).program;
    run_functional(&program, batch, &RunConfig::new(lanes).unwrap()).unwrap_or_else(|e| panic!("{e}"))
}

/// An image batch of w × h pixels, with `f(x, y)` as input column k for each (k, f).
fn image_batch(w: u32, h: u32, inputs: &[&dyn Fn(u32, u32) -> f32]) -> Batch {
    let mut batch = Batch { image_size: Some((w, h)), ..Batch::new((w * h) as usize) };
    for (k, f) in inputs.iter().enumerate() {
        let column = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| f(x, y)).collect();
        batch.set_input(k, column);
    }
    batch
}

/// Padded quads area − w·h: the helper lanes an image needs.
fn helpers(w: u32, h: u32) -> u64 {
    (w.div_ceil(2) * 2 * h.div_ceil(2) * 2 - w * h) as u64
}

const SIZES: [(u32, u32); 12] =
    [(1, 1), (1, 5), (5, 1), (2, 2), (3, 3), (2, 7), (7, 5), (8, 8), (13, 7), (16, 3), (9, 10), (33, 17)];
const LANES: [usize; 3] = [8, 13, 64];

/// ddx/ddy of a·x + b·y + c are exactly a and b on every quad, including the
/// quads at odd right and bottom edges, whose missing pixels are helper lanes
/// with linearly extrapolated inputs. (On an image 1 pixel wide the helper is
/// a copy of its neighbour, so ddx is 0 there; likewise ddy on 1 row.)
/// Helper lanes compute (they are counted) but write no output: every
/// fragment's o2 is its own input.
#[test]
fn derivatives_of_a_linear_input_are_its_slopes() {
    let (a, b, c) = (0.25f32, -3.5f32, 7.0f32);
    let src = "ddx o0, v0\nddy o1, v0\nmov o2, v0";
    for &(w, h) in &SIZES {
        let batch = image_batch(w, h, &[&|x, y| a * x as f32 + b * y as f32 + c]);
        for &lanes in &LANES {
            let r = run(src, &batch, lanes);
            let want_a = if w >= 2 { a } else { 0.0 };
            let want_b = if h >= 2 { b } else { 0.0 };
            let input = batch.inputs[0].as_ref().unwrap();
            for (i, input) in input.iter().enumerate() {
                let at = format!("{w}x{h} on {lanes} lanes, pixel ({}, {})", i as u32 % w, i as u32 / w);
                assert_eq!(r.outputs.register(0).unwrap()[i], want_a, "ddx at {at}");
                assert_eq!(r.outputs.register(1).unwrap()[i], want_b, "ddy at {at}");
                assert_eq!(r.outputs.register(2).unwrap()[i].to_bits(), input.to_bits(), "o2 at {at}");
                assert!(!r.outputs.killed[i]);
            }
            assert_eq!(r.outputs.values[0].len(), (w * h) as usize);
            let s = &r.stats;
            let quads = (w.div_ceil(2) * h.div_ceil(2)) as usize;
            assert_eq!(s.fragments, (w * h) as usize);
            assert_eq!(s.groups, quads.div_ceil(lanes / 4), "{w}x{h} on {lanes}");
            assert_eq!(s.helper_lanes, helpers(w, h), "{w}x{h}");
            // Straight-line code: every instruction issues once per group with
            // all its fragment and helper lanes.
            assert_eq!(s.issued, 3 * s.groups as u64);
            assert_eq!(s.helper_lane_ops, 3 * s.helper_lanes, "{w}x{h} on {lanes}");
            assert_eq!(s.lane_ops, 3 * (w as u64 * h as u64 + s.helper_lanes));
            // The last lanes mod 4 of a group stay empty: never more than
            // 4·floor(W/4) active lanes.
            let used = lanes / 4 * 4;
            assert!(s.active_lanes_histogram[used + 1..].iter().all(|&n| n == 0), "{:?}", s.active_lanes_histogram);
        }
    }
}

/// Coarse derivatives: one value per quad, from the quad's top row (ddx) and
/// left column (ddy), the same on all four lanes. For f = x² + 10·y², ddx of
/// the quad at (2i, 2j) is (2i+1)² − (2i)² = 4i + 1 and ddy is 10·(4j + 1).
/// A quad at an odd right edge differences its helper (2·f(w−1) − f(w−2))
/// with f(w−1): f(w−1) − f(w−2).
#[test]
fn derivatives_are_coarse_and_helpers_extrapolate() {
    let f = |x: u32, y: u32| (x * x + 10 * y * y) as f32;
    for &(w, h) in &[(7u32, 5u32), (8, 6), (1, 3), (3, 1)] {
        let batch = image_batch(w, h, &[&|x, y| f(x, y)]);
        let r = run("ddx o0, v0\nddy o1, v0", &batch, 8);
        for y in 0..h {
            for x in 0..w {
                let (x0, y0) = (x & !1, y & !1);
                let along = |g: &dyn Fn(u32) -> f32, lo: u32, n: u32| -> f32 {
                    if n == 1 {
                        0.0 // the helper is a copy
                    } else if lo + 1 < n {
                        g(lo + 1) - g(lo)
                    } else {
                        g(n - 1) - g(n - 2) // 2·g(n−1) − g(n−2) − g(n−1)
                    }
                };
                let want_dx = along(&|x| f(x, y0), x0, w);
                let want_dy = along(&|y| f(x0, y), y0, h);
                let i = (y * w + x) as usize;
                assert_eq!(r.outputs.register(0).unwrap()[i], want_dx, "ddx {w}x{h} at ({x}, {y})");
                assert_eq!(r.outputs.register(1).unwrap()[i], want_dy, "ddy {w}x{h} at ({x}, {y})");
            }
        }
    }
}

/// A register that only a block writes, read across the quad by `ddx` in
/// that block, starts every group at 0 in the lanes that are off: here r1 of
/// the right column in the lower rows, where only the left column runs, so
/// ddx there is 0 − v0 of the quad's top-left pixel. The upper rows run every
/// lane and leave r1 = v0 in all of them, in the groups (and bundles) before:
/// a register left uncleared, because no lane's own path reads it before its
/// write (`live_registers` alone), would hand the next group those values.
#[test]
fn registers_other_lanes_read_start_at_zero_in_every_group() {
    let src = "slt r3, v1, l(0.5)\nif r3\n  mov r1, v0\n  ddx r2, r1\n  mov o0, r2\nendif";
    let (w, h) = (8u32, 32u32);
    let v0 = |x: u32, y: u32| (x + 10 * y + 1) as f32;
    let v1 = |x: u32, y: u32| if y < h / 2 { 0.0 } else { (x % 2) as f32 };
    let batch = image_batch(w, h, &[&v0, &v1]);
    for lanes in LANES {
        let r = run(src, &batch, lanes);
        for y in 0..h {
            for x in 0..w {
                let (x0, y0) = (x & !1, y & !1);
                let want = if y < h / 2 {
                    v0(x0 + 1, y0) - v0(x0, y0)
                } else if x % 2 == 0 {
                    -v0(x0, y0)
                } else {
                    0.0
                };
                let got = r.outputs.register(0).unwrap()[(y * w + x) as usize];
                assert_eq!(got, want, "at ({x}, {y}), {lanes} lanes");
            }
        }
    }
}

/// A list of fragments has no quads: ddx and ddy are +0, there are no helper lanes.
/// `ddx` in a divergent block reads a lane that is off as its register last
/// held: the value from before the block, not what the block computed on the
/// running lanes. With only the left column running (v1 = x mod 2 < 0.5), r1
/// is 2x on the left lane and still x + 1 on the right one, so ddx is
/// (x + 1) − 2x = 1 − x, exact for these small integers. The block's write of
/// r1 is dead after it, so only the rule that registers other lanes read are
/// never written whole ([`shadercore_isa::live`]) keeps the right lane's x + 1.
#[test]
fn derivatives_in_a_divergent_block_read_the_lanes_that_are_off() {
    let src = "mov r1, v0\nslt r3, v1, l(0.5)\nif r3\n  mul r1, v0, l(2.0)\n  ddx r2, r1\n  mov o0, r2\nendif";
    for &(w, h) in &[(2u32, 2u32), (8, 8), (16, 3), (34, 6)] {
        let batch = image_batch(w, h, &[&|x, _| x as f32, &|x, _| (x % 2) as f32]);
        for lanes in LANES {
            let r = run(src, &batch, lanes);
            for y in 0..h {
                for x in 0..w {
                    let want = if x % 2 == 0 { 1.0 - x as f32 } else { 0.0 };
                    let got = r.outputs.register(0).unwrap()[(y * w + x) as usize];
                    assert_eq!(got, want, "{w}x{h} at ({x}, {y}), {lanes} lanes");
                }
            }
        }
    }
}

#[test]
fn list_batches_have_zero_derivatives() {
    let mut batch = Batch::new(37);
    batch.set_input(0, (0..37).map(|i| i as f32 * 1.5 - 3.0).collect());
    for &lanes in &LANES {
        let r = run("ddx o0, v0\nddy o1, v0", &batch, lanes);
        for o in 0..2 {
            assert!(r.outputs.register(o).unwrap().iter().all(|x| x.to_bits() == 0), "o{o} on {lanes} lanes");
        }
        assert_eq!(r.stats.helper_lanes, 0);
        assert_eq!(r.stats.helper_lane_ops, 0);
    }
}

// ------------------------------------------------------------------ LOD

/// 64 × 64 texels; channel c of texel (x, y) is bit c of x. Level j (side
/// 64 / 2^j) then has, at texel x, bit c − j of x in channel c ≥ j and
/// exactly 0.5 in channels c < j: every level has its own texels, all exact.
fn bits_texture() -> Texture {
    Texture::from_image(Image::from_fn(64, 64, |x, _| std::array::from_fn(|c| ((x >> c) & 1) as f32)).unwrap())
}

fn bits_level(j: u32, x: u32) -> [f32; 4] {
    std::array::from_fn(|c| if (c as u32) < j { 0.5 } else { ((x >> (c as u32 - j)) & 1) as f32 })
}

/// An image batch of w × h pixels whose (u, v) = ((x + ½)·k/64, (y + ½)·k/64):
/// pixel (x, y) sits at the centre of texel (x, y) of level log2 k, and the
/// quad derivatives are k/64 on both axes, so λ = log2 k.
fn scaled_uv(w: u32, h: u32, k: f64) -> Batch {
    let uv = move |x: u32| ((x as f64 + 0.5) * k / 64.0) as f32;
    image_batch(w, h, &[&|x, _| uv(x), &|_, y| uv(y)])
}

fn with_texture(mut batch: Batch, sampler: Sampler) -> Batch {
    batch.textures[0] = Some(bits_texture());
    batch.samplers[0] = Some(sampler);
    batch
}

fn outputs_rgba(r: &RunResult, i: usize) -> [f32; 4] {
    std::array::from_fn(|c| r.outputs.register(c as u8).unwrap()[i])
}

/// The f64 reference at LOD `lambda` (before the sampler's bias and clamps).
fn reference_at(sampler: &Sampler, u: f32, v: f32, lambda: f64) -> [f64; 4] {
    let mut t = bits_texture();
    t.build_mips();
    let rtex = reference::Texture::from_texture(&t, true);
    reference::sample(&rtex, &reference::Sampler::from(sampler), [u as f64, v as f64, 0.0], lambda).rgba
}

fn close(got: [f32; 4], want: [f64; 4], tol: f64) -> bool {
    got.iter().zip(&want).all(|(&g, &w)| (g as f64 - w).abs() <= tol)
}

/// The lod_histogram key of a lane sampled at final LOD `lod`.
fn bucket(lod: f32) -> String {
    if lod > 0.0 {
        (lod.floor().min(15.0) as u32).to_string()
    } else {
        "magnified".to_string()
    }
}

/// `sample` with a trilinear sampler over uv = ((x+½)·k/W, (y+½)·k/H) selects
/// λ = log2 k: the outputs are the reference at that λ (for k a power of two
/// ≥ 1 exactly level log2 k's texel, or the last level past it), and the LOD
/// histogram has every lane — fragments and helpers, which sample too — in
/// bucket floor(λ) ("magnified" for λ ≤ 0).
#[test]
fn implicit_lod_is_log2_of_the_scale() {
    let s = Sampler::trilinear(Wrap::Repeat);
    let (w, h) = (13u32, 7u32);
    let lanes_total = (w * h) as u64 + helpers(w, h);
    // (k, λ as f32 from 0.5·log2(k²), exact for powers of two)
    let scales: [(f64, f32); 11] = [
        (0.0, f32::NEG_INFINITY),
        (0.5, -1.0),
        (0.75, 0.75f64.log2() as f32),
        (1.0, 0.0),
        (2.0, 1.0),
        (3.0, 3f64.log2() as f32),
        (4.0, 2.0),
        (5.0, 5f64.log2() as f32),
        (16.0, 4.0),
        (64.0, 6.0),
        (128.0, 7.0),
    ];
    for &(k, lambda) in &scales {
        let batch = with_texture(scaled_uv(w, h, k), s);
        let r = run("sample o0, v0, t0, s0", &batch, 8);
        let exact = k == 0.0 || k.log2().fract() == 0.0;
        // For k = 0.75, 3 and 5 the f32 LOD is log2 to within 2 ulp (a few
        // 1e-7) and the trilinear blend has slope ≤ 1 per LOD unit: 2^-18
        // covers that and the lerps' rounding.
        let tol = if exact { 1e-7 } else { 2f64.powi(-18) };
        let u = batch.inputs[0].as_ref().unwrap();
        let v = batch.inputs[1].as_ref().unwrap();
        for i in 0..(w * h) as usize {
            let (x, y) = (i as u32 % w, i as u32 / w);
            let got = outputs_rgba(&r, i);
            let want = reference_at(&s, u[i], v[i], if k == 0.0 { f64::NEG_INFINITY } else { k.log2() });
            assert!(close(got, want, tol), "k = {k} at ({x}, {y}): {got:?} vs reference {want:?}");
            if exact && k >= 1.0 {
                let j = (k.log2() as u32).min(6);
                assert_eq!(got, bits_level(j, x % (64 >> j)), "k = {k} at ({x}, {y})");
            }
        }
        let hist: BTreeMap<String, u64> = [(bucket(lambda), lanes_total)].into_iter().collect();
        assert_eq!(r.stats.lod_histogram, hist, "k = {k}");
        assert_eq!(r.stats.samples, [("trilinear".to_string(), lanes_total)].into_iter().collect(), "k = {k}");
        // Texels: 4 magnified or at/past the last level (6), else 8.
        let per = if lambda > 0.0 && lambda.floor() < 6.0 { 8 } else { 4 };
        assert_eq!(r.stats.texels, per * lanes_total, "k = {k}");
        assert_eq!(r.stats.texture_requests, r.stats.groups as u64);
    }
}

/// `sample_l` takes the LOD from its operand (per lane), ignoring the quad:
/// the reference at that LOD, and the same bits in an image batch and in a
/// list of the same fragments. The sampler's own bias and clamps still apply.
#[test]
fn sample_l_uses_the_explicit_lod() {
    let (w, h) = (13u32, 7u32);
    let lod = |x: u32, y: u32| ((x + 2 * y) % 11) as f32 * 0.75 - 1.5;
    let uv = |x: u32| ((x as f64 + 0.5) * 3.0 / 64.0) as f32;
    for s in
        [Sampler::trilinear(Wrap::Repeat), Sampler { lod_bias: 0.5, max_lod: 4.0, ..Sampler::trilinear(Wrap::Mirror) }]
    {
        let image = with_texture(image_batch(w, h, &[&|x, _| uv(x), &|_, y| uv(y), &lod]), s);
        let mut list = image.clone();
        list.image_size = None;
        let src = "sample_l o0, v0, v2, t0, s0";
        let ri = run(src, &image, 8);
        let rl = run(src, &list, 8);
        assert_eq!(ri.outputs, rl.outputs, "image and list batches");
        for i in 0..(w * h) as usize {
            let (x, y) = (i as u32 % w, i as u32 / w);
            let got = outputs_rgba(&ri, i);
            let want = reference_at(&s, uv(x), uv(y), lod(x, y) as f64);
            assert!(close(got, want, 1e-6), "{s:?} at ({x}, {y}), LOD {}: {got:?} vs {want:?}", lod(x, y));
        }
        // An immediate LOD: the same for every lane.
        let r = run("sample_l o0, v0, l(2.0), t0, s0", &image, 8);
        for i in 0..(w * h) as usize {
            let (x, y) = (i as u32 % w, i as u32 / w);
            assert!(close(outputs_rgba(&r, i), reference_at(&s, uv(x), uv(y), 2.0), 1e-6));
        }
    }
}

/// `sample_b` adds its operand to the LOD from the derivatives (and a list
/// batch's LOD is 0 before the bias); the sampler's lod_bias adds on top.
#[test]
fn sample_b_adds_its_bias() {
    let (w, h) = (9u32, 6u32);
    for (bias, sampler_bias) in [(1.0f32, 0.0f32), (-1.0, 0.0), (1.5, 0.5), (2.25, -0.25)] {
        let s = Sampler { lod_bias: sampler_bias, ..Sampler::trilinear(Wrap::Repeat) };
        let batch = with_texture(scaled_uv(w, h, 4.0), s); // λ = 2
        let src = format!("sample_b o0, v0, l({bias}), t0, s0");
        let r = run(&src, &batch, 8);
        let mut biased = batch.clone();
        biased.samplers[0] = Some(Sampler { lod_bias: sampler_bias + bias, ..s });
        let plain = run("sample o0, v0, t0, s0", &biased, 8);
        assert_eq!(r.outputs, plain.outputs, "sample_b {bias} = sample with the bias in the sampler");
        let u = batch.inputs[0].as_ref().unwrap();
        let v = batch.inputs[1].as_ref().unwrap();
        for i in 0..(w * h) as usize {
            let want = reference_at(&s, u[i], v[i], 2.0 + bias as f64);
            assert!(close(outputs_rgba(&r, i), want, 1e-6), "bias {bias}: {:?} vs {want:?}", outputs_rgba(&r, i));
        }
        let lanes_total = (w * h) as u64 + helpers(w, h);
        let lod = 2.0 + bias + sampler_bias;
        assert_eq!(r.stats.lod_histogram, [(bucket(lod), lanes_total)].into_iter().collect(), "bias {bias}");
        // A list batch: LOD 0 + bias.
        let mut list = batch.clone();
        list.image_size = None;
        let r = run(&src, &list, 8);
        for i in 0..(w * h) as usize {
            let want = reference_at(&s, u[i], v[i], bias as f64);
            assert!(close(outputs_rgba(&r, i), want, 1e-6), "list, bias {bias}");
        }
        assert_eq!(r.stats.lod_histogram, [(bucket(bias + sampler_bias), (w * h) as u64)].into_iter().collect());
    }
}

/// A list batch's `sample` has LOD 0 before the sampler's bias: magnified
/// unless the bias (or min_lod) makes it positive.
#[test]
fn list_batches_sample_at_lod_zero_plus_bias() {
    let n = 20usize;
    let uv = |i: usize| ((i as f64 + 0.5) / 64.0) as f32;
    for bias in [0.0f32, 2.0, 3.5] {
        let s = Sampler { lod_bias: bias, ..Sampler::trilinear(Wrap::Clamp) };
        let mut batch = Batch::new(n);
        batch.set_input(0, (0..n).map(uv).collect());
        batch.set_input(1, vec![0.5; n]);
        let batch = with_texture(batch, s);
        let r = run("sample o0, v0, t0, s0", &batch, 8);
        for i in 0..n {
            let want = reference_at(&s, uv(i), 0.5, 0.0);
            assert!(close(outputs_rgba(&r, i), want, 1e-6), "bias {bias} fragment {i}");
        }
        assert_eq!(r.stats.lod_histogram, [(bucket(bias), n as u64)].into_iter().collect());
        assert_eq!(r.stats.helper_lanes, 0);
    }
}

/// W = 8, 13 (3 quads and one empty lane per group) and 64 give bit-identical
/// outputs and the same counts of helpers, texels and LODs.
#[test]
fn lane_counts_do_not_change_results() {
    let programs = [
        "sample r0, v0, t0, s0\nddx r4, v0\nddy r5, v1\nmul o0, r0, r4\nmul o1, r1, r5\nmov o2, r2\nmov o3, r3",
        "sample_b o0, v0, v2, t0, s0",
        "sample_l o0, v0, v2, t0, s0",
    ];
    for &(w, h) in &[(13u32, 7u32), (64, 3), (5, 9), (1, 1)] {
        for k in [0.5f64, 3.0, 8.0] {
            let uv = move |x: u32| ((x as f64 + 0.5) * k / 64.0) as f32;
            let bias = |x: u32, y: u32| ((x * 3 + y) % 7) as f32 * 0.5 - 1.0;
            let batch = with_texture(
                image_batch(w, h, &[&|x, _| uv(x), &|_, y| uv(y), &bias]),
                Sampler { lod_bias: 0.25, ..Sampler::trilinear(Wrap::Mirror) },
            );
            for src in programs {
                let runs: Vec<RunResult> = LANES.iter().map(|&l| run(src, &batch, l)).collect();
                for r in &runs[1..] {
                    let bits = |r: &RunResult| -> Vec<Vec<u32>> {
                        r.outputs.values.iter().map(|c| c.iter().map(|x| x.to_bits()).collect()).collect()
                    };
                    let at = format!("{w}x{h}, k = {k}, {src:?}, {} vs {} lanes", runs[0].stats.lanes, r.stats.lanes);
                    assert_eq!(bits(&runs[0]), bits(r), "{at}");
                    assert_eq!(runs[0].stats.helper_lanes, r.stats.helper_lanes, "{at}");
                    assert_eq!(runs[0].stats.helper_lane_ops, r.stats.helper_lane_ops, "{at}");
                    assert_eq!(runs[0].stats.texels, r.stats.texels, "{at}");
                    assert_eq!(runs[0].stats.lod_histogram, r.stats.lod_histogram, "{at}");
                    assert_eq!(runs[0].stats.samples, r.stats.samples, "{at}");
                    assert_eq!(runs[0].stats.lane_ops, r.stats.lane_ops, "{at}");
                }
            }
        }
    }
}

/// The texture unit in cycle mode: `sample_l` and `sample_b` are texture
/// requests like `sample` (their results land after the texture latency).
#[test]
fn sample_l_and_sample_b_wait_for_the_texture_unit_in_cycle_mode() {
    use shadercore_core::{run_cycle_program, CycleConfig};
    let mut batch = Batch::new(8);
    batch.set_input(0, vec![0.25; 8]);
    batch.set_input(1, vec![0.25; 8]);
    let batch = with_texture(batch, Sampler::trilinear(Wrap::Repeat));
    let config = CycleConfig { contexts: 1, tex_latency: 100, ..CycleConfig::default() };
    let cycles = |src: &str| {
        let program = assemble("t.sasm", src).unwrap().program;
        run_cycle_program(&program, &batch, &RunConfig::new(8).unwrap(), &config).unwrap().cycle.cycles
    };
    let plain = cycles("sample r0, v0, t0, s0\nmov o0, r0");
    assert!(plain > 100, "sample: {plain} cycles");
    assert_eq!(cycles("sample_l r0, v0, l(1.0), t0, s0\nmov o0, r0"), plain, "sample_l");
    assert_eq!(cycles("sample_b r0, v0, l(1.0), t0, s0\nmov o0, r0"), plain, "sample_b");
}

/// `kill` on an image batch discards fragments; the `killed` statistic
/// counts fragments ("Fragments discarded by `kill`"), not helper lanes.
#[test]
fn killed_counts_fragments_not_helpers() {
    let (w, h) = (3u32, 3u32);
    let batch = image_batch(w, h, &[&|x, _| x as f32]);
    let r = run("kill\nmov o0, l(1.0)", &batch, 8);
    assert!(r.outputs.killed.iter().all(|&k| k));
    assert_eq!(r.stats.helper_lanes, helpers(w, h));
    assert_eq!(r.stats.killed, (w * h) as u64, "helper lanes counted as killed fragments");
}
