//! NumPy batches: `.npy` files and `.npz` archives written here by npyz and
//! the zip crate (independent writers) load to the same `Batch` as the JSON
//! form of the same data, field by field and bit for bit; bad files are
//! errors that name the file and what was expected; no bytes make it panic.

use npyz::{DType, Order, WriterBuilder};
use proptest::prelude::*;
use serde_json::{json, Value};
use shadercore_batch::{load_batch, npy, parse_batch};
use shadercore_core::Batch;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Bytes of an .npy file of `data` (in storage order) with dtype `descr`.
fn npy_bytes<T: npyz::Serialize + Copy>(descr: &str, shape: &[u64], order: Order, data: &[T]) -> Vec<u8> {
    let mut buf = Vec::new();
    let dtype = DType::Plain(descr.parse().unwrap());
    let mut w =
        npyz::WriteOptions::<T>::new().dtype(dtype).shape(shape).order(order).writer(&mut buf).begin_nd().unwrap();
    w.extend(data.iter().copied()).unwrap();
    w.finish().unwrap();
    buf
}

fn f32_npy(data: &[f32]) -> Vec<u8> {
    npy_bytes("<f4", &[data.len() as u64], Order::C, data)
}

/// Writes an .npz archive of (member name, bytes), each stored or deflated.
fn write_npz(path: &Path, members: &[(&str, &[u8], bool)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes, deflate) in members {
        let method = if *deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
        zip.start_file(*name, zip::write::SimpleFileOptions::default().compression_method(method)).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// A JSON number (or "nan"/"inf"/"-inf") that reads back as exactly `x`.
fn jnum(x: f64) -> Value {
    if x.is_nan() {
        json!("nan")
    } else if x.is_infinite() {
        json!(if x > 0.0 { "inf" } else { "-inf" })
    } else {
        json!(x)
    }
}

fn jcol(xs: &[f32]) -> Value {
    Value::Array(xs.iter().map(|&x| jnum(x as f64)).collect())
}

/// Deterministic test values, with the special ones among them.
fn values(n: usize, seed: u32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
    let specials = [0.0, -0.0, 1.0, f32::MIN_POSITIVE / 8.0, f32::MAX, -f32::MAX, f32::INFINITY, f32::NEG_INFINITY];
    (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            if i % 7 == 3 {
                specials[(s as usize) % specials.len()]
            } else {
                (s as f32 / u32::MAX as f32 - 0.5) * 8.0
            }
        })
        .collect()
}

/// The parts of a batch that are not inputs, shared by both forms.
fn uniforms() -> Vec<(&'static str, Value)> {
    vec![
        ("constants", json!({"cb0": [0.25, -1.5, 3.0]})),
        ("textures", json!({"t0": {"procedural": "checker", "width": 4, "height": 4, "squares": 2}})),
        ("samplers", json!({"s0": {"filter": "nearest", "wrap": "clamp"}})),
    ]
}

fn doc(size: Value, inputs: Value) -> Value {
    let mut m = serde_json::Map::new();
    if let Value::Object(s) = size {
        m.extend(s);
    }
    m.insert("inputs".into(), inputs);
    for (k, v) in uniforms() {
        m.insert(k.into(), v);
    }
    Value::Object(m)
}

fn parse(dir: &Path, v: &Value) -> Result<Batch, String> {
    parse_batch("batch.json", &v.to_string(), dir).map_err(|e| e.to_string())
}

/// Field by field, inputs bit for bit.
fn assert_same(a: &Batch, b: &Batch) {
    assert_eq!(a.fragments, b.fragments);
    assert_eq!(a.image_size, b.image_size);
    for k in 0..a.inputs.len() {
        let bits = |c: &Option<Vec<f32>>| c.as_ref().map(|c| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        assert_eq!(bits(&a.inputs[k]), bits(&b.inputs[k]), "v{k}");
    }
    assert_eq!(a.constants, b.constants);
    assert_eq!(a.textures, b.textures);
    assert_eq!(a.samplers, b.samplers);
    assert_eq!(a.quad_helpers, b.quad_helpers);
}

fn column_bits(b: &Batch, k: usize) -> Vec<u32> {
    b.inputs[k].as_ref().expect("register given").iter().map(|x| x.to_bits()).collect()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn npy_columns_load_as_the_json_form() {
    let dir = tmp();
    let n = 37;
    let (a, b) = (values(n, 1), values(n, 2));
    std::fs::create_dir(dir.path().join("cols")).unwrap();
    std::fs::write(dir.path().join("cols/v0.npy"), f32_npy(&a)).unwrap();
    std::fs::write(dir.path().join("v7.npy"), f32_npy(&b)).unwrap();
    let from_npy = parse(
        dir.path(),
        &doc(json!({"fragments": n}), json!({"v0": {"npy": "cols/v0.npy"}, "v7": {"npy": "v7.npy"}})),
    )
    .unwrap();
    let from_json = parse(dir.path(), &doc(json!({"fragments": n}), json!({"v0": jcol(&a), "v7": jcol(&b)}))).unwrap();
    assert_same(&from_npy, &from_json);
    // And against the values written, directly.
    assert_eq!(column_bits(&from_npy, 0), a.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
    assert_eq!(column_bits(&from_npy, 7), b.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
    assert!(from_npy.inputs[1].is_none());
}

#[test]
fn npz_archive_of_an_image_loads_as_the_json_form() {
    let dir = tmp();
    let (w, h) = (6, 5);
    let n = w * h;
    let cols: Vec<Vec<f32>> = (0..4).map(|k| values(n, 10 + k)).collect();
    let bytes: Vec<Vec<u8>> = cols.iter().map(|c| f32_npy(c)).collect();
    // numpy's member names are NAME.npy; a bare NAME is accepted too; stored and deflated.
    write_npz(
        &dir.path().join("f.npz"),
        &[
            ("v0.npy", &bytes[0], false),
            ("v1.npy", &bytes[1], true),
            ("v2", &bytes[2], false),
            ("v9.npy", &bytes[3], true),
        ],
    );
    let size = json!({"width": w, "height": h});
    let from_npz = parse(dir.path(), &doc(size.clone(), json!({"npz": "f.npz"}))).unwrap();
    let from_json = parse(
        dir.path(),
        &doc(
            size.clone(),
            json!({"v0": jcol(&cols[0]), "v1": jcol(&cols[1]), "v2": jcol(&cols[2]), "v9": jcol(&cols[3])}),
        ),
    )
    .unwrap();
    assert_same(&from_npz, &from_json);
    assert_eq!(from_npz.image_size, Some((6, 5)));
    // One member by name, beside an inline column.
    let one = parse(dir.path(), &doc(size.clone(), json!({"v1": {"npz": "f.npz"}, "v3": jcol(&cols[0])}))).unwrap();
    let one_json = parse(dir.path(), &doc(size, json!({"v1": jcol(&cols[1]), "v3": jcol(&cols[0])}))).unwrap();
    assert_same(&one, &one_json);
}

#[test]
fn two_dimensional_arrays_fill_a_register_range_in_c_and_fortran_order() {
    let dir = tmp();
    let n = 9;
    let cols: Vec<Vec<f32>> = (0..3).map(|k| values(n, 20 + k)).collect();
    let c_order: Vec<f32> = (0..n).flat_map(|i| cols.iter().map(move |c| c[i])).collect();
    let f_order: Vec<f32> = cols.concat();
    std::fs::write(dir.path().join("c.npy"), npy_bytes("<f4", &[n as u64, 3], Order::C, &c_order)).unwrap();
    std::fs::write(dir.path().join("f.npy"), npy_bytes("<f4", &[n as u64, 3], Order::Fortran, &f_order)).unwrap();
    std::fs::write(dir.path().join("one.npy"), npy_bytes("<f4", &[n as u64, 1], Order::C, &cols[0])).unwrap();
    let bytes = npy_bytes("<f4", &[n as u64, 3], Order::C, &c_order);
    write_npz(&dir.path().join("r.npz"), &[("v4..v6.npy", &bytes, true)]);
    let size = json!({"fragments": n});
    let want = parse(
        dir.path(),
        &doc(
            size.clone(),
            json!({"v4": jcol(&cols[0]), "v5": jcol(&cols[1]), "v6": jcol(&cols[2]), "v8": jcol(&cols[0])}),
        ),
    )
    .unwrap();
    for range in [
        json!({"v4..v6": {"npy": "c.npy"}, "v8": {"npy": "one.npy"}}),
        json!({"v4..v6": {"npy": "f.npy"}, "v8": {"npy": "one.npy"}}),
        json!({"v4..v6": {"npz": "r.npz"}, "v8": {"npy": "one.npy"}}),
        json!({"npz": "r.npz", "v8": {"npy": "one.npy"}}),
    ] {
        assert_same(&parse(dir.path(), &doc(size.clone(), range)).unwrap(), &want);
    }
}

#[test]
fn float64_and_integers_convert_as_json_numbers_do() {
    let dir = tmp();
    // f64s that round (to nearest, ties to even), specials, and the edge of f32's range.
    let f64s = [0.1, 1.0 / 3.0, -2.5e-40, 16_777_217.0, 1.0 + f64::EPSILON, 3.4e38, -0.0, f64::INFINITY, f64::NAN];
    std::fs::write(dir.path().join("d.npy"), npy_bytes("<f8", &[9], Order::C, &f64s)).unwrap();
    std::fs::write(dir.path().join("be.npy"), npy_bytes(">f8", &[9], Order::C, &f64s)).unwrap();
    let json_d = Value::Array(f64s.iter().map(|&x| jnum(x)).collect());
    let size = json!({"fragments": 9});
    let got = parse(dir.path(), &doc(size.clone(), json!({"v0": {"npy": "d.npy"}, "v1": {"npy": "be.npy"}}))).unwrap();
    let want = parse(dir.path(), &doc(size.clone(), json!({"v0": json_d.clone(), "v1": json_d}))).unwrap();
    assert_same(&got, &want);
    assert_eq!(got.inputs[0].as_ref().unwrap()[0], 0.1f32);
    assert_eq!(got.inputs[0].as_ref().unwrap()[3], 16_777_216.0, "2^24 + 1 rounds to even");

    let ints_i: [i64; 9] = [0, -1, 127, -128, 16_777_217, -16_777_219, i64::MAX, i64::MIN, 1 << 40];
    let ints_u: [u64; 9] = [0, 1, 255, 65_535, 16_777_217, u32::MAX as u64, u64::MAX, 1 << 53, (1 << 53) + 1];
    let files: Vec<(&str, Vec<u8>, Value)> = vec![
        ("i1", npy_bytes("|i1", &[9], Order::C, &ints_i.map(|x| x as i8)), json!(ints_i.map(|x| x as i8))),
        ("u1", npy_bytes("|u1", &[9], Order::C, &ints_u.map(|x| x as u8)), json!(ints_u.map(|x| x as u8))),
        ("i2", npy_bytes("<i2", &[9], Order::C, &ints_i.map(|x| x as i16)), json!(ints_i.map(|x| x as i16))),
        ("u2", npy_bytes(">u2", &[9], Order::C, &ints_u.map(|x| x as u16)), json!(ints_u.map(|x| x as u16))),
        ("i4", npy_bytes("<i4", &[9], Order::C, &ints_i.map(|x| x as i32)), json!(ints_i.map(|x| x as i32))),
        ("u4", npy_bytes("<u4", &[9], Order::C, &ints_u.map(|x| x as u32)), json!(ints_u.map(|x| x as u32))),
        ("i8", npy_bytes(">i8", &[9], Order::C, &ints_i), json!(ints_i)),
        ("u8", npy_bytes("<u8", &[9], Order::C, &ints_u), json!(ints_u)),
    ];
    for (name, bytes, json_col) in files {
        std::fs::write(dir.path().join(format!("{name}.npy")), bytes).unwrap();
        let got = parse(dir.path(), &doc(size.clone(), json!({"v2": {"npy": format!("{name}.npy")}}))).unwrap();
        let want = parse(dir.path(), &doc(size.clone(), json!({ "v2": json_col }))).unwrap();
        assert_same(&got, &want);
    }
}

#[test]
fn big_endian_float32_and_float16_load_exactly() {
    let dir = tmp();
    let a = values(11, 5);
    std::fs::write(dir.path().join("be.npy"), npy_bytes(">f4", &[11], Order::C, &a)).unwrap();
    let b = parse(dir.path(), &doc(json!({"fragments": 11}), json!({"v0": {"npy": "be.npy"}}))).unwrap();
    assert_eq!(column_bits(&b, 0), a.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
    // binary16 bit patterns and their values, from the IEEE 754 tables.
    let halves: [(u16, f32); 7] = [
        (0x3c00, 1.0),
        (0xc000, -2.0),
        (0x7bff, 65504.0),
        (0x0001, 5.960_464_5e-8),
        (0x3555, 0.333_251_95),
        (0x7c00, f32::INFINITY),
        (0x8000, -0.0),
    ];
    // npyz writes f16 only with its "half" feature; the file is written here by hand.
    let bytes = retype(npy_bytes("<u2", &[7], Order::C, &halves.map(|(h, _)| h)), "<u2", "<f2");
    std::fs::write(dir.path().join("h.npy"), bytes).unwrap();
    let b = parse(dir.path(), &doc(json!({"fragments": 7}), json!({"v0": {"npy": "h.npy"}}))).unwrap();
    assert_eq!(column_bits(&b, 0), halves.map(|(_, x)| x.to_bits()).to_vec());
}

#[test]
fn the_shipped_npz_batch_is_the_json_batch() {
    let programs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs");
    let a = load_batch(&programs.join("diffuse.npz.json")).unwrap();
    let b = load_batch(&programs.join("diffuse.batch.json")).unwrap();
    assert_same(&a, &b);
}

/// Every bad file, its message with the temporary folder shown as DIR.
#[test]
fn bad_files_are_errors_naming_the_file_and_what_was_expected() {
    let dir = tmp();
    let d = dir.path();
    let good = f32_npy(&values(8, 1));
    std::fs::write(d.join("good.npy"), &good).unwrap();
    std::fs::write(d.join("short.npy"), f32_npy(&values(7, 1))).unwrap();
    std::fs::write(d.join("c8.npy"), retype(npy_bytes("<f8", &[8], Order::C, &[0f64; 8]), "<f8", "<c8")).unwrap();
    std::fs::write(d.join("bool.npy"), retype(npy_bytes("|u1", &[8], Order::C, &[1u8; 8]), "|u1", "|b1")).unwrap();
    std::fs::write(d.join("two.npy"), npy_bytes("<f4", &[8, 2], Order::C, &[0f32; 16])).unwrap();
    std::fs::write(d.join("cube.npy"), npy_bytes("<f4", &[2, 2, 2], Order::C, &[0f32; 8])).unwrap();
    std::fs::write(d.join("garbage.npy"), b"this is not numpy at all").unwrap();
    std::fs::write(d.join("cut_header.npy"), &good[..30]).unwrap();
    std::fs::write(d.join("cut_data.npy"), &good[..good.len() - 3]).unwrap();
    std::fs::write(d.join("long.npy"), [&good[..], b"xx"].concat()).unwrap();
    std::fs::write(d.join("huge.npy"), npy_bytes("<f8", &[2], Order::C, &[1.0, -1e300])).unwrap();
    // Fortran order: the last value stored is row 1 of the third column.
    let huge2 = npy_bytes("<f8", &[2, 3], Order::Fortran, &[0.0, 1.0, 2.0, 3.0, 4.0, 5e40]);
    std::fs::write(d.join("huge2.npy"), huge2).unwrap();
    let overflow = "{'descr': '<f4', 'fortran_order': False, 'shape': (18446744073709551615, 3), }\n";
    std::fs::write(d.join("overflow.npy"), header_with(overflow)).unwrap();
    let mut bad_header = good.clone();
    let at = bad_header.windows(5).position(|w| w == b"shape").unwrap();
    bad_header[at..at + 5].copy_from_slice(b"shope");
    std::fs::write(d.join("bad_header.npy"), bad_header).unwrap();
    write_npz(&d.join("f.npz"), &[("v0.npy", &good, false), ("v1.npy", &good, true)]);
    write_npz(&d.join("meta.npz"), &[("v0.npy", &good, false), ("meta.npy", &good, false)]);
    write_npz(&d.join("short.npz"), &[("v0.npy", &good, false), ("v1.npy", &f32_npy(&values(7, 1)), true)]);
    std::fs::write(d.join("notzip.npz"), &good).unwrap();

    let list = json!({"fragments": 8});
    // (size, inputs, whether the message is about a file)
    let cases: Vec<(Value, Value, bool)> = vec![
        (list.clone(), json!({"v0": {"npy": "missing.npy"}}), true),
        (list.clone(), json!({"npz": "missing.npz"}), true),
        (list.clone(), json!({"v0": {"npy": "c8.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "bool.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "two.npy"}}), true),
        (list.clone(), json!({"v0..v2": {"npy": "two.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "cube.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "short.npy"}}), true),
        (json!({"width": 4, "height": 2}), json!({"v0": {"npy": "short.npy"}}), true),
        (list.clone(), json!({"npz": "short.npz"}), true),
        (list.clone(), json!({"v0": {"npy": "garbage.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "cut_header.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "bad_header.npy"}}), true),
        (list.clone(), json!({"v0..v2": {"npy": "overflow.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "cut_data.npy"}}), true),
        (list.clone(), json!({"v0": {"npy": "long.npy"}}), true),
        (json!({"fragments": 2}), json!({"v0": {"npy": "huge.npy"}}), true),
        (json!({"fragments": 2}), json!({"v0..v2": {"npy": "huge2.npy"}}), true),
        (list.clone(), json!({"v3": {"npz": "f.npz"}}), true),
        (list.clone(), json!({"npz": "meta.npz"}), true),
        (list.clone(), json!({"npz": "notzip.npz"}), true),
        (list.clone(), json!({"npz": "f.npz", "v1": {"npy": "good.npy"}}), false),
        (list.clone(), json!({"v0..v1": [1, 2]}), false),
        (list.clone(), json!({"v0": {"npy": "good.npy", "npz": "f.npz"}}), false),
        (list.clone(), json!({"v2..v1": {"npy": "good.npy"}}), false),
    ];
    let shown = d.display().to_string();
    let mut out = Vec::new();
    for (size, inputs, names_file) in cases {
        let message = parse(d, &doc(size, inputs.clone())).expect_err(&inputs.to_string());
        assert!(message.starts_with("batch.json: inputs"), "{message}");
        if names_file {
            assert!(message.contains(&shown), "the message names the file: {message}");
        }
        out.push(format!("{inputs}\n  {}", message.replace(&shown, "DIR")));
    }
    insta::assert_snapshot!(out.join("\n"));
}

/// The same bytes with another dtype of the same size in the header (for
/// dtypes npyz writes only with features this crate does not enable).
fn retype(mut bytes: Vec<u8>, from: &str, to: &str) -> Vec<u8> {
    let at = bytes.windows(from.len()).position(|w| w == from.as_bytes()).unwrap();
    bytes[at..at + to.len()].copy_from_slice(to.as_bytes());
    bytes
}

fn expect(n: usize, columns: usize) -> npy::Expect<'static> {
    npy::Expect { fragments: n, from: "\"fragments\"", columns, name: if columns == 1 { "v0" } else { "v0..v2" } }
}

fn header_with(text: &str) -> Vec<u8> {
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend_from_slice(&(text.len() as u16).to_le_bytes());
    b.extend_from_slice(text.as_bytes());
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256), n in 0usize..8, c in 1usize..4) {
        let _ = npy::read_columns(&mut &bytes[..], Some(bytes.len() as u64), expect(n, c));
        let _ = npy::read_columns(&mut &bytes[..], None, expect(n, c));
    }

    #[test]
    fn arbitrary_headers_never_panic(
        text in "\\{'descr': '[<>|=]?[fiucb?OUSV][0-9]{0,3}', 'fortran_order': (True|False|1), 'shape': \\(([0-9]{1,22}, ?){0,4}\\), \\}\n?",
        tail in proptest::collection::vec(any::<u8>(), 0..64),
        n in 0usize..8, c in 1usize..4,
    ) {
        let bytes = [header_with(&text), tail].concat();
        let _ = npy::read_columns(&mut &bytes[..], Some(bytes.len() as u64), expect(n, c));
        let _ = npy::read_columns(&mut &bytes[..], None, expect(n, c));
    }

    #[test]
    fn corrupted_valid_files_never_panic(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6), cut in any::<prop::sample::Index>()) {
        let mut bytes = npy_bytes("<f4", &[3, 2], Order::C, &[1f32, 2.0, 3.0, 4.0, 5.0, 6.0]);
        for (i, b) in flips {
            let i = i.index(bytes.len());
            bytes[i] = b;
        }
        let bytes = &bytes[..cut.index(bytes.len() + 1)];
        for c in 1..4 {
            let _ = npy::read_columns(&mut &bytes[..], Some(bytes.len() as u64), expect(3, c));
        }
    }

    #[test]
    fn arbitrary_bytes_as_an_npz_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512), zipped in any::<bool>()) {
        let dir = tmp();
        let path: PathBuf = dir.path().join("x.npz");
        if zipped {
            write_npz(&path, &[("v0.npy", &bytes, false)]);
        } else {
            std::fs::write(&path, &bytes).unwrap();
        }
        let _ = parse(dir.path(), &doc(json!({"fragments": 3}), json!({"npz": "x.npz"})));
    }
}

#[test]
fn an_empty_batch_takes_empty_arrays() {
    let dir = tmp();
    for order in [Order::C, Order::Fortran] {
        std::fs::write(dir.path().join("e.npy"), npy_bytes::<f32>("<f4", &[0, 3], order, &[])).unwrap();
        let b = parse(dir.path(), &doc(json!({"fragments": 0}), json!({"v1..v3": {"npy": "e.npy"}}))).unwrap();
        let want = parse(dir.path(), &doc(json!({"fragments": 0}), json!({"v1": [], "v2": [], "v3": []}))).unwrap();
        assert_same(&b, &want);
    }
}
