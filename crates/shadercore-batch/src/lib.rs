//! shadercore's file formats: fragment batches (JSON) in; outputs and
//! statistics (JSON) and images (PNG) out. The formats are documented in the
//! project README; this crate is the only place that reads or writes files.

pub mod config;
pub mod image;
pub mod json;
pub mod npy;

use json::{At, JsonError};
use serde_json::{json, Map, Value};
use shadercore_core::{Batch, Outputs, Stats};
use shadercore_isa::{CONSTANTS, INPUT_REGISTERS, SAMPLERS, TEXTURES};
use shadercore_texture::procedural::Noise;
use shadercore_texture::{Compare, Filter, Image, MipMode, Sampler, Texture, Wrap, MAX_TEXTURE_SIZE};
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

/// The register `prefix`N that `key` names, N below `count` (no leading zeros).
pub(crate) fn register_index(key: &str, prefix: char, count: u8) -> Option<usize> {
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
        parse_inputs(&at, map, &mut batch, base)?;
    }
    parse_uniforms(&at, top, base, &mut batch)?;
    Ok(batch)
}

/// Parses the uniform state of `top` (its "constants", "textures" and
/// "samplers") into `batch`: the part a batch shares with other inputs that
/// carry fragments in another form (a screen file's triangles).
pub fn parse_uniforms(at: &At, top: &Map<String, Value>, base: &Path, batch: &mut Batch) -> Result<(), JsonError> {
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
    Ok(())
}

/// The input registers: inline arrays, `.npy` files, `.npz` archives (see the README's "NumPy batches").
fn parse_inputs(at: &At, map: &Map<String, Value>, batch: &mut Batch, base: &Path) -> Result<(), JsonError> {
    let fragments = batch.fragments;
    let from = if batch.image_size.is_some() { "width x height" } else { "\"fragments\"" };
    let mut files = npy::Files::new(base);
    let mut given: [Option<String>; INPUT_REGISTERS as usize] = Default::default();
    let mut assign = |at: &At, key: &str, first: usize, columns: Vec<Vec<f32>>| -> Result<(), JsonError> {
        for (j, column) in columns.into_iter().enumerate() {
            let k = first + j;
            if let Some(other) = &given[k] {
                return Err(at.err(format!("v{k} is given twice: by {other} and by {key}")));
            }
            given[k] = Some(key.to_string());
            batch.inputs[k] = Some(column);
        }
        Ok(())
    };
    for (key, v) in map {
        let at = at.field(key);
        if key == "npz" {
            let name = at.string(v, &[])?;
            for (member, first, columns) in files.npz_all(name, fragments, from).map_err(|e| at.err(e))? {
                assign(&at, &format!("{member} in {name}"), first, columns)?;
            }
            continue;
        }
        let Some((first, count)) = npy::register_key(key) else {
            return Err(at.err("unknown register: inputs are v0..v15, a range such as v0..v2, or \"npz\""));
        };
        let columns = match v {
            Value::Object(_) => {
                let obj = at.object(v, &["npy", "npz"])?;
                let expect = npy::Expect { fragments, from, columns: count, name: key };
                match (obj.get("npy"), obj.get("npz")) {
                    (Some(f), None) => {
                        let at = at.field("npy");
                        files.npy(at.string(f, &[])?, expect).map_err(|e| at.err(e))?
                    }
                    (None, Some(f)) => {
                        let at = at.field("npz");
                        files.npz_member(at.string(f, &[])?, expect).map_err(|e| at.err(e))?
                    }
                    _ => return Err(at.err("expected {\"npy\": FILE} or {\"npz\": FILE}, one of the two")),
                }
            }
            _ if count > 1 => {
                return Err(at.expected("{\"npy\": FILE} or {\"npz\": FILE} (a range comes from a 2-D array)", v))
            }
            _ => vec![at.f32_array(v, Some(fragments))?],
        };
        assign(&at, key, first, columns)?;
    }
    Ok(())
}

const TEXTURE_FIELDS: [&str; 16] = [
    "strength",
    "width",
    "height",
    "texels",
    "file",
    "depth",
    "kind",
    "cube",
    "procedural",
    "squares",
    "colors",
    "axis",
    "from",
    "to",
    "period",
    "octaves",
];

/// Parses a texture object (any form a batch accepts) at `at`; files are relative to `base`.
pub fn parse_texture_value(at: &At, v: &Value, base: &Path) -> Result<Texture, JsonError> {
    parse_texture(at, v, base)
}

/// Parses a sampler object at `at`.
pub fn parse_sampler_value(at: &At, v: &Value) -> Result<Sampler, JsonError> {
    parse_sampler(at, v)
}

fn parse_texture(at: &At, v: &Value, base: &Path) -> Result<Texture, JsonError> {
    let map = at.object(v, &[&TEXTURE_FIELDS[..], &["seed"]].concat())?;
    if let Some(cube) = map.get("cube") {
        let cat = at.field("cube");
        let faces_map = cat.object(cube, &shadercore_texture::cube::FACE_NAMES)?;
        let mut faces = Vec::with_capacity(6);
        for name in shadercore_texture::cube::FACE_NAMES {
            let face = faces_map
                .get(name)
                .ok_or_else(|| cat.err(format!("missing face \"{name}\": a cube needs +x, -x, +y, -y, +z, -z")))?;
            faces.push(parse_image(&cat.field(name), face, base)?);
        }
        let faces: [Image; 6] = faces.try_into().map_err(|_| cat.err("a cube needs six faces"))?;
        return Texture::cube(faces).map_err(|e| cat.err(e.to_string()));
    }
    if let Some(d) = map.get("depth") {
        let side = 1..=MAX_TEXTURE_SIZE as u64;
        let w = at.field("width").uint(map.get("width").ok_or_else(|| at.err("missing \"width\""))?, side.clone())?;
        let h = at.field("height").uint(map.get("height").ok_or_else(|| at.err("missing \"height\""))?, side)?;
        let values = at.field("depth").f32_array(d, Some((w * h) as usize))?;
        return Texture::depth(w as u32, h as u32, &values).map_err(|e| at.err(e.to_string()));
    }
    let image = parse_image(at, v, base)?;
    match map.get("kind") {
        None => Ok(Texture::from_image(image)),
        Some(k) => match at.field("kind").string(k, &["color", "depth"])? {
            "depth" => {
                let depths: Vec<f32> = image.texels().iter().map(|t| t[0]).collect();
                Texture::depth(image.width(), image.height(), &depths).map_err(|e| at.err(e.to_string()))
            }
            _ => Ok(Texture::from_image(image)),
        },
    }
}

fn color(at: &At, v: &Value) -> Result<[f32; 4], JsonError> {
    let c = at.f32_array(v, None)?;
    match c.len() {
        3 => Ok([c[0], c[1], c[2], 1.0]),
        4 => Ok([c[0], c[1], c[2], c[3]]),
        n => Err(at.err(format!("expected a colour [r, g, b] or [r, g, b, a], found {n} numbers"))),
    }
}

/// One image: inline texels, a PNG file, or a procedural generator.
fn parse_image(at: &At, v: &Value, base: &Path) -> Result<Image, JsonError> {
    let map = at.object(v, &[&TEXTURE_FIELDS[..], &["seed"]].concat())?;
    if let Some(f) = map.get("file") {
        for other in ["texels", "procedural", "width", "height"] {
            if map.contains_key(other) {
                return Err(at.err(format!("a texture is given by \"file\" or by \"{other}\", not both")));
            }
        }
        let name = at.field("file").string(f, &[])?;
        let path: PathBuf = base.join(name);
        let bytes =
            std::fs::read(&path).map_err(|e| at.field("file").err(format!("cannot read '{}': {e}", path.display())))?;
        return image::decode_png(&bytes)
            .map(|t| t.base().clone())
            .map_err(|e| at.field("file").err(format!("'{}': {e}", path.display())));
    }
    let side = 1..=MAX_TEXTURE_SIZE as u64;
    let w = at
        .field("width")
        .uint(map.get("width").ok_or_else(|| at.err("missing \"width\" (or give \"file\")"))?, side.clone())?;
    let h = at.field("height").uint(map.get("height").ok_or_else(|| at.err("missing \"height\""))?, side)?;
    let (w, h) = (w as u32, h as u32);
    if let Some(p) = map.get("procedural") {
        let pat = at.field("procedural");
        let kind = pat.string(p, &["checker", "gradient", "value_noise", "perlin", "bumps"])?;
        let result = match kind {
            "checker" => {
                let (su, sv) = match map.get("squares") {
                    None => (8, 8),
                    Some(Value::Array(a)) if a.len() == 2 => {
                        let sat = at.field("squares");
                        (sat.index(0).uint(&a[0], 1..=4096)? as u32, sat.index(1).uint(&a[1], 1..=4096)? as u32)
                    }
                    Some(n) => {
                        let k = at.field("squares").uint(n, 1..=4096)? as u32;
                        (k, k)
                    }
                };
                let (a, b) = match map.get("colors") {
                    None => ([1.0; 4], [0.0, 0.0, 0.0, 1.0]),
                    Some(c) => {
                        let cat = at.field("colors");
                        let list = cat.array(c)?;
                        if list.len() != 2 {
                            return Err(cat.err(format!("expected two colours, found {}", list.len())));
                        }
                        (color(&cat.index(0), &list[0])?, color(&cat.index(1), &list[1])?)
                    }
                };
                shadercore_texture::procedural::checker(w, h, su, sv, a, b)
            }
            "gradient" => {
                let along_v = match map.get("axis") {
                    None => false,
                    Some(a) => at.field("axis").string(a, &["u", "v"])? == "v",
                };
                let from =
                    map.get("from").map(|c| color(&at.field("from"), c)).transpose()?.unwrap_or([0.0, 0.0, 0.0, 1.0]);
                let to = map.get("to").map(|c| color(&at.field("to"), c)).transpose()?.unwrap_or([1.0; 4]);
                shadercore_texture::procedural::gradient(w, h, along_v, from, to)
            }
            "bumps" => {
                let period = map.get("period").map(|p| at.field("period").uint(p, 1..=4096)).transpose()?.unwrap_or(8);
                let strength = map.get("strength").map(|p| at.field("strength").f32(p)).transpose()?.unwrap_or(0.5);
                shadercore_texture::procedural::bumps(w, h, period as u32, strength)
            }
            _ => {
                let period = map.get("period").map(|p| at.field("period").uint(p, 1..=4096)).transpose()?.unwrap_or(8);
                let octaves = map.get("octaves").map(|p| at.field("octaves").uint(p, 1..=16)).transpose()?.unwrap_or(4);
                let seed =
                    map.get("seed").map(|p| at.field("seed").uint(p, 0..=u32::MAX as u64)).transpose()?.unwrap_or(1);
                let kind = if kind == "perlin" { Noise::Perlin } else { Noise::Value };
                shadercore_texture::procedural::noise(w, h, kind, period as u32, octaves as u32, seed as u32)
            }
        };
        return result.map_err(|e| at.err(e.to_string()));
    }
    let texels_at = at.field("texels");
    let texels_v = map
        .get("texels")
        .ok_or_else(|| at.err("missing \"texels\" (or \"file\", \"procedural\", \"depth\", \"cube\")"))?;
    let list = texels_at.array(texels_v)?;
    if list.len() as u64 != w as u64 * h as u64 {
        return Err(texels_at.err(format!("expected {} texels ({w}x{h}), found {}", w as u64 * h as u64, list.len())));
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
    Image::new(w, h, texels).map_err(|e| at.err(e.to_string()))
}

const SAMPLER_FIELDS: [&str; 10] =
    ["filter", "mag", "min", "mip", "wrap", "wrap_u", "wrap_v", "lod_bias", "min_lod", "max_lod"];

fn parse_sampler(at: &At, v: &Value) -> Result<Sampler, JsonError> {
    let map = at.object(v, &[&SAMPLER_FIELDS[..], &["compare"]].concat())?;
    let mut s = Sampler::default();
    let filter = |key: &str, v: &Value| -> Result<Filter, JsonError> {
        Ok(match at.field(key).string(v, &["nearest", "bilinear"])? {
            "nearest" => Filter::Nearest,
            _ => Filter::Bilinear,
        })
    };
    if let Some(f) = map.get("filter") {
        // The shorthand sets all three; "mag", "min" and "mip" refine it.
        (s.mag, s.min, s.mip) = match at.field("filter").string(f, &["nearest", "bilinear", "trilinear"])? {
            "nearest" => (Filter::Nearest, Filter::Nearest, MipMode::None),
            "bilinear" => (Filter::Bilinear, Filter::Bilinear, MipMode::None),
            _ => (Filter::Bilinear, Filter::Bilinear, MipMode::Linear),
        };
    }
    if let Some(f) = map.get("mag") {
        s.mag = filter("mag", f)?;
    }
    if let Some(f) = map.get("min") {
        s.min = filter("min", f)?;
    }
    if let Some(m) = map.get("mip") {
        s.mip = match at.field("mip").string(m, &["none", "nearest", "linear"])? {
            "none" => MipMode::None,
            "nearest" => MipMode::Nearest,
            _ => MipMode::Linear,
        };
    }
    let wrap = |key: &str, v: &Value| -> Result<Wrap, JsonError> {
        Ok(match at.field(key).string(v, &["repeat", "clamp", "mirror"])? {
            "repeat" => Wrap::Repeat,
            "clamp" => Wrap::Clamp,
            _ => Wrap::Mirror,
        })
    };
    if let Some(w) = map.get("wrap") {
        s.wrap_u = wrap("wrap", w)?;
        s.wrap_v = s.wrap_u;
    }
    if let Some(w) = map.get("wrap_u") {
        s.wrap_u = wrap("wrap_u", w)?;
    }
    if let Some(w) = map.get("wrap_v") {
        s.wrap_v = wrap("wrap_v", w)?;
    }
    let lod = |key: &str| -> Result<Option<f32>, JsonError> {
        map.get(key)
            .map(|v| {
                let x = at.field(key).f32(v)?;
                if x.is_nan() || x.abs() > 1000.0 {
                    return Err(at.field(key).err(format!("expected a level of detail in -1000..=1000, found {x}")));
                }
                Ok(x)
            })
            .transpose()
    };
    if let Some(b) = lod("lod_bias")? {
        s.lod_bias = b;
    }
    if let Some(b) = lod("min_lod")? {
        s.min_lod = b;
    }
    if let Some(b) = lod("max_lod")? {
        s.max_lod = b;
    }
    if s.min_lod > s.max_lod {
        return Err(at.err(format!("min_lod {} is above max_lod {}", s.min_lod, s.max_lod)));
    }
    if let Some(c) = map.get("compare") {
        let names: Vec<&str> = Compare::NAMES.iter().map(|(n, _)| *n).collect();
        let name = at.field("compare").string(c, &names)?;
        s.compare = Compare::NAMES.iter().find(|(n, _)| *n == name).map(|(_, c)| *c);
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
