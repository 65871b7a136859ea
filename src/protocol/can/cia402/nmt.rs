//! NMT commands, SYNC, the CANopen identifiers of a node, and boot-up and
//! heartbeat messages (CiA 301 §7.2.8). The heartbeat consumer, the time of
//! each node's last operational heartbeat and its timeout, is the daemon's
//! sensor hub (`SensorSnapshot::heartbeats`), judged stale by the control core's
//! fault checks.
//!
//! Invariants: pure, no allocation; decoders never panic.

use super::error::CanopenError;
use crate::protocol::can::Frame;

/// The NMT master's identifier.
pub(crate) const NMT_ID: u16 = 0x000;
/// The SYNC identifier.
pub(crate) const SYNC_ID: u16 = 0x080;
/// Highest CANopen node id.
pub(crate) const MAX_NODE_ID: u8 = 127;

/// EMCY producer identifier of `node`.
pub(crate) const fn emcy_id(node: u8) -> u16 {
    0x080 + node as u16
}
/// TPDO `n` (1–4) of `node` (drive → host).
pub(crate) const fn tpdo_id(n: u8, node: u8) -> u16 {
    0x080 + 0x100 * n as u16 + node as u16
}
/// RPDO `n` (1–4) of `node` (host → drive).
pub(crate) const fn rpdo_id(n: u8, node: u8) -> u16 {
    0x100 + 0x100 * n as u16 + node as u16
}
/// SDO server → client (drive → host) of `node`.
pub(crate) const fn sdo_tx_id(node: u8) -> u16 {
    0x580 + node as u16
}
/// SDO client → server (host → drive) of `node`.
pub(crate) const fn sdo_rx_id(node: u8) -> u16 {
    0x600 + node as u16
}
/// Heartbeat / boot-up identifier of `node`.
pub(crate) const fn heartbeat_id(node: u8) -> u16 {
    0x700 + node as u16
}

/// NMT command specifiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum NmtCommand {
    /// Enter operational.
    Start = 0x01,
    /// Enter stopped.
    Stop = 0x02,
    /// Enter pre-operational.
    PreOperational = 0x80,
    /// Reset the application.
    ResetNode = 0x81,
    /// Reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    /// From the command specifier byte.
    pub(crate) const fn from_code(c: u8) -> Option<NmtCommand> {
        match c {
            0x01 => Some(NmtCommand::Start),
            0x02 => Some(NmtCommand::Stop),
            0x80 => Some(NmtCommand::PreOperational),
            0x81 => Some(NmtCommand::ResetNode),
            0x82 => Some(NmtCommand::ResetCommunication),
            _ => None,
        }
    }
}

/// The NMT command frame for `node` (0 = all nodes).
pub(crate) fn encode_nmt(cmd: NmtCommand, node: u8) -> Frame {
    Frame::from_parts(NMT_ID, 2, [cmd as u8, node, 0, 0, 0, 0, 0, 0])
}

/// Decodes an NMT command frame: `(command, node)`.
pub(crate) fn decode_nmt(f: &Frame) -> Result<(NmtCommand, u8), CanopenError> {
    let p = f.payload();
    if f.std_id() != Some(NMT_ID) || f.is_remote() || p.len() != 2 {
        return Err(CanopenError::Malformed {
            id: NMT_ID,
            what: "NMT command must be 2 data bytes on 0x000",
        });
    }
    let cmd = NmtCommand::from_code(p[0]).ok_or(CanopenError::Malformed {
        id: NMT_ID,
        what: "unknown NMT command specifier",
    })?;
    Ok((cmd, p[1]))
}

/// A SYNC frame without counter.
pub(crate) fn encode_sync() -> Frame {
    Frame::from_parts(SYNC_ID, 0, [0; 8])
}

/// The NMT state a heartbeat reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtState {
    /// The boot-up message (state byte 0).
    BootUp,
    /// Stopped (4).
    Stopped,
    /// Operational (5).
    Operational,
    /// Pre-operational (127).
    PreOperational,
}

impl NmtState {
    /// The heartbeat state byte.
    pub(crate) const fn code(self) -> u8 {
        match self {
            NmtState::BootUp => 0,
            NmtState::Stopped => 4,
            NmtState::Operational => 5,
            NmtState::PreOperational => 0x7F,
        }
    }
}

/// The heartbeat (or boot-up) frame of `node`.
pub fn encode_heartbeat(node: u8, state: NmtState) -> Frame {
    Frame::from_parts(heartbeat_id(node), 1, [state.code(), 0, 0, 0, 0, 0, 0, 0])
}

/// Decodes a heartbeat of a node already known from its identifier. The
/// toggle bit (bit 7, node guarding only) is ignored.
pub(crate) fn decode_heartbeat(f: &Frame) -> Result<NmtState, CanopenError> {
    let id = f.std_id().unwrap_or(0);
    let p = f.payload();
    if f.is_remote() || p.len() != 1 {
        return Err(CanopenError::Malformed {
            id,
            what: "heartbeat must be 1 data byte",
        });
    }
    match p[0] & 0x7F {
        0 => Ok(NmtState::BootUp),
        4 => Ok(NmtState::Stopped),
        5 => Ok(NmtState::Operational),
        0x7F => Ok(NmtState::PreOperational),
        _ => Err(CanopenError::Malformed {
            id,
            what: "heartbeat holds an unknown NMT state",
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_follow_the_predefined_connection_set() {
        assert_eq!(emcy_id(5), 0x085);
        assert_eq!((tpdo_id(1, 5), tpdo_id(2, 5)), (0x185, 0x285));
        assert_eq!((rpdo_id(1, 5), rpdo_id(4, 5)), (0x205, 0x505));
        assert_eq!((sdo_tx_id(5), sdo_rx_id(5)), (0x585, 0x605));
        assert_eq!(heartbeat_id(127), 0x77F);
    }

    #[test]
    fn nmt_round_trips_and_rejects_junk() {
        let f = encode_nmt(NmtCommand::ResetCommunication, 3);
        assert_eq!(f.to_string(), "000#8203");
        assert_eq!(decode_nmt(&f), Ok((NmtCommand::ResetCommunication, 3)));
        let bad = Frame::standard(0, &[0x83, 3]).unwrap();
        assert!(decode_nmt(&bad).is_err());
        let short = Frame::standard(0, &[1]).unwrap();
        assert!(decode_nmt(&short).is_err());
        assert_eq!(encode_sync().to_string(), "080#");
    }

    #[test]
    fn heartbeat_decodes_states_and_rejects_unknown_ones() {
        for s in [
            NmtState::BootUp,
            NmtState::Stopped,
            NmtState::Operational,
            NmtState::PreOperational,
        ] {
            assert_eq!(decode_heartbeat(&encode_heartbeat(9, s)), Ok(s));
        }
        let toggled = Frame::standard(0x709, &[0x85]).unwrap();
        assert_eq!(decode_heartbeat(&toggled), Ok(NmtState::Operational));
        let bad = Frame::standard(0x709, &[0x06]).unwrap();
        assert!(decode_heartbeat(&bad).is_err());
        let long = Frame::standard(0x709, &[5, 0]).unwrap();
        assert!(decode_heartbeat(&long).is_err());
    }
}
