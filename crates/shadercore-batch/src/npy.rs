//! NumPy columns: batch inputs from `.npy` files and `.npz` archives.
//!
//! The header is parsed by `npyz`; the data is read in one `read_exact`
//! straight into the column (float32) or into one byte buffer that a tight
//! loop converts (float64, float16, integers), never element by element
//! through a reader. The conversion rule is the JSON form's, so a batch gives
//! the same `f32`s whichever form it comes in:
//!
//! - float32 (either byte order): the values themselves;
//! - float16: exactly (every f16 is an f32);
//! - float64: rounded to the nearest f32 (ties to even); NaN and ±inf stay;
//!   a finite value beyond f32's range (about ±3.4e38) is an error, as in JSON;
//! - integers (signed or unsigned, 8 to 64 bits): to the nearest f64, then to
//!   the nearest f32, as serde_json reads a JSON integer (exact up to 2^24).
//!
//! A column is 1-D `(N,)` (or `(N, 1)`); a register range `vA..vB` is 2-D
//! `(N, B - A + 1)` in C or Fortran order. Anything else is an error that
//! names the file and what was expected.

use npyz::{DType, Endianness, NpyHeader, Order, TypeChar};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// The largest header accepted, in bytes (numpy itself refuses more than 10 000 by default).
const MAX_HEADER: usize = 1 << 16;

/// What the columns of an array must match.
#[derive(Clone, Copy, Debug)]
pub struct Expect<'a> {
    /// The batch's fragment count: the length of every column.
    pub fragments: usize,
    /// Where that count comes from, for messages: `width x height` or `"fragments"`.
    pub from: &'a str,
    /// How many registers the array holds (1, or the size of a range `vA..vB`).
    pub columns: usize,
    /// The register (or range) the array is read for, for messages: `v0`, `v0..v2`.
    pub name: &'a str,
}

/// The element types accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Elem {
    F16,
    F32,
    F64,
    Int(u8),
    Uint(u8),
}

impl Elem {
    fn size(self) -> usize {
        match self {
            Elem::F16 => 2,
            Elem::F32 => 4,
            Elem::F64 => 8,
            Elem::Int(n) | Elem::Uint(n) => n as usize,
        }
    }
}

const EXPECTED_DTYPE: &str = "expected float32 (the fast path), float64, float16 or an integer type";

/// Reads one `.npy` stream (header and data) into `expect.columns` columns.
/// `size` is the stream's length in bytes when known (a file's or a zip
/// member's), so that a short or long file is caught before any allocation.
/// Errors are messages without the file name (the caller adds it).
pub fn read_columns(r: &mut impl Read, size: Option<u64>, expect: Expect) -> Result<Vec<Vec<f32>>, String> {
    let (header, header_len) = read_header(r)?;
    let elem = element(&header)?;
    let shape = header.shape();
    let shape_text = shape_text(shape);
    let n = expect.fragments;
    let rows = match (shape, expect.columns) {
        ([rows], 1) | ([rows, 1], 1) => *rows,
        ([rows, k], c) if *k == c as u64 => *rows,
        (_, 1) => {
            return Err(format!("shape {shape_text}: expected ({n},) for one register {}", expect.name));
        }
        (_, c) => return Err(format!("shape {shape_text}: expected ({n}, {c}) for the {c} registers {}", expect.name)),
    };
    if rows != n as u64 {
        return Err(format!(
            "array {}: {rows} values per register, but the batch has {n} fragments ({})",
            expect.name, expect.from
        ));
    }
    let count = n * expect.columns;
    let bytes = count.checked_mul(elem.size()).ok_or_else(|| format!("shape {shape_text} is too large"))?;
    if let Some(size) = size {
        let have = size.saturating_sub(header_len as u64);
        if have < bytes as u64 {
            return Err(format!("truncated: shape {shape_text} needs {bytes} bytes of data, the file has {have}"));
        }
        if have > bytes as u64 {
            return Err(format!("{} bytes after the data of shape {shape_text}", have - bytes as u64));
        }
    }
    let truncated = |e: std::io::Error| format!("cannot read the data of shape {shape_text}: {e}");
    let flat: Vec<f32> = if elem == Elem::F32 {
        // The fast path: the file's bytes land in the column itself.
        let mut v = vec![0f32; count];
        r.read_exact(bytemuck::cast_slice_mut(&mut v)).map_err(truncated)?;
        if (endian(&header) == Endianness::Big) != cfg!(target_endian = "big") {
            for x in bytemuck::cast_slice_mut::<f32, u32>(&mut v) {
                *x = x.swap_bytes();
            }
        }
        v
    } else {
        let mut raw = vec![0u8; bytes];
        r.read_exact(&mut raw).map_err(truncated)?;
        convert(&raw, elem, endian(&header) == Endianness::Big).map_err(|(i, x)| {
            format!("{}: {x:e} is outside the range of f32 (about ±3.4e38)", place(i, expect, header.order()))
        })?
    };
    if size.is_none() {
        let mut probe = [0u8; 1];
        if r.read(&mut probe).map_err(truncated)? != 0 {
            return Err(format!("bytes after the data of shape {shape_text}"));
        }
    }
    Ok(split(flat, n, expect.columns, header.order()))
}

/// Where the value stored at flat index `i` is, for messages: `v0[17]`, or
/// `v0..v2[17, 1]` (row 17, the range's second register).
fn place(i: usize, expect: Expect, order: Order) -> String {
    let (n, c) = (expect.fragments.max(1), expect.columns);
    match (c, order) {
        (1, _) => format!("{}[{i}]", expect.name),
        (_, Order::C) => format!("{}[{}, {}]", expect.name, i / c, i % c),
        (_, Order::Fortran) => format!("{}[{}, {}]", expect.name, i % n, i / n),
    }
}

fn shape_text(shape: &[u64]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")),
    }
}

fn endian(h: &NpyHeader) -> Endianness {
    match h.dtype() {
        DType::Plain(ts) => ts.endianness(),
        _ => Endianness::Irrelevant,
    }
}

fn element(h: &NpyHeader) -> Result<Elem, String> {
    let ts = match h.dtype() {
        DType::Plain(ts) => ts,
        DType::Record(_) => return Err(format!("a structured (record) dtype: {EXPECTED_DTYPE}")),
        DType::Array(..) => return Err(format!("a sub-array dtype: {EXPECTED_DTYPE}")),
    };
    let size = ts.size_field();
    let elem = match (ts.type_char(), size) {
        (TypeChar::Float, 2) => Some(Elem::F16),
        (TypeChar::Float, 4) => Some(Elem::F32),
        (TypeChar::Float, 8) => Some(Elem::F64),
        (TypeChar::Int, 1 | 2 | 4 | 8) => Some(Elem::Int(size as u8)),
        (TypeChar::Uint, 1 | 2 | 4 | 8) => Some(Elem::Uint(size as u8)),
        _ => None,
    };
    let name = match (ts.type_char(), size) {
        (TypeChar::Float, _) => format!("float{}", size * 8),
        (TypeChar::Int, _) => format!("int{}", size * 8),
        (TypeChar::Uint, _) => format!("uint{}", size * 8),
        (TypeChar::Complex, _) => format!("complex{}", size * 8),
        (TypeChar::Bool, _) => "bool".into(),
        (TypeChar::Object, _) => "object (pickled)".into(),
        (TypeChar::ByteStr | TypeChar::UnicodeStr | TypeChar::RawData, _) => "a string or raw-bytes type".into(),
        (TypeChar::TimeDelta | TypeChar::DateTime, _) => "a date or time type".into(),
        _ => "an unknown type".into(),
    };
    elem.ok_or_else(|| format!("dtype '{ts}' ({name}): {EXPECTED_DTYPE}"))
}

/// Converts raw little- or big-endian elements; a finite f64 beyond f32's
/// range is `Err((index, value))`.
fn convert(raw: &[u8], elem: Elem, big: bool) -> Result<Vec<f32>, (usize, f64)> {
    macro_rules! each {
        ($t:ty, $n:expr, |$x:ident| $f:expr) => {
            raw.chunks_exact($n)
                .map(|c| {
                    let b: [u8; $n] = c.try_into().unwrap_or([0; $n]);
                    let $x = if big { <$t>::from_be_bytes(b) } else { <$t>::from_le_bytes(b) };
                    $f
                })
                .collect()
        };
    }
    Ok(match elem {
        Elem::F32 => each!(f32, 4, |x| x),
        Elem::F16 => each!(u16, 2, |x| half::f16::from_bits(x).to_f32()),
        Elem::F64 => {
            // `as` rounds to nearest (ties to even); a finite value beyond f32's
            // range is refused, as the JSON form refuses it.
            let mut bad = None;
            let v = raw
                .chunks_exact(8)
                .enumerate()
                .map(|(i, c)| {
                    let b: [u8; 8] = c.try_into().unwrap_or([0; 8]);
                    let x = if big { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) };
                    if x.is_finite() && x.abs() > f32::MAX as f64 && bad.is_none() {
                        bad = Some((i, x));
                    }
                    x as f32
                })
                .collect();
            if let Some(b) = bad {
                return Err(b);
            }
            v
        }
        Elem::Int(1) => raw.iter().map(|&b| b as i8 as f64 as f32).collect(),
        Elem::Uint(1) => raw.iter().map(|&b| b as f64 as f32).collect(),
        Elem::Int(2) => each!(i16, 2, |x| x as f64 as f32),
        Elem::Uint(2) => each!(u16, 2, |x| x as f64 as f32),
        Elem::Int(4) => each!(i32, 4, |x| x as f64 as f32),
        Elem::Uint(4) => each!(u32, 4, |x| x as f64 as f32),
        Elem::Int(_) => each!(i64, 8, |x| x as f64 as f32),
        Elem::Uint(_) => each!(u64, 8, |x| x as f64 as f32),
    })
}

/// Cuts the values, stored in `order`, into `columns` columns of `n`.
fn split(flat: Vec<f32>, n: usize, columns: usize, order: Order) -> Vec<Vec<f32>> {
    if columns == 1 {
        return vec![flat];
    }
    if n == 0 {
        return vec![Vec::new(); columns];
    }
    match order {
        Order::Fortran => flat.chunks_exact(n).map(<[f32]>::to_vec).collect(),
        Order::C => {
            let mut out: Vec<Vec<f32>> = (0..columns).map(|_| Vec::with_capacity(n)).collect();
            for row in flat.chunks_exact(columns) {
                for (col, &x) in out.iter_mut().zip(row) {
                    col.push(x);
                }
            }
            out
        }
    }
}

/// Reads the magic, the version, the header length and the header, and has
/// npyz parse them; returns the header and the bytes it took.
fn read_header(r: &mut impl Read) -> Result<(NpyHeader, usize), String> {
    let bad = |what: &str| format!("not a .npy file: {what}");
    let mut pre = [0u8; 10];
    r.read_exact(&mut pre).map_err(|_| bad("shorter than a header"))?;
    if &pre[..6] != b"\x93NUMPY" {
        return Err(bad("it does not start with \\x93NUMPY"));
    }
    let (len, pre_len) = match pre[6] {
        1 => (u16::from_le_bytes([pre[8], pre[9]]) as usize, 10),
        2 | 3 => {
            let mut more = [0u8; 2];
            r.read_exact(&mut more).map_err(|_| bad("shorter than a header"))?;
            (u32::from_le_bytes([pre[8], pre[9], more[0], more[1]]) as usize, 12)
        }
        v => return Err(bad(&format!("unknown format version {v}.{}", pre[7]))),
    };
    if len > MAX_HEADER {
        return Err(bad(&format!("a header of {len} bytes (at most {MAX_HEADER} accepted)")));
    }
    let mut bytes = Vec::with_capacity(pre_len + len);
    bytes.extend_from_slice(&pre);
    if pre_len == 12 {
        bytes.extend_from_slice(&(len as u32).to_le_bytes()[2..]);
    }
    bytes.resize(pre_len + len, 0);
    r.read_exact(&mut bytes[pre_len..]).map_err(|_| bad("the header is cut short"))?;
    check_shape(&bytes[pre_len..]).map_err(|e| bad(&e))?;
    let header = NpyHeader::from_reader(&bytes[..]).map_err(|e| bad(&format!("bad header: {e}")))?;
    Ok((header, pre_len + len))
}

/// Refuses, before npyz sees them, shapes whose element count does not fit
/// in u64 (npyz multiplies the dimensions unchecked).
fn check_shape(text: &[u8]) -> Result<(), String> {
    let Ok(text) = std::str::from_utf8(text) else {
        return Ok(());
    };
    let Some(at) = text.find("'shape'").or_else(|| text.find("\"shape\"")) else {
        return Ok(());
    };
    let rest = &text[at + 7..];
    let (Some(open), Some(close)) = (rest.find('('), rest.find(')')) else {
        return Ok(());
    };
    if close < open {
        return Ok(());
    }
    let dims: Vec<&str> = rest[open + 1..close].split(',').map(str::trim).filter(|d| !d.is_empty()).collect();
    let too_large = || format!("shape ({}) is too large", dims.join(", "));
    // The product of the nonzero dimensions bounds every partial product npyz forms.
    let mut count: u64 = 1;
    for d in &dims {
        let digits = d.trim_end_matches('L');
        if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
            let v = digits.parse::<u64>().map_err(|_| too_large())?;
            if v != 0 {
                count = count.checked_mul(v).ok_or_else(too_large)?;
            }
        }
    }
    Ok(())
}

/// One array of an archive: its name (a register or range), its first register, its columns.
pub type Member = (String, usize, Vec<Vec<f32>>);

/// The `.npy` files and `.npz` archives a batch names, relative to its folder;
/// each archive is opened once.
pub struct Files {
    base: PathBuf,
    archives: HashMap<PathBuf, zip::ZipArchive<BufReader<File>>>,
}

/// How a register key names registers: `v3` is (3, 1), `v0..v2` is (0, 3).
pub fn register_key(key: &str) -> Option<(usize, usize)> {
    let one = |k: &str| crate::register_index(k, 'v', shadercore_isa::INPUT_REGISTERS);
    match key.split_once("..") {
        None => one(key).map(|i| (i, 1)),
        Some((a, b)) => {
            let (a, b) = (one(a)?, one(b)?);
            (a < b).then(|| (a, b - a + 1))
        }
    }
}

impl Files {
    pub fn new(base: &Path) -> Files {
        Files { base: base.to_path_buf(), archives: HashMap::new() }
    }

    /// The columns of one `.npy` file.
    pub fn npy(&self, name: &str, expect: Expect) -> Result<Vec<Vec<f32>>, String> {
        let path = self.base.join(name);
        let shown = path.display();
        let file = File::open(&path).map_err(|e| format!("cannot read '{shown}': {e}"))?;
        let size = file.metadata().map_err(|e| format!("cannot read '{shown}': {e}"))?.len();
        read_columns(&mut BufReader::new(file), Some(size), expect).map_err(|e| format!("'{shown}': {e}"))
    }

    fn archive(&mut self, name: &str) -> Result<(&mut zip::ZipArchive<BufReader<File>>, String), String> {
        let path = self.base.join(name);
        let shown = path.display().to_string();
        if !self.archives.contains_key(&path) {
            let file = File::open(&path).map_err(|e| format!("cannot read '{shown}': {e}"))?;
            let zip = zip::ZipArchive::new(BufReader::new(file))
                .map_err(|e| format!("'{shown}': not an .npz (zip) archive: {e}"))?;
            self.archives.insert(path.clone(), zip);
        }
        let zip = self.archives.get_mut(&path).ok_or_else(|| format!("cannot read '{shown}'"))?;
        Ok((zip, shown))
    }

    /// The columns of the array `expect.name` in an `.npz` archive (member
    /// `NAME.npy`, as numpy writes it, or `NAME`).
    pub fn npz_member(&mut self, name: &str, expect: Expect) -> Result<Vec<Vec<f32>>, String> {
        let (zip, shown) = self.archive(name)?;
        let wanted = [format!("{}.npy", expect.name), expect.name.to_string()];
        let Some(member) = wanted.iter().find(|w| zip.index_for_name(w).is_some()).cloned() else {
            let mut have: Vec<&str> = zip.file_names().map(|n| n.strip_suffix(".npy").unwrap_or(n)).collect();
            have.sort_unstable();
            let have = if have.is_empty() { "no arrays".to_string() } else { have.join(", ") };
            return Err(format!("'{shown}': no array {} (the archive has {have})", expect.name));
        };
        read_member(zip, &shown, &member, expect)
    }

    /// Every array of an `.npz` archive, each named by its register or range:
    /// (first register, columns), in the archive's order.
    pub fn npz_all(&mut self, name: &str, fragments: usize, from: &str) -> Result<Vec<Member>, String> {
        let (zip, shown) = self.archive(name)?;
        let members: Vec<String> = zip.file_names().map(str::to_string).collect();
        let mut out = Vec::with_capacity(members.len());
        for member in members {
            let key = member.strip_suffix(".npy").unwrap_or(&member);
            let Some((first, columns)) = register_key(key) else {
                return Err(format!(
                    "'{shown}': array '{key}' is not an input register: arrays are named v0..v15 \
                     (or a range such as v0..v2 for a 2-D array)"
                ));
            };
            let cols = read_member(zip, &shown, &member, Expect { fragments, from, columns, name: key })?;
            out.push((key.to_string(), first, cols));
        }
        Ok(out)
    }
}

fn read_member(
    zip: &mut zip::ZipArchive<BufReader<File>>,
    shown: &str,
    member: &str,
    expect: Expect,
) -> Result<Vec<Vec<f32>>, String> {
    let mut file = zip.by_name(member).map_err(|e| format!("'{shown}': cannot read {member}: {e}"))?;
    let size = file.size();
    read_columns(&mut file, Some(size), expect).map_err(|e| format!("'{shown}': {member}: {e}"))
}
