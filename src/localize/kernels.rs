//! The localizer's reductions over `f32` slices: sums, dot products and
//! energies, one of each, shared by the frame energy ([`super`]), GCC-PHAT
//! ([`super::gcc_phat`]), the equalizer and NCC ([`super::ncc`]).
//!
//! Algorithm: `LANES` independent `f32` accumulators over the slice's
//! `LANES`-sized chunks (so the loop vectorizes), the remainder summed
//! separately, the lanes added in order at the end. The number of lanes is
//! part of the result's rounding: callers keep theirs (8, or 16 in NCC) so
//! that results stay bit for bit what they were.
//!
//! Invariants: pure, no allocation; `a` and `b` of a dot product have the
//! same length (the shorter one decides otherwise).

/// `Σ a·b` with `LANES` accumulators, in `f32`.
#[inline(always)]
pub(super) fn dot<const LANES: usize>(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let ca = a.chunks_exact(LANES);
    let cb = b.chunks_exact(LANES);
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for j in 0..LANES {
            acc[j] += x[j] * y[j];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `Σ a·b` with eight accumulators, in `f64` at the end.
#[inline(always)]
pub(super) fn dot8(a: &[f32], b: &[f32]) -> f64 {
    f64::from(dot::<8>(a, b))
}

/// `Σ x²` with eight accumulators, in `f64` at the end.
#[inline(always)]
pub(super) fn energy(x: &[f32]) -> f64 {
    dot8(x, x)
}

// `sum8`: on aarch64 the NEON kernel (the same sum bit for bit; the
// portable loop does not vectorize there), elsewhere the portable one.
#[cfg(target_arch = "aarch64")]
pub(super) use super::neon::sum8;
#[cfg(not(target_arch = "aarch64"))]
pub(super) use sum8_portable as sum8;

/// `Σ x` with eight accumulators (vectorizes on x86-64, not on aarch64:
/// see src/localize/neon.rs), in f64 at the end.
#[inline(always)]
#[cfg_attr(all(target_arch = "aarch64", not(test)), allow(dead_code))]
pub(super) fn sum8_portable(x: &[f32]) -> f64 {
    let mut acc = [0.0f32; 8];
    let c = x.chunks_exact(8);
    let tail: f32 = c.remainder().iter().sum();
    for v in c {
        for j in 0..8 {
            acc[j] += v[j];
        }
    }
    f64::from(acc.iter().sum::<f32>() + tail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agree_with_plain_sums_on_every_remainder() {
        for n in 0..40 {
            let a: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos()).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| f64::from(x * y)).sum();
            assert!((dot8(&a, &b) - want).abs() < 1e-5, "n {n}");
            assert!((f64::from(dot::<16>(&a, &b)) - want).abs() < 1e-5, "n {n}");
            let e: f64 = a.iter().map(|x| f64::from(x * x)).sum();
            assert!((energy(&a) - e).abs() < 1e-5, "n {n}");
            let s: f64 = a.iter().map(|&x| f64::from(x)).sum();
            assert!((sum8_portable(&a) - s).abs() < 1e-5, "n {n}");
        }
    }
}
