//! `shadercore screen`: the streaming rasterizer, end to end through the CLI.
//!
//! - The framebuffer and the counts do not depend on the lane count (8..64),
//!   the thread count or the mode (functional or cycle).
//! - Coverage follows the top-left rule: triangles that tile the screen
//!   cover every pixel exactly once, whatever their shared edges.
//! - Inputs are the planes through the vertices, sampled at pixel centres
//!   (checked against the closed form).
//! - A malformed screen file names the file, the JSON path, what was found
//!   and what was expected.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shadercore"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shadercore-screen-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `screen` and returns (PNG bytes, the "stats" object, stdout).
fn screen(program: &Path, screen: &Path, args: &[&str], dir: &Path, tag: &str) -> (Vec<u8>, serde_json::Value) {
    let (png, stats) = (dir.join(format!("{tag}.png")), dir.join(format!("{tag}.json")));
    let out = bin()
        .arg("screen")
        .arg(program)
        .arg(screen)
        .args(args)
        .arg("--image")
        .arg(&png)
        .arg("--stats")
        .arg(&stats)
        .output()
        .unwrap();
    assert!(out.status.success(), "{tag}: {}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    (std::fs::read(&png).unwrap(), doc["stats"].clone())
}

fn decode(png: &[u8]) -> (u32, u32, Vec<u8>) {
    let tex = shadercore_batch::image::decode_png(png).expect("a PNG");
    let rgba = tex.texels().iter().flat_map(|t| t.map(|c| (c * 255.0).round() as u8)).collect();
    (tex.width(), tex.height(), rgba)
}

/// A screen file of `triangles` over `positions`, with v0 = x and v1 = y in NDC.
fn write_screen(path: &Path, width: u32, height: u32, positions: &[[f32; 2]], triangles: &[[u32; 3]]) {
    let v0: Vec<f32> = positions.iter().map(|p| p[0]).collect();
    let v1: Vec<f32> = positions.iter().map(|p| p[1]).collect();
    let doc = serde_json::json!({
        "width": width, "height": height, "positions": positions, "triangles": triangles,
        "inputs": { "v0": v0, "v1": v1 },
    });
    std::fs::write(path, serde_json::to_string(&doc).unwrap()).unwrap();
}

const SHOW_XY: &str = "<show_xy>:\n.in v0..v1 xy\n.out o0..o3 color\nmadd o0, v0, l(0.5), l(0.5)\nmadd o1, v1, l(0.5), l(0.5)\nmov o2, l(0.25)\nmov o3, l(1.0)\n";

#[test]
fn same_framebuffer_and_counts_at_every_lane_count_thread_count_and_mode() {
    let dir = scratch("invariance");
    for shader in ["blinn_phong_spot", "branchy_heavy_pixel", "diffuse_tex"] {
        // The peer's screens at 1024x1024 take a while in debug builds: use a 96x80 copy.
        let full: serde_json::Value =
            serde_json::from_slice(&std::fs::read(root().join(format!("programs/peer/{shader}.screen.json"))).unwrap())
                .unwrap();
        let mut small = full.clone();
        small["width"] = 96.into();
        small["height"] = 80.into();
        if let Some(t) = small.get_mut("textures") {
            // Texture paths are relative to the screen file: make them absolute.
            for (_, v) in t.as_object_mut().unwrap() {
                if let Some(p) = v["file"].as_str() {
                    v["file"] = root().join("programs/peer").join(p).display().to_string().into();
                }
            }
        }
        let path = dir.join(format!("{shader}.screen.json"));
        std::fs::write(&path, serde_json::to_string(&small).unwrap()).unwrap();
        let program = root().join(format!("programs/peer/{shader}.sasm"));
        let (png0, stats0) =
            screen(&program, &path, &["--mode", "functional", "--lanes", "64", "--threads", "1"], &dir, "ref");
        let (w, h, px) = decode(&png0);
        assert_eq!((w, h), (96, 80));
        assert!(px.chunks(4).all(|p| p[3] == 255), "{shader}: a pixel was not shaded");
        assert_eq!(stats0["fragments"], 96 * 80);
        for lanes in ["8", "13", "16", "24", "32", "64"] {
            let mut at_lanes: Option<serde_json::Value> = None;
            for (mode, threads) in [("functional", "1"), ("functional", "2"), ("cycle", "1")] {
                let tag = format!("{shader}-{lanes}-{mode}-{threads}");
                let (png, stats) =
                    screen(&program, &path, &["--mode", mode, "--lanes", lanes, "--threads", threads], &dir, &tag);
                assert!(png == png0, "{tag}: framebuffer differs");
                // Counts depend on W, never on threads or mode.
                assert_eq!(stats["fragments"], stats0["fragments"], "{tag}");
                match &at_lanes {
                    None => at_lanes = Some(stats),
                    Some(first) => assert_eq!(&stats, first, "{tag}: counts differ from functional on one thread"),
                }
            }
            if lanes == "64" {
                assert_eq!(at_lanes.as_ref(), Some(&stats0));
            }
        }
    }
}

/// Warm-up frames are rendered but not timed: the framebuffer and the
/// counts are those of a single frame, and the timing says how many there were.
#[test]
fn warm_up_frames_change_nothing_but_the_timing() {
    let dir = scratch("warmup");
    let program = dir.join("show_xy.sasm");
    std::fs::write(&program, SHOW_XY).unwrap();
    let path = dir.join("tri.screen.json");
    write_screen(&path, 33, 21, &[[-1.0, -1.0], [1.0, -1.0], [-0.5, 1.0]], &[[0, 1, 2]]);
    let (png1, stats1) = screen(&program, &path, &["--mode", "functional", "--threads", "2"], &dir, "one");
    let (png3, stats3) = screen(
        &program,
        &path,
        &["--mode", "functional", "--threads", "2", "--frames", "3", "--warmup", "2"],
        &dir,
        "three",
    );
    assert!(png1 == png3, "the framebuffer differs after warm-up frames and a reused framebuffer");
    assert_eq!(stats1, stats3, "counts are per frame");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("three.json")).unwrap()).unwrap();
    assert_eq!(doc["timing"]["frames"], 3);
    assert_eq!(doc["timing"]["warmup_frames"], 2);
}

/// Inputs are bit-identical whatever block a pixel falls in: scaled by 2^20
/// before `fract`, a last-bit difference in an input would show.
#[test]
fn inputs_are_bit_identical_at_every_lane_count() {
    let dir = scratch("bits");
    let program = dir.join("amplify.sasm");
    std::fs::write(
        &program,
        "<amplify>:\n.in v0..v1 xy\n.out o0..o3 color\nmul r0, v0, l(1048576.0)\nfract o0, r0\nmul r1, v1, l(1048576.0)\nfract o1, r1\nmov o2, l(0.0)\nmov o3, l(1.0)\n",
    )
    .unwrap();
    let path = dir.join("tri.screen.json");
    write_screen(&path, 203, 117, &[[-0.93, -1.0], [1.0, -0.41], [0.17, 0.99]], &[[0, 1, 2]]);
    let (reference, _) = screen(&program, &path, &["--mode", "functional", "--lanes", "64"], &dir, "64");
    for lanes in ["8", "13", "16", "24", "32"] {
        let (png, _) = screen(&program, &path, &["--mode", "functional", "--lanes", lanes], &dir, lanes);
        assert!(png == reference, "lanes {lanes}: an input differs from the 64-lane run");
    }
}

#[test]
fn triangles_that_tile_the_screen_cover_every_pixel_once() {
    let dir = scratch("tiling");
    let program = dir.join("show_xy.sasm");
    std::fs::write(&program, SHOW_XY).unwrap();
    // A fan around an off-centre point, plus shared edges exactly through
    // pixel centres and corners, on an odd-sized screen.
    let cases: Vec<(u32, u32, Vec<[f32; 2]>)> = vec![
        (37, 29, vec![[0.123, -0.377]]),
        (64, 64, vec![[0.0, 0.0]]),
        (50, 30, vec![[1.0 / 50.0, 1.0 / 30.0]]),
        (17, 61, vec![[-0.9, 0.95]]),
    ];
    for (k, (w, h, centre)) in cases.into_iter().enumerate() {
        let mut positions = vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [0.0, -1.0], [1.0, 0.3]];
        positions.push(centre[0]);
        // The border as a loop 0 4 1 5 2 3, and a fan from the centre (6).
        let ring = [0u32, 4, 1, 5, 2, 3];
        let triangles: Vec<[u32; 3]> = (0..ring.len()).map(|i| [6, ring[i], ring[(i + 1) % ring.len()]]).collect();
        let path = dir.join(format!("fan{k}.screen.json"));
        write_screen(&path, w, h, &positions, &triangles);
        let (png, stats) =
            screen(&program, &path, &["--mode", "functional", "--lanes", "16"], &dir, &format!("fan{k}"));
        let (_, _, px) = decode(&png);
        let missed = px.chunks(4).filter(|p| p[3] != 255).count();
        assert_eq!(missed, 0, "case {k}: {missed} pixels not covered");
        // Every pixel covered, and no more fragments than pixels: each exactly once.
        assert_eq!(stats["fragments"], (w * h) as u64, "case {k}: some pixel was covered twice");
    }
}

#[test]
fn inputs_are_the_vertex_planes_at_pixel_centres() {
    let dir = scratch("planes");
    let program = dir.join("show_xy.sasm");
    std::fs::write(&program, SHOW_XY).unwrap();
    let (w, h) = (40u32, 24u32);
    let path = dir.join("quad.screen.json");
    write_screen(&path, w, h, &[[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]], &[[0, 1, 2], [0, 2, 3]]);
    let (png, _) = screen(&program, &path, &["--mode", "functional", "--lanes", "32"], &dir, "quad");
    let (_, _, px) = decode(&png);
    for row in 0..h {
        for x in 0..w {
            // NDC at the pixel centre; image rows run top down (GL's y up).
            let nx = (x as f64 + 0.5) / w as f64 * 2.0 - 1.0;
            let ny = 1.0 - (row as f64 + 0.5) / h as f64 * 2.0;
            let want = [(nx * 0.5 + 0.5) * 255.0, (ny * 0.5 + 0.5) * 255.0];
            let at = ((row * w + x) * 4) as usize;
            for c in 0..2 {
                let d = (px[at + c] as f64 - want[c]).abs();
                assert!(d <= 0.5 + 1e-3, "pixel ({x}, {row}) channel {c}: {} against {:.3}", px[at + c], want[c]);
            }
        }
    }
}

#[test]
fn malformed_screen_files_name_the_place() {
    let dir = scratch("errors");
    let program = dir.join("show_xy.sasm");
    std::fs::write(&program, SHOW_XY).unwrap();
    let cases = [
        (r#"{"height": 4, "positions": [], "triangles": []}"#, "missing \"width\""),
        (r#"{"width": 4, "height": 4, "positions": [[0, 0]], "triangles": [[0, 0, 7]]}"#, "triangles[0][2]"),
        (r#"{"width": 4, "height": 4, "positions": [[0, 0], [1, 0]], "triangles": [[0, 1]]}"#, "3 vertex indices"),
        (
            r#"{"width": 4, "height": 4, "positions": [[0, 0]], "triangles": [], "inputs": {"v99": [1]}}"#,
            "unknown register",
        ),
        (r#"{"width": 100000, "height": 100000, "positions": [], "triangles": []}"#, "width"),
        (r#"{"width": 4, "height": 4, "positions": [[0, "a"]], "triangles": []}"#, "positions[0][1]"),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{k}.screen.json"));
        std::fs::write(&path, text).unwrap();
        let png = dir.join(format!("bad{k}.png"));
        let out = bin().arg("screen").arg(&program).arg(&path).arg("--image").arg(&png).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "case {k}: {err}");
        assert!(err.contains(&format!("bad{k}.screen.json")), "case {k} does not name the file: {err}");
        assert!(err.contains(want), "case {k}: expected {want:?} in {err}");
        assert!(!err.contains("panicked"), "case {k}: {err}");
        assert!(!png.exists(), "case {k}: an image was written");
    }
}

/// `render --threads`: the scene's image and statistics do not depend on the
/// thread count (functional mode shades a draw's groups on all threads).
#[test]
fn render_is_identical_on_one_and_two_threads() {
    let dir = scratch("render-threads");
    let scene = root().join("programs/scenes/multi_light.scene.json");
    let mut outputs = Vec::new();
    for threads in ["1", "2", "3"] {
        let (png, stats) = (dir.join(format!("{threads}.png")), dir.join(format!("{threads}.json")));
        let out = bin()
            .args(["render"])
            .arg(&scene)
            .args(["--mode", "functional", "--lanes", "16", "--threads", threads, "--image"])
            .arg(&png)
            .arg("--stats")
            .arg(&stats)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        outputs.push((std::fs::read(&png).unwrap(), std::fs::read(&stats).unwrap()));
    }
    assert!(outputs.windows(2).all(|w| w[0] == w[1]), "render output depends on --threads");
}

/// Two full-screen quads drawn in order: the first one's fragments loop for a
/// long time, the second one's finish at once. In cycle mode the second
/// quad's groups finish first, yet the later quad must win every pixel, as
/// in functional mode (raster output keeps draw order).
#[test]
fn later_triangles_win_overlapping_pixels_in_cycle_mode_too() {
    let dir = scratch("draw-order");
    let program = dir.join("slow_then_fast.sasm");
    std::fs::write(
        &program,
        ".in v2 slow\n.out o0..o3 color\nmov r0, l(0.0)\nif v2\nloop\nadd r0, r0, l(1.0)\nsge r1, r0, l(40.0)\nbreakc r1\nendloop\nendif\nmov o0, v2\nmov o1, l(0.0)\nmov o2, l(1.0)\nmov o3, l(1.0)\n",
    )
    .unwrap();
    let corners = [[-1.0f32, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
    let positions: Vec<[f32; 2]> = corners.iter().chain(&corners).copied().collect();
    let doc = serde_json::json!({
        "width": 32, "height": 16, "positions": positions,
        "triangles": [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
        "inputs": { "v2": [1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0] },
    });
    let path = dir.join("two_quads.screen.json");
    std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
    let (functional, _) = screen(&program, &path, &["--mode", "functional", "--lanes", "8"], &dir, "functional");
    let (_, _, rgba) = decode(&functional);
    assert!(rgba.chunks(4).all(|p| p == [0, 0, 255, 255]), "the second quad covers every pixel");
    for contexts in ["2", "8", "16"] {
        let tag = format!("cycle{contexts}");
        let (cycle, _) =
            screen(&program, &path, &["--mode", "cycle", "--lanes", "8", "--contexts", contexts], &dir, &tag);
        assert_eq!(decode(&cycle).2, rgba, "cycle mode with {contexts} contexts");
    }
}
