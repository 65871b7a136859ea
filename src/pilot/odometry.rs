//! Dead reckoning from the wheel angles (eqs. 3–4), in the odometry frame.
//!
//! Purpose: the pilot's sense of its own motion — where remembered
//! obstacles are relative to the robot now, and how fast it turns and
//! drives (what the front/back test compares the bearing with).
//!
//! Algorithm: between two wheel-angle readings, `Δs = R_w (Δθ_l + Δθ_r)/2`
//! and `Δφ = R_w (Δθ_r − Δθ_l)/(2L)` (eqs. 3–4 integrated); the pose
//! advances along the chord at the mid-heading `φ + Δφ/2`, exact for an arc
//! of constant curvature (the chord `Δs·sin(Δφ/2)/(Δφ/2)`). When no wheel angles are given (a lost encoder
//! read, or a robot without position feedback) the step uses the reference
//! model's commanded motion instead, so the estimate keeps going; the next
//! reading's absolute angles catch up with the wheels' true travel.
//!
//! Invariants: no allocation; the pose stays finite (non-finite angles are
//! ignored like a missing reading).

/// A pose in the odometry frame: where the robot started, facing +x.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdomPose {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, rad, not wrapped (continuous).
    pub heading_rad: f64,
}

impl OdomPose {
    /// A point in the robot frame, expressed in the odometry frame.
    pub(crate) fn to_odom(self, x_m: f64, y_m: f64) -> (f64, f64) {
        self.to_odom_by(self.heading_rad.sin_cos(), x_m, y_m)
    }

    /// A point in the odometry frame, expressed in the robot frame.
    pub fn to_robot(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        self.to_robot_by(self.heading_rad.sin_cos(), x_m, y_m)
    }

    /// [`Self::to_odom`] with the heading's `sin_cos` (`(s, c)`) given, for
    /// a caller that turns many points at one pose.
    #[inline]
    pub(crate) fn to_odom_by(self, (s, c): (f64, f64), x_m: f64, y_m: f64) -> (f64, f64) {
        (self.x_m + c * x_m - s * y_m, self.y_m + s * x_m + c * y_m)
    }

    /// [`Self::to_robot`] with the heading's `sin_cos` (`(s, c)`) given.
    #[inline]
    pub(crate) fn to_robot_by(self, (s, c): (f64, f64), x_m: f64, y_m: f64) -> (f64, f64) {
        let (dx, dy) = (x_m - self.x_m, y_m - self.y_m);
        (c * dx + s * dy, -s * dx + c * dy)
    }
}

/// The dead-reckoning state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Odometry {
    pose: OdomPose,
    last_angles: Option<[f64; 2]>,
    /// Travel `(Δs, Δφ)` taken from the model since the last reading.
    model_travel: (f64, f64),
    /// Motion over the last step: forward speed, m/s.
    v_mps: f64,
    /// Motion over the last step: yaw rate, rad/s.
    yaw_rate_radps: f64,
}

impl Odometry {
    /// The pose.
    pub(crate) fn pose(&self) -> OdomPose {
        self.pose
    }

    /// Forward speed over the last step, m/s.
    pub(crate) fn v_mps(&self) -> f64 {
        self.v_mps
    }

    /// Yaw rate over the last step, rad/s (positive: turning left).
    pub(crate) fn yaw_rate_radps(&self) -> f64 {
        self.yaw_rate_radps
    }

    /// Advances by one step of `dt_s`. `angles` are the wheel angles
    /// `[θ_l, θ_r]` if read this step; `model` the reference model's
    /// `(v, φ̇)` used when they are not.
    pub(crate) fn update(
        &mut self,
        angles: Option<[f64; 2]>,
        model: (f64, f64),
        dt_s: f64,
        wheel_radius_m: f64,
        half_track_m: f64,
    ) {
        let angles = angles.filter(|a| a[0].is_finite() && a[1].is_finite());
        let (ds, dphi) = match (angles, self.last_angles) {
            (Some(a), Some(b)) => {
                let (dl, dr) = (a[0] - b[0], a[1] - b[1]);
                // Undo the model steps taken while the readings were lost:
                // the absolute angles already contain that travel.
                let (ms, mphi) = self.model_travel;
                self.model_travel = (0.0, 0.0);
                (
                    wheel_radius_m * (dl + dr) / 2.0 - ms,
                    wheel_radius_m * (dr - dl) / (2.0 * half_track_m) - mphi,
                )
            }
            (Some(_), None) => (0.0, 0.0),
            (None, _) => {
                let (v, w) = model;
                if v.is_finite() && w.is_finite() {
                    self.model_travel.0 += v * dt_s;
                    self.model_travel.1 += w * dt_s;
                    (v * dt_s, w * dt_s)
                } else {
                    (0.0, 0.0)
                }
            }
        };
        if angles.is_some() {
            self.last_angles = angles;
        }
        let p = &mut self.pose;
        let mid = p.heading_rad + dphi / 2.0;
        // The chord of an arc of length ds turning by dphi.
        let half = dphi / 2.0;
        let chord = if half.abs() > 1e-9 {
            ds * half.sin() / half
        } else {
            ds
        };
        p.x_m += chord * mid.cos();
        p.y_m += chord * mid.sin();
        p.heading_rad += dphi;
        if dt_s > 0.0 {
            self.v_mps = ds / dt_s;
            self.yaw_rate_radps = dphi / dt_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 0.03;
    const L: f64 = 0.25;

    #[test]
    fn straight_line_and_turn_on_the_spot() {
        let mut o = Odometry::default();
        o.update(Some([0.0, 0.0]), (0.0, 0.0), 0.01, R, L);
        // Both wheels 10 rad: 0.3 m straight ahead.
        o.update(Some([10.0, 10.0]), (0.0, 0.0), 1.0, R, L);
        assert!((o.pose().x_m - 0.3).abs() < 1e-12 && o.pose().y_m.abs() < 1e-12);
        assert!((o.v_mps() - 0.3).abs() < 1e-12);
        // Right wheel forward, left back: a left turn on the spot of
        // R (Δθ_r − Δθ_l) / 2L = 0.03 · 20 / 0.5 = 1.2 rad.
        o.update(Some([0.0, 20.0]), (0.0, 0.0), 1.0, R, L);
        assert!((o.pose().heading_rad - 1.2).abs() < 1e-12);
        assert!((o.pose().x_m - 0.3).abs() < 1e-12);
        assert!(o.yaw_rate_radps() > 0.0);
    }

    #[test]
    fn an_arc_in_many_steps_ends_on_the_circle() {
        // v = 0.2 m/s, φ̇ = 0.5 rad/s for 2π s: half a circle of radius 0.4.
        let mut o = Odometry::default();
        let (v, w) = (0.2, 0.5);
        let (wl, wr) = ((v - L * w) / R, (v + L * w) / R);
        let n = 1000;
        let dt = std::f64::consts::TAU / f64::from(n);
        for k in 0..=n {
            let t = f64::from(k) * dt;
            o.update(Some([wl * t, wr * t]), (0.0, 0.0), dt, R, L);
        }
        let p = o.pose();
        assert!(p.x_m.abs() < 1e-9, "{p:?}");
        assert!((p.y_m - 0.8).abs() < 1e-9, "{p:?}");
        assert!((p.heading_rad - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn lost_readings_use_the_model_then_catch_up() {
        let mut o = Odometry::default();
        o.update(Some([0.0, 0.0]), (0.0, 0.0), 0.1, R, L);
        // Three lost readings while the model says 0.3 m/s straight.
        for _ in 0..3 {
            o.update(None, (0.3, 0.0), 0.1, R, L);
        }
        assert!((o.pose().x_m - 0.09).abs() < 1e-12);
        // The wheels really went 4 × 0.03 = 0.12 m by the next reading.
        o.update(Some([4.0, 4.0]), (0.3, 0.0), 0.1, R, L);
        assert!((o.pose().x_m - 0.12).abs() < 1e-12, "{:?}", o.pose());
        // Non-finite readings count as lost.
        o.update(Some([f64::NAN, 1.0]), (0.0, 0.0), 0.1, R, L);
        assert!(o.pose().x_m.is_finite());
    }

    #[test]
    fn frame_transforms_round_trip() {
        let p = OdomPose {
            x_m: 1.0,
            y_m: -2.0,
            heading_rad: 0.7,
        };
        let (x, y) = p.to_odom(0.3, -0.1);
        let (a, b) = p.to_robot(x, y);
        assert!((a - 0.3).abs() < 1e-12 && (b + 0.1).abs() < 1e-12);
        // Straight ahead of a robot facing +y is +y.
        let q = OdomPose {
            heading_rad: std::f64::consts::FRAC_PI_2,
            ..OdomPose::default()
        };
        let (x, y) = q.to_odom(1.0, 0.0);
        assert!(x.abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
    }
}
