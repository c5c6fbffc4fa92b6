//! The arithmetic of the ISA, defined once in scalar form ([`scalar`]) and
//! once over `wide` vectors ([`vector`]); the two agree bit for bit (tested).
//!
//! Everything here is deterministic across platforms: no fused multiply-add
//! (wide's `mul_add` fuses only where the target has FMA), no libm calls.
//! `exp2` and `log2` are Cephes' single-precision polynomials, within 2 ulp
//! of the exact result (tested against f64); `sin` and `cos` are Cephes'
//! `sinf`/`cosf` (octant range reduction in three parts, then one of two
//! short polynomials on [-π/4, π/4]).

use wide::{f32x8, i32x8, u32x8};

const EXP2_P: [f32; 6] = [1.535_336_2e-4, 1.339_887_4e-3, 9.618_437e-3, 5.550_332_5e-2, 2.402_264_8e-1, 6.931_472e-1];
const LOG2_P: [f32; 9] = [
    7.037_683_6e-2,
    -1.151_461_1e-1,
    1.167_699_9e-1,
    -1.242_014_1e-1,
    1.424_932_3e-1,
    -1.666_805_8e-1,
    2.000_071_4e-1,
    -2.499_999_4e-1,
    3.333_333e-1,
];
const LOG2EA: f32 = 0.442_695_04;
const SQRT_HALF: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// sin/cos (Cephes `sinf.c`): 4/π, π/4 split into three parts whose products
/// with the octant number are exact up to [`SIN_LOSSTH`], π/4 in one part for
/// larger arguments, and the polynomials for sin and cos on [-π/4, π/4].
const FOPI: f32 = 1.273_239_5;
const DP1: f32 = 0.785_156_25;
const DP2: f32 = 2.418_756_5e-4;
const DP3: f32 = 3.774_895e-8;
const PIO4F: f32 = std::f32::consts::FRAC_PI_4;
/// Up to this |a| the range reduction is exact to f32 rounding.
pub const SIN_LOSSTH: f32 = 8192.0;
/// Beyond this |a| (2^24 - 1) sin and cos return 0, as Cephes does.
pub const SIN_T24M1: f32 = 16_777_215.0;
const SIN_P: [f32; 3] = [-1.951_529_6e-4, 8.332_161e-3, -1.666_665_5e-1];
const COS_P: [f32; 3] = [2.443_315_7e-5, -1.388_731_6e-3, 4.166_664_6e-2];

/// The largest f32 below 1: `fract` never returns 1.
pub const BELOW_ONE: f32 = 0.999_999_94;

/// Scalar definitions: the specification, used by the scalar interpreter.
pub mod scalar {
    use super::*;

    fn pow2i(k: i32) -> f32 {
        f32::from_bits(((k + 127) as u32) << 23)
    }

    /// `poly` (highest power first) at x by Horner's rule, in its order.
    pub(crate) fn horner(poly: &[f32], x: f32) -> f32 {
        poly[1..].iter().fold(poly[0], |p, &c| p * x + c)
    }

    pub fn exp2(x: f32) -> f32 {
        exp2_with(x, &EXP2_P)
    }

    /// exp2 with the polynomial `poly` for 2^f on [-½, ½] (Horner, then 1 + p·f):
    /// the range reduction and the special values every precision shares.
    pub(crate) fn exp2_with(x: f32, poly: &[f32]) -> f32 {
        if x.is_nan() {
            return x;
        }
        if x >= 128.0 {
            return f32::INFINITY;
        }
        if x < -150.0 {
            return 0.0;
        }
        let n = (x + 0.5).floor();
        let f = x - n;
        let p = 1.0 + horner(poly, f) * f;
        let n = n as i32;
        let n1 = n >> 1;
        let n2 = n - n1;
        p * pow2i(n1) * pow2i(n2)
    }

    /// log2's range reduction, shared by every precision: x = 2^e·(1 + u) with
    /// u in [√½ − 1, √2 − 1), or the special value for NaN, negatives, 0 and +Inf.
    pub(crate) fn log2_reduce(x: f32) -> Result<(f32, i32), f32> {
        if x.is_nan() || x < 0.0 {
            return Err(f32::NAN);
        }
        if x == 0.0 {
            return Err(f32::NEG_INFINITY);
        }
        if x == f32::INFINITY {
            return Err(x);
        }
        let (x, adj) = if x < f32::MIN_POSITIVE { (x * 8_388_608.0, -23) } else { (x, 0) };
        let bits = x.to_bits();
        let mut e = ((bits >> 23) & 0xff) as i32 - 126 + adj;
        let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
        let u = if m < SQRT_HALF {
            e -= 1;
            m + m - 1.0
        } else {
            m - 1.0
        };
        Ok((u, e))
    }

    pub fn log2(x: f32) -> f32 {
        let (m, e) = match log2_reduce(x) {
            Ok(r) => r,
            Err(special) => return special,
        };
        let z = m * m;
        let y = m * (z * horner(&LOG2_P, m)) - 0.5 * z;
        let mut r = y * LOG2EA;
        r += m * LOG2EA;
        r += y;
        r += m;
        r + e as f32
    }

    pub fn pow(a: f32, b: f32) -> f32 {
        pow_with(a, b, exp2, log2)
    }

    /// pow as exp2(b·log2(a)) with the given exp2 and log2, and its rules:
    /// pow(a, 0) = pow(1, b) = 1, and one NaN for every NaN result (which
    /// payload b·log2(a) keeps depends on the compiler's operand order).
    pub(crate) fn pow_with(a: f32, b: f32, exp2: fn(f32) -> f32, log2: fn(f32) -> f32) -> f32 {
        if b == 0.0 || a == 1.0 {
            1.0
        } else {
            let r = exp2(b * log2(a));
            if r.is_nan() {
                f32::NAN
            } else {
                r
            }
        }
    }

    /// Cephes' octant reduction of a finite a in [0, 2^24): (z, j) with z in
    /// about [-π/4, π/4] and a = j·π/4 + z, j even in 0..8 (the octant pair).
    fn sincos_reduce(a: f32) -> (f32, i32) {
        let j = (FOPI * a) as i32;
        let odd = j & 1;
        let y = j as f32 + odd as f32;
        let j = (j + odd) & 7;
        let z = if a > SIN_LOSSTH { a - y * PIO4F } else { ((a - y * DP1) - y * DP2) - y * DP3 };
        (z, j)
    }

    fn sin_poly(z: f32) -> f32 {
        let zz = z * z;
        horner(&SIN_P, zz) * zz * z + z
    }

    fn cos_poly(z: f32) -> f32 {
        let zz = z * z;
        let y = horner(&COS_P, zz) * zz * zz;
        let y = y - 0.5 * zz;
        y + 1.0
    }

    /// sin(a), Cephes `sinf`: NaN → NaN, ±Inf → NaN, |a| > 2^24 - 1 → +0.
    pub fn sin(x: f32) -> f32 {
        sin_or_cos(x, false)
    }

    /// cos(a), Cephes `cosf`: NaN → NaN, ±Inf → NaN, |a| > 2^24 - 1 → +0.
    pub fn cos(x: f32) -> f32 {
        sin_or_cos(x, true)
    }

    /// sin (or cos, a quarter turn on): the octant `j` of the reduced
    /// argument picks the polynomial and the sign.
    fn sin_or_cos(x: f32, cosine: bool) -> f32 {
        if x.is_nan() {
            return x;
        }
        let a = x.abs();
        if a == f32::INFINITY {
            return f32::NAN;
        }
        if a > SIN_T24M1 {
            return 0.0;
        }
        let (z, j) = sincos_reduce(a);
        let swap = (j & 2 != 0) != cosine;
        let r = if swap { cos_poly(z) } else { sin_poly(z) };
        // sin is odd: its sign follows x; cos is even: it flips where the quadrant swaps.
        let negative = if cosine { j & 2 != 0 } else { x.is_sign_negative() };
        if (j & 4 != 0) != negative {
            -r
        } else {
            r
        }
    }

    pub fn max(a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else if b > a || a.is_nan() {
            b
        } else if b.is_nan() {
            a
        } else {
            f32::from_bits(a.to_bits() & b.to_bits())
        }
    }

    pub fn min(a: f32, b: f32) -> f32 {
        if a < b {
            a
        } else if b < a || a.is_nan() {
            b
        } else if b.is_nan() {
            a
        } else {
            f32::from_bits(a.to_bits() | b.to_bits())
        }
    }

    pub fn clmp(x: f32, lo: f32, hi: f32) -> f32 {
        min(max(x, lo), hi)
    }

    pub fn fract(x: f32) -> f32 {
        let r = x - x.floor();
        if r >= 1.0 {
            BELOW_ONE
        } else {
            r
        }
    }

    pub fn rsq(x: f32) -> f32 {
        1.0 / x.sqrt()
    }

    pub fn bool(b: bool) -> f32 {
        if b {
            1.0
        } else {
            0.0
        }
    }
}

/// The same functions over eight lanes.
pub mod vector {
    use super::*;

    #[inline(always)]
    fn splat(x: f32) -> f32x8 {
        f32x8::splat(x)
    }

    #[inline(always)]
    fn bits(x: f32x8) -> u32x8 {
        bytemuck_cast(x)
    }

    #[inline(always)]
    fn bytemuck_cast<A: wide::bytemuck::Pod, B: wide::bytemuck::Pod>(a: A) -> B {
        wide::bytemuck::cast(a)
    }

    #[inline(always)]
    pub fn neg(x: f32x8) -> f32x8 {
        x ^ splat(-0.0)
    }

    #[inline(always)]
    pub fn abs(x: f32x8) -> f32x8 {
        x & splat(f32::from_bits(0x7fff_ffff))
    }

    /// `f32::floor` lane by lane, bit for bit, without SSE4.1's `roundps`
    /// (wide falls back to eight libm calls there): truncate through i32,
    /// step down where that rounded up; |x| ≥ 2^23, NaN and ±0 are their own floor.
    #[inline(always)]
    pub fn floor(x: f32x8) -> f32x8 {
        if cfg!(target_feature = "sse4.1") {
            x.floor()
        } else {
            let t = x.trunc_int().round_float();
            let t = t.simd_gt(x).select(t - splat(1.0), t);
            let keep = abs(x).simd_lt(splat(8_388_608.0)) & x.simd_ne(splat(0.0));
            // NaN passes through unchanged, as glibc's floorf leaves it
            // (SSE4.1's roundps quiets it, and so does the scalar roundss then).
            keep.select(t, x)
        }
    }

    /// 2^k for integer k in [-126, 127] held in an i32x8.
    #[inline(always)]
    fn pow2i(k: i32x8) -> f32x8 {
        bytemuck_cast((k + i32x8::splat(127)) << 23)
    }

    /// Eight copies of each coefficient, for [`opaque`].
    pub(crate) const fn splats<const K: usize>(c: [f32; K]) -> [[f32; 8]; K] {
        let mut out = [[0.0; 8]; K];
        let mut k = 0;
        while k < K {
            out[k] = [c[k]; 8];
            k += 1;
        }
        out
    }

    /// A table aligned to 32 bytes, so that no coefficient of eight f32s
    /// straddles a cache line (and SSE2, which cannot take an unaligned
    /// memory operand, may still fold the load).
    #[repr(C, align(32))]
    pub(crate) struct Aligned<T>(pub(crate) T);

    static EXP2_V: Aligned<[[f32; 8]; 6]> = Aligned(splats(EXP2_P));
    static LOG2_V: Aligned<[[f32; 8]; 9]> = Aligned(splats(LOG2_P));

    /// A table of splatted coefficients behind a reference the compiler
    /// cannot see through, so that each is an operand read from memory
    /// (`vmulps mem, ...`) instead of a broadcast into a register of its own
    /// before the instruction: the polynomials have more constants than
    /// AVX2 has registers, and LLVM rebroadcast most of them on every chunk.
    #[inline(always)]
    pub(crate) fn opaque<T>(table: &'static Aligned<T>) -> &'static T {
        &std::hint::black_box(table).0
    }

    /// [`scalar::horner`](super::scalar) over eight lanes, on splatted
    /// coefficients.
    #[inline(always)]
    pub(crate) fn horner<const K: usize>(poly: &[[f32; 8]; K], x: f32x8) -> f32x8 {
        poly[1..].iter().fold(f32x8::from(poly[0]), |p, &c| p * x + f32x8::from(c))
    }

    /// sin's and cos's constants, splatted, for [`opaque`].
    struct SinCos {
        t24m1: [f32; 8],
        fopi: [f32; 8],
        dp: [[f32; 8]; 3],
        lossth: [f32; 8],
        pio4f: [f32; 8],
        sin_p: [[f32; 8]; 3],
        cos_p: [[f32; 8]; 3],
    }

    static SINCOS_V: Aligned<SinCos> = Aligned(SinCos {
        t24m1: [SIN_T24M1; 8],
        fopi: [FOPI; 8],
        dp: splats([DP1, DP2, DP3]),
        lossth: [SIN_LOSSTH; 8],
        pio4f: [PIO4F; 8],
        sin_p: splats(SIN_P),
        cos_p: splats(COS_P),
    });

    #[inline(always)]
    pub fn exp2(x: f32x8) -> f32x8 {
        exp2_with(x, opaque(&EXP2_V))
    }

    /// [`scalar::exp2_with`](super::scalar) over eight lanes.
    #[inline(always)]
    pub(crate) fn exp2_with<const K: usize>(x: f32x8, poly: &[[f32; 8]; K]) -> f32x8 {
        // Clamped to 128 above, the arithmetic itself gives the scalar's
        // limit there, with no select: f = 0, p = 1 and 2^64·2^64 overflows
        // to +Inf. Lanes below -150 (which give +0) compute on 0 instead of
        // on a bound: there the last product would underflow, and an
        // underflow is a microcode assist on x86 (`pow(0, b)`, and lanes an
        // `if` masks off, hit it). On x86, minps (`fast_min`) returns the
        // bound where x is NaN; elsewhere the lane may stay NaN. Either way
        // it takes x back at the end.
        let tiny = x.simd_lt(splat(-150.0));
        let xc = tiny.select(splat(0.0), x.fast_min(splat(128.0)));
        let n = floor(xc + splat(0.5));
        let f = xc - n;
        let p = splat(1.0) + horner(poly, f) * f;
        // n is an integer in [-150, 128] (or, off x86, NaN in a NaN lane,
        // which the end replaces): the plain conversion, no saturation.
        let ni = n.fast_trunc_int();
        let n1 = ni >> 1;
        let n2 = ni - n1;
        let r = p * pow2i(n1) * pow2i(n2);
        let r = tiny.select(splat(0.0), r);
        x.simd_ne(x).select(x, r)
    }

    /// [`scalar::log2_reduce`](super::scalar) over eight lanes: (u, e); the
    /// special values are applied afterwards by [`log2_specials`].
    #[inline(always)]
    pub(crate) fn log2_reduce(x: f32x8) -> (f32x8, i32x8) {
        let denormal = x.simd_lt(splat(f32::MIN_POSITIVE));
        let xs = denormal.select(x * splat(8_388_608.0), x);
        let adj: i32x8 = bytemuck_cast(denormal & bytemuck_cast::<i32x8, f32x8>(i32x8::splat(-23)));
        let b = bits(xs);
        let e_bits: i32x8 = bytemuck_cast((b >> 23) & u32x8::splat(0xff));
        let e = e_bits - i32x8::splat(126) + adj;
        let m: f32x8 = bytemuck_cast((b & u32x8::splat(0x007f_ffff)) | u32x8::splat(0x3f00_0000));
        let low = m.simd_lt(splat(SQRT_HALF));
        let e = e - bytemuck_cast::<f32x8, i32x8>(low & bytemuck_cast::<i32x8, f32x8>(i32x8::splat(1)));
        (low.select(m + m - splat(1.0), m - splat(1.0)), e)
    }

    /// log2's results for NaN, negatives (NaN), 0 (−Inf) and +Inf (+Inf), over `r`.
    #[inline(always)]
    pub(crate) fn log2_specials(x: f32x8, r: f32x8) -> f32x8 {
        let r = x.simd_eq(splat(0.0)).select(splat(f32::NEG_INFINITY), r);
        let r = x.simd_eq(splat(f32::INFINITY)).select(x, r);
        // False for NaN and for negatives (-0 is 0): one compare for both.
        x.simd_ge(splat(0.0)).select(r, splat(f32::NAN))
    }

    #[inline(always)]
    pub fn log2(x: f32x8) -> f32x8 {
        let (m, e) = log2_reduce(x);
        let z = m * m;
        let y = m * (z * horner(opaque(&LOG2_V), m)) - splat(0.5) * z;
        let mut r = y * splat(LOG2EA);
        r += m * splat(LOG2EA);
        r += y;
        r += m;
        log2_specials(x, r + f32x8::from_i32x8(e))
    }

    #[inline(always)]
    pub fn pow(a: f32x8, b: f32x8) -> f32x8 {
        pow_with(a, b, exp2, log2)
    }

    /// [`scalar::pow_with`](super::scalar) over eight lanes.
    #[inline(always)]
    pub(crate) fn pow_with(a: f32x8, b: f32x8, exp2: impl Fn(f32x8) -> f32x8, log2: impl Fn(f32x8) -> f32x8) -> f32x8 {
        let one = b.simd_eq(splat(0.0)) | a.simd_eq(splat(1.0));
        let r = exp2(b * log2(a));
        let r = r.simd_ne(r).select(splat(f32::NAN), r);
        one.select(splat(1.0), r)
    }

    /// [`scalar::sin`](super::scalar)'s reduction over eight lanes: (z, j),
    /// with lanes that are NaN, infinite or beyond 2^24 - 1 computed on 0.
    #[inline(always)]
    fn sincos_reduce(x: f32x8, k: &SinCos) -> (f32x8, i32x8) {
        let load = f32x8::from;
        let a = abs(x);
        let a = a.simd_le(load(k.t24m1)).select(a, splat(0.0));
        // FOPI·a < 2^25 here: the plain conversion, no saturation.
        let j = (load(k.fopi) * a).fast_trunc_int();
        let odd = j & i32x8::splat(1);
        let y = f32x8::from_i32x8(j) + f32x8::from_i32x8(odd);
        let j = (j + odd) & i32x8::splat(7);
        let exact = ((a - y * load(k.dp[0])) - y * load(k.dp[1])) - y * load(k.dp[2]);
        let z = a.simd_gt(load(k.lossth)).select(a - y * load(k.pio4f), exact);
        (z, j)
    }

    #[inline(always)]
    fn sin_poly(z: f32x8, k: &SinCos) -> f32x8 {
        let zz = z * z;
        horner(&k.sin_p, zz) * zz * z + z
    }

    #[inline(always)]
    fn cos_poly(z: f32x8, k: &SinCos) -> f32x8 {
        let zz = z * z;
        let y = horner(&k.cos_p, zz) * zz * zz;
        let y = y - splat(0.5) * zz;
        y + splat(1.0)
    }

    /// The lanes where bit `k` of j is set, as a select mask.
    #[inline(always)]
    fn bit_mask(j: i32x8, k: i32) -> f32x8 {
        bytemuck_cast(i32x8::splat(0) - ((j >> k) & i32x8::splat(1)))
    }

    /// sin's and cos's results for NaN (kept), ±Inf (NaN) and |a| > 2^24 - 1 (+0), over `r`.
    #[inline(always)]
    fn sincos_specials(x: f32x8, r: f32x8) -> f32x8 {
        let a = abs(x);
        let r = a.simd_gt(splat(SIN_T24M1)).select(splat(0.0), r);
        let r = a.simd_eq(splat(f32::INFINITY)).select(splat(f32::NAN), r);
        x.simd_ne(x).select(x, r)
    }

    #[inline(always)]
    pub fn sin(x: f32x8) -> f32x8 {
        let k = opaque(&SINCOS_V);
        let (z, j) = sincos_reduce(x, k);
        let r = bit_mask(j, 1).select(cos_poly(z, k), sin_poly(z, k));
        let flip = (bit_mask(j, 2) & splat(-0.0)) ^ (x & splat(-0.0));
        sincos_specials(x, r ^ flip)
    }

    #[inline(always)]
    pub fn cos(x: f32x8) -> f32x8 {
        let k = opaque(&SINCOS_V);
        let (z, j) = sincos_reduce(x, k);
        let swap = bit_mask(j, 1);
        let r = swap.select(sin_poly(z, k), cos_poly(z, k));
        let flip = (bit_mask(j, 2) ^ swap) & splat(-0.0);
        sincos_specials(x, r ^ flip)
    }

    /// `a > b ? a : b` lane by lane (false where either is NaN, so b): what
    /// a compare and a select give, and exactly x86's maxps, one instruction.
    #[inline(always)]
    pub fn greater_or_second(a: f32x8, b: f32x8) -> f32x8 {
        if cfg!(any(target_arch = "x86", target_arch = "x86_64")) {
            a.fast_max(b)
        } else {
            a.simd_gt(b).select(a, b)
        }
    }

    /// `a < b ? a : b` lane by lane: minps, as [`greater_or_second`] is maxps.
    #[inline(always)]
    pub fn less_or_second(a: f32x8, b: f32x8) -> f32x8 {
        if cfg!(any(target_arch = "x86", target_arch = "x86_64")) {
            a.fast_min(b)
        } else {
            a.simd_lt(b).select(a, b)
        }
    }

    #[inline(always)]
    pub fn max(a: f32x8, b: f32x8) -> f32x8 {
        let equal = a & b;
        let r = b.simd_ne(b).select(a, equal);
        let r = a.simd_ne(a).select(b, r);
        let r = b.simd_gt(a).select(b, r);
        a.simd_gt(b).select(a, r)
    }

    #[inline(always)]
    pub fn min(a: f32x8, b: f32x8) -> f32x8 {
        let equal = a | b;
        let r = b.simd_ne(b).select(a, equal);
        let r = a.simd_ne(a).select(b, r);
        let r = b.simd_lt(a).select(b, r);
        a.simd_lt(b).select(a, r)
    }

    #[inline(always)]
    pub fn fract(x: f32x8) -> f32x8 {
        let r = x - floor(x);
        r.simd_ge(splat(1.0)).select(splat(BELOW_ONE), r)
    }

    #[inline(always)]
    pub fn rsq(x: f32x8) -> f32x8 {
        splat(1.0) / x.sqrt()
    }

    /// 1.0 where the mask is set, 0.0 elsewhere.
    #[inline(always)]
    pub fn bool(mask: f32x8) -> f32x8 {
        mask & splat(1.0)
    }
}

/// Rounding to IEEE binary16 (`half`), for the core's 16-bit ALU precision: the
/// value goes to the nearest f16 (ties to even; overflow to ±Inf, underflow
/// gradually through the f16 denormals to ±0; NaN stays NaN) and back to f32,
/// which holds every f16 exactly. The conversion is the `half` crate's, an
/// IEEE conversion and so the same on every platform (F16C hardware where the
/// CPU has it, the crate's software rounding elsewhere: they agree bit for bit).
pub mod f16 {
    /// The largest finite f16.
    pub const MAX: f32 = 65_504.0;
    /// The smallest positive normal f16, 2^-14.
    pub const MIN_POSITIVE: f32 = 6.103_515_6e-5;
    /// The smallest positive f16 denormal, 2^-24.
    pub const MIN_DENORMAL: f32 = 5.960_464_5e-8;

    /// The scalar form, for the interpreter.
    pub mod scalar {
        #[inline]
        pub fn round(x: f32) -> f32 {
            ::half::f16::from_f32(x).to_f32()
        }
    }

    /// Eight lanes at once.
    pub mod vector {
        use super::{MAX, MIN_POSITIVE};
        use ::half::slice::HalfFloatSliceExt;
        use wide::{f32x8, u32x8};

        #[inline(always)]
        fn cast<A: wide::bytemuck::Pod, B: wide::bytemuck::Pod>(a: A) -> B {
            wide::bytemuck::cast(a)
        }

        /// [`super::scalar::round`] on eight lanes, in `wide` integer and float
        /// operations that inline into the executor's loop. Equal bit for bit
        /// to [`round_via_half`] (and so to the `half` crate) for every one of
        /// the 2^32 f32 inputs, NaN payloads included (tested exhaustively).
        ///
        /// Normal f16 range: the f32 mantissa rounded to 10 bits, to nearest
        /// even, by adding 0xfff plus the lowest kept bit and clearing the 13
        /// dropped bits (a carry moves into the exponent, so 65520 becomes
        /// 65536, beyond [`MAX`], hence Inf). Below 2^-14 the f16 quantum is
        /// 2^-24, and `(a + 0.5) - 0.5` rounds a to it (0.5 has ulp 2^-24).
        #[inline(always)]
        pub fn round(x: f32x8) -> f32x8 {
            let b: u32x8 = cast(x);
            let sign = b & u32x8::splat(0x8000_0000);
            let ab = b & u32x8::splat(0x7fff_ffff);
            let a: f32x8 = cast(ab);
            let normal: f32x8 =
                cast((ab + u32x8::splat(0xfff) + ((ab >> 13) & u32x8::splat(1))) & u32x8::splat(!0x1fff));
            let denormal = (a + f32x8::splat(0.5)) - f32x8::splat(0.5);
            let r = a.simd_lt(f32x8::splat(MIN_POSITIVE)).select(denormal, normal);
            let r = r.simd_gt(f32x8::splat(MAX)).select(f32x8::splat(f32::INFINITY), r);
            let r: f32x8 = cast(cast::<f32x8, u32x8>(r) | sign);
            // A NaN keeps its sign and the top 10 bits of its payload, and becomes quiet.
            let nan: f32x8 = cast((b & u32x8::splat(0xffff_e000)) | u32x8::splat(0x0040_0000));
            x.simd_ne(x).select(nan, r)
        }

        /// The same through the `half` crate's slice conversion (F16C where
        /// the CPU has it): the definition [`round`] is tested against.
        #[inline]
        pub fn round_via_half(x: f32x8) -> f32x8 {
            let mut h = [::half::f16::ZERO; 8];
            h.convert_from_f32_slice(x.as_array());
            let mut out = [0.0f32; 8];
            h.convert_to_f32_slice(&mut out);
            f32x8::from(out)
        }
    }
}

/// Approximate special functions, as a GPU's special-function unit computes
/// them: a bit-level first guess refined by Newton steps (`rcp`, `rsq`, and
/// `sqrt` = a·rsq(a)) or a short polynomial (`exp2`, `log2`; `pow` is
/// exp2(b·log2 a) of those). Only plain f32 `+ - *`, compares and integer bit
/// operations, no division, no FMA and no hardware estimate (`rcpps`/`rsqrtps`
/// differ between CPU vendors), so the results are the same on every machine,
/// and [`fast::vector`](vector) equals [`fast::scalar`](scalar) bit for bit.
///
/// Maximum relative errors, measured against f64 by exhaustive sweeps over
/// every normal f32 (`cargo test --release -p shadercore-core --test integration precision::
/// -- --ignored --nocapture`; the ISA manual's Precision section has the
/// table): `rcp` 6.7e-6 (normal results), `rsq` and `sqrt` 6.6e-4 (denormal
/// inputs too), `exp2` 4.4e-4 (arguments in [-126, 128)), `log2` 5.1e-5, and
/// `pow` within 4.4e-4 + 3.6e-5·|b·log2 a| (a dense grid).
///
/// Special values are those of the f32 functions ([`crate::scalar`]):
/// `rcp(±0) = ±Inf`, `rcp(±Inf) = ±0`, `|a| ≤ 2^-128` gives ±Inf, denormal
/// results are kept; `rsq(+0) = +Inf`, `rsq(-0) = -Inf`, `rsq(+Inf) = +0`,
/// negative → NaN; `sqrt(±0) = ±0`, `sqrt(+Inf) = +Inf`; `exp2` and `log2`
/// keep every special value and threshold of the f32 versions (`exp2(-Inf) =
/// 0`, `exp2(a ≥ 128) = +Inf`, `log2(0) = -Inf`, `exp2(k) = 2^k` and `log2(2^k)
/// = k` exactly for integers k); `pow` follows the f32 `pow`'s rules; NaN in
/// gives NaN out everywhere.
pub mod fast {
    /// The first guess of 1/a: `RCP_MAGIC - bits(a)`.
    pub const RCP_MAGIC: u32 = 0x7ef3_1210;
    /// The first guess of 1/√a: `RSQ_MAGIC - (bits(a) >> 1)`, then one Newton
    /// step with tuned constants, `y·(RSQ_K1·(RSQ_K2 - a·y·y))` (Moroz,
    /// Walczyk, Hrynchyshyn, Holimath and Cieśliński, "Fast calculation of
    /// inverse square root with the use of magic constant – analytical
    /// approach", 2018).
    pub const RSQ_MAGIC: u32 = 0x5f1f_fff9;
    pub const RSQ_K1: f32 = 0.703_952_25;
    pub const RSQ_K2: f32 = 2.389_244_6;
    /// `2^f ≈ 1 + f·(c1 + f·(c2 + f·c3))` on [-½, ½] (minimax in relative error, 1 exactly at 0).
    pub const EXP2_P: [f32; 3] = [0.041_698_75, 0.242_030_52, 0.695_766_8];
    /// `log2(1 + u) ≈ u·q(u)` on [√½ - 1, √2 - 1], q of degree 4 (minimax in relative error).
    pub const LOG2_Q: [f32; 5] = [0.254_751_86, -0.390_892_45, 0.485_306_5, -0.720_554_95, 1.442_646_3];
    /// 2^24, 2^12, 2^64 and 2^-64: exact rescalings into the range where the bit tricks work.
    const TWO_24: f32 = 16_777_216.0;
    const TWO_12: f32 = 4_096.0;
    const TWO_64: f32 = f32::from_bits(0x5f80_0000);
    const TWO_M64: f32 = f32::from_bits(0x1f80_0000);
    /// rcp overflows to ±Inf at or below this magnitude (2^-128, a denormal), as the f32 division does.
    const RCP_OVERFLOW: f32 = f32::from_bits(0x0020_0000);

    /// Scalar definitions: the specification, used by the scalar interpreter.
    pub mod scalar {
        use super::*;

        /// 1/a of a positive a in [2^-64, 2^64].
        #[inline]
        fn rcp_core(a: f32) -> f32 {
            let y = f32::from_bits(RCP_MAGIC.wrapping_sub(a.to_bits()));
            let y = y * (2.0 - a * y);
            y * (2.0 - a * y)
        }

        pub fn rcp(x: f32) -> f32 {
            let a = x.abs();
            if x.is_nan() {
                return x;
            }
            let r = if a <= RCP_OVERFLOW {
                f32::INFINITY
            } else if a == f32::INFINITY {
                0.0
            } else if a < TWO_M64 {
                rcp_core(a * TWO_64) * TWO_64
            } else if a > TWO_64 {
                rcp_core(a * TWO_M64) * TWO_M64
            } else {
                rcp_core(a)
            };
            if x.is_sign_negative() {
                -r
            } else {
                r
            }
        }

        /// 1/√a of a positive normal a.
        #[inline]
        fn rsq_core(a: f32) -> f32 {
            let y = f32::from_bits(RSQ_MAGIC - (a.to_bits() >> 1));
            y * (RSQ_K1 * (RSQ_K2 - a * y * y))
        }

        pub fn rsq(x: f32) -> f32 {
            if x.is_nan() || x < 0.0 {
                f32::NAN
            } else if x == 0.0 {
                1.0 / x
            } else if x == f32::INFINITY {
                0.0
            } else if x < f32::MIN_POSITIVE {
                rsq_core(x * TWO_24) * TWO_12
            } else {
                rsq_core(x)
            }
        }

        pub fn sqrt(x: f32) -> f32 {
            if x.is_nan() || x < 0.0 {
                f32::NAN
            } else if x == 0.0 || x == f32::INFINITY {
                x
            } else {
                x * rsq(x)
            }
        }

        pub fn exp2(x: f32) -> f32 {
            crate::scalar::exp2_with(x, &EXP2_P)
        }

        pub fn log2(x: f32) -> f32 {
            let (u, e) = match crate::scalar::log2_reduce(x) {
                Ok(r) => r,
                Err(special) => return special,
            };
            u * crate::scalar::horner(&LOG2_Q, u) + e as f32
        }

        pub fn pow(a: f32, b: f32) -> f32 {
            crate::scalar::pow_with(a, b, exp2, log2)
        }
    }

    /// The same functions over eight lanes, bit-identical to [`scalar`].
    pub mod vector {
        use super::*;
        use crate::vector::{horner, opaque, splats, Aligned};
        use wide::{f32x8, u32x8};

        #[inline(always)]
        fn splat(x: f32) -> f32x8 {
            f32x8::splat(x)
        }

        #[inline(always)]
        fn cast<A: wide::bytemuck::Pod, B: wide::bytemuck::Pod>(a: A) -> B {
            wide::bytemuck::cast(a)
        }

        #[inline(always)]
        fn sign(x: f32x8) -> f32x8 {
            x & splat(-0.0)
        }

        #[inline(always)]
        fn rcp_core(a: f32x8) -> f32x8 {
            let y: f32x8 = cast(u32x8::splat(RCP_MAGIC) - cast::<f32x8, u32x8>(a));
            let y = y * (splat(2.0) - a * y);
            y * (splat(2.0) - a * y)
        }

        #[inline(always)]
        pub fn rcp(x: f32x8) -> f32x8 {
            let a = crate::vector::abs(x);
            let nan = x.simd_ne(x);
            let small = a.simd_lt(splat(TWO_M64));
            let big = a.simd_gt(splat(TWO_64));
            let scale = small.select(splat(TWO_64), big.select(splat(TWO_M64), splat(1.0)));
            // Keep the core's input in its range on the lanes replaced below.
            let s = (a * scale).max(splat(TWO_M64)).min(splat(TWO_64));
            let r = rcp_core(s) * scale;
            let r = a.simd_le(splat(RCP_OVERFLOW)).select(splat(f32::INFINITY), r);
            let r = a.simd_eq(splat(f32::INFINITY)).select(splat(0.0), r);
            nan.select(x, r | sign(x))
        }

        #[inline(always)]
        fn rsq_core(a: f32x8) -> f32x8 {
            let y: f32x8 = cast(u32x8::splat(RSQ_MAGIC) - (cast::<f32x8, u32x8>(a) >> 1));
            y * (splat(RSQ_K1) * (splat(RSQ_K2) - a * y * y))
        }

        #[inline(always)]
        pub fn rsq(x: f32x8) -> f32x8 {
            let invalid = x.simd_ne(x) | x.simd_lt(splat(0.0));
            let zero = x.simd_eq(splat(0.0));
            let inf = x.simd_eq(splat(f32::INFINITY));
            let denormal = x.simd_lt(splat(f32::MIN_POSITIVE));
            let s = denormal.select(x * splat(TWO_24), x);
            // Lanes replaced below compute on 1.0.
            let s = (invalid | zero | inf).select(splat(1.0), s);
            let r = rsq_core(s) * denormal.select(splat(TWO_12), splat(1.0));
            let r = zero.select(splat(f32::INFINITY) | sign(x), r);
            let r = inf.select(splat(0.0), r);
            invalid.select(splat(f32::NAN), r)
        }

        #[inline(always)]
        pub fn sqrt(x: f32x8) -> f32x8 {
            let invalid = x.simd_ne(x) | x.simd_lt(splat(0.0));
            let keep = x.simd_eq(splat(0.0)) | x.simd_eq(splat(f32::INFINITY));
            let r = x * rsq(x);
            let r = keep.select(x, r);
            invalid.select(splat(f32::NAN), r)
        }

        #[inline(always)]
        pub fn exp2(x: f32x8) -> f32x8 {
            crate::vector::exp2_with(x, opaque(&EXP2_V))
        }

        static EXP2_V: Aligned<[[f32; 8]; 3]> = Aligned(splats(EXP2_P));
        static LOG2_V: Aligned<[[f32; 8]; 5]> = Aligned(splats(LOG2_Q));

        #[inline(always)]
        pub fn log2(x: f32x8) -> f32x8 {
            let (u, e) = crate::vector::log2_reduce(x);
            crate::vector::log2_specials(x, u * horner(opaque(&LOG2_V), u) + f32x8::from_i32x8(e))
        }

        #[inline(always)]
        pub fn pow(a: f32x8, b: f32x8) -> f32x8 {
            crate::vector::pow_with(a, b, exp2, log2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::vector::{greater_or_second, less_or_second};
    use wide::f32x8;

    /// The maxps/minps forms are the compare-and-select they stand for, bit
    /// for bit, on every pair of special and ordinary values (NaN on either
    /// side, both zeros, infinities), in both operand orders.
    #[test]
    fn or_second_forms_are_the_compare_and_select() {
        let v = [f32::NAN, -f32::NAN, 0.0, -0.0, 1.0, -1.0, 0.5, f32::INFINITY, f32::NEG_INFINITY, f32::MIN_POSITIVE];
        for &a in &v {
            for &b in &v {
                let (x, y) = (f32x8::splat(a), f32x8::splat(b));
                let bits = |r: f32x8| r.to_array()[0].to_bits();
                assert_eq!(bits(greater_or_second(x, y)), bits(x.simd_gt(y).select(x, y)), "{a} > {b}");
                assert_eq!(bits(less_or_second(x, y)), bits(x.simd_lt(y).select(x, y)), "{a} < {b}");
            }
        }
    }
}
