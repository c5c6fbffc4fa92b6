//! Procedural textures: images computed from a function of (u, v), as in the
//! lecture's "textures as procedures", baked into texels so they can be
//! filtered and mip-mapped like any other texture. All are deterministic.

use crate::image::{Image, TextureError};

/// u, v of texel (x, y)'s centre.
#[inline]
fn centre(x: u32, y: u32, w: u32, h: u32) -> (f64, f64) {
    ((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64)
}

/// `squares_u × squares_v` alternating squares of colours `a` (top-left) and `b`.
pub fn checker(
    w: u32,
    h: u32,
    squares_u: u32,
    squares_v: u32,
    a: [f32; 4],
    b: [f32; 4],
) -> Result<Image, TextureError> {
    Image::from_fn(w, h, |x, y| {
        let (u, v) = centre(x, y, w, h);
        let i = (u * squares_u as f64).floor() as i64 + (v * squares_v as f64).floor() as i64;
        if i.rem_euclid(2) == 0 {
            a
        } else {
            b
        }
    })
}

/// A linear ramp from `from` at u = 0 (or v = 0) to `to` at 1.
pub fn gradient(w: u32, h: u32, along_v: bool, from: [f32; 4], to: [f32; 4]) -> Result<Image, TextureError> {
    Image::from_fn(w, h, |x, y| {
        let (u, v) = centre(x, y, w, h);
        let t = if along_v { v } else { u };
        std::array::from_fn(|c| (from[c] as f64 + (to[c] as f64 - from[c] as f64) * t) as f32)
    })
}

/// A 32-bit integer hash (lowbias32), for lattice values.
#[inline]
fn hash(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

#[inline]
fn lattice(ix: i64, iy: i64, period: i64, seed: u32) -> u32 {
    let (ix, iy) = (ix.rem_euclid(period) as u32, iy.rem_euclid(period) as u32);
    hash(ix.wrapping_mul(0x9e37_79b9) ^ hash(iy ^ seed.wrapping_mul(0x85eb_ca6b)))
}

#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Value noise at (u, v) on a lattice of `period` cells per unit, tiling at u, v = 1.
fn value_noise_at(u: f64, v: f64, period: u32, seed: u32) -> f64 {
    let (x, y) = (u * period as f64, v * period as f64);
    let (ix, iy) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = (fade(x - ix as f64), fade(y - iy as f64));
    let p = period as i64;
    let val = |i: i64, j: i64| lattice(i, j, p, seed) as f64 / u32::MAX as f64;
    let top = val(ix, iy) * (1.0 - fx) + val(ix + 1, iy) * fx;
    let bottom = val(ix, iy + 1) * (1.0 - fx) + val(ix + 1, iy + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Perlin (gradient) noise at (u, v), in about [-0.7, 0.7], tiling at u, v = 1.
fn perlin_at(u: f64, v: f64, period: u32, seed: u32) -> f64 {
    let (x, y) = (u * period as f64, v * period as f64);
    let (ix, iy) = (x.floor() as i64, y.floor() as i64);
    let (rx, ry) = (x - ix as f64, y - iy as f64);
    let p = period as i64;
    let grad = |i: i64, j: i64, dx: f64, dy: f64| {
        // One of eight unit directions.
        let a = (lattice(i, j, p, seed) & 7) as f64 * std::f64::consts::FRAC_PI_4;
        a.cos() * dx + a.sin() * dy
    };
    let (fx, fy) = (fade(rx), fade(ry));
    let top = grad(ix, iy, rx, ry) * (1.0 - fx) + grad(ix + 1, iy, rx - 1.0, ry) * fx;
    let bottom = grad(ix, iy + 1, rx, ry - 1.0) * (1.0 - fx) + grad(ix + 1, iy + 1, rx - 1.0, ry - 1.0) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Which noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Noise {
    Value,
    Perlin,
}

/// Fractal noise: `octaves` layers, each of twice the frequency and half the
/// amplitude of the one before, starting at `period` cells across; grey in
/// [0, 1], alpha 1. The texture tiles seamlessly.
pub fn noise(w: u32, h: u32, kind: Noise, period: u32, octaves: u32, seed: u32) -> Result<Image, TextureError> {
    let period = period.max(1);
    let octaves = octaves.clamp(1, 16);
    Image::from_fn(w, h, |x, y| {
        let (u, v) = centre(x, y, w, h);
        let (mut sum, mut amp, mut norm) = (0.0, 1.0, 0.0);
        for o in 0..octaves {
            let p = period.saturating_mul(1 << o.min(20));
            let n = match kind {
                Noise::Value => value_noise_at(u, v, p, seed.wrapping_add(o)),
                Noise::Perlin => perlin_at(u, v, p, seed.wrapping_add(o)) * 0.7 + 0.5,
            };
            sum += n * amp;
            norm += amp;
            amp *= 0.5;
        }
        let g = (sum / norm).clamp(0.0, 1.0) as f32;
        [g, g, g, 1.0]
    })
}

/// A tangent-space normal map of the height field h(u, v) = sin(2πpu)·sin(2πpv)
/// (p = `period` bumps across), scaled by `strength`: n = normalize(−s·∂h/∂u,
/// −s·∂h/∂v, 1) per texel centre (derivatives in units of one texture across),
/// stored as rgb = n·½ + ½, alpha 1. It tiles seamlessly.
pub fn bumps(w: u32, h: u32, period: u32, strength: f32) -> Result<Image, TextureError> {
    let p = period.max(1) as f64;
    let s = strength as f64;
    let k = 2.0 * std::f64::consts::PI * p;
    Image::from_fn(w, h, |x, y| {
        let (u, v) = centre(x, y, w, h);
        let dhdu = k * (k * u).cos() * (k * v).sin() / k;
        let dhdv = k * (k * u).sin() * (k * v).cos() / k;
        let n = [-s * dhdu, -s * dhdv, 1.0];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        [(n[0] / len * 0.5 + 0.5) as f32, (n[1] / len * 0.5 + 0.5) as f32, (n[2] / len * 0.5 + 0.5) as f32, 1.0]
    })
}
