//! The daemon's per-tick side of the CiA 402 profile, after the boot: wheel
//! setpoints → RPDO1 (+ SYNC in cyclic synchronous mode), and TPDOs,
//! heartbeats and EMCYs → the common sensor values.
//!
//! Algorithm:
//! - setpoint: each wheel's controlword is [`power::controlword`] of the
//!   state its statusword last reported (target enabled while the daemon
//!   arms or drives, quick stop in estop, disarmed otherwise) with the
//!   velocity from [`WheelScale`]; in mode 9 a SYNC follows the two
//!   RPDOs, so both drives act on the same SYNC;
//! - fault reset (`start` refused for a driver error): RPDO1 with the
//!   fault-reset bit (+ SYNC), the rising edge the drive acts on;
//! - TPDO1 → encoder feedback, TPDO2 → driver status (statusword decoded
//!   to the common state); an operational heartbeat → [`HostInbound::Heartbeat`]
//!   (its age is the heartbeat consumer's), any other NMT state (a node
//!   that reset, stopped or went pre-operational) → status `Init`, a fault;
//!   EMCY → [`HostInbound::Emcy`].
//!
//! Invariants: no allocation, no clock; a controlword other than
//! quick stop, shutdown or disable voltage is only sent for a target the
//! caller set to enabled; a statusword that matches no state is an error.

use super::emcy::{Emcy, decode_emcy};
use super::error::CanopenError;
use super::nmt::{self, NmtState};
use super::pdo::{self, Rpdo1};
use super::power::{self, CW_FAULT_RESET, PowerState, Target};
use super::units::WheelScale;
use crate::protocol::can::{
    DriverState, DriverStatus, EncoderFeedback, Frame, FrameBatch, WheelSide,
};

/// One wheel's drive as the host sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HostWheel {
    /// Node id.
    pub node: u8,
    /// Unit conversion.
    pub scale: WheelScale,
}

/// What a received frame is, for the daemon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum HostInbound {
    /// Encoder feedback of a wheel.
    Encoder(WheelSide, EncoderFeedback),
    /// Driver status of a wheel.
    Status(WheelSide, DriverStatus),
    /// An emergency message of a wheel's drive.
    Emcy(WheelSide, Emcy),
    /// An operational heartbeat of a wheel's node.
    Heartbeat(WheelSide),
    /// One of the node's frames with nothing for the snapshot (an SDO
    /// answer after the boot).
    Ignored,
}

/// The host codec of the two drives.
#[derive(Debug, Clone)]
pub struct Cia402Host {
    wheels: [HostWheel; 2],
    sync: bool,
    states: [Option<DriverStatus>; 2],
    target: Target,
}

fn status(state: DriverState) -> DriverStatus {
    DriverStatus::state_only(state, 0)
}

impl Cia402Host {
    /// The host of `wheels` (`[left, right]`); `sync`: mode 9.
    pub(crate) fn new(wheels: [HostWheel; 2], sync: bool) -> Self {
        Cia402Host {
            wheels,
            sync,
            states: [None; 2],
            target: Target::Disarmed,
        }
    }

    /// The wheels, `[left, right]`.
    pub fn wheels(&self) -> &[HostWheel; 2] {
        &self.wheels
    }

    /// The drives' last reported states and whether the daemon wants them
    /// enabled (arming or driving); called once per tick before the
    /// setpoint.
    pub(crate) fn observe(&mut self, states: [Option<DriverStatus>; 2], enable: bool) {
        self.states = states;
        self.target = if enable {
            Target::Enabled
        } else {
            Target::Disarmed
        };
    }

    /// The frames of one setpoint: `radps` is `[left, right]` (ignored
    /// unless `moving`); `estop` sends quick stop and zero.
    pub(crate) fn encode_setpoint(
        &mut self,
        radps: [f64; 2],
        moving: bool,
        estop: bool,
        out: &mut FrameBatch,
    ) -> Result<(), CanopenError> {
        let target = if estop {
            Target::QuickStop
        } else {
            self.target
        };
        let mut frames = [Frame::default(); 2];
        for k in 0..2 {
            let w = self.wheels[k];
            let velocity = if moving && !estop {
                w.scale.velocity_units(radps[k])?
            } else {
                0
            };
            let st = self.states[k];
            let controlword =
                power::controlword(st.map(|d| d.state), st.and_then(|d| d.cia402_state), target);
            frames[k] = pdo::encode_rpdo1(
                w.node,
                &Rpdo1 {
                    controlword,
                    target_velocity: velocity,
                },
            );
        }
        for f in frames {
            out.push(f);
        }
        if self.sync {
            out.push(nmt::encode_sync());
        }
        Ok(())
    }

    /// The fault-reset frames (the operator's `start` after a driver
    /// fault).
    pub(crate) fn encode_fault_reset(&self, out: &mut FrameBatch) {
        for w in self.wheels {
            let m = Rpdo1 {
                controlword: CW_FAULT_RESET,
                target_velocity: 0,
            };
            out.push(pdo::encode_rpdo1(w.node, &m));
        }
        if self.sync {
            out.push(nmt::encode_sync());
        }
    }

    /// Decodes a frame on one of the nodes' identifiers; `Ok(None)`: not
    /// theirs.
    pub(crate) fn decode(&self, f: &Frame) -> Result<Option<HostInbound>, CanopenError> {
        let Some(id) = f.std_id() else {
            return Ok(None);
        };
        for (k, side) in WheelSide::BOTH.into_iter().enumerate() {
            let w = self.wheels[k];
            let n = w.node;
            if id == nmt::tpdo_id(1, n) {
                let m = pdo::decode_tpdo1(n, f)?;
                let fb = EncoderFeedback {
                    position_rad: w.scale.wheel_rad(m.position),
                    velocity_radps: w.scale.wheel_radps(m.velocity),
                    counts: None,
                    counter: None,
                };
                return Ok(Some(HostInbound::Encoder(side, fb)));
            }
            if id == nmt::tpdo_id(2, n) {
                let sw = pdo::decode_tpdo2(n, f)?;
                let p = PowerState::from_statusword(sw).ok_or(CanopenError::Malformed {
                    id,
                    what: "statusword matches no CiA 402 state",
                })?;
                let st = DriverStatus {
                    cia402_state: Some(p),
                    ..status(p.driver_state())
                };
                return Ok(Some(HostInbound::Status(side, st)));
            }
            if id == nmt::heartbeat_id(n) {
                return Ok(Some(match nmt::decode_heartbeat(f)? {
                    NmtState::Operational => HostInbound::Heartbeat(side),
                    _ => HostInbound::Status(side, status(DriverState::Init)),
                }));
            }
            if id == nmt::emcy_id(n) {
                return Ok(Some(HostInbound::Emcy(side, decode_emcy(n, f)?)));
            }
            if id == nmt::sdo_tx_id(n) {
                return Ok(Some(HostInbound::Ignored));
            }
        }
        Ok(None)
    }

    /// The identifiers the host receives, per wheel: TPDO1, TPDO2,
    /// heartbeat, EMCY, SDO answers.
    pub(crate) fn receive_ids(&self) -> [u16; 10] {
        let [l, r] = self.wheels.map(|w| w.node);
        let ids = |n| {
            [
                nmt::tpdo_id(1, n),
                nmt::tpdo_id(2, n),
                nmt::heartbeat_id(n),
                nmt::emcy_id(n),
                nmt::sdo_tx_id(n),
            ]
        };
        let (a, b) = (ids(l), ids(r));
        [a[0], a[1], a[2], a[3], a[4], b[0], b[1], b[2], b[3], b[4]]
    }
}

#[cfg(test)]
#[path = "host_tests.rs"]
mod tests;
