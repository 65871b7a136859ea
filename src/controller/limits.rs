//! Wheel speed and acceleration limits, and the stop ramp.
//!
//! Purpose: keep the wheel setpoints within what the drives can do without
//! bending the path the reference model asked for.
//!
//! Algorithm (wheel speeds as a pair `(θ̇_l, θ̇_r)`):
//! - speed limit: when either wheel exceeds `wheel_speed_max_radps`, both
//!   are scaled by the same factor. `θ̇_r/θ̇_l`, hence the path's curvature
//!   `φ̇/v`, is unchanged; the robot drives the same arc, more slowly;
//! - acceleration limit: when the change from the previous setpoint exceeds
//!   `wheel_accel_max_radps2 · dt` on either wheel, the change is scaled by
//!   a common factor, so the wheels' accelerations keep their ratio (the
//!   change of `(v, φ̇)` keeps its direction);
//! - stop ramp: both wheels shrink by a common factor so that the faster
//!   one decelerates at `stop_decel_radps2`; they reach zero together and
//!   the robot stops on the arc it was driving.
//!
//! Invariants: outputs are within the speed limit when the inputs are; the
//! change per call never exceeds the acceleration limit times dt.

/// A pair of wheel angular speeds, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wheels {
    /// θ̇_l.
    pub left_radps: f64,
    /// θ̇_r.
    pub right_radps: f64,
}

impl Wheels {
    fn max_abs(self) -> f64 {
        self.left_radps.abs().max(self.right_radps.abs())
    }

    fn scale(self, k: f64) -> Wheels {
        Wheels {
            left_radps: self.left_radps * k,
            right_radps: self.right_radps * k,
        }
    }
}

/// Scales `w` into `[−max, max]` keeping the wheels' ratio. Returns the
/// result and whether it was limited.
pub fn limit_speed(w: Wheels, max_radps: f64) -> (Wheels, bool) {
    let m = w.max_abs();
    if m > max_radps {
        (w.scale(max_radps / m), true)
    } else {
        (w, false)
    }
}

/// Moves from `prev` towards `target` by at most `max_step` per wheel,
/// scaling the change by a common factor. Returns the result and whether
/// it was limited.
pub(crate) fn limit_accel(prev: Wheels, target: Wheels, max_step_radps: f64) -> (Wheels, bool) {
    let d = Wheels {
        left_radps: target.left_radps - prev.left_radps,
        right_radps: target.right_radps - prev.right_radps,
    };
    let m = d.max_abs();
    if m > max_step_radps {
        let d = d.scale(max_step_radps / m);
        (
            Wheels {
                left_radps: prev.left_radps + d.left_radps,
                right_radps: prev.right_radps + d.right_radps,
            },
            true,
        )
    } else {
        (target, false)
    }
}

/// One step of the stop ramp: the faster wheel loses `decel · dt`, the other
/// the same fraction of its speed. Exactly zero once the ramp is done.
pub(crate) fn ramp_down(w: Wheels, decel_radps2: f64, dt_s: f64) -> Wheels {
    let m = w.max_abs();
    let next = m - decel_radps2 * dt_s;
    if next <= 0.0 || m == 0.0 {
        Wheels::default()
    } else {
        w.scale(next / m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(l: f64, r: f64) -> Wheels {
        Wheels {
            left_radps: l,
            right_radps: r,
        }
    }

    #[test]
    fn speed_limit_keeps_the_ratio() {
        let (o, sat) = limit_speed(w(10.0, 30.0), 15.0);
        assert!(sat);
        assert_eq!(o, w(5.0, 15.0));
        let (o, sat) = limit_speed(w(-20.0, 4.0), 15.0);
        assert!(sat && (o.left_radps + 15.0).abs() < 1e-12 && (o.right_radps - 3.0).abs() < 1e-12);
        assert_eq!(limit_speed(w(1.0, -2.0), 15.0), (w(1.0, -2.0), false));
    }

    #[test]
    fn accel_limit_scales_the_change() {
        let (o, sat) = limit_accel(w(1.0, 1.0), w(5.0, 3.0), 0.2);
        assert!(sat);
        assert!((o.left_radps - 1.2).abs() < 1e-12 && (o.right_radps - 1.1).abs() < 1e-12);
        assert_eq!(
            limit_accel(w(1.0, 1.0), w(1.1, 0.9), 0.2),
            (w(1.1, 0.9), false)
        );
    }

    #[test]
    fn ramp_reaches_zero_together() {
        let mut x = w(10.0, -5.0);
        let mut steps = 0;
        while x != Wheels::default() {
            let n = ramp_down(x, 10.0, 0.01);
            assert!((x.left_radps - n.left_radps).abs() <= 0.1 + 1e-12);
            if n != Wheels::default() {
                assert!((n.left_radps / n.right_radps + 2.0).abs() < 1e-9);
            }
            x = n;
            steps += 1;
        }
        assert!((100..=101).contains(&steps), "{steps}");
    }
}
