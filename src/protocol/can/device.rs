//! The hardware's side of the bus: [`DeviceCodec`] decodes what the daemon
//! sends to the drivers and encodes what the drivers and the infrared node
//! send back. `sim-node` uses it to play the hardware on vcan0; the tests use
//! it to check that both sides agree.
//!
//! Values are in the wheel frame, as in [`super::CanProfile`]: the direction
//! sign and gear ratio of the config are applied here too, so a value the
//! host encodes comes out of this codec unchanged (up to the wire's
//! resolution), whatever `invert` says.
//!
//! Invariants: no allocation, clock or I/O; alive counters are the caller's
//! (a simulator may repeat or skip them on purpose).

use super::config::{CanConfig, ProfileKind};
use super::error::{DecodeError, EncodeError, ProtocolError};
use super::filter::FilterList;
use super::frame::Frame;
use super::odrive as od;
use super::phonotaxis as pt;
use super::types::{DriverCommand, DriverState, DriverStatus, WheelSide, WireIrReading};
use super::wheels::Plan;

/// The device-side codec of the configured profile.
#[derive(Debug, Clone)]
pub struct DeviceCodec {
    plan: Plan,
}

impl DeviceCodec {
    /// Builds the codec from a `[can]` section, validating it first.
    pub fn from_config(c: &CanConfig) -> Result<DeviceCodec, ProtocolError> {
        Ok(DeviceCodec {
            plan: Plan::new(c)?,
        })
    }

    /// Decodes a frame addressed to the drivers. `Ok(None)`: not ours.
    pub fn decode_command(&self, f: &Frame) -> Result<Option<DriverCommand>, DecodeError> {
        let Some(id) = f.std_id() else {
            return Ok(None);
        };
        match self.plan.kind {
            ProfileKind::Phonotaxis => {
                if id != self.plan.setpoint_id {
                    return Ok(None);
                }
                let m = pt::decode_setpoint(f)?;
                let [wl, wr] = self.plan.wheels;
                Ok(Some(DriverCommand::Setpoint {
                    mode: m.mode,
                    left_radps: wl.sign * m.left_radps,
                    right_radps: wr.sign * m.right_radps,
                    counter: m.counter,
                }))
            }
            ProfileKind::Odrive => {
                let Some((side, cmd, w)) = self.plan.odrive_target(id, f.is_remote()) else {
                    return Ok(None);
                };
                Ok(Some(match cmd {
                    od::CMD_SET_INPUT_VEL => {
                        let m = od::decode_input_vel(f)?;
                        DriverCommand::WheelVelocity {
                            side,
                            radps: w.wheel_of_turns(m.vel_turns_s),
                            torque_ff_nm: m.torque_ff_nm,
                        }
                    }
                    od::CMD_SET_AXIS_STATE => DriverCommand::AxisState {
                        side,
                        requested: od::decode_axis_state(f)?,
                    },
                    od::CMD_SET_CONTROLLER_MODE => {
                        let (control_mode, input_mode) = od::decode_controller_mode(f)?;
                        DriverCommand::ControllerMode {
                            side,
                            control_mode,
                            input_mode,
                        }
                    }
                    od::CMD_CLEAR_ERRORS => {
                        od::decode_clear_errors(f)?;
                        DriverCommand::ClearErrors { side }
                    }
                    od::CMD_ESTOP => {
                        od::decode_estop(f)?;
                        DriverCommand::Estop { side }
                    }
                    _ => return Ok(None),
                }))
            }
            // A CiA 402 drive takes raw frames (NMT, SDO, PDO): the
            // emulated drive decodes them itself (`simnode::cia402`).
            ProfileKind::Cia402 => Ok(None),
        }
    }

    /// Encoder feedback of one wheel: angle (rad) and angular velocity
    /// (rad/s) in the wheel frame. `counter` is ignored by `odrive`.
    pub fn encode_encoder(
        &self,
        side: WheelSide,
        position_rad: f64,
        velocity_radps: f64,
        counter: u8,
    ) -> Result<Frame, EncodeError> {
        let w = self.plan.wheel(side);
        match self.plan.kind {
            ProfileKind::Phonotaxis => {
                if !velocity_radps.is_finite() {
                    return Err(EncodeError::NonFinite {
                        field: "velocity_radps",
                    });
                }
                let m = pt::EncoderMsg {
                    counts: w.counts_of_wheel(position_rad)?,
                    velocity_radps: w.sign * velocity_radps,
                    counter,
                };
                pt::encode_encoder(w.encoder_id, &m)
            }
            ProfileKind::Odrive => {
                let m = od::EncoderEstimatesMsg {
                    pos_turns: w.turns_of_wheel(position_rad, "position_rad")?,
                    vel_turns_s: w.turns_of_wheel(velocity_radps, "velocity_radps")?,
                };
                od::encode_encoder_estimates(w.node, &m)
            }
            ProfileKind::Cia402 => Err(EncodeError::NotInProfile {
                what: "a codec-built encoder frame (the CiA 402 drive sends TPDO1)",
            }),
        }
    }

    /// A driver's status. `phonotaxis`: `errors` must fit the defined 16-bit
    /// flags, counters default to 0. `odrive`: a heartbeat whose
    /// `Axis_State` is 8 for `Running`, 0 for `Init` and 1 (idle) otherwise,
    /// with `Axis_Error = errors` (a host reads any non-zero error as
    /// `Fault`, so an `Estop` or `Fault` status should carry one).
    pub fn encode_status(&self, side: WheelSide, s: &DriverStatus) -> Result<Frame, EncodeError> {
        let w = self.plan.wheel(side);
        match self.plan.kind {
            ProfileKind::Phonotaxis => {
                let errors = u16::try_from(s.errors)
                    .map_err(|_| EncodeError::OutOfRange { field: "errors" })?;
                let m = pt::StatusMsg {
                    state: s.state,
                    errors,
                    supply_v: s.supply_v,
                    temperature_c: s.temperature_c,
                    last_setpoint_counter: s.last_setpoint_counter.unwrap_or(0),
                    counter: s.counter.unwrap_or(0),
                };
                pt::encode_status(w.status_id, &m)
            }
            ProfileKind::Odrive => {
                let axis_state = match s.state {
                    DriverState::Running => od::AXIS_STATE_CLOSED_LOOP as u8,
                    DriverState::Init => 0,
                    DriverState::Disarmed | DriverState::Estop | DriverState::Fault => {
                        od::AXIS_STATE_IDLE as u8
                    }
                };
                let m = od::HeartbeatMsg {
                    axis_error: s.errors,
                    axis_state,
                    extra: [0; 3],
                };
                Ok(od::encode_heartbeat(w.node, &m))
            }
            ProfileKind::Cia402 => Err(EncodeError::NotInProfile {
                what: "a codec-built status frame (the CiA 402 drive sends TPDO2)",
            }),
        }
    }

    /// An ODrive heartbeat with the axis's own error word and state code
    /// (what an emulated axis reports; [`Self::encode_status`] maps the
    /// common states instead). Not in the `phonotaxis` profile.
    pub fn encode_heartbeat(
        &self,
        side: WheelSide,
        m: &od::HeartbeatMsg,
    ) -> Result<Frame, EncodeError> {
        match self.plan.kind {
            ProfileKind::Odrive => Ok(od::encode_heartbeat(self.plan.wheel(side).node, m)),
            ProfileKind::Phonotaxis | ProfileKind::Cia402 => Err(EncodeError::NotInProfile {
                what: "an ODrive heartbeat",
            }),
        }
    }

    /// Infrared frame `frame_index` (sensors `4 * frame_index ..`). Slots
    /// past the configured sensors should carry `NoTarget`.
    pub fn encode_ir(
        &self,
        frame_index: u8,
        readings: &[WireIrReading; 4],
        counter: u8,
    ) -> Result<Frame, EncodeError> {
        if frame_index >= self.plan.ir_frames {
            return Err(EncodeError::NotInProfile {
                what: "this infrared frame index",
            });
        }
        let m = pt::IrMsg {
            readings: *readings,
            counter,
        };
        pt::encode_ir(self.plan.ir_base_id + u16::from(frame_index), &m)
    }

    /// Kernel receive filters for the device side: the setpoint, or the
    /// ODrive commands of both nodes.
    pub fn receive_filters(&self) -> FilterList {
        let mut l = FilterList::default();
        match self.plan.kind {
            ProfileKind::Phonotaxis => l.push_exact(self.plan.setpoint_id),
            ProfileKind::Odrive => {
                for w in self.plan.wheels {
                    for cmd in [
                        od::CMD_SET_INPUT_VEL,
                        od::CMD_SET_AXIS_STATE,
                        od::CMD_SET_CONTROLLER_MODE,
                        od::CMD_CLEAR_ERRORS,
                        od::CMD_ESTOP,
                    ] {
                        l.push_exact(od::can_id(w.node, cmd));
                    }
                }
            }
            ProfileKind::Cia402 => {
                use super::cia402::nmt;
                l.push_exact(nmt::NMT_ID);
                l.push_exact(nmt::SYNC_ID);
                for w in self.plan.wheels {
                    l.push_exact(nmt::rpdo_id(1, w.node));
                    l.push_exact(nmt::sdo_rx_id(w.node));
                }
            }
        }
        l
    }
}
