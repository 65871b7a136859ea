//! PCM quantization of full-scale ±1.0 samples: the one rounding rule of
//! every writer (WAV files, the simulated capture, the rig's playback).
//!
//! Algorithm: scale by `2^(bits − 1)`, round to nearest (ties away from
//! zero), clamp to `[−2^(bits − 1), 2^(bits − 1) − 1]`. In `f64`, so every
//! step is exact for the 24 significant bits of an `f32`.
//!
//! Invariants: NaN gives 0 and does not count as clipped; ±∞ clamp to the
//! limits and count as clipped; no allocation.

/// `x` as a `bits`-bit integer (16, 24 or 32), and whether it counts as
/// clipped: its rounded magnitude exceeds the largest positive code, so
/// the symmetric range is the unclipped one and −1.0 itself counts.
#[inline]
pub(crate) fn quantize(x: f32, bits: u32) -> (i32, bool) {
    debug_assert!(matches!(bits, 16 | 24 | 32));
    let full = f64::from(1u32 << (bits - 1));
    let v = (f64::from(x) * full).round();
    // NaN: the comparison is false and the cast gives 0.
    (v.clamp(-full, full - 1.0) as i32, v.abs() > full - 1.0)
}

/// `x` as 16-bit PCM.
#[inline]
pub fn to_s16(x: f32) -> i16 {
    quantize(x, 16).0 as i16
}

/// `x` as 32-bit PCM.
#[inline]
pub(crate) fn to_s32(x: f32) -> i32 {
    quantize(x, 32).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_clamps_and_flags_clipping() {
        assert_eq!(quantize(0.5, 16), (16_384, false));
        assert_eq!(quantize(-1.0, 16), (-32_768, true));
        assert_eq!(quantize(-32_767.0 / 32_768.0, 16), (-32_767, false));
        // +1.0 is one step beyond the largest code.
        assert_eq!(quantize(1.0, 16), (32_767, true));
        assert_eq!(quantize(1.5 / 32_768.0, 16), (2, false));
        assert_eq!(quantize(-1.5 / 32_768.0, 16), (-2, false));
        assert_eq!(quantize(f32::NAN, 16), (0, false));
        assert_eq!(quantize(f32::INFINITY, 32), (i32::MAX, true));
        assert_eq!(quantize(f32::NEG_INFINITY, 24), (-8_388_608, true));
        assert_eq!(to_s16(-0.25), -8_192);
        assert_eq!(to_s32(0.25), 536_870_912);
    }

    #[test]
    fn matches_the_written_out_rule_on_every_16_bit_boundary() {
        for k in -33_000i32..=33_000 {
            for x in [(k as f32 - 0.5) / 32_768.0, k as f32 / 32_768.0] {
                let v = (f64::from(x) * 32_768.0).round();
                let want = v.clamp(-32_768.0, 32_767.0) as i16;
                assert_eq!(to_s16(x), want, "{x}");
                assert_eq!(quantize(x, 16).1, v.abs() > 32_767.0);
            }
        }
    }
}
