//! The reference model (eqs. 9–10) and the wheel kinematics (eqs. 3–4).
//!
//! Purpose: the state of the model (translational speed v and yaw rate φ̇),
//! its time derivative, and its integration over one control step.
//!
//! Algorithm: eqs. 9–10 are two decoupled first-order linear ODEs in the
//! state, driven by a torque τ and a force F (their right-hand sides):
//!
//! ```text
//! I φ̈ + C_φ φ̇ = τ        (eq. 9)
//! M v̇ + C_v v = F        (eq. 10)
//! ```
//!
//! τ and F depend only on the sensor inputs, which the controller holds
//! constant over a step (zero-order hold). For a constant input the solution
//! is exact: `x(t+dt) = x + (u/C − x)·(1 − e^{−C dt/J})`, computed with
//! `expm1` so that small `C dt/J` loses no precision. The integration is
//! therefore exact for any dt: a trajectory differs between control rates
//! only by how often the inputs are sampled.
//!
//! Invariants: C_φ, C_v, I, M > 0 (guaranteed by [`super::Params`]); finite
//! inputs give finite outputs.

use super::config::Params;

/// The reference model's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModelState {
    /// v: translational speed, m/s (forward positive).
    pub v_mps: f64,
    /// φ̇: yaw rate, rad/s (CCW, i.e. left turn, positive).
    pub yaw_rate_radps: f64,
}

/// The right-hand sides of eqs. 9 and 10.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModelDrive {
    /// τ: the right-hand side of eq. 9, N·m (positive turns left).
    pub yaw_torque_nm: f64,
    /// F: the right-hand side of eq. 10, N (positive drives forwards).
    pub force_n: f64,
}

impl ModelDrive {
    /// Component-wise sum.
    pub(crate) fn plus(self, o: ModelDrive) -> ModelDrive {
        ModelDrive {
            yaw_torque_nm: self.yaw_torque_nm + o.yaw_torque_nm,
            force_n: self.force_n + o.force_n,
        }
    }
}

/// Time derivative of the state: (v̇, φ̈) from eqs. 10 and 9.
pub(crate) fn derivative(p: &Params, s: ModelState, d: ModelDrive) -> ModelState {
    ModelState {
        v_mps: (d.force_n - p.ctl.c_v * s.v_mps) / p.mass_kg,
        yaw_rate_radps: (d.yaw_torque_nm - p.ctl.c_phi * s.yaw_rate_radps) / p.inertia_kgm2,
    }
}

/// Exact step of `J ẋ + C x = u` over `dt` for a constant `u`.
fn relax(x: f64, u: f64, c: f64, j: f64, dt: f64) -> f64 {
    let g = -(-c * dt / j).exp_m1(); // 1 − e^{−C dt / J}
    x + (u / c - x) * g
}

/// The state after `dt_s` seconds of constant drive `d` (exact).
pub fn integrate(p: &Params, s: ModelState, d: ModelDrive, dt_s: f64) -> ModelState {
    ModelState {
        v_mps: relax(s.v_mps, d.force_n, p.ctl.c_v, p.mass_kg, dt_s),
        yaw_rate_radps: relax(
            s.yaw_rate_radps,
            d.yaw_torque_nm,
            p.ctl.c_phi,
            p.inertia_kgm2,
            dt_s,
        ),
    }
}

/// Wheel angular speeds (left, right) in rad/s for a body motion (eqs. 3–4):
/// `R_w θ̇_r = v + L φ̇`, `R_w θ̇_l = v − L φ̇`.
pub fn wheels_from_body(p: &Params, s: ModelState) -> (f64, f64) {
    let turn = p.half_track_m * s.yaw_rate_radps;
    (
        (s.v_mps - turn) / p.wheel_radius_m,
        (s.v_mps + turn) / p.wheel_radius_m,
    )
}

/// The body motion of wheel speeds (left, right): the inverse of eqs. 3–4.
pub(crate) fn body_from_wheels(p: &Params, left_radps: f64, right_radps: f64) -> ModelState {
    ModelState {
        v_mps: p.wheel_radius_m * (right_radps + left_radps) / 2.0,
        yaw_rate_radps: p.wheel_radius_m * (right_radps - left_radps) / (2.0 * p.half_track_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{ControllerConfig, RobotConfig};

    fn params() -> Params {
        Params::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap()
    }

    #[test]
    fn exact_step_matches_the_closed_form_solution_for_any_dt() {
        let p = params();
        let d = ModelDrive {
            yaw_torque_nm: 0.7,
            force_n: 2.0,
        };
        let s0 = ModelState {
            v_mps: -0.1,
            yaw_rate_radps: 0.3,
        };
        let t = 1.3;
        let exact_v =
            2.0 / p.ctl.c_v + (s0.v_mps - 2.0 / p.ctl.c_v) * (-p.ctl.c_v * t / p.mass_kg).exp();
        let exact_w = 0.7 / p.ctl.c_phi
            + (s0.yaw_rate_radps - 0.7 / p.ctl.c_phi) * (-p.ctl.c_phi * t / p.inertia_kgm2).exp();
        for steps in [1usize, 13, 130, 1300] {
            let dt = t / steps as f64;
            let mut s = s0;
            for _ in 0..steps {
                s = integrate(&p, s, d, dt);
            }
            assert!((s.v_mps - exact_v).abs() < 1e-12, "{steps}");
            assert!((s.yaw_rate_radps - exact_w).abs() < 1e-12, "{steps}");
        }
    }

    #[test]
    fn small_step_agrees_with_the_derivative() {
        let p = params();
        let d = ModelDrive {
            yaw_torque_nm: -0.4,
            force_n: 1.0,
        };
        let s = ModelState {
            v_mps: 0.2,
            yaw_rate_radps: -0.1,
        };
        let dt = 1e-7;
        let n = integrate(&p, s, d, dt);
        let f = derivative(&p, s, d);
        assert!(((n.v_mps - s.v_mps) / dt - f.v_mps).abs() < 1e-5);
        assert!(((n.yaw_rate_radps - s.yaw_rate_radps) / dt - f.yaw_rate_radps).abs() < 1e-5);
    }

    #[test]
    fn wheel_kinematics_round_trip_and_signs() {
        let p = params();
        let s = ModelState {
            v_mps: 0.2,
            yaw_rate_radps: 0.5,
        };
        let (l, r) = wheels_from_body(&p, s);
        assert!(r > l, "a left turn spins the right wheel faster");
        assert!((l - (0.2 - 0.125) / 0.03).abs() < 1e-12);
        let b = body_from_wheels(&p, l, r);
        assert!((b.v_mps - s.v_mps).abs() < 1e-12);
        assert!((b.yaw_rate_radps - s.yaw_rate_radps).abs() < 1e-12);
    }
}
