//! Fast approximations of `ln` and `sin`/`cos` for the per-bin loops.
//!
//! Purpose: the minimum-phase equalization of GCC-PHAT needs a logarithm
//! per FFT bin and a phase rotation per band bin; the library functions cost
//! 5–20 ns each and do not vectorize, which would blow the per-hop budget.
//!
//! Algorithm: `ln x = e·ln 2 + ln m` with `x = m·2^e`, `m ∈ [√½, √2)`, and
//! `ln m = 2·atanh(t)`, `t = (m − 1)/(m + 1)`, by an odd polynomial in `t`
//! (|t| < 0.172); `sin`/`cos` reduce the argument to `[−π/4, π/4]` around the
//! nearest multiple of π/2 and evaluate Taylor polynomials of degree 7 and 8.
//!
//! Invariants: `fast_ln` errs by less than 2e-6 + 2e-7·|ln x| on positive
//! normal floats and `fast_sin_cos` by less than 2e-6 on `|x| ≤ 1000` (the
//! unit tests scan both); non-positive or non-finite input to `fast_ln`
//! gives `ln` of the smallest normal float (−87.34), never NaN.

const LN_2: f32 = std::f32::consts::LN_2;

/// The floor of [`fast_ln`]: `ln` of the smallest normal float.
#[cfg(test)]
pub(crate) const LN_FLOOR: f32 = -87.336_55;

/// Natural logarithm of `x`; `x` below the smallest normal float (zero,
/// negative, subnormal or NaN) gives `LN_FLOOR` (−87.34), `+∞` gives `ln(f32::MAX)`.
/// Branch-free, so loops over it vectorize.
#[inline]
pub(super) fn fast_ln(x: f32) -> f32 {
    // `max` returns the other operand for NaN (`clamp` would keep the NaN).
    #[allow(clippy::manual_clamp)]
    let x = x.max(f32::MIN_POSITIVE).min(f32::MAX);
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let big = m > std::f32::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let e = if big { e + 1 } else { e };
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    // 2·atanh(t) = 2t(1 + t²/3 + t⁴/5 + t⁶/7 + t⁸/9).
    let p = 1.0 + t2 * (1.0 / 3.0 + t2 * (0.2 + t2 * (1.0 / 7.0 + t2 * (1.0 / 9.0))));
    e as f32 * LN_2 + 2.0 * t * p
}

/// `(sin x, cos x)` for `|x| < 2²¹` (larger arguments lose all accuracy).
/// Branch-free and free of float-to-integer conversions, so loops over it
/// vectorize.
#[inline]
pub(super) fn fast_sin_cos(x: f32) -> (f32, f32) {
    // Round x·2/π to the nearest integer q by adding 1.5·2²³: the sum's
    // last mantissa bits are then q + 2²² (so its two low bits are q mod 4),
    // and subtracting the constant again gives q as a float. `f32::round`
    // would be a library call on baseline x86-64 (no SSE4.1).
    const MAGIC: f32 = 12_582_912.0;
    let y = x * std::f32::consts::FRAC_2_PI + MAGIC;
    let quadrant = y.to_bits();
    let q = y - MAGIC;
    // Cody–Waite reduction: π/2 = C1 + C2 + C3 with C1, C2 short enough that
    // q·C1 and q·C2 are exact for |q| < 2^12.
    const C1: f32 = 1.570_312_5;
    const C2: f32 = 4.837_513e-4;
    const C3: f32 = 7.549_79e-8;
    let r = ((x - q * C1) - q * C2) - q * C3;
    let r2 = r * r;
    let s = r * (1.0 + r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0))));
    let c = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40320.0))));
    // Quadrant q mod 4: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s).
    let odd = quadrant & 1 != 0;
    let (a, b) = if odd { (c, s) } else { (s, c) };
    let sin_sign = (quadrant & 2) << 30;
    let cos_sign = (quadrant.wrapping_add(1) & 2) << 30;
    (
        f32::from_bits(a.to_bits() ^ sin_sign),
        f32::from_bits(b.to_bits() ^ cos_sign),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_std_over_many_decades() {
        let mut x = 1e-30f32;
        while x < 1e30 {
            let want = f64::from(x).ln();
            let err = (f64::from(fast_ln(x)) - want).abs();
            assert!(err < 2e-6 + 2e-7 * want.abs(), "{x}: {err}");
            x *= 1.013;
        }
        // Relative to the value's size the error is tiny; near 1 it is absolute.
        for x in [0.5f32, 0.9, 1.0, 1.1, 1.414, 1.415, 2.0, 3.0] {
            assert!((fast_ln(x) - x.ln()).abs() < 2e-6, "{x}");
        }
        assert!((fast_ln(0.0) - LN_FLOOR).abs() < 1e-4);
        assert!((fast_ln(-1.0) - LN_FLOOR).abs() < 1e-4);
        assert!((fast_ln(f32::NAN) - LN_FLOOR).abs() < 1e-4);
        assert!((fast_ln(f32::INFINITY) - f32::MAX.ln()).abs() < 1e-4);
    }

    #[test]
    fn sin_cos_match_std() {
        let mut x = -1000.0f32;
        while x < 1000.0 {
            let (s, c) = fast_sin_cos(x);
            let (es, ec) = f64::from(x).sin_cos();
            let err = (f64::from(s) - es).abs().max((f64::from(c) - ec).abs());
            assert!(err < 2e-6, "{x}: {err}");
            x += 0.0377;
        }
    }
}
