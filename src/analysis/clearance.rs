//! The positional analysis of section 3.3 (eqs. 29–31): how far from the
//! wall the robot is when it gets past the wall's end (`x_s = 0`).
//!
//! Purpose: compute `y_s` at `x_s = 0` for given α_i, β_i and check the
//! paper's claims: `y_s > 0`; `y_s` grows with β (eq. 30); `y_s > L` is
//! reachable by increasing β; `φ_s < 0` for large α (eq. 31).
//!
//! Algorithm, for each scale `k` of the β_i (β_i = k β_i⁰, Table I at k = 1):
//! - linear (the paper): the wall-side (left) sensors with
//!   `p_i = n e^{−n d₀}`, `q_i = e^{−n d₀}(1 + n d₀)` (eq. 15 linearized at
//!   the distance d₀), and
//!   `y_s = (C_v v_d + Σ β_i (p_i ρ_i + q_i) − k_v r_c) / (−k_v s − Σ β_i p_i/cos(ξ_i − φ_d))`
//!   (eq. 29; ρ_i, the sensor's distance from the centre, is the paper's L);
//!   `dy_s/dk` in closed form (eq. 30 generalized to a common scale of
//!   unequal β_i), checked against a central difference; φ_s from eq. 31;
//! - nonlinear: the same force balance along the heading, `M v̇ = 0` at
//!   `x_s = 0`, speed v_d and heading φ_d, evaluated with the controller's
//!   own reference model ([`super::closed_loop::Section33`]: real geometry,
//!   exact exponentials, range limits) and solved for `y_s` by bisection.
//!
//! Caveat (docs/analysis.md): eqs. 29–31 describe an equilibrium of
//! `ż = Az + h` with `φ_s ≠ 0` and zero deviation velocities, which violates
//! the nonholonomic constraint unless φ_s = 0; the analysis is the paper's
//! and is reproduced as such.
//!
//! Invariants: pure.

use super::AnalysisError;
use super::closed_loop::Section33;
use super::geometry::wall_distance;
use crate::controller::{ControllerConfig, Params, RobotConfig, SensorSide};
use nalgebra::Vector6;
use serde::Serialize;

/// Inputs of the positional analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClearanceSpec {
    /// φ_d, deg.
    pub phi_d_deg: f64,
    /// v_d, m/s.
    pub v_d_mps: f64,
    /// r_c: range error at the desired state (eq. 25), m.
    pub r_c_m: f64,
    /// C: bearing of the sound relative to φ_d (eq. 16), rad.
    pub bearing_offset_rad: f64,
    /// d₀: distance at which eq. 15 is linearized, m.
    pub d0_m: f64,
    /// Scales of the β_i to evaluate.
    pub beta_scales: Vec<f64>,
}

impl Default for ClearanceSpec {
    fn default() -> Self {
        ClearanceSpec {
            phi_d_deg: 225.0,
            v_d_mps: 0.1,
            r_c_m: 0.2,
            bearing_offset_rad: 0.0,
            d0_m: 0.3,
            beta_scales: vec![0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0],
        }
    }
}

/// One β scale.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClearanceRow {
    /// k: β_i = k β_i⁰.
    pub beta_scale: f64,
    /// y_s from eq. 29, m.
    pub y_s_linear_m: f64,
    /// dy_s/dk from the closed form (eq. 30), m.
    pub dys_dk_eq30: f64,
    /// dy_s/dk by central difference of eq. 29, m.
    pub dys_dk_numeric: f64,
    /// φ_s from eq. 31, rad.
    pub phi_s_linear_rad: f64,
    /// Distance the nearest wall-side sensor would read at `y_s_linear_m`
    /// (eq. 12), m: far from d₀ means the linearization is not consistent.
    pub nearest_reading_linear_m: f64,
    /// y_s from the nonlinear balance, m (`None`: no balance in range).
    pub y_s_nonlinear_m: Option<f64>,
}

/// The paper's claims, checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claims {
    /// Eq. 29 at k = 1 gives y_s > 0.
    pub y_s_positive_at_table_one: bool,
    /// Eq. 30 is positive at every scale.
    pub y_s_grows_with_beta_linear: bool,
    /// The nonlinear y_s increases over the scales where it exists.
    pub y_s_grows_with_beta_nonlinear: bool,
    /// Smallest evaluated scale with y_s > L (linear).
    pub min_scale_clear_linear: Option<f64>,
    /// Smallest evaluated scale with y_s > L (nonlinear).
    pub min_scale_clear_nonlinear: Option<f64>,
    /// Smallest evaluated scale with y_s > the body radius (nonlinear): the
    /// body does not touch the wall.
    pub min_scale_no_contact_nonlinear: Option<f64>,
    /// Eq. 31 gives φ_s < C at k = 1.
    pub phi_s_below_c_at_table_one: bool,
}

/// Result of the positional analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClearanceReport {
    /// The inputs.
    pub spec: ClearanceSpec,
    /// L, m.
    pub half_track_m: f64,
    /// Body radius, m.
    pub body_radius_m: f64,
    /// p_i at d₀.
    pub p: f64,
    /// q_i at d₀.
    pub q: f64,
    /// One row per scale.
    pub rows: Vec<ClearanceRow>,
    /// The claims.
    pub claims: Claims,
}

struct Wall {
    cos: f64,
    rho: f64,
    alpha: f64,
    beta: f64,
}

struct Linear {
    n0: f64,
    big_p: f64,
    d0: f64,
    big_q: f64,
}

impl Linear {
    fn y(&self, k: f64) -> f64 {
        (self.n0 + k * self.big_p) / (self.d0 - k * self.big_q)
    }
    fn dy_dk(&self, k: f64) -> f64 {
        let d = self.d0 - k * self.big_q;
        (self.big_p * self.d0 + self.n0 * self.big_q) / (d * d)
    }
}

/// Runs the positional analysis.
pub fn clearance(
    robot: &RobotConfig,
    ctl: &ControllerConfig,
    spec: &ClearanceSpec,
) -> Result<ClearanceReport, AnalysisError> {
    let params = Params::new(robot, ctl)?;
    let phi = spec.phi_d_deg.to_radians();
    let (s, _) = phi.sin_cos();
    let walls: Vec<Wall> = robot
        .ir_sensors
        .iter()
        .filter(|x| x.side == SensorSide::Left)
        .map(|x| Wall {
            cos: (x.xi_deg.to_radians() - phi).cos(),
            rho: robot.body_radius_m - x.inset_m,
            alpha: x.alpha,
            beta: x.beta,
        })
        .collect();
    if walls.is_empty() {
        return Err(AnalysisError::NoWallSensors);
    }
    let n = params.ctl.n;
    let e0 = (-n * spec.d0_m).exp();
    let (p, q) = (n * e0, e0 * (1.0 + n * spec.d0_m));
    let lin = Linear {
        n0: params.ctl.c_v * spec.v_d_mps - params.ctl.k_v * spec.r_c_m,
        big_p: walls.iter().map(|w| w.beta * (p * w.rho + q)).sum(),
        d0: -params.ctl.k_v * s,
        big_q: walls.iter().map(|w| w.beta * p / w.cos).sum(),
    };
    let phi_s = |y: f64| {
        spec.bearing_offset_rad
            - walls
                .iter()
                .map(|w| w.alpha * (p * y / w.cos + p * w.rho + q))
                .sum::<f64>()
                / params.ctl.k_phi
    };
    let poses: Vec<_> = (0..robot.ir_sensors.len())
        .filter_map(|i| robot.sensor_pose(i))
        .collect();
    let mut rows = Vec::with_capacity(spec.beta_scales.len());
    for &k in &spec.beta_scales {
        let y = lin.y(k);
        let h = 1e-6 * k.abs().max(1.0);
        let nearest = walls
            .iter()
            .map(|w| -y / w.cos - w.rho)
            .fold(f64::INFINITY, f64::min);
        let mut scaled = params;
        for w in &mut scaled.ir[..scaled.ir_count] {
            w.beta *= k;
        }
        rows.push(ClearanceRow {
            beta_scale: k,
            y_s_linear_m: y,
            dys_dk_eq30: lin.dy_dk(k),
            dys_dk_numeric: (lin.y(k + h) - lin.y(k - h)) / (2.0 * h),
            phi_s_linear_rad: phi_s(y),
            nearest_reading_linear_m: nearest,
            y_s_nonlinear_m: nonlinear_offset(scaled, &poses, phi, spec),
        });
    }
    let claims = claims(&rows, robot.half_track_m, robot.body_radius_m, spec);
    Ok(ClearanceReport {
        spec: spec.clone(),
        half_track_m: robot.half_track_m,
        body_radius_m: robot.body_radius_m,
        p,
        q,
        rows,
        claims,
    })
}

fn claims(rows: &[ClearanceRow], l: f64, body: f64, spec: &ClearanceSpec) -> Claims {
    let at_one = rows.iter().find(|r| r.beta_scale == 1.0);
    let nl: Vec<f64> = rows.iter().filter_map(|r| r.y_s_nonlinear_m).collect();
    Claims {
        y_s_positive_at_table_one: at_one.is_some_and(|r| r.y_s_linear_m > 0.0),
        y_s_grows_with_beta_linear: rows.iter().all(|r| r.dys_dk_eq30 > 0.0),
        y_s_grows_with_beta_nonlinear: nl.len() >= 2 && nl.windows(2).all(|w| w[1] > w[0]),
        min_scale_clear_linear: rows
            .iter()
            .find(|r| r.y_s_linear_m > l)
            .map(|r| r.beta_scale),
        min_scale_clear_nonlinear: rows
            .iter()
            .find(|r| r.y_s_nonlinear_m.is_some_and(|y| y > l))
            .map(|r| r.beta_scale),
        min_scale_no_contact_nonlinear: rows
            .iter()
            .find(|r| r.y_s_nonlinear_m.is_some_and(|y| y > body))
            .map(|r| r.beta_scale),
        phi_s_below_c_at_table_one: at_one
            .is_some_and(|r| r.phi_s_linear_rad < spec.bearing_offset_rad),
    }
}

/// Root of the nonlinear balance `M v̇(y) = 0` at `x_s = 0`, between the
/// offset where the nearest sensor reads its minimum range and 10 m.
fn nonlinear_offset(
    params: Params,
    poses: &[crate::controller::SensorPose],
    phi: f64,
    spec: &ClearanceSpec,
) -> Option<f64> {
    let sys = Section33 {
        params,
        poses: poses.to_vec(),
        phi_d_rad: phi,
        v_d_mps: spec.v_d_mps,
        bearing_offset_rad: spec.bearing_offset_rad,
        r_c_m: spec.r_c_m,
    };
    let (sp, cp) = phi.sin_cos();
    let force = |y: f64| -> Option<f64> {
        let d = sys.rhs(&Vector6::new(0.0, 0.0, y, 0.0, 0.0, 0.0)).ok()?;
        // Along the heading: v̇ = c ẍ + s ÿ at φ_s = 0, φ̇ = 0.
        Some(params.mass_kg * (d[4] * cp + d[5] * sp))
    };
    let mut lo = poses
        .iter()
        .filter(|pose| wall_distance(pose, 10.0, phi).is_some())
        .map(|pose| {
            -params.ir_min_range_m * (phi + pose.beam_rad).sin() - (pose.x_m * sp + pose.y_m * cp)
        })
        .reduce(f64::max)?;
    let mut hi = 10.0;
    let (flo, fhi) = (force(lo)?, force(hi)?);
    if flo > 0.0 || fhi < 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if force(mid)? < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}
