//! Reference-model controller (the paper's section 3.2, Fig. 3).
//!
//! Purpose: turn the sound estimate (bearing ψ, distance r_d) and the
//! infrared distances into desired wheel angular velocities θ̇_ld, θ̇_rd
//! that the motor drivers then track. The reference model has the robot's
//! own dynamics (eqs. 9–10), so its output respects the nonholonomic
//! constraint by construction.
//!
//! Algorithm, once per control step of caller-given `dt_s`:
//! 1. reject malformed input (NaN, ±∞, negative distances, a bad dt): zero
//!    output, a [`Fault`], and the controller latches in [`ControllerMode::Faulted`]
//!    until [`Controller::arm`] or [`Controller::reset`];
//! 2. the sound terms `k_φ ψ` and `k_v (r_d − r_s)`, faded by the validity
//!    and age of the estimate ([`fade`]);
//! 3. the obstacle terms `±α_i e^{−n d_i}`, `−β_i e^{−n d_i}` ([`sensors`]);
//! 4. the exact zero-order-hold step of eqs. 9–10 ([`model`]);
//! 5. eqs. 3–4 to wheel speeds, then the speed and acceleration limits that
//!    keep the curvature ([`limits`]); the limited wheel speeds are written
//!    back into the model state (anti-windup), so the model never runs ahead
//!    of what the wheels were told.
//!
//! Modes: the controller starts [`ControllerMode::Disarmed`] (zero output).
//! [`Controller::arm`] → `Running`; [`Controller::command_stop`] →
//! `Stopping` (both wheels ramp to zero at `stop_decel_radps2`, keeping the
//! arc), then `Disarmed`; [`Controller::estop`] → `Disarmed` at once, zero
//! output in the same call.
//!
//! Conventions: REP-103 (x forward, y left, angles CCW): ψ > 0 is a source
//! on the left, a positive yaw rate turns left (right wheel faster).
//!
//! Invariants: pure (no I/O, no clock); [`Controller::step`] does not
//! allocate; every output is finite — a non-finite intermediate is a fault.

mod config;
pub(crate) mod fade;
pub mod limits;
pub mod model;
pub(crate) mod sensors;

pub use config::{
    ControllerConfig, ControllerError, IrParams, IrSensorConfig, MAX_IR_SENSORS, Params,
    RobotConfig, SensorPose, SensorSide,
};
pub use fade::SoundInput;
pub(crate) use model::{ModelDrive, ModelState};
pub use sensors::IrMeasurement;

use fade::SoundFade;
use limits::Wheels;
use sensors::IrHold;

/// Everything the controller reads in one step. `Copy` and heap-free, so
/// it can cross threads through [`crate::rt::latest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// The sound estimate.
    pub sound: SoundInput,
    /// Infrared readings, indexed like `robot.ir_sensors`; entries past the
    /// configured sensors are ignored.
    pub ir: [IrMeasurement; MAX_IR_SENSORS],
}

impl Default for Inputs {
    /// No sound and no infrared measurement (each reading invalid, so it
    /// contributes nothing and shows in `Output::ir_invalid_mask`).
    fn default() -> Self {
        Inputs {
            sound: SoundInput::none(),
            ir: [IrMeasurement::missing(); MAX_IR_SENSORS],
        }
    }
}

impl Inputs {
    /// No sound, every sensor reporting "nothing within range".
    pub fn clear() -> Self {
        Inputs {
            sound: SoundInput::none(),
            ir: [IrMeasurement::clear(); MAX_IR_SENSORS],
        }
    }
}

/// Why a step produced zero output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Fault {
    /// `dt_s` was not finite, not positive, or longer than `max_dt_s`.
    #[error("control step dt is not finite, not positive or too long")]
    BadDt,
    /// A field of the sound estimate that is read was NaN, ±∞ or negative.
    #[error("malformed sound estimate (NaN, infinite or negative)")]
    SoundMalformed,
    /// A valid infrared reading was NaN, ±∞ or negative.
    #[error("malformed infrared reading from sensor {index}")]
    IrMalformed {
        /// Index into `robot.ir_sensors`.
        index: u8,
    },
    /// An intermediate result was not finite (a defect; never expected).
    #[error("non-finite controller state")]
    NonFiniteState,
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerMode {
    /// Zero output; waits for [`Controller::arm`].
    Disarmed,
    /// Following the sound and avoiding obstacles.
    Running,
    /// Ramping down after [`Controller::command_stop`].
    Stopping,
    /// Zero output after a fault; waits for [`Controller::arm`].
    Faulted,
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// θ̇_ld: desired left wheel angular speed, rad/s (eq. 4).
    pub wheel_left_radps: f64,
    /// θ̇_rd: desired right wheel angular speed, rad/s (eq. 3).
    pub wheel_right_radps: f64,
    /// v of the (limited) reference model, m/s.
    pub v_mps: f64,
    /// φ̇ of the (limited) reference model, rad/s.
    pub yaw_rate_radps: f64,
    /// Set when this output is zero because of a fault (latched while the
    /// mode is [`ControllerMode::Faulted`]).
    pub fault: Option<Fault>,
    /// The mode after this step.
    pub mode: ControllerMode,
    /// Right-hand sides of eqs. 9–10 used in this step.
    pub drive: ModelDrive,
    /// Weight of the turning term `k_φ ψ`, in [0, 1].
    pub bearing_weight: f64,
    /// Weight of the approach term `k_v (r_d − r_s)`, in [0, 1].
    pub range_weight: f64,
    /// Whether a speed or acceleration limit changed the setpoints.
    pub limited: bool,
    /// Bit i set: sensor i gave no valid reading this step.
    pub ir_invalid_mask: u32,
}

impl Output {
    fn zero(mode: ControllerMode, fault: Option<Fault>) -> Output {
        Output {
            wheel_left_radps: 0.0,
            wheel_right_radps: 0.0,
            v_mps: 0.0,
            yaw_rate_radps: 0.0,
            fault,
            mode,
            drive: ModelDrive::default(),
            bearing_weight: 0.0,
            range_weight: 0.0,
            limited: false,
            ir_invalid_mask: 0,
        }
    }
}

/// Checks the fields of `inputs` that the controller reads.
fn check_inputs(p: &Params, inputs: &Inputs) -> Result<(), Fault> {
    if inputs.sound.is_malformed() {
        return Err(Fault::SoundMalformed);
    }
    if let Some(i) = sensors::first_malformed(p, &inputs.ir) {
        // i < MAX_IR_SENSORS = 16 fits in u8.
        return Err(Fault::IrMalformed { index: i as u8 });
    }
    Ok(())
}

/// The continuous-time reference model of eqs. 9–10 evaluated at `state`
/// for `inputs` taken at face value (full sound weights, no hold, no
/// limits): `(v̇, φ̈)`. The stability analysis linearizes exactly this; the
/// controller's step is its exact zero-order-hold discretization.
pub(crate) fn reference_derivative(
    p: &Params,
    state: ModelState,
    inputs: &Inputs,
) -> Result<ModelState, Fault> {
    check_inputs(p, inputs)?;
    let mut dist = [None; MAX_IR_SENSORS];
    for (d, r) in dist.iter_mut().zip(&inputs.ir[..p.ir_count]) {
        if r.valid {
            *d = sensors::effective_distance(p, r.distance_m);
        }
    }
    let drive = fade::instantaneous(p, &inputs.sound).plus(sensors::obstacle_drive(p, &dist));
    Ok(model::derivative(p, state, drive))
}

/// The reference-model controller. See the module documentation.
#[derive(Debug, Clone)]
pub struct Controller {
    params: Params,
    state: ModelState,
    wheels: Wheels,
    fade: SoundFade,
    hold: IrHold,
    mode: ControllerMode,
    fault: Option<Fault>,
}

impl Controller {
    /// Validates the configuration and builds a disarmed controller.
    pub fn new(robot: &RobotConfig, ctl: &ControllerConfig) -> Result<Controller, ControllerError> {
        Ok(Controller::from_params(Params::new(robot, ctl)?))
    }

    /// A disarmed controller on already validated parameters.
    pub(crate) fn from_params(params: Params) -> Controller {
        Controller {
            params,
            state: ModelState::default(),
            wheels: Wheels::default(),
            fade: SoundFade::default(),
            hold: IrHold::default(),
            mode: ControllerMode::Disarmed,
            fault: None,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Replaces the parameters (runtime tuning). Takes effect from the next
    /// step; the motion, the fade and the mode carry over, and the new
    /// limits apply to the next setpoint (the acceleration limit still
    /// bounds the change). Does not allocate.
    pub fn set_params(&mut self, params: Params) {
        if params.ir_count != self.params.ir_count {
            self.hold = IrHold::default();
        }
        self.params = params;
    }

    /// Validates a new configuration and applies it like [`Self::set_params`].
    pub fn reconfigure(
        &mut self,
        robot: &RobotConfig,
        ctl: &ControllerConfig,
    ) -> Result<(), ControllerError> {
        self.set_params(Params::new(robot, ctl)?);
        Ok(())
    }

    /// The current mode.
    pub fn mode(&self) -> ControllerMode {
        self.mode
    }

    /// The reference model's state (after the last step's limits).
    pub fn state(&self) -> ModelState {
        self.state
    }

    /// Starts (or resumes) following the sound. From `Disarmed`/`Faulted`
    /// the model starts at rest and the sound terms fade in from zero; from
    /// `Stopping` it resumes from the current motion.
    pub fn arm(&mut self) {
        match self.mode {
            ControllerMode::Running => {}
            ControllerMode::Stopping => self.mode = ControllerMode::Running,
            ControllerMode::Disarmed | ControllerMode::Faulted => {
                self.rest();
                self.mode = ControllerMode::Running;
            }
        }
    }

    /// Decelerates to zero within the acceleration limit, then disarms.
    pub fn command_stop(&mut self) {
        if self.mode == ControllerMode::Running {
            self.mode = ControllerMode::Stopping;
        }
    }

    /// Replaces the last setpoint by `wheels_radps` (`[left, right]`) that a
    /// governor after the controller lowered, and writes it back into the
    /// model state (anti-windup, as the wheel limits do). Ignored unless
    /// running or stopping, or when not finite.
    pub(crate) fn override_wheels(&mut self, wheels_radps: [f64; 2]) {
        let [l, r] = wheels_radps;
        if !(l.is_finite()
            && r.is_finite()
            && matches!(
                self.mode,
                ControllerMode::Running | ControllerMode::Stopping
            ))
        {
            return;
        }
        self.wheels = Wheels {
            left_radps: l,
            right_radps: r,
        };
        self.state = model::body_from_wheels(&self.params, l, r);
    }

    /// Emergency stop: zero motion immediately, disarmed.
    pub fn estop(&mut self) {
        self.rest();
        self.mode = ControllerMode::Disarmed;
    }

    /// Back to the state after construction (disarmed, no fault, no holds).
    pub fn reset(&mut self) {
        *self = Controller::from_params(self.params);
    }

    fn rest(&mut self) {
        self.state = ModelState::default();
        self.wheels = Wheels::default();
        self.fade.clear();
        self.fault = None;
    }

    fn trip(&mut self, f: Fault) -> Output {
        self.rest();
        self.mode = ControllerMode::Faulted;
        self.fault = Some(f);
        Output::zero(self.mode, self.fault)
    }

    /// One control step of `dt_s` seconds. Never allocates, never panics,
    /// never returns a non-finite number.
    pub fn step(&mut self, inputs: &Inputs, dt_s: f64) -> Output {
        let p = self.params;
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= p.ctl.max_dt_s) {
            return self.trip(Fault::BadDt);
        }
        if let Err(f) = check_inputs(&p, inputs) {
            return self.trip(f);
        }
        let (dist, invalid) = self.hold.update(&p, &inputs.ir, dt_s);
        let mut out = match self.mode {
            ControllerMode::Disarmed | ControllerMode::Faulted => {
                return Output::zero(self.mode, self.fault);
            }
            ControllerMode::Stopping => {
                self.wheels = limits::ramp_down(self.wheels, p.ctl.stop_decel_radps2, dt_s);
                if self.wheels == Wheels::default() {
                    self.rest();
                    self.mode = ControllerMode::Disarmed;
                }
                Output::zero(self.mode, None)
            }
            ControllerMode::Running => {
                let drive = self
                    .fade
                    .update(&p, &inputs.sound, dt_s)
                    .plus(sensors::obstacle_drive(&p, &dist));
                let mut s = model::integrate(&p, self.state, drive, dt_s);
                s.v_mps = s.v_mps.max(-p.ctl.reverse_speed_max_mps);
                let (l, r) = model::wheels_from_body(&p, s);
                let target = Wheels {
                    left_radps: l,
                    right_radps: r,
                };
                let (target, by_speed) = limits::limit_speed(target, p.ctl.wheel_speed_max_radps);
                let (w, by_accel) =
                    limits::limit_accel(self.wheels, target, p.ctl.wheel_accel_max_radps2 * dt_s);
                if !(w.left_radps.is_finite() && w.right_radps.is_finite()) {
                    return self.trip(Fault::NonFiniteState);
                }
                self.wheels = w;
                let mut o = Output::zero(self.mode, None);
                o.drive = drive;
                o.bearing_weight = self.fade.bearing_weight;
                o.range_weight = self.fade.range_weight;
                o.limited = by_speed || by_accel;
                o
            }
        };
        self.state = model::body_from_wheels(&p, self.wheels.left_radps, self.wheels.right_radps);
        out.wheel_left_radps = self.wheels.left_radps;
        out.wheel_right_radps = self.wheels.right_radps;
        out.v_mps = self.state.v_mps;
        out.yaw_rate_radps = self.state.yaw_rate_radps;
        out.ir_invalid_mask = invalid;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctl() -> Controller {
        let mut c = Controller::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap();
        c.arm();
        c
    }

    #[test]
    fn starts_disarmed_with_zero_output() {
        let mut c = Controller::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap();
        let i = Inputs {
            sound: SoundInput::fresh(0.5, Some(3.0)),
            ..Inputs::clear()
        };
        let o = c.step(&i, 0.01);
        assert_eq!(o.mode, ControllerMode::Disarmed);
        assert_eq!((o.wheel_left_radps, o.wheel_right_radps), (0.0, 0.0));
        c.arm();
        let mut o = c.step(&i, 0.01);
        for _ in 0..100 {
            o = c.step(&i, 0.01);
        }
        assert!(o.v_mps > 0.0 && o.yaw_rate_radps > 0.0);
    }

    #[test]
    fn fault_latches_until_armed() {
        let mut c = ctl();
        let good = Inputs {
            sound: SoundInput::fresh(0.2, Some(2.0)),
            ..Inputs::clear()
        };
        for _ in 0..50 {
            c.step(&good, 0.01);
        }
        let o = c.step(&good, f64::NAN);
        assert_eq!(
            (o.fault, o.mode),
            (Some(Fault::BadDt), ControllerMode::Faulted)
        );
        let o = c.step(&good, 0.01);
        assert_eq!(o.fault, Some(Fault::BadDt));
        assert_eq!(o.wheel_left_radps, 0.0);
        c.arm();
        let o = c.step(&good, 0.01);
        assert_eq!((o.fault, o.mode), (None, ControllerMode::Running));
        // Restarts from rest: the first setpoint is small.
        assert!(o.wheel_left_radps.abs() <= 15.0 * 0.01 + 1e-12);
    }

    #[test]
    fn default_inputs_are_unmeasured_and_flagged() {
        let mut c = ctl();
        let o = c.step(&Inputs::default(), 0.01);
        assert_eq!((o.fault, o.ir_invalid_mask), (None, 0b1111));
        assert_eq!(c.step(&Inputs::clear(), 0.01).ir_invalid_mask, 0);
    }

    #[test]
    fn dt_checks() {
        for dt in [0.0, -0.01, f64::INFINITY, 0.3] {
            let mut c = ctl();
            assert_eq!(
                c.step(&Inputs::clear(), dt).fault,
                Some(Fault::BadDt),
                "{dt}"
            );
        }
    }

    #[test]
    fn set_params_keeps_the_motion() {
        let mut c = ctl();
        let i = Inputs {
            sound: SoundInput::fresh(0.0, Some(2.0)),
            ..Inputs::clear()
        };
        for _ in 0..200 {
            c.step(&i, 0.01);
        }
        let before = c.state();
        let mut cfg = ControllerConfig {
            k_v: 10.0,
            ..ControllerConfig::default()
        };
        c.reconfigure(&RobotConfig::default(), &cfg).unwrap();
        assert_eq!(c.state(), before);
        assert_eq!(c.params().ctl.k_v, 10.0);
        assert_eq!(c.mode(), ControllerMode::Running);
        cfg.k_v = f64::NAN;
        assert!(c.reconfigure(&RobotConfig::default(), &cfg).is_err());
        assert_eq!(
            c.params().ctl.k_v,
            10.0,
            "a rejected config changes nothing"
        );
    }
}
