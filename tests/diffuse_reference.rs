//! `programs/diffuse.sasm`, the lecture's diffuse shader, run verbatim on the
//! vector core over seeded random batches, against the f64 reference
//! `shadercore_reference::shading::diffuse`.
//!
//! Tolerance: 1e-5 absolute on r, g, b (values in [0, 1]); alpha exactly 1.
//! Why that bound holds for an f32 evaluation (the reference is fed the very
//! f32 inputs the core gets, so only arithmetic error is measured):
//!
//! * Texture coordinates: |u|, |v| <= 3 and sizes <= 17, so `u * w` is below
//!   64 in magnitude; `fl(fl(u*w) - 0.5)` rounds twice, each time by at most
//!   half an ulp of a number below 64, 2^-19, so the f32 sample point is off
//!   by at most 2^-18 = 3.8e-6 texels per axis. Bilinear filtering is
//!   continuous and, with texels in [0, 1], changes by at most 1 per texel
//!   moved along an axis: at most 7.6e-6 for both axes.
//! * The lerps round about eight times by at most 2^-24 each: 4.8e-7.
//! * `dot` (one mul, two madds: five roundings of values <= 1), the clamp
//!   (exact) and the final multiply (one rounding): 3.6e-7.
//!
//! Total below 8.5e-6 < 1e-5. Nearest filtering is exact (it copies a texel)
//! except within rounding distance of a texel boundary, where the f32 floor
//! can land in the neighbouring texel; there, any of the texels the point can
//! fall in under a 2^-20 (|u| size + 1)-texel perturbation is accepted (see
//! `shadercore_reference::filter::nearest_candidates`).

use shadercore_core::{run_functional, Batch, RunConfig, RunResult};
use shadercore_isa::{assemble, Program};
use shadercore_reference::filter::{self, TexRef};
use shadercore_reference::glam::{DVec2, DVec3, DVec4};
use shadercore_reference::interp::{same_value, Interpreter, DEFAULT_BUDGET};
use shadercore_reference::shading;
use shadercore_texture::{Filter, Sampler, Texture, Wrap};
use std::collections::BTreeMap;

const TOLERANCE: f64 = 1e-5;
const WIDTHS: [usize; 3] = [8, 13, 64];
const BATCHES: usize = 160;

/// SplitMix64: small, seeded, reproducible.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }

    /// A uniformly random unit vector (rejection from the cube).
    fn unit_vector(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let len = v.length();
            if len > 1e-3 && len <= 1.0 {
                return v / len;
            }
        }
    }
}

fn diffuse_program() -> Program {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/programs/diffuse.sasm");
    let text = std::fs::read_to_string(path).expect("programs/diffuse.sasm");
    assemble("diffuse.sasm", &text).unwrap_or_else(|d| panic!("diffuse.sasm does not assemble: {d:?}")).program
}

struct Case {
    batch: Batch,
    width: u32,
    height: u32,
    texels: Vec<[f32; 4]>,
    sampler: Sampler,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    light: [f32; 3],
}

fn make_case(rng: &mut Rng, index: usize) -> Case {
    // The first batches pin the degenerate shapes: 1x1, 1xN and Nx1.
    let (width, height) = match index % 8 {
        0 => (1, 1),
        1 => (1, 1 + rng.below(17) as u32),
        2 => (1 + rng.below(17) as u32, 1),
        _ => (1 + rng.below(17) as u32, 1 + rng.below(17) as u32),
    };
    let texels: Vec<[f32; 4]> = (0..width * height)
        .map(|_| [rng.unit() as f32, rng.unit() as f32, rng.unit() as f32, rng.unit() as f32])
        .collect();
    // Every filter and wrap combination, in turn.
    let sampler = Sampler::new(
        if index.is_multiple_of(2) { Filter::Bilinear } else { Filter::Nearest },
        if (index / 2).is_multiple_of(2) { Wrap::Repeat } else { Wrap::Clamp },
    );
    let fragments = 1 + rng.below(300) as usize;
    let light64 = rng.unit_vector();
    let light = [light64.x as f32, light64.y as f32, light64.z as f32];
    let mut normals = Vec::with_capacity(fragments);
    let mut uvs = Vec::with_capacity(fragments);
    for f in 0..fragments {
        // Mostly random normals; some along the light, against it, or perpendicular.
        let n = match rng.below(16) {
            0 => light64,
            1 => -light64,
            2 => light64.any_orthonormal_vector(),
            _ => rng.unit_vector(),
        };
        normals.push([n.x as f32, n.y as f32, n.z as f32]);
        let uv = match f % 10 {
            // Texel centres and the unit square's corners, exactly.
            0 => [
                (rng.below(width as u64) as f32 + 0.5) / width as f32,
                (rng.below(height as u64) as f32 + 0.5) / height as f32,
            ],
            1 => [rng.below(2) as f32, rng.below(2) as f32],
            _ => [rng.range(-2.0, 3.0) as f32, rng.range(-2.0, 3.0) as f32],
        };
        uvs.push(uv);
    }
    let mut batch = Batch::new(fragments);
    for k in 0..3 {
        batch.set_input(k, normals.iter().map(|n| n[k]).collect());
    }
    batch.set_input(4, uvs.iter().map(|uv| uv[0]).collect());
    batch.set_input(5, uvs.iter().map(|uv| uv[1]).collect());
    batch.constants = light.to_vec();
    batch.textures[0] = Some(Texture::new(width, height, texels.clone()).unwrap());
    batch.samplers[0] = Some(sampler);
    Case { batch, width, height, texels, sampler, normals, uvs, light }
}

fn d3(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

fn rgba(result: &RunResult, f: usize) -> [f32; 4] {
    std::array::from_fn(|k| result.outputs.register(k as u8).expect("diffuse writes o0..o3")[f])
}

/// The counts the diffuse shader must produce: 9 straight-line issues per group.
fn check_counts(case: &Case, lanes: usize, result: &RunResult) {
    let n = case.batch.fragments;
    let groups = n.div_ceil(lanes);
    let s = &result.stats;
    assert_eq!((s.fragments, s.lanes, s.groups), (n, lanes, groups));
    assert_eq!(s.issued, 9 * groups as u64);
    assert_eq!(s.lane_ops, 9 * n as u64);
    let mut histogram = vec![0u64; lanes + 1];
    histogram[lanes] += 9 * (n / lanes) as u64;
    if !n.is_multiple_of(lanes) {
        histogram[n % lanes] += 9;
    }
    assert_eq!(s.active_lanes_histogram, histogram);
    let g = groups as u64;
    let opcodes: BTreeMap<String, u64> = [("clmp", g), ("madd", 2 * g), ("mov", g), ("mul", 4 * g), ("sample", g)]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    assert_eq!(s.opcodes, opcodes);
    assert_eq!((s.branches.uniform, s.branches.divergent), (0, 0));
    let per_lane = match case.sampler.mag {
        Filter::Nearest => 1,
        Filter::Bilinear => 4,
    };
    assert_eq!(s.texels, per_lane * n as u64);
    assert_eq!(s.texture_requests, g);
    assert_eq!(s.killed, 0);
    assert_eq!(s.simd_efficiency, (9 * n) as f64 / (9.0 * groups as f64 * lanes as f64));
}

#[test]
#[allow(clippy::needless_range_loop)] // f and k index several parallel arrays
fn diffuse_matches_the_f64_reference() {
    let program = diffuse_program();
    let interp = Interpreter::new(&program).unwrap();
    let mut rng = Rng(0x5eed_d1ff_05e0_0001);
    let mut worst = 0.0f64;
    let mut fragments = 0usize;
    let mut ambiguous = 0usize;
    for index in 0..BATCHES {
        let case = make_case(&mut rng, index);
        let tex = TexRef::new(case.width, case.height, &case.texels);
        let wrap: filter::Wrap = case.sampler.wrap_u.into();
        let light = d3(case.light);
        let runs: Vec<RunResult> = WIDTHS
            .iter()
            .map(|&w| run_functional(&program, &case.batch, &RunConfig::new(w).unwrap()).unwrap())
            .collect();
        for (w, run) in WIDTHS.iter().zip(&runs) {
            check_counts(&case, *w, run);
            assert!(run.outputs.killed.iter().all(|k| !k));
        }
        // The scalar interpreter, and its group-level walk, must agree exactly too.
        let scalar = interp.run_batch(&case.batch, DEFAULT_BUDGET).unwrap();
        for (w, run) in WIDTHS.iter().zip(&runs) {
            let group = interp.group_run(&case.batch, *w, DEFAULT_BUDGET).unwrap();
            let diff = group.diff_stats(&run.stats);
            assert!(diff.is_empty(), "batch {index}, W = {w}: {diff:#?}");
        }
        for f in 0..case.batch.fragments {
            let got = rgba(&runs[0], f);
            for (w, run) in WIDTHS.iter().zip(&runs).skip(1) {
                let other = rgba(run, f);
                assert_eq!(
                    got.map(f32::to_bits),
                    other.map(f32::to_bits),
                    "batch {index} fragment {f}: W = 8 gives {got:?}, W = {w} gives {other:?}"
                );
            }
            for k in 0..4 {
                assert!(same_value(got[k], scalar[f].outputs[k]), "batch {index} fragment {f}: interpreter differs");
            }
            assert_eq!(got[3], 1.0, "alpha");
            let normal = d3(case.normals[f]);
            let [u, v] = case.uvs[f].map(|x| x as f64);
            let wants: Vec<DVec4> = match case.sampler.mag {
                Filter::Bilinear => {
                    vec![shading::diffuse(normal, DVec2::new(u, v), light, tex, filter::Filter::Bilinear, wrap)]
                }
                Filter::Nearest => {
                    let eps = 2f64.powi(-20) * (u.abs().max(v.abs()) * case.width.max(case.height) as f64 + 1.0);
                    if filter::near_boundary(tex, u, v, eps) {
                        ambiguous += 1;
                    }
                    filter::nearest_candidates(tex, wrap, u, v, eps)
                        .into_iter()
                        .map(|t| shading::shade_albedo(DVec3::new(t[0], t[1], t[2]), normal, light))
                        .collect()
                }
            };
            let error = |want: &DVec4| (0..3).map(|k| (got[k] as f64 - want[k]).abs()).fold(0.0, f64::max);
            let best = wants.iter().map(error).fold(f64::INFINITY, f64::min);
            assert!(
                best <= TOLERANCE,
                "batch {index} ({}x{} {:?}) fragment {f}: n = {:?}, uv = {:?}, light = {:?}: core {got:?}, reference {wants:?} (error {best:e})",
                case.width,
                case.height,
                case.sampler,
                case.normals[f],
                case.uvs[f],
                case.light
            );
            worst = worst.max(best);
            fragments += 1;
        }
    }
    eprintln!(
        "diffuse: {fragments} fragments in {BATCHES} batches at W = {WIDTHS:?}; largest error {worst:e} \
         (tolerance {TOLERANCE:e}); {ambiguous} nearest samples on a texel boundary"
    );
}
