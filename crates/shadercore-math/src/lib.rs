//! The arithmetic of the ISA, defined once in scalar form ([`scalar`]) and
//! once over `wide` vectors ([`vector`]); the two agree bit for bit (tested).
//!
//! Everything here is deterministic across platforms: no fused multiply-add
//! (wide's `mul_add` fuses only where the target has FMA), no libm calls.
//! `exp2` and `log2` are Cephes' single-precision polynomials, within 2 ulp
//! of the exact result (tested against f64).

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
/// The largest f32 below 1: `fract` never returns 1.
pub const BELOW_ONE: f32 = 0.999_999_94;

/// Scalar definitions: the specification, used by the scalar interpreter.
pub mod scalar {
    use super::*;

    fn pow2i(k: i32) -> f32 {
        f32::from_bits(((k + 127) as u32) << 23)
    }

    pub fn exp2(x: f32) -> f32 {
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
        let mut p = EXP2_P[0];
        for &c in &EXP2_P[1..] {
            p = p * f + c;
        }
        let p = 1.0 + p * f;
        let n = n as i32;
        let n1 = n >> 1;
        let n2 = n - n1;
        p * pow2i(n1) * pow2i(n2)
    }

    pub fn log2(x: f32) -> f32 {
        if x.is_nan() || x < 0.0 {
            return f32::NAN;
        }
        if x == 0.0 {
            return f32::NEG_INFINITY;
        }
        if x == f32::INFINITY {
            return x;
        }
        let (x, adj) = if x < f32::MIN_POSITIVE { (x * 8_388_608.0, -23) } else { (x, 0) };
        let bits = x.to_bits();
        let mut e = ((bits >> 23) & 0xff) as i32 - 126 + adj;
        let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
        let m = if m < SQRT_HALF {
            e -= 1;
            m + m - 1.0
        } else {
            m - 1.0
        };
        let z = m * m;
        let mut p = LOG2_P[0];
        for &c in &LOG2_P[1..] {
            p = p * m + c;
        }
        let y = m * (z * p) - 0.5 * z;
        let mut r = y * LOG2EA;
        r += m * LOG2EA;
        r += y;
        r += m;
        r + e as f32
    }

    pub fn pow(a: f32, b: f32) -> f32 {
        if b == 0.0 || a == 1.0 {
            1.0
        } else {
            // One NaN for every NaN result: which payload b·log2(a) keeps depends
            // on the compiler's operand order.
            let r = exp2(b * log2(a));
            if r.is_nan() {
                f32::NAN
            } else {
                r
            }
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

    #[inline(always)]
    pub fn floor(x: f32x8) -> f32x8 {
        x.floor()
    }

    /// 2^k for integer k in [-126, 127] held in an i32x8.
    #[inline(always)]
    fn pow2i(k: i32x8) -> f32x8 {
        bytemuck_cast((k + i32x8::splat(127)) << 23)
    }

    #[inline(always)]
    pub fn exp2(x: f32x8) -> f32x8 {
        let nan = x.simd_ne(x);
        let big = x.simd_ge(splat(128.0));
        let tiny = x.simd_lt(splat(-150.0));
        let xc = nan.select(splat(0.0), x);
        let xc = xc.max(splat(-150.0)).min(splat(128.0));
        let n = floor(xc + splat(0.5));
        let f = xc - n;
        let mut p = splat(EXP2_P[0]);
        for &c in &EXP2_P[1..] {
            p = p * f + splat(c);
        }
        let p = splat(1.0) + p * f;
        let ni = n.trunc_int();
        let n1 = ni >> 1;
        let n2 = ni - n1;
        let r = p * pow2i(n1) * pow2i(n2);
        let r = big.select(splat(f32::INFINITY), r);
        let r = tiny.select(splat(0.0), r);
        nan.select(x, r)
    }

    #[inline(always)]
    pub fn log2(x: f32x8) -> f32x8 {
        let invalid = x.simd_ne(x) | x.simd_lt(splat(0.0));
        let zero = x.simd_eq(splat(0.0));
        let inf = x.simd_eq(splat(f32::INFINITY));
        let denormal = x.simd_lt(splat(f32::MIN_POSITIVE));
        let xs = denormal.select(x * splat(8_388_608.0), x);
        let adj: i32x8 = bytemuck_cast(denormal & bytemuck_cast::<i32x8, f32x8>(i32x8::splat(-23)));
        let b = bits(xs);
        let e_bits: i32x8 = bytemuck_cast((b >> 23) & u32x8::splat(0xff));
        let e = e_bits - i32x8::splat(126) + adj;
        let m: f32x8 = bytemuck_cast((b & u32x8::splat(0x007f_ffff)) | u32x8::splat(0x3f00_0000));
        let low = m.simd_lt(splat(SQRT_HALF));
        let e = e - bytemuck_cast::<f32x8, i32x8>(low & bytemuck_cast::<i32x8, f32x8>(i32x8::splat(1)));
        let m = low.select(m + m - splat(1.0), m - splat(1.0));
        let z = m * m;
        let mut p = splat(LOG2_P[0]);
        for &c in &LOG2_P[1..] {
            p = p * m + splat(c);
        }
        let y = m * (z * p) - splat(0.5) * z;
        let mut r = y * splat(LOG2EA);
        r += m * splat(LOG2EA);
        r += y;
        r += m;
        let r = r + f32x8::from_i32x8(e);
        let r = zero.select(splat(f32::NEG_INFINITY), r);
        let r = inf.select(x, r);
        invalid.select(splat(f32::NAN), r)
    }

    #[inline(always)]
    pub fn pow(a: f32x8, b: f32x8) -> f32x8 {
        let one = b.simd_eq(splat(0.0)) | a.simd_eq(splat(1.0));
        let r = exp2(b * log2(a));
        let r = r.simd_ne(r).select(splat(f32::NAN), r);
        one.select(splat(1.0), r)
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
