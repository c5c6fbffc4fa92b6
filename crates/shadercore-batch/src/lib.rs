//! shadercore's file formats: fragment batches (JSON) in; outputs and
//! statistics (JSON) and images (PNG) out. The formats are documented in the
//! project README; this crate is the only place that reads or writes files.

pub mod config;
pub mod image;
pub mod json;

use json::{At, JsonError};
use serde_json::{json, Map, Value};
use shadercore_core::{Batch, Outputs, Stats};
use shadercore_isa::{CONSTANTS, INPUT_REGISTERS, SAMPLERS, TEXTURES};
use shadercore_texture::{Filter, Sampler, Texture, Wrap, MAX_TEXTURE_SIZE};
use std::path::{Path, PathBuf};

/// The largest image a batch may describe, per side.
pub const MAX_IMAGE_SIDE: u64 = 16_384;

/// Reads a batch file; texture files are found relative to it.
pub fn load_batch(path: &Path) -> Result<Batch, JsonError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| JsonError {
        file: file.clone(),
        path: String::new(),
        message: format!("cannot read the batch: {e}"),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_batch(&file, &text, &base)
}

fn register_index(key: &str, prefix: char, count: u8) -> Option<usize> {
    let digits = key.strip_prefix(prefix)?;
    if digits.is_empty()
        || digits.len() > 2
        || !digits.bytes().all(|b| b.is_ascii_digit())
        || (digits.len() == 2 && digits.starts_with('0'))
    {
        return None;
    }
    let i: usize = digits.parse().ok()?;
    (i < count as usize).then_some(i)
}

/// Parses batch JSON. `base` is the folder texture files are relative to.
pub fn parse_batch(file: &str, text: &str, base: &Path) -> Result<Batch, JsonError> {
    let root = json::parse(file, text)?;
    let at = At::root(file);
    let top = at.object(&root, &["fragments", "width", "height", "inputs", "constants", "textures", "samplers"])?;

    let width = top.get("width").map(|v| at.field("width").uint(v, 1..=MAX_IMAGE_SIDE)).transpose()?;
    let height = top.get("height").map(|v| at.field("height").uint(v, 1..=MAX_IMAGE_SIDE)).transpose()?;
    let max = shadercore_core::batch::MAX_FRAGMENTS as u64;
    let fragments = top.get("fragments").map(|v| at.field("fragments").uint(v, 0..=max)).transpose()?;
    let (fragments, image_size) = match (fragments, width, height) {
        (f, Some(w), Some(h)) => {
            if w * h > max {
                return Err(at.err(format!("{w}x{h} is {} fragments, more than the limit of {max}", w * h)));
            }
            if let Some(f) = f {
                if f != w * h {
                    return Err(at.field("fragments").err(format!("{f} fragments, but width x height is {}", w * h)));
                }
            }
            ((w * h) as usize, Some((w as u32, h as u32)))
        }
        (_, Some(_), None) => return Err(at.field("height").err("missing: \"width\" needs \"height\"")),
        (_, None, Some(_)) => return Err(at.field("width").err("missing: \"height\" needs \"width\"")),
        (Some(f), None, None) => (f as usize, None),
        (None, None, None) => return Err(at.err("missing \"fragments\" (or \"width\" and \"height\")")),
    };

    let mut batch = Batch::new(fragments);
    batch.image_size = image_size;

    if let Some(v) = top.get("inputs") {
        let at = at.field("inputs");
        let Value::Object(map) = v else {
            return Err(at.expected("an object of input registers", v));
        };
        for (key, column) in map {
            let Some(i) = register_index(key, 'v', INPUT_REGISTERS) else {
                return Err(at.field(key).err("unknown register: inputs are v0..v15"));
            };
            batch.inputs[i] = Some(at.field(key).f32_array(column, Some(fragments))?);
        }
    }
    if let Some(v) = top.get("constants") {
        let at = at.field("constants");
        let map = at.object(v, &["cb0"])?;
        if let Some(cb0) = map.get("cb0") {
            let at = at.field("cb0");
            let values = at.f32_array(cb0, None)?;
            if values.len() > CONSTANTS as usize {
                return Err(at.err(format!("{} constants, but cb0 holds {CONSTANTS}", values.len())));
            }
            batch.constants = values;
        }
    }
    if let Some(v) = top.get("textures") {
        let at = at.field("textures");
        let Value::Object(map) = v else {
            return Err(at.expected("an object of textures", v));
        };
        for (key, tex) in map {
            let Some(i) = register_index(key, 't', TEXTURES) else {
                return Err(at.field(key).err("unknown texture: textures are t0..t7"));
            };
            batch.textures[i] = Some(parse_texture(&at.field(key), tex, base)?);
        }
    }
    if let Some(v) = top.get("samplers") {
        let at = at.field("samplers");
        let Value::Object(map) = v else {
            return Err(at.expected("an object of samplers", v));
        };
        for (key, s) in map {
            let Some(i) = register_index(key, 's', SAMPLERS) else {
                return Err(at.field(key).err("unknown sampler: samplers are s0..s7"));
            };
            batch.samplers[i] = Some(parse_sampler(&at.field(key), s)?);
        }
    }
    Ok(batch)
}

fn parse_texture(at: &At, v: &Value, base: &Path) -> Result<Texture, JsonError> {
    let map = at.object(v, &["width", "height", "texels", "file"])?;
    if let Some(f) = map.get("file") {
        if map.len() > 1 {
            return Err(at.err("a texture is either {\"file\"} or {\"width\", \"height\", \"texels\"}, not both"));
        }
        let name = at.field("file").string(f, &[])?;
        let path: PathBuf = base.join(name);
        let bytes =
            std::fs::read(&path).map_err(|e| at.field("file").err(format!("cannot read '{}': {e}", path.display())))?;
        return image::decode_png(&bytes).map_err(|e| at.field("file").err(format!("'{}': {e}", path.display())));
    }
    let side = 1..=MAX_TEXTURE_SIZE as u64;
    let w = at
        .field("width")
        .uint(map.get("width").ok_or_else(|| at.err("missing \"width\" (or give \"file\")"))?, side.clone())?;
    let h = at.field("height").uint(map.get("height").ok_or_else(|| at.err("missing \"height\""))?, side)?;
    let texels_at = at.field("texels");
    let texels_v = map.get("texels").ok_or_else(|| at.err("missing \"texels\""))?;
    let list = texels_at.array(texels_v)?;
    if list.len() as u64 != w * h {
        return Err(texels_at.err(format!("expected {} texels ({w}x{h}), found {}", w * h, list.len())));
    }
    let mut texels = Vec::with_capacity(list.len());
    for (i, t) in list.iter().enumerate() {
        let c = texels_at.index(i).f32_array(t, Some(4)).map_err(|mut e| {
            if e.message.starts_with("expected 4 numbers") {
                e.message = format!("expected [r, g, b, a], {}", e.message);
            }
            e
        })?;
        texels.push([c[0], c[1], c[2], c[3]]);
    }
    Texture::new(w as u32, h as u32, texels).map_err(|e| at.err(e.to_string()))
}

fn parse_sampler(at: &At, v: &Value) -> Result<Sampler, JsonError> {
    let map = at.object(v, &["filter", "wrap"])?;
    let mut s = Sampler::default();
    if let Some(f) = map.get("filter") {
        s.filter = match at.field("filter").string(f, &["nearest", "bilinear"])? {
            "nearest" => Filter::Nearest,
            _ => Filter::Bilinear,
        };
    }
    if let Some(w) = map.get("wrap") {
        s.wrap = match at.field("wrap").string(w, &["repeat", "clamp"])? {
            "repeat" => Wrap::Repeat,
            _ => Wrap::Clamp,
        };
    }
    Ok(s)
}

/// A value in output JSON: a number, or "nan" / "inf" / "-inf", which JSON cannot hold.
pub fn json_f32(x: f32) -> Value {
    if x.is_nan() {
        json!("nan")
    } else if x.is_infinite() {
        json!(if x > 0.0 { "inf" } else { "-inf" })
    } else {
        json!(x)
    }
}

/// The output document: `{ "outputs": { "o0": [...] }, "stats": {...} }`;
/// a killed fragment's outputs are `null`.
pub fn output_json(outputs: &Outputs, stats: &Stats, cycle: Option<&shadercore_core::CycleStats>) -> Value {
    let mut map = Map::new();
    for (k, &o) in outputs.registers.iter().enumerate() {
        let column: Vec<Value> = outputs.values[k]
            .iter()
            .zip(&outputs.killed)
            .map(|(&x, &dead)| if dead { Value::Null } else { json_f32(x) })
            .collect();
        map.insert(format!("o{o}"), Value::Array(column));
    }
    let mut stats_value = json!(stats);
    if let (Some(c), Value::Object(obj)) = (cycle, &mut stats_value) {
        // Cycle mode adds its keys beside the exact counts.
        obj.insert("mode".into(), json!("cycle"));
        if let Value::Object(extra) = json!(c) {
            obj.extend(extra);
        }
    } else if let Value::Object(obj) = &mut stats_value {
        obj.insert("mode".into(), json!("functional"));
    }
    json!({ "outputs": map, "stats": stats_value })
}

/// o0..o3 as RGBA8 pixels (clamped, rounded); an unwritten channel is 0, alpha 1;
/// a killed fragment is transparent black.
pub fn outputs_rgba8(outputs: &Outputs) -> Vec<u8> {
    let n = outputs.killed.len();
    let mut rgba = vec![0u8; n * 4];
    let channels: Vec<Option<&[f32]>> = (0..4).map(|o| outputs.register(o)).collect();
    for f in 0..n {
        if outputs.killed[f] {
            continue;
        }
        for (c, channel) in channels.iter().enumerate() {
            rgba[f * 4 + c] = match channel {
                Some(values) => image::to_u8(values[f]),
                None if c == 3 => 255,
                None => 0,
            };
        }
    }
    rgba
}

/// Writes `bytes` to `path` through a temporary file in the same folder and
/// a rename, so a failed or interrupted run never leaves a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
