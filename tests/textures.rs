//! The texture unit through the file formats and the command line: every
//! texture kind and sampler field of the batch format, their errors, the
//! cache model, and the filter comparison.

use crate::common;
use common::shadercore;

use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::{run_kernel, Kernel, RunConfig};
use shadercore_texture::cache::CacheConfig;
use shadercore_texture::{Compare, Filter, MipMode, TextureKind, Wrap};
use std::path::Path;

fn load(path: &str) -> shadercore_core::Batch {
    shadercore_batch::load_batch(&Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

#[test]
fn every_texture_kind_and_sampler_field_parses() {
    let b = load("tests/data/textures/all_kinds.batch.json");
    let t = |i: usize| b.textures[i].as_ref().unwrap();
    // Checker: 2 squares across, 4 down; top-left colour a, alpha 1 added to a 3-component colour.
    assert_eq!(t(0).texel(0, 0), [1.0, 0.0, 0.0, 1.0]);
    assert_eq!(t(0).texel(4, 0), [0.0, 0.0, 1.0, 0.5]);
    assert_eq!(t(0).texel(0, 2), [0.0, 0.0, 1.0, 0.5]);
    // Gradient along u: texel centres (i + 0.5) / 16.
    assert_eq!(t(1).texel(0, 0)[0], 0.5 / 16.0);
    assert_eq!(t(1).texel(15, 0)[0], 15.5 / 16.0);
    // Noise is grey in [0, 1] and tiles (its value depends only on the seed).
    for &g in t(2).texels().iter().map(|x| &x[0]) {
        assert!((0.0..=1.0).contains(&g));
    }
    assert_eq!(t(3).kind(), TextureKind::Depth);
    assert_eq!(t(3).texel(1, 1)[0], 1.0);
    assert_eq!(t(4).kind(), TextureKind::Cube);
    assert_eq!(t(5).width(), 5);
    let s = |i: usize| b.samplers[i].unwrap();
    assert_eq!((s(0).mag, s(0).min, s(0).mip), (Filter::Nearest, Filter::Nearest, MipMode::None));
    assert_eq!((s(1).mag, s(1).min, s(1).mip), (Filter::Bilinear, Filter::Bilinear, MipMode::Linear));
    assert_eq!((s(1).wrap_u, s(1).wrap_v), (Wrap::Mirror, Wrap::Clamp));
    assert_eq!((s(1).lod_bias, s(1).min_lod, s(1).max_lod), (0.5, 0.0, 3.0));
    assert_eq!((s(2).mag, s(2).min, s(2).mip), (Filter::Bilinear, Filter::Nearest, MipMode::Nearest));
    assert_eq!(s(3).compare, Some(Compare::LessEqual));
}

#[test]
fn cube_and_comparison_sampling_run() {
    let b = load("tests/data/textures/all_kinds.batch.json");
    let src = "sample r0, v0, t4, s0\nmov o0, r0\nmov o1, r1\nmov o2, r2\nsample r4, v0, t3, s3\nmov o3, r4\n";
    let program = shadercore_isa::assemble("t.sasm", src).unwrap().program;
    let r = shadercore_core::run_functional(&program, &b, &RunConfig::new(8).unwrap()).unwrap();
    let o = |k: u8| r.outputs.register(k).unwrap().to_vec();
    // Directions (v0, v1, v2): all have a major axis; e.g. (0.3, 0.7, -1) points at -z (magenta).
    assert_eq!((o(0)[2], o(1)[2], o(2)[2]), (1.0, 0.0, 1.0));
    // (0.9, 0.8, 0.25): +x (red).
    assert_eq!((o(0)[3], o(1)[3], o(2)[3]), (1.0, 0.0, 0.0));
    // Depth comparison, nearest: the reference v2 <= the texel's depth passes.
    // Fragment 0 at (0.1, 0.2) reads depth 0.25 with reference 0.5: fails.
    assert_eq!(o(3)[0], 0.0);
    // Fragment 3 at (0.9, 0.8) reads depth 1.0 with reference 0.25: passes.
    assert_eq!(o(3)[3], 1.0);
    assert_eq!(r.stats.samples.get("cube_nearest"), Some(&4));
    assert_eq!(r.stats.samples.get("compare_nearest"), Some(&4));
}

#[test]
fn texture_errors_name_the_field() {
    let mut rendered = Vec::new();
    for name in ["bad_cube", "bad_procedural", "bad_lod", "bad_compare", "bad_wrap", "bad_depth", "cube_uneven"] {
        let path = format!("tests/data/textures/{name}.batch.json");
        let (code, _, stderr) = shadercore(&["run", "programs/diffuse.sasm", "--batch", &path]);
        assert_eq!(code, 1, "{stderr}");
        rendered.push(stderr);
    }
    // A cube map needs three coordinates, and comparison works on 2D textures only.
    let dir = std::env::temp_dir().join(format!("shadercore-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prog = dir.join("cube.sasm");
    std::fs::write(&prog, "sample o0, v14, t4, s0\n").unwrap();
    let (code, _, stderr) =
        shadercore(&["run", prog.to_str().unwrap(), "--batch", "tests/data/textures/all_kinds.batch.json"]);
    assert_eq!(code, 1);
    rendered.push(stderr.replace(prog.to_str().unwrap(), "cube.sasm"));
    std::fs::write(&prog, "sample o0, v0, t4, s3\n").unwrap();
    let (code, _, stderr) =
        shadercore(&["run", prog.to_str().unwrap(), "--batch", "tests/data/textures/all_kinds.batch.json"]);
    assert_eq!(code, 1);
    rendered.push(stderr.replace(prog.to_str().unwrap(), "cube.sasm"));
    std::fs::remove_dir_all(&dir).ok();
    insta::assert_snapshot!(rendered.join(""));
}

#[test]
fn mips_are_built_only_for_mip_samplers_and_trilinear_reads_eight_texels() {
    let b = load("programs/plane.batch.json");
    let program = shadercore_isa::assemble("p", "sample o0, v0, t0, s0\n").unwrap().program;
    let kernel = Kernel::compile(&program, &b).unwrap();
    let prepared = shadercore_core::run::prepare_textures(&kernel, &b).unwrap();
    assert_eq!(prepared[0].as_ref().unwrap().levels(), 7, "64x64 has 7 levels");
    let mut nearest = b.clone();
    nearest.samplers[0] = Some(shadercore_texture::Sampler::new(Filter::Nearest, Wrap::Repeat));
    let prepared = shadercore_core::run::prepare_textures(&kernel, &nearest).unwrap();
    assert!(prepared[0].is_none(), "no mip sampler: no chain built");
    let r = run_kernel(&kernel, &b, &RunConfig::new(16).unwrap()).unwrap();
    let minified = r.stats.lod_histogram.iter().filter(|(k, _)| k.as_str() != "magnified").map(|(_, v)| v).sum::<u64>();
    let magnified = r.stats.lod_histogram.get("magnified").copied().unwrap_or(0);
    assert_eq!(minified + magnified, b.fragments as u64);
    // Minified lanes read two levels of four texels, except at the last level.
    let at_last = r
        .stats
        .lod_histogram
        .iter()
        .filter(|(k, _)| k.parse::<u32>().is_ok_and(|l| l >= 6))
        .map(|(_, v)| v)
        .sum::<u64>();
    assert_eq!(r.stats.texels, 4 * magnified + 8 * (minified - at_last) + 4 * at_last);
    assert!(minified > 0 && magnified > 0, "the plane is both magnified and minified");
}

#[test]
fn the_cache_changes_timing_never_results() {
    let b = load("programs/diffuse.batch.json");
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("programs/diffuse.sasm")).unwrap();
    let program = shadercore_isa::assemble("diffuse", &src).unwrap().program;
    let kernel = Kernel::compile(&program, &b).unwrap();
    let run = RunConfig::new(8).unwrap();
    let plain =
        run_cycle(&kernel, &b, &run, &CycleConfig { contexts: 2, ..CycleConfig::default() }, &mut NoObserver).unwrap();
    assert!(plain.cycle.cache.is_none(), "no cache unless configured");
    let cache = CacheConfig { tile: 4, sets: 16, ways: 2, hit_latency: 10, miss_latency: 200 };
    let cached = run_cycle(
        &kernel,
        &b,
        &run,
        &CycleConfig { contexts: 2, cache: Some(cache), ..CycleConfig::default() },
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(cached.outputs, plain.outputs);
    assert_eq!(cached.stats, plain.stats);
    let cs = cached.cycle.cache.unwrap();
    assert_eq!(cs.requests, plain.stats.texture_requests);
    assert_eq!(cs.hits + cs.misses, cs.accesses);
    assert!(cs.hits > cs.misses, "a 16x16 texture fits: mostly hits ({cs:?})");
    assert!(cached.cycle.cycles < plain.cycle.cycles, "hits are faster than the fixed 200-cycle latency");
    // A cache with one line always misses on a request spanning two tiles.
    let tiny = CacheConfig { tile: 1, sets: 1, ways: 1, hit_latency: 10, miss_latency: 300 };
    let slow = run_cycle(
        &kernel,
        &b,
        &run,
        &CycleConfig { contexts: 2, cache: Some(tiny), ..CycleConfig::default() },
        &mut NoObserver,
    )
    .unwrap();
    let s = slow.cycle.cache.unwrap();
    assert_eq!(s.requests_missed, s.requests);
    assert!(slow.cycle.cycles > plain.cycle.cycles);
}

#[test]
fn filter_comparison_orders_error_and_cost() {
    let dir = std::env::temp_dir().join(format!("shadercore-filters-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("f.json");
    let png = dir.join("f.png");
    let (code, stdout, stderr) = shadercore(&[
        "filters",
        "programs/plane.sasm",
        "--batch",
        "programs/plane.batch.json",
        "--contexts",
        "32",
        "--json",
        json.to_str().unwrap(),
        "--image",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("trilinear"), "{stdout}");
    let rows: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let get = |i: usize, k: &str| rows[i][k].as_f64().unwrap();
    // The lecture's comparison: each better filter is closer to the ground truth...
    assert!(get(0, "rmse") > get(1, "rmse") && get(1, "rmse") > get(2, "rmse"), "{rows}");
    // ...and costs more texels and cycles.
    assert_eq!(get(0, "texels_per_fragment"), 1.0);
    assert_eq!(get(1, "texels_per_fragment"), 4.0);
    assert!(get(2, "texels_per_fragment") > 4.0);
    assert!(get(0, "cycles") < get(1, "cycles") && get(1, "cycles") < get(2, "cycles"), "{rows}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    std::fs::remove_dir_all(&dir).ok();
}
