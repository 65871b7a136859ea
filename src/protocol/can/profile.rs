//! The daemon's side of the bus: [`CanProfile`] turns wheel setpoints into
//! frames and frames into sensor values, for whichever profile `[can]`
//! selects.
//!
//! Algorithm: the profile is resolved once from the validated config (ids,
//! node ids, signs, ratios); each call then is a `match` on the identifier
//! and a fixed-layout encode/decode in [`super::phonotaxis`] or
//! [`super::odrive`]. The `phonotaxis` setpoint's alive counter lives here and
//! advances by one per frame built, so a frame is never built twice with the
//! same counter.
//!
//! Invariants:
//! - No allocation, no clock, no I/O on any per-frame method.
//! - `encode_setpoint` with `WireMode::Disarmed` or `WireMode::Estop` never fails:
//!   it is the fallback when a velocity cannot be encoded.
//! - `decode_inbound` returns `Ok(None)` for every frame that is not ours
//!   (other identifiers, extended frames, ODrive remote requests) and an
//!   error for a malformed frame on one of our identifiers; it never panics.

use super::cia402::Cia402Config;
use super::cia402::boot::BootNode;
use super::cia402::host::{Cia402Host, HostInbound, HostWheel};
use super::cia402::units::WheelScale;
use super::config::{CanConfig, ProfileKind};
use super::errframe;
use super::error::{DecodeError, EncodeError, ProtocolError};
use super::filter::FilterList;
use super::frame::Frame;
use super::odrive as od;
use super::phonotaxis as pt;
use super::types::{
    DriverState, DriverStatus, EncoderFeedback, FrameBatch, Inbound, IrFrame, SetpointFrames,
    Transition, WheelSide, WireMode,
};
use super::wheels::Plan;

/// The host (daemon) codec of the configured profile.
#[derive(Debug, Clone)]
pub struct CanProfile {
    plan: Plan,
    counter: u8,
    cia: Option<Cia402Host>,
    heartbeat_timeout: Option<std::time::Duration>,
    boot: Option<(Cia402Config, [u8; 2], u16)>,
}

impl CanProfile {
    /// Builds the codec from a `[can]` section, validating it first.
    pub fn from_config(c: &CanConfig) -> Result<CanProfile, ProtocolError> {
        let plan = Plan::new(c)?;
        let cia = (c.profile == ProfileKind::Cia402).then(|| {
            let k = &c.cia402;
            let wheel = |w: super::config::WheelParams| HostWheel {
                node: w.node_id,
                scale: WheelScale::new(
                    k.velocity_unit,
                    k.velocity_per_unit,
                    c.encoder_counts_per_rev,
                    w.gear_ratio,
                    w.invert,
                ),
            };
            let sync = k.mode == super::cia402::config::MODE_CYCLIC_SYNC_VELOCITY;
            Cia402Host::new([wheel(c.left.params()), wheel(c.right.params())], sync)
        });
        Ok(CanProfile {
            plan,
            counter: 0,
            cia,
            heartbeat_timeout: (c.profile == ProfileKind::Cia402)
                .then(|| std::time::Duration::from_secs_f64(c.cia402.heartbeat_timeout_s)),
            boot: (c.profile == ProfileKind::Cia402).then(|| {
                // Validated: at most 65 535 ms.
                let rpdo_ms = (c.setpoint_timeout_s * 1000.0).round() as u16;
                (c.cia402.clone(), [c.left.node_id, c.right.node_id], rpdo_ms)
            }),
        })
    }

    /// How old a wheel node's own heartbeat may be (`cia402`: `[can.cia402]
    /// heartbeat_timeout_s`); `None` in the profiles whose status frame is
    /// the heartbeat.
    pub(crate) fn node_heartbeat_timeout(&self) -> Option<std::time::Duration> {
        self.heartbeat_timeout
    }

    /// Fresh boot machines of the two nodes, `[left, right]` (`cia402`
    /// only: its drives are booted and configured over the bus before the
    /// first setpoint).
    pub fn boot_nodes(&self) -> Option<[BootNode; 2]> {
        self.boot
            .as_ref()
            .map(|(c, nodes, ms)| nodes.map(|n| BootNode::new(n, c, *ms)))
    }

    /// The CiA 402 host codec (`cia402` profile only).
    pub fn cia402(&self) -> Option<&Cia402Host> {
        self.cia.as_ref()
    }

    /// Once per control tick, before the setpoint: the drivers' last
    /// reported states and whether the daemon wants them enabled (it arms
    /// or drives). Only the `cia402` profile needs it (its controlword
    /// walks the CiA 402 state machine); a no-op otherwise.
    pub fn observe_drivers(&mut self, states: [Option<DriverStatus>; 2], enable: bool) {
        if let Some(c) = &mut self.cia {
            c.observe(states, enable);
        }
    }

    /// The profile on the wire.
    pub(crate) fn kind(&self) -> ProfileKind {
        self.plan.kind
    }

    /// Whether the drivers need explicit commands to arm, whose success only
    /// their heartbeat confirms (`odrive`), rather than the setpoint's mode
    /// field (`phonotaxis`).
    pub(crate) fn confirms_arming(&self) -> bool {
        matches!(self.plan.kind, ProfileKind::Odrive | ProfileKind::Cia402)
    }

    /// The drivers' status period (`[can] status_rate_hz`; `cia402`: the
    /// heartbeat producer time, the pace at which a drive is expected to
    /// change state).
    pub(crate) fn status_period(&self) -> std::time::Duration {
        self.plan.status_period
    }

    /// The alive counter the next `phonotaxis` setpoint will carry.
    pub fn next_counter(&self) -> u8 {
        self.counter
    }

    /// The frames of one setpoint, wheel angular velocities in rad/s (wheel
    /// frame, positive forward). In `Disarmed` and `Estop` the velocities are
    /// ignored and zero (`phonotaxis`) or `Set_Input_Vel 0` / `Estop`
    /// (`odrive`) is sent; those modes never fail. In `Velocity` a NaN or a
    /// value the wire cannot carry is an error and nothing is produced.
    pub fn encode_setpoint(
        &mut self,
        left_radps: f64,
        right_radps: f64,
        mode: WireMode,
    ) -> Result<SetpointFrames, EncodeError> {
        let mut out = FrameBatch::default();
        let [wl, wr] = self.plan.wheels;
        match self.plan.kind {
            ProfileKind::Phonotaxis => {
                let msg = pt::SetpointMsg {
                    mode,
                    left_radps: wl.sign * left_radps,
                    right_radps: wr.sign * right_radps,
                    counter: self.counter,
                };
                out.push(pt::encode_setpoint(self.plan.setpoint_id, &msg)?);
                self.counter = self.counter.wrapping_add(1);
            }
            ProfileKind::Odrive => match mode {
                WireMode::Velocity => {
                    let l = wl.turns_of_wheel(left_radps, "left_radps")?;
                    let r = wr.turns_of_wheel(right_radps, "right_radps")?;
                    for (w, t) in [(wl, l), (wr, r)] {
                        let m = od::InputVelMsg {
                            vel_turns_s: t,
                            torque_ff_nm: 0.0,
                        };
                        out.push(od::encode_input_vel(w.node, &m)?);
                    }
                }
                WireMode::Disarmed => {
                    for w in [wl, wr] {
                        let m = od::InputVelMsg {
                            vel_turns_s: 0.0,
                            torque_ff_nm: 0.0,
                        };
                        out.push(od::encode_input_vel(w.node, &m)?);
                    }
                }
                WireMode::Estop => {
                    for w in [wl, wr] {
                        out.push(od::encode_estop(w.node));
                    }
                }
            },
            ProfileKind::Cia402 => {
                if let Some(c) = &mut self.cia {
                    let moving = mode == WireMode::Velocity;
                    let r = c.encode_setpoint(
                        [left_radps, right_radps],
                        moving,
                        mode == WireMode::Estop,
                        &mut out,
                    );
                    if r.is_err() {
                        return Err(EncodeError::OutOfRange {
                            field: "target velocity",
                        });
                    }
                }
            }
        }
        Ok(out)
    }

    /// The explicit commands a state change needs, in send order. Empty in
    /// the `phonotaxis` profile (the mode field carries it; its drivers
    /// clear their faults on a disarmed frame). `odrive`: `Arm` =
    /// Set_Controller_Mode (velocity, passthrough), Set_Axis_State (closed
    /// loop) per wheel; `RetryArm` = Set_Axis_State (closed loop) per wheel;
    /// `Disarm` = Set_Axis_State (idle) per wheel; `ClearErrors` =
    /// Clear_Errors per wheel (the axes stay idle).
    pub fn encode_transition(&self, t: Transition) -> FrameBatch {
        let mut out = FrameBatch::default();
        if let (Some(c), Transition::ClearErrors) = (&self.cia, t) {
            c.encode_fault_reset(&mut out);
        }
        if self.plan.kind == ProfileKind::Odrive {
            for w in self.plan.wheels {
                match t {
                    Transition::ClearErrors => out.push(od::encode_clear_errors(w.node)),
                    Transition::RetryArm => {
                        out.push(od::encode_axis_state(w.node, od::AXIS_STATE_CLOSED_LOOP));
                    }
                    Transition::Arm => {
                        out.push(od::encode_controller_mode(
                            w.node,
                            od::CONTROL_MODE_VELOCITY,
                            od::INPUT_MODE_PASSTHROUGH,
                        ));
                        out.push(od::encode_axis_state(w.node, od::AXIS_STATE_CLOSED_LOOP));
                    }
                    Transition::Disarm => {
                        out.push(od::encode_axis_state(w.node, od::AXIS_STATE_IDLE));
                    }
                }
            }
        }
        out
    }

    /// Decodes a received frame. `Ok(None)`: not ours, ignore it.
    pub fn decode_inbound(&self, f: &Frame) -> Result<Option<Inbound>, DecodeError> {
        if let Some(e) = errframe::classify(f) {
            return Ok(Some(Inbound::BusError(e)));
        }
        let Some(id) = f.std_id() else {
            return Ok(None);
        };
        if let Some(k) = self.plan.ir_index(id) {
            return decode_ir(&self.plan, f, k).map(Some);
        }
        match self.plan.kind {
            ProfileKind::Phonotaxis => self.decode_phonotaxis(id, f),
            ProfileKind::Odrive => self.decode_odrive(id, f),
            ProfileKind::Cia402 => self.decode_cia402(f),
        }
    }

    fn decode_cia402(&self, f: &Frame) -> Result<Option<Inbound>, DecodeError> {
        let Some(c) = &self.cia else {
            return Ok(None);
        };
        match c.decode(f) {
            Ok(None) => Ok(None),
            Ok(Some(HostInbound::Encoder(side, feedback))) => {
                Ok(Some(Inbound::Encoder { side, feedback }))
            }
            Ok(Some(HostInbound::Status(side, status))) => {
                Ok(Some(Inbound::Status { side, status }))
            }
            Ok(Some(HostInbound::Emcy(side, e))) => Ok(Some(Inbound::Emcy {
                side,
                error_code: e.error_code,
                error_register: e.error_register,
                manufacturer: e.manufacturer,
            })),
            Ok(Some(HostInbound::Heartbeat(side))) => Ok(Some(Inbound::Heartbeat { side })),
            Ok(Some(HostInbound::Ignored)) => Ok(None),
            Err(e) => Err(DecodeError::Inconsistent {
                id: f.std_id().unwrap_or(0),
                what: e.static_reason(),
            }),
        }
    }

    fn decode_phonotaxis(&self, id: u16, f: &Frame) -> Result<Option<Inbound>, DecodeError> {
        for side in WheelSide::BOTH {
            let w = self.plan.wheel(side);
            if id == w.encoder_id {
                let m = pt::decode_encoder(f)?;
                let counts = w.wheel_counts(m.counts);
                let feedback = EncoderFeedback {
                    position_rad: f64::from(counts) * w.rad_per_count,
                    velocity_radps: w.sign * m.velocity_radps,
                    counts: Some(counts),
                    counter: Some(m.counter),
                };
                return Ok(Some(Inbound::Encoder { side, feedback }));
            }
            if id == w.status_id {
                let m = pt::decode_status(f)?;
                let status = DriverStatus {
                    state: m.state,
                    errors: m.errors.into(),
                    supply_v: m.supply_v,
                    temperature_c: m.temperature_c,
                    counter: Some(m.counter),
                    last_setpoint_counter: Some(m.last_setpoint_counter),
                    cia402_state: None,
                };
                return Ok(Some(Inbound::Status { side, status }));
            }
        }
        Ok(None)
    }

    fn decode_odrive(&self, id: u16, f: &Frame) -> Result<Option<Inbound>, DecodeError> {
        let Some((side, cmd, w)) = self.plan.odrive_target(id, f.is_remote()) else {
            return Ok(None);
        };
        match cmd {
            od::CMD_ENCODER_ESTIMATES => {
                let m = od::decode_encoder_estimates(f)?;
                let feedback = EncoderFeedback {
                    position_rad: w.wheel_of_turns(m.pos_turns),
                    velocity_radps: w.wheel_of_turns(m.vel_turns_s),
                    counts: None,
                    counter: None,
                };
                Ok(Some(Inbound::Encoder { side, feedback }))
            }
            od::CMD_HEARTBEAT => {
                let m = od::decode_heartbeat(f)?;
                let status = DriverStatus::state_only(odrive_state(&m), m.axis_error);
                Ok(Some(Inbound::Status { side, status }))
            }
            _ => Ok(None),
        }
    }

    /// Kernel receive filters (`CAN_RAW_FILTER`) that pass exactly the
    /// standard data frames this codec decodes. Error frames are enabled
    /// separately with [`super::errframe::RECOMMENDED_ERR_MASK`].
    pub fn receive_filters(&self) -> FilterList {
        let mut l = FilterList::default();
        for side in WheelSide::BOTH {
            let w = self.plan.wheel(side);
            match self.plan.kind {
                ProfileKind::Phonotaxis => {
                    l.push_exact(w.encoder_id);
                    l.push_exact(w.status_id);
                }
                ProfileKind::Odrive => {
                    l.push_exact(od::can_id(w.node, od::CMD_HEARTBEAT));
                    l.push_exact(od::can_id(w.node, od::CMD_ENCODER_ESTIMATES));
                }
                ProfileKind::Cia402 => {}
            }
        }
        if let Some(c) = &self.cia {
            for id in c.receive_ids() {
                l.push_exact(id);
            }
        }
        for k in 0..self.plan.ir_frames {
            l.push_exact(self.plan.ir_base_id + u16::from(k));
        }
        l
    }
}

/// ODrive heartbeat → common state: any axis error is a fault; closed loop
/// is running; idle is disarmed; everything else (start-up, calibration, a
/// state code of a newer firmware) is not ready.
fn odrive_state(m: &od::HeartbeatMsg) -> DriverState {
    if m.axis_error != 0 {
        DriverState::Fault
    } else {
        match u32::from(m.axis_state) {
            od::AXIS_STATE_CLOSED_LOOP => DriverState::Running,
            od::AXIS_STATE_IDLE => DriverState::Disarmed,
            _ => DriverState::Init,
        }
    }
}

pub(crate) fn decode_ir(plan: &Plan, f: &Frame, k: u8) -> Result<Inbound, DecodeError> {
    let m = pt::decode_ir(f)?;
    Ok(Inbound::Ir(IrFrame {
        frame_index: k,
        first_sensor: 4 * k,
        readings: m.readings,
        count: plan.ir_count_in(k),
        counter: m.counter,
    }))
}
