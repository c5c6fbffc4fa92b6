//! PNG in (textures) and out (rendered outputs).

use shadercore_texture::{Texture, MAX_TEXTURE_SIZE};
use std::io::Cursor;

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
    use super::to_u8;

    /// The oracle: the definition, with the library's rounding.
    fn rounded(x: f32) -> u8 {
        if x.is_nan() {
            0
        } else {
            (x.clamp(0.0, 1.0) * 255.0).round() as u8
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
