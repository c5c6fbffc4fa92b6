//! Filtering: wrapping, nearest and bilinear reconstruction within a level,
//! level-of-detail selection across the mip chain, cube-face addressing and
//! depth comparison. Everything here is deterministic f32 arithmetic.

use crate::cube::face_coords;
use crate::image::Image;
use crate::sampler::{Compare, Filter, MipMode, Sampler, Wrap};
use crate::{Texture, TextureKind};
use shadercore_math::scalar;

/// What one lane's sample produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleResult {
    pub rgba: [f32; 4],
    /// Texels read (the filter's taps over the levels it used).
    pub taps: u32,
    /// The LOD after bias and clamping (−∞ when magnified by a zero footprint).
    pub lod: f32,
    /// Whether the minification filter was used (LOD > 0).
    pub minified: bool,
}

/// The derivatives of the texture coordinates across a 2×2 quad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Footprint {
    pub dudx: f32,
    pub dvdx: f32,
    pub dudy: f32,
    pub dvdy: f32,
}

/// λ = log2(ρ), ρ = max(‖(∂u/∂x·w, ∂v/∂x·h)‖, ‖(∂u/∂y·w, ∂v/∂y·h)‖), as in the
/// OpenGL specification (§8.14.1). A zero footprint gives −∞ (magnified).
#[inline]
pub fn lod_from_derivatives(f: Footprint, width: u32, height: u32) -> f32 {
    let (w, h) = (width as f32, height as f32);
    let x2 = (f.dudx * w) * (f.dudx * w) + (f.dvdx * h) * (f.dvdx * h);
    let y2 = (f.dudy * w) * (f.dudy * w) + (f.dvdy * h) * (f.dvdy * h);
    // log2(sqrt(m)) = 0.5·log2(m): no square root, one deterministic log2.
    0.5 * scalar::log2(scalar::max(x2, y2))
}

/// The texel index for integer position `i` on an axis of `size` texels.
#[inline]
pub fn wrap_index(i: i64, size: u32, wrap: Wrap) -> u32 {
    let n = size as i64;
    match wrap {
        Wrap::Repeat => i.rem_euclid(n) as u32,
        Wrap::Clamp => i.clamp(0, n - 1) as u32,
        Wrap::Mirror => {
            let m = i.rem_euclid(2 * n);
            (if m < n { m } else { 2 * n - 1 - m }) as u32
        }
    }
}

/// Replaces a NaN coordinate by 0, so that every input gives a defined texel.
#[inline]
fn sanitize(x: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x
    }
}

/// What a tap contributes: the texel, or for comparison sampling 1 where it passes.
#[derive(Clone, Copy)]
enum Taps {
    Color,
    Compare(Compare, f32),
}

impl Taps {
    #[inline]
    fn value(self, texel: [f32; 4]) -> [f32; 4] {
        match self {
            Taps::Color => texel,
            Taps::Compare(op, reference) => {
                let p = if op.passes(reference, texel[0]) { 1.0 } else { 0.0 };
                [p, p, p, 1.0]
            }
        }
    }
}

/// Where a level is, for the cache model: (face, level).
#[derive(Clone, Copy)]
struct At {
    face: usize,
    level: usize,
}

#[inline]
fn nearest(img: &Image, at: At, l: &Lookup, touch: &mut impl FnMut(usize, usize, u32, u32)) -> [f32; 4] {
    let (wu, wv, u, v, taps) = (l.wu, l.wv, l.s, l.t, l.taps);
    // `as` saturates and maps NaN to 0, so any coordinate gives a texel.
    let x = (sanitize(u) * img.width() as f32).floor() as i64;
    let y = (sanitize(v) * img.height() as f32).floor() as i64;
    let (xi, yi) = (wrap_index(x, img.width(), wu), wrap_index(y, img.height(), wv));
    touch(at.face, at.level, xi, yi);
    taps.value(img.texel(xi, yi))
}

/// The lecture's `b(s,t) = (1-t)((1-s)p1 + s p3) + t((1-s)p2 + s p4)`, with p1 the
/// top-left of the four texels, p3 its right neighbour, p2 the one below p1.
#[inline]
fn bilinear(img: &Image, at: At, l: &Lookup, touch: &mut impl FnMut(usize, usize, u32, u32)) -> [f32; 4] {
    let (wu, wv, u, v, taps) = (l.wu, l.wv, l.s, l.t, l.taps);
    let x = sanitize(u) * img.width() as f32 - 0.5;
    let y = sanitize(v) * img.height() as f32 - 0.5;
    let fx = x.floor();
    let fy = y.floor();
    // Beyond 2^24 texels, or at ±Inf, the fraction is meaningless: use 0 there.
    let s = if (x - fx).is_finite() { x - fx } else { 0.0 };
    let t = if (y - fy).is_finite() { y - fy } else { 0.0 };
    let x0 = fx as i64;
    let y0 = fy as i64;
    let (w, h) = (img.width(), img.height());
    let xi0 = wrap_index(x0, w, wu);
    let xi1 = wrap_index(x0.saturating_add(1), w, wu);
    let yi0 = wrap_index(y0, h, wv);
    let yi1 = wrap_index(y0.saturating_add(1), h, wv);
    for (tx, ty) in [(xi0, yi0), (xi1, yi0), (xi0, yi1), (xi1, yi1)] {
        touch(at.face, at.level, tx, ty);
    }
    let p1 = taps.value(img.texel(xi0, yi0));
    let p3 = taps.value(img.texel(xi1, yi0));
    let p2 = taps.value(img.texel(xi0, yi1));
    let p4 = taps.value(img.texel(xi1, yi1));
    let mut out = [0.0; 4];
    for c in 0..4 {
        let top = (1.0 - s) * p1[c] + s * p3[c];
        let bottom = (1.0 - s) * p2[c] + s * p4[c];
        out[c] = (1.0 - t) * top + t * bottom;
    }
    out
}

/// Addressing shared by every tap of one lane's sample.
#[derive(Clone, Copy)]
struct Lookup {
    face: usize,
    wu: Wrap,
    wv: Wrap,
    s: f32,
    t: f32,
    taps: Taps,
}

#[inline]
fn filter_level(
    tex: &Texture,
    level: usize,
    filter: Filter,
    l: Lookup,
    touch: &mut impl FnMut(usize, usize, u32, u32),
) -> [f32; 4] {
    let img = tex.level(l.face, level);
    let at = At { face: l.face, level };
    match filter {
        Filter::Nearest => nearest(img, at, &l, touch),
        Filter::Bilinear => bilinear(img, at, &l, touch),
    }
}

/// The LOD after the sampler's bias and clamps; a NaN LOD counts as 0.
#[inline]
pub fn final_lod(sampler: &Sampler, lambda: f32) -> f32 {
    let l = lambda + sampler.lod_bias;
    let l = if l.is_nan() { 0.0 } else { l };
    scalar::min(scalar::max(l, sampler.min_lod), sampler.max_lod)
}

/// Samples one face of `tex` with LOD `lod` (final, see [`final_lod`]).
#[inline]
fn sample_face(
    tex: &Texture,
    sampler: &Sampler,
    l: Lookup,
    lod: f32,
    touch: &mut impl FnMut(usize, usize, u32, u32),
) -> SampleResult {
    if lod <= 0.0 {
        let rgba = filter_level(tex, 0, sampler.mag, l, touch);
        return SampleResult { rgba, taps: sampler.mag.taps(), lod, minified: false };
    }
    let last = tex.levels() - 1;
    let per = sampler.min.taps();
    let (rgba, n) = match sampler.mip {
        MipMode::None => (filter_level(tex, 0, sampler.min, l, touch), per),
        MipMode::Nearest => {
            // OpenGL: level ⌈λ + ½⌉ − 1, i.e. λ rounded half down, clamped to the chain.
            // Computed as ⌈λ − ½⌉, which is exact in f32 (λ + ½ can round onto an integer).
            let d = if lod <= 0.5 { 0 } else { ((lod - 0.5).ceil() as usize).min(last) };
            (filter_level(tex, d, sampler.min, l, touch), per)
        }
        MipMode::Linear => {
            let d1 = (lod.floor() as usize).min(last);
            if d1 >= last {
                (filter_level(tex, last, sampler.min, l, touch), per)
            } else {
                let f = lod - lod.floor();
                let a = filter_level(tex, d1, sampler.min, l, touch);
                let b = filter_level(tex, d1 + 1, sampler.min, l, touch);
                let mut out = [0.0; 4];
                for c in 0..4 {
                    out[c] = (1.0 - f) * a[c] + f * b[c];
                }
                (out, 2 * per)
            }
        }
    };
    SampleResult { rgba, taps: n, lod, minified: true }
}

/// Samples `tex`: colour and depth textures at (c0, c1), with comparison
/// sampling against reference c2 when the sampler compares; cube maps in the
/// direction (c0, c1, c2), clamped at face edges. `lambda` is the LOD before
/// the sampler's bias and clamps (from derivatives, or explicit).
#[inline]
pub fn sample_texture(tex: &Texture, sampler: &Sampler, c: [f32; 3], lambda: f32) -> SampleResult {
    sample_texture_touching(tex, sampler, c, lambda, &mut |_, _, _, _| {})
}

/// [`sample_texture`], calling `touch(face, level, x, y)` for every texel read
/// (for the cache model).
#[inline]
pub fn sample_texture_touching(
    tex: &Texture,
    sampler: &Sampler,
    c: [f32; 3],
    lambda: f32,
    touch: &mut impl FnMut(usize, usize, u32, u32),
) -> SampleResult {
    let lod = final_lod(sampler, lambda);
    let lookup = match tex.kind() {
        TextureKind::Cube => {
            let (face, s, t) = face_coords(c[0], c[1], c[2]);
            Lookup { face, wu: Wrap::Clamp, wv: Wrap::Clamp, s, t, taps: Taps::Color }
        }
        TextureKind::Depth | TextureKind::Color => {
            let taps = match sampler.compare {
                Some(op) => Taps::Compare(op, c[2]),
                None => Taps::Color,
            };
            Lookup { face: 0, wu: sampler.wrap_u, wv: sampler.wrap_v, s: c[0], t: c[1], taps }
        }
    };
    sample_face(tex, sampler, lookup, lod, touch)
}

/// Samples the base level at (u, v) as a magnification (LOD 0).
#[inline]
pub fn sample(tex: &Texture, sampler: Sampler, u: f32, v: f32) -> [f32; 4] {
    sample_texture(tex, &Sampler { lod_bias: 0.0, ..sampler }, [u, v, 0.0], 0.0).rgba
}
