//! The infrared terms of eqs. 9–10: steering away from and braking for
//! obstacles.
//!
//! Purpose: turn the raw readings into the distances the model uses, and
//! those into the obstacle torque and braking force
//!
//! ```text
//! τ_obs = Σ_right α_i e^{−n d_ri} − Σ_left α_i e^{−n d_li}      (eq. 9)
//! F_obs = −Σ_right β_i e^{−n d_ri} − Σ_left β_i e^{−n d_li}     (eq. 10)
//! ```
//!
//! Sign check against REP-103 (φ counter-clockwise, positive yaw rate =
//! left turn): an obstacle on the RIGHT makes `d_ri` small, so `+α e^{−n d}`
//! is a positive torque and the robot turns LEFT, away from it; every
//! obstacle term of eq. 10 is negative, so it brakes. Eq. 9 of the paper is
//! thus already written in REP-103 convention and is used as printed. (The
//! analysis' eq. 13 writes `−α e^{−n d_ri}` for the wall-side sensors: in
//! Fig. 4 the robot heads into the third quadrant with the wall below it,
//! so the wall is on its LEFT; see docs/analysis.md.)
//!
//! What a reading contributes (`d` is the reported distance, m):
//! - valid, `ir_min_range_m ≤ d ≤ ir_max_range_m`: `e^{−n d}` as in the paper;
//! - valid, `0 ≤ d < ir_min_range_m` (4 cm): counted as `ir_min_range_m`, the
//!   largest contribution: the sensor cannot resolve closer, and since it
//!   sits 7 cm inside the body such a reading means contact;
//! - valid, `d > ir_max_range_m` (80 cm): nothing seen, contributes 0. The
//!   step from `e^{−n·0.8}` to 0 is 3.4·10⁻⁴ of the term at contact (n = 10):
//!   negligible. Report "no echo" as a valid reading with any finite distance
//!   beyond the range ([`IrMeasurement::clear`] uses `f64::MAX`); ±∞ is malformed;
//! - invalid (`valid == false`, the sensor gave no measurement): the last
//!   valid reading of that sensor is repeated for `ir_hold_s`, after which
//!   it contributes 0 and the output flags it in `ir_invalid_mask`. The
//!   daemon's `control.ir_timeout_s` turns a persistent loss into a fault;
//! - a valid reading that is NaN, ±∞ or negative is malformed: the step
//!   faults (zero output). An invalid reading's distance is never read.
//!
//! Invariants: no allocation; results are finite for finite inputs.

use super::config::{MAX_IR_SENSORS, Params};
use super::model::ModelDrive;

/// One infrared measurement, indexed like `robot.ir_sensors`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IrMeasurement {
    /// Distance from the sensor to the obstacle along its beam, m.
    pub distance_m: f64,
    /// Whether the sensor produced a measurement this time.
    pub valid: bool,
}

impl IrMeasurement {
    /// A valid reading.
    pub fn at(distance_m: f64) -> IrMeasurement {
        IrMeasurement {
            distance_m,
            valid: true,
        }
    }

    /// A valid reading beyond the sensor's range: nothing seen.
    pub fn clear() -> IrMeasurement {
        IrMeasurement::at(f64::MAX)
    }

    /// No measurement.
    pub fn missing() -> IrMeasurement {
        IrMeasurement {
            distance_m: 0.0,
            valid: false,
        }
    }
}

/// The distance the model uses for a valid, well-formed reading: clamped up
/// to the minimum range, `None` beyond the maximum range.
pub(crate) fn effective_distance(p: &Params, distance_m: f64) -> Option<f64> {
    if distance_m > p.ir_max_range_m {
        None
    } else {
        Some(distance_m.max(p.ir_min_range_m))
    }
}

/// Index of the first malformed reading (valid but NaN, ±∞ or negative)
/// among the sensors in use.
pub(crate) fn first_malformed(p: &Params, ir: &[IrMeasurement; MAX_IR_SENSORS]) -> Option<usize> {
    ir[..p.ir_count]
        .iter()
        .position(|r| r.valid && !(r.distance_m.is_finite() && r.distance_m >= 0.0))
}

/// Obstacle torque and braking force for per-sensor effective distances
/// (`None` = nothing seen).
pub(crate) fn obstacle_drive(p: &Params, distances: &[Option<f64>; MAX_IR_SENSORS]) -> ModelDrive {
    let mut d = ModelDrive::default();
    for (s, dist) in p.ir[..p.ir_count].iter().zip(distances) {
        if let Some(dist) = *dist {
            let e = (-p.ctl.n * dist).exp();
            d.yaw_torque_nm += s.torque_sign * s.alpha * e; // eq. 9
            d.force_n -= s.beta * e; // eq. 10
        }
    }
    d
}

/// Per-sensor hold of the last valid reading.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IrHold {
    last: [Option<f64>; MAX_IR_SENSORS],
    since_valid_s: [f64; MAX_IR_SENSORS],
}

impl Default for IrHold {
    fn default() -> Self {
        IrHold {
            last: [None; MAX_IR_SENSORS],
            since_valid_s: [f64::INFINITY; MAX_IR_SENSORS],
        }
    }
}

impl IrHold {
    /// The effective distances for this step, and a bit mask of the sensors
    /// whose reading was invalid. `ir` must have passed [`first_malformed`].
    pub(crate) fn update(
        &mut self,
        p: &Params,
        ir: &[IrMeasurement; MAX_IR_SENSORS],
        dt_s: f64,
    ) -> ([Option<f64>; MAX_IR_SENSORS], u32) {
        let mut out = [None; MAX_IR_SENSORS];
        let mut invalid = 0u32;
        for i in 0..p.ir_count {
            if ir[i].valid {
                self.last[i] = effective_distance(p, ir[i].distance_m);
                self.since_valid_s[i] = 0.0;
                out[i] = self.last[i];
            } else {
                invalid |= 1 << i;
                self.since_valid_s[i] += dt_s;
                if self.since_valid_s[i] <= p.ctl.ir_hold_s {
                    out[i] = self.last[i];
                }
            }
        }
        (out, invalid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{ControllerConfig, RobotConfig};

    fn params() -> Params {
        Params::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap()
    }

    fn only(i: usize, d: f64) -> [Option<f64>; MAX_IR_SENSORS] {
        let mut a = [None; MAX_IR_SENSORS];
        a[i] = Some(d);
        a
    }

    #[test]
    fn right_obstacle_turns_left_and_brakes_left_obstacle_turns_right() {
        let p = params();
        // Default sensors: 0, 1 left; 2, 3 right.
        let r = obstacle_drive(&p, &only(2, 0.2));
        assert!(r.yaw_torque_nm > 0.0 && r.force_n < 0.0);
        assert!((r.yaw_torque_nm - 6.0 * (-2.0f64).exp()).abs() < 1e-12);
        let l = obstacle_drive(&p, &only(0, 0.2));
        assert!(l.yaw_torque_nm < 0.0 && l.force_n < 0.0);
        assert_eq!(l.yaw_torque_nm, -r.yaw_torque_nm);
        assert_eq!(
            obstacle_drive(&p, &[None; MAX_IR_SENSORS]),
            ModelDrive::default()
        );
    }

    #[test]
    fn closer_obstacles_weigh_more() {
        let p = params();
        let mut prev = 0.0;
        for d in [0.8, 0.6, 0.4, 0.2, 0.05] {
            let t = obstacle_drive(&p, &only(3, d)).yaw_torque_nm;
            assert!(t > prev);
            prev = t;
        }
    }

    #[test]
    fn range_handling() {
        let p = params();
        assert_eq!(effective_distance(&p, 0.3), Some(0.3));
        assert_eq!(effective_distance(&p, 0.01), Some(0.04));
        assert_eq!(effective_distance(&p, 0.0), Some(0.04));
        assert_eq!(effective_distance(&p, 0.8), Some(0.8));
        assert_eq!(effective_distance(&p, 0.81), None);
        assert_eq!(effective_distance(&p, f64::MAX), None);
    }

    #[test]
    fn malformed_readings_are_found_invalid_ones_ignored() {
        let p = params();
        let mut ir = [IrMeasurement::clear(); MAX_IR_SENSORS];
        assert_eq!(first_malformed(&p, &ir), None);
        ir[1] = IrMeasurement {
            distance_m: f64::NAN,
            valid: false,
        };
        assert_eq!(first_malformed(&p, &ir), None);
        ir[3] = IrMeasurement::at(f64::INFINITY);
        assert_eq!(first_malformed(&p, &ir), Some(3));
        ir[2] = IrMeasurement::at(-0.1);
        assert_eq!(first_malformed(&p, &ir), Some(2));
        // Entries past the configured sensors are not read.
        let mut ir = [IrMeasurement::clear(); MAX_IR_SENSORS];
        ir[7] = IrMeasurement::at(f64::NAN);
        assert_eq!(first_malformed(&p, &ir), None);
    }

    #[test]
    fn hold_repeats_the_last_valid_reading_then_drops_it() {
        let p = params(); // ir_hold_s = 0.1
        let mut h = IrHold::default();
        let mut ir = [IrMeasurement::clear(); MAX_IR_SENSORS];
        ir[0] = IrMeasurement::at(0.3);
        let (d, m) = h.update(&p, &ir, 0.01);
        assert_eq!((d[0], m), (Some(0.3), 0));
        ir[0] = IrMeasurement::missing();
        for k in 1..=10 {
            let (d, m) = h.update(&p, &ir, 0.01);
            assert_eq!(d[0], Some(0.3), "step {k}");
            assert_eq!(m, 1);
        }
        let (d, m) = h.update(&p, &ir, 0.02);
        assert_eq!((d[0], m), (None, 1));
        // A sensor that never reported contributes nothing.
        let mut h = IrHold::default();
        assert_eq!(h.update(&p, &ir, 0.01).0[0], None);
    }
}
