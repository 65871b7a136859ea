//! Eigenvalues of A, split into the modes the feedback acts on and the
//! ones it cannot touch.
//!
//! Purpose: the stability verdict of one operating point.
//!
//! Algorithm: the eigenvalues come from nalgebra's real Schur decomposition.
//! A mode λ is *uncontrolled* when the Popov–Belevitch–Hautus test fails
//! for it on either side of the loop: `[A − λI, B]` loses rank (the forcing
//! channels τ and F cannot excite it) or `[A − λI; C]` loses rank (none of
//! the controller's measurements sees it). Such a mode is a fixed mode: no
//! choice of gains can move it. The rank test uses the smallest singular
//! value relative to the norm of the stacked matrix, against
//! [`PBH_TOLERANCE`].
//!
//! `C` stacks what the reference model reads: the bearing `ψ = C − φ_s`,
//! the range `r_d` (along `(c, s)` in `x_s, y_s`), the model's own `φ̇` and
//! `v`, and each active sensor's distance.
//!
//! Invariants: every eigenvalue lands in exactly one of the two lists.

use super::linear::{OperatingPoint, Plant, a_matrix, b_matrix};
use nalgebra::{Complex, DMatrix, Matrix6};

/// Relative smallest-singular-value threshold of the PBH rank test.
pub(crate) const PBH_TOLERANCE: f64 = 1e-9;

/// The modes of one operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Modes the feedback acts on.
    pub controlled: Vec<Complex<f64>>,
    /// Fixed modes (PBH fails): unaffected by any gain.
    pub uncontrolled: Vec<Complex<f64>>,
}

impl Modes {
    /// Largest real part of a controlled mode (−∞ when there is none).
    pub(crate) fn max_controlled_real(&self) -> f64 {
        self.controlled
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether every controlled mode has a negative real part.
    pub(crate) fn stable(&self) -> bool {
        self.max_controlled_real() < 0.0
    }
}

/// The measurement matrix of the PBH observability test.
pub(crate) fn c_matrix(op: &OperatingPoint) -> DMatrix<f64> {
    let (s, c) = op.phi_d_rad.sin_cos();
    let active: Vec<_> = op.sensors.iter().filter(|k| k.p != 0.0).collect();
    let mut m = DMatrix::zeros(4 + active.len(), 6);
    m[(0, 0)] = -1.0; // ψ = C − φ_s (eq. 16)
    m[(1, 1)] = -c; // r_d − r_s = r_c − (c x_s + s y_s) (eq. 23)
    m[(1, 2)] = -s;
    m[(2, 3)] = 1.0; // φ̇
    m[(3, 4)] = c; // v − v_d = c ẋ_s + s ẏ_s (eq. 20)
    m[(3, 5)] = s;
    for (r, k) in active.iter().enumerate() {
        m[(4 + r, 0)] = k.dd_dphi;
        m[(4 + r, 2)] = k.dd_dy;
    }
    m
}

fn smallest_relative_singular_value(m: &DMatrix<Complex<f64>>) -> f64 {
    let sv = m.clone().singular_values();
    let max = sv.iter().copied().fold(0.0, f64::max);
    let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
    if max == 0.0 { 0.0 } else { min / max }
}

/// Whether `λ` is a fixed mode of `(A, B, C)`.
pub(crate) fn is_fixed_mode(
    a: &Matrix6<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    lambda: Complex<f64>,
) -> bool {
    let shifted = |i: usize, j: usize| {
        let v = Complex::new(a[(i, j)], 0.0);
        if i == j { v - lambda } else { v }
    };
    let ctrl = DMatrix::from_fn(6, 6 + b.ncols(), |i, j| {
        if j < 6 {
            shifted(i, j)
        } else {
            Complex::new(b[(i, j - 6)], 0.0)
        }
    });
    let obs = DMatrix::from_fn(6 + c.nrows(), 6, |i, j| {
        if i < 6 {
            shifted(i, j)
        } else {
            Complex::new(c[(i - 6, j)], 0.0)
        }
    });
    smallest_relative_singular_value(&ctrl) < PBH_TOLERANCE
        || smallest_relative_singular_value(&obs) < PBH_TOLERANCE
}

/// Eigenvalues of A at `op`, classified.
pub fn modes(plant: &Plant, op: &OperatingPoint) -> Modes {
    let a = a_matrix(plant, op);
    let b = b_matrix(plant, op.phi_d_rad);
    let b = DMatrix::from_fn(6, 2, |i, j| b[(i, j)]);
    let c = c_matrix(op);
    let mut out = Modes {
        controlled: Vec::with_capacity(6),
        uncontrolled: Vec::new(),
    };
    for &l in a.complex_eigenvalues().iter() {
        if is_fixed_mode(&a, &b, &c, l) {
            out.uncontrolled.push(l);
        } else {
            out.controlled.push(l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::linear::SensorLin;
    use super::super::linear::fixtures::{plant, wall};
    use super::*;

    #[test]
    fn with_the_wall_one_mode_is_fixed_at_zero() {
        let op = OperatingPoint::eq28(225f64.to_radians(), 0.1, 0.6, &wall());
        let m = modes(&plant(), &op);
        assert_eq!(m.uncontrolled.len(), 1);
        assert!(m.uncontrolled[0].norm() < 1e-9);
        assert_eq!(m.controlled.len(), 5);
        assert!(m.stable());
    }

    #[test]
    fn without_the_wall_the_lateral_position_is_fixed_too() {
        // No sensor sees anything: only ψ and r_d are fed back, and the
        // lateral direction is uncontrolled (the paper's remark on eq. 28).
        let mut op = OperatingPoint::eq28(225f64.to_radians(), 0.1, 0.6, &wall());
        for k in &mut op.sensors {
            k.p = 0.0;
        }
        let m = modes(&plant(), &op);
        assert_eq!(m.uncontrolled.len(), 2, "{m:?}");
        assert!(m.uncontrolled.iter().all(|l| l.norm() < 1e-6));
        assert!(m.stable());
    }

    #[test]
    fn an_unstable_mode_is_reported_as_controlled() {
        // A negative turning gain destabilizes the heading loop.
        let mut p = plant();
        p.k_phi = -3.0;
        let op = OperatingPoint {
            phi_d_rad: 225f64.to_radians(),
            v_d_mps: 0.1,
            sensors: vec![SensorLin {
                torque_sign: -1.0,
                alpha: 6.0,
                beta: 3.0,
                p: 0.6,
                dd_dy: 1.0,
                dd_dphi: 0.0,
            }],
        };
        let m = modes(&p, &op);
        assert!(!m.stable());
        assert!(m.max_controlled_real() > 0.1);
    }
}
