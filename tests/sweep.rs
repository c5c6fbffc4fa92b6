//! `shadercore sweep` and `shadercore merge`, end to end: the grid's order,
//! independence from the thread count, resuming, sharding and merging, bad
//! flags, and the measured figures against `run`/`render` and the theory.

use crate::common;
use common::shadercore;

use std::path::{Path, PathBuf};

/// A fresh folder for one test.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shadercore-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Runs a sweep that must succeed; returns its stdout.
fn ok(args: &[&str]) -> String {
    let (code, stdout, stderr) = shadercore(args);
    assert_eq!(code, 0, "shadercore {}\n{stdout}{stderr}", args.join(" "));
    // No progress bar (nor anything else) on stderr when it is not a terminal.
    assert_eq!(stderr, "", "shadercore {}", args.join(" "));
    stdout
}

/// A failing command's exit status and stderr.
fn fails(args: &[&str]) -> (i32, String) {
    let (code, _, stderr) = shadercore(args);
    assert_ne!(code, 0, "expected failure: shadercore {}", args.join(" "));
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (code, stderr)
}

/// The header and rows of a CSV file (no field of these sweeps needs quoting).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    let header = lines.next().unwrap();
    (header, lines.collect())
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
}

const LATENCY: &str = "programs/latency.sasm";

#[test]
fn rows_follow_the_grid_order_with_every_parameter_and_stat() {
    let d = dir("order");
    let out = d.join("o.csv");
    ok(&[
        "sweep",
        LATENCY,
        "--lanes",
        "8,16",
        "--tex-latency",
        "100,400",
        "--contexts",
        "1..3",
        "--scheduler",
        "lrr,gto",
        "--out",
        p(&out),
    ]);
    let (h, rows) = table(&out);
    // Nested loops, outermost first: scheduler, lanes, tex_latency, contexts.
    let mut expected = Vec::new();
    for s in ["lrr", "gto"] {
        for w in ["8", "16"] {
            for l in ["100", "400"] {
                for n in ["1", "2", "3"] {
                    expected.push([s, w, l, n].map(String::from).to_vec());
                }
            }
        }
    }
    let got: Vec<Vec<String>> = rows
        .iter()
        .map(|r| ["scheduler", "lanes", "tex_latency", "contexts"].iter().map(|c| r[col(&h, c)].clone()).collect())
        .collect();
    assert_eq!(got, expected);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), h.len());
        assert_eq!(r[col(&h, "point")], i.to_string());
        assert_eq!(r[col(&h, "points")], "24");
        // Every cycle is an issue or a stall with a reason.
        let n = |c: &str| r[col(&h, c)].parse::<f64>().unwrap();
        let stalls: f64 = ["texture_wait", "texture_queue", "alu_wait", "drain", "launch", "switch"]
            .iter()
            .map(|s| n(&format!("stall_{s}")))
            .sum();
        assert_eq!(n("cycles"), n("issued") + stalls);
        assert_eq!(n("fragments"), 4096.0);
    }
    for c in ["issued", "lane_ops", "simd_efficiency", "issue_utilization", "texels", "cycles_per_fragment", "policy"] {
        col(&h, c);
    }
}

#[test]
fn the_thread_count_changes_no_byte() {
    let d = dir("threads");
    let args = |t: &str, out: &Path, json: &Path| -> Vec<String> {
        [
            "sweep",
            LATENCY,
            "--contexts",
            "1..8",
            "--tex-latency",
            "50,300",
            "--mode",
            "cycle,sampled,analytical",
            "--threads",
            t,
            "--out",
            p(out),
            "--json",
            p(json),
        ]
        .map(String::from)
        .to_vec()
    };
    let (o1, j1, o2, j2) = (d.join("1.csv"), d.join("1.json"), d.join("2.csv"), d.join("2.json"));
    let a1 = args("1", &o1, &j1);
    let a2 = args("2", &o2, &j2);
    ok(&a1.iter().map(String::as_str).collect::<Vec<_>>());
    ok(&a2.iter().map(String::as_str).collect::<Vec<_>>());
    let c1 = std::fs::read(&o1).unwrap();
    assert_eq!(c1, std::fs::read(&o2).unwrap());
    assert_eq!(std::fs::read(&j1).unwrap(), std::fs::read(&j2).unwrap());
    assert_eq!(String::from_utf8(c1).unwrap().lines().count(), 1 + 48);
    // The JSON holds the same rows, typed.
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&j1).unwrap()).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 48);
    assert_eq!(rows[0]["lanes"], 8);
    assert_eq!(rows[0]["scheduler"], "gto");
    assert_eq!(rows[0]["tex_rate"], "unbounded");
    assert!(rows[0]["divergence"].is_null());
    assert!(rows[20]["cycles"].as_f64().unwrap() > 0.0);
}

fn latency_sweep(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = ["sweep", LATENCY, "--contexts", "1..6", "--tex-latency", "20,200", "--lanes", "8,32"]
        .map(String::from)
        .to_vec();
    a.extend(extra.iter().map(|s| s.to_string()));
    a.push("--out".into());
    a.push(p(out).into());
    a
}

fn run(a: &[String]) -> String {
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn resume_after_an_interruption_gives_the_uninterrupted_file() {
    let d = dir("resume");
    let full = d.join("full.csv");
    run(&latency_sweep(&full, &[]));
    let bytes = std::fs::read(&full).unwrap();
    let lines = bytes.iter().filter(|&&b| b == b'\n').count();
    assert_eq!(lines, 1 + 24);
    // Cut mid-row (as an interrupted write would), at a row's end, and in the header.
    let newline = |k: usize| bytes.iter().enumerate().filter(|(_, &b)| b == b'\n').nth(k).unwrap().0 + 1;
    for (cut, kept) in [(newline(9) + 17, 9), (newline(5), 5), (10, 0), (bytes.len() - 3, 23)] {
        let part = d.join(format!("part{cut}.csv"));
        std::fs::write(&part, &bytes[..cut]).unwrap();
        let said = run(&latency_sweep(&part, &["--resume"]));
        assert!(said.contains(&format!("{kept} kept")), "{said}");
        assert_eq!(std::fs::read(&part).unwrap(), bytes, "cut at byte {cut}");
    }
    // Kept rows are taken from the file, not recomputed: a marked row survives.
    let text = String::from_utf8(bytes.clone()).unwrap();
    let mut rows: Vec<String> = text.lines().map(String::from).collect();
    let marked = rows[3].replacen(",4096,", ",4097,", 1);
    assert_ne!(marked, rows[3]);
    rows[3] = marked.clone();
    let edited = d.join("edited.csv");
    std::fs::write(&edited, rows[..6].join("\n") + "\n").unwrap();
    run(&latency_sweep(&edited, &["--resume"]));
    let after = std::fs::read_to_string(&edited).unwrap();
    assert!(after.lines().any(|l| l == marked));
    assert_eq!(after.lines().count(), 25);
    // A larger grid keeps the rows whose parameters it shares, and equals a fresh run of it.
    let small = d.join("small.csv");
    run(&["sweep", LATENCY, "--contexts", "2..4", "--tex-latency", "200", "--lanes", "8", "--out", p(&small)]
        .map(String::from));
    let said = run(&latency_sweep(&small, &["--resume"]));
    assert!(said.contains("3 kept"), "{said}");
    assert_eq!(std::fs::read(&small).unwrap(), bytes);
}

#[test]
fn shards_merge_into_the_full_run() {
    let d = dir("shard");
    let full = d.join("full.csv");
    run(&latency_sweep(&full, &[]));
    let mut parts = Vec::new();
    for k in 1..=3 {
        let part = d.join(format!("part{k}.csv"));
        run(&latency_sweep(&part, &["--shard", &format!("{k}/3")]));
        let (h, rows) = table(&part);
        assert_eq!(rows.len(), 8);
        for r in &rows {
            assert_eq!(r[col(&h, "point")].parse::<usize>().unwrap() % 3, k - 1);
        }
        parts.push(part);
    }
    let merged = d.join("merged.csv");
    let (json, svg) = (d.join("m.json"), d.join("m.svg"));
    // Given in any order.
    ok(&[
        "merge",
        p(&parts[2]),
        p(&parts[0]),
        p(&parts[1]),
        "--out",
        p(&merged),
        "--json",
        p(&json),
        "--plot",
        p(&svg),
    ]);
    assert_eq!(std::fs::read(&merged).unwrap(), std::fs::read(&full).unwrap());
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));

    // A shard missing, a shard twice, shards of different grids, an interrupted shard.
    let never = d.join("never.csv");
    let (_, e) = fails(&["merge", p(&parts[0]), p(&parts[1]), "--out", p(&never)]);
    assert!(e.contains("are in no file"), "{e}");
    assert!(e.contains("2, 5, 8"), "{e}");
    let (_, e) = fails(&["merge", p(&parts[0]), p(&parts[1]), p(&parts[2]), p(&parts[1]), "--out", p(&never)]);
    assert!(e.contains("is also in"), "{e}");
    let other = d.join("other.csv");
    run(&["sweep", LATENCY, "--contexts", "1..24", "--shard", "3/3", "--out", p(&other)].map(String::from));
    let (_, e) = fails(&["merge", p(&parts[0]), p(&parts[1]), p(&other), "--out", p(&never)]);
    assert!(e.contains("from another sweep"), "{e}");
    let cut = d.join("cut.csv");
    let b = std::fs::read(&parts[2]).unwrap();
    std::fs::write(&cut, &b[..b.len() - 5]).unwrap();
    let (_, e) = fails(&["merge", p(&parts[0]), p(&parts[1]), p(&cut), "--out", p(&never)]);
    assert!(e.contains("incomplete"), "{e}");
    assert!(!never.exists());
}

#[test]
fn bad_flags_get_clear_errors_and_write_nothing() {
    let d = dir("bad");
    let out = d.join("never.csv");
    let o = p(&out);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--lanes", ""], "an empty list"),
        (vec!["--lanes", "0"], "lanes must be 8..=64, found 0"),
        (vec!["--lanes", "8,,16"], "empty item"),
        (vec!["--contexts", "5..2"], "is empty"),
        (vec!["--contexts", "1..4,3"], "appears twice"),
        (vec!["--tex-latency", "0..10:0"], "must be 1..=100000"),
        (vec!["--tex-latency", "10..100:0"], "the step must be at least 1"),
        (vec!["--shard", "0/4"], "expected K/N"),
        (vec!["--shard", "5/4"], "expected K/N"),
        (vec!["--shard", "two"], "expected K/N"),
        (vec!["--divergence", "1.5"], "a fraction in [0, 1]"),
        (vec!["--divergence", "0..1"], "needs a step"),
        (vec!["--filter", "blurry"], "not a filter"),
        (vec!["--divergence-input", "v16", "--divergence", "0.5"], "v0..v15"),
        (vec!["--contexts", "1..64", "--tex-latency", "1..100000"], "more than the limit of 100000 points"),
        (vec!["--plot", "x.svg"], "nothing to draw"),
        (vec!["--register-file", "4", "--contexts", "1,2"], "no context fits"),
        (vec!["--threads", "0"], "--threads"),
    ];
    for (flags, message) in cases {
        let mut args = vec!["sweep", LATENCY];
        args.extend(&flags);
        args.extend(["--out", o]);
        let (_, e) = fails(&args);
        assert!(e.contains(message), "{flags:?}: expected '{message}' in:\n{e}");
    }
    let (code, e) = fails(&["sweep", "tests/data/missing.sasm", "--out", o]);
    assert_eq!(code, 1);
    assert!(e.contains("tests/data/missing.sasm: cannot read"), "{e}");
    let (_, e) = fails(&["sweep", "programs/lib_lambert.sasm", "--out", o]);
    assert!(e.contains("programs/lib_lambert.batch.json does not exist"), "{e}");
    let (_, e) = fails(&["sweep", "programs/scenes/lambert.scene.json", "--divergence", "0.5", "--out", o]);
    assert!(e.contains("rasterizer"), "{e}");
    // Grid too large is bad input (exit 1); a malformed flag a usage error (exit 2).
    assert_eq!(fails(&["sweep", LATENCY, "--contexts", "1..64", "--tex-latency", "1..2000", "--out", o]).0, 1);
    assert_eq!(fails(&["sweep", LATENCY, "--lanes", "0", "--out", o]).0, 2);
    assert!(!out.exists(), "a failed sweep wrote its output");
}

#[test]
fn measured_utilization_follows_the_latency_hiding_theory() {
    let d = dir("theory");
    let out = d.join("t.csv");
    ok(&["sweep", LATENCY, "--contexts", "1,2,3,5,8,12", "--tex-latency", "100,400", "--out", p(&out)]);
    let (h, rows) = table(&out);
    for r in &rows {
        let n = |c: &str| r[col(&h, c)].parse::<f64>().unwrap();
        // The program: 4 samples, each followed by 7 ALU instructions, per group of 8 lanes.
        assert_eq!(n("issued"), 512.0 * 32.0);
        assert_eq!(n("texture_requests"), 512.0 * 4.0);
        let (contexts, latency) = (n("contexts"), n("tex_latency"));
        let theory = (contexts * 8.0 / (8.0 + latency)).min(1.0);
        let measured = n("issue_utilization");
        assert!((measured - theory).abs() / theory <= 0.02, "N={contexts} L={latency}: {measured} against {theory}");
        assert!((n("predicted_utilization") - theory).abs() < 1e-12);
        assert_eq!(n("alu_per_sample"), 7.0);
    }
}

#[test]
fn a_point_measures_what_run_and_render_measure() {
    let d = dir("same");
    let out = d.join("s.csv");
    ok(&[
        "sweep",
        "programs/diffuse.sasm",
        "--lanes",
        "16",
        "--contexts",
        "3",
        "--tex-latency",
        "300",
        "--scheduler",
        "lrr",
        "--filter",
        "nearest,trilinear",
        "--out",
        p(&out),
    ]);
    let (h, rows) = table(&out);
    assert_eq!(rows.len(), 2);
    for (r, filter) in rows.iter().zip(["nearest", "trilinear"]) {
        // The same point through `run`, with a batch whose sampler is that filter.
        let batch = std::fs::read_to_string("programs/diffuse.batch.json").unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&batch).unwrap();
        v["samplers"]["s0"] = serde_json::json!({ "filter": filter });
        let texture = v["textures"]["t0"]["file"].as_str().unwrap().to_string();
        let programs = Path::new(env!("CARGO_MANIFEST_DIR")).join("programs");
        v["textures"]["t0"]["file"] = p(&programs.join(texture)).into();
        let bpath = d.join(format!("{filter}.batch.json"));
        std::fs::write(&bpath, v.to_string()).unwrap();
        let json = d.join(format!("{filter}.json"));
        let args = ["--lanes", "16", "--contexts", "3", "--tex-latency", "300", "--scheduler", "lrr"];
        let mut a = vec!["run", "programs/diffuse.sasm", "--batch", p(&bpath), "--out", p(&json)];
        a.extend(args);
        ok(&a);
        let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        let s = &s["stats"];
        for c in ["cycles", "issued", "lane_ops", "texels", "texture_requests", "groups"] {
            assert_eq!(r[col(&h, c)], s[c].to_string(), "{filter}: {c}");
        }
        assert_eq!(r[col(&h, "issue_utilization")].parse::<f64>().unwrap(), s["issue_utilization"].as_f64().unwrap());
    }
    // A scene: the sum over its draws, as `render --stats` reports it.
    let scene = "programs/scenes/textured_diffuse.scene.json";
    let out = d.join("scene.csv");
    ok(&["sweep", scene, "--lanes", "8,16", "--contexts", "4", "--out", p(&out)]);
    let (h, rows) = table(&out);
    for r in &rows {
        let stats = d.join("stats.json");
        ok(&["render", scene, "--lanes", &r[col(&h, "lanes")], "--contexts", "4", "--stats", p(&stats)]);
        let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
        for c in ["cycles", "issued", "lane_ops", "texels", "fragments", "helper_lanes"] {
            assert_eq!(r[col(&h, c)], s["stats"][c].to_string(), "scene: {c}");
        }
    }
}

#[test]
fn divergence_sets_the_fraction_of_lanes_taking_the_branch() {
    let d = dir("div");
    let out = d.join("d.csv");
    ok(&["sweep", "programs/divergence.sasm", "--divergence", "0,0.25,0.5,1", "--lanes", "8,64", "--out", p(&out)]);
    let (h, rows) = table(&out);
    let n = |r: &Vec<String>, c: &str| r[col(&h, c)].parse::<f64>().unwrap();
    assert_eq!(rows.len(), 8);
    for r in &rows {
        let (f, taken) = (n(r, "divergence"), n(r, "taken_fraction"));
        // 4096 independent fragments: within 4 standard deviations of the probability.
        let sd = (f * (1.0 - f) / 4096.0).sqrt();
        assert!((taken - f).abs() <= 4.0 * sd + 1e-12, "{f}: {taken}");
        if f == 0.0 || f == 1.0 {
            assert_eq!(n(r, "simd_efficiency"), 1.0);
            assert_eq!(n(r, "branches_divergent"), 0.0);
        }
    }
    // Divergence: the divergence axis is outer, lanes inner.
    let at = |f: &str, w: &str| {
        rows.iter().find(|r| r[col(&h, "divergence")] == f && r[col(&h, "lanes")] == w).unwrap().clone()
    };
    // At one half every group of 64 diverges; groups of 8 sometimes agree and run one side.
    let (w8, w64) = (at("0.5", "8"), at("0.5", "64"));
    assert_eq!(n(&w64, "branches_divergent"), n(&w64, "groups"));
    assert!(n(&w8, "simd_efficiency") > n(&w64, "simd_efficiency"));
    // The same fragments whatever the lanes.
    assert_eq!(w8[col(&h, "taken_fraction")], w64[col(&h, "taken_fraction")]);
}

/// The README's sweep command, run as written (outputs in a temporary folder),
/// draws exactly the checked-in plot.
#[test]
fn the_readme_plot_is_what_its_command_draws() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let line = readme
        .lines()
        .find(|l| l.starts_with("shadercore sweep ") && l.contains("docs/sweep-utilization.svg"))
        .expect("README.md shows the command that draws docs/sweep-utilization.svg");
    let d = dir("readme");
    let mut args: Vec<String> = line.split_whitespace().skip(1).map(String::from).collect();
    for i in 0..args.len() {
        if i > 0 && args[i - 1] == "--out" {
            args[i] = p(&d.join("readme.csv")).into();
        }
        if i > 0 && args[i - 1] == "--plot" {
            args[i] = p(&d.join("readme.svg")).into();
        }
    }
    run(&args);
    let drawn = std::fs::read_to_string(d.join("readme.svg")).unwrap();
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/sweep-utilization.svg")).unwrap();
    assert!(drawn == shipped, "docs/sweep-utilization.svg is stale: run the README's command to regenerate it");
}

/// A sweep killed while it runs leaves only complete rows, and `--resume` finishes it
/// into the file an uninterrupted run writes.
#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_file() {
    let d = dir("kill");
    let args = |out: &Path| -> Vec<String> {
        ["sweep", LATENCY, "--contexts", "1..51", "--tex-latency", "1000..4000:1000", "--threads", "1", "--out", p(out)]
            .map(String::from)
            .to_vec()
    };
    let full = d.join("full.csv");
    run(&args(&full));
    let killed = d.join("killed.csv");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_shadercore"))
        .args(args(&killed))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a few rows are out (or let it end, on a machine fast enough to finish first).
    loop {
        let rows = std::fs::read(&killed).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count());
        if rows >= 4 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill();
    child.wait().unwrap();
    let text = std::fs::read(&killed).unwrap();
    assert_eq!(text.last(), Some(&b'\n'), "a row was cut");
    let full_bytes = std::fs::read(&full).unwrap();
    assert!(full_bytes.starts_with(&text), "the killed run's rows are a prefix of the full run's");
    run(&[args(&killed), vec!["--resume".into()]].concat());
    assert_eq!(std::fs::read(&killed).unwrap(), full_bytes);
}

#[test]
fn stepped_ranges_include_both_ends() {
    let d = dir("ranges");
    let out = d.join("r.csv");
    ok(&["sweep", "programs/divergence.sasm", "--contexts", "2..8:3", "--divergence", "0..0.3:0.1", "--out", p(&out)]);
    let (h, rows) = table(&out);
    let pairs: Vec<(String, String)> =
        rows.iter().map(|r| (r[col(&h, "divergence")].clone(), r[col(&h, "contexts")].clone())).collect();
    let mut expected = Vec::new();
    for f in ["0", "0.1", "0.2", "0.3"] {
        for n in ["2", "5", "8"] {
            expected.push((f.to_string(), n.to_string()));
        }
    }
    assert_eq!(pairs, expected);
}
