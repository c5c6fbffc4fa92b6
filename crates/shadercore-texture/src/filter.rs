//! Filtering: wrapping, nearest and bilinear reconstruction within a level,
//! level-of-detail selection across the mip chain, cube-face addressing and
//! depth comparison. Everything here is deterministic f32 arithmetic.

use crate::cube::face_coords;
use crate::image::Image;
use crate::quads::{Quad, QuadLevel};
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

/// [`lod_from_derivatives`] for eight footprints at once, bit for bit.
#[inline]
pub fn lod_from_derivatives8(f: &Footprints8, width: u32, height: u32) -> [f32; 8] {
    use shadercore_math::vector::{log2, max};
    use wide::f32x8;
    let (w, h) = (f32x8::splat(width as f32), f32x8::splat(height as f32));
    let (dudx, dvdx) = (f32x8::new(f.dudx) * w, f32x8::new(f.dvdx) * h);
    let (dudy, dvdy) = (f32x8::new(f.dudy) * w, f32x8::new(f.dvdy) * h);
    let x2 = dudx * dudx + dvdx * dvdx;
    let y2 = dudy * dudy + dvdy * dvdy;
    (f32x8::splat(0.5) * log2(max(x2, y2))).to_array()
}

/// Eight quads' [`Footprint`]s, one array per derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Footprints8 {
    pub dudx: [f32; 8],
    pub dvdx: [f32; 8],
    pub dudy: [f32; 8],
    pub dvdy: [f32; 8],
}

/// The texel index for integer position `i` on an axis of `size` texels.
#[inline]
pub fn wrap_index(i: i64, size: u32, wrap: Wrap) -> u32 {
    let n = size as i64;
    // For a power-of-two size the Euclidean remainder is a mask (two's
    // complement), and an integer division costs tens of cycles.
    let rem = |i: i64, n: i64| if n & (n - 1) == 0 { i & (n - 1) } else { i.rem_euclid(n) };
    match wrap {
        Wrap::Repeat => rem(i, n) as u32,
        Wrap::Clamp => i.clamp(0, n - 1) as u32,
        Wrap::Mirror => {
            let m = rem(i, 2 * n);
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

/// The levels a minified lookup at final LOD `lod` (> 0) reads from a chain
/// whose last level is `last`: one, or a second with its blend weight.
#[inline(always)]
fn mip_levels(mip: MipMode, lod: f32, last: usize) -> (usize, Option<(usize, f32)>) {
    match mip {
        MipMode::None => (0, None),
        // OpenGL: level ⌈λ + ½⌉ − 1, i.e. λ rounded half down, clamped to the chain.
        // Computed as ⌈λ − ½⌉, which is exact in f32 (λ + ½ can round onto an integer).
        MipMode::Nearest => (if lod <= 0.5 { 0 } else { ((lod - 0.5).ceil() as usize).min(last) }, None),
        MipMode::Linear => {
            let d1 = (lod.floor() as usize).min(last);
            if d1 >= last {
                (last, None)
            } else {
                (d1, Some((d1 + 1, lod - lod.floor())))
            }
        }
    }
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
    let per = sampler.min.taps();
    let (level, next) = mip_levels(sampler.mip, lod, tex.levels() - 1);
    let a = filter_level(tex, level, sampler.min, l, touch);
    let (rgba, n) = match next {
        None => (a, per),
        Some((level, f)) => {
            let b = filter_level(tex, level, sampler.min, l, touch);
            let mut out = [0.0; 4];
            for c in 0..4 {
                out[c] = (1.0 - f) * a[c] + f * b[c];
            }
            (out, 2 * per)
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

/// Eight lanes' samples, as [`sample_texture`] gives them.
///
/// Aligned to 32 bytes with `rgba` first, so that returning it in an
/// `Option` copies each channel as the one whole vector it was stored as
/// (a load spanning two stores waits for them to complete).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Samples8 {
    pub rgba: [[f32; 8]; 4],
    pub taps: [u32; 8],
    pub lod: [f32; 8],
    pub minified: [bool; 8],
    /// Whether every lane of the mask read the same levels: then their taps,
    /// minification and LOD bucket (⌊LOD⌋) are the same.
    pub shared: bool,
}

impl Default for Samples8 {
    fn default() -> Self {
        Samples8::EMPTY
    }
}

impl Samples8 {
    /// No lane sampled yet.
    const EMPTY: Samples8 =
        Samples8 { rgba: [[0.0; 8]; 4], taps: [0; 8], lod: [0.0; 8], minified: [false; 8], shared: false };
}

/// Whether [`sample8`] can serve `sampler` on `tex`: a colour texture, no
/// depth comparison, and one filter within levels, bilinear or nearest,
/// both ways.
pub fn sample8_applies(tex: &Texture, sampler: &Sampler) -> bool {
    tex.kind() == TextureKind::Color && sampler.compare.is_none() && sampler.min == sampler.mag
}

/// [`sample_texture`] for the lanes `mask` of eight at once, when
/// [`sample8_applies`]: the same f32 operations in the same order, so every
/// lane's result is bit-identical. What lanes outside `mask` hold is not
/// specified. `None` when a lane leaves the fast path (a level side that is
/// not a power of two, or a coordinate beyond ±2^30 texels): sample those
/// lanes one by one.
///
/// Where every lane reads the same levels (a quad's lanes share their LOD,
/// and neighbouring quads mostly fall in one level pair) the positions are
/// computed as vectors on those levels and each lane's taps on both are
/// filtered and blended in one pass; otherwise each lane finds its own levels.
#[inline]
pub fn sample8(
    tex: &Texture,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    lambda: &[f32; 8],
    mask: u8,
) -> Option<Samples8> {
    let mut out = Samples8::EMPTY;
    sample8_into(tex, sampler, u, v, lambda, mask, &mut out).then_some(out)
}

/// [`sample8`] into `out`, for a caller that keeps one: false where
/// [`sample8`] gives `None` (then `out` holds nothing useful). Returning the
/// samples in an `Option` copied them twice on the way to the registers.
#[inline]
pub fn sample8_into(
    tex: &Texture,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    lambda: &[f32; 8],
    mask: u8,
    out: &mut Samples8,
) -> bool {
    match sampler.min {
        Filter::Bilinear => sample8_with::<Bilinear8>(tex, sampler, u, v, lambda, mask, out).is_some(),
        Filter::Nearest => sample8_with::<Nearest8>(tex, sampler, u, v, lambda, mask, out).is_some(),
    }
}

/// Whether [`sample8_compare_into`] can serve `sampler` on `tex`: depth
/// comparison (a shadow map's percentage-closer filtering, or its hard
/// nearest form) with either filter each way, on a texture of one level that
/// is not a cube map, each side a power of two unless it clamps.
pub fn sample8_compare_applies(tex: &Texture, sampler: &Sampler) -> bool {
    let base = tex.base();
    let side = |size: u32, wrap: Wrap| wrap == Wrap::Clamp || size.is_power_of_two();
    tex.kind() != TextureKind::Cube
        && sampler.compare.is_some()
        && tex.levels() == 1
        && side(base.width(), sampler.wrap_u)
        && side(base.height(), sampler.wrap_v)
}

/// [`sample_texture`] with depth comparison for the lanes `mask` of eight at
/// once, when [`sample8_compare_applies`]: lane l compares `reference[l]`
/// with the depth of each of its taps, and its filter ([`nearest`] or
/// [`bilinear`], the sampler's `min` where its LOD is above 0, else `mag`,
/// as [`sample_face`] chooses) weighs the passes (1) and failures (0) in its
/// operations and order, so every lane's result is bit-identical. What lanes
/// outside `mask` hold is not specified. False when a lane of `mask` is
/// outside the ±2^30-texel window: sample those lanes one by one. One level:
/// every lane reads the base level, whatever its LOD.
#[allow(clippy::too_many_arguments)]
pub fn sample8_compare_into(
    tex: &Texture,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    reference: &[f32; 8],
    lambda: &[f32; 8],
    mask: u8,
    out: &mut Samples8,
) -> bool {
    use wide::f32x8;
    let Some(op) = sampler.compare else {
        return false;
    };
    if mask == 0 {
        *out = Samples8::EMPTY;
        return true;
    }
    let img = tex.base();
    let lod8 = final_lod8(sampler, lambda);
    let lod = lod8.to_array();
    // `sample_face` magnifies where the LOD is at most 0 (so a NaN minifies).
    let magnified = lod8.simd_le(f32x8::splat(0.0));
    let minified = !(magnified.to_bitmask() as u8);
    // The lanes whose filter (min where minified, else mag) is bilinear.
    let bilinear_lanes = match (sampler.min, sampler.mag) {
        (Filter::Bilinear, Filter::Bilinear) => 0xff,
        (Filter::Nearest, Filter::Nearest) => 0,
        (Filter::Bilinear, Filter::Nearest) => minified,
        (Filter::Nearest, Filter::Bilinear) => !minified,
    };
    out.taps = match bilinear_lanes {
        0xff => [Filter::Bilinear.taps(); 8],
        0 => [Filter::Nearest.taps(); 8],
        _ => std::array::from_fn(|l| {
            if bilinear_lanes >> l & 1 != 0 { Filter::Bilinear } else { Filter::Nearest }.taps()
        }),
    };
    out.lod = lod;
    out.minified = std::array::from_fn(|l| minified >> l & 1 != 0);
    // The same LOD gives the same minification, filter and LOD bucket.
    let lead = lod[mask.trailing_zeros() as usize].to_bits();
    out.shared = lanes8(mask).all(|l| lod[l].to_bits() == lead);
    let r = f32x8::new(*reference);
    let (pass, fail) = (f32x8::splat(1.0), f32x8::splat(0.0));
    // `Compare::passes(reference, depth)` on eight lanes, as 1 or 0 (the
    // compare's all-ones mask on 1.0's bits).
    let value = |d: f32x8| match op {
        Compare::Never => fail,
        Compare::Less => r.simd_lt(d) & pass,
        Compare::LessEqual => r.simd_le(d) & pass,
        Compare::Equal => r.simd_eq(d) & pass,
        Compare::NotEqual => r.simd_ne(d) & pass,
        Compare::GreaterEqual => r.simd_ge(d) & pass,
        Compare::Greater => r.simd_gt(d) & pass,
        Compare::Always => pass,
    };
    let at = Compared8 { img, sampler, u, v };
    let on_bilinear = bilinear_lanes & mask;
    let filtered = if on_bilinear == mask {
        at.bilinear(mask, value)
    } else if on_bilinear == 0 {
        at.nearest(mask, value)
    } else {
        // Lanes on both sides of LOD 0 with different filters (min and mag
        // differ): both, then each lane's own.
        let bilinear = if sampler.mag == Filter::Bilinear { magnified } else { !magnified };
        at.bilinear(on_bilinear, value)
            .zip(at.nearest(mask & !on_bilinear, value))
            .map(|(b, n)| (bilinear.select(b.0, n.0), bilinear.select(b.1, n.1)))
    };
    let Some((shade, alpha)) = filtered else {
        return false;
    };
    out.rgba = [shade.to_array(), shade.to_array(), shade.to_array(), alpha.to_array()];
    true
}

/// Eight lanes' comparison lookups on one level ([`sample8_compare_into`]),
/// addressed as colour lookups are ([`taps8`], [`nearest_at8`]): each
/// filter's shade (the weighed passes) and alpha for the lanes `lanes`, or
/// `None` if one of them is outside the ±2^30-texel window. `value` maps a
/// tap's depths to 1 where the comparison passes and 0 where it fails.
struct Compared8<'a> {
    img: &'a Image,
    sampler: &'a Sampler,
    u: &'a [f32; 8],
    v: &'a [f32; 8],
}

impl Compared8<'_> {
    /// The depths at eight indices, each wrapped into the level (a lane
    /// outside the mask too), so the fallback is never read.
    #[inline(always)]
    fn depths(&self, at: [i32; 8]) -> wide::f32x8 {
        let texels = self.img.texels();
        wide::f32x8::new(std::array::from_fn(|l| texels.get(at[l] as usize).map_or(0.0, |t| t[0])))
    }

    /// [`bilinear`]'s operations in its order; alpha weighs four ones.
    #[inline(always)]
    fn bilinear(&self, lanes: u8, value: impl Fn(wide::f32x8) -> wide::f32x8) -> Option<(wide::f32x8, wide::f32x8)> {
        // `taps8`'s addressing, kept in registers: through its `Taps8` (index
        // arrays and weights returned in an Option) a shadow render ran 1%
        // more instructions.
        let ([a1, a3, a2, a4], weights) = bilinear_at8(self.img, self.sampler, self.u, self.v, lanes)?;
        let tap = |at: wide::i32x8| value(self.depths(at.to_array()));
        let (p1, p3, p2, p4) = (tap(a1), tap(a3), tap(a2), tap(a4));
        let pass = wide::f32x8::splat(1.0);
        Some((weights.lerp(p1, p3, p2, p4), weights.lerp(pass, pass, pass, pass)))
    }

    /// [`nearest`]'s one tap; alpha is its 1.
    #[inline(always)]
    fn nearest(&self, lanes: u8, value: impl Fn(wide::f32x8) -> wide::f32x8) -> Option<(wide::f32x8, wide::f32x8)> {
        let at = nearest_at8(self.img, self.sampler, self.u, self.v, lanes)?;
        Some((value(self.depths(at)), wide::f32x8::splat(1.0)))
    }
}

/// A filter within levels that [`sample8_with`] runs on eight lanes.
trait Filter8 {
    /// Texels one level's lookup reads.
    const TAPS: u32;

    /// Every lane of `mask` on `levels` = (level, next), blended with next
    /// where there is one by `blends` = (blend, blend1): `blend[l]` on next,
    /// `blend1[l]` = 1 − that on level. Into `rgba`.
    #[allow(clippy::too_many_arguments)]
    fn same_levels(
        tex: &Texture,
        sampler: &Sampler,
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
        levels: (usize, Option<usize>),
        blends: (&[f32; 8], &[f32; 8]),
        rgba: &mut [[f32; 8]; 4],
    ) -> Option<()>;

    /// The lanes `mask` of (u, v), each on its own level `level[l]`.
    fn per_lane(
        tex: &Texture,
        sampler: &Sampler,
        level: &[usize; 8],
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
    ) -> Option<[[f32; 4]; 8]>;
}

/// [`sample8_into`] with filter `F`: the levels chosen as `sample_face`
/// chooses them, then the lanes on shared levels or each on its own. One
/// instance a filter, out of line: inlined into the core's `sample` (with
/// the nearest filter, 250bcba) it ran diffuse_tex 0.84x as fast, and by way
/// of `sample8_into` (7767cce) 0.95x.
#[inline(never)]
fn sample8_with<F: Filter8>(
    tex: &Texture,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    lambda: &[f32; 8],
    mask: u8,
    out: &mut Samples8,
) -> Option<()> {
    if mask == 0 {
        *out = Samples8::EMPTY;
        return Some(());
    }
    match levels8(tex, sampler, final_lod8(sampler, lambda), mask, F::TAPS, out) {
        Levels8::Same { level, next, blend, blend1 } => {
            F::same_levels(tex, sampler, u, v, mask, (level, next), (&blend, &blend1), &mut out.rgba)?;
        }
        Levels8::PerLane { first, second, blend, two } => {
            let a = F::per_lane(tex, sampler, &first, u, v, mask)?;
            let b = if two == 0 { a } else { F::per_lane(tex, sampler, &second, u, v, two)? };
            blend_lanes(&mut out.rgba, &a, &b, &blend, two, mask);
        }
    }
    Some(())
}

/// Nearest filtering within levels (min and mag): the texel positions as
/// vectors, then each lane reads its one texel a level.
struct Nearest8;

impl Filter8 for Nearest8 {
    const TAPS: u32 = 1;

    #[inline(always)]
    fn same_levels(
        tex: &Texture,
        sampler: &Sampler,
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
        (level, next): (usize, Option<usize>),
        (blend, blend1): (&[f32; 8], &[f32; 8]),
        rgba: &mut [[f32; 8]; 4],
    ) -> Option<()> {
        let a = nearest8(tex.level(0, level), sampler, u, v, mask)?;
        let b = match next {
            Some(n) => Some(nearest8(tex.level(0, n), sampler, u, v, mask)?),
            None => None,
        };
        filter_shared(&a, b.as_ref(), blend, blend1, rgba);
        Some(())
    }

    #[inline(always)]
    fn per_lane(
        tex: &Texture,
        sampler: &Sampler,
        level: &[usize; 8],
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
    ) -> Option<[[f32; 4]; 8]> {
        nearest_per_lane(tex, sampler, level, u, v, mask)
    }
}

/// Eight lanes' RGBA, given as pairs `[k | k + 4]` (k < 4), as four channel
/// vectors, by a transpose in registers rather than 32 scalar stores, which
/// the loads of the channels as vectors had to wait for (store forwarding
/// fails on a load that spans stores).
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
#[inline(always)]
fn channels_of_pairs(pairs: [wide::f32x8; 4]) -> [[f32; 8]; 4] {
    use wide::{f32x4, f32x8};
    let mut rows = [f32x8::ZERO; 8];
    for (k, pair) in pairs.into_iter().enumerate() {
        let [low, high] = wide::bytemuck::cast::<f32x8, [f32x4; 2]>(pair);
        rows[k] = wide::bytemuck::cast::<[f32x4; 2], f32x8>([low, f32x4::ZERO]);
        rows[k + 4] = wide::bytemuck::cast::<[f32x4; 2], f32x8>([high, f32x4::ZERO]);
    }
    let t = f32x8::transpose(rows);
    [t[0].to_array(), t[1].to_array(), t[2].to_array(), t[3].to_array()]
}

/// [`channels_of_pairs`] on AVX: with lanes k and k + 4 side by side in
/// one register, a 4×4 transpose within each half makes every channel one
/// whole register and one whole store.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[inline(always)]
fn channels_of_pairs(pairs: [wide::f32x8; 4]) -> [[f32; 8]; 4] {
    use safe_arch::{m256, shuffle_m256, unpack_hi_m256, unpack_lo_m256};
    use wide::bytemuck::cast;
    let pair = |k: usize| cast::<wide::f32x8, m256>(pairs[k]);
    let (p0, p1, p2, p3) = (pair(0), pair(1), pair(2), pair(3));
    let (rg01, rg23) = (unpack_lo_m256(p0, p1), unpack_lo_m256(p2, p3));
    let (ba01, ba23) = (unpack_hi_m256(p0, p1), unpack_hi_m256(p2, p3));
    [
        cast(shuffle_m256::<0x44>(rg01, rg23)),
        cast(shuffle_m256::<0xEE>(rg01, rg23)),
        cast(shuffle_m256::<0x44>(ba01, ba23)),
        cast(shuffle_m256::<0xEE>(ba01, ba23)),
    ]
}

/// The lanes `mask` of `rgba`: lane l's `a[l]`, blended with `b[l]` by
/// `blend[l]` as [`sample_face`] blends two levels where `two` has lane l.
#[inline(always)]
fn blend_lanes(rgba: &mut [[f32; 8]; 4], a: &[[f32; 4]; 8], b: &[[f32; 4]; 8], blend: &[f32; 8], two: u8, mask: u8) {
    use wide::f32x4;
    for l in lanes8(mask) {
        let value = if two >> l & 1 != 0 {
            blend_levels(f32x4::new(a[l]), f32x4::new(b[l]), blend[l], 1.0 - blend[l]).to_array()
        } else {
            a[l]
        };
        for (channel, value) in rgba.iter_mut().zip(value) {
            channel[l] = value;
        }
    }
}

/// The levels eight lanes read, as `sample_face` chooses each lane's.
enum Levels8 {
    /// Every lane of the mask reads `level`, and `next` blended by
    /// `blend[l]`, the fraction of its LOD (`blend1[l]` = 1 − that).
    Same { level: usize, next: Option<usize>, blend: [f32; 8], blend1: [f32; 8] },
    /// Lane l reads `first[l]`, and where `two` has it `second[l]` blended
    /// by `blend[l]`.
    PerLane { first: [usize; 8], second: [usize; 8], blend: [f32; 8], two: u8 },
}

/// Chooses the levels the lanes `mask` (not empty) read at final LODs
/// `lod8`, and fills in `out`'s LODs, minification, taps (`per` a level)
/// and `shared`, as [`sample_face`] gives them lane by lane.
#[inline(always)]
fn levels8(tex: &Texture, sampler: &Sampler, lod8: wide::f32x8, mask: u8, per: u32, out: &mut Samples8) -> Levels8 {
    use wide::f32x8;
    let last = tex.levels() - 1;
    let lod = lod8.to_array();
    let floor8 = shadercore_math::vector::floor(lod8);
    let minified = lod8.simd_gt(f32x8::splat(0.0)).to_bitmask() as u8 & mask;
    let lead = mask.trailing_zeros() as usize;
    let one_floor = floor8.simd_eq(f32x8::splat(floor8.to_array()[lead])).to_bitmask() as u8 & mask == mask;
    // Every lane reads the levels the lowest lane reads when all are
    // magnified, or all minified with no mips or, trilinear, on one ⌊LOD⌋.
    let same_levels = minified == 0
        || (minified == mask && (sampler.mip == MipMode::None || (sampler.mip == MipMode::Linear && one_floor)));
    if same_levels {
        let (level, next) = if minified == 0 { (0, None) } else { mip_levels(sampler.mip, lod[lead], last) };
        // Every lane magnified, or all on one floor: one LOD bucket.
        out.shared = minified == 0 || one_floor;
        out.taps = [if next.is_some() { 2 * per } else { per }; 8];
        out.lod = lod;
        out.minified = [minified != 0; 8];
        let blend = lod8 - floor8;
        let blend1 = (f32x8::splat(1.0) - blend).to_array();
        return Levels8::Same { level, next: next.map(|(n, _)| n), blend: blend.to_array(), blend1 };
    }
    levels_per_lane(sampler, &lod, last, mask, per, out)
}

/// [`levels8`] where the lanes' levels differ: each lane's own.
#[inline(never)]
fn levels_per_lane(sampler: &Sampler, lod: &[f32; 8], last: usize, mask: u8, per: u32, out: &mut Samples8) -> Levels8 {
    let (mut first, mut second, mut blend, mut two) = ([0usize; 8], [0usize; 8], [0.0f32; 8], 0u8);
    // `out` may hold another call's samples (see `sample8_into`), and the
    // loop below only ever sets `minified`.
    (out.taps, out.lod, out.minified) = ([0; 8], [0.0; 8], [false; 8]);
    for l in lanes8(mask) {
        out.lod[l] = lod[l];
        out.taps[l] = per;
        if lod[l] <= 0.0 {
            continue;
        }
        out.minified[l] = true;
        let (level, next) = mip_levels(sampler.mip, lod[l], last);
        first[l] = level;
        if let Some((level, f)) = next {
            second[l] = level;
            blend[l] = f;
            two |= 1 << l;
            out.taps[l] = 2 * per;
        }
    }
    // The same LOD gives the same levels, taps, minification and LOD bucket.
    let lead = lod[mask.trailing_zeros() as usize].to_bits();
    out.shared = lanes8(mask).all(|l| lod[l].to_bits() == lead);
    Levels8::PerLane { first, second, blend, two }
}

/// Eight lanes of (u, v) read with nearest filtering on one power-of-two
/// level `img`, as [`nearest`] reads them; `None` when `img` is not a power
/// of two or a lane of `mask` is outside the ±2^30-texel window. Lanes
/// outside `mask` read some texel of the level.
#[inline(always)]
fn nearest8(img: &Image, sampler: &Sampler, u: &[f32; 8], v: &[f32; 8], mask: u8) -> Option<[[f32; 4]; 8]> {
    if !is_pow2(img) {
        return None;
    }
    let at = nearest_at8(img, sampler, u, v, mask)?;
    // Every index is wrapped into the level; `& last` lets the bounds check go.
    let texels = img.texels();
    let last = texels.len().wrapping_sub(1);
    Some(std::array::from_fn(|l| texels.get(at[l] as usize & last).copied().unwrap_or([0.0; 4])))
}

/// The texel indices [`nearest`] reads for eight lanes on level `img`,
/// wrapped into it (each side a power of two, or clamped), or `None` when a
/// lane of `mask` is outside the ±2^30 window.
#[inline(always)]
fn nearest_at8(img: &Image, sampler: &Sampler, u: &[f32; 8], v: &[f32; 8], mask: u8) -> Option<[i32; 8]> {
    use wide::i32x8;
    let (w, h) = (img.width() as i32, img.height() as i32);
    let (x, y, inside) = nearest_positions8(u, v, i32x8::splat(w), i32x8::splat(h));
    if inside & mask != mask {
        return None;
    }
    let (x, y) = (wrap8(x, w, sampler.wrap_u), wrap8(y, h, sampler.wrap_v));
    Some((y * i32x8::splat(w) + x).to_array())
}

/// The lanes `mask` of (u, v), each read with nearest filtering on its own
/// level `level[l]`, as [`nearest`] reads them.
fn nearest_per_lane(
    tex: &Texture,
    sampler: &Sampler,
    level: &[usize; 8],
    u: &[f32; 8],
    v: &[f32; 8],
    mask: u8,
) -> Option<[[f32; 4]; 8]> {
    use wide::i32x8;
    let (w, h) = level_sizes(tex, level, mask)?;
    let (x, y, inside) = nearest_positions8(u, v, i32x8::new(w), i32x8::new(h));
    if inside & mask != mask {
        return None;
    }
    let (x, y) = (x.to_array(), y.to_array());
    let mut out = [[0.0f32; 4]; 8];
    for l in lanes8(mask) {
        let img = tex.level(0, level[l]);
        let xi = wrap_pow2(x[l], w[l], sampler.wrap_u) as u32;
        let yi = wrap_pow2(y[l], h[l], sampler.wrap_v) as u32;
        out[l] = img.texel(xi, yi);
    }
    Some(out)
}

/// Bit-identical wrap of [`wrap_index`] for a power-of-two `size` and |i| < 2^30.
#[inline(always)]
fn wrap_pow2(i: i32, size: i32, wrap: Wrap) -> i32 {
    match wrap {
        Wrap::Repeat => i & (size - 1),
        Wrap::Clamp => i.clamp(0, size - 1),
        Wrap::Mirror => {
            let m = i & (2 * size - 1);
            if m < size {
                m
            } else {
                2 * size - 1 - m
            }
        }
    }
}

/// [`wrap_pow2`] on eight lanes, for a power-of-two `size`.
#[inline(always)]
fn wrap8(i: wide::i32x8, size: i32, wrap: Wrap) -> wide::i32x8 {
    use wide::i32x8;
    match wrap {
        Wrap::Repeat => i & i32x8::splat(size - 1),
        Wrap::Clamp => i.max(i32x8::splat(0)).min(i32x8::splat(size - 1)),
        Wrap::Mirror => {
            let m = i & i32x8::splat(2 * size - 1);
            let back = i32x8::splat(2 * size - 1) - m;
            m.simd_lt(i32x8::splat(size)).select(m, back)
        }
    }
}

/// One level's lookups for eight lanes: nearest texels, or bilinear taps
/// addressed either way ([`Taps8`] or [`QuadTaps8`]).
trait LevelTaps8 {
    /// The four channels of lanes `k` and `k + 4` (k < 4) side by side,
    /// `[k | k + 4]`: [`bilinear`]'s operations in its order (or
    /// [`nearest`]'s texels). Two lanes in one register, so that every step
    /// serves both.
    fn filtered_pair(&self, k: usize) -> wide::f32x8;
}

/// Each lane's nearest texel ([`nearest8`]).
impl LevelTaps8 for [[f32; 4]; 8] {
    #[inline(always)]
    fn filtered_pair(&self, k: usize) -> wide::f32x8 {
        wide::bytemuck::cast([self[k], self[k + 4]])
    }
}

/// Every lane filtered on level `a`, blended with level `b` where there is
/// one (`blend[l]` on `b`, `blend1[l]` = 1 − that on `a`), into `rgba`. All
/// eight lanes, without a branch per lane: an inactive lane's addresses are
/// wrapped into the level too, so it reads some texel, and the caller drops it.
///
/// By pairs of lanes k and k + 4 in one register, the layout
/// [`channels_of_pairs`] transposes from: one blend for two lanes.
#[inline(always)]
fn filter_shared<T: LevelTaps8>(a: &T, b: Option<&T>, blend: &[f32; 8], blend1: &[f32; 8], rgba: &mut [[f32; 8]; 4]) {
    use wide::f32x8;
    let (f, f1) = (f32x8::new(*blend), f32x8::new(*blend1));
    let mut pairs = [f32x8::ZERO; 4];
    for (k, pair) in pairs.iter_mut().enumerate() {
        let near = a.filtered_pair(k);
        // [`blend_levels`] on both lanes.
        *pair = match b {
            Some(b) => pair_splat(f1, k) * near + pair_splat(f, k) * b.filtered_pair(k),
            None => near,
        };
    }
    *rgba = channels_of_pairs(pairs);
}

/// Lanes k and k + 4 (k < 4) of `x`, each four times: `[x_k ×4 | x_(k+4) ×4]`.
#[inline(always)]
fn pair_splat(x: wide::f32x8, k: usize) -> wide::f32x8 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use safe_arch::{m256i, shuffle_av_f32_all_m256};
        use wide::bytemuck::cast;
        let (a, b) = (k as i32, k as i32 + 4);
        cast(shuffle_av_f32_all_m256(cast(x), m256i::from([a, a, a, a, b, b, b, b])))
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let x = x.to_array();
        let (a, b) = (x[k], x[k + 4]);
        wide::f32x8::new([a, a, a, a, b, b, b, b])
    }
}

/// One level's bilinear taps for eight lanes: the four texels' indices
/// (p1 top-left, p3 its right neighbour, p2 below p1, p4 diagonal) and the
/// weights, as [`bilinear`] computes them.
struct Taps8<'a> {
    texels: &'a [[f32; 4]],
    at: [[i32; 8]; 4],
    w: Weights8,
}

/// Eight lanes' bilinear weights: the fractions s and t of the positions,
/// and 1 − s and 1 − t, each taken once for the eight lanes.
struct Weights8 {
    s: wide::f32x8,
    s1: wide::f32x8,
    t: wide::f32x8,
    t1: wide::f32x8,
}

impl Weights8 {
    #[inline(always)]
    fn of(p: &Positions8) -> Weights8 {
        let (s, t, one) = (p.x - p.fx, p.y - p.fy, wide::f32x8::splat(1.0));
        Weights8 { s, s1: one - s, t, t1: one - t }
    }

    /// [`bilinear`]'s weighting of each lane's four taps (one value a lane
    /// in each of p1, p3, p2, p4), in its order.
    #[inline(always)]
    fn lerp(&self, p1: wide::f32x8, p3: wide::f32x8, p2: wide::f32x8, p4: wide::f32x8) -> wide::f32x8 {
        let top = self.s1 * p1 + self.s * p3;
        let bottom = self.s1 * p2 + self.s * p4;
        self.t1 * top + self.t * bottom
    }
}

impl LevelTaps8 for Taps8<'_> {
    /// Each tap of both lanes in one register: [`lerp2`] on two lanes.
    #[inline(always)]
    fn filtered_pair(&self, k: usize) -> wide::f32x8 {
        use wide::bytemuck::cast;
        use wide::f32x8;
        // The level is a power of two in texels and every index is wrapped
        // into it, so `& last` changes none; it lets the compiler drop the
        // bounds check (an eighth of the sampler's cost when it was `get`).
        let last = self.texels.len().wrapping_sub(1);
        let fetch = |i: i32| self.texels.get(i as usize & last).copied().unwrap_or([0.0; 4]);
        let tap = |p: usize| cast::<[[f32; 4]; 2], f32x8>([fetch(self.at[p][k]), fetch(self.at[p][k + 4])]);
        let (p1, p3, p2, p4) = (tap(0), tap(1), tap(2), tap(3));
        let w = &self.w;
        let (s, s1) = (pair_splat(w.s, k), pair_splat(w.s1, k));
        let top = s1 * p1 + s * p3;
        let bottom = s1 * p2 + s * p4;
        pair_splat(w.t1, k) * top + pair_splat(w.t, k) * bottom
    }
}

/// [`bilinear`]'s weighting of one lane's four taps, the channels side by
/// side, with weights `[s, 1 − s, t, 1 − t]`.
#[inline(always)]
fn lerp2(p1: wide::f32x4, p3: wide::f32x4, p2: wide::f32x4, p4: wide::f32x4, w: [f32; 4]) -> wide::f32x4 {
    use wide::f32x4;
    let [s, s1, t, t1] = w.map(f32x4::splat);
    let top = s1 * p1 + s * p3;
    let bottom = s1 * p2 + s * p4;
    t1 * top + t * bottom
}

/// [`sample_face`]'s blend of two levels, weight `f` on the second and
/// `f1` = 1 − f on the first.
#[inline(always)]
fn blend_levels(a: wide::f32x4, b: wide::f32x4, f: f32, f1: f32) -> wide::f32x4 {
    let (f, f1) = (wide::f32x4::splat(f), wide::f32x4::splat(f1));
    f1 * a + f * b
}

/// Eight lanes' texel positions on a level: x = u·w − ½ and its floor (y
/// likewise), and the lanes within ±2^30 texels, where the fraction is finite
/// and the i32 index exact.
struct Positions8 {
    x: wide::f32x8,
    y: wide::f32x8,
    fx: wide::f32x8,
    fy: wide::f32x8,
    inside: u8,
}

#[inline(always)]
fn positions8(u: &[f32; 8], v: &[f32; 8], w: wide::i32x8, h: wide::i32x8) -> Positions8 {
    use shadercore_math::vector::floor;
    use wide::f32x8;
    let x = sanitize8(f32x8::new(*u)) * w.round_float() - f32x8::splat(0.5);
    let y = sanitize8(f32x8::new(*v)) * h.round_float() - f32x8::splat(0.5);
    let (fx, fy) = (floor(x), floor(y));
    Positions8 { x, y, fx, fy, inside: inside8(fx, fy) }
}

/// [`nearest`]'s texel positions ⌊u·w⌋ and ⌊v·h⌋ on eight lanes, as i32,
/// with the lanes inside the ±2^30 window (see [`inside8`]).
#[inline(always)]
fn nearest_positions8(u: &[f32; 8], v: &[f32; 8], w: wide::i32x8, h: wide::i32x8) -> (wide::i32x8, wide::i32x8, u8) {
    use shadercore_math::vector::floor;
    use wide::f32x8;
    let fx = floor(sanitize8(f32x8::new(*u)) * w.round_float());
    let fy = floor(sanitize8(f32x8::new(*v)) * h.round_float());
    (fx.trunc_int(), fy.trunc_int(), inside8(fx, fy))
}

/// [`sanitize`] on eight lanes.
#[inline(always)]
fn sanitize8(x: wide::f32x8) -> wide::f32x8 {
    x.simd_ne(x).select(wide::f32x8::splat(0.0), x)
}

/// The lanes whose floored positions are within ±2^30 texels, where the i32
/// index is exact and [`wrap_pow2`] agrees with [`wrap_index`].
#[inline(always)]
fn inside8(fx: wide::f32x8, fy: wide::f32x8) -> u8 {
    let limit = wide::f32x8::splat(1_073_741_824.0);
    (fx.abs().simd_lt(limit) & fy.abs().simd_lt(limit)).to_bitmask() as u8
}

/// Every lane of `mask` addressed on one level `img` (a power-of-two level):
/// the addresses as vectors. `None` when a lane is outside the ±2^30 window.
#[inline(always)]
fn taps8<'a>(img: &'a Image, sampler: &Sampler, u: &[f32; 8], v: &[f32; 8], mask: u8) -> Option<Taps8<'a>> {
    let (at, w) = bilinear_at8(img, sampler, u, v, mask)?;
    Some(Taps8 { texels: img.texels(), at: at.map(|a| a.to_array()), w })
}

/// The texel indices of [`bilinear`]'s four taps (p1, p3, p2, p4) for eight
/// lanes on level `img`, each wrapped into it, and their weights; `None`
/// when a lane of `mask` is outside the ±2^30 window.
#[inline(always)]
fn bilinear_at8(
    img: &Image,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    mask: u8,
) -> Option<([wide::i32x8; 4], Weights8)> {
    use wide::i32x8;
    let (w, h, p) = level_positions8(img, u, v, mask)?;
    let (x0, y0) = (p.fx.trunc_int(), p.fy.trunc_int());
    let one = i32x8::splat(1);
    let (xi0, xi1) = (wrap8(x0, w, sampler.wrap_u), wrap8(x0 + one, w, sampler.wrap_u));
    let (yi0, yi1) = (wrap8(y0, h, sampler.wrap_v), wrap8(y0 + one, h, sampler.wrap_v));
    let wv = i32x8::splat(w);
    let (row0, row1) = (yi0 * wv, yi1 * wv);
    Some(([row0 + xi0, row0 + xi1, row1 + xi0, row1 + xi1], Weights8::of(&p)))
}

/// The lanes' bilinear positions on level `img` (its width and height
/// beside them), or `None` when a lane of `mask` is outside the ±2^30 window.
#[inline(always)]
fn level_positions8(img: &Image, u: &[f32; 8], v: &[f32; 8], mask: u8) -> Option<(i32, i32, Positions8)> {
    use wide::i32x8;
    let (w, h) = (img.width() as i32, img.height() as i32);
    let p = positions8(u, v, i32x8::splat(w), i32x8::splat(h));
    (p.inside & mask == mask).then_some((w, h, p))
}

/// One level's bilinear lookups for eight lanes through its footprint
/// records ([`crate::quads`]): each lane's record and its weights.
struct QuadTaps8<'a> {
    quads: &'a [Quad],
    at: [i32; 8],
    w: Weights8,
}

/// The record's `[p1 | p2]` and `[p3 | p4]` lerped by s give a lane's
/// `[top | bottom]`; both lanes' tops and both bottoms, each in one
/// register, are lerped by t together. Every lane's column and row are
/// wrapped into the level's records, so `no_record` is never called; as a
/// cold branch the check costs a compare a record, where `get(..).map_or(..)`
/// took two conditional moves more (2.6% of diffuse_tex's instructions).
impl LevelTaps8 for QuadTaps8<'_> {
    #[inline(always)]
    fn filtered_pair(&self, k: usize) -> wide::f32x8 {
        use wide::bytemuck::cast;
        use wide::{f32x4, f32x8};
        let rows = |l: usize| {
            let q = match self.quads.get(self.at[l] as usize) {
                Some(q) => q,
                None => no_record(),
            };
            let [lo, hi] = cast::<[[f32; 4]; 4], [f32x8; 2]>(q.0);
            let (s, s1) = (self.w.s.to_array(), self.w.s1.to_array());
            f32x8::splat(s1[l]) * lo + f32x8::splat(s[l]) * hi
        };
        let [top_k, bottom_k] = cast::<f32x8, [f32x4; 2]>(rows(k));
        let [top_m, bottom_m] = cast::<f32x8, [f32x4; 2]>(rows(k + 4));
        let (tops, bottoms) =
            (cast::<[f32x4; 2], f32x8>([top_k, top_m]), cast::<[f32x4; 2], f32x8>([bottom_k, bottom_m]));
        pair_splat(self.w.t1, k) * tops + pair_splat(self.w.t, k) * bottoms
    }
}

/// What a record index outside the level would read (none is: see
/// `QuadTaps8`'s `filtered`); cold, so that the check stays a branch.
#[cold]
fn no_record() -> &'static Quad {
    debug_assert!(false, "a footprint record index outside its level");
    static NONE: Quad = Quad([[0.0; 4]; 4]);
    &NONE
}

/// The record column of integer position `i` (x0 or y0) on an axis of
/// `size` texels (a power of two) under `wrap`: the inverse of
/// `quads::taps_of_column`.
#[inline(always)]
fn quad_column8(i: wide::i32x8, size: i32, wrap: Wrap) -> wide::i32x8 {
    use wide::i32x8;
    match wrap {
        Wrap::Repeat => i & i32x8::splat(size - 1),
        Wrap::Mirror => i & i32x8::splat(2 * size - 1),
        Wrap::Clamp => i.max(i32x8::splat(-1)).min(i32x8::splat(size - 1)) + i32x8::splat(1),
    }
}

/// [`quad_column8`] for one position (for the tests).
#[cfg(test)]
pub(crate) fn quad_column(i: i32, size: i32, wrap: Wrap) -> i32 {
    quad_column8(wide::i32x8::splat(i), size, wrap).to_array()[0]
}

/// [`taps8`] through the level's footprint records `level`.
#[inline(always)]
fn quad_taps8<'a>(
    level: &'a QuadLevel,
    img: &Image,
    sampler: &Sampler,
    u: &[f32; 8],
    v: &[f32; 8],
    mask: u8,
) -> Option<QuadTaps8<'a>> {
    use wide::i32x8;
    let (w, h, p) = level_positions8(img, u, v, mask)?;
    let col = quad_column8(p.fx.trunc_int(), w, sampler.wrap_u);
    let row = quad_column8(p.fy.trunc_int(), h, sampler.wrap_v);
    Some(QuadTaps8 {
        quads: &level.quads,
        at: (row * i32x8::splat(level.cols as i32) + col).to_array(),
        w: Weights8::of(&p),
    })
}

fn is_pow2(img: &Image) -> bool {
    img.width().is_power_of_two() && img.height().is_power_of_two()
}

/// The width and height of lane l's level `level[l]`, for the lanes `mask`
/// (1 elsewhere); `None` if one is not a power of two.
fn level_sizes(tex: &Texture, level: &[usize; 8], mask: u8) -> Option<([i32; 8], [i32; 8])> {
    let (mut w, mut h) = ([1i32; 8], [1i32; 8]);
    for l in lanes8(mask) {
        let img = tex.level(0, level[l]);
        if !is_pow2(img) {
            return None;
        }
        (w[l], h[l]) = (img.width() as i32, img.height() as i32);
    }
    Some((w, h))
}

/// The lanes `mask` of (u, v) bilinearly filtered, each on its own level
/// `level[l]`, in [`bilinear`]'s operations and order.
fn bilinear_per_lane(
    tex: &Texture,
    sampler: &Sampler,
    level: &[usize; 8],
    u: &[f32; 8],
    v: &[f32; 8],
    mask: u8,
) -> Option<[[f32; 4]; 8]> {
    use wide::{f32x4, i32x8};
    let (w, h) = level_sizes(tex, level, mask)?;
    let Positions8 { x, y, fx, fy, inside } = positions8(u, v, i32x8::new(w), i32x8::new(h));
    if inside & mask != mask {
        return None;
    }
    let (s, t) = ((x - fx).to_array(), (y - fy).to_array());
    let (x0, y0) = (fx.trunc_int().to_array(), fy.trunc_int().to_array());
    let mut out = [[0.0f32; 4]; 8];
    for l in lanes8(mask) {
        let img = tex.level(0, level[l]);
        let xi0 = wrap_pow2(x0[l], w[l], sampler.wrap_u) as u32;
        let xi1 = wrap_pow2(x0[l] + 1, w[l], sampler.wrap_u) as u32;
        let yi0 = wrap_pow2(y0[l], h[l], sampler.wrap_v) as u32;
        let yi1 = wrap_pow2(y0[l] + 1, h[l], sampler.wrap_v) as u32;
        let texel = |x: u32, y: u32| f32x4::new(img.texel(x, y));
        let w = [s[l], 1.0 - s[l], t[l], 1.0 - t[l]];
        out[l] = lerp2(texel(xi0, yi0), texel(xi1, yi0), texel(xi0, yi1), texel(xi1, yi1), w).to_array();
    }
    Some(out)
}

/// The set lanes of an eight-lane mask, lowest first.
#[inline(always)]
fn lanes8(mask: u8) -> impl Iterator<Item = usize> {
    let mut m = mask;
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            l
        })
    })
}

/// [`final_lod`] on eight lanes, bit for bit.
#[inline(always)]
fn final_lod8(sampler: &Sampler, lambda: &[f32; 8]) -> wide::f32x8 {
    use shadercore_math::vector::{max, min};
    use wide::f32x8;
    let l = f32x8::new(*lambda) + f32x8::splat(sampler.lod_bias);
    let l = l.simd_ne(l).select(f32x8::splat(0.0), l);
    min(max(l, f32x8::splat(sampler.min_lod)), f32x8::splat(sampler.max_lod))
}

/// Bilinear filtering within levels: on shared levels through the texture's
/// footprint records where it has them ([`QuadTaps8`]), else by four wrapped
/// indices a level ([`Taps8`]).
struct Bilinear8;

impl Filter8 for Bilinear8 {
    const TAPS: u32 = 4;

    #[inline(always)]
    fn same_levels(
        tex: &Texture,
        sampler: &Sampler,
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
        (level, next): (usize, Option<usize>),
        (blend, blend1): (&[f32; 8], &[f32; 8]),
        rgba: &mut [[f32; 8]; 4],
    ) -> Option<()> {
        let (a, b) = (tex.level(0, level), next.map(|n| tex.level(0, n)));
        if !is_pow2(a) || b.is_some_and(|b| !is_pow2(b)) {
            return None;
        }
        if let Some(quads) = tex.quads(sampler.wrap_u, sampler.wrap_v) {
            let at = |level: usize, img: &Image| quad_taps8(&quads.levels[level], img, sampler, u, v, mask);
            let a = at(level, a)?;
            let b = match (next, b) {
                (Some(n), Some(b)) => Some(at(n, b)?),
                _ => None,
            };
            filter_shared(&a, b.as_ref(), blend, blend1, rgba);
        } else {
            let a = taps8(a, sampler, u, v, mask)?;
            let b = match b {
                Some(b) => Some(taps8(b, sampler, u, v, mask)?),
                None => None,
            };
            filter_shared(&a, b.as_ref(), blend, blend1, rgba);
        }
        Some(())
    }

    #[inline(always)]
    fn per_lane(
        tex: &Texture,
        sampler: &Sampler,
        level: &[usize; 8],
        u: &[f32; 8],
        v: &[f32; 8],
        mask: u8,
    ) -> Option<[[f32; 4]; 8]> {
        bilinear_per_lane(tex, sampler, level, u, v, mask)
    }
}
