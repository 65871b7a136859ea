//! `[robot]` and `[controller]`: the physical robot, the reference-model
//! gains and the safety limits, and their compact run-time form [`Params`].
//!
//! Purpose: the TOML sections (serde, `deny_unknown_fields`, Table I
//! defaults) with their range checks, and [`Params`], a `Copy` value built
//! once from both sections that the per-step path reads without allocating.
//! A `Params` can be handed to the control thread through a triple buffer to
//! retune the controller at a tick boundary.
//!
//! Infrared sensor geometry (the paper, section 2 and Fig. 1): sensors sit
//! symmetrically left and right, `inset_m` (7 cm) inside the body's
//! circumference. The mounting angle ξ_i is measured from the line through
//! the wheel centres, outwards on the sensor's own side, towards the front:
//! ξ = 0 looks straight sideways, ξ = 90° straight ahead, ξ < 0 backwards.
//! In the robot frame (REP-103: x forward, y left) a LEFT sensor lies at the
//! polar angle γ = 90° − ξ and a RIGHT sensor at γ = −(90° − ξ). The beam
//! points radially outwards (rotated by `beam_offset_deg`, CCW positive).
//! With the default body radius 0.32 m and inset 0.07 m the sensors sit on
//! the circle of radius 0.25 m = L, which is exactly the geometry of eq. 11
//! (`l_i = y_s / cos(ξ_i − φ + π) − L`).
//!
//! Invariants: a `Params` exists only for configurations that passed
//! [`Validate`]; every number in it is finite and in its documented range.

use crate::config::{FieldError, Validate, Validator};
use serde::{Deserialize, Serialize};

/// Most infrared sensors the controller supports (all sides together); the
/// size of the fixed reading array in [`super::Inputs`].
pub const MAX_IR_SENSORS: usize = 16;

/// Which side of the centreline a sensor is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorSide {
    /// +y half of the robot.
    Left,
    /// −y half of the robot.
    Right,
}

impl SensorSide {
    /// Sign of this side's obstacle term in eq. 9: an obstacle on the right
    /// (`+1`) pushes a positive (left-turning) torque, one on the left (`−1`)
    /// a negative one.
    pub(crate) fn torque_sign(self) -> f64 {
        match self {
            SensorSide::Left => -1.0,
            SensorSide::Right => 1.0,
        }
    }
}

/// One infrared distance sensor (`[[robot.ir_sensors]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IrSensorConfig {
    /// `left` or `right`.
    pub side: SensorSide,
    /// ξ_i: mounting angle from the wheel axle line towards the front, deg,
    /// in [−90, 90] (90 = straight ahead).
    pub xi_deg: f64,
    /// α_i: steering weight of this sensor (eq. 9), N·m.
    pub alpha: f64,
    /// β_i: braking weight of this sensor (eq. 10), N.
    pub beta: f64,
    /// How far inside the body's circumference the sensor sits, m.
    #[serde(default = "default_inset_m")]
    pub inset_m: f64,
    /// Beam direction relative to the outward radial direction, deg, CCW.
    #[serde(default)]
    pub beam_offset_deg: f64,
}

fn default_inset_m() -> f64 {
    0.07
}

/// A sensor's pose in the robot frame (x forward, y left, origin midway
/// between the wheels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorPose {
    /// Forward position, m.
    pub x_m: f64,
    /// Leftward position, m.
    pub y_m: f64,
    /// Beam direction, rad, CCW from the x axis.
    pub beam_rad: f64,
}

impl IrSensorConfig {
    fn new(side: SensorSide, xi_deg: f64, alpha: f64, beta: f64) -> Self {
        IrSensorConfig {
            side,
            xi_deg,
            alpha,
            beta,
            inset_m: default_inset_m(),
            beam_offset_deg: 0.0,
        }
    }

    /// Polar angle of the sensor position in the robot frame, rad.
    pub(crate) fn polar_angle_rad(&self) -> f64 {
        let g = std::f64::consts::FRAC_PI_2 - self.xi_deg.to_radians();
        match self.side {
            SensorSide::Left => g,
            SensorSide::Right => -g,
        }
    }

    /// Beam direction in the robot frame, rad, CCW from the x axis (the
    /// same for any body radius).
    pub(crate) fn beam_rad(&self) -> f64 {
        self.polar_angle_rad() + self.beam_offset_deg.to_radians()
    }

    /// The sensor's pose in the robot frame for a body of `body_radius_m`.
    pub(crate) fn pose(&self, body_radius_m: f64) -> SensorPose {
        let g = self.polar_angle_rad();
        let rho = body_radius_m - self.inset_m;
        SensorPose {
            x_m: rho * g.cos(),
            y_m: rho * g.sin(),
            beam_rad: self.beam_rad(),
        }
    }

    fn validate(&self, v: &mut Validator, body_radius_m: f64) {
        v.range("xi_deg", self.xi_deg, -90.0, 90.0);
        v.range("alpha", self.alpha, 0.0, 1000.0);
        v.range("beta", self.beta, 0.0, 1000.0);
        v.range("inset_m", self.inset_m, 0.0, 1.0);
        if self.inset_m.is_finite() && body_radius_m.is_finite() && self.inset_m >= body_radius_m {
            v.error("inset_m", "must be smaller than robot.body_radius_m");
        }
        v.range("beam_offset_deg", self.beam_offset_deg, -90.0, 90.0);
    }
}

/// `[robot]`: the physical robot (Table I) and its infrared sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// M: mass, kg.
    pub mass_kg: f64,
    /// I: yaw moment of inertia, kg·m².
    pub inertia_kgm2: f64,
    /// L: half the distance between the wheels, m.
    pub half_track_m: f64,
    /// R_w: wheel radius, m.
    pub wheel_radius_m: f64,
    /// Radius of the (circular) body, m; the simulator collides with it.
    pub body_radius_m: f64,
    /// Shortest distance an infrared sensor resolves, m.
    pub ir_min_range_m: f64,
    /// Longest distance an infrared sensor resolves, m.
    pub ir_max_range_m: f64,
    /// The infrared sensors; the index is the index into
    /// [`super::Inputs::ir`].
    pub ir_sensors: Vec<IrSensorConfig>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            mass_kg: 9.6,
            inertia_kgm2: 0.24,
            half_track_m: 0.25,
            wheel_radius_m: 0.03,
            body_radius_m: 0.32,
            ir_min_range_m: 0.04,
            ir_max_range_m: 0.80,
            ir_sensors: vec![
                IrSensorConfig::new(SensorSide::Left, 60.0, 6.0, 3.0),
                IrSensorConfig::new(SensorSide::Left, 20.0, 3.6, 1.8),
                IrSensorConfig::new(SensorSide::Right, 60.0, 6.0, 3.0),
                IrSensorConfig::new(SensorSide::Right, 20.0, 3.6, 1.8),
            ],
        }
    }
}

impl RobotConfig {
    /// Pose of sensor `index` in the robot frame, `None` past the list.
    pub fn sensor_pose(&self, index: usize) -> Option<SensorPose> {
        self.ir_sensors
            .get(index)
            .map(|s| s.pose(self.body_radius_m))
    }
}

impl Validate for RobotConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("mass_kg", self.mass_kg, 0.1, 1000.0);
        v.range("inertia_kgm2", self.inertia_kgm2, 1e-4, 1000.0);
        v.range("half_track_m", self.half_track_m, 0.01, 5.0);
        v.range("wheel_radius_m", self.wheel_radius_m, 0.005, 2.0);
        v.range("body_radius_m", self.body_radius_m, 0.01, 10.0);
        v.range("ir_min_range_m", self.ir_min_range_m, 0.0, 10.0);
        v.range("ir_max_range_m", self.ir_max_range_m, 0.01, 10.0);
        if self.ir_min_range_m >= self.ir_max_range_m {
            v.error("ir_max_range_m", "must be larger than ir_min_range_m");
        }
        if self.ir_sensors.len() > MAX_IR_SENSORS {
            v.error(
                "ir_sensors",
                format!(
                    "at most {MAX_IR_SENSORS} sensors, got {}",
                    self.ir_sensors.len()
                ),
            );
        }
        for (i, s) in self.ir_sensors.iter().enumerate() {
            v.section(&format!("ir_sensors[{i}]"), |v| {
                s.validate(v, self.body_radius_m)
            });
        }
    }
}

/// `[controller]`: the reference model's gains (Table I) and the limits.
/// `Copy`: [`Params`] carries it as is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// k_φ: turning gain towards the sound (eq. 9), N·m/rad.
    pub k_phi: f64,
    /// k_v: approach gain (eq. 10), N/m.
    pub k_v: f64,
    /// C_v: translational viscous friction of the model (eq. 10), N·s/m.
    pub c_v: f64,
    /// C_φ: rotational viscous friction of the model (eq. 9), N·m·s/rad.
    pub c_phi: f64,
    /// n: decay rate of the obstacle terms e^{−n d} (eqs. 9–10), 1/m.
    pub n: f64,
    /// r_s: distance to keep from the sound source (eq. 8), m.
    pub r_s_m: f64,
    /// Sound distances beyond this count as this (bounds the approach
    /// force k_v (r_d − r_s)), m.
    pub sound_range_max_m: f64,
    /// A sound estimate older than this counts as lost, s.
    pub sound_max_age_s: f64,
    /// Time for the sound terms to fade fully out (or back in), s.
    pub sound_fade_s: f64,
    /// An invalid infrared reading repeats the sensor's last valid one for
    /// this long, then counts as "nothing seen", s (0 = no hold).
    pub ir_hold_s: f64,
    /// Largest wheel angular speed, rad/s (both wheels, either direction).
    pub wheel_speed_max_radps: f64,
    /// Largest change of a wheel's angular speed, rad/s².
    pub wheel_accel_max_radps2: f64,
    /// Deceleration of the faster wheel on a commanded stop, rad/s²
    /// (at most `wheel_accel_max_radps2`).
    pub stop_decel_radps2: f64,
    /// Fastest backwards translation (the sensors look forwards), m/s.
    pub reverse_speed_max_mps: f64,
    /// A step longer than this is a fault (the loop stalled), s.
    pub max_dt_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            k_phi: 3.0,
            k_v: 5.0,
            c_v: 5.0,
            c_phi: 1.25,
            n: 10.0,
            r_s_m: 0.5,
            sound_range_max_m: 10.0,
            sound_max_age_s: 0.5,
            sound_fade_s: 1.0,
            ir_hold_s: 0.1,
            wheel_speed_max_radps: 15.0,
            wheel_accel_max_radps2: 15.0,
            stop_decel_radps2: 10.0,
            reverse_speed_max_mps: 0.1,
            max_dt_s: 0.25,
        }
    }
}

impl Validate for ControllerConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("k_phi", self.k_phi, 0.0, 1000.0);
        v.range("k_v", self.k_v, 0.0, 1000.0);
        v.range("c_v", self.c_v, 0.01, 1000.0);
        v.range("c_phi", self.c_phi, 0.01, 1000.0);
        v.range("n", self.n, 0.1, 1000.0);
        v.range("r_s_m", self.r_s_m, 0.0, 100.0);
        v.range("sound_range_max_m", self.sound_range_max_m, 0.1, 1000.0);
        if self.sound_range_max_m <= self.r_s_m {
            v.error("sound_range_max_m", "must be larger than r_s_m");
        }
        v.range("sound_max_age_s", self.sound_max_age_s, 0.0, 60.0);
        v.range("sound_fade_s", self.sound_fade_s, 0.001, 60.0);
        v.range("ir_hold_s", self.ir_hold_s, 0.0, 10.0);
        v.range(
            "wheel_speed_max_radps",
            self.wheel_speed_max_radps,
            0.01,
            1000.0,
        );
        v.range(
            "wheel_accel_max_radps2",
            self.wheel_accel_max_radps2,
            0.01,
            1e5,
        );
        v.range("stop_decel_radps2", self.stop_decel_radps2, 0.01, 1e5);
        if self.stop_decel_radps2 > self.wheel_accel_max_radps2 {
            v.error(
                "stop_decel_radps2",
                "must not exceed wheel_accel_max_radps2",
            );
        }
        v.range(
            "reverse_speed_max_mps",
            self.reverse_speed_max_mps,
            0.0,
            100.0,
        );
        v.range("max_dt_s", self.max_dt_s, 1e-4, 10.0);
    }
}

/// Run-time parameters of one infrared sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IrParams {
    /// [`SensorSide::torque_sign`]: +1 right, −1 left.
    pub torque_sign: f64,
    /// α_i, N·m.
    pub alpha: f64,
    /// β_i, N.
    pub beta: f64,
}

/// The validated, compact, `Copy` form of `[robot]` + `[controller]` that
/// the controller runs on. Build it with [`Params::new`] (off the real-time
/// path), apply it with [`super::Controller::set_params`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// M, kg.
    pub mass_kg: f64,
    /// I, kg·m².
    pub inertia_kgm2: f64,
    /// L, m.
    pub half_track_m: f64,
    /// R_w, m.
    pub wheel_radius_m: f64,
    /// Infrared range, m.
    pub ir_min_range_m: f64,
    /// Infrared range, m.
    pub ir_max_range_m: f64,
    /// Number of sensors in use (the first `ir_count` entries of `ir`).
    pub ir_count: usize,
    /// Per-sensor weights.
    pub ir: [IrParams; MAX_IR_SENSORS],
    /// Gains, limits and timings, as configured.
    pub ctl: ControllerConfig,
}

/// Why a controller could not be built from a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Values outside their documented ranges.
    #[error("invalid controller configuration: {}", crate::config::join_field_errors(.0))]
    Invalid(Vec<FieldError>),
}

impl Params {
    /// Validates both sections and builds the run-time parameters.
    pub fn new(robot: &RobotConfig, ctl: &ControllerConfig) -> Result<Params, ControllerError> {
        let mut v = Validator::default();
        v.section("robot", |v| robot.validate(v));
        v.section("controller", |v| ctl.validate(v));
        let errors = v.into_errors();
        if !errors.is_empty() {
            return Err(ControllerError::Invalid(errors));
        }
        let mut ir = [IrParams::default(); MAX_IR_SENSORS];
        for (slot, s) in ir.iter_mut().zip(&robot.ir_sensors) {
            *slot = IrParams {
                torque_sign: s.side.torque_sign(),
                alpha: s.alpha,
                beta: s.beta,
            };
        }
        Ok(Params {
            mass_kg: robot.mass_kg,
            inertia_kgm2: robot.inertia_kgm2,
            half_track_m: robot.half_track_m,
            wheel_radius_m: robot.wheel_radius_m,
            ir_min_range_m: robot.ir_min_range_m,
            ir_max_range_m: robot.ir_max_range_m,
            ir_count: robot.ir_sensors.len(),
            ir,
            ctl: *ctl,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_one_and_valid() {
        let r = RobotConfig::default();
        let c = ControllerConfig::default();
        let p = Params::new(&r, &c).unwrap();
        assert_eq!((p.mass_kg, p.inertia_kgm2), (9.6, 0.24));
        assert_eq!((p.half_track_m, p.wheel_radius_m), (0.25, 0.03));
        assert_eq!(
            (p.ctl.k_phi, p.ctl.k_v, p.ctl.c_v, p.ctl.c_phi, p.ctl.n),
            (3.0, 5.0, 5.0, 1.25, 10.0)
        );
        assert_eq!(p.ir_count, 4);
        assert_eq!((p.ir[0].alpha, p.ir[0].beta), (6.0, 3.0));
        assert_eq!((p.ir[1].alpha, p.ir[1].beta), (3.6, 1.8));
    }

    #[test]
    fn default_sensors_sit_on_the_circle_of_radius_l_and_mirror() {
        let r = RobotConfig::default();
        for i in 0..4 {
            let p = r.sensor_pose(i).unwrap();
            assert!((p.x_m.hypot(p.y_m) - 0.25).abs() < 1e-12);
            // Radial beam.
            assert!((p.y_m.atan2(p.x_m) - p.beam_rad).abs() < 1e-12);
            assert!(p.x_m > 0.0, "all default sensors look forwards");
        }
        let (l, rt) = (r.sensor_pose(0).unwrap(), r.sensor_pose(2).unwrap());
        assert!(l.y_m > 0.0 && rt.y_m < 0.0);
        assert!((l.y_m + rt.y_m).abs() < 1e-12 && (l.beam_rad + rt.beam_rad).abs() < 1e-12);
        // ξ = 60° → 30° left of straight ahead.
        assert!((l.beam_rad - 30f64.to_radians()).abs() < 1e-12);
        assert!(r.sensor_pose(4).is_none());
    }

    #[test]
    fn out_of_range_values_are_all_reported() {
        let mut r = RobotConfig {
            mass_kg: f64::NAN,
            ..RobotConfig::default()
        };
        r.ir_sensors[1].xi_deg = 120.0;
        r.ir_sensors[2].inset_m = 0.5;
        let c = ControllerConfig {
            stop_decel_radps2: 100.0,
            c_phi: 0.0,
            ..ControllerConfig::default()
        };
        let Err(ControllerError::Invalid(e)) = Params::new(&r, &c) else {
            panic!("must fail")
        };
        let keys: Vec<_> = e.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "robot.mass_kg",
                "robot.ir_sensors[1].xi_deg",
                "robot.ir_sensors[2].inset_m",
                "controller.c_phi",
                "controller.stop_decel_radps2"
            ]
        );
    }

    #[test]
    fn too_many_sensors_is_an_error() {
        let mut r = RobotConfig::default();
        r.ir_sensors = vec![r.ir_sensors[0].clone(); MAX_IR_SENSORS + 1];
        assert!(Params::new(&r, &ControllerConfig::default()).is_err());
    }
}
