//! One control tick, as a pure function of its inputs: ages and faults, the
//! run-state machine, the reference-model controller and the setpoint
//! frames. The control thread (`control_loop`) wraps it with a clock and a
//! CAN port; tests and the simulator call it directly.
//!
//! Algorithm, per tick at time `now`:
//! 1. apply an operator command (start/stop/estop) to the state machine
//!    ([`Machine`] alone owns the run state);
//! 2. derive the active fault causes from the sensor snapshot: infrared,
//!    encoder or heartbeat data older than its timeout (or never heard), a
//!    driver in fault or not ready, the bus
//!    off, error-passive or down, setpoints that could not be sent for
//!    several ticks;
//! 3. step the state machine, and let the controller's mode follow it (in
//!    `follow`, the one place that arms, stops or zeroes the pilot; the
//!    controller only reports back that its stop ramp reached zero, or a
//!    fault); in `Running`/`Stopping` step the controller
//!    with the sound estimate (the newest hop, or the newest valid one
//!    while later hops are gated for their direction only:
//!    [`crate::daemon::logic::sound_hold`]; its age measured on `now`) and the fresh
//!    infrared readings; a controller fault (NaN, bad dt) becomes a fault of
//!    this very tick;
//! 4. encode the setpoint: velocities in `Running`/`Stopping`, zero in
//!    "disarmed" mode otherwise, "estop" mode in `EStop`. Profiles that need
//!    explicit arm/disarm commands get them on the edges; where only the
//!    drivers' heartbeat confirms arming (`odrive`), motion waits for it
//!    ([`crate::daemon::logic::arming::ArmGate`], which also clears driver errors on a
//!    refused `start`).
//!
//! Invariants: no allocation, no clock, no I/O. A tick with any active fault
//! cause never produces a non-zero velocity. After an estop the first
//! frame of a new start is a "disarmed" one, so drivers see the edge they
//! arm on.

use crate::clock::Time;
use crate::controller::{self, MAX_IR_SENSORS, Output, SoundInput};
use crate::daemon::logic::arming::ArmGate;
use crate::daemon::logic::sensors::SensorSnapshot;
use crate::daemon::logic::sound_hold::SoundHold;
use crate::daemon::logic::state::{
    Faults, Machine, OperatorCommand, Refused, RunState, WheelAction,
};
use crate::localize::Estimate;
use crate::pilot::source_track::SourceView;
use crate::pilot::{Pilot, PilotError, PilotInputs, PilotParams};
use crate::protocol::can::phonotaxis::status_flags;
use crate::protocol::can::{
    BusState, CanProfile, DriverState, FrameBatch, ProfileKind, Transition, WireIrReading, WireMode,
};
use crate::safety::SafetyStatus;
use std::time::Duration;

/// Setpoint sends that may fail in a row before it is a fault.
pub(crate) const TX_FAILURES_BEFORE_FAULT: u32 = 3;

/// The tunable part of the core: controller parameters and timeouts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreConfig {
    /// Pilot parameters (from `[robot]`, `[controller]` and `[pilot]`):
    /// the same pilot the simulator drives.
    pub params: PilotParams,
    /// Nominal tick period.
    pub period: Duration,
    /// `control.wake_early_us`: wake this much early and spin.
    pub wake_early: Duration,
    /// `control.ir_timeout_s`.
    pub ir_timeout: Duration,
    /// `control.encoder_timeout_s`.
    pub encoder_timeout: Duration,
    /// `control.heartbeat_timeout_s`.
    pub heartbeat_timeout: Duration,
}

impl CoreConfig {
    /// From a validated configuration.
    pub fn from_config(c: &crate::config::Config) -> Result<Self, PilotError> {
        Ok(CoreConfig {
            params: PilotParams::from_config(c)?,
            period: Duration::from_secs_f64(1.0 / c.control.rate_hz),
            wake_early: Duration::from_micros(c.control.wake_early_us.into()),
            ir_timeout: Duration::from_secs_f64(c.control.ir_timeout_s),
            encoder_timeout: Duration::from_secs_f64(c.control.encoder_timeout_s),
            heartbeat_timeout: Duration::from_secs_f64(c.control.heartbeat_timeout_s),
        })
    }
}

/// What the tick saw and did, for status replies and telemetry. `Copy`, so
/// it crosses to the socket thread through a triple buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStatus {
    /// Time of the tick.
    pub t: Time,
    /// Tick number.
    pub tick: u64,
    /// Run state after the tick.
    pub state: RunState,
    /// Causes latched in `Fault`.
    pub latched: Faults,
    /// Causes active at this tick.
    pub active: Faults,
    /// Waiting for the causes to clear before an autostart.
    pub autostart_pending: bool,
    /// Desired wheel speeds sent, `[left, right]`, rad/s.
    pub desired_radps: [f64; 2],
    /// Measured wheel speeds from the encoders, rad/s.
    pub measured_radps: [Option<f64>; 2],
    /// Reference model speed, m/s.
    pub v_mps: f64,
    /// Reference model yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// The sound input given to the controller.
    pub sound: SoundInput,
    /// The newest estimate, if any.
    pub estimate: Option<Estimate>,
    /// Age of the oldest infrared reading, s.
    pub ir_age_s: Option<f64>,
    /// Ages of the encoder feedback, s.
    pub encoder_age_s: [Option<f64>; 2],
    /// Ages of the driver heartbeats, s.
    pub heartbeat_age_s: [Option<f64>; 2],
    /// Bus state from error frames.
    pub bus: BusState,
    /// The controller's last fault.
    pub controller_fault: Option<controller::Fault>,
    /// Weights of the sound terms, `[bearing, range]`.
    pub sound_weights: [f64; 2],
    /// Whether a wheel limit or the safety governor shaped the setpoint.
    pub limited: bool,
    /// The safety governor: on, limiting now, interventions so far.
    pub safety: SafetyStatus,
    /// The bearing-only source estimate from the odometry pose of this
    /// tick (`[pilot.source_track]`; `None`: off or not yet initialised).
    pub source: Option<SourceView>,
    /// Mode field of the setpoint sent.
    pub mode_sent: WireMode,
    /// Frames on our identifiers rejected as malformed (from the snapshot).
    pub can_rejected: u64,
    /// Frames not addressed to us.
    pub can_ignored: u64,
    /// The last rejected frame's identifier and why.
    pub last_rejection: Option<(u32, crate::protocol::can::DecodeError)>,
    /// CANopen emergency messages per wheel (`cia402`; from the snapshot).
    pub emcy: [crate::daemon::logic::sensors::EmcySeen; 2],
    /// Why the last CiA 402 boot failed (from the snapshot).
    pub boot_failure: Option<crate::protocol::can::cia402::CanopenError>,
}

impl Default for ControlStatus {
    /// The status before the first tick: disarmed, nothing heard.
    fn default() -> Self {
        ControlStatus {
            t: Time::ZERO,
            tick: 0,
            state: RunState::Disarmed,
            latched: Faults::NONE,
            active: Faults::NONE,
            autostart_pending: false,
            desired_radps: [0.0; 2],
            measured_radps: [None; 2],
            v_mps: 0.0,
            yaw_rate_radps: 0.0,
            sound: SoundInput::none(),
            estimate: None,
            ir_age_s: None,
            encoder_age_s: [None; 2],
            heartbeat_age_s: [None; 2],
            bus: BusState::ErrorActive,
            controller_fault: None,
            sound_weights: [0.0; 2],
            limited: false,
            safety: SafetyStatus::default(),
            source: None,
            mode_sent: WireMode::Disarmed,
            can_rejected: 0,
            can_ignored: 0,
            last_rejection: None,
            emcy: [crate::daemon::logic::sensors::EmcySeen::default(); 2],
            boot_failure: None,
        }
    }
}

/// The result of one tick.
#[derive(Debug, Clone, Copy)]
pub struct TickOut {
    /// Frames to send, in order.
    pub frames: FrameBatch,
    /// The status after the tick.
    pub status: ControlStatus,
    /// The answer to the command given to this tick, if any.
    pub reply: Option<Result<RunState, Refused>>,
}

/// The inputs of one tick.
#[derive(Debug, Clone, Copy)]
pub struct TickIn<'a> {
    /// The tick's time.
    pub now: Time,
    /// The newest sensor state.
    pub sensors: &'a SensorSnapshot,
    /// The newest sound estimate.
    pub estimate: Option<&'a Estimate>,
    /// An operator command to apply first.
    pub command: Option<OperatorCommand>,
    /// Whether sending the previous tick's frames failed.
    pub tx_failed: bool,
    /// Causes found outside the tick's inputs (a panicked thread).
    pub extra_faults: Faults,
}

/// The control core.
#[derive(Debug, Clone)]
pub struct ControlCore {
    cfg: CoreConfig,
    machine: Machine,
    pilot: Pilot,
    profile: CanProfile,
    arming: ArmGate,
    last_tick: Option<Time>,
    mode_sent: WireMode,
    tx_fail_streak: u32,
    ticks: u64,
    hold: SoundHold,
}

/// Whether this tick's motion (`Run` or `Ramp`) reaches the wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Gate {
    /// The drivers take velocities: the pilot steps.
    Open,
    /// The drivers are latched in estop: one disarmed frame first.
    LeaveEstop,
    /// The drivers have not confirmed closed-loop control yet: zero, and
    /// the pilot waits.
    Unconfirmed,
}

fn age(now: Time, t: Time) -> f64 {
    now.secs_since(t).max(0.0)
}

fn to_controller_ir(r: WireIrReading) -> controller::IrMeasurement {
    match r {
        WireIrReading::Distance { mm } => controller::IrMeasurement::at(f64::from(mm) / 1000.0),
        // Inside the minimum range: the controller clamps up to it.
        WireIrReading::TooClose => controller::IrMeasurement::at(0.0),
        WireIrReading::NoTarget => controller::IrMeasurement::clear(),
        WireIrReading::Fault => controller::IrMeasurement::missing(),
    }
}

impl ControlCore {
    /// A disarmed core (armed at the first clean tick with `autostart`).
    pub fn new(cfg: CoreConfig, profile: CanProfile, autostart: bool) -> Self {
        ControlCore {
            cfg,
            machine: Machine::new(autostart),
            pilot: Pilot::from_params(cfg.params),
            arming: ArmGate::new(&profile),
            profile,
            last_tick: None,
            mode_sent: WireMode::Disarmed,
            tx_fail_streak: 0,
            ticks: 0,
            hold: SoundHold::default(),
        }
    }

    /// Replaces the tunable configuration at a tick boundary.
    pub(crate) fn set_config(&mut self, cfg: CoreConfig) {
        self.pilot.set_params(cfg.params);
        self.cfg = cfg;
    }

    /// A new transmit port: the drivers heard none of the frames sent
    /// before (or have timed out since). They arm only on a disarmed →
    /// velocity edge, so the next motion starts with one disarmed frame,
    /// exactly as after an estop.
    pub(crate) fn port_replaced(&mut self) {
        self.mode_sent = WireMode::Estop;
    }

    /// The configuration in use.
    pub(crate) fn config(&self) -> &CoreConfig {
        &self.cfg
    }

    /// The pilot (its improvements' and the governor's state).
    pub(crate) fn pilot(&self) -> &Pilot {
        &self.pilot
    }

    /// The run state.
    pub fn state(&self) -> RunState {
        self.machine.state()
    }

    /// A sensor that never reported is stale: nothing may move before
    /// every feedback has been heard.
    fn stale(now: Time, t: Option<Time>, timeout: Duration) -> bool {
        t.is_none_or(|t| now.saturating_since(t) > timeout)
    }

    /// The fault causes present in `s` at `now`.
    pub(crate) fn active_faults(&self, now: Time, s: &SensorSnapshot) -> Faults {
        let mut f = Faults::NONE;
        let n_ir = self.cfg.params.real_ir;
        if n_ir > 0 && Self::stale(now, s.oldest_ir(n_ir), self.cfg.ir_timeout) {
            f |= Faults::IR_STALE;
        }
        for side in 0..2 {
            if Self::stale(now, s.encoders[side].map(|e| e.t), self.cfg.encoder_timeout) {
                f |= Faults::ENCODER_STALE;
            }
            let hb = s.drivers[side];
            if Self::stale(now, hb.map(|d| d.t), self.cfg.heartbeat_timeout) {
                f |= Faults::HEARTBEAT_LOST;
            }
            if let Some(timeout) = self.profile.node_heartbeat_timeout()
                && Self::stale(now, s.heartbeats[side], timeout)
            {
                // A CANopen node's own heartbeat (cia402) is consumed too.
                f |= Faults::HEARTBEAT_LOST;
            }
            if let Some(d) = hb {
                // A rejected setpoint is reported, not a fault: the driver
                // kept the previous one and its watchdog still runs.
                let benign = match self.profile.kind() {
                    ProfileKind::Phonotaxis => u32::from(status_flags::SETPOINT_REJECTED),
                    ProfileKind::Odrive | ProfileKind::Cia402 => 0,
                };
                if matches!(d.value.state, DriverState::Fault | DriverState::Init)
                    || d.value.errors & !benign != 0
                {
                    f |= Faults::DRIVER_ERROR;
                }
            }
        }
        match s.bus {
            BusState::BusOff => f |= Faults::CAN_BUS_OFF,
            BusState::ErrorPassive => f |= Faults::CAN_ERROR_PASSIVE,
            BusState::ErrorActive | BusState::ErrorWarning => {}
        }
        if s.link_down {
            f |= Faults::CAN_DOWN;
        }
        if s.boot_failure.is_some() {
            f |= Faults::DRIVER_ERROR;
        }
        if self.tx_fail_streak >= TX_FAILURES_BEFORE_FAULT {
            f |= Faults::CAN_TX;
        }
        f | self.arming.faults(s)
    }

    fn inputs(&self, now: Time, s: &SensorSnapshot, est: Option<&Estimate>) -> PilotInputs {
        let mut inputs = PilotInputs {
            sound: SoundInput::none(),
            ..PilotInputs::default()
        };
        inputs.sound = match est {
            Some(e) => SoundInput {
                bearing_rad: e.bearing_rad,
                distance_m: e.distance_m,
                valid: e.valid,
                age_s: age(now, e.t),
            },
            None => SoundInput::none(),
        };
        let n = self.cfg.params.real_ir.min(MAX_IR_SENSORS);
        for ((slot, age_s), r) in inputs
            .ir
            .iter_mut()
            .zip(inputs.ir_age_s.iter_mut())
            .zip(&s.ir)
            .take(n)
        {
            *slot = match r {
                Some(r) if now.saturating_since(r.t) <= self.cfg.ir_timeout => {
                    *age_s = age(now, r.t);
                    to_controller_ir(r.value)
                }
                _ => controller::IrMeasurement::missing(),
            };
        }
        // Odometry for the pilot's improvements: both wheels, both fresh.
        let fresh = |side: usize| {
            s.encoders[side]
                .filter(|e| now.saturating_since(e.t) <= self.cfg.encoder_timeout)
                .map(|e| e.value.position_rad)
        };
        inputs.wheel_angles_rad = match (fresh(0), fresh(1)) {
            (Some(l), Some(r)) => Some([l, r]),
            _ => None,
        };
        inputs
    }

    fn dt_s(&self, now: Time) -> f64 {
        let period = self.cfg.period.as_secs_f64();
        match self.last_tick {
            // Whole periods since the last tick: a late tick still advances
            // the model by the time that really passed.
            Some(last) => ((now.secs_since(last) / period).round().max(1.0)) * period,
            None => period,
        }
    }

    fn apply(&mut self, cmd: OperatorCommand, active: Faults) -> Result<RunState, Refused> {
        let r = self.machine.command(cmd, active);
        match (cmd, r) {
            (OperatorCommand::Start, Err(_)) => self.arming.start_refused(active),
            (OperatorCommand::EStop, _) => self.arming.estop_commanded(),
            _ => {}
        }
        r
    }

    /// The controller's mode follows the run state: the one place where a
    /// tick arms, stops or zeroes the pilot (besides a fault found while
    /// stepping it, [`Self::fault`]). The pilot is armed only when its
    /// output can reach the wheels, so a start that waits for the drivers
    /// starts from rest.
    fn follow(&mut self, drive: WheelAction, gate: Option<Gate>) {
        use controller::ControllerMode::Disarmed;
        match (drive, gate) {
            // A start, an autostart, or a start during the stop ramp (which
            // resumes from the current motion); a no-op while running.
            (WheelAction::Run, Some(Gate::Open)) => self.pilot.arm(),
            (WheelAction::Ramp, Some(Gate::Open)) => self.pilot.command_stop(),
            (WheelAction::Ramp, Some(Gate::Unconfirmed)) => {
                // A stop before the drivers confirmed: nothing to ramp down.
                self.pilot.estop();
                self.machine.ramp_done();
            }
            (WheelAction::Zero, _) if self.pilot.mode() != Disarmed => self.pilot.estop(),
            (WheelAction::EStop, _) => self.pilot.estop(),
            _ => {}
        }
    }

    /// Encodes this tick's setpoint `(mode, left, right)`, with the explicit
    /// arm and disarm commands a profile needs on the edges, and returns
    /// what went on the wire: a setpoint the wire cannot carry is a fault,
    /// and zero goes out instead.
    fn encode(
        &mut self,
        (mode, left, right): (WireMode, f64, f64),
        active: &mut Faults,
        frames: &mut FrameBatch,
    ) -> (WireMode, f64, f64) {
        if mode == WireMode::Velocity
            && self.mode_sent != WireMode::Velocity
            && !self.profile.confirms_arming()
        {
            frames.append(&self.profile.encode_transition(Transition::Arm));
        }
        let sent = match self.profile.encode_setpoint(left, right, mode) {
            Ok(batch) => {
                frames.append(&batch);
                (mode, left, right)
            }
            Err(_) => {
                // Not representable on the wire: a fault, and zero instead.
                self.fault(Faults::NON_FINITE, active);
                let zero = self
                    .profile
                    .encode_setpoint(0.0, 0.0, WireMode::Disarmed)
                    .unwrap_or_default();
                frames.append(&zero);
                (WireMode::Disarmed, 0.0, 0.0)
            }
        };
        if self.mode_sent == WireMode::Velocity && sent.0 != WireMode::Velocity {
            frames.append(&self.profile.encode_transition(Transition::Disarm));
        }
        self.mode_sent = sent.0;
        sent
    }

    /// A cause found during this tick: active now, reported to the machine,
    /// and the pilot zeroed.
    fn fault(&mut self, cause: Faults, active: &mut Faults) {
        self.report(cause, active);
        self.pilot.estop();
    }

    /// Marks `cause` active and reports it to the run state; the caller
    /// decides what the wheels get.
    fn report(&mut self, cause: Faults, active: &mut Faults) {
        *active |= cause;
        self.machine.report(cause);
    }

    /// Runs one tick.
    pub fn tick(&mut self, input: TickIn<'_>) -> TickOut {
        let TickIn {
            now,
            sensors: s,
            estimate,
            command,
            tx_failed,
            extra_faults,
        } = input;
        self.ticks += 1;
        if tx_failed {
            self.tx_fail_streak = self.tx_fail_streak.saturating_add(1);
        } else {
            self.tx_fail_streak = 0;
        }
        let mut active = self.active_faults(now, s) | extra_faults;
        let reply = command.map(|c| self.apply(c, active));
        let dt_s = self.dt_s(now);
        self.last_tick = Some(now);
        // What the pilot hears: the newest hop unless it was gated for its
        // direction only (`sound_hold`); the status reports the newest.
        let heard = self.hold.select(estimate);
        let mut inputs = self.inputs(now, s, heard.as_ref());
        inputs.new_hop_coherence = self.hold.new_hop(heard.as_ref());

        let at_rest = self.pilot.mode() == controller::ControllerMode::Disarmed;
        let drive = self.machine.tick(active, at_rest);
        let mut frames = FrameBatch::default();
        let gate = self.gate(drive, now, s, &mut frames);
        self.follow(drive, gate);
        let (wanted, out) = self.wheels(drive, gate, &inputs, dt_s, s, &mut active);
        let sent = self.encode(wanted, &mut active, &mut frames);
        let decided = Decided {
            inputs: &inputs,
            out,
            active,
            sent,
        };
        let status = self.status(now, s, estimate, decided);
        TickOut {
            frames,
            status,
            reply,
        }
    }

    /// The drivers' side of this tick's action: their observed state, the
    /// release and estop-latch frames, and whether the wheels may move
    /// (`None`: the action does not move them).
    fn gate(
        &mut self,
        drive: WheelAction,
        now: Time,
        s: &SensorSnapshot,
        frames: &mut FrameBatch,
    ) -> Option<Gate> {
        let moving = matches!(drive, WheelAction::Run | WheelAction::Ramp);
        self.profile.observe_drivers(
            s.drivers.map(|d| d.map(|d| d.value)),
            moving && self.mode_sent != WireMode::Estop,
        );
        if !moving {
            self.arming.release(&self.profile, frames);
        }
        if drive != WheelAction::EStop {
            self.arming.estop_over();
        }
        self.arming
            .take_clear(&self.profile, drive == WheelAction::EStop, frames);
        moving.then(|| {
            if self.mode_sent == WireMode::Estop {
                Gate::LeaveEstop
            } else if self.arming.may_move(now, s, &self.profile, frames) {
                Gate::Open
            } else {
                Gate::Unconfirmed
            }
        })
    }

    /// What the wheels get, before the encoder's checks: the pilot's step
    /// through an open gate (zero after a fault or at the end of the stop
    /// ramp), the drivers' estop for an estop action (unless the operator
    /// cleared their latch), zero otherwise. Also the pilot's output, if it
    /// stepped.
    fn wheels(
        &mut self,
        drive: WheelAction,
        gate: Option<Gate>,
        inputs: &PilotInputs,
        dt_s: f64,
        s: &SensorSnapshot,
        active: &mut Faults,
    ) -> ((WireMode, f64, f64), Option<Output>) {
        let zero = (WireMode::Disarmed, 0.0, 0.0);
        match (drive, gate) {
            (_, Some(Gate::Open)) => {
                let o = self.pilot.step(inputs, dt_s);
                let wanted = if o.fault.is_some() {
                    self.fault(Faults::NON_FINITE, active);
                    zero
                } else if self.pilot.mode() == controller::ControllerMode::Disarmed {
                    // The stop ramp reached zero in this step.
                    self.machine.ramp_done();
                    zero
                } else {
                    (WireMode::Velocity, o.wheel_left_radps, o.wheel_right_radps)
                };
                (wanted, Some(o))
            }
            (_, Some(Gate::Unconfirmed)) => {
                // Zero while the drivers have not confirmed; a refusal they
                // reported is a fault.
                let refused = self.arming.faults(s);
                if !refused.is_empty() {
                    self.report(refused, active);
                }
                (zero, None)
            }
            // Estop, unless the operator cleared the drivers' estop latch:
            // then do not set it again; they stay idle until a start.
            (WheelAction::EStop, _) if !self.arming.estop_cleared() => {
                ((WireMode::Estop, 0.0, 0.0), None)
            }
            // Zero, disarmed; or one disarmed frame to leave the drivers'
            // estop latch before moving again.
            _ => (zero, None),
        }
    }

    /// The tick's status, for the socket and the recorder.
    fn status(
        &self,
        now: Time,
        s: &SensorSnapshot,
        estimate: Option<&Estimate>,
        decided: Decided<'_>,
    ) -> ControlStatus {
        let Decided {
            inputs,
            out,
            active,
            sent: (mode, left, right),
        } = decided;
        let measured = |i: usize| s.encoders[i].map(|e| e.value.velocity_radps);
        let pilot = self.pilot.status();
        ControlStatus {
            t: now,
            tick: self.ticks,
            state: self.machine.state(),
            latched: self.machine.latched(),
            active,
            autostart_pending: self.machine.autostart_pending(),
            desired_radps: [left, right],
            measured_radps: [measured(0), measured(1)],
            v_mps: out.map_or(0.0, |o| o.v_mps),
            yaw_rate_radps: out.map_or(0.0, |o| o.yaw_rate_radps),
            sound: inputs.sound,
            estimate: estimate.copied(),
            ir_age_s: s.oldest_ir(self.cfg.params.real_ir).map(|t| age(now, t)),
            encoder_age_s: [0, 1].map(|i| s.encoders[i].map(|e| age(now, e.t))),
            heartbeat_age_s: [0, 1].map(|i| s.drivers[i].map(|d| age(now, d.t))),
            bus: s.bus,
            controller_fault: out.and_then(|o| o.fault),
            sound_weights: out.map_or([0.0; 2], |o| [o.bearing_weight, o.range_weight]),
            limited: out.is_some_and(|o| o.limited),
            safety: pilot.safety,
            source: pilot.source,
            mode_sent: mode,
            can_rejected: s.frames_rejected,
            can_ignored: s.frames_ignored,
            last_rejection: s.last_rejection,
            emcy: s.emcy,
            boot_failure: s.boot_failure,
        }
    }
}

/// What one tick decided, for its status.
#[derive(Clone, Copy)]
struct Decided<'a> {
    /// What the pilot was given.
    inputs: &'a PilotInputs,
    /// What the pilot answered (`None`: it was not stepped).
    out: Option<Output>,
    /// The faults active after the tick.
    active: Faults,
    /// The wire mode and the wheel setpoints sent, rad/s (left, right).
    sent: (WireMode, f64, f64),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::daemon::logic::sensors::SensorHub;
    use crate::protocol::can::{CanConfig, DeviceCodec, DriverCommand, DriverStatus, WheelSide};

    const MS: u64 = 1_000_000;

    /// Plays the devices: fresh encoder, status and infrared frames.
    struct Bench {
        core: ControlCore,
        hub: SensorHub,
        dev: DeviceCodec,
        now: Time,
        counter: u8,
    }

    fn est(t: Time, bearing_rad: f64, distance_m: f64) -> Estimate {
        Estimate {
            t,
            itd_s: 0.0,
            bearing_rad,
            level_db: -40.0,
            distance_m: Some(distance_m),
            confidence: 0.9,
            coherence: 0.9,
            direct_fraction: 1.0,
            valid: true,
            invalid_reason: None,
        }
    }

    impl Bench {
        fn new(autostart: bool) -> Bench {
            // The paper's pilot (governor on): its wheels answer one bearing
            // at once, which these state-machine tests read. The improved
            // pilot first turns to check front/back; pilot::tests and the
            // simulator test it.
            let c = Config {
                pilot: crate::pilot::PilotConfig::paper(),
                ..Config::default()
            };
            let can = CanConfig::default();
            Bench {
                core: ControlCore::new(
                    CoreConfig::from_config(&c).unwrap(),
                    CanProfile::from_config(&can).unwrap(),
                    autostart,
                ),
                hub: SensorHub::new(CanProfile::from_config(&can).unwrap()),
                dev: DeviceCodec::from_config(&can).unwrap(),
                now: Time::ZERO,
                counter: 0,
            }
        }

        /// Feeds one round of device frames; `ir` for every sensor.
        fn feed(&mut self, ir: WireIrReading, driver: DriverState) {
            self.feed_flags(ir, driver, 0);
        }

        /// [`Self::feed`] with the drivers reporting `errors`.
        fn feed_flags(&mut self, ir: WireIrReading, driver: DriverState, errors: u32) {
            self.counter = self.counter.wrapping_add(1);
            let t = self.now;
            for side in WheelSide::BOTH {
                let f = self
                    .dev
                    .encode_encoder(side, 0.0, 0.0, self.counter)
                    .unwrap();
                self.hub.on_frame(&f, t);
                let st = DriverStatus {
                    state: driver,
                    errors,
                    supply_v: Some(24.0),
                    temperature_c: Some(30.0),
                    counter: Some(self.counter),
                    last_setpoint_counter: None,
                    cia402_state: None,
                };
                let f = self.dev.encode_status(side, &st).unwrap();
                self.hub.on_frame(&f, t);
            }
            let f = self.dev.encode_ir(0, &[ir; 4], self.counter).unwrap();
            self.hub.on_frame(&f, t);
        }

        fn tick(&mut self, cmd: Option<OperatorCommand>, e: Option<&Estimate>) -> TickOut {
            let snap = *self.hub.snapshot();
            let out = self.core.tick(TickIn {
                now: self.now,
                sensors: &snap,
                estimate: e,
                command: cmd,
                tx_failed: false,
                extra_faults: Faults::NONE,
            });
            self.now = self.now + Duration::from_millis(5);
            out
        }

        fn setpoint(&self, out: &TickOut) -> (WireMode, f64, f64) {
            let frames = out.frames.as_slice();
            assert_eq!(frames.len(), 1, "one setpoint frame per tick");
            match self.dev.decode_command(&frames[0]).unwrap().unwrap() {
                DriverCommand::Setpoint {
                    mode,
                    left_radps,
                    right_radps,
                    ..
                } => (mode, left_radps, right_radps),
                other => panic!("not a setpoint: {other:?}"),
            }
        }
    }

    #[test]
    fn starts_disarmed_sending_zero_and_refuses_start_without_feedback() {
        let mut b = Bench::new(false);
        let out = b.tick(None, None);
        assert_eq!(b.setpoint(&out), (WireMode::Disarmed, 0.0, 0.0));
        // Nothing heard from the devices for longer than the timeouts.
        b.now = Time::from_nanos(500 * MS);
        let out = b.tick(Some(OperatorCommand::Start), None);
        let err = out.reply.unwrap().unwrap_err();
        assert!(err.to_string().contains("heartbeat"), "{err}");
        assert_eq!(out.status.state, RunState::Disarmed);
        assert_eq!(b.setpoint(&out).0, WireMode::Disarmed);
    }

    #[test]
    fn a_rejected_setpoint_is_no_fault_but_other_driver_flags_are() {
        use crate::protocol::can::phonotaxis::status_flags as fl;
        let mut b = Bench::new(false);
        let rejected = u32::from(fl::SETPOINT_REJECTED);
        b.feed_flags(WireIrReading::NoTarget, DriverState::Disarmed, rejected);
        let out = b.tick(Some(OperatorCommand::Start), None);
        assert_eq!(out.reply, Some(Ok(RunState::Running)));
        let hot = u32::from(fl::OVERTEMPERATURE) | rejected;
        b.feed_flags(WireIrReading::NoTarget, DriverState::Running, hot);
        let out = b.tick(None, None);
        assert_eq!(out.status.state, RunState::Fault);
        assert_eq!(b.setpoint(&out).1, 0.0);
    }

    #[test]
    fn a_new_port_gets_the_disarmed_edge_before_motion() {
        // Regression: with autostart the first frame on a fresh port was a
        // velocity frame, and drivers that arm on the edge only never moved.
        let mut b = Bench::new(true);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let e = est(b.now, 0.3, 2.0);
        let out = b.tick(None, Some(&e));
        assert_eq!(b.setpoint(&out).0, WireMode::Velocity);
        b.core.port_replaced();
        b.feed(WireIrReading::NoTarget, DriverState::Running);
        let out = b.tick(None, Some(&e));
        assert_eq!(b.setpoint(&out), (WireMode::Disarmed, 0.0, 0.0));
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let out = b.tick(None, Some(&e));
        assert_eq!(b.setpoint(&out).0, WireMode::Velocity);
        assert_eq!(out.status.state, RunState::Running);
    }

    #[test]
    fn source_on_the_left_turns_left_once_started() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let out = b.tick(Some(OperatorCommand::Start), None);
        assert_eq!(out.reply, Some(Ok(RunState::Running)));
        let mut last = (WireMode::Disarmed, 0.0, 0.0);
        for _ in 0..100 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.5, 2.0);
            let out = b.tick(None, Some(&e));
            assert!(out.status.active.is_empty(), "{}", out.status.active);
            last = b.setpoint(&out);
        }
        let (mode, l, r) = last;
        assert_eq!(mode, WireMode::Velocity);
        assert!(r > l, "right wheel faster turns left: l={l} r={r}");
        assert!(l + r > 0.0, "approaches a source 2 m away");
    }

    #[test]
    fn hops_gated_for_their_direction_do_not_erase_the_valid_ones() {
        // Two of every three hops gated as incoherent, with a wrong
        // bearing: the pilot steers by the valid ones between them, as if
        // every hop were valid.
        let run = |gated: bool| {
            let mut b = Bench::new(false);
            b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
            b.tick(Some(OperatorCommand::Start), None);
            let mut last = (WireMode::Disarmed, 0.0, 0.0);
            for k in 0..100 {
                b.feed(WireIrReading::NoTarget, DriverState::Running);
                let mut e = est(b.now, 0.5, 2.0);
                if gated && k % 3 != 0 {
                    e.bearing_rad = -1.0;
                    e.valid = false;
                    e.invalid_reason = Some(crate::localize::InvalidReason::Incoherent);
                }
                let out = b.tick(None, Some(&e));
                last = b.setpoint(&out);
            }
            last
        };
        let (_, l0, r0) = run(false);
        let (mode, l, r) = run(true);
        assert_eq!(mode, WireMode::Velocity);
        assert!(
            r - l > 0.8 * (r0 - l0),
            "turn {} against {}",
            r - l,
            r0 - l0
        );
        assert!(
            l + r > 0.8 * (l0 + r0),
            "approach {} against {}",
            l + r,
            l0 + r0
        );
    }

    #[test]
    fn the_source_estimator_takes_each_valid_hop_once() {
        // A hop every 4 ticks (its timestamp fixed while it is repeated),
        // every third one gated: the estimator counts the distinct valid
        // hops, not the ticks that repeat or hold them.
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        let mut valid_hops = 0;
        let mut e = est(b.now, 0.5, 2.0);
        let mut last = None;
        for k in 0..200 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            if k % 4 == 0 {
                let hop = k / 4;
                e = est(b.now, 0.5, 2.0);
                if hop % 3 == 2 {
                    e.valid = false;
                    e.invalid_reason = Some(crate::localize::InvalidReason::Incoherent);
                } else {
                    valid_hops += 1;
                }
            }
            last = b.tick(None, Some(&e)).status.source;
        }
        let v = last.expect("an estimate after 34 valid hops");
        assert_eq!(valid_hops, 34);
        assert_eq!(v.hops, valid_hops);
        // Heard from one pose at 0.5 rad: the estimate lies on that ray or
        // on its mirror behind (one pose cannot tell them apart).
        assert!((v.bearing_rad.sin() - 0.5f64.sin()).abs() < 0.05, "{v:?}");
        assert!((0.3..0.7).contains(&v.front_probability), "{v:?}");
    }

    #[test]
    fn stale_infrared_zeroes_within_one_tick_and_latches_until_start() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        for _ in 0..50 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 2.0);
            b.tick(None, Some(&e));
        }
        // Infrared stops; encoders and heartbeats continue.
        let timeout = b.core.config().ir_timeout;
        let ir_last = b.now;
        let mut faulted_at = None;
        for k in 0..200u8 {
            let t = b.now;
            for side in WheelSide::BOTH {
                // A live node: its alive counter advances.
                let f = b.dev.encode_encoder(side, 0.0, 0.0, k).unwrap();
                b.hub.on_frame(&f, t);
                let st = DriverStatus {
                    state: DriverState::Running,
                    errors: 0,
                    supply_v: None,
                    temperature_c: None,
                    counter: Some(k),
                    last_setpoint_counter: None,
                    cia402_state: None,
                };
                b.hub.on_frame(&b.dev.encode_status(side, &st).unwrap(), t);
            }
            let e = est(t, 0.0, 2.0);
            let out = b.tick(None, Some(&e));
            let (mode, l, r) = b.setpoint(&out);
            if out.status.state == RunState::Fault {
                assert_eq!((mode, l, r), (WireMode::Disarmed, 0.0, 0.0));
                assert!(out.status.latched.contains(Faults::IR_STALE));
                faulted_at.get_or_insert(t);
            } else {
                assert!(t.saturating_since(ir_last) <= timeout);
            }
        }
        let at = faulted_at.expect("faulted");
        // Within one tick of the timeout.
        assert!(at.saturating_since(ir_last) <= timeout + b.core.config().period);
        // The cause is gone: start recovers.
        b.feed(WireIrReading::NoTarget, DriverState::Running);
        let out = b.tick(Some(OperatorCommand::Start), None);
        assert_eq!(out.reply, Some(Ok(RunState::Running)));
    }

    #[test]
    fn nan_in_the_sound_estimate_is_a_fault_with_zero_output() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        b.feed(WireIrReading::NoTarget, DriverState::Running);
        let e = est(b.now, f64::NAN, 2.0);
        let out = b.tick(None, Some(&e));
        assert_eq!(out.status.state, RunState::Fault);
        assert!(out.status.latched.contains(Faults::NON_FINITE));
        assert_eq!(b.setpoint(&out), (WireMode::Disarmed, 0.0, 0.0));
    }

    #[test]
    fn estop_is_immediate_and_a_restart_sends_the_disarm_edge_first() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        for _ in 0..40 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 2.0);
            b.tick(None, Some(&e));
        }
        b.feed(WireIrReading::NoTarget, DriverState::Running);
        let out = b.tick(Some(OperatorCommand::EStop), None);
        assert_eq!(b.setpoint(&out), (WireMode::Estop, 0.0, 0.0));
        b.feed(WireIrReading::NoTarget, DriverState::Estop);
        let out = b.tick(Some(OperatorCommand::Start), None);
        assert_eq!(out.reply, Some(Ok(RunState::Running)));
        assert_eq!(
            b.setpoint(&out).0,
            WireMode::Disarmed,
            "edge for the drivers' latch"
        );
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let e = est(b.now, 0.0, 2.0);
        let out = b.tick(None, Some(&e));
        assert_eq!(b.setpoint(&out).0, WireMode::Velocity);
    }

    #[test]
    fn stop_ramps_down_within_the_deceleration_limit_then_disarms() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        let mut speed = 0.0;
        for _ in 0..400 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 3.0);
            let out = b.tick(None, Some(&e));
            speed = b.setpoint(&out).1;
        }
        assert!(speed > 0.5, "cruising: {speed}");
        let decel = b.core.config().params.controller.ctl.stop_decel_radps2;
        let dt = b.core.config().period.as_secs_f64();
        let mut cmd = Some(OperatorCommand::Stop);
        let mut prev = speed;
        let mut ticks = 0;
        loop {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 3.0);
            let out = b.tick(cmd.take(), Some(&e));
            let (mode, l, _) = b.setpoint(&out);
            assert!(
                prev - l <= decel * dt + 2e-3,
                "decelerates within the limit"
            );
            prev = l;
            ticks += 1;
            if out.status.state == RunState::Disarmed {
                assert_eq!((mode, l), (WireMode::Disarmed, 0.0));
                break;
            }
            assert!(ticks < 10_000, "never stopped");
        }
        assert!(
            f64::from(ticks) * dt >= speed / decel - 2.0 * dt,
            "not faster than the limit"
        );
    }

    #[test]
    fn the_controller_mode_follows_the_run_state_and_a_start_in_the_ramp_resumes() {
        use crate::controller::ControllerMode;
        fn follows(b: &Bench, out: &TickOut) {
            let want = match out.status.state {
                RunState::Running => ControllerMode::Running,
                RunState::Stopping => ControllerMode::Stopping,
                RunState::Disarmed | RunState::Fault | RunState::EStop => ControllerMode::Disarmed,
            };
            assert_eq!(b.core.pilot().mode(), want, "{:?}", out.status.state);
        }
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let out = b.tick(Some(OperatorCommand::Start), None);
        follows(&b, &out);
        let mut speed = 0.0;
        for _ in 0..400 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 3.0);
            let out = b.tick(None, Some(&e));
            follows(&b, &out);
            speed = b.setpoint(&out).1;
        }
        assert!(speed > 0.5, "cruising: {speed}");
        let mut cmd = Some(OperatorCommand::Stop);
        let mut l = speed;
        for _ in 0..20 {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let e = est(b.now, 0.0, 3.0);
            let out = b.tick(cmd.take(), Some(&e));
            assert_eq!(out.status.state, RunState::Stopping);
            follows(&b, &out);
            l = b.setpoint(&out).1;
        }
        assert!(l < speed, "ramping down: {l} from {speed}");
        // A start during the ramp resumes from the current motion.
        b.feed(WireIrReading::NoTarget, DriverState::Running);
        let e = est(b.now, 0.0, 3.0);
        let out = b.tick(Some(OperatorCommand::Start), Some(&e));
        assert_eq!(out.status.state, RunState::Running);
        follows(&b, &out);
        let (mode, resumed, _) = b.setpoint(&out);
        assert_eq!(mode, WireMode::Velocity);
        assert!((resumed - l).abs() < 0.1, "resumed at {resumed} from {l}");
        let out = b.tick(Some(OperatorCommand::EStop), Some(&e));
        assert_eq!(out.status.state, RunState::EStop);
        follows(&b, &out);
    }

    #[test]
    fn autostart_arms_once_feedback_is_there() {
        let mut b = Bench::new(true);
        let out = b.tick(None, None);
        assert_eq!(out.status.state, RunState::Disarmed);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        let e = est(b.now, 0.0, 2.0);
        let out = b.tick(None, Some(&e));
        assert_eq!(out.status.state, RunState::Running);
        assert_eq!(b.setpoint(&out).0, WireMode::Velocity);
    }

    #[test]
    fn failing_sends_become_a_fault() {
        let mut b = Bench::new(false);
        b.feed(WireIrReading::NoTarget, DriverState::Disarmed);
        b.tick(Some(OperatorCommand::Start), None);
        let mut state = RunState::Running;
        for _ in 0..TX_FAILURES_BEFORE_FAULT {
            b.feed(WireIrReading::NoTarget, DriverState::Running);
            let snap = *b.hub.snapshot();
            let out = b.core.tick(TickIn {
                now: b.now,
                sensors: &snap,
                estimate: None,
                command: None,
                tx_failed: true,
                extra_faults: Faults::NONE,
            });
            state = out.status.state;
        }
        assert_eq!(state, RunState::Fault);
    }
}
