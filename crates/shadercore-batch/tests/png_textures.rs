//! PNG textures: every colour type at 8 and 16 bits decodes to the documented
//! linear values (8-bit v → v/255, 16-bit v → v/65535; grey fills r, g, b;
//! a missing alpha is 1); malformed bytes give an error, never a panic.

use shadercore_batch::image::decode_png;

fn encode(width: u32, height: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, width, height);
        e.set_color(color);
        e.set_depth(depth);
        let mut w = e.write_header().unwrap();
        w.write_image_data(data).unwrap();
    }
    out
}

#[test]
fn eight_bit_colour_types() {
    let grey = decode_png(&encode(2, 1, png::ColorType::Grayscale, png::BitDepth::Eight, &[0, 255])).unwrap();
    assert_eq!(grey.texels(), &[[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]]);
    let ga = decode_png(&encode(1, 1, png::ColorType::GrayscaleAlpha, png::BitDepth::Eight, &[51, 102])).unwrap();
    assert_eq!(ga.texels(), &[[0.2, 0.2, 0.2, 0.4]]);
    let rgb = decode_png(&encode(1, 2, png::ColorType::Rgb, png::BitDepth::Eight, &[255, 0, 51, 0, 102, 255])).unwrap();
    assert_eq!(rgb.texels(), &[[1.0, 0.0, 0.2, 1.0], [0.0, 0.4, 1.0, 1.0]]);
    assert_eq!((rgb.width(), rgb.height()), (1, 2));
    let rgba = decode_png(&encode(1, 1, png::ColorType::Rgba, png::BitDepth::Eight, &[1, 2, 3, 4])).unwrap();
    assert_eq!(rgba.texels(), &[[1.0 / 255.0, 2.0 / 255.0, 3.0 / 255.0, 4.0 / 255.0]]);
}

#[test]
fn sixteen_bit_colour_types() {
    let be = |v: u16| v.to_be_bytes();
    let grey = decode_png(&encode(1, 1, png::ColorType::Grayscale, png::BitDepth::Sixteen, &be(65535))).unwrap();
    assert_eq!(grey.texels(), &[[1.0, 1.0, 1.0, 1.0]]);
    let data: Vec<u8> = [0u16, 32768, 65535, 13107].iter().flat_map(|v| be(*v)).collect();
    let rgba = decode_png(&encode(1, 1, png::ColorType::Rgba, png::BitDepth::Sixteen, &data)).unwrap();
    assert_eq!(rgba.texels(), &[[0.0, 32768.0 / 65535.0, 1.0, 0.2]]);
    let data: Vec<u8> = [1000u16, 2000, 3000].iter().flat_map(|v| be(*v)).collect();
    let rgb = decode_png(&encode(1, 1, png::ColorType::Rgb, png::BitDepth::Sixteen, &data)).unwrap();
    assert_eq!(rgb.texels(), &[[1000.0 / 65535.0, 2000.0 / 65535.0, 3000.0 / 65535.0, 1.0]]);
}

#[test]
fn low_bit_depths_expand_to_eight() {
    // 1-bit grey: 0b1010_0000 for 4 pixels → 1, 0, 1, 0.
    let t = decode_png(&encode(4, 1, png::ColorType::Grayscale, png::BitDepth::One, &[0b1010_0000])).unwrap();
    let r: Vec<f32> = t.texels().iter().map(|t| t[0]).collect();
    assert_eq!(r, vec![1.0, 0.0, 1.0, 0.0]);
}

#[test]
fn malformed_bytes_are_errors() {
    let good = encode(2, 2, png::ColorType::Rgba, png::BitDepth::Eight, &[7; 16]);
    // (Cutting only the final IEND chunk still leaves a whole image, which decodes.)
    for cut in [0, 4, 8, 20, good.len() / 2] {
        assert!(decode_png(&good[..cut]).is_err(), "truncated at {cut} decoded");
    }
    let mut flipped = good.clone();
    let at = flipped.len() / 2;
    flipped[at] ^= 0xff;
    let _ = decode_png(&flipped); // an error or an image, never a panic
    assert!(decode_png(b"not a png at all").unwrap_err().contains("not a PNG"));
}
