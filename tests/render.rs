//! `shadercore render` end to end: the files it writes, and the messages for
//! malformed scenes (snapshots).

use crate::common;
use common::shadercore;

#[test]
fn render_writes_image_and_stats() {
    let dir = std::env::temp_dir().join(format!("shadercore-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("r.png");
    let stats = dir.join("s.json");
    let (code, stdout, stderr) = shadercore(&[
        "render",
        "programs/scenes/textured_diffuse.scene.json",
        "--image",
        png.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("hidden by the depth test"), "{stdout}");
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let r = &doc["raster"];
    // Every shaded fragment and helper lane sits in a quad; covered = shaded + hidden.
    assert_eq!(
        r["fragments"].as_u64().unwrap() + r["helper_lanes"].as_u64().unwrap(),
        4 * r["quads"].as_u64().unwrap()
    );
    assert_eq!(
        r["pixels_covered"].as_u64().unwrap(),
        r["fragments"].as_u64().unwrap() + r["depth_rejected"].as_u64().unwrap()
    );
    assert_eq!(doc["stats"]["fragments"], r["fragments"]);
    assert_eq!(doc["stats"]["helper_lanes"], r["helper_lanes"]);
    let modelled: Vec<String> =
        doc["modelled"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
    assert!(modelled.iter().any(|m| m.starts_with("texture unit")), "{modelled:?}");
    assert!(doc["stats"]["cycles"].as_u64().unwrap() > 0);
    // The affine artifact changes the image but not the coverage.
    let affine = dir.join("a.png");
    let (code, _, _) = shadercore(&[
        "render",
        "programs/scenes/textured_diffuse.scene.json",
        "--image",
        affine.to_str().unwrap(),
        "--affine",
    ]);
    assert_eq!(code, 0);
    assert_ne!(std::fs::read(&affine).unwrap(), std::fs::read(&png).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scene_errors_name_the_file_and_path() {
    let mut rendered = Vec::new();
    for name in [
        "no_program",
        "bad_shape",
        "bad_material",
        "missing_constant",
        "bad_camera",
        "bad_light",
        "huge",
        "bad_segments",
        "no_such_file",
    ] {
        let path = format!("tests/data/scenes/{name}.scene.json");
        let (code, _, stderr) = shadercore(&["render", &path, "--image", "never.png"]);
        assert_eq!(code, 1, "{name}: {stderr}");
        assert!(!stderr.contains("panicked"));
        rendered.push(stderr);
    }
    assert!(!std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("never.png").exists());
    insta::assert_snapshot!(rendered.join(""));
}

#[test]
fn tradeoff_runs_every_combination_and_compares() {
    let dir = std::env::temp_dir().join(format!("shadercore-tradeoff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("t.json");
    let csv = dir.join("t.csv");
    let (code, stdout, stderr) = shadercore(&[
        "tradeoff",
        "programs/scenes/textured_diffuse.scene.json",
        "--modes",
        "functional,analytical,sampled,cycle",
        "--filters",
        "as-is,nearest",
        "--reps",
        "1",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("speed-up"), "{stdout}");
    let rows: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    // The baseline and 4 modes x 2 filters (the baseline is one of them).
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[0]["mode"], "cycle");
    assert_eq!(rows[0]["speedup_vs_cycle_f32"], 1.0);
    for r in rows {
        let mode = r["mode"].as_str().unwrap();
        if mode == "cycle" {
            assert_eq!(r["cycle_error"], 0.0, "{r}");
        }
        if mode == "functional" {
            assert!(r["cycles"].is_null());
        }
        if mode == "sampled" {
            assert_eq!(r["interval_covers"], true, "{r}");
        }
        // The scene's own filter matches the reference; nearest does not.
        let px = r["pixels_off"].as_u64().unwrap();
        if r["filter"] == "as-is" {
            assert_eq!(px, 0, "{r}");
        } else {
            assert!(px > 0, "{r}");
        }
    }
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 9);
    std::fs::remove_dir_all(&dir).ok();
}

/// Temporaries a program names (the highest `rN` plus one, at least one),
/// read from its text: what a context of it needs in the cycle model.
fn temporaries(path: &str) -> u32 {
    let text = std::fs::read_to_string(path).unwrap();
    let mut highest = 0;
    for line in text.lines() {
        let code = line.split(';').next().unwrap_or("");
        let bytes = code.as_bytes();
        for (i, _) in code.match_indices('r') {
            let boundary = i == 0 || !bytes[i - 1].is_ascii_alphanumeric();
            let digits: String = code[i + 1..].chars().take_while(|c| c.is_ascii_digit()).collect();
            if boundary && !digits.is_empty() {
                highest = highest.max(digits.parse::<u32>().unwrap() + 1);
            }
        }
    }
    highest.max(1)
}

/// Draws whose programs need different registers fit different numbers of
/// contexts: the statistics give each draw's residency, min(contexts,
/// floor(register file / registers)), instead of a core no draw ran on.
#[test]
fn cycle_stats_give_each_draws_residency_when_draws_differ() {
    let dir = std::env::temp_dir().join(format!("shadercore-residency-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stats = dir.join("s.json");
    let scene = "tests/data/scenes/two_programs.scene.json";
    let run = |file: u32| {
        let (code, stdout, stderr) = shadercore(&[
            "render",
            scene,
            "--mode",
            "cycle",
            "--contexts",
            "8",
            "--register-file",
            &file.to_string(),
            "--stats",
            stats.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stderr}");
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        (stdout, doc["stats"].clone())
    };
    let needs = [temporaries("programs/lib_ambient.sasm"), temporaries("programs/lib_phong.sasm")];
    assert_ne!(needs[0], needs[1], "the scene's two programs need different registers");
    let (stdout, s) = run(40);
    let expect: Vec<[u32; 2]> = needs.iter().map(|&r| [8.min(40 / r), r]).collect();
    let got: Vec<[u32; 2]> = serde_json::from_value(s["residency_per_draw"].clone()).unwrap();
    assert_eq!(got, expect);
    assert_eq!(s["contexts"].as_u64().unwrap(), expect.iter().map(|e| e[0]).max().unwrap() as u64);
    let listed: Vec<String> =
        expect.iter().map(|[n, r]| format!("{n} ({r} register{} each)", if *r == 1 { "" } else { "s" })).collect();
    assert!(stdout.contains(&format!("resident contexts per draw: {}", listed.join(", "))), "{stdout}");
    // A register file large enough for eight contexts of either: eight each.
    let (_, s) = run(8 * needs[0].max(needs[1]));
    let got: Vec<[u32; 2]> = serde_json::from_value(s["residency_per_draw"].clone()).unwrap();
    assert_eq!(got, needs.map(|r| [8, r]));
    // Draws of one program: one residency, no list.
    let (code, stdout, stderr) = shadercore(&[
        "render",
        "programs/scenes/textured_diffuse.scene.json",
        "--mode",
        "cycle",
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(doc["stats"].get("residency_per_draw").is_none(), "{doc}");
    assert!(stdout.contains("resident contexts ("), "{stdout}");
}

/// The rasterizer, the binding and the compose step run by bands of rows on
/// the render pool: the PNG and the stats must be byte-identical at any
/// thread count, in both modes, on scenes with overlapping meshes, textures,
/// shadow maps and several materials.
#[test]
fn render_is_identical_at_any_thread_count() {
    let dir = std::env::temp_dir().join(format!("shadercore-render-threads-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenes = [
        "tests/data/scenes/two_programs.scene.json",
        "programs/scenes/textured_diffuse.scene.json",
        "programs/scenes/shadow.scene.json",
        "programs/scenes/multi_light.scene.json",
        "programs/scenes/normal_map.scene.json",
        "programs/scenes/ambient.scene.json",
    ];
    for scene in scenes {
        for mode in ["functional", "cycle"] {
            let mut first: Option<(Vec<u8>, Vec<u8>)> = None;
            for threads in ["1", "2", "3"] {
                let png = dir.join(format!("t{threads}.png"));
                let stats = dir.join(format!("t{threads}.json"));
                let (code, _, stderr) = shadercore(&[
                    "render",
                    scene,
                    "--mode",
                    mode,
                    "--threads",
                    threads,
                    "--image",
                    png.to_str().unwrap(),
                    "--stats",
                    stats.to_str().unwrap(),
                ]);
                assert_eq!(code, 0, "{scene} {mode} --threads {threads}: {stderr}");
                let got = (std::fs::read(&png).unwrap(), std::fs::read(&stats).unwrap());
                match &first {
                    None => first = Some(got),
                    Some(f) => {
                        assert!(f.0 == got.0, "{scene} {mode}: the image at --threads {threads} differs from 1 thread");
                        assert!(f.1 == got.1, "{scene} {mode}: the stats at --threads {threads} differ from 1 thread");
                    }
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
