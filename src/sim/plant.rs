//! The robot plant: a differential-drive body on two DC-motor wheels, each
//! with its own PI velocity controller as a motor driver runs it.
//!
//! Purpose: turn the reference model's desired wheel speeds `θ̇_ld`, `θ̇_rd`
//! (the "velocity controller" input of the paper's Fig. 3) into motion, with
//! the dynamics, limits and imperfections that make the model-reference idea
//! worth having.
//!
//! Model:
//! - Body (eqs. 1–2): `M·v̇ = u_l + u_r`, `I·φ̈ = (u_r − u_l)·L`, with `u` the
//!   driving force of each wheel at the floor, plus an optional disturbance
//!   force (world frame, projected on the heading — the lateral part is
//!   taken by the wheels' no-slip constraint) and yaw torque.
//! - Kinematics (eqs. 3–4, REP-103: x forward, y left, heading CCW):
//!   `R_r·θ̇_r = v + L·φ̇`, `R_l·θ̇_l = v − L·φ̇`, `ẋ = v·cos φ`, `ẏ = v·sin φ`,
//!   so the body never moves sideways (the nonholonomic constraint holds by
//!   construction).
//! - Wheels: `u_i = τ_i/R_i − J_w·θ̈_i/R_i − F_rr,i`, with `J_w` the wheel's
//!   own inertia plus the rotor's reflected through the gear (`N²·J_m`), and
//!   rolling resistance `F_rr = C_rr·(M g / 2)·tanh(R θ̇ / v_ε)` (Coulomb,
//!   smoothed over `v_ε` so the integration stays smooth at standstill).
//!   Substituting the kinematics gives a constant, symmetric 2×2 mass matrix
//!   for `(v̇, φ̈)`, inverted once at construction.
//! - Motors: `τ = η·N·k_t·i − N²·b_m·θ̇`. The driver's current loop is taken
//!   as ideal (electrical time constant ≈ 0.1 ms ≪ the 1 ms step); the
//!   current is limited to `±i_max` and by the supply voltage,
//!   `|R·i + k_e·N·θ̇| ≤ V`. The terminal voltage `R·i + k_e·N·θ̇` is
//!   reported (the paper's Figs. 8–10 plot control voltages).
//! - Velocity controller (per wheel, at the step rate): PI on the wheel speed
//!   error, output a current command, with conditional-integration
//!   anti-windup. Desired speeds are clamped to `±max_wheel_speed_radps`;
//!   a non-finite desired speed is taken as 0 and counted (fail safe).
//! - Model error: the true mass, inertia, wheel radii and half-track are the
//!   nominal ones times [`ModelError`]'s factors (left and right wheel radii
//!   separately, so odometry drifts and equal speeds curve).
//!
//! Integration: fixed step `step_s` (default 1 ms), classical RK4 on
//! `(x, y, φ, v, φ̇, θ_l, θ_r)` with the motor currents held over the step
//! (zero-order hold, as the driver's sampled controller does).
//!
//! Default motor: a 20 W, 24 V graphite-brush DC servo of 25 mm diameter
//! (k_t = 23.5 mNm/A, R = 2.2 Ω, J_m = 10.8 g·cm²; the values of a typical
//! catalogue motor of that class) behind a 43:1 planetary gear (η = 0.75),
//! driver current limit 2 A. No-load wheel speed ≈ 23.7 rad/s (0.71 m/s);
//! stall force per wheel at the limit ≈ 50 N.
//!
//! Contact: the plant knows nothing of the world. Its owner
//! ([`super::hardware`]) takes a [`PlantSnapshot`] before each step and,
//! when the stepped body would overlap something, calls
//! [`Plant::block_translation`]: the body stays where it was (it cannot
//! slide sideways, and the wall takes its forward push), its forward speed
//! becomes 0, and only the rotation of the step is kept (a circular body
//! turning about its centre does not move into anything); the wheel angles
//! follow the kept rotation, so the wheels do not slip. The drivers' PI
//! state is left as the step made it: a stalled motor winds its
//! integrator up to the current limit, as a real driver does.
//!
//! Invariants: `step` never allocates; the state stays finite for finite
//! parameters whatever the command (non-finite commands become 0).

use super::geometry::Vec2;
use super::{SimError, check_range};
use crate::controller::fade::wrap_angle;

/// A planar pose, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, rad, CCW from +x, in (−π, π].
    pub heading_rad: f64,
}

impl Pose {
    /// A pose from its parts.
    pub(crate) const fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Pose {
        Pose {
            x_m,
            y_m,
            heading_rad,
        }
    }

    /// The position as a vector.
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x_m, self.y_m)
    }

    /// A point given in the robot frame (x forward, y left), in the world.
    pub fn to_world(&self, p_robot: Vec2) -> Vec2 {
        self.position() + p_robot.rotated(self.heading_rad)
    }

    /// All parts finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.heading_rad.is_finite()
    }
}

/// The wheel motors and their gears (both wheels alike).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// Torque constant k_t = back-EMF constant k_e, N m/A (= V s/rad).
    pub torque_constant_nm_per_a: f64,
    /// Terminal resistance, Ω.
    pub resistance_ohm: f64,
    /// Driver supply voltage, V.
    pub supply_v: f64,
    /// Driver current limit, A (the torque limit).
    pub current_limit_a: f64,
    /// Gear ratio N (motor turns per wheel turn).
    pub gear_ratio: f64,
    /// Gear efficiency η.
    pub gear_efficiency: f64,
    /// Rotor inertia J_m, kg m².
    pub rotor_inertia_kgm2: f64,
    /// Motor-side viscous friction b_m, N m s/rad.
    pub viscous_nms_per_rad: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        MotorParams {
            torque_constant_nm_per_a: 0.0235,
            resistance_ohm: 2.2,
            supply_v: 24.0,
            current_limit_a: 2.0,
            gear_ratio: 43.0,
            gear_efficiency: 0.75,
            rotor_inertia_kgm2: 1.08e-6,
            viscous_nms_per_rad: 2.0e-6,
        }
    }
}

/// PI velocity controller gains, on the wheel speed, giving motor current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiGains {
    /// Proportional gain, A per rad/s.
    pub kp_a_per_radps: f64,
    /// Integral gain, A per rad (of accumulated speed error).
    pub ki_a_per_rad: f64,
}

impl Default for PiGains {
    /// With the default motor and Table I's body (wheel-side inertia per
    /// wheel ≈ 6.4·10⁻³ kg m² in translation, 0.76 N m/A): closed-loop
    /// `ω_n ≈ 27 rad/s`, `ζ ≈ 1.1`. Measured step response from rest (test
    /// `pi_tracks_a_step_within_documented_time`): within 5 % after
    /// 30–72 ms, overshoot ≤ 8 %, within 2 % from 0.19 s on.
    fn default() -> Self {
        PiGains {
            kp_a_per_radps: 0.5,
            ki_a_per_rad: 6.0,
        }
    }
}

/// Factors between the true plant and its nominal parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelError {
    /// True mass / nominal.
    pub mass_scale: f64,
    /// True yaw inertia / nominal.
    pub inertia_scale: f64,
    /// True wheel radius / nominal, [left, right].
    pub wheel_radius_scale: [f64; 2],
    /// True half-track / nominal.
    pub half_track_scale: f64,
}

impl Default for ModelError {
    fn default() -> Self {
        ModelError {
            mass_scale: 1.0,
            inertia_scale: 1.0,
            wheel_radius_scale: [1.0, 1.0],
            half_track_scale: 1.0,
        }
    }
}

/// External force and torque on the body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Disturbance {
    /// Force in the world frame, N (only its component along the heading
    /// acts: the wheels take the lateral part).
    pub force_n: [f64; 2],
    /// Yaw torque, N m (positive turns left).
    pub torque_nm: f64,
}

impl Disturbance {
    /// No disturbance.
    pub(crate) const NONE: Disturbance = Disturbance {
        force_n: [0.0, 0.0],
        torque_nm: 0.0,
    };
}

/// Everything the plant needs. `Default` is Table I plus the documented
/// 20 W motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    /// Nominal mass M, kg (Table I: 9.6).
    pub mass_kg: f64,
    /// Nominal yaw inertia I, kg m² (Table I: 0.24).
    pub inertia_kgm2: f64,
    /// Nominal half-distance between the wheels L, m (Table I: 0.25).
    pub half_track_m: f64,
    /// Nominal wheel radius R_w, m (Table I: 0.03).
    pub wheel_radius_m: f64,
    /// One wheel's own inertia about its axle, kg m².
    pub wheel_inertia_kgm2: f64,
    /// Rolling-resistance coefficient C_rr (rubber on a hard floor ≈ 0.015).
    pub rolling_resistance: f64,
    /// Speed over which rolling resistance reaches its full value, m/s.
    pub rolling_smoothing_mps: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// The motors.
    pub motor: MotorParams,
    /// The drivers' velocity controllers.
    pub pi: PiGains,
    /// Desired speeds are clamped to ± this, rad/s.
    pub max_wheel_speed_radps: f64,
    /// Integration and controller step, s.
    pub step_s: f64,
    /// True plant versus nominal.
    pub model_error: ModelError,
    /// Initial disturbance (tests change it with `Plant::set_disturbance`).
    pub disturbance: Disturbance,
}

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams {
            mass_kg: 9.6,
            inertia_kgm2: 0.24,
            half_track_m: 0.25,
            wheel_radius_m: 0.03,
            wheel_inertia_kgm2: 1.0e-4,
            rolling_resistance: 0.015,
            rolling_smoothing_mps: 0.005,
            gravity_mps2: 9.81,
            motor: MotorParams::default(),
            pi: PiGains::default(),
            max_wheel_speed_radps: 20.0,
            step_s: 0.001,
            model_error: ModelError::default(),
            disturbance: Disturbance::NONE,
        }
    }
}

impl PlantParams {
    /// Checks every value.
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        check_range("mass_kg", self.mass_kg, 0.1, 1000.0)?;
        check_range("inertia_kgm2", self.inertia_kgm2, 1e-4, 100.0)?;
        check_range("half_track_m", self.half_track_m, 0.01, 5.0)?;
        check_range("wheel_radius_m", self.wheel_radius_m, 0.001, 1.0)?;
        check_range("wheel_inertia_kgm2", self.wheel_inertia_kgm2, 0.0, 1.0)?;
        check_range("rolling_resistance", self.rolling_resistance, 0.0, 1.0)?;
        check_range(
            "rolling_smoothing_mps",
            self.rolling_smoothing_mps,
            1e-5,
            1.0,
        )?;
        check_range("gravity_mps2", self.gravity_mps2, 0.0, 100.0)?;
        let m = &self.motor;
        check_range(
            "motor.torque_constant_nm_per_a",
            m.torque_constant_nm_per_a,
            1e-5,
            10.0,
        )?;
        check_range("motor.resistance_ohm", m.resistance_ohm, 1e-3, 1000.0)?;
        check_range("motor.supply_v", m.supply_v, 0.1, 1000.0)?;
        check_range("motor.current_limit_a", m.current_limit_a, 0.0, 1000.0)?;
        check_range("motor.gear_ratio", m.gear_ratio, 1.0, 10_000.0)?;
        check_range("motor.gear_efficiency", m.gear_efficiency, 0.01, 1.0)?;
        check_range("motor.rotor_inertia_kgm2", m.rotor_inertia_kgm2, 0.0, 1.0)?;
        check_range("motor.viscous_nms_per_rad", m.viscous_nms_per_rad, 0.0, 1.0)?;
        check_range("pi.kp_a_per_radps", self.pi.kp_a_per_radps, 0.0, 1e4)?;
        check_range("pi.ki_a_per_rad", self.pi.ki_a_per_rad, 0.0, 1e6)?;
        check_range(
            "max_wheel_speed_radps",
            self.max_wheel_speed_radps,
            0.0,
            1e4,
        )?;
        check_range("step_s", self.step_s, 1e-6, 0.01)?;
        let e = &self.model_error;
        check_range("model_error.mass_scale", e.mass_scale, 0.1, 10.0)?;
        check_range("model_error.inertia_scale", e.inertia_scale, 0.1, 10.0)?;
        check_range(
            "model_error.wheel_radius_scale[0]",
            e.wheel_radius_scale[0],
            0.5,
            2.0,
        )?;
        check_range(
            "model_error.wheel_radius_scale[1]",
            e.wheel_radius_scale[1],
            0.5,
            2.0,
        )?;
        check_range("model_error.half_track_scale", e.half_track_scale, 0.5, 2.0)?;
        check_disturbance(&self.disturbance)
    }

    /// Total wheel-side inertia of one wheel: its own plus the rotor's
    /// reflected through the gear, kg m².
    pub(crate) fn wheel_side_inertia_kgm2(&self) -> f64 {
        self.wheel_inertia_kgm2
            + self.motor.gear_ratio * self.motor.gear_ratio * self.motor.rotor_inertia_kgm2
    }
}

fn check_disturbance(d: &Disturbance) -> Result<(), SimError> {
    check_range("disturbance.force_n[0]", d.force_n[0], -1e4, 1e4)?;
    check_range("disturbance.force_n[1]", d.force_n[1], -1e4, 1e4)?;
    check_range("disturbance.torque_nm", d.torque_nm, -1e4, 1e4)
}

/// A snapshot of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Simulated time since construction, s.
    pub time_s: f64,
    /// Pose of the axle midpoint.
    pub pose: Pose,
    /// Heading without wrapping, rad (continuous, for plots and odometry
    /// checks).
    pub heading_unwrapped_rad: f64,
    /// Forward speed v, m/s.
    pub v_mps: f64,
    /// Yaw rate φ̇, rad/s (positive: turning left).
    pub yaw_rate_radps: f64,
    /// Wheel angles θ, rad, [left, right].
    pub wheel_angle_rad: [f64; 2],
    /// Wheel speeds θ̇, rad/s, [left, right].
    pub wheel_speed_radps: [f64; 2],
    /// Desired wheel speeds after sanitising and clamping, rad/s.
    pub wheel_command_radps: [f64; 2],
    /// Motor currents over the last step, A.
    pub motor_current_a: [f64; 2],
    /// Motor terminal voltages over the last step, V.
    pub motor_voltage_v: [f64; 2],
    /// Driving forces u_l, u_r of eqs. 1–2 at the start of the last step, N.
    pub drive_force_n: [f64; 2],
}

/// State vector indices.
const X: usize = 0;
const Y: usize = 1;
const PHI: usize = 2;
const V: usize = 3;
const W: usize = 4;
const TL: usize = 5;
const TR: usize = 6;
const NS: usize = 7;

/// The plant's state vector before a step, for [`Plant::block_translation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PlantSnapshot {
    s: [f64; NS],
}

/// The simulated robot body, wheels and motor drivers.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    /// True wheel radii [left, right] and half-track.
    radius: [f64; 2],
    half_track: f64,
    /// The true mass (tests read it).
    #[cfg(test)]
    mass: f64,
    /// Inverse of the 2×2 mass matrix of (v̇, φ̈), row-major.
    inv_mass: [f64; 4],
    /// Wheel torque per amp, N m/A.
    torque_per_amp: f64,
    /// Wheel-side viscous friction, N m s/rad.
    viscous: f64,
    /// Rolling resistance per wheel at full value, N.
    rolling_n: f64,
    disturbance: Disturbance,
    s: [f64; NS],
    integral: [f64; 2],
    current: [f64; 2],
    voltage: [f64; 2],
    command: [f64; 2],
    drive_force: [f64; 2],
    time_s: f64,
    steps: u64,
    rejected: u64,
}

impl Plant {
    /// A plant at rest at `start`.
    pub fn new(params: PlantParams, start: Pose) -> Result<Plant, SimError> {
        params.validate()?;
        if !start.is_finite() {
            return Err(SimError::Parameter {
                name: "start",
                message: "pose must be finite".into(),
            });
        }
        let e = &params.model_error;
        let radius = [
            params.wheel_radius_m * e.wheel_radius_scale[0],
            params.wheel_radius_m * e.wheel_radius_scale[1],
        ];
        let half_track = params.half_track_m * e.half_track_scale;
        let mass = params.mass_kg * e.mass_scale;
        let inertia = params.inertia_kgm2 * e.inertia_scale;
        let j = params.wheel_side_inertia_kgm2();
        let (a, b) = (1.0 / (radius[0] * radius[0]), 1.0 / (radius[1] * radius[1]));
        // [m11 m12; m12 m22]·[v̇; φ̈] = [F_sum; L·F_diff + T]
        let m11 = mass + j * (a + b);
        let m12 = j * half_track * (b - a);
        let m22 = inertia + j * half_track * half_track * (a + b);
        let det = m11 * m22 - m12 * m12;
        let inv_mass = [m22 / det, -m12 / det, -m12 / det, m11 / det];
        let m = &params.motor;
        let mut s = [0.0; NS];
        s[X] = start.x_m;
        s[Y] = start.y_m;
        s[PHI] = start.heading_rad;
        Ok(Plant {
            params,
            radius,
            half_track,
            #[cfg(test)]
            mass,
            inv_mass,
            torque_per_amp: m.gear_efficiency * m.gear_ratio * m.torque_constant_nm_per_a,
            viscous: m.gear_ratio * m.gear_ratio * m.viscous_nms_per_rad,
            rolling_n: params.rolling_resistance * mass * params.gravity_mps2 / 2.0,
            disturbance: params.disturbance,
            s,
            integral: [0.0; 2],
            current: [0.0; 2],
            voltage: [0.0; 2],
            command: [0.0; 2],
            drive_force: [0.0; 2],
            time_s: 0.0,
            steps: 0,
            rejected: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The step, s.
    pub(crate) fn step_s(&self) -> f64 {
        self.params.step_s
    }

    #[cfg(test)]
    /// Replaces the disturbance from the next step on (a non-finite one is
    /// refused and counted as a rejected input).
    pub(crate) fn set_disturbance(&mut self, d: Disturbance) {
        if check_disturbance(&d).is_ok() {
            self.disturbance = d;
        } else {
            self.rejected += 1;
        }
    }

    #[cfg(test)]
    /// How many non-finite inputs were replaced by 0 (commands) or refused
    /// (disturbances).
    pub(crate) fn rejected_inputs(&self) -> u64 {
        self.rejected
    }

    /// True wheel speeds from the body state (eqs. 3–4).
    fn wheel_speeds(&self, s: &[f64; NS]) -> [f64; 2] {
        [
            (s[V] - self.half_track * s[W]) / self.radius[0],
            (s[V] + self.half_track * s[W]) / self.radius[1],
        ]
    }

    /// One fixed step with desired wheel speeds `[θ̇_ld, θ̇_rd]`, rad/s.
    pub fn step(&mut self, desired_radps: [f64; 2]) {
        let h = self.params.step_s;
        let m = self.params.motor;
        let max = self.params.max_wheel_speed_radps;
        let speeds = self.wheel_speeds(&self.s);
        for i in 0..2 {
            let mut cmd = desired_radps[i];
            if !cmd.is_finite() {
                self.rejected += 1;
                cmd = 0.0;
            }
            let cmd = cmd.clamp(-max, max);
            self.command[i] = cmd;
            // The driver's PI, sampled at the step start.
            let err = cmd - speeds[i];
            let back_emf = m.torque_constant_nm_per_a * m.gear_ratio * speeds[i];
            let hi = m
                .current_limit_a
                .min((m.supply_v - back_emf) / m.resistance_ohm);
            let lo = (-m.current_limit_a).max((-m.supply_v - back_emf) / m.resistance_ohm);
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, hi) };
            let pi = self.params.pi;
            let trial = self.integral[i] + err * h;
            let unsat = pi.kp_a_per_radps * err + pi.ki_a_per_rad * trial;
            // Conditional integration: do not wind further into a limit.
            if (unsat <= hi || err < 0.0) && (unsat >= lo || err > 0.0) {
                self.integral[i] = trial;
            }
            let raw = pi.kp_a_per_radps * err + pi.ki_a_per_rad * self.integral[i];
            self.current[i] = raw.clamp(lo, hi);
            self.voltage[i] = m.resistance_ohm * self.current[i] + back_emf;
        }
        let s0 = self.s;
        let (k1, u) = self.deriv(&s0);
        self.drive_force = u;
        let k2 = self.deriv(&axpy(&s0, h / 2.0, &k1)).0;
        let k3 = self.deriv(&axpy(&s0, h / 2.0, &k2)).0;
        let k4 = self.deriv(&axpy(&s0, h, &k3)).0;
        for k in 0..NS {
            self.s[k] = s0[k] + h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
        }
        self.steps += 1;
        self.time_s = self.steps as f64 * h;
    }

    /// The state vector now (cheap: a copy of seven numbers).
    pub(crate) fn snapshot(&self) -> PlantSnapshot {
        PlantSnapshot { s: self.s }
    }

    /// Undoes the translation of the step taken since `before` (see the
    /// module documentation on contact): position back to `before`'s,
    /// forward speed 0, the step's rotation and yaw rate kept, the wheel
    /// angles consistent with that rotation alone.
    pub(crate) fn block_translation(&mut self, before: &PlantSnapshot) {
        let b = &before.s;
        let turned = self.s[PHI] - b[PHI];
        self.s[X] = b[X];
        self.s[Y] = b[Y];
        self.s[V] = 0.0;
        self.s[TL] = b[TL] - self.half_track * turned / self.radius[0];
        self.s[TR] = b[TR] + self.half_track * turned / self.radius[1];
    }

    /// The larger of the two wheels' ground speeds `|v ∓ L·φ̇|`, m/s: the
    /// fastest any part of the wheelbase moves over the floor.
    pub(crate) fn max_wheel_ground_speed_mps(&self) -> f64 {
        self.s[V].abs() + self.half_track * self.s[W].abs()
    }

    /// Time derivative of the state with the held currents; also the
    /// driving forces u_l, u_r.
    fn deriv(&self, s: &[f64; NS]) -> ([f64; NS], [f64; 2]) {
        let w = self.wheel_speeds(s);
        let mut f = [0.0; 2];
        for i in 0..2 {
            let tau = self.torque_per_amp * self.current[i] - self.viscous * w[i];
            let contact = self.radius[i] * w[i];
            let roll = self.rolling_n * (contact / self.params.rolling_smoothing_mps).tanh();
            f[i] = tau / self.radius[i] - roll;
        }
        let (sin, cos) = s[PHI].sin_cos();
        let d = &self.disturbance;
        let f_dist = d.force_n[0] * cos + d.force_n[1] * sin;
        let rhs_v = f[0] + f[1] + f_dist;
        let rhs_w = self.half_track * (f[1] - f[0]) + d.torque_nm;
        let v_dot = self.inv_mass[0] * rhs_v + self.inv_mass[1] * rhs_w;
        let w_dot = self.inv_mass[2] * rhs_v + self.inv_mass[3] * rhs_w;
        let mut ds = [0.0; NS];
        ds[X] = s[V] * cos;
        ds[Y] = s[V] * sin;
        ds[PHI] = s[W];
        ds[V] = v_dot;
        ds[W] = w_dot;
        ds[TL] = w[0];
        ds[TR] = w[1];
        // u_i of eqs. 1–2: what remains of each wheel's force after its own
        // angular acceleration, M v̇ = u_l + u_r (+ disturbance).
        let j = self.params.wheel_side_inertia_kgm2();
        let acc_l = (v_dot - self.half_track * w_dot) / self.radius[0];
        let acc_r = (v_dot + self.half_track * w_dot) / self.radius[1];
        let u = [
            f[0] - j * acc_l / self.radius[0],
            f[1] - j * acc_r / self.radius[1],
        ];
        (ds, u)
    }

    /// The current state.
    pub fn state(&self) -> PlantState {
        PlantState {
            time_s: self.time_s,
            pose: Pose::new(self.s[X], self.s[Y], wrap_angle(self.s[PHI])),
            heading_unwrapped_rad: self.s[PHI],
            v_mps: self.s[V],
            yaw_rate_radps: self.s[W],
            wheel_angle_rad: [self.s[TL], self.s[TR]],
            wheel_speed_radps: self.wheel_speeds(&self.s),
            wheel_command_radps: self.command,
            motor_current_a: self.current,
            motor_voltage_v: self.voltage,
            drive_force_n: self.drive_force,
        }
    }

    #[cfg(test)]
    /// The true mass after model error, kg.
    pub(crate) fn true_mass_kg(&self) -> f64 {
        self.mass
    }
}

fn axpy(s: &[f64; NS], h: f64, k: &[f64; NS]) -> [f64; NS] {
    let mut r = *s;
    for i in 0..NS {
        r[i] += h * k[i];
    }
    r
}

#[cfg(test)]
mod tests;
