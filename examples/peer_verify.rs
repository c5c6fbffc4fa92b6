//! Checks framebuffers of the Mesa peer shaders (issue 7) against the f64
//! reference `shadercore_reference::peer` (bench.c's `ref_pixel`), every pixel
//! and channel: `peer_verify SHADER FILE.png [TOLERANCE]` prints
//! `SHADER: max |diff| = N/255 over WxH pixels` and exits 1 if N > TOLERANCE
//! (default 1), 2 on bad arguments or an unreadable PNG. The PNG is read top
//! row first (PNG row r = GL row H-1-r), the uniforms are bench.c's for the
//! PNG's size. Used by `benches/compare.sh`.

use shadercore_reference::peer::{self, Shader};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: peer_verify SHADER FILE.png [TOLERANCE_IN_255THS]";
    let (Some(name), Some(path)) = (args.first(), args.get(1)) else {
        eprintln!("{usage}");
        return ExitCode::from(2);
    };
    let Some(shader) = Shader::from_name(name) else {
        let names: Vec<_> = Shader::ALL.iter().map(|s| s.name()).collect();
        eprintln!("peer_verify: unknown shader '{name}' (expected one of {})", names.join(", "));
        return ExitCode::from(2);
    };
    let tolerance: u8 = match args.get(2).map(|t| t.parse()) {
        None => 1,
        Some(Ok(t)) => t,
        Some(Err(_)) => {
            eprintln!("peer_verify: tolerance '{}' is not a number of 255ths (0..255)", args[2]);
            return ExitCode::from(2);
        }
    };
    let tex = match std::fs::read(path)
        .map_err(|e| e.to_string())
        .and_then(|bytes| shadercore_batch::image::decode_png(&bytes))
    {
        Ok(t) => t,
        Err(e) => {
            eprintln!("peer_verify: {path}: {e}");
            return ExitCode::from(2);
        }
    };
    let (w, h) = (tex.width(), tex.height());
    let mut worst = (0u8, 0, 0, 0);
    let mut over = 0u64;
    for r in 0..h {
        for px in 0..w {
            let want = peer::ref_pixel(shader, px, h - 1 - r, w, h);
            let got = tex.texel(px, r);
            for c in 0..3 {
                let g = (got[c] * 255.0).round() as u8;
                let d = g.abs_diff(peer::to_u8(want[c]));
                over += u64::from(d > tolerance);
                if d > worst.0 {
                    worst = (d, px, r, c);
                }
            }
        }
    }
    let (d, px, r, c) = worst;
    println!(
        "{name}: max |diff| = {d}/255 over {w}x{h} pixels{}",
        if d > 0 {
            format!(" (first at column {px}, PNG row {r}, channel {c}; {over} values over {tolerance})")
        } else {
            String::new()
        }
    );
    if d > tolerance {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
