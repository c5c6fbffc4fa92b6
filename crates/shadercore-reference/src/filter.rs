//! Texture filtering in f64, as a cross-check of `shadercore-texture`.
//!
//! Conventions are OpenGL's: u grows to the right and v downwards from the
//! top-left texel, and texel `i`'s centre is at `(i + 0.5) / size`.
//!
//! Bilinear filtering is written here as a separable *tent filter*: at a
//! point `p` (in texel units, `p = u * width`), texel `i` has the weight
//! `max(0, 1 - |p - (i + 0.5)|)` along that axis, and the filtered value is
//! the weighted sum over every integer `i` with a positive weight, each `i`
//! mapped to a stored texel by the wrap mode. This is the same function as
//! the lecture's `b(s, t)` lerp of the four nearest texels, computed another
//! way (no `floor(p - 0.5)`, no `s`/`t` fractions), so agreement between the
//! two is a genuine check.
//!
//! Coordinates must be finite, except that NaN reads as 0 (the ISA's rule for
//! `sample`); an infinite coordinate panics, since no texel is "nearest" to it.

/// A texture as plain data: `texels` is row-major from the top-left texel.
#[derive(Clone, Copy, Debug)]
pub struct TexRef<'a> {
    pub width: u32,
    pub height: u32,
    pub texels: &'a [[f32; 4]],
}

impl<'a> TexRef<'a> {
    /// Panics unless `texels` holds `width * height` texels and both sides are at least 1.
    pub fn new(width: u32, height: u32, texels: &'a [[f32; 4]]) -> TexRef<'a> {
        assert!(width >= 1 && height >= 1, "a texture has at least one texel");
        assert_eq!(texels.len(), width as usize * height as usize, "texel count must be width * height");
        TexRef { width, height, texels }
    }

    /// The stored texel at column `x`, row `y`, in f64.
    pub fn at(&self, x: u32, y: u32) -> [f64; 4] {
        let t = self.texels[y as usize * self.width as usize + x as usize];
        [t[0] as f64, t[1] as f64, t[2] as f64, t[3] as f64]
    }
}

/// How a sampler reconstructs between texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Filter {
    Nearest,
    Bilinear,
}

/// What happens to integer texel positions outside `0..size`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wrap {
    /// The texture tiles the plane.
    Repeat,
    /// Positions outside the texture read the edge texel.
    Clamp,
    /// Every other copy of the texture is mirrored.
    Mirror,
}

impl From<shadercore_texture::Filter> for Filter {
    fn from(f: shadercore_texture::Filter) -> Filter {
        match f {
            shadercore_texture::Filter::Nearest => Filter::Nearest,
            shadercore_texture::Filter::Bilinear => Filter::Bilinear,
        }
    }
}

impl From<shadercore_texture::Wrap> for Wrap {
    fn from(w: shadercore_texture::Wrap) -> Wrap {
        match w {
            shadercore_texture::Wrap::Repeat => Wrap::Repeat,
            shadercore_texture::Wrap::Clamp => Wrap::Clamp,
            shadercore_texture::Wrap::Mirror => Wrap::Mirror,
        }
    }
}

/// The stored index for the integer texel position `i` on an axis of `size` texels.
pub fn wrap(i: i64, size: u32, mode: Wrap) -> u32 {
    let n = size as i64;
    match mode {
        Wrap::Repeat => {
            let r = i % n;
            (if r < 0 { r + n } else { r }) as u32
        }
        Wrap::Clamp => {
            if i < 0 {
                0
            } else if i >= n {
                (n - 1) as u32
            } else {
                i as u32
            }
        }
        Wrap::Mirror => {
            // Period 2n: 0..n-1 forwards, then n-1..0 backwards.
            let period = 2 * n;
            let r = ((i % period) + period) % period;
            (if r < n { r } else { period - 1 - r }) as u32
        }
    }
}

fn coordinate(x: f64) -> f64 {
    let x = if x.is_nan() { 0.0 } else { x };
    assert!(x.is_finite(), "the reference filter needs finite coordinates");
    x
}

/// The tent weights along one axis at `p` (texel units): every integer
/// position `i` whose centre `i + 0.5` lies strictly within 1 of `p`.
fn tent(p: f64) -> Vec<(i64, f64)> {
    // Centres within distance 1 of p satisfy p - 1.5 < i < p + 0.5.
    let lo = (p - 1.5).floor() as i64;
    let hi = (p + 0.5).ceil() as i64;
    (lo..=hi)
        .filter_map(|i| {
            let w = 1.0 - (p - (i as f64 + 0.5)).abs();
            (w > 0.0).then_some((i, w))
        })
        .collect()
}

/// Bilinear filtering at (u, v), as a tent-weighted sum.
pub fn bilinear(tex: TexRef, mode: Wrap, u: f64, v: f64) -> [f64; 4] {
    let px = coordinate(u) * tex.width as f64;
    let py = coordinate(v) * tex.height as f64;
    let mut out = [0.0f64; 4];
    for (j, wy) in tent(py) {
        let y = wrap(j, tex.height, mode);
        for &(i, wx) in &tent(px) {
            let x = wrap(i, tex.width, mode);
            let t = tex.at(x, y);
            for c in 0..4 {
                out[c] += wx * wy * t[c];
            }
        }
    }
    out
}

/// The texel index nearest filtering picks on one axis.
fn nearest_index(p: f64, size: u32, mode: Wrap) -> u32 {
    wrap(p.floor() as i64, size, mode)
}

/// Nearest filtering at (u, v): the texel whose square contains the point.
pub fn nearest(tex: TexRef, mode: Wrap, u: f64, v: f64) -> [f64; 4] {
    let px = coordinate(u) * tex.width as f64;
    let py = coordinate(v) * tex.height as f64;
    tex.at(nearest_index(px, tex.width, mode), nearest_index(py, tex.height, mode))
}

/// Filters `tex` at (u, v).
pub fn sample(tex: TexRef, filter: Filter, mode: Wrap, u: f64, v: f64) -> [f64; 4] {
    match filter {
        Filter::Nearest => nearest(tex, mode, u, v),
        Filter::Bilinear => bilinear(tex, mode, u, v),
    }
}

/// Every texel nearest filtering could pick at (u, v) when the point is moved
/// by up to `eps` texels along each axis.
///
/// Nearest filtering is discontinuous at texel boundaries, so an f32
/// implementation (which rounds `u * width` before taking its floor) may
/// legitimately pick the neighbour of the texel an exact evaluation picks when
/// the point lies within rounding error of a boundary. Tests accept any of
/// these candidates; away from boundaries, and exactly on one (where the
/// f32 product `u * size`, an integer below 2^24, is exact as well), there
/// is exactly one.
pub fn nearest_candidates(tex: TexRef, mode: Wrap, u: f64, v: f64, eps: f64) -> Vec<[f64; 4]> {
    let px = coordinate(u) * tex.width as f64;
    let py = coordinate(v) * tex.height as f64;
    let axis = |p: f64, size: u32| {
        if p == p.floor() && p.abs() < 16_777_216.0 {
            // Exactly on a boundary: the f32 product of the coordinate and the
            // size is then an integer below 2^24, exact in f32 too: no doubt.
            return vec![nearest_index(p, size, mode)];
        }
        let mut xs =
            vec![nearest_index(p - eps, size, mode), nearest_index(p, size, mode), nearest_index(p + eps, size, mode)];
        xs.sort_unstable();
        xs.dedup();
        xs
    };
    let mut out = Vec::new();
    for y in axis(py, tex.height) {
        for x in axis(px, tex.width) {
            out.push(tex.at(x, y));
        }
    }
    out
}

/// Whether (u, v) is within `eps` texels of a texel boundary on either axis
/// (but not exactly on it), where nearest filtering is ambiguous under rounding.
pub fn near_boundary(tex: TexRef, u: f64, v: f64, eps: f64) -> bool {
    let close = |p: f64| {
        let d = (p - p.round()).abs();
        d > 0.0 && d <= eps
    };
    close(coordinate(u) * tex.width as f64) || close(coordinate(v) * tex.height as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tent_weights_sum_to_one() {
        for k in 0..1000 {
            let p = -7.3 + k as f64 * 0.0173;
            let s: f64 = tent(p).iter().map(|&(_, w)| w).sum();
            assert!((s - 1.0).abs() < 1e-12, "p = {p}: {s}");
            assert!(tent(p).len() <= 2);
        }
    }

    #[test]
    fn centres_read_their_texel() {
        let texels: Vec<[f32; 4]> = (0..6).map(|i| [i as f32, 0.0, 0.0, 1.0]).collect();
        let t = TexRef::new(3, 2, &texels);
        for y in 0..2 {
            for x in 0..3 {
                let u = (x as f64 + 0.5) / 3.0;
                let v = (y as f64 + 0.5) / 2.0;
                let want = (y * 3 + x) as f64;
                assert!((bilinear(t, Wrap::Repeat, u, v)[0] - want).abs() < 1e-12);
                assert_eq!(nearest(t, Wrap::Clamp, u, v)[0], want);
            }
        }
        // Halfway between texels 0 and 1 of the top row.
        assert!((bilinear(t, Wrap::Clamp, 1.0 / 3.0, 0.25)[0] - 0.5).abs() < 1e-12);
        // Left of the first centre: clamp reads texel 0, repeat blends with texel 2.
        assert!((bilinear(t, Wrap::Clamp, 0.0, 0.25)[0] - 0.0).abs() < 1e-12);
        assert!((bilinear(t, Wrap::Repeat, 0.0, 0.25)[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_modes() {
        assert_eq!(wrap(-1, 4, Wrap::Repeat), 3);
        assert_eq!(wrap(-8, 4, Wrap::Repeat), 0);
        assert_eq!(wrap(9, 4, Wrap::Repeat), 1);
        assert_eq!(wrap(-1, 4, Wrap::Clamp), 0);
        assert_eq!(wrap(9, 4, Wrap::Clamp), 3);
    }
}
