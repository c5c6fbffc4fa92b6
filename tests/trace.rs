//! Traces: the Chrome Trace Event file parses back and agrees with the run's
//! statistics; the terminal views are pinned as snapshots.

use crate::common;
use common::shadercore;

use serde_json::Value;
use std::collections::HashMap;

#[test]
fn chrome_trace_agrees_with_the_stats() {
    let dir = std::env::temp_dir().join(format!("shadercore-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (program, batch, extra) in [
        ("programs/diffuse.sasm", "programs/diffuse.batch.json", vec!["--contexts", "4", "--tex-latency", "50"]),
        (
            "programs/diffuse.sasm",
            "programs/diffuse.batch.json",
            vec![
                "--contexts",
                "3",
                "--tex-rate",
                "8",
                "--scheduler",
                "lrr",
                "--switch-cost",
                "1",
                "--launch-cost",
                "5",
            ],
        ),
        ("programs/branchy.sasm", "programs/branchy.batch.json", vec!["--lanes", "16"]),
    ] {
        let trace = dir.join("t.json");
        let out = dir.join("o.json");
        let mut args =
            vec!["run", program, "--batch", batch, "--trace", trace.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(extra.iter().copied());
        let (code, _, stderr) = shadercore(&args);
        assert_eq!(code, 0, "{stderr}");
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
        let stats: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let stats = &stats["stats"];
        let events = doc["traceEvents"].as_array().unwrap();
        let contexts = stats["contexts"].as_u64().unwrap() as usize;
        // One issue slice per issue, on the track of the context that issued, each 1 cycle = 1 µs.
        let mut per_context = vec![0u64; contexts];
        let mut lane_ops = 0;
        let mut stall: HashMap<String, u64> = HashMap::new();
        let mut names = 0;
        for e in events {
            match (e["ph"].as_str().unwrap(), e["cat"].as_str()) {
                ("X", Some("issue")) => {
                    assert_eq!(e["dur"], 1);
                    per_context[e["tid"].as_u64().unwrap() as usize] += 1;
                    lane_ops += e["args"]["active_lanes"].as_u64().unwrap();
                }
                ("X", Some("stall")) => {
                    assert_eq!(e["tid"].as_u64().unwrap() as usize, contexts, "stalls are on the fetcher track");
                    *stall.entry(e["name"].as_str().unwrap().to_string()).or_default() += e["dur"].as_u64().unwrap();
                }
                ("M", _) if e["name"] == "thread_name" => names += 1,
                _ => {}
            }
        }
        assert_eq!(names, contexts + 1);
        let expected: Vec<u64> =
            stats["context_issued"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
        assert_eq!(per_context, expected, "{program} {extra:?}");
        assert_eq!(lane_ops, stats["lane_ops"].as_u64().unwrap());
        for (key, value) in stats["stall_cycles"].as_object().unwrap() {
            assert_eq!(
                stall.get(key).copied().unwrap_or(0),
                value.as_u64().unwrap(),
                "stall {key} in {program} {extra:?}"
            );
        }
        // The last event ends by the last cycle.
        let end = events.iter().filter_map(|e| Some(e["ts"].as_u64()? + e["dur"].as_u64().unwrap_or(0))).max().unwrap();
        assert!(end <= stats["cycles"].as_u64().unwrap());
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn terminal_views() {
    let (code, branchy, stderr) = shadercore(&[
        "trace",
        "programs/branchy.sasm",
        "--batch",
        "programs/branchy.batch.json",
        "--group",
        "2",
        "--cycles",
        "0..60",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let (code, latency, stderr) = shadercore(&[
        "trace",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--contexts",
        "4",
        "--tex-latency",
        "20",
        "--cycles",
        "0..80",
    ]);
    assert_eq!(code, 0, "{stderr}");
    insta::assert_snapshot!(format!("$ shadercore trace programs/branchy.sasm ... --group 2\n{branchy}\n$ shadercore trace programs/diffuse.sasm ... --contexts 4 --tex-latency 20\n{latency}"));
}

#[test]
fn trace_errors() {
    let cases: Vec<Vec<&str>> = vec![
        vec!["trace", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--cycles", "50..10"],
        vec!["trace", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--cycles", "0..5000"],
        vec!["trace", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--cycles", "abc"],
        vec!["trace", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--group", "9999"],
        vec![
            "run",
            "programs/branchy.sasm",
            "--batch",
            "programs/branchy.batch.json",
            "--mode",
            "functional",
            "--trace",
            "x.json",
        ],
        vec!["run", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--tex-rate", "fast"],
        vec!["run", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--tex-latency", "0"],
        vec!["run", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--scheduler", "fifo"],
        vec![
            "run",
            "programs/branchy.sasm",
            "--batch",
            "programs/branchy.batch.json",
            "--config",
            "tests/data/bad_config.json",
        ],
        vec![
            "run",
            "programs/branchy.sasm",
            "--batch",
            "programs/branchy.batch.json",
            "--config",
            "tests/data/unknown_config.json",
        ],
        vec!["run", "programs/branchy.sasm", "--batch", "programs/branchy.batch.json", "--register-file", "4"],
    ];
    let mut rendered = Vec::new();
    for args in &cases {
        let (code, stdout, stderr) = shadercore(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(!stderr.contains("panicked"));
        rendered.push(format!("$ shadercore {}\nexit {code}\n{stdout}{stderr}", args.join(" ")));
    }
    insta::assert_snapshot!(rendered.join("\n"));
}

#[test]
fn config_file_sets_parameters_and_flags_override_it() {
    let (code, stdout, stderr) = shadercore(&[
        "run",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--config",
        "tests/data/core.json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("12 resident contexts"), "{stdout}");
    assert!(stdout.contains("Lrr, StallOnIssue, texture latency 300, rate 16 texels/cycle"), "{stdout}");
    let (code, stdout, _) = shadercore(&[
        "run",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--config",
        "tests/data/core.json",
        "--contexts",
        "2",
        "--scheduler",
        "gto",
    ]);
    assert_eq!(code, 0);
    assert!(stdout.contains("2 resident contexts"), "{stdout}");
    assert!(stdout.contains("Gto, StallOnIssue"), "{stdout}");
}

/// A render whose draws use different programs: every issue in its trace is on the
/// process of its draw and is disassembled from that draw's program (this panicked,
/// exit status 3: every draw's pc was looked up in the first program).
#[test]
fn render_trace_disassembles_each_draw_from_its_own_program() {
    let dir = std::env::temp_dir().join(format!("shadercore-render-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (trace, stats) = (dir.join("t.json"), dir.join("s.json"));
    let scene = "tests/data/scenes/two_programs.scene.json";
    let programs: Vec<shadercore_isa::Program> = ["programs/lib_ambient.sasm", "programs/lib_phong.sasm"]
        .iter()
        .map(|p| shadercore_isa::assemble(p, &std::fs::read_to_string(p).unwrap()).unwrap().program)
        .collect();
    assert!(programs[0].instructions.len() < programs[1].instructions.len(), "the first program is the shorter");
    for window in [None, Some("0..40")] {
        let mut args = vec!["render", scene, "--trace", trace.to_str().unwrap(), "--stats", stats.to_str().unwrap()];
        args.extend(window.iter().flat_map(|w| ["--trace-window", w]));
        let (code, _, stderr) = shadercore(&args);
        assert_eq!(code, 0, "{window:?}: {stderr}");
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
        let stats: Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let events = doc["traceEvents"].as_array().unwrap();
        // One process per draw, named by the draw and its program.
        let mut names = HashMap::new();
        for e in events.iter().filter(|e| e["name"] == "process_name") {
            names.insert(e["pid"].as_u64().unwrap(), e["args"]["name"].as_str().unwrap().to_string());
        }
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(names[&0].starts_with("draw 0: ") && names[&0].contains("lib_ambient.sasm"), "{names:?}");
        assert!(names[&1].starts_with("draw 1: ") && names[&1].contains("lib_phong.sasm"), "{names:?}");
        let (mut issued, mut lane_ops, mut highest) = ([0u64; 2], 0, [0u64; 2]);
        for e in events.iter().filter(|e| e["cat"] == "issue") {
            let draw = e["pid"].as_u64().unwrap() as usize;
            let pc = e["args"]["pc"].as_u64().unwrap() as usize;
            let program = &programs[draw];
            assert!(pc < program.instructions.len(), "draw {draw}: pc {pc} is not in {}", names[&(draw as u64)]);
            let instruction = &program.instructions[pc];
            assert_eq!(e["args"]["instruction"], instruction.to_string(), "draw {draw} pc {pc}");
            assert_eq!(e["name"], instruction.opcode.mnemonic(), "draw {draw} pc {pc}");
            issued[draw] += 1;
            lane_ops += e["args"]["active_lanes"].as_u64().unwrap();
            highest[draw] = highest[draw].max(pc as u64);
        }
        assert!(issued.iter().all(|&n| n > 0), "{window:?}: both draws issue: {issued:?}");
        // The second draw's trace names instructions past the end of the first program.
        assert!(highest[1] as usize >= programs[0].instructions.len(), "{window:?}: {highest:?}");
        if window.is_none() {
            // The whole render: every issue of every draw.
            assert_eq!(issued.iter().sum::<u64>(), stats["stats"]["issued"].as_u64().unwrap());
            assert_eq!(lane_ops, stats["stats"]["lane_ops"].as_u64().unwrap());
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
