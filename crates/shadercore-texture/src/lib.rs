//! Textures and samplers: texel storage, wrapping and filtering.
//!
//! Conventions are OpenGL's: u grows to the right and v downwards from the
//! top-left texel, and texel `i`'s centre is at `(i + 0.5) / size`.
//! Texels are linear f32 RGBA.

use serde::{Deserialize, Serialize};

/// The largest width or height accepted.
pub const MAX_TEXTURE_SIZE: u32 = 16_384;

/// A 2D RGBA texture, row-major from the top-left texel.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    texels: Vec<[f32; 4]>,
}

/// Why a texture cannot be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TextureError {
    BadSize { width: u32, height: u32 },
    TexelCount { expected: usize, found: usize },
}

impl std::fmt::Display for TextureError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TextureError::BadSize { width, height } => {
                write!(f, "a texture of {width}x{height} texels: width and height must be 1..={MAX_TEXTURE_SIZE}")
            }
            TextureError::TexelCount { expected, found } => {
                write!(f, "expected {expected} texels (width x height), found {found}")
            }
        }
    }
}

impl std::error::Error for TextureError {}

impl Texture {
    pub fn new(width: u32, height: u32, texels: Vec<[f32; 4]>) -> Result<Texture, TextureError> {
        if width == 0 || height == 0 || width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
            return Err(TextureError::BadSize { width, height });
        }
        let expected = width as usize * height as usize;
        if texels.len() != expected {
            return Err(TextureError::TexelCount { expected, found: texels.len() });
        }
        Ok(Texture { width, height, texels })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn texels(&self) -> &[[f32; 4]] {
        &self.texels
    }

    /// The texel at column `x`, row `y` (both in range).
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> [f32; 4] {
        self.texels[y as usize * self.width as usize + x as usize]
    }
}

/// How a sampler reconstructs between texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Filter {
    /// The texel whose square contains the point.
    Nearest,
    /// The weighted average of the four nearest texel centres.
    #[default]
    Bilinear,
}

impl Filter {
    /// Texels one lane's request reads.
    pub fn texels_per_lane(self) -> u64 {
        match self {
            Filter::Nearest => 1,
            Filter::Bilinear => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Filter::Nearest => "nearest",
            Filter::Bilinear => "bilinear",
        }
    }
}

/// What happens to coordinates outside [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Wrap {
    /// The texture tiles the plane.
    #[default]
    Repeat,
    /// Clamp to the edge texels.
    Clamp,
}

/// A sampler: a filter and a wrap mode for both axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct Sampler {
    pub filter: Filter,
    pub wrap: Wrap,
}

/// The texel index for integer position `i` on an axis of `size` texels.
#[inline]
pub fn wrap_index(i: i64, size: u32, wrap: Wrap) -> u32 {
    match wrap {
        Wrap::Repeat => i.rem_euclid(size as i64) as u32,
        Wrap::Clamp => i.clamp(0, size as i64 - 1) as u32,
    }
}

/// `floor(x)` as an integer; NaN gives 0 and values beyond i64 saturate.
#[inline]
fn floor_i64(x: f32) -> i64 {
    // `as` saturates and maps NaN to 0, which is the documented behaviour.
    x.floor() as i64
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

/// Nearest filtering at (u, v).
#[inline]
pub fn sample_nearest(tex: &Texture, wrap: Wrap, u: f32, v: f32) -> [f32; 4] {
    let x = floor_i64(sanitize(u) * tex.width as f32);
    let y = floor_i64(sanitize(v) * tex.height as f32);
    tex.texel(wrap_index(x, tex.width, wrap), wrap_index(y, tex.height, wrap))
}

/// Bilinear filtering at (u, v): the lecture's
/// `b(s,t) = (1-t)((1-s)p1 + s p3) + t((1-s)p2 + s p4)`,
/// with p1 the top-left of the four texels, p3 its right neighbour,
/// p2 the one below p1 and p4 the one below p3.
#[inline]
pub fn sample_bilinear(tex: &Texture, wrap: Wrap, u: f32, v: f32) -> [f32; 4] {
    let x = sanitize(u) * tex.width as f32 - 0.5;
    let y = sanitize(v) * tex.height as f32 - 0.5;
    let fx = x.floor();
    let fy = y.floor();
    // Beyond 2^24 texels, or at ±Inf, the fraction is meaningless: use 0 there.
    let s = if (x - fx).is_finite() { x - fx } else { 0.0 };
    let t = if (y - fy).is_finite() { y - fy } else { 0.0 };
    let x0 = floor_i64(x);
    let y0 = floor_i64(y);
    let xi0 = wrap_index(x0, tex.width, wrap);
    let xi1 = wrap_index(x0.saturating_add(1), tex.width, wrap);
    let yi0 = wrap_index(y0, tex.height, wrap);
    let yi1 = wrap_index(y0.saturating_add(1), tex.height, wrap);
    let p1 = tex.texel(xi0, yi0);
    let p3 = tex.texel(xi1, yi0);
    let p2 = tex.texel(xi0, yi1);
    let p4 = tex.texel(xi1, yi1);
    let mut out = [0.0; 4];
    for c in 0..4 {
        let top = (1.0 - s) * p1[c] + s * p3[c];
        let bottom = (1.0 - s) * p2[c] + s * p4[c];
        out[c] = (1.0 - t) * top + t * bottom;
    }
    out
}

/// Filters `tex` at (u, v) with `sampler`.
#[inline]
pub fn sample(tex: &Texture, sampler: Sampler, u: f32, v: f32) -> [f32; 4] {
    match sampler.filter {
        Filter::Nearest => sample_nearest(tex, sampler.wrap, u, v),
        Filter::Bilinear => sample_bilinear(tex, sampler.wrap, u, v),
    }
}
