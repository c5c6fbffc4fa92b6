//! Ground truth for texture filtering: the average of the texture over each
//! pixel's footprint, by supersampling in f64.
//!
//! A pixel's footprint is the image of its square in texture space. To first
//! order it is the parallelogram spanned by the derivatives of (u, v) across
//! the pixel, which come from the neighbouring pixels' coordinates (central
//! differences inside the image, one-sided at its edges). The footprint is
//! sampled on an n × n grid, n growing with its size in texels (4 to 64 per
//! axis), and each sample reconstructs the base level bilinearly, which is
//! the continuous texture a filter approximates.

use crate::filter::{bilinear, TexRef, Wrap};

/// Per-pixel texture coordinates of a width × height image, row-major.
pub struct UvImage<'a> {
    pub width: usize,
    pub height: usize,
    pub u: &'a [f32],
    pub v: &'a [f32],
}

impl UvImage<'_> {
    fn uv(&self, x: usize, y: usize) -> (f64, f64) {
        let i = y * self.width + x;
        (self.u[i] as f64, self.v[i] as f64)
    }

    /// d(u, v)/dx and d(u, v)/dy at pixel (x, y).
    fn jacobian(&self, x: usize, y: usize) -> [(f64, f64); 2] {
        let diff = |a: (f64, f64), b: (f64, f64), span: f64| ((a.0 - b.0) / span, (a.1 - b.1) / span);
        let dx = match (x > 0, x + 1 < self.width) {
            (true, true) => diff(self.uv(x + 1, y), self.uv(x - 1, y), 2.0),
            (false, true) => diff(self.uv(x + 1, y), self.uv(x, y), 1.0),
            (true, false) => diff(self.uv(x, y), self.uv(x - 1, y), 1.0),
            (false, false) => (0.0, 0.0),
        };
        let dy = match (y > 0, y + 1 < self.height) {
            (true, true) => diff(self.uv(x, y + 1), self.uv(x, y - 1), 2.0),
            (false, true) => diff(self.uv(x, y + 1), self.uv(x, y), 1.0),
            (true, false) => diff(self.uv(x, y), self.uv(x, y - 1), 1.0),
            (false, false) => (0.0, 0.0),
        };
        [dx, dy]
    }
}

/// The footprint average of `tex` (wrapped by `wrap`) for every pixel.
pub fn footprint_average(tex: TexRef, wrap: Wrap, uv: &UvImage) -> Vec<[f64; 4]> {
    let (tw, th) = (tex.width as f64, tex.height as f64);
    let mut out = Vec::with_capacity(uv.width * uv.height);
    for y in 0..uv.height {
        for x in 0..uv.width {
            let (u0, v0) = uv.uv(x, y);
            let [dx, dy] = uv.jacobian(x, y);
            // The footprint's extent in texels along its longer side.
            let extent = ((dx.0 * tw).hypot(dx.1 * th)).max((dy.0 * tw).hypot(dy.1 * th));
            let n = ((2.0 * extent).ceil() as usize).clamp(4, 64);
            let mut sum = [0.0f64; 4];
            for j in 0..n {
                let sy = (j as f64 + 0.5) / n as f64 - 0.5;
                for i in 0..n {
                    let sx = (i as f64 + 0.5) / n as f64 - 0.5;
                    let u = u0 + dx.0 * sx + dy.0 * sy;
                    let v = v0 + dx.1 * sx + dy.1 * sy;
                    let t = bilinear(tex, wrap, u, v);
                    for c in 0..4 {
                        sum[c] += t[c];
                    }
                }
            }
            let k = (n * n) as f64;
            out.push(sum.map(|s| s / k));
        }
    }
    out
}

/// Error of an RGB image (values in [0, 1]) against the ground truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageError {
    pub rmse: f64,
    /// 20·log10(1 / RMSE); infinite for an exact match.
    pub psnr: f64,
    pub max_abs: f64,
    /// Pixels with a channel off by more than 1/255.
    pub pixels_off: usize,
}

/// Compares r, g, b of `image` (clamped to [0, 1], as written to a PNG) with `truth`.
pub fn image_error(image: &[[f32; 4]], truth: &[[f64; 4]]) -> ImageError {
    let (mut sq, mut max_abs, mut off) = (0.0f64, 0.0f64, 0usize);
    for (p, t) in image.iter().zip(truth) {
        let mut worst = 0.0f64;
        for c in 0..3 {
            let e = (p[c].clamp(0.0, 1.0) as f64 - t[c].clamp(0.0, 1.0)).abs();
            sq += e * e;
            worst = worst.max(e);
        }
        max_abs = max_abs.max(worst);
        off += (worst > 1.0 / 255.0) as usize;
    }
    let rmse = (sq / (3 * image.len().max(1)) as f64).sqrt();
    let psnr = if rmse == 0.0 { f64::INFINITY } else { 20.0 * (1.0 / rmse).log10() };
    ImageError { rmse, psnr, max_abs, pixels_off: off }
}
