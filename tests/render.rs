//! `shadercore render` end to end: the files it writes, and the messages for
//! malformed scenes (snapshots).

use std::process::Command;

fn shadercore(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_shadercore"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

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
