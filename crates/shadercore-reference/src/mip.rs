//! Mip chains and level-of-detail selection in f64, as a cross-check of
//! `shadercore-texture`.
//!
//! The formulations differ on purpose from the f32 code they check:
//!
//! * **The chain.** `shadercore-texture` builds level k+1 from level k with a
//!   2×2 box (3 texels, or 3×3, at the end of an odd side), rounding every
//!   level to f32. Here every level is computed directly from the *base*
//!   level, in f64, as a separable weighted sum: along each axis, one
//!   downsampling step sends input texel `j` of a side of `n` texels to output
//!   texel `min(j / 2, m - 1)` (m = max(n / 2, 1)), and each output is the
//!   equal-weight average of the inputs sent to it. Composing these 1-D steps
//!   gives, for level k, the weight of every base texel in every level-k
//!   texel per axis; a level-k texel is `Σ_y Σ_x wy · wx · base(x, y)`. The
//!   2-D box average is separable (its weights are products of 1-D ones), so
//!   this is the same chain without any intermediate rounding.
//! * **The LOD.** `λ = log2 ρ` with `ρ = max(‖(∂s/∂x·w, ∂t/∂x·h)‖,
//!   ‖(∂s/∂y·w, ∂t/∂y·h)‖)` (OpenGL §8.14.1), with `hypot` and a real square
//!   root rather than the half-log of the squared length.
//! * **Level selection.** Nearest-mip picks the level k whose interval
//!   `(k - ½, k + ½]` holds the LOD (OpenGL's ⌈λ + ½⌉ − 1, rounding half
//!   down), clamped to the chain. Linear-mip gives level k the tent weight
//!   `max(0, 1 - |λ' - k|)` with λ' = min(λ, last level): the blend of
//!   ⌊λ⌋ and ⌊λ⌋ + 1 written without a floor or a fraction.

/// An RGBA value in f64.
pub type Rgba = [f64; 4];

/// One mip level, f64 texels row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Rgba>,
}

impl Level {
    /// A level from f32 texels (converted exactly). Panics on a size mismatch.
    pub fn from_f32(width: u32, height: u32, texels: &[[f32; 4]]) -> Level {
        assert!(width >= 1 && height >= 1, "a level has at least one texel");
        assert_eq!(texels.len(), width as usize * height as usize, "texel count must be width * height");
        Level { width, height, texels: texels.iter().map(|t| t.map(|x| x as f64)).collect() }
    }

    /// The texel at column `x`, row `y` (both in range).
    pub fn at(&self, x: u32, y: u32) -> Rgba {
        self.texels[y as usize * self.width as usize + x as usize]
    }
}

/// The side of the next level: half, rounded down, but at least 1.
pub fn next_side(n: u32) -> u32 {
    if n >= 2 {
        n / 2
    } else {
        1
    }
}

/// The (width, height) of every level from the base down to 1×1.
pub fn level_sizes(width: u32, height: u32) -> Vec<(u32, u32)> {
    let mut sizes = vec![(width, height)];
    while let Some(&(w, h)) = sizes.last() {
        if w == 1 && h == 1 {
            break;
        }
        sizes.push((next_side(w), next_side(h)));
    }
    sizes
}

/// Sparse 1-D weights: `rows[i]` lists (base index, weight) for texel i.
type Weights = Vec<Vec<(u32, f64)>>;

/// One downsampling step of a side of `n` texels, as sparse weights onto the
/// `n` inputs: input j belongs to output min(j / 2, m - 1), and every output
/// averages its inputs with equal weights.
fn step(n: u32) -> Weights {
    let m = next_side(n);
    let mut rows: Vec<Vec<u32>> = vec![Vec::new(); m as usize];
    for j in 0..n {
        rows[(j / 2).min(m - 1) as usize].push(j);
    }
    rows.into_iter()
        .map(|inputs| {
            let w = 1.0 / inputs.len() as f64;
            inputs.into_iter().map(|j| (j, w)).collect()
        })
        .collect()
}

/// For every level (as many as `sides` lists), the weights of the base
/// texels of one axis of `sides[0]` texels.
fn axis_weights(sides: &[u32]) -> Vec<Weights> {
    let base: Weights = (0..sides[0]).map(|j| vec![(j, 1.0)]).collect();
    let mut out = vec![base];
    for k in 1..sides.len() {
        let prev = &out[k - 1];
        let s = step(sides[k - 1]);
        assert_eq!(s.len(), sides[k] as usize);
        let composed: Weights = s
            .iter()
            .map(|row| {
                let mut acc: Vec<(u32, f64)> = Vec::new();
                for &(l, wl) in row {
                    for &(j, wj) in &prev[l as usize] {
                        match acc.iter_mut().find(|(i, _)| *i == j) {
                            Some(e) => e.1 += wl * wj,
                            None => acc.push((j, wl * wj)),
                        }
                    }
                }
                acc
            })
            .collect();
        out.push(composed);
    }
    out
}

/// The whole chain of `base`, level 0 (a copy of `base`) down to 1×1.
pub fn chain(base: &Level) -> Vec<Level> {
    let sizes = level_sizes(base.width, base.height);
    let wx = axis_weights(&sizes.iter().map(|s| s.0).collect::<Vec<_>>());
    let wy = axis_weights(&sizes.iter().map(|s| s.1).collect::<Vec<_>>());
    sizes
        .iter()
        .enumerate()
        .map(|(k, &(w, h))| {
            let mut texels = Vec::with_capacity(w as usize * h as usize);
            for row in &wy[k] {
                for col in &wx[k] {
                    let mut sum = [0.0f64; 4];
                    for &(y, a) in row {
                        for &(x, b) in col {
                            let t = base.at(x, y);
                            for c in 0..4 {
                                sum[c] += a * b * t[c];
                            }
                        }
                    }
                    texels.push(sum);
                }
            }
            Level { width: w, height: h, texels }
        })
        .collect()
}

/// λ from the derivatives of the (s, t) coordinates across a quad on a
/// texture of `width` × `height` texels: log2 of the longer of the two scaled
/// derivative vectors. A zero footprint gives −∞ (magnified); NaN
/// derivatives are ignored by the max unless both are NaN (then NaN).
pub fn lambda_from_derivatives(dsdx: f64, dtdx: f64, dsdy: f64, dtdy: f64, width: u32, height: u32) -> f64 {
    let (w, h) = (width as f64, height as f64);
    let along_x = (dsdx * w).hypot(dtdx * h);
    let along_y = (dsdy * w).hypot(dtdy * h);
    along_x.max(along_y).log2()
}

/// The LOD after the sampler's bias and its [min_lod, max_lod] clamp. A NaN
/// sum (a NaN λ, or ∞ − ∞) counts as 0 before clamping. The lower clamp is
/// applied first, so with min_lod > max_lod the result is max_lod.
pub fn final_lod(lambda: f64, bias: f64, min_lod: f64, max_lod: f64) -> f64 {
    let l = lambda + bias;
    let l = if l.is_nan() { 0.0 } else { l };
    let l = if l < min_lod { min_lod } else { l };
    if l > max_lod {
        max_lod
    } else {
        l
    }
}

/// How minification uses the chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mip {
    None,
    Nearest,
    Linear,
}

impl From<shadercore_texture::MipMode> for Mip {
    fn from(m: shadercore_texture::MipMode) -> Mip {
        match m {
            shadercore_texture::MipMode::None => Mip::None,
            shadercore_texture::MipMode::Nearest => Mip::Nearest,
            shadercore_texture::MipMode::Linear => Mip::Linear,
        }
    }
}

/// Which levels a sample reads and with which weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// LOD > 0: the minification filter is used (else the magnification one, on level 0).
    pub minified: bool,
    /// (level, weight), the weights summing to 1; zero weights are left out.
    pub levels: Vec<(usize, f64)>,
}

/// The levels read at the final LOD `lod` on a chain of `levels` levels.
pub fn select(lod: f64, mip: Mip, levels: usize) -> Selection {
    assert!(levels >= 1);
    let last = (levels - 1) as f64;
    // LOD ≤ 0 (or NaN, which `final_lod` never returns) is magnification.
    if lod.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Selection { minified: false, levels: vec![(0, 1.0)] };
    }
    let levels = match mip {
        Mip::None => vec![(0, 1.0)],
        Mip::Nearest => {
            // The level k with k - 1/2 < lod <= k + 1/2.
            let k = (lod - 0.5).ceil().clamp(0.0, last);
            vec![(k as usize, 1.0)]
        }
        Mip::Linear => {
            let l = lod.min(last);
            (0..levels)
                .filter_map(|k| {
                    let w = 1.0 - (l - k as f64).abs();
                    (w > 0.0).then_some((k, w))
                })
                .collect()
        }
    };
    Selection { minified: true, levels }
}

/// How many levels the texture unit reads at LOD `lod`, as the cost model
/// counts them: two for linear-mip minification unless ⌊lod⌋ is at or past
/// the last level (even when the upper level's weight is 0, at an integer
/// LOD), else one.
pub fn levels_read(lod: f64, mip: Mip, levels: usize) -> u32 {
    if lod > 0.0 && mip == Mip::Linear && lod.floor() < (levels - 1) as f64 {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(w: u32, h: u32, f: impl Fn(u32, u32) -> f64) -> Level {
        let mut texels = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let v = f(x, y);
                texels.push([v, v, v, 1.0]);
            }
        }
        Level { width: w, height: h, texels }
    }

    #[test]
    fn sizes_halve_down_to_one() {
        assert_eq!(level_sizes(1, 1), vec![(1, 1)]);
        assert_eq!(level_sizes(5, 1), vec![(5, 1), (2, 1), (1, 1)]);
        assert_eq!(level_sizes(8, 3), vec![(8, 3), (4, 1), (2, 1), (1, 1)]);
        assert_eq!(level_sizes(40, 40).len(), 6);
    }

    #[test]
    fn odd_sides_fold_the_leftover_into_the_last_texel() {
        // 5 texels 0..4: level 1 = [avg(0,1), avg(2,3,4)] = [0.5, 3]; level 2 = 1.75.
        let base = level(5, 1, |x, _| x as f64);
        let c = chain(&base);
        assert_eq!(c[1].texels.iter().map(|t| t[0]).collect::<Vec<_>>(), vec![0.5, 3.0]);
        assert_eq!(c[2].texels[0][0], 1.75);
        // 3×3: one texel, the average of all nine.
        let base = level(3, 3, |x, y| (y * 3 + x) as f64);
        let c = chain(&base);
        assert_eq!(c.len(), 2);
        assert!((c[1].texels[0][0] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn level_selection() {
        let n = |l| select(l, Mip::Nearest, 5).levels;
        assert_eq!(n(0.5), vec![(0, 1.0)]);
        assert_eq!(n(0.5000001), vec![(1, 1.0)]);
        assert_eq!(n(1.5), vec![(1, 1.0)]);
        assert_eq!(n(2.0), vec![(2, 1.0)]);
        assert_eq!(n(100.0), vec![(4, 1.0)]);
        let l = |x| select(x, Mip::Linear, 5).levels;
        assert_eq!(l(2.0), vec![(2, 1.0)]);
        assert_eq!(l(2.25), vec![(2, 0.75), (3, 0.25)]);
        assert_eq!(l(3.5), vec![(3, 0.5), (4, 0.5)]);
        assert_eq!(l(4.0), vec![(4, 1.0)]);
        assert_eq!(l(f64::INFINITY), vec![(4, 1.0)]);
        assert!(!select(0.0, Mip::Linear, 5).minified);
        assert!(!select(f64::NEG_INFINITY, Mip::Linear, 5).minified);
        assert_eq!(levels_read(2.0, Mip::Linear, 5), 2);
        assert_eq!(levels_read(4.0, Mip::Linear, 5), 1);
    }

    #[test]
    fn lod_rules() {
        assert_eq!(lambda_from_derivatives(0.25, 0.0, 0.0, 0.25, 16, 16), 2.0);
        assert_eq!(lambda_from_derivatives(0.0, 0.0, 0.0, 0.0, 16, 16), f64::NEG_INFINITY);
        assert_eq!(final_lod(f64::NAN, 2.0, -1000.0, 1000.0), 0.0);
        assert_eq!(final_lod(f64::INFINITY, 0.0, -1000.0, 1000.0), 1000.0);
        assert_eq!(final_lod(1.0, 0.5, 2.0, 1.0), 1.0);
    }
}
