//! The nonlinear closed loop of section 3.3, driven by the controller's own
//! reference model, and its linearization.
//!
//! Purpose: tie the stability analysis to the code that drives the robot.
//! [`Section33::rhs`] evaluates `ż` for the paper's state
//! `z = (φ_s, x_s, y_s, φ̇_s, ẋ_s, ẏ_s)` by building the controller's
//! [`Inputs`] from the Fig. 4 geometry and calling
//! [`controller::reference_derivative`] — the same sensor conditioning, sign
//! conventions and eqs. 9–10 that [`controller::Controller::step`]
//! discretizes exactly. A test differentiates it numerically and compares
//! the result with [`crate::analysis::linear::a_matrix`] at [`Section33::operating_point`].
//!
//! The world of section 3.3:
//! - the desired state moves at `v_d` along `φ_d`; `(x_s, y_s, φ_s)` is the
//!   robot's deviation from it (the robot is at `x_d + x_s`, …);
//! - the wall is the line `y_s = 0` ([`super::geometry`]), the robot above it;
//! - the sound arrives from the world direction `φ_d + C` (eq. 16:
//!   `ψ = C − φ_s`), and its range obeys eq. 23 exactly:
//!   `r_d − r_s = r_c − (c x_s + s y_s)` (a far source along `φ_d`);
//! - the robot is the reference model (the wheel controllers track
//!   perfectly) and obeys the nonholonomic constraint: its velocity is
//!   `v (cos φ, sin φ)` with `v` the projection of `(ẋ, ẏ)` on the heading;
//!   so `ẍ = v̇ cos φ − v φ̇ sin φ`, `ÿ = v̇ sin φ + v φ̇ cos φ`. The lateral
//!   velocity is conserved, which is the fixed mode of eq. 27.
//!
//! Invariants: pure; the constants `C` and `r_c` of [`Section33::balanced`]
//! make the operating point an equilibrium of the translational and
//! rotational dynamics, where the Jacobian has exactly the form of A (as
//! long as `r_d` stays below `sound_range_max_m` and `C` within ±π, where
//! the controller's sound terms are linear). Requires k_φ, k_v > 0.

use super::geometry::{wall_distance, wall_distance_gradient};
use super::linear::{OperatingPoint, SensorLin};
use crate::controller::{
    self, Fault, Inputs, IrMeasurement, MAX_IR_SENSORS, ModelState, Params, SensorPose, SoundInput,
};
use nalgebra::{Matrix6, Vector6};

/// The closed loop of section 3.3 around one desired state.
#[derive(Debug, Clone)]
pub struct Section33 {
    /// The controller's parameters (gains, robot, sensors).
    pub params: Params,
    /// Sensor poses, indexed like the readings.
    pub poses: Vec<SensorPose>,
    /// φ_d, rad.
    pub phi_d_rad: f64,
    /// v_d, m/s.
    pub v_d_mps: f64,
    /// C of eq. 16, rad.
    pub bearing_offset_rad: f64,
    /// r_c of eq. 25, m.
    pub r_c_m: f64,
}

impl Section33 {
    /// The controller's inputs in state `z`.
    pub(crate) fn inputs(&self, z: &Vector6<f64>) -> Inputs {
        let (s, c) = self.phi_d_rad.sin_cos();
        let heading = self.phi_d_rad + z[0];
        let mut ir = [IrMeasurement::clear(); MAX_IR_SENSORS];
        for (r, pose) in ir.iter_mut().zip(&self.poses) {
            if let Some(d) = wall_distance(pose, z[2], heading) {
                *r = IrMeasurement::at(d);
            }
        }
        let range = self.params.ctl.r_s_m + self.r_c_m - (c * z[1] + s * z[2]);
        Inputs {
            sound: SoundInput::fresh(self.bearing_offset_rad - z[0], Some(range)),
            ir,
        }
    }

    /// `ż` in state `z`.
    pub fn rhs(&self, z: &Vector6<f64>) -> Result<Vector6<f64>, Fault> {
        let (s, c) = self.phi_d_rad.sin_cos();
        let heading = self.phi_d_rad + z[0];
        let (sp, cp) = heading.sin_cos();
        let (xdot, ydot) = (z[4] + self.v_d_mps * c, z[5] + self.v_d_mps * s);
        let state = ModelState {
            v_mps: xdot * cp + ydot * sp,
            yaw_rate_radps: z[3],
        };
        let d = controller::reference_derivative(&self.params, state, &self.inputs(z))?;
        let v = state.v_mps;
        let w = state.yaw_rate_radps;
        Ok(Vector6::new(
            z[3],
            z[4],
            z[5],
            d.yaw_rate_radps,
            d.v_mps * cp - v * w * sp,
            d.v_mps * sp + v * w * cp,
        ))
    }

    /// The closed loop with `C` and `r_c` chosen so that the robot at
    /// lateral offset `y0_m`, on the desired heading at the desired speed,
    /// is in equilibrium (φ̈ = 0, v̇ = 0).
    pub fn balanced(
        params: Params,
        poses: Vec<SensorPose>,
        phi_d_rad: f64,
        v_d_mps: f64,
        y0_m: f64,
    ) -> Result<Section33, Fault> {
        let mut sys = Section33 {
            params,
            poses,
            phi_d_rad,
            v_d_mps,
            bearing_offset_rad: 0.0,
            r_c_m: 0.0,
        };
        // Probe with C = 0 and r_d = r_s (r_c = s·y0): the drive is then the
        // obstacle part alone; solve both balances for C and r_c.
        let z0 = Self::operating_state(y0_m);
        let s = phi_d_rad.sin();
        sys.r_c_m = s * y0_m;
        let probe = sys.rhs(&z0)?;
        let p = &sys.params;
        // I φ̈ = k_φ C + τ_obs − C_φ·0  →  C = −I φ̈ / k_φ.
        sys.bearing_offset_rad = -p.inertia_kgm2 * probe[3] / p.ctl.k_phi;
        // M v̇ = k_v (r_c − s y0) + F_obs − C_v v_d  →  shift r_c to zero it.
        let v_dot = probe[4] * phi_d_rad.cos() + probe[5] * s;
        sys.r_c_m -= p.mass_kg * v_dot / p.ctl.k_v;
        Ok(sys)
    }

    /// The state `(0, 0, y0, 0, 0, 0)`.
    pub fn operating_state(y0_m: f64) -> Vector6<f64> {
        Vector6::new(0.0, 0.0, y0_m, 0.0, 0.0, 0.0)
    }

    /// The analytic linearization at `(0, 0, y0, 0, 0, 0)`: every sensor's
    /// slope `p_i` and distance derivatives from the geometry, zero where
    /// the reading is out of range or clamped.
    pub fn operating_point(&self, y0_m: f64) -> OperatingPoint {
        let p = &self.params;
        let sensors = self
            .poses
            .iter()
            .zip(&p.ir[..p.ir_count])
            .filter_map(|(pose, w)| {
                let d = wall_distance(pose, y0_m, self.phi_d_rad)?;
                let (dd_dy, dd_dphi) = wall_distance_gradient(pose, y0_m, self.phi_d_rad)?;
                let in_range = d > p.ir_min_range_m && d < p.ir_max_range_m;
                Some(SensorLin {
                    torque_sign: w.torque_sign,
                    alpha: w.alpha,
                    beta: w.beta,
                    p: if in_range {
                        p.ctl.n * (-p.ctl.n * d).exp()
                    } else {
                        0.0
                    },
                    dd_dy,
                    dd_dphi,
                })
            })
            .collect();
        OperatingPoint {
            phi_d_rad: self.phi_d_rad,
            v_d_mps: self.v_d_mps,
            sensors,
        }
    }

    /// Central-difference Jacobian of [`Self::rhs`] at `z0`.
    pub fn numerical_jacobian(&self, z0: &Vector6<f64>, h: f64) -> Result<Matrix6<f64>, Fault> {
        let mut j = Matrix6::zeros();
        for k in 0..6 {
            let mut zp = *z0;
            let mut zm = *z0;
            zp[k] += h;
            zm[k] -= h;
            let col = (self.rhs(&zp)? - self.rhs(&zm)?) / (2.0 * h);
            j.set_column(k, &col);
        }
        Ok(j)
    }
}
