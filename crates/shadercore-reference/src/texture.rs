//! The whole texture unit's `sample` in f64, as a cross-check of
//! `shadercore_texture::sample_texture`: LOD after bias and clamps, level
//! selection over the mip chain of [`crate::mip`], wrap modes per axis,
//! nearest and bilinear (tent-filter) reconstruction, cube-face addressing and
//! depth comparison.
//!
//! Independence from the f32 code:
//!
//! * the chain is rebuilt here from the base level only ([`mip::chain`]);
//! * wrapping is OpenGL's formula for integer texel positions (§8.14.2):
//!   repeat `i mod size`, clamp `clamp(i, 0, size - 1)`, mirrored repeat
//!   `(size - 1) - mirror((i mod 2·size) - size)` with `mirror(a) = a` for
//!   `a >= 0` and `-(1 + a)` otherwise, in i128 so nothing can overflow;
//! * bilinear reconstruction is a tent-weighted sum over texel centres (as in
//!   [`crate::filter`]), linear-mip blending a tent over levels;
//! * comparison sampling filters the 0/1 pass values of the taps, each tap
//!   passing when `reference OP depth` holds (OpenGL's convention), compared
//!   through `partial_cmp` in f64; the result is (fraction, fraction,
//!   fraction, 1).
//!
//! Coordinates: a NaN coordinate reads as 0 (the ISA's rule). An infinite one
//! follows the documented rule of the texture unit: the position saturates
//! (to the integer texel position 2^63 - 1 for +∞, -2^63 for -∞) and that
//! single texel is read with weight 1 on that axis. A cube-map direction that
//! is zero, or has a NaN or infinite component, reads face +x at its centre.
//!
//! Because f32 arithmetic rounds where f64 is (nearly) exact, a test needs
//! more than one answer where the f32 code may legitimately decide a
//! discontinuous choice the other way: [`candidates`] returns every result
//! reachable by moving the texel position by up to `Slack::texel` texels per axis
//! (nearest filtering at texel boundaries), the LOD by up to `Slack::lod`
//! (mag/min switch at 0, nearest-mip level boundaries at k + ½), and the
//! depth of a texel of level k > 0 by up to `k · Slack::depth_per_level`
//! (a comparison with a rounded average). Each candidate is an interval
//! `[lo, hi]` per channel (a single point unless a comparison tap is in
//! doubt).

pub use crate::filter::{Filter, Wrap};
use crate::mip::{self, Level, Mip, Rgba};

/// The comparison ops are the texture crate's; the reference evaluates them
/// in f64 on its own, through [`CompareF64`].
pub use shadercore_texture::Compare;

/// The f64 evaluation of a [`Compare`], written independently of the texture crate's f32 one.
pub trait CompareF64 {
    /// Whether `reference OP depth` holds. Any comparison with a NaN is false,
    /// except `NotEqual` (and `Always`).
    fn holds(self, reference: f64, depth: f64) -> bool;
    /// Whether the outcome can change when `depth` moves by up to `slack`.
    fn doubtful(self, reference: f64, depth: f64, slack: f64) -> bool;
}

impl CompareF64 for Compare {
    fn holds(self, reference: f64, depth: f64) -> bool {
        use std::cmp::Ordering::*;
        let o = reference.partial_cmp(&depth);
        match self {
            Compare::Never => false,
            Compare::Less => o == Some(Less),
            Compare::LessEqual => matches!(o, Some(Less | Equal)),
            Compare::Equal => o == Some(Equal),
            Compare::NotEqual => o != Some(Equal),
            Compare::GreaterEqual => matches!(o, Some(Greater | Equal)),
            Compare::Greater => o == Some(Greater),
            Compare::Always => true,
        }
    }

    fn doubtful(self, reference: f64, depth: f64, slack: f64) -> bool {
        !matches!(self, Compare::Never | Compare::Always) && slack > 0.0 && (reference - depth).abs() <= slack
    }
}

/// A sampler, in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampler {
    pub mag: Filter,
    pub min: Filter,
    pub mip: Mip,
    pub wrap_u: Wrap,
    pub wrap_v: Wrap,
    pub lod_bias: f64,
    pub min_lod: f64,
    pub max_lod: f64,
    pub compare: Option<Compare>,
}

impl From<&shadercore_texture::Sampler> for Sampler {
    fn from(s: &shadercore_texture::Sampler) -> Sampler {
        Sampler {
            mag: s.mag.into(),
            min: s.min.into(),
            mip: s.mip.into(),
            wrap_u: s.wrap_u.into(),
            wrap_v: s.wrap_v.into(),
            lod_bias: s.lod_bias as f64,
            min_lod: s.min_lod as f64,
            max_lod: s.max_lod as f64,
            compare: s.compare,
        }
    }
}

/// What a texture holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Color,
    Depth,
    Cube,
}

/// A texture: one face (six for a cube, +x, -x, +y, -y, +z, -z), each a chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub kind: Kind,
    /// `faces[f][level]`.
    pub faces: Vec<Vec<Level>>,
}

impl Texture {
    /// The reference of `t`, from its base level(s) only; with `mips` the
    /// chain is built here (as `Texture::build_mips` would), else only the
    /// base level exists.
    pub fn from_texture(t: &shadercore_texture::Texture, mips: bool) -> Texture {
        let kind = match t.kind() {
            shadercore_texture::TextureKind::Color => Kind::Color,
            shadercore_texture::TextureKind::Depth => Kind::Depth,
            shadercore_texture::TextureKind::Cube => Kind::Cube,
        };
        let n = if kind == Kind::Cube { 6 } else { 1 };
        let faces = (0..n)
            .map(|f| {
                let img = t.level(f, 0);
                let base = Level::from_f32(img.width(), img.height(), img.texels());
                if mips {
                    mip::chain(&base)
                } else {
                    vec![base]
                }
            })
            .collect();
        Texture { kind, faces }
    }

    pub fn levels(&self) -> usize {
        self.faces[0].len()
    }
}

/// The stored index of integer texel position `i` on an axis of `size`
/// texels, by OpenGL's formulas (see the module comment).
pub fn wrap(i: i64, size: u32, mode: Wrap) -> u32 {
    let (i, n) = (i as i128, size as i128);
    let r = match mode {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Clamp => i.max(0).min(n - 1),
        Wrap::Mirror => {
            let mirror = |a: i128| if a >= 0 { a } else { -(1 + a) };
            (n - 1) - mirror(i.rem_euclid(2 * n) - n)
        }
    };
    r as u32
}

/// The cube face a direction points at and (s, t) on it, per the table of
/// OpenGL §8.13: the major axis is the largest |component|, ties to x then y;
/// `s = (sc/|ma| + 1)/2`, `t = (tc/|ma| + 1)/2`. A zero, NaN or infinite
/// direction gives (+x, ½, ½).
pub fn cube_face(x: f64, y: f64, z: f64) -> (usize, f64, f64) {
    let v = [x, y, z];
    let a = v.map(f64::abs);
    if a.iter().any(|c| !c.is_finite()) || a.iter().all(|&c| c == 0.0) {
        return (0, 0.5, 0.5);
    }
    let axis = if a[0] >= a[1] && a[0] >= a[2] {
        0
    } else if a[1] >= a[2] {
        1
    } else {
        2
    };
    let face = 2 * axis + usize::from(v[axis] < 0.0);
    // (sc, tc) for +x, -x, +y, -y, +z, -z.
    let (sc, tc) = [(-z, -y), (z, -y), (x, z), (x, -z), (x, -y), (-x, -y)][face];
    let ma = a[axis];
    (face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
}

/// How far the f32 code may legitimately stray; see the module comment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slack {
    /// Texel positions within this many texels, on the u and the v axis (of
    /// every level).
    pub texel: [f64; 2],
    /// LODs (λ + bias, before clamping) within this much.
    pub lod: f64,
    /// Depths of texels of level k within k times this.
    pub depth_per_level: f64,
    /// A texel position that is exactly an integer below 2^24 is not in
    /// doubt (true where the f32 position is the exact product of an f32
    /// coordinate and a size, false for cube faces whose (s, t) are rounded).
    pub exact_boundaries: bool,
}

impl Slack {
    /// No doubt at all: exactly one candidate.
    pub const NONE: Slack = Slack { texel: [0.0; 2], lod: 0.0, depth_per_level: 0.0, exact_boundaries: true };
}

/// One acceptable result: per channel, any value in `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub lo: Rgba,
    pub hi: Rgba,
}

impl Candidate {
    /// The distance of `x` from the interval, per channel (0 inside).
    pub fn distance(&self, x: [f32; 4]) -> [f64; 4] {
        std::array::from_fn(|c| {
            let v = x[c] as f64;
            if v < self.lo[c] {
                self.lo[c] - v
            } else if v > self.hi[c] {
                v - self.hi[c]
            } else if v.is_nan() {
                f64::INFINITY
            } else {
                0.0
            }
        })
    }
}

/// The exact result of one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub rgba: Rgba,
    /// The final LOD (after bias and clamps).
    pub lod: f64,
    pub minified: bool,
    /// Texels read: the filter's taps (nearest 1, bilinear 4) per level read
    /// (see [`mip::levels_read`]).
    pub taps: u32,
}

/// Where one sample reads: face, (s, t), wraps, and the comparison if any.
struct Lookup {
    face: usize,
    s: f64,
    t: f64,
    wrap_u: Wrap,
    wrap_v: Wrap,
    compare: Option<(Compare, f64)>,
}

fn lookup(tex: &Texture, sampler: &Sampler, c: [f64; 3]) -> Lookup {
    if tex.kind == Kind::Cube {
        let (face, s, t) = cube_face(c[0], c[1], c[2]);
        return Lookup { face, s, t, wrap_u: Wrap::Clamp, wrap_v: Wrap::Clamp, compare: None };
    }
    let nan0 = |x: f64| if x.is_nan() { 0.0 } else { x };
    Lookup {
        face: 0,
        s: nan0(c[0]),
        t: nan0(c[1]),
        wrap_u: sampler.wrap_u,
        wrap_v: sampler.wrap_v,
        compare: sampler.compare.map(|op| (op, c[2])),
    }
}

/// The position `p` (in texel units) of an infinite coordinate, saturated.
fn saturated(p: f64) -> i64 {
    if p > 0.0 {
        i64::MAX
    } else {
        i64::MIN
    }
}

/// Bilinear weights along one axis at `p` texels: the tent
/// `max(0, 1 - |p - (i + ½)|)` over the integer positions i, wrapped.
fn tent_taps(p: f64, size: u32, mode: Wrap) -> Vec<(u32, f64)> {
    if p.is_infinite() {
        return vec![(wrap(saturated(p), size, mode), 1.0)];
    }
    assert!(p.abs() < 4.5e15, "the reference's bilinear filter needs |position| < 2^52 texels");
    let first = (p - 0.5).floor() as i64;
    (first..=first + 1)
        .filter_map(|i| {
            let w = 1.0 - (p - (i as f64 + 0.5)).abs();
            (w > 0.0).then_some((wrap(i, size, mode), w))
        })
        .collect()
}

/// The texel indices nearest filtering may pick on one axis at `p` texels:
/// floor(q) for every q within `slack` texels of p (just floor(p) without
/// slack, or when p is exactly an integer below 2^24 and `exact` holds).
fn nearest_choices(p: f64, size: u32, mode: Wrap, slack: f64, exact: bool) -> Vec<u32> {
    if p.is_infinite() {
        return vec![wrap(saturated(p), size, mode)];
    }
    let exact = exact && p == p.floor() && p.abs() < 16_777_216.0;
    if slack <= 0.0 || exact {
        return vec![wrap(p.floor() as i64, size, mode)];
    }
    let lo = (p - slack).floor() as i64;
    let hi = (p + slack).floor() as i64;
    let (lo, hi) = match mode {
        // Clamping only distinguishes -1..=size.
        Wrap::Clamp => (lo.clamp(-1, size as i64), hi.clamp(-1, size as i64)),
        // Repeat and mirror repeat with period 2·size at most.
        _ if hi - lo >= 2 * size as i64 => (0, 2 * size as i64 - 1),
        _ => (lo, hi),
    };
    let mut out: Vec<u32> = (lo..=hi).map(|i| wrap(i, size, mode)).collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// The alternatives for one level: each a list of (x, y, weight) taps.
fn level_alternatives(level: &Level, filter: Filter, l: &Lookup, slack: &Slack) -> Vec<Vec<(u32, u32, f64)>> {
    let (w, h) = (level.width, level.height);
    let (px, py) = (l.s * w as f64, l.t * h as f64);
    let axis = |p: f64, size: u32, mode: Wrap, texel: f64| -> Vec<Vec<(u32, f64)>> {
        match filter {
            Filter::Bilinear => vec![tent_taps(p, size, mode)],
            Filter::Nearest => nearest_choices(p, size, mode, texel, slack.exact_boundaries)
                .into_iter()
                .map(|i| vec![(i, 1.0)])
                .collect(),
        }
    };
    let xs = axis(px, w, l.wrap_u, slack.texel[0]);
    let ys = axis(py, h, l.wrap_v, slack.texel[1]);
    let mut out = Vec::new();
    for y in &ys {
        for x in &xs {
            let mut taps = Vec::with_capacity(x.len() * y.len());
            for &(ty, wy) in y {
                for &(tx, wx) in x {
                    taps.push((tx, ty, wx * wy));
                }
            }
            out.push(taps);
        }
    }
    out
}

/// Every (lo, hi) a weighted set of taps over levels can give.
fn evaluate(tex: &Texture, l: &Lookup, taps: &[(usize, u32, u32, f64)], slack: &Slack) -> Candidate {
    let (mut lo, mut hi) = ([0.0f64; 4], [0.0f64; 4]);
    for &(level, x, y, w) in taps {
        let texel = tex.faces[l.face][level].at(x, y);
        let (a, b) = match l.compare {
            None => (texel, texel),
            Some((op, reference)) => {
                let p = if op.holds(reference, texel[0]) { 1.0 } else { 0.0 };
                if op.doubtful(reference, texel[0], level as f64 * slack.depth_per_level) {
                    ([0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0])
                } else {
                    ([p, p, p, 1.0], [p, p, p, 1.0])
                }
            }
        };
        for c in 0..4 {
            lo[c] += w * a[c];
            hi[c] += w * b[c];
        }
    }
    Candidate { lo, hi }
}

fn candidates_at_lod(tex: &Texture, s: &Sampler, l: &Lookup, lod: f64, slack: &Slack, out: &mut Vec<Candidate>) {
    let sel = mip::select(lod, s.mip, tex.levels());
    let filter = if sel.minified { s.min } else { s.mag };
    // The cartesian product of every level's alternatives.
    let mut combos: Vec<Vec<(usize, u32, u32, f64)>> = vec![Vec::new()];
    for &(level, weight) in &sel.levels {
        let alts = level_alternatives(&tex.faces[l.face][level], filter, l, slack);
        let mut next = Vec::with_capacity(combos.len() * alts.len());
        for c in &combos {
            for a in &alts {
                let mut taps = c.clone();
                taps.extend(a.iter().map(|&(x, y, w)| (level, x, y, w * weight)));
                next.push(taps);
            }
        }
        combos = next;
    }
    for taps in combos {
        let c = evaluate(tex, l, &taps, slack);
        if !out.contains(&c) {
            out.push(c);
        }
    }
}

/// Every result the f32 texture unit may legitimately give for `sample_texture(tex,
/// sampler, c, lambda)` within `slack`; see the module comment.
pub fn candidates(tex: &Texture, sampler: &Sampler, c: [f64; 3], lambda: f64, slack: Slack) -> Vec<Candidate> {
    let l = lookup(tex, sampler, c);
    let sum = lambda + sampler.lod_bias;
    let mut lods = vec![mip::final_lod(lambda, sampler.lod_bias, sampler.min_lod, sampler.max_lod)];
    if slack.lod > 0.0 && sum.is_finite() {
        for d in [-slack.lod, slack.lod] {
            lods.push(mip::final_lod(sum + d, 0.0, sampler.min_lod, sampler.max_lod));
        }
    }
    let mut out = Vec::new();
    for lod in lods {
        candidates_at_lod(tex, sampler, &l, lod, &slack, &mut out);
    }
    out
}

/// The exact sample (no slack).
pub fn sample(tex: &Texture, sampler: &Sampler, c: [f64; 3], lambda: f64) -> Sample {
    let lod = mip::final_lod(lambda, sampler.lod_bias, sampler.min_lod, sampler.max_lod);
    let l = lookup(tex, sampler, c);
    let mut out = Vec::new();
    candidates_at_lod(tex, sampler, &l, lod, &Slack::NONE, &mut out);
    assert_eq!(out.len(), 1);
    let minified = lod > 0.0;
    let filter = if minified { sampler.min } else { sampler.mag };
    let per = match filter {
        Filter::Nearest => 1,
        Filter::Bilinear => 4,
    };
    let levels = if minified { mip::levels_read(lod, sampler.mip, tex.levels()) } else { 1 };
    Sample { rgba: out[0].lo, lod, minified, taps: per * levels }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_formulas() {
        let m: Vec<u32> = (-6..8).map(|i| wrap(i, 3, Wrap::Mirror)).collect();
        assert_eq!(m, vec![0, 1, 2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0, 1]);
        assert_eq!(wrap(i64::MAX, 3, Wrap::Repeat), (i64::MAX % 3) as u32);
        assert_eq!(wrap(i64::MIN, 4, Wrap::Clamp), 0);
        assert_eq!(wrap(i64::MAX, 4, Wrap::Clamp), 3);
    }

    #[test]
    fn cube_table() {
        assert_eq!(cube_face(1.0, 0.0, 0.0), (0, 0.5, 0.5));
        assert_eq!(cube_face(1.0, 0.0, -1.0), (0, 1.0, 0.5));
        assert_eq!(cube_face(-1.0, 0.5, 1.0), (1, 1.0, 0.25));
        assert_eq!(cube_face(0.0, 2.0, 1.0), (2, 0.5, 0.75));
        assert_eq!(cube_face(0.0, -2.0, 1.0), (3, 0.5, 0.25));
        assert_eq!(cube_face(0.5, 0.0, 1.0), (4, 0.75, 0.5));
        assert_eq!(cube_face(0.5, 0.0, -1.0), (5, 0.25, 0.5));
        // Ties go to x, then y.
        assert_eq!(cube_face(1.0, 1.0, 1.0).0, 0);
        assert_eq!(cube_face(0.0, -1.0, 1.0).0, 3);
        assert_eq!(cube_face(0.0, 0.0, 0.0), (0, 0.5, 0.5));
        assert_eq!(cube_face(f64::NAN, 1.0, 0.0), (0, 0.5, 0.5));
    }

    #[test]
    fn comparisons() {
        assert!(Compare::Less.holds(0.25, 0.5));
        assert!(!Compare::Less.holds(0.5, 0.5));
        assert!(Compare::LessEqual.holds(0.5, 0.5));
        assert!(Compare::NotEqual.holds(f64::NAN, 0.5));
        assert!(!Compare::GreaterEqual.holds(f64::NAN, 0.5));
    }

    #[test]
    fn tents_and_saturation() {
        assert_eq!(tent_taps(0.5, 4, Wrap::Clamp), vec![(0, 1.0)]);
        assert_eq!(tent_taps(1.0, 4, Wrap::Clamp), vec![(0, 0.5), (1, 0.5)]);
        assert_eq!(tent_taps(0.0, 4, Wrap::Repeat), vec![(3, 0.5), (0, 0.5)]);
        assert_eq!(tent_taps(f64::INFINITY, 4, Wrap::Clamp), vec![(3, 1.0)]);
        assert_eq!(tent_taps(f64::NEG_INFINITY, 4, Wrap::Mirror), vec![(wrap(i64::MIN, 4, Wrap::Mirror), 1.0)]);
    }
}
