//! NEON kernels of the localizer for aarch64.
//!
//! Purpose: on aarch64 the compiler turns the per-bin loops of
//! [`super::gcc_phat`] into NEON by itself (`scripts/asm-arm64` counts the
//! vector instructions per loop), except the eight-accumulator sum
//! [`super::kernels::sum8`]: it stays eight scalar additions per eight
//! values. [`sum8`] here is that sum on two 4-lane vectors.
//!
//! Algorithm: lanes 0–3 and 4–7 of the portable version's eight
//! accumulators are the lanes of two `float32x4_t`; each chunk of eight
//! adds lane by lane, then the lanes are summed in the portable order and
//! the remainder added last.
//!
//! Invariants: the same additions in the same order as the portable
//! function, each rounded alike (AArch64 NEON follows FPCR as the scalar
//! unit does), so the result is bit for bit the portable one (tested).
//! NEON is part of the aarch64 baseline (`aarch64-unknown-linux-gnu`
//! enables it), so no run-time check is needed; the dispatch is the
//! `cfg(target_arch = "aarch64")` in `kernels::sum8`.

use std::arch::aarch64::{vaddq_f32, vdupq_n_f32, vld1q_f32, vst1q_f32};

/// `Σ x` with eight accumulators on two NEON vectors, in f64 at the end.
#[inline(always)]
pub(super) fn sum8(x: &[f32]) -> f64 {
    let c = x.chunks_exact(8);
    let tail: f32 = c.remainder().iter().sum();
    let mut acc = [0.0f32; 8];
    // SAFETY: NEON is enabled on every aarch64 Linux target; each load
    // reads 4 of a chunk's 8 values and each store writes 4 of `acc`'s 8.
    unsafe {
        let (mut lo, mut hi) = (vdupq_n_f32(0.0), vdupq_n_f32(0.0));
        for v in c {
            lo = vaddq_f32(lo, vld1q_f32(v.as_ptr()));
            hi = vaddq_f32(hi, vld1q_f32(v[4..].as_ptr()));
        }
        vst1q_f32(acc.as_mut_ptr(), lo);
        vst1q_f32(acc[4..].as_mut_ptr(), hi);
    }
    f64::from(acc.iter().sum::<f32>() + tail)
}

#[cfg(test)]
mod tests {
    use crate::acoustics::signal::white_noise;

    #[test]
    fn neon_sum8_is_the_portable_sum_bit_for_bit() {
        for n in [0, 1, 7, 8, 9, 15, 16, 422, 423, 1000] {
            let mut x = white_noise(n as u64 + 1, n, 1.0);
            // Powers: non-negative and of very different sizes, as the
            // spectra the sums are taken of.
            for (i, v) in x.iter_mut().enumerate() {
                *v = *v * *v * (1.0 + (i % 13) as f32 * 1e3);
            }
            let neon = super::sum8(&x);
            let portable = crate::localize::kernels::sum8_portable(&x);
            assert_eq!(neon.to_bits(), portable.to_bits(), "n = {n}");
        }
    }
}
