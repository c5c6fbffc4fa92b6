//! The fuzz targets' entry points, as ordinary library functions.
//!
//! Each function takes the fuzzer's bytes, runs one part of shadercore on
//! them and panics when an oracle property fails. `fuzz/` (a cargo-fuzz crate
//! outside the workspace, built with nightly and libFuzzer) calls them from
//! its `fuzz_target!`s; `tests/replay.rs` replays the stored corpus and the
//! regression inputs through the same functions on stable, so CI checks every
//! input the fuzzer kept without fuzzing.
//!
//! * [`asm`]: the assembler on any text (lossily decoded UTF-8).
//! * [`batch`]: the batch parser on any text, then a short run over what it built.
//! * [`scene`]: the scene parser and the screen parser on any text.
//! * [`png`]: the PNG loader on any bytes, and the 8-bit encode/decode round trip.
//! * [`pipeline`]: a valid program and batch generated from the bytes, run
//!   functionally, at the cycle level and by the scalar interpreter of
//!   `shadercore-reference` (see [`pipeline`]'s module).

mod gen;
pub mod pipeline;

pub use pipeline::pipeline;

use shadercore_core::{run_functional, RunConfig, RunError};
use shadercore_isa::{assemble, validate};
use std::path::Path;

/// A base folder with no files in it: every file a batch or scene names
/// relative to it fails to open, cleanly.
const NO_FILES: &str = "/nonexistent/shadercore-fuzz";

/// The assembler: never panics; a program it accepts validates, has one
/// source span per instruction, and its disassembly assembles to the same
/// program; a rejected text has at least one error, each naming the file,
/// and every error renders.
pub fn asm(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    match assemble("fuzz.sasm", &text) {
        Ok(a) => {
            if let Err(e) = validate(&a.program) {
                panic!("an assembled program does not validate: {e:?}\n{text}");
            }
            assert_eq!(a.source_map.instructions.len(), a.program.instructions.len());
            assert_eq!(a.source_map.lines.len(), a.program.instructions.len());
            let _ = shadercore_isa::listing::listing(&a);
            let dis = a.program.to_string();
            let again = match assemble("disassembly.sasm", &dis) {
                Ok(again) => again,
                Err(d) => panic!("the disassembly does not assemble:\n{d}\n--- disassembly\n{dis}\n--- source\n{text}"),
            };
            assert_eq!(again.program.to_string(), dis, "the disassembly does not round-trip");
            // NaN immediates never compare equal; the texts above compared them.
            if !format!("{:?}", a.program).contains("NaN") {
                assert_eq!(again.program, a.program, "assemble(disassemble(p)) != p\n{dis}");
            }
        }
        Err(d) => {
            assert!(d.error_count() > 0, "rejected without an error");
            let rendered = d.to_string();
            assert!(rendered.starts_with("fuzz.sasm:"), "{rendered}");
            let lines = text.split('\n').count();
            // line_col is linear in the text: check a few, not all.
            for diag in d.list.iter().take(8) {
                let (line, col) = d.line_col(diag.span.start);
                assert!(line >= 1 && col >= 1);
                assert!(line <= lines, "line {line} past the end:\n{rendered}");
            }
        }
    }
}

/// Whether a JSON text names a file outside the empty base folder (an
/// absolute path, a parent folder, a home folder): such inputs are skipped,
/// so that fuzzing never reads the machine's files (`/dev/zero` would never
/// end). Text that is not JSON names nothing.
fn names_outside_files(text: &str) -> bool {
    fn walk(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::String(s) => {
                Path::new(s).is_absolute() || s.contains("..") || s.starts_with('~') || s.contains('\\')
            }
            serde_json::Value::Array(a) => a.iter().any(walk),
            serde_json::Value::Object(m) => m.iter().any(|(k, v)| walk(v) || k.contains("..")),
            _ => false,
        }
    }
    serde_json::from_str::<serde_json::Value>(text).is_ok_and(|v| walk(&v))
}

/// Texels of every texture of a batch, all faces.
fn batch_texels(b: &shadercore_core::Batch) -> usize {
    b.textures.iter().flatten().map(|t| t.bytes() / 16).sum()
}

/// The batch parser: never panics; an error names the file; a batch it
/// accepts is consistent (`Batch::check`) and, when small, runs a program
/// that reads every input and samples every bound texture with every bound
/// sampler, which either succeeds or is refused with a binding error.
pub fn batch(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if names_outside_files(&text) {
        return;
    }
    let parsed = shadercore_batch::parse_batch("fuzz.batch.json", &text, Path::new(NO_FILES));
    let b = match parsed {
        Ok(b) => b,
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.batch.json:"), "{message}");
            return;
        }
    };
    if let Err(e) = b.check() {
        panic!("the parser accepted an inconsistent batch: {e}");
    }
    if b.fragments > 64 || batch_texels(&b) > 1 << 16 {
        return;
    }
    let mut src = String::new();
    for k in 0..16 {
        src.push_str(&format!("add r0, r0, v{k}\n"));
    }
    for t in 0..8 {
        for s in 0..8 {
            if b.textures[t].is_some() && b.samplers[s].is_some() {
                src.push_str(&format!("sample r4, v0, t{t}, s{s}\nsample_l r4, v0, v3, t{t}, s{s}\n"));
            }
        }
    }
    src.push_str("mov o0, r0\nmov o1, r4\n");
    let program = assemble("reads_all.sasm", &src).expect("the reading program assembles").program;
    match run_functional(&program, &b, &RunConfig::new(8).unwrap()) {
        Ok(r) => assert_eq!(r.outputs.killed.len(), b.fragments),
        Err(RunError::Binding(_)) => {}
        Err(e) => panic!("a parsed batch failed to run: {e}"),
    }
}

/// The scene and screen parsers on the same text: neither panics; an error
/// names the file; a scene either accepts has a camera of positive size and
/// meshes whose materials exist; a screen has a size within the limits,
/// triangles of existing vertices, finite positions and one value per vertex
/// for each input.
pub fn scene(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if names_outside_files(&text) {
        return;
    }
    match shadercore_scene::screen::parse_screen("fuzz.screen.json", &text, Path::new(NO_FILES)) {
        Ok(s) => {
            use shadercore_scene::screen::MAX_SIDE;
            assert!((1..=MAX_SIDE).contains(&(s.width as u64)) && (1..=MAX_SIDE).contains(&(s.height as u64)));
            assert!(s.positions.iter().flatten().all(|x| x.is_finite()));
            assert!(s.triangles.iter().flatten().all(|&i| (i as usize) < s.positions.len()));
            assert!(s.inputs.windows(2).all(|w| w[0].0 < w[1].0), "inputs not sorted and unique: {:?}", s.inputs);
            for (r, values) in &s.inputs {
                assert!(*r < shadercore_isa::INPUT_REGISTERS);
                assert_eq!(values.len(), s.positions.len());
            }
            assert_eq!(s.uniforms.fragments, 0);
        }
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.screen.json:"), "{message}");
        }
    }
    match shadercore_scene::scene::parse_scene("fuzz.scene.json", &text, Path::new(NO_FILES)) {
        Ok(s) => {
            assert!(s.camera.width >= 1 && s.camera.height >= 1);
            assert!(s.meshes.iter().all(|m| m.material < s.materials.len()));
            let _ = s.camera.view_proj();
        }
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.scene.json:"), "{message}");
        }
    }
}

/// The PNG loader: never panics; a decoded texture has a valid size and
/// texels in [0, 1]; its 8-bit quantization encodes and decodes unchanged.
pub fn png(data: &[u8]) {
    use shadercore_batch::image::{decode_png, encode_png, to_u8};
    let Ok(tex) = decode_png(data) else { return };
    let (w, h) = (tex.width(), tex.height());
    assert!((1..=shadercore_texture::MAX_TEXTURE_SIZE).contains(&w));
    assert!((1..=shadercore_texture::MAX_TEXTURE_SIZE).contains(&h));
    assert_eq!(tex.texels().len(), w as usize * h as usize);
    assert!(tex.texels().iter().flatten().all(|x| (0.0..=1.0).contains(x)), "a texel outside [0, 1]");
    let rgba: Vec<u8> = tex.texels().iter().flatten().map(|&x| to_u8(x)).collect();
    let bytes = encode_png(w, h, &rgba).expect("a decoded size encodes");
    let again = decode_png(&bytes).expect("an encoded PNG decodes");
    assert_eq!((again.width(), again.height()), (w, h));
    let back: Vec<u8> = again.texels().iter().flatten().map(|&x| to_u8(x)).collect();
    assert!(back == rgba, "8-bit texels changed through encode and decode");
}
