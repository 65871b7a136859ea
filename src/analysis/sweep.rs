//! The Fig. 7 sweep: eigenvalues of A over operating points and gains.
//!
//! Purpose: reproduce (or refute) "all eigenvalues except the uncontrolled
//! ones are always in the left half of the complex plane".
//!
//! Grid (the paper, section 4): φ_d = 195–255° by 20°, v_d = 0.05–0.2 m/s
//! by 0.05, p_i = 0.2–1.4 by 0.4, k_v = 1–21 by 5, k_φ = 1–21 by 5:
//! 4·4·4·5·5 = 1600 points; Table I (from the configuration) for the rest.
//!
//! Two models:
//! - [`SweepModel::Eq28`]: the paper's A (row 5 sign derived, not printed):
//!   the left sensors of the configuration are the wall-side ones, all with
//!   the same `p`, `∂d/∂y_s` from eq. 12 and no heading sensitivity;
//! - [`SweepModel::Exact`]: the Jacobian of the implemented closed loop
//!   ([`super::closed_loop`]): the robot is placed at the lateral offset at
//!   which the sensor nearest to the wall reads `d₀ = ln(n/p)/n` (so that
//!   sensor's slope is the sweep's `p`); every sensor's slope, both distance
//!   derivatives and the range limits then follow from the real geometry.
//!
//! Invariants: analysis code (allocates freely); pure.

use super::AnalysisError;
use super::closed_loop::Section33;
use super::geometry::wall_distance;
use super::linear::{OperatingPoint, Plant, WallSensor};
use super::modes::{Modes, modes};
use crate::controller::{ControllerConfig, Params, RobotConfig, SensorSide};
use serde::Serialize;

/// Which linearization to sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepModel {
    /// The paper's eq. 28.
    Eq28,
    /// The exact Jacobian of the implemented closed loop.
    Exact,
}

/// The grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepSpec {
    /// φ_d values, deg.
    pub phi_d_deg: Vec<f64>,
    /// v_d values, m/s.
    pub v_d_mps: Vec<f64>,
    /// p values (common to the sensors in eq. 28).
    pub p: Vec<f64>,
    /// k_v values, N/m.
    pub k_v: Vec<f64>,
    /// k_φ values, N·m/rad.
    pub k_phi: Vec<f64>,
}

fn grid(start: f64, step: f64, count: usize) -> Vec<f64> {
    // Rounded to 1e-9 so that 0.2 + 3·0.4 prints as 1.4.
    (0..count)
        .map(|i| ((start + step * i as f64) * 1e9).round() / 1e9)
        .collect()
}

impl SweepSpec {
    /// The grid of Fig. 7.
    pub fn fig7() -> SweepSpec {
        SweepSpec {
            phi_d_deg: grid(195.0, 20.0, 4),
            v_d_mps: grid(0.05, 0.05, 4),
            p: grid(0.2, 0.4, 4),
            k_v: grid(1.0, 5.0, 5),
            k_phi: grid(1.0, 5.0, 5),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.phi_d_deg.len() * self.v_d_mps.len() * self.p.len() * self.k_v.len() * self.k_phi.len()
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One eigenvalue, `[re, im]`.
pub(crate) type Pole = [f64; 2];

/// The result at one grid point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointResult {
    /// φ_d, deg.
    pub phi_d_deg: f64,
    /// v_d, m/s.
    pub v_d_mps: f64,
    /// p.
    pub p: f64,
    /// k_v.
    pub k_v: f64,
    /// k_φ.
    pub k_phi: f64,
    /// Lateral offset of the operating point (exact model only), m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y0_m: Option<f64>,
    /// Modes the feedback acts on.
    pub controlled: Vec<Pole>,
    /// Fixed modes.
    pub uncontrolled: Vec<Pole>,
    /// All controlled modes have Re < 0.
    pub stable: bool,
}

/// A point and its mode of interest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Extreme {
    /// Index into `per_point`.
    pub index: usize,
    /// The eigenvalue.
    pub pole: Pole,
}

/// Summary and per-point results of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// Which linearization.
    pub model: SweepModel,
    /// The wall-side sensor angles ξ_i used, deg (left sensors).
    pub xi_deg: Vec<f64>,
    /// Number of grid points.
    pub points: usize,
    /// Points where a controlled mode has Re ≥ 0.
    pub unstable_points: usize,
    /// Largest real part of any controlled mode over the sweep.
    pub max_controlled_real_part: f64,
    /// Number of fixed (uncontrolled) modes over the sweep.
    pub uncontrolled_modes: usize,
    /// Fewest and most fixed modes at one point.
    pub uncontrolled_per_point: [usize; 2],
    /// Largest |Re| of a fixed mode (they sit on the imaginary axis).
    pub max_uncontrolled_abs_real_part: f64,
    /// The controlled mode closest to the imaginary axis.
    pub slowest_controlled: Option<Extreme>,
    /// Every point.
    pub per_point: Vec<PointResult>,
}

fn pole(l: &nalgebra::Complex<f64>) -> Pole {
    [l.re, l.im]
}

/// The left (wall-side) sensors of a configuration for eq. 28.
pub fn wall_sensors(robot: &RobotConfig) -> Vec<WallSensor> {
    robot
        .ir_sensors
        .iter()
        .filter(|s| s.side == SensorSide::Left)
        .map(|s| WallSensor {
            xi_rad: s.xi_deg.to_radians(),
            alpha: s.alpha,
            beta: s.beta,
        })
        .collect()
}

/// Lateral offset at which the sensor nearest to the wall reads `d0_m`.
fn offset_for_nearest(sys: &Section33, d0_m: f64) -> Option<f64> {
    let phi = sys.phi_d_rad;
    let (sp, cp) = phi.sin_cos();
    sys.poses
        .iter()
        .filter(|pose| wall_distance(pose, 10.0, phi).is_some())
        .map(|pose| -d0_m * (phi + pose.beam_rad).sin() - (pose.x_m * sp + pose.y_m * cp))
        .reduce(f64::max)
}

/// Runs the sweep. `robot` and `ctl` give Table I and the sensors; the grid
/// overrides k_v and k_φ.
pub fn sweep(
    robot: &RobotConfig,
    ctl: &ControllerConfig,
    spec: &SweepSpec,
    model: SweepModel,
) -> Result<SweepReport, AnalysisError> {
    let base = Params::new(robot, ctl)?;
    let wall = wall_sensors(robot);
    let xi_deg = robot
        .ir_sensors
        .iter()
        .filter(|s| s.side == SensorSide::Left)
        .map(|s| s.xi_deg)
        .collect();
    if wall.is_empty() {
        return Err(AnalysisError::NoWallSensors);
    }
    let poses: Vec<_> = (0..robot.ir_sensors.len())
        .filter_map(|i| robot.sensor_pose(i))
        .collect();
    let mut per_point = Vec::with_capacity(spec.len());
    for &phi_deg in &spec.phi_d_deg {
        for &v_d in &spec.v_d_mps {
            for &p in &spec.p {
                for &k_v in &spec.k_v {
                    for &k_phi in &spec.k_phi {
                        let params = Params {
                            ctl: ControllerConfig {
                                k_v,
                                k_phi,
                                ..base.ctl
                            },
                            ..base
                        };
                        let plant = Plant::from_params(&params);
                        let phi = phi_deg.to_radians();
                        let (op, y0) = match model {
                            SweepModel::Eq28 => (OperatingPoint::eq28(phi, v_d, p, &wall), None),
                            SweepModel::Exact => {
                                let sys = Section33 {
                                    params,
                                    poses: poses.clone(),
                                    phi_d_rad: phi,
                                    v_d_mps: v_d,
                                    bearing_offset_rad: 0.0,
                                    r_c_m: 0.0,
                                };
                                let d0 = (params.ctl.n / p).ln() / params.ctl.n;
                                let y0 = offset_for_nearest(&sys, d0)
                                    .ok_or(AnalysisError::WallNotSeen { phi_d_deg: phi_deg })?;
                                (sys.operating_point(y0), Some(y0))
                            }
                        };
                        let m: Modes = modes(&plant, &op);
                        per_point.push(PointResult {
                            phi_d_deg: phi_deg,
                            v_d_mps: v_d,
                            p,
                            k_v,
                            k_phi,
                            y0_m: y0,
                            stable: m.stable(),
                            controlled: m.controlled.iter().map(pole).collect(),
                            uncontrolled: m.uncontrolled.iter().map(pole).collect(),
                        });
                    }
                }
            }
        }
    }
    Ok(summarize(model, xi_deg, per_point))
}

fn summarize(model: SweepModel, xi_deg: Vec<f64>, per_point: Vec<PointResult>) -> SweepReport {
    let mut max_re = f64::NEG_INFINITY;
    let mut slowest: Option<Extreme> = None;
    let mut unc_total = 0;
    let mut unc_range = [usize::MAX, 0];
    let mut unc_re = 0.0f64;
    for (i, pt) in per_point.iter().enumerate() {
        for c in &pt.controlled {
            if c[0] > max_re {
                max_re = c[0];
                slowest = Some(Extreme { index: i, pole: *c });
            }
        }
        unc_total += pt.uncontrolled.len();
        unc_range[0] = unc_range[0].min(pt.uncontrolled.len());
        unc_range[1] = unc_range[1].max(pt.uncontrolled.len());
        for u in &pt.uncontrolled {
            unc_re = unc_re.max(u[0].abs());
        }
    }
    if per_point.is_empty() {
        unc_range[0] = 0;
    }
    SweepReport {
        model,
        xi_deg,
        points: per_point.len(),
        unstable_points: per_point.iter().filter(|p| !p.stable).count(),
        max_controlled_real_part: max_re,
        uncontrolled_modes: unc_total,
        uncontrolled_per_point: unc_range,
        max_uncontrolled_abs_real_part: unc_re,
        slowest_controlled: slowest,
        per_point,
    }
}
