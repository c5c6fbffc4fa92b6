//! The Mesa peer benchmark's shaders (issue 7, `programs/peer/`): each program,
//! run by the CLI over a 128×128 image batch of bench.c's attributes, matches
//! the independent f64 reference (`shadercore_reference::peer`, bench.c's
//! `ref_pixel`) within 1/255 on every pixel and channel; and the shipped
//! screen files and texture hold bench.c's uniforms and texels.

use crate::common;

use common::shadercore;
use serde_json::{json, Value};
use shadercore_reference::peer::{self, Shader};
use std::path::{Path, PathBuf};

const N: u32 = 128;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn screen(shader: Shader) -> Value {
    let path = root().join(format!("programs/peer/{}.screen.json", shader.name()));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An image batch of bench.c's attributes at the pixel centres of an N×N
/// framebuffer (rows top first, so image row r is GL row N-1-r), with the
/// uniforms bench.c sets for that size and the screen file's texture and sampler.
fn image_batch(shader: Shader, dir: &Path) -> PathBuf {
    let mut batch = json!({ "width": N, "height": N, "inputs": {} });
    for (k, values) in peer::attribute_columns(N, N).into_iter().enumerate() {
        batch["inputs"][format!("v{k}")] = json!(values);
    }
    let cb0 = shader.constants(N, N);
    if !cb0.is_empty() {
        batch["constants"] = json!({ "cb0": cb0 });
    }
    let s = screen(shader);
    if let Some(t) = s.get("textures") {
        let mut t = t.clone();
        for (_, tex) in t.as_object_mut().expect("textures is an object").iter_mut() {
            let file = tex["file"].as_str().expect("a texture file");
            tex["file"] = json!(root().join("programs/peer").join(file).to_string_lossy());
        }
        batch["textures"] = t;
    }
    if let Some(smp) = s.get("samplers") {
        batch["samplers"] = smp.clone();
    }
    let path = dir.join(format!("{}.batch.json", shader.name()));
    std::fs::write(&path, serde_json::to_string(&batch).expect("json")).expect("write the batch");
    path
}

/// Decodes an RGBA8 PNG to bytes.
fn png_rgba8(path: &Path) -> (u32, u32, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let tex = shadercore_batch::image::decode_png(&bytes).expect("a PNG");
    let rgba = tex.texels().iter().flat_map(|t| t.map(|c| (c * 255.0).round() as u8)).collect();
    (tex.width(), tex.height(), rgba)
}

/// The largest |ours - reference| in 1/255 steps over every pixel's r, g, b.
fn max_diff(shader: Shader, rgba: &[u8], width: u32, height: u32) -> (u8, (u32, u32)) {
    let mut worst = (0u8, (0, 0));
    for r in 0..height {
        for px in 0..width {
            let want = peer::ref_pixel(shader, px, height - 1 - r, width, height);
            let at = 4 * (r * width + px) as usize;
            for c in 0..3 {
                let d = rgba[at + c].abs_diff(peer::to_u8(want[c]));
                if d > worst.0 {
                    worst = (d, (px, r));
                }
            }
        }
    }
    worst
}

#[test]
fn every_peer_shader_matches_the_reference_within_one_step() {
    let dir = std::env::temp_dir().join(format!("shadercore-peer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut failures = Vec::new();
    for shader in Shader::ALL {
        let batch = image_batch(shader, &dir);
        let out = dir.join(format!("{}.png", shader.name()));
        let program = format!("programs/peer/{}.sasm", shader.name());
        let (code, _, err) = shadercore(&[
            "run",
            &program,
            "--batch",
            batch.to_str().expect("utf-8"),
            "--mode",
            "functional",
            "--image",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(code, 0, "{program}: {err}");
        let (w, h, rgba) = png_rgba8(&out);
        assert_eq!((w, h), (N, N));
        let (d, (px, row)) = max_diff(shader, &rgba, w, h);
        println!("{}: max |diff| = {d}/255 (at column {px}, row {row})", shader.name());
        if d > 1 {
            failures.push(format!("{}: {d}/255 at column {px}, row {row}", shader.name()));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(failures.is_empty(), "more than 1/255 from the reference: {failures:?}");
}

/// The screen files' uniforms are bench.c's for 1024×1024, bit for bit in f32,
/// and their vertices carry bench.c's attributes at the four corners.
#[test]
fn screen_files_hold_the_peer_uniforms_and_attributes() {
    for shader in Shader::ALL {
        let s = screen(shader);
        let got: Vec<f32> = s
            .pointer("/constants/cb0")
            .and_then(Value::as_array)
            .map(|a| a.iter().map(|v| v.as_f64().expect("a number") as f32).collect())
            .unwrap_or_default();
        assert_eq!(got, shader.constants(1024, 1024), "{}: cb0", shader.name());
        assert_eq!((s["width"].as_u64(), s["height"].as_u64()), (Some(1024), Some(1024)));
        let positions = s["positions"].as_array().expect("positions");
        for (i, p) in positions.iter().enumerate() {
            let (x, y) = (p[0].as_f64().expect("x"), p[1].as_f64().expect("y"));
            let (w, n, uv) = peer::attributes(x, y, 1024, 1024);
            for (k, a) in [w.x, w.y, w.z, n.x, n.y, n.z, uv[0], uv[1]].into_iter().enumerate() {
                let v = s["inputs"][format!("v{k}")][i].as_f64().expect("an input value") as f32;
                assert_eq!(v, a as f32, "{}: v{k} of vertex {i}", shader.name());
            }
        }
    }
}

/// textures/sinusoid.png is bench.c's texture, texel for texel.
#[test]
fn the_texture_is_bench_c_s() {
    let (w, h, rgba) = png_rgba8(&root().join("programs/peer/textures/sinusoid.png"));
    assert_eq!((w, h), (peer::TEX_SIZE, peer::TEX_SIZE));
    assert!(rgba == peer::texture_rgba8(), "sinusoid.png differs from bench.c's make_texture()");
}

/// The same check at bench.c's 1024×1024 in process (the core's functional
/// run on an in-memory image batch, 64 lanes), for every pixel: slow in debug
/// builds, so `cargo test --release --test integration peer:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn full_size_matches_the_reference_within_one_step() {
    use shadercore_core::{run_kernel, Batch, Kernel, RunConfig};
    const S: u32 = 1024;
    let mut failures = Vec::new();
    for shader in Shader::ALL {
        let mut b = Batch::new((S * S) as usize);
        b.image_size = Some((S, S));
        for (k, c) in peer::attribute_columns(S, S).into_iter().enumerate() {
            b.set_input(k, c);
        }
        b.constants = shader.constants(S, S);
        if shader == Shader::DiffuseTex {
            let bytes = std::fs::read(root().join("programs/peer/textures/sinusoid.png")).expect("texture");
            b.textures[0] = Some(shadercore_batch::image::decode_png(&bytes).expect("png"));
            b.samplers[0] = Some(shadercore_texture::Sampler::trilinear(shadercore_texture::Wrap::Repeat));
        }
        let path = root().join(format!("programs/peer/{}.sasm", shader.name()));
        let text = std::fs::read_to_string(&path).expect("program");
        let program = shadercore_isa::assemble(&path.to_string_lossy(), &text).expect("assembles").program;
        let kernel = Kernel::compile(&program, &b).expect("compiles");
        let out = run_kernel(&kernel, &b, &RunConfig::new(64).expect("lanes")).expect("runs").outputs;
        let regs: Vec<&[f32]> = (0..4u8).map(|o| out.register(o).expect("o0..o3")).collect();
        let rgba: Vec<u8> = (0..(S * S) as usize)
            .flat_map(|f| regs.iter().map(move |r| shadercore_batch::image::to_u8(r[f])))
            .collect();
        let (d, (px, row)) = max_diff(shader, &rgba, S, S);
        println!("{} at {S}x{S}: max |diff| = {d}/255 (at column {px}, row {row})", shader.name());
        if d > 1 {
            failures.push(format!("{}: {d}/255", shader.name()));
        }
    }
    assert!(failures.is_empty(), "more than 1/255 from the reference: {failures:?}");
}
