//! Determinism: the same inputs and options give byte-identical files across
//! runs, across thread counts (screen, sweep) and, for outputs, across lane
//! counts. Timings (`seconds`, `fragments_per_second`, and the `timing`
//! object of `screen --stats`, which records the thread count) are
//! measurements of the run and the only fields left out of the comparison.

use crate::common;
use common::shadercore;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shadercore-determinism-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(args: &[&str]) {
    let (code, _, stderr) = shadercore(args);
    assert_eq!(code, 0, "shadercore {}: {stderr}", args.join(" "));
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A JSON file without its timing fields.
fn untimed(p: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("seconds");
                m.remove("timing");
                m.remove("fragments_per_second");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_slice(&read(p)).unwrap();
    strip(&mut v);
    v
}

#[test]
fn run_outputs_stats_images_and_traces_are_the_same_every_time() {
    let dir = scratch("run");
    let files = |k: usize| {
        ["out.json", "image.png", "trace.json"].map(|f| dir.join(format!("{k}-{f}")).to_str().unwrap().to_string())
    };
    for k in 0..2 {
        let [out, image, trace] = files(k);
        ok(&[
            "run",
            "programs/diffuse.sasm",
            "--batch",
            "programs/diffuse.batch.json",
            "--out",
            &out,
            "--image",
            &image,
            "--trace",
            &trace,
        ]);
    }
    let (a, b) = (files(0), files(1));
    for (x, y) in a.iter().zip(&b) {
        assert!(read(Path::new(x)) == read(Path::new(y)), "{x} and {y} differ");
    }
    // The sampled mode's random sample is seeded.
    for k in 0..2 {
        let out = dir.join(format!("{k}-sampled.json"));
        ok(&[
            "run",
            "programs/branchy.sasm",
            "--batch",
            "programs/branchy.batch.json",
            "--mode",
            "sampled",
            "--sampling",
            "random",
            "--out",
            out.to_str().unwrap(),
        ]);
    }
    assert!(read(&dir.join("0-sampled.json")) == read(&dir.join("1-sampled.json")), "sampled runs differ");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_do_not_depend_on_the_lane_count() {
    let dir = scratch("lanes");
    let mut outputs = Vec::new();
    for lanes in ["8", "13", "64"] {
        let (out, image) = (dir.join(format!("{lanes}.json")), dir.join(format!("{lanes}.png")));
        ok(&[
            "run",
            "programs/branchy.sasm",
            "--batch",
            "programs/branchy.batch.json",
            "--lanes",
            lanes,
            "--out",
            out.to_str().unwrap(),
            "--image",
            image.to_str().unwrap(),
        ]);
        let doc: serde_json::Value = serde_json::from_slice(&read(&out)).unwrap();
        outputs.push((lanes, doc["outputs"].clone(), read(&image)));
    }
    for (lanes, o, png) in &outputs[1..] {
        assert!(*o == outputs[0].1, "outputs at {lanes} lanes differ from 8 lanes");
        assert!(*png == outputs[0].2, "the image at {lanes} lanes differs from 8 lanes");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn screen_renders_are_the_same_on_one_thread_and_two_and_at_any_lane_count() {
    let dir = scratch("screen");
    let render = |name: &str, lanes: &str, threads: &str, mode: &str| {
        let (image, stats) = (dir.join(format!("{name}.png")), dir.join(format!("{name}.json")));
        ok(&[
            "screen",
            "programs/peer/diffuse_tex.sasm",
            "programs/peer/diffuse_tex.screen.json",
            "--lanes",
            lanes,
            "--threads",
            threads,
            "--mode",
            mode,
            "--image",
            image.to_str().unwrap(),
            "--stats",
            stats.to_str().unwrap(),
        ]);
        (read(&image), untimed(&stats))
    };
    let one = render("one", "64", "1", "functional");
    let two = render("two", "64", "2", "functional");
    let again = render("again", "64", "2", "functional");
    assert!(one.0 == two.0, "the image differs between 1 and 2 threads");
    assert_eq!(one.1, two.1, "the statistics differ between 1 and 2 threads");
    assert!(two.0 == again.0 && two.1 == again.1, "two runs on 2 threads differ");
    let eight = render("eight", "8", "2", "functional");
    assert!(one.0 == eight.0, "the image differs between 64 and 8 lanes");
    let cycle = render("cycle", "64", "1", "cycle");
    assert!(one.0 == cycle.0, "the image differs between functional and cycle mode");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scene_renders_and_their_statistics_are_the_same_every_time_and_on_any_thread_count() {
    let dir = scratch("render");
    for (k, threads) in [(0, "1"), (1, "1"), (2, "2")] {
        let (image, stats) = (dir.join(format!("{k}.png")), dir.join(format!("{k}.json")));
        ok(&[
            "render",
            "programs/scenes/textured_diffuse.scene.json",
            "--mode",
            "functional",
            "--threads",
            threads,
            "--image",
            image.to_str().unwrap(),
            "--stats",
            stats.to_str().unwrap(),
        ]);
    }
    for k in [1, 2] {
        assert!(read(&dir.join("0.png")) == read(&dir.join(format!("{k}.png"))), "image {k} differs");
        assert_eq!(untimed(&dir.join("0.json")), untimed(&dir.join(format!("{k}.json"))), "statistics {k} differ");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweeps_are_the_same_bytes_on_one_thread_and_two() {
    let dir = scratch("sweep");
    let sweep = |threads: &str| {
        let out = dir.join(format!("{threads}.csv"));
        ok(&[
            "sweep",
            "programs/divergence.sasm",
            "--lanes",
            "8,32",
            "--divergence",
            "0..1:0.25",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        read(&out)
    };
    assert!(sweep("1") == sweep("2"), "the CSV differs between 1 and 2 threads");
    std::fs::remove_dir_all(&dir).unwrap();
}
