//! The linearized closed loop of section 3.3: the matrix A of eq. 28.
//!
//! Purpose: build A from the robot, the gains and the linearized sensor
//! terms, in the paper's state `z = (φ_s, x_s, y_s, φ̇_s, ẋ_s, ẏ_s)`.
//!
//! Derivation (docs/analysis.md has it in full). With `c = cos φ_d`,
//! `s = sin φ_d` and `e_i ≃ −p_i d_i + q_i` (eq. 15), eq. 24 gives row 4
//! and eqs. 25 and 27 solved for `ẍ_s`, `ÿ_s` give rows 5 and 6. Write
//! `P = c ẍ_s + s ÿ_s` (eq. 25 divided by M) and `Q = s ẍ_s − c ÿ_s =
//! −v_d φ̇_s` (eq. 27); then `ẍ_s = c P + s Q` and `ÿ_s = s P − c Q`:
//!
//! ```text
//! row 4: [ −k_φ/I, 0, −a/I, −C_φ/I, 0, 0 ]
//! row 5: [ 0, −c²k_v/M, −c(s k_v + b)/M, −s v_d, −c²C_v/M, −cs C_v/M ]
//! row 6: [ 0, −cs k_v/M, −s(s k_v + b)/M,  c v_d, −cs C_v/M, −s²C_v/M ]
//! ```
//!
//! Row 5 column 2 is `−c²k_v/M`; the extracted text's `+c²k_v/M` is a sign
//! error: it breaks the `c : s` proportionality of rows 5 and 6 that eq. 25
//! imposes, so the constraint mode leaves 0, and every one of the 1600
//! Fig. 7 points gets an eigenvalue with Re > 0 (574 even when the
//! eigenvalue nearest 0 is set aside).
//!
//! This module builds the general form, in which every sensor `i`
//! contributes through `p_i = n e^{−n d_i}` (the slope of its term), its
//! side sign `σ_i` of eq. 9 and both partial derivatives of its distance,
//! `∂d_i/∂y_s` and `∂d_i/∂φ_s`:
//!
//! ```text
//! ∂τ/∂φ_s = −k_φ − Σ σ_i α_i p_i ∂d_i/∂φ_s     ∂τ/∂y_s = −Σ σ_i α_i p_i ∂d_i/∂y_s
//! ∂F/∂φ_s =  Σ β_i p_i ∂d_i/∂φ_s               ∂F/∂y_s = −k_v s + Σ β_i p_i ∂d_i/∂y_s
//! ∂F/∂x_s = −k_v c
//! ```
//!
//! The paper's eq. 28 is the case "wall-side (left, σ = −1) sensors only,
//! `∂d_i/∂y_s = −1/cos(ξ_i − φ_d)` (eq. 12), `∂d_i/∂φ_s = 0`", for which
//! `a = Σ α_i p_i / cos(ξ_i − φ_d)` and `b = Σ β_i p_i / cos(ξ_i − φ_d)`.
//!
//! Invariants: pure; A is 6×6 and finite for finite inputs.

use nalgebra::{Matrix6, SMatrix};

/// Robot and gains of the linear analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// M, kg.
    pub mass_kg: f64,
    /// I, kg·m².
    pub inertia_kgm2: f64,
    /// C_v, N·s/m.
    pub c_v: f64,
    /// C_φ, N·m·s/rad.
    pub c_phi: f64,
    /// k_v, N/m.
    pub k_v: f64,
    /// k_φ, N·m/rad.
    pub k_phi: f64,
}

impl Plant {
    /// From the controller's run-time parameters.
    pub fn from_params(p: &crate::controller::Params) -> Plant {
        Plant {
            mass_kg: p.mass_kg,
            inertia_kgm2: p.inertia_kgm2,
            c_v: p.ctl.c_v,
            c_phi: p.ctl.c_phi,
            k_v: p.ctl.k_v,
            k_phi: p.ctl.k_phi,
        }
    }
}

/// One sensor's linearized term at the operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorLin {
    /// σ_i of eq. 9: +1 right, −1 left.
    pub torque_sign: f64,
    /// α_i, N·m.
    pub alpha: f64,
    /// β_i, N.
    pub beta: f64,
    /// p_i = n e^{−n d_i} (eq. 15); 0 when the sensor sees nothing or its
    /// reading is clamped.
    pub p: f64,
    /// ∂d_i/∂y_s.
    pub dd_dy: f64,
    /// ∂d_i/∂φ_s (0 in eq. 12).
    pub dd_dphi: f64,
}

/// Operating point of the linearization.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// φ_d, rad.
    pub phi_d_rad: f64,
    /// v_d, m/s.
    pub v_d_mps: f64,
    /// The sensors' linearized terms (those that see nothing may be left out).
    pub sensors: Vec<SensorLin>,
}

/// The wall-side sensors of eq. 28: mounting angle ξ_i (rad), α_i, β_i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSensor {
    /// ξ_i, rad.
    pub xi_rad: f64,
    /// α_i.
    pub alpha: f64,
    /// β_i.
    pub beta: f64,
}

impl OperatingPoint {
    /// The paper's operating point: wall-side sensors with a common `p`,
    /// `∂d/∂y_s` from eq. 12 and no heading sensitivity.
    pub(crate) fn eq28(
        phi_d_rad: f64,
        v_d_mps: f64,
        p: f64,
        wall: &[WallSensor],
    ) -> OperatingPoint {
        OperatingPoint {
            phi_d_rad,
            v_d_mps,
            sensors: wall
                .iter()
                .map(|w| SensorLin {
                    torque_sign: -1.0,
                    alpha: w.alpha,
                    beta: w.beta,
                    p,
                    dd_dy: -1.0 / (w.xi_rad - phi_d_rad).cos(),
                    dd_dphi: 0.0,
                })
                .collect(),
        }
    }
}

/// The input matrix of the closed loop's two forcing channels (torque τ
/// and force F): the columns along which the controller acts.
pub(crate) fn b_matrix(plant: &Plant, phi_d_rad: f64) -> SMatrix<f64, 6, 2> {
    let (s, c) = phi_d_rad.sin_cos();
    let mut b = SMatrix::<f64, 6, 2>::zeros();
    b[(3, 0)] = 1.0 / plant.inertia_kgm2;
    b[(4, 1)] = c / plant.mass_kg;
    b[(5, 1)] = s / plant.mass_kg;
    b
}

/// A of eq. 28 in its general form (module documentation).
pub fn a_matrix(plant: &Plant, op: &OperatingPoint) -> Matrix6<f64> {
    let (s, c) = op.phi_d_rad.sin_cos();
    let (m, i) = (plant.mass_kg, plant.inertia_kgm2);
    let mut tau_phi = -plant.k_phi;
    let mut tau_y = 0.0;
    let mut f_phi = 0.0;
    let mut f_y = -plant.k_v * s;
    let f_x = -plant.k_v * c;
    for k in &op.sensors {
        tau_phi -= k.torque_sign * k.alpha * k.p * k.dd_dphi;
        tau_y -= k.torque_sign * k.alpha * k.p * k.dd_dy;
        f_phi += k.beta * k.p * k.dd_dphi;
        f_y += k.beta * k.p * k.dd_dy;
    }
    let vd = op.v_d_mps;
    let cv = plant.c_v;
    #[rustfmt::skip]
    let a = Matrix6::new(
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        tau_phi / i, 0.0, tau_y / i, -plant.c_phi / i, 0.0, 0.0,
        c * f_phi / m, c * f_x / m, c * f_y / m, -s * vd, -c * c * cv / m, -c * s * cv / m,
        s * f_phi / m, s * f_x / m, s * f_y / m, c * vd, -c * s * cv / m, -s * s * cv / m,
    );
    a
}

/// A exactly as eq. 28 prints it, from `a` and `b`. `printed_sign = true`
/// reproduces the extracted text's `+c²k_v/M` in row 5 (wrong; kept to
/// show its effect), `false` the derived `−c²k_v/M`.
pub fn a_matrix_as_printed(
    plant: &Plant,
    phi_d_rad: f64,
    v_d_mps: f64,
    a: f64,
    b: f64,
    printed_sign: bool,
) -> Matrix6<f64> {
    let (s, c) = phi_d_rad.sin_cos();
    let (m, i, kv, cv) = (plant.mass_kg, plant.inertia_kgm2, plant.k_v, plant.c_v);
    let r5x = if printed_sign {
        c * c * kv / m
    } else {
        -c * c * kv / m
    };
    #[rustfmt::skip]
    let a = Matrix6::new(
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        -plant.k_phi / i, 0.0, -a / i, -plant.c_phi / i, 0.0, 0.0,
        0.0, r5x, -(c * s * kv + b * c) / m, -s * v_d_mps, -c * c * cv / m, -c * s * cv / m,
        0.0, -c * s * kv / m, -(s * s * kv + b * s) / m, c * v_d_mps, -c * s * cv / m, -s * s * cv / m,
    );
    a
}

/// `a` and `b` of eq. 28 for wall-side sensors with a common `p`.
pub fn eq28_a_b(phi_d_rad: f64, p: f64, wall: &[WallSensor]) -> (f64, f64) {
    wall.iter().fold((0.0, 0.0), |(a, b), w| {
        let k = p / (w.xi_rad - phi_d_rad).cos();
        (a + w.alpha * k, b + w.beta * k)
    })
}

#[cfg(test)]
/// The left eigenvector `ℓ = (v_d, 0, 0, 0, s, −c)` with `ℓ A = 0`: the
/// linearized lateral velocity `w = s ẋ_s − c ẏ_s + v_d φ_s`, which the
/// nonholonomic constraint (eq. 26) keeps at zero. Eq. 27 is its time
/// derivative, so A conserves `w`: one eigenvalue is exactly 0 and the
/// forcing channels cannot move it (`ℓ B = 0`).
pub(crate) fn constraint_row(phi_d_rad: f64, v_d_mps: f64) -> SMatrix<f64, 1, 6> {
    let (s, c) = phi_d_rad.sin_cos();
    SMatrix::<f64, 1, 6>::from_row_slice(&[v_d_mps, 0.0, 0.0, 0.0, s, -c])
}

/// Table I plant and the default wall-side sensors, for unit tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::{Plant, WallSensor};

    pub(crate) fn plant() -> Plant {
        Plant {
            mass_kg: 9.6,
            inertia_kgm2: 0.24,
            c_v: 5.0,
            c_phi: 1.25,
            k_v: 5.0,
            k_phi: 3.0,
        }
    }

    pub(crate) fn wall() -> [WallSensor; 2] {
        [
            WallSensor {
                xi_rad: 60f64.to_radians(),
                alpha: 6.0,
                beta: 3.0,
            },
            WallSensor {
                xi_rad: 20f64.to_radians(),
                alpha: 3.6,
                beta: 1.8,
            },
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{plant, wall};
    use super::*;

    #[test]
    fn general_form_reduces_to_the_derived_eq_28() {
        for phi_deg in [195.0f64, 215.0, 235.0, 255.0] {
            let phi = phi_deg.to_radians();
            let op = OperatingPoint::eq28(phi, 0.1, 0.6, &wall());
            let (a, b) = eq28_a_b(phi, 0.6, &wall());
            let g = a_matrix(&plant(), &op);
            let printed = a_matrix_as_printed(&plant(), phi, 0.1, a, b, false);
            assert!((g - printed).abs().max() < 1e-12, "{phi_deg}");
            // The printed sign differs exactly in row 5, column 2.
            let typo = a_matrix_as_printed(&plant(), phi, 0.1, a, b, true);
            let d = typo - printed;
            assert!((d[(4, 1)] - 2.0 * phi.cos().powi(2) * 5.0 / 9.6).abs() < 1e-12);
            assert!(d.abs().sum() - d[(4, 1)].abs() < 1e-12);
        }
    }

    #[test]
    fn constraint_mode_is_conserved_and_unforced() {
        let phi = 225f64.to_radians();
        let op = OperatingPoint::eq28(phi, 0.15, 1.0, &wall());
        let l = constraint_row(phi, 0.15);
        assert!((l * a_matrix(&plant(), &op)).abs().max() < 1e-12);
        assert!((l * b_matrix(&plant(), phi)).abs().max() < 1e-15);
    }

    #[test]
    fn rows_5_and_6_are_proportional_to_cos_and_sin_except_the_constraint_column() {
        let phi = 205f64.to_radians();
        let (s, c) = phi.sin_cos();
        let a = a_matrix(&plant(), &OperatingPoint::eq28(phi, 0.1, 0.2, &wall()));
        for j in [0, 1, 2, 4, 5] {
            assert!((a[(4, j)] * s - a[(5, j)] * c).abs() < 1e-12, "column {j}");
        }
    }
}
