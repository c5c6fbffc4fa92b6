//! Durability: an interrupted or failed run leaves the previous output file
//! intact, or none, and never a half-written one (every output goes through
//! `shadercore_batch::write_atomic`: a temporary `.NAME.tmpPID` in the same
//! folder, then a rename); a killed sweep keeps its whole rows.
//!
//! The kill tests do not guess with sleeps: each waits until the job has
//! visibly started its work (used CPU time, written a sweep row, or begun
//! writing its output), then SIGKILLs it and checks that the signal, not a
//! normal exit, ended it. Their jobs run for seconds to hours, and are killed
//! as soon as they are seen working.

use crate::common;
use common::shadercore;
use std::path::{Path, PathBuf};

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

const PREVIOUS: &[u8] = b"the previous run's file\n";

/// A program whose every fragment counts to `n` in a loop: about 3n issues per group.
fn counting_program(dir: &Path, n: u32) -> PathBuf {
    let path = dir.join(format!("count{n}.sasm"));
    let text = format!(
        "; counts to {n}\nmov r0, l(0)\nloop\n  add r0, r0, l(1)\n  sgt r1, r0, l({n})\n  breakc r1\nendloop\nmov o0, r0\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// A batch of `n` fragments with no inputs.
fn plain_batch(dir: &Path, n: usize) -> PathBuf {
    let path = dir.join(format!("frags{n}.batch.json"));
    std::fs::write(&path, format!("{{ \"fragments\": {n} }}\n")).unwrap();
    path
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

/// The kill tests. They read a process's CPU time from `/proc` and use a FIFO
/// opened for reading and writing at once, which is Linux's behaviour.
#[cfg(target_os = "linux")]
mod killed {
    use super::*;
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Child, Command, Stdio};
    use std::time::{Duration, Instant};

    /// How long a job may take to show that it works before the test fails.
    const DEADLINE: Duration = Duration::from_secs(60);
    const POLL: Duration = Duration::from_millis(5);
    const SIGKILL: i32 = 9;

    fn spawn(args: &[&str]) -> Child {
        Command::new(env!("CARGO_BIN_EXE_shadercore"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }

    fn output_of(child: Child) -> String {
        let out = child.wait_with_output().unwrap();
        format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
    }

    /// Polls `working` until it says the job `child` has started its work, then
    /// SIGKILLs it (no chance to clean up) and checks that the signal ended it:
    /// the job was interrupted, not finished. Fails if the job exits by itself
    /// first or does not show any work within [`DEADLINE`].
    fn kill_once_working(mut child: Child, what: &str, mut working: impl FnMut(u32) -> bool) {
        let start = Instant::now();
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                panic!("{what}: the job ended ({status}) before it was seen working\n{}", output_of(child));
            }
            if working(child.id()) {
                break;
            }
            if start.elapsed() > DEADLINE {
                let _ = child.kill();
                panic!("{what}: the job showed no work within {DEADLINE:?}\n{}", output_of(child));
            }
            std::thread::sleep(POLL);
        }
        // Child::kill sends SIGKILL on Unix.
        child.kill().unwrap();
        let status = child.wait().unwrap();
        assert_eq!(
            status.signal(),
            Some(SIGKILL),
            "{what}: the job was not interrupted: it ended with {status} before the kill"
        );
    }

    /// CPU time (user + system) the process `pid` has used, in clock ticks of
    /// 1/100 s (Linux's USER_HZ), from `/proc/PID/stat`; 0 if it cannot be read.
    fn cpu_ticks(pid: u32) -> u64 {
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return 0 };
        // The fields after the command name in parentheses: state is field 3, utime 14, stime 15.
        let Some((_, rest)) = stat.rsplit_once(')') else { return 0 };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let field = |n: usize| fields.get(n - 3).and_then(|f| f.parse::<u64>().ok()).unwrap_or(0);
        field(14) + field(15)
    }

    /// The job has used half a second of CPU: far more than parsing its small
    /// input files takes, so it is inside its main loop.
    fn busy(pid: u32) -> bool {
        cpu_ticks(pid) >= 50
    }

    #[test]
    fn a_killed_screen_render_leaves_the_previous_image_and_no_stats() {
        let dir = scratch("screen");
        let (image, stats) = (dir.join("fb.png"), dir.join("stats.json"));
        std::fs::write(&image, PREVIOUS).unwrap();
        // About 0.15 s a frame: 100000 frames take hours; the files are written after the last.
        let child = spawn(&[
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
        kill_once_working(child, "screen", busy);
        assert_eq!(std::fs::read(&image).unwrap(), PREVIOUS, "the previous image was touched");
        assert_eq!(listing(&dir), ["fb.png"], "a stats file or a temporary was left");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_killed_run_leaves_the_previous_outputs() {
        let dir = scratch("run");
        let out = dir.join("out.json");
        std::fs::write(&out, PREVIOUS).unwrap();
        // A loop that never ends, with a budget of issues it would take hours to reach.
        let child = spawn(&[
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
        kill_once_working(child, "run", busy);
        assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS, "the previous output was touched");
        assert_eq!(listing(&dir), ["out.json"], "a temporary was left");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The worst moment: killed while it writes. The run's temporary is made a
    /// FIFO that the test reads, so the run blocks in the middle of writing its
    /// output (which is larger than the pipe holds) and is killed there. The
    /// previous file is intact and the only other file is the temporary, named
    /// as one (`.NAME.tmpPID`), as the README documents.
    #[test]
    fn a_run_killed_while_writing_leaves_the_previous_file_and_only_its_named_temporary() {
        let dir = scratch("writing");
        let out = dir.join("out.json");
        std::fs::write(&out, PREVIOUS).unwrap();
        // About 0.7 s of work (functional mode, 65536 fragments counting to 5000), then
        // about 450 KB of JSON: far more than the 64 KiB a pipe holds.
        let program = counting_program(&dir, 5000);
        let batch = plain_batch(&dir, 65536);
        let child = spawn(&[
            "run",
            program.to_str().unwrap(),
            "--batch",
            batch.to_str().unwrap(),
            "--mode",
            "functional",
            "--out",
            out.to_str().unwrap(),
        ]);
        // The temporary's name, from write_atomic; made a FIFO before the run gets there.
        let tmp_name = format!(".out.json.tmp{}", child.id());
        let tmp = dir.join(&tmp_name);
        let made = Command::new("mkfifo").arg(&tmp).status().unwrap();
        assert!(made.success(), "mkfifo {}: {made}", tmp.display());
        // Opened for reading and writing, the FIFO never blocks the run's open, and the
        // run's writes never fail while the test holds it: they block when the pipe is full.
        let fifo = std::fs::OpenOptions::new().read(true).write(true).open(&tmp).unwrap();
        let mut reader = fifo.try_clone().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut first = vec![0u8; 4096];
            let n = reader.read(&mut first).unwrap_or(0);
            first.truncate(n);
            let _ = tx.send(first);
        });
        let mut first = Vec::new();
        kill_once_working(child, "run writing its output", |_| match rx.try_recv() {
            Ok(bytes) => {
                first = bytes;
                true
            }
            Err(_) => false,
        });
        drop(fifo);
        assert!(first.starts_with(b"{\"outputs\":{\"o0\":[5001.0,"), "{:?}", String::from_utf8_lossy(&first));
        assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS, "the previous output was touched");
        assert_eq!(listing(&dir), [tmp_name.as_str(), "count5000.sasm", "frags65536.batch.json", "out.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_killed_sweep_keeps_its_whole_rows_and_resumes_to_the_uninterrupted_file() {
        let dir = scratch("sweep");
        // About 0.15 s a point (4096 fragments counting to 500, cycle mode), 16 points, one thread.
        let program = counting_program(&dir, 500);
        let batch = plain_batch(&dir, 4096);
        let (full, part) = (dir.join("full.csv"), dir.join("part.csv"));
        let sweep = |out: &Path, extra: &[&str]| -> Vec<String> {
            let mut args = vec!["sweep", program.to_str().unwrap(), "--batch", batch.to_str().unwrap()];
            args.extend(["--contexts", "1..16", "--threads", "1", "--out", out.to_str().unwrap()]);
            args.extend(extra);
            args.into_iter().map(String::from).collect()
        };
        let run = |args: &[String]| shadercore(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let (code, _, stderr) = run(&sweep(&full, &[]));
        assert_eq!(code, 0, "{stderr}");
        let expected = std::fs::read_to_string(&full).unwrap();
        let points = expected.lines().count() - 1;
        assert_eq!(points, 16);

        // Killed as soon as the first row is out: 15 points (more than a second) are left.
        let args = sweep(&part, &[]);
        let child = spawn(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let rows = |text: &str| text.matches('\n').count().saturating_sub(1);
        kill_once_working(child, "sweep", |_| rows(&std::fs::read_to_string(&part).unwrap_or_default()) >= 1);
        // What was written is the header and whole rows: the start of the full file, in order.
        let partial = std::fs::read_to_string(&part).unwrap();
        assert!(partial.ends_with('\n'), "a half-written row: {partial:?}");
        assert!(expected.starts_with(&partial), "rows the full run does not have, or out of order:\n{partial}");
        let kept = rows(&partial);
        assert!((1..points).contains(&kept), "{kept} of {points} rows after the kill");
        assert_eq!(listing(&dir), ["count500.sasm", "frags4096.batch.json", "full.csv", "part.csv"]);

        // --resume keeps those rows, runs the rest and ends with the uninterrupted file.
        let (code, stdout, stderr) = run(&sweep(&part, &["--resume"]));
        assert_eq!(code, 0, "{stderr}");
        assert!(
            stdout.contains(&format!("{points} points, {kept} kept from the earlier run, {} run", points - kept)),
            "{stdout}"
        );
        assert_eq!(std::fs::read_to_string(&part).unwrap(), expected);
        assert_eq!(
            listing(&dir),
            ["count500.sasm", "frags4096.batch.json", "full.csv", "part.csv"],
            "temporary files left behind"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
