//! Peak picking over a correlation function, with sub-sample refinement.
//!
//! Algorithm: the largest value over the searched lags, then a parabola
//! through it and its two neighbours; the vertex gives the sub-sample
//! offset `δ = (y₋ − y₊) / (2·(y₋ − 2y₀ + y₊))`, clamped to ±0.5.
//!
//! Why parabolic: three loads and a division, and a close fit wherever the
//! peak is smooth over several samples (a peak band-limited to a third of
//! Nyquist: bias at most 0.011 sample). It is the whole refinement for the
//! paper's NCC, whose full-band peak is sharp (main lobe ±1 sample), so the
//! parabola's bias grows there to about 0.12 sample (0.16° at broadside for
//! 0.3 m at 48 kHz). GCC-PHAT's default band (200 Hz – 20 kHz) makes its
//! peak just as sharp, so [`super::gcc_phat`] starts from the parabola's
//! vertex and adds one Newton step on the derivative of the band-limited
//! correlation, summed over the band bins, which removes that bias
//! (`tests/it/localize_grid.rs` checks a fractional-delay grid to 0.02 sample).
//!
//! Invariants: total on any input, NaN included (a NaN never wins the
//! comparison); a peak on the first or last searched lag is reported as not
//! `interior`, because the true maximum then lies outside the search range.

/// The maximum of a correlation function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Peak {
    /// Index of the largest sample.
    pub index: usize,
    /// Sub-sample offset of the vertex from `index`, in `[−0.5, 0.5]`.
    pub offset: f64,
    /// Interpolated peak value.
    pub value: f64,
    /// Whether the maximum has a neighbour on both sides.
    pub interior: bool,
}

/// The vertex `(offset, value)` of the parabola through three equally spaced
/// samples around a maximum `y0`.
pub(crate) fn parabolic(ym: f64, y0: f64, yp: f64) -> (f64, f64) {
    let den = ym - 2.0 * y0 + yp;
    if den.is_nan() || den >= 0.0 {
        return (0.0, y0);
    }
    let d = (0.5 * (ym - yp) / den).clamp(-0.5, 0.5);
    (d, y0 - 0.25 * (ym - yp) * d)
}

/// The refined maximum of `corr` (empty input: index 0, value 0, not
/// interior).
pub(crate) fn find_peak(corr: &[f32]) -> Peak {
    let mut index = 0;
    let mut best = f32::NEG_INFINITY;
    for (i, &v) in corr.iter().enumerate() {
        if v > best {
            best = v;
            index = i;
        }
    }
    if !best.is_finite() {
        return Peak {
            index: 0,
            offset: 0.0,
            value: 0.0,
            interior: false,
        };
    }
    let interior = index > 0 && index + 1 < corr.len();
    if !interior {
        return Peak {
            index,
            offset: 0.0,
            value: f64::from(best),
            interior,
        };
    }
    let (offset, value) = parabolic(
        f64::from(corr[index - 1]),
        f64::from(best),
        f64::from(corr[index + 1]),
    );
    Peak {
        index,
        offset,
        value,
        interior,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_vertex_is_exact_for_a_parabola() {
        for x0 in [-0.5, -0.3, 0.0, 0.17, 0.49] {
            let f = |x: f64| 2.0 - 3.0 * (x - x0) * (x - x0);
            let (d, v) = parabolic(f(-1.0), f(0.0), f(1.0));
            assert!((d - x0).abs() < 1e-12 && (v - 2.0).abs() < 1e-12);
        }
        // Not concave: no offset.
        assert_eq!(parabolic(1.0, 1.0, 1.0), (0.0, 1.0));
    }

    #[test]
    fn edge_peaks_are_not_interior_and_nan_is_ignored() {
        assert!(!find_peak(&[3.0, 2.0, 1.0]).interior);
        assert!(!find_peak(&[1.0, 2.0, 3.0]).interior);
        // A NaN neighbour: the right index, no refinement.
        let p = find_peak(&[0.0, f32::NAN, 1.0, 0.5, 0.0]);
        assert_eq!(p.index, 2);
        assert!(p.interior && p.offset == 0.0);
        let p = find_peak(&[f32::NAN; 4]);
        assert!(!p.interior && p.value == 0.0);
        assert!(!find_peak(&[]).interior);
    }
}
