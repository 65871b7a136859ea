//! The wall of section 3.3 (Fig. 4) as the infrared sensors see it.
//!
//! Purpose: the distance each sensor measures to a straight wall, and its
//! derivatives with respect to the robot's lateral offset and heading, for
//! the nonlinear closed loop and its linearization.
//!
//! Frame: the deviation frame of section 3.3. The wall is the line `y = 0`
//! (infinite; the paper's wall ends at the Y axis, which matters only for
//! where the robot gets past it); the robot's centre is at `(x, y)` with
//! `y > 0`, heading `φ` (CCW). A sensor at `(p_x, p_y)` in the robot frame
//! with beam direction `b` sits at height `Y = y + p_x sin φ + p_y cos φ`;
//! its beam has world direction `θ = φ + b` and reaches the wall after
//!
//! ```text
//! d = −Y / sin θ          (when sin θ < 0 and Y > 0)
//! ∂d/∂y = −1 / sin θ
//! ∂d/∂φ = −(p_x cos φ − p_y sin φ) / sin θ + Y cos θ / sin² θ
//! ```
//!
//! For a radial sensor on the circle of radius L at mounting angle ξ this is
//! eq. 11, `d = y / cos(ξ − φ + π) − L`; at fixed heading `∂d/∂y` is eq. 12's
//! `−1/cos(ξ − φ_d)`. Eq. 12 drops `∂d/∂φ`, which is zero only at `y = 0`.
//!
//! Invariants: pure functions; `None` when the beam does not meet the wall.

use crate::controller::SensorPose;

/// Distance along the beam from the sensor to the wall `y = 0`.
pub(crate) fn wall_distance(pose: &SensorPose, y_m: f64, heading_rad: f64) -> Option<f64> {
    let (sp, cp) = heading_rad.sin_cos();
    let height = y_m + pose.x_m * sp + pose.y_m * cp;
    let st = (heading_rad + pose.beam_rad).sin();
    if st < 0.0 && height > 0.0 {
        Some(-height / st)
    } else {
        None
    }
}

/// `(∂d/∂y, ∂d/∂φ)` of [`wall_distance`] where the beam meets the wall.
pub(crate) fn wall_distance_gradient(
    pose: &SensorPose,
    y_m: f64,
    heading_rad: f64,
) -> Option<(f64, f64)> {
    wall_distance(pose, y_m, heading_rad)?;
    let (sp, cp) = heading_rad.sin_cos();
    let height = y_m + pose.x_m * sp + pose.y_m * cp;
    let (st, ct) = (heading_rad + pose.beam_rad).sin_cos();
    let dd_dy = -1.0 / st;
    let dd_dphi = -(pose.x_m * cp - pose.y_m * sp) / st + height * ct / (st * st);
    Some((dd_dy, dd_dphi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::RobotConfig;

    #[test]
    fn radial_sensor_on_radius_l_is_eq_11() {
        let r = RobotConfig::default();
        let s = &r.ir_sensors[0]; // left, ξ = 60°
        let pose = s.pose(r.body_radius_m);
        let xi = s.xi_deg.to_radians();
        for phi_deg in [195.0f64, 225.0, 255.0] {
            let phi = phi_deg.to_radians();
            let y = 0.5;
            let d = wall_distance(&pose, y, phi).unwrap();
            let eq11 = y / (xi - phi + std::f64::consts::PI).cos() - 0.25;
            assert!((d - eq11).abs() < 1e-12, "{phi_deg}: {d} vs {eq11}");
            let (dy, _) = wall_distance_gradient(&pose, y, phi).unwrap();
            assert!((dy + 1.0 / (xi - phi).cos()).abs() < 1e-12, "eq. 12");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let r = RobotConfig::default();
        for i in 0..4 {
            let mut pose = r.sensor_pose(i).unwrap();
            pose.beam_rad += 0.1; // a non-radial beam exercises every term
            let (y, phi) = (0.6, 225f64.to_radians());
            let Some((dy, dphi)) = wall_distance_gradient(&pose, y, phi) else {
                continue;
            };
            let h = 1e-6;
            let f = |y, p| wall_distance(&pose, y, p).unwrap();
            let ny = (f(y + h, phi) - f(y - h, phi)) / (2.0 * h);
            let np = (f(y, phi + h) - f(y, phi - h)) / (2.0 * h);
            assert!((dy - ny).abs() < 1e-6 && (dphi - np).abs() < 1e-6, "{i}");
        }
    }

    #[test]
    fn beams_pointing_away_do_not_see_the_wall() {
        let r = RobotConfig::default();
        let pose = r.sensor_pose(0).unwrap();
        // Heading +y, away from the wall below.
        assert_eq!(wall_distance(&pose, 0.5, 90f64.to_radians()), None);
    }
}
