//! The error table: every malformed input in `tests/errors/cases.txt` is run
//! through the real binary, and each case checks that the CLI exits with the
//! documented status (1 bad input, 2 usage error), prints no panic or
//! backtrace, names the file and place (or the flag) it complains about, and
//! writes no output file. The messages themselves are pinned in one snapshot.

use crate::common;
use common::shadercore;
use std::path::Path;

struct Case {
    line: usize,
    status: i32,
    place: Option<String>,
    args: Vec<String>,
}

fn cases() -> Vec<Case> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/errors/cases.txt");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_whitespace();
        let status: i32 = words.next().unwrap().parse().unwrap_or_else(|_| panic!("cases.txt:{line_no}: bad status"));
        let place = words.next().unwrap_or_else(|| panic!("cases.txt:{line_no}: no place"));
        let place = (place != "-").then(|| place.to_string());
        let args: Vec<String> = words.map(str::to_string).collect();
        assert!(!args.is_empty(), "cases.txt:{line_no}: no arguments");
        out.push(Case { line: line_no, status, place, args });
    }
    out
}

#[test]
fn error_table() {
    let cases = cases();
    assert!(cases.len() >= 40, "the table has {} cases, fewer than 40", cases.len());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut rendered = Vec::new();
    let mut problems = Vec::new();
    for case in &cases {
        let args: Vec<&str> = case.args.iter().map(String::as_str).collect();
        let (status, stdout, stderr) = shadercore(&args);
        let at = format!("cases.txt:{} (shadercore {})", case.line, case.args.join(" "));
        if status != case.status {
            problems.push(format!("{at}: exit status {status}, expected {}\n{stderr}", case.status));
        }
        if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") || stderr.contains("stack backtrace") {
            problems.push(format!("{at}: a panic or backtrace\n{stderr}"));
        }
        if stderr.trim().is_empty() {
            problems.push(format!("{at}: no message on stderr"));
        }
        if let Some(place) = &case.place {
            if !stderr.contains(place.as_str()) {
                problems.push(format!("{at}: the message does not name '{place}'\n{stderr}"));
            }
        }
        // A failed run writes nothing.
        for (k, a) in case.args.iter().enumerate() {
            let writes =
                k > 0 && matches!(case.args[k - 1].as_str(), "--out" | "--image" | "--trace" | "--stats" | "--json");
            if writes && root.join(a).exists() {
                let _ = std::fs::remove_file(root.join(a));
                problems.push(format!("{at}: a failed run wrote {a}"));
            }
        }
        // Usage errors are clap's: pin only the first line, which names the problem.
        let shown = if case.status == 2 { stderr.lines().next().unwrap_or_default().to_string() } else { stderr };
        rendered.push(format!("$ shadercore {}\n[exit {status}]\n{}{}", case.args.join(" "), stdout, shown.trim_end()));
    }
    assert!(problems.is_empty(), "{} of {} cases fail:\n\n{}", problems.len(), cases.len(), problems.join("\n\n"));
    insta::assert_snapshot!(rendered.join("\n\n"));
}

#[test]
fn a_trace_past_its_size_limit_asks_for_a_window_of_the_subcommand_run_and_the_window_works() {
    let dir = std::env::temp_dir().join(format!("shadercore-errors-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("trace.json");
    // Every subcommand that takes --trace, on a run of more than 2000000 events.
    let program = ["tests/errors/long_loop.sasm", "--batch", "tests/errors/ok.batch.json"];
    // (trace records the union of its timeline's --cycles and the --trace-window.)
    let timeline = ["tests/errors/long_loop.sasm", "--batch", "tests/errors/ok.batch.json", "--cycles", "1000..1100"];
    let jobs: [(&str, &[&str], &str); 3] = [
        ("trace", &timeline, "`shadercore trace PROGRAM --batch BATCH --trace FILE --trace-window A..B`"),
        ("run", &program, "`shadercore run PROGRAM --batch BATCH --trace FILE --trace-window A..B`"),
        (
            "render",
            &["tests/errors/scene_long_trace.scene.json"],
            "`shadercore render SCENE --trace FILE --trace-window A..B`",
        ),
    ];
    for (command, inputs, advice) in jobs {
        let mut args: Vec<&str> = vec![command];
        args.extend(inputs);
        args.extend(["--trace", file.to_str().unwrap()]);
        let (status, _, stderr) = shadercore(&args);
        assert_eq!(status, 1, "{command}: {stderr}");
        assert!(stderr.contains("more than 2000000 events") && stderr.contains(advice), "{command}: {stderr}");
        assert!(!file.exists(), "{command}: a failed trace wrote its file");
        args.extend(["--trace-window", "1000..5000"]);
        let (status, _, stderr) = shadercore(&args);
        assert_eq!(status, 0, "{command}: {stderr}");
        let trace: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
        let events = trace["traceEvents"].as_array().unwrap();
        assert!(events.len() > 1000 && events.len() < 20_000, "{command}: {} events", events.len());
        let issues: Vec<u64> =
            events.iter().filter(|e| e["cat"] == "issue").map(|e| e["ts"].as_u64().unwrap()).collect();
        assert!(
            !issues.is_empty() && issues.iter().all(|t| (1000..5000).contains(t)),
            "{command}: issues outside the window"
        );
        std::fs::remove_file(&file).unwrap();
    }
    // A whole-run trace of a run longer than the timeline's window (this panicked: the
    // timeline indexed the issues recorded outside its window).
    let (status, stdout, stderr) = shadercore(&[
        "trace",
        "programs/latency.sasm",
        "--batch",
        "programs/latency.batch.json",
        "--cycles",
        "50..90",
        "--trace",
        file.to_str().unwrap(),
    ]);
    assert_eq!(status, 0, "{stderr}");
    assert!(stdout.contains("cycles 50..90"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}
