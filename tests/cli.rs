//! The command line, end to end: exit statuses and the exact messages a
//! person sees for bad input (snapshots), and the files `run` writes.

use crate::common;
use common::shadercore;

use std::path::Path;

/// Runs a failing command and renders what the user sees.
fn failure(args: &[&str]) -> String {
    let (code, stdout, stderr) = shadercore(args);
    assert_ne!(code, 0, "expected failure: shadercore {}", args.join(" "));
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    format!("$ shadercore {}\nexit {code}\n{stdout}{stderr}", args.join(" "))
}

#[test]
fn bad_input_messages() {
    let diffuse = "programs/diffuse.sasm";
    let cases: Vec<Vec<&str>> = vec![
        vec!["run", diffuse, "--batch", "tests/data/wrong_length.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/unknown_register.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/bad_value.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/bad_filter.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/missing_file.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/syntax_error.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/texel_count.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/no_texture.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/unknown_field.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/size_mismatch.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/no_such.batch.json"],
        vec!["run", diffuse, "--batch", "tests/data/missing_npy.batch.json"],
        vec!["run", diffuse, "--batch", "programs/diffuse.batch.json", "--lanes", "4"],
        vec!["run", diffuse, "--batch", "programs/diffuse.batch.json", "--lanes", "65"],
        vec!["run", diffuse, "--batch", "tests/data/list.batch.json", "--image", "never.png"],
        vec!["run", "tests/data/runaway.sasm", "--batch", "tests/data/list.batch.json", "--max-issues", "1000"],
        vec!["run", "tests/data/bad.sasm", "--batch", "tests/data/list.batch.json"],
        vec!["asm", "tests/data/bad.sasm"],
        vec!["asm", "tests/data/missing.sasm"],
        vec!["disasm", "tests/data/list.batch.json"],
        vec!["run", diffuse],
        vec!["frobnicate"],
    ];
    let rendered: Vec<String> = cases.iter().map(|args| failure(args)).collect();
    insta::assert_snapshot!(rendered.join("\n"));
    assert!(!Path::new(env!("CARGO_MANIFEST_DIR")).join("never.png").exists(), "a failed run wrote a file");
}

#[test]
fn usage_errors_exit_2_and_bad_input_exits_1() {
    assert_eq!(shadercore(&["run"]).0, 2);
    assert_eq!(shadercore(&["run", "programs/diffuse.sasm", "--batch", "x", "--lanes", "many"]).0, 2);
    assert_eq!(shadercore(&["asm", "tests/data/bad.sasm"]).0, 1);
}

#[test]
fn run_writes_outputs_stats_and_image() {
    let dir = std::env::temp_dir().join(format!("shadercore-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out.json");
    let png = dir.join("out.png");
    let (code, stdout, stderr) = shadercore(&[
        "run",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--lanes",
        "13",
        "--out",
        out.to_str().unwrap(),
        "--image",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("SIMD efficiency"), "{stdout}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let stats = &doc["stats"];
    let fragments: u64 = 64 * 64;
    assert_eq!(stats["fragments"], fragments);
    assert_eq!(stats["lanes"], 13);
    // An image batch runs as 2x2 quads: 13 lanes hold 3 quads (12 lanes, one idle),
    // and the 32x32 quads of the 64x64 image fill ceil(1024 / 3) groups.
    let groups = 1024u64.div_ceil(3);
    assert_eq!(stats["groups"], groups);
    // 9 instructions per group, on 12 lanes except in the last group (one quad).
    assert_eq!(stats["issued"], 9 * groups);
    assert_eq!(stats["lane_ops"], 9 * fragments);
    assert_eq!(stats["texels"], 4 * fragments);
    assert_eq!(stats["helper_lanes"], 0);
    assert_eq!(stats["active_lanes_histogram"].as_array().unwrap().len(), 14);
    assert_eq!(stats["active_lanes_histogram"][12], 9 * (groups - 1));
    assert_eq!(stats["active_lanes_histogram"][4], 9);
    for key in ["simd_efficiency", "opcodes", "branches"] {
        assert!(stats.get(key).is_some(), "missing stats key {key}");
    }
    for o in ["o0", "o1", "o2", "o3"] {
        assert_eq!(doc["outputs"][o].as_array().unwrap().len(), fragments as usize);
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // The assembled JSON form runs like the text.
    let asm_json = dir.join("diffuse.json");
    let (code, _, stderr) = shadercore(&["asm", "programs/diffuse.sasm", "--json", asm_json.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let (code, text, _) = shadercore(&["disasm", asm_json.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(text.contains("sample r0, v4, t0, s0"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn killed_fragments_are_null() {
    let dir = std::env::temp_dir().join(format!("shadercore-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prog = dir.join("kill.sasm");
    std::fs::write(&prog, "slt r0, v0, l(0)\nif r0\n  kill\nendif\nmov o0, v0\n").unwrap();
    let out = dir.join("out.json");
    let (code, _, stderr) = shadercore(&[
        "run",
        prog.to_str().unwrap(),
        "--batch",
        "tests/data/list.batch.json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(doc["outputs"]["o0"], serde_json::json!([null, 0.5, 2.0]));
    assert_eq!(doc["stats"]["killed"], 1);
    std::fs::remove_dir_all(&dir).ok();
}

/// The shipped NumPy form of the diffuse batch (programs/diffuse.npz, written
/// by programs/make_npy.py with numpy) gives the JSON batch's output, byte for
/// byte: the output JSON, the image and the printed statistics, in functional
/// and cycle mode.
#[test]
fn npz_batch_gives_the_output_of_the_json_batch() {
    let dir = std::env::temp_dir().join(format!("shadercore-cli-npz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for mode in ["functional", "cycle"] {
        let mut files = Vec::new();
        for (name, batch) in [("json", "programs/diffuse.batch.json"), ("npz", "programs/diffuse.npz.json")] {
            let out = dir.join(format!("{name}-{mode}.json"));
            let png = dir.join(format!("{name}-{mode}.png"));
            let (code, stdout, stderr) = shadercore(&[
                "run",
                "programs/diffuse.sasm",
                "--batch",
                batch,
                "--mode",
                mode,
                "--out",
                out.to_str().unwrap(),
                "--image",
                png.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{stderr}");
            files.push((std::fs::read(&out).unwrap(), std::fs::read(&png).unwrap(), stdout));
        }
        assert!(files[0].0.len() > 4096, "the output has the fragments");
        assert!(files[0].0 == files[1].0, "{mode}: the output JSON differs");
        assert!(files[0].1 == files[1].1, "{mode}: the image differs");
        assert_eq!(files[0].2, files[1].2, "{mode}: the printed statistics differ");
    }
    std::fs::remove_dir_all(&dir).ok();
}
