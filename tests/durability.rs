//! Durability: an interrupted or failed run leaves the previous output file
//! intact and no temporary file behind (every output goes through
//! `shadercore_batch::write_atomic`: a temporary in the same folder, then a
//! rename).

// Test code may unwrap: it runs on the project's own files, not on user input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::shadercore;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shadercore-durability-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

/// Starts `shadercore args`, lets it work for a while, kills it (SIGKILL: no
/// chance to clean up) and checks it was still running, i.e. interrupted.
fn interrupt(args: &[&str]) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_shadercore"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let finished = child.try_wait().unwrap();
    assert!(finished.is_none(), "the job finished before it could be interrupted: {finished:?}");
    child.kill().unwrap();
    child.wait().unwrap();
}

const PREVIOUS: &[u8] = b"the previous run's file\n";

#[test]
fn a_killed_screen_render_leaves_the_previous_image_and_stats() {
    let dir = scratch("screen");
    let (image, stats) = (dir.join("fb.png"), dir.join("stats.json"));
    std::fs::write(&image, PREVIOUS).unwrap();
    std::fs::write(&stats, PREVIOUS).unwrap();
    // About 0.15 s a frame: 100000 frames never finish in the 1.5 s it is given.
    interrupt(&[
        "screen",
        "programs/peer/branchy_heavy_pixel.sasm",
        "programs/peer/branchy_heavy_pixel.screen.json",
        "--lanes",
        "64",
        "--threads",
        "1",
        "--frames",
        "100000",
        "--image",
        image.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read(&image).unwrap(), PREVIOUS);
    assert_eq!(std::fs::read(&stats).unwrap(), PREVIOUS);
    assert_eq!(listing(&dir), ["fb.png", "stats.json"], "temporary files left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_run_leaves_the_previous_outputs() {
    let dir = scratch("run");
    let out = dir.join("out.json");
    std::fs::write(&out, PREVIOUS).unwrap();
    // A loop that never ends, with a budget too large to reach in the time given.
    interrupt(&[
        "run",
        "tests/data/runaway.sasm",
        "--batch",
        "tests/data/list.batch.json",
        "--mode",
        "functional",
        "--max-issues",
        "1000000000000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
    assert_eq!(listing(&dir), ["out.json"], "temporary files left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failed_run_leaves_the_previous_outputs_and_writes_nothing_new() {
    let dir = scratch("failed");
    let (out, image) = (dir.join("out.json"), dir.join("new.png"));
    std::fs::write(&out, PREVIOUS).unwrap();
    let (code, _, stderr) = shadercore(&[
        "run",
        "tests/data/runaway.sasm",
        "--batch",
        "tests/data/list.batch.json",
        "--max-issues",
        "1000",
        "--out",
        out.to_str().unwrap(),
        "--image",
        image.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
    assert_eq!(listing(&dir), ["out.json"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_output_that_cannot_be_written_is_an_error_naming_it_and_leaves_no_temporary() {
    let dir = scratch("unwritable");
    // The target is a folder: the rename fails after the temporary was written.
    let target = dir.join("taken");
    std::fs::create_dir_all(target.join("inside")).unwrap();
    let (code, _, stderr) = shadercore(&[
        "run",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--out",
        target.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains(&format!("{}: cannot write", target.display())), "{stderr}");
    assert_eq!(listing(&dir), ["taken"], "temporary files left behind");
    // A folder that does not exist.
    let missing = dir.join("no/such/folder/out.json");
    let (code, _, stderr) = shadercore(&[
        "run",
        "programs/diffuse.sasm",
        "--batch",
        "programs/diffuse.batch.json",
        "--out",
        missing.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("cannot write"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_sweep_keeps_only_whole_rows_and_resumes_to_the_uninterrupted_file() {
    let dir = scratch("sweep");
    let (full, part) = (dir.join("full.csv"), dir.join("part.csv"));
    let grid = ["--lanes", "8,16,32,64", "--contexts", "1..8", "--tex-latency", "100,400,1600", "--threads", "1"];
    let sweep = |out: &Path, extra: &[&str]| {
        let mut args = vec!["sweep", "programs/latency.sasm"];
        args.extend(grid);
        args.extend(["--out", out.to_str().unwrap()]);
        args.extend(extra);
        args.into_iter().map(String::from).collect::<Vec<String>>()
    };
    let args = sweep(&full, &[]);
    let (code, _, stderr) = shadercore(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{stderr}");
    let expected = std::fs::read_to_string(&full).unwrap();

    let args = sweep(&part, &[]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_shadercore"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let _ = child.kill();
    child.wait().unwrap();
    // Whatever was written is the header and whole rows, each a line of the full file.
    let partial = std::fs::read_to_string(&part).unwrap_or_default();
    for line in partial.split_inclusive('\n') {
        assert!(line.ends_with('\n'), "a half-written row: {line:?}");
        assert!(expected.contains(line), "a row the full run does not have: {line:?}");
    }
    let args = sweep(&part, &["--resume"]);
    let (code, _, stderr) = shadercore(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(std::fs::read_to_string(&part).unwrap(), expected);
    assert_eq!(listing(&dir), ["full.csv", "part.csv"], "temporary files left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}
