//! PNG in (textures) and out (rendered outputs).

use shadercore_core::math::vector::{greater_or_second, less_or_second};
use shadercore_texture::{Texture, MAX_TEXTURE_SIZE};
use std::io::Cursor;
use wide::{f32x8, i32x8};

/// Decodes a PNG into linear RGBA f32 texels: 8-bit v gives v/255, 16-bit
/// v/65535; grey is copied to r, g and b; a missing alpha is 1.
pub fn decode_png(bytes: &[u8]) -> Result<Texture, String> {
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| format!("not a PNG file that can be read: {e}"))?;
    let (width, height) = (reader.info().width, reader.info().height);
    if width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
        return Err(format!("{width}x{height} texels: textures are at most {MAX_TEXTURE_SIZE} on a side"));
    }
    let size = reader.output_buffer_size().ok_or("the PNG is too large to decode")?;
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(|e| format!("cannot decode the PNG: {e}"))?;
    let (color, depth) = (frame.color_type, frame.bit_depth);
    let channels = match color {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err("an indexed PNG that did not expand to colour".into()),
    };
    let wide = depth == png::BitDepth::Sixteen;
    let sample = |row: &[u8], i: usize| -> f32 {
        if wide {
            u16::from_be_bytes([row[2 * i], row[2 * i + 1]]) as f32 / 65535.0
        } else {
            row[i] as f32 / 255.0
        }
    };
    let mut texels = Vec::with_capacity(width as usize * height as usize);
    for y in 0..height as usize {
        let row = &buf[y * frame.line_size..(y + 1) * frame.line_size];
        for x in 0..width as usize {
            let at = x * channels;
            let texel = match channels {
                1 => {
                    let g = sample(row, at);
                    [g, g, g, 1.0]
                }
                2 => {
                    let g = sample(row, at);
                    [g, g, g, sample(row, at + 1)]
                }
                3 => [sample(row, at), sample(row, at + 1), sample(row, at + 2), 1.0],
                _ => [sample(row, at), sample(row, at + 1), sample(row, at + 2), sample(row, at + 3)],
            };
            texels.push(texel);
        }
    }
    Texture::new(width, height, texels).map_err(|e| e.to_string())
}

/// Converts a linear value to 8 bits: clamped to [0, 1], then rounded; NaN gives 0.
pub fn to_u8(x: f32) -> u8 {
    // `f32::round` (halves away from zero) without its library call: v is in
    // [0, 255], where the truncation and v - t are exact.
    let v = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) * 255.0 };
    let t = v as u8;
    t + u8::from(v - f32::from(t) >= 0.5)
}

/// [`to_u8`] on eight values, bit for bit (as i32 lanes): NaN to 0, clamped
/// to [0, 1], × 255, rounded half up.
#[inline(always)]
pub fn to_u8_x8(v: f32x8) -> i32x8 {
    // `v > 0 ? v : 0` is false for NaN, so NaN goes to 0 (maxps on x86).
    let y = less_or_second(greater_or_second(v, f32x8::splat(0.0)), f32x8::splat(1.0)) * f32x8::splat(255.0);
    // Rounding half up is truncating y + ½, but for y just below ½, where
    // y + ½ rounds up to 1 (½ − 2⁻²⁵ + ½ is a tie, to even). Adding the float
    // below ½ instead keeps every y < ½ below 1, and it still carries each
    // tie k + ½ and nothing below it over k + 1 for k ≥ 0 (the 2⁻²⁵ it lacks
    // is under half a step of any sum ≥ 1).
    (y + f32x8::splat(0.499_999_97)).fast_trunc_int()
}

/// RGBA8 of linear RGBA pixels ([`to_u8`] on every channel, eight channels
/// at a time) into `out`, four bytes a pixel.
pub fn rgba8_into(pixels: &[[f32; 4]], out: &mut [u8]) {
    let (pairs, rest) = pixels.as_chunks::<2>();
    let (bytes, rest_bytes) = out[..pixels.len() * 4].as_chunks_mut::<8>();
    for (pair, bytes) in pairs.iter().zip(bytes) {
        *bytes = rgba8_pair(*pair);
    }
    for (p, bytes) in rest.iter().zip(rest_bytes.chunks_exact_mut(4)) {
        for (b, &c) in bytes.iter_mut().zip(p) {
            *b = to_u8(c);
        }
    }
}

/// Two linear RGBA pixels as RGBA8, [`to_u8`] on every channel (the eight
/// channels at once).
#[inline(always)]
pub fn rgba8_pair(pair: [[f32; 4]; 2]) -> [u8; 8] {
    let lanes: [f32; 8] = bytemuck::cast(pair);
    to_u8_x8(f32x8::new(lanes)).to_array().map(|b| b as u8)
}

/// Encodes RGBA8 pixels as PNG.
pub fn encode_png(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        // fdeflate's fast mode: lossless like the rest, and several times
        // faster than the default on rendered images, for slightly larger files.
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(rgba).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{to_u8, to_u8_x8};
    use wide::f32x8;

    /// The oracle: the definition, with the library's rounding.
    fn rounded(x: f32) -> u8 {
        if x.is_nan() {
            0
        } else {
            (x.clamp(0.0, 1.0) * 255.0).round() as u8
        }
    }

    /// The eight-lane conversion (the framebuffers' and images') gives the
    /// bytes of the scalar `to_u8`: on every special value,
    /// on values a few ulps around each rounding tie (k + 0.5) / 255, and on
    /// a million pseudo-random bit patterns.
    #[test]
    fn eight_lane_conversion_to_u8_matches_the_scalar_one() {
        let mut values = vec![f32::NAN, -f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1.0, -1.0];
        values.extend([f32::MIN_POSITIVE, 1e-45, f32::MAX, f32::MIN, 0.5 / 255.0, 254.5 / 255.0]);
        for k in 0..256 {
            let tie = (k as f32 + 0.5) / 255.0;
            for d in -64i32..=64 {
                values.push(f32::from_bits((tie.to_bits() as i32 + d) as u32));
            }
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..1 << 20 {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            values.push(f32::from_bits((state >> 32) as u32));
        }
        for chunk in values.chunks(8) {
            let mut lanes = [0.0f32; 8];
            lanes[..chunk.len()].copy_from_slice(chunk);
            let got = to_u8_x8(f32x8::new(lanes)).to_array();
            for (l, &x) in chunk.iter().enumerate() {
                assert_eq!(got[l], i32::from(to_u8(x)), "{x:e} ({:#010x})", x.to_bits());
            }
        }
    }

    /// The same over every one of the 2³² bit patterns (about 20 s in
    /// release: `cargo test --release -p shadercore-batch --lib -- --ignored`).
    #[test]
    #[ignore = "exhaustive: run with --release -- --ignored"]
    fn eight_lane_conversion_to_u8_matches_the_scalar_one_on_every_float() {
        for high in 0..1u64 << 16 {
            for low in (0..1u64 << 16).step_by(8) {
                let lanes: [f32; 8] = std::array::from_fn(|k| f32::from_bits((high << 16 | (low + k as u64)) as u32));
                let got = to_u8_x8(f32x8::new(lanes)).to_array();
                for (l, &x) in lanes.iter().enumerate() {
                    assert_eq!(got[l], i32::from(to_u8(x)), "{x:e} ({:#010x})", x.to_bits());
                }
            }
        }
    }

    /// `rgba8_into` is `to_u8` on every channel, for pixel counts even and
    /// odd (the last pixel of an odd count goes the scalar way).
    #[test]
    fn rgba8_is_to_u8_on_every_channel() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            // Mostly in [-0.25, 1.25], some raw bit patterns (NaN, infinities).
            let r = (state >> 40) as u32;
            if r.is_multiple_of(8) {
                f32::from_bits((state >> 32) as u32)
            } else {
                (r % 6000) as f32 / 4000.0 - 0.25
            }
        };
        for n in [0usize, 1, 2, 3, 7, 64, 1001] {
            let pixels: Vec<[f32; 4]> = (0..n).map(|_| [next(), next(), next(), next()]).collect();
            let mut out = vec![0xAAu8; n * 4 + 3];
            super::rgba8_into(&pixels, &mut out);
            let want: Vec<u8> = pixels.iter().flatten().map(|&c| to_u8(c)).collect();
            assert_eq!(&out[..n * 4], &want[..], "{n} pixels");
            assert_eq!(&out[n * 4..], &[0xAA; 3], "nothing written past the pixels");
        }
    }

    #[test]
    fn to_u8_rounds_like_f32_round() {
        // Every value near each rounding tie k + 1/2 (in units of 1/255), the
        // ends, the specials, and a spread of bit patterns.
        let mut xs = vec![0.0, -0.0, 1.0, -1.0, 2.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MIN_POSITIVE];
        for k in 0..=255u32 {
            let tie = (k as f32 + 0.5) / 255.0;
            let bits = tie.to_bits();
            xs.extend((bits - 64..=bits + 64).map(f32::from_bits));
        }
        xs.extend((0..1u32 << 20).map(|i| f32::from_bits(i.wrapping_mul(0x9E37_79B9))));
        for x in xs {
            assert_eq!(to_u8(x), rounded(x), "{x:e} ({:#010x})", x.to_bits());
        }
    }
}
