//! The `odrive` CAN profile: the subset of ODrive "CAN Simple" the daemon
//! uses, both directions.
//!
//! Layout (ODrive documentation, firmware 0.5/0.6): 11-bit identifier
//! `node_id << 5 | cmd_id`, little-endian data, IEEE-754 `f32`, positions in
//! motor turns and velocities in motor turns/s.
//!
//! | cmd   | name                   | dir      | DLC | data                                   |
//! |-------|------------------------|----------|-----|----------------------------------------|
//! | 0x001 | Heartbeat              | drive →  | 8   | u32 Axis_Error, u8 Axis_State, u8, u8, u8 |
//! | 0x002 | Estop                  | → drive  | 0–8 | — (payload ignored)                    |
//! | 0x007 | Set_Axis_State         | → drive  | 4–8 | u32 Axis_Requested_State               |
//! | 0x009 | Get_Encoder_Estimates  | drive →  | 8   | f32 Pos_Estimate, f32 Vel_Estimate     |
//! | 0x00B | Set_Controller_Mode    | → drive  | 8   | u32 Control_Mode, u32 Input_Mode       |
//! | 0x00D | Set_Input_Vel          | → drive  | 8   | f32 Input_Vel, f32 Input_Torque_FF     |
//! | 0x018 | Clear_Errors           | → drive  | 0–8 | (u8 Identify, firmware 0.6)            |
//!
//! Heartbeat bytes 5–7 differ between firmware versions (procedure result
//! and trajectory flag in 0.6, error summary flags in 0.5); they are kept
//! raw and not interpreted. An `Axis_State` above the highest code we know
//! ([`AXIS_STATE_MAX`]) is a state of a newer firmware, not a malformed
//! frame: it decodes, and the host treats it as "not ready".
//!
//! Lengths: we send the DLCs of the table's first value (4 for
//! Set_Axis_State, 1 for Clear_Errors, 0 for Estop) and accept the longer
//! frames other ODrive tools send (ODrive's own DBC declares every command
//! with 8 bytes); bytes past the signals are ignored.
//!
//! Invariants: decoders check DLC and finiteness; `Ok` values of the
//! fixed-length messages re-encode to the same bytes (floats bit-exact).
//! Nothing allocates.

use super::error::{DecodeError, EncodeError};
use super::frame::Frame;

/// Heartbeat (drive → host).
pub const CMD_HEARTBEAT: u8 = 0x001;
/// Estop (host → drive).
pub const CMD_ESTOP: u8 = 0x002;
/// Set_Axis_State (host → drive).
pub const CMD_SET_AXIS_STATE: u8 = 0x007;
/// Get_Encoder_Estimates (drive → host, cyclic).
pub const CMD_ENCODER_ESTIMATES: u8 = 0x009;
/// Set_Controller_Mode (host → drive).
pub const CMD_SET_CONTROLLER_MODE: u8 = 0x00B;
/// Set_Input_Vel (host → drive).
pub const CMD_SET_INPUT_VEL: u8 = 0x00D;
/// Clear_Errors (host → drive).
pub const CMD_CLEAR_ERRORS: u8 = 0x018;

/// `AXIS_STATE_IDLE`.
pub(crate) const AXIS_STATE_IDLE: u32 = 1;
/// `AXIS_STATE_CLOSED_LOOP_CONTROL`.
pub const AXIS_STATE_CLOSED_LOOP: u32 = 8;
/// Highest axis state code defined by the firmware we know (anticogging,
/// 0.6). Higher codes still decode (see the module documentation).
pub(crate) const AXIS_STATE_MAX: u8 = 14;
/// `AXIS_ERROR_WATCHDOG_TIMER_EXPIRED` (firmware 0.5.x numbering; 0.6
/// renumbered its `ODriveError` flags, a host should treat any non-zero
/// `Axis_Error` alike).
pub const AXIS_ERROR_WATCHDOG_TIMER_EXPIRED: u32 = 0x800;
/// `AXIS_ERROR_ESTOP_REQUESTED` (firmware 0.5.x numbering).
pub const AXIS_ERROR_ESTOP_REQUESTED: u32 = 0x4000;
/// `CONTROL_MODE_POSITION_CONTROL`: the firmware's default.
pub(crate) const CONTROL_MODE_POSITION: u32 = 3;
/// `CONTROL_MODE_VELOCITY_CONTROL`.
pub(crate) const CONTROL_MODE_VELOCITY: u32 = 2;
/// `INPUT_MODE_PASSTHROUGH`.
pub(crate) const INPUT_MODE_PASSTHROUGH: u32 = 1;

/// The identifier of `cmd` for `node` (node ≤ 0x3F, cmd ≤ 0x1F).
pub const fn can_id(node: u8, cmd: u8) -> u16 {
    (((node & 0x3F) as u16) << 5) | (cmd & 0x1F) as u16
}

/// Splits an 11-bit identifier into (node, cmd).
pub const fn split_id(id: u16) -> (u8, u8) {
    (((id >> 5) & 0x3F) as u8, (id & 0x1F) as u8)
}

/// Heartbeat payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatMsg {
    /// `Axis_Error` bit field (0 = no error).
    pub axis_error: u32,
    /// `Axis_State` (1 idle, 8 closed loop, …).
    pub axis_state: u8,
    /// Bytes 5–7, firmware-specific, uninterpreted.
    pub extra: [u8; 3],
}

/// Encoder estimates payload, motor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderEstimatesMsg {
    /// Position, motor turns.
    pub pos_turns: f32,
    /// Velocity, motor turns/s.
    pub vel_turns_s: f32,
}

/// Set_Input_Vel payload, motor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputVelMsg {
    /// Velocity, motor turns/s.
    pub vel_turns_s: f32,
    /// Torque feed-forward, N·m.
    pub torque_ff_nm: f32,
}

fn frame(id: u16, payload: &[u8]) -> Frame {
    let mut d = [0u8; 8];
    let n = payload.len().min(8);
    d[..n].copy_from_slice(&payload[..n]);
    // n ≤ 8: no truncation.
    Frame::from_parts(id, n as u8, d)
}

fn check_len(f: &Frame, ok: &[u8]) -> Result<u16, DecodeError> {
    check_len_in(
        f,
        ok.first().copied().unwrap_or(0),
        ok.last().copied().unwrap_or(0),
    )
}

/// The DLC must be within `min..=max`.
fn check_len_in(f: &Frame, min: u8, max: u8) -> Result<u16, DecodeError> {
    let id = (f.id & super::frame::CAN_SFF_MASK) as u16;
    if f.is_remote() {
        return Err(DecodeError::RemoteFrame { id });
    }
    if !(min..=max).contains(&f.len) {
        return Err(DecodeError::BadLength {
            id,
            expected: max,
            got: f.len,
        });
    }
    Ok(id)
}

fn f32_at(d: &[u8; 8], at: usize) -> f32 {
    f32::from_le_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

fn u32_at(d: &[u8; 8], at: usize) -> u32 {
    u32::from_le_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

fn finite(id: u16, v: f32, field: &'static str) -> Result<f32, DecodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DecodeError::NonFinite { id, field })
    }
}

fn finite_in(v: f32, field: &'static str) -> Result<f32, EncodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(EncodeError::NonFinite { field })
    }
}

/// Encodes a heartbeat.
pub fn encode_heartbeat(node: u8, m: &HeartbeatMsg) -> Frame {
    let mut d = [0u8; 8];
    d[0..4].copy_from_slice(&m.axis_error.to_le_bytes());
    d[4] = m.axis_state;
    d[5..8].copy_from_slice(&m.extra);
    frame(can_id(node, CMD_HEARTBEAT), &d)
}

/// Decodes a heartbeat. Every `Axis_State` value decodes (see the module
/// documentation).
pub fn decode_heartbeat(f: &Frame) -> Result<HeartbeatMsg, DecodeError> {
    check_len(f, &[8])?;
    let d = f.data;
    Ok(HeartbeatMsg {
        axis_error: u32_at(&d, 0),
        axis_state: d[4],
        extra: [d[5], d[6], d[7]],
    })
}

/// Encodes encoder estimates.
pub fn encode_encoder_estimates(node: u8, m: &EncoderEstimatesMsg) -> Result<Frame, EncodeError> {
    let mut d = [0u8; 8];
    d[0..4].copy_from_slice(&finite_in(m.pos_turns, "pos_turns")?.to_le_bytes());
    d[4..8].copy_from_slice(&finite_in(m.vel_turns_s, "vel_turns_s")?.to_le_bytes());
    Ok(frame(can_id(node, CMD_ENCODER_ESTIMATES), &d))
}

/// Decodes encoder estimates.
pub fn decode_encoder_estimates(f: &Frame) -> Result<EncoderEstimatesMsg, DecodeError> {
    let id = check_len(f, &[8])?;
    Ok(EncoderEstimatesMsg {
        pos_turns: finite(id, f32_at(&f.data, 0), "Pos_Estimate")?,
        vel_turns_s: finite(id, f32_at(&f.data, 4), "Vel_Estimate")?,
    })
}

/// Encodes Set_Input_Vel.
pub fn encode_input_vel(node: u8, m: &InputVelMsg) -> Result<Frame, EncodeError> {
    let mut d = [0u8; 8];
    d[0..4].copy_from_slice(&finite_in(m.vel_turns_s, "vel_turns_s")?.to_le_bytes());
    d[4..8].copy_from_slice(&finite_in(m.torque_ff_nm, "torque_ff_nm")?.to_le_bytes());
    Ok(frame(can_id(node, CMD_SET_INPUT_VEL), &d))
}

/// Decodes Set_Input_Vel.
pub fn decode_input_vel(f: &Frame) -> Result<InputVelMsg, DecodeError> {
    let id = check_len(f, &[8])?;
    Ok(InputVelMsg {
        vel_turns_s: finite(id, f32_at(&f.data, 0), "Input_Vel")?,
        torque_ff_nm: finite(id, f32_at(&f.data, 4), "Input_Torque_FF")?,
    })
}

/// Encodes Set_Axis_State.
pub fn encode_axis_state(node: u8, requested: u32) -> Frame {
    frame(can_id(node, CMD_SET_AXIS_STATE), &requested.to_le_bytes())
}

/// Decodes Set_Axis_State (DLC 4, or up to 8 from tools following ODrive's
/// DBC). A requested state above [`AXIS_STATE_MAX`] is refused: a drive
/// must not guess what an unknown request means.
pub fn decode_axis_state(f: &Frame) -> Result<u32, DecodeError> {
    let id = check_len_in(f, 4, 8)?;
    let s = u32_at(&f.data, 0);
    if s > u32::from(AXIS_STATE_MAX) {
        return Err(DecodeError::Reserved {
            id,
            field: "Axis_Requested_State",
            value: s,
        });
    }
    Ok(s)
}

/// Encodes Set_Controller_Mode.
pub(crate) fn encode_controller_mode(node: u8, control_mode: u32, input_mode: u32) -> Frame {
    let mut d = [0u8; 8];
    d[0..4].copy_from_slice(&control_mode.to_le_bytes());
    d[4..8].copy_from_slice(&input_mode.to_le_bytes());
    frame(can_id(node, CMD_SET_CONTROLLER_MODE), &d)
}

/// Decodes Set_Controller_Mode into (control mode, input mode).
pub fn decode_controller_mode(f: &Frame) -> Result<(u32, u32), DecodeError> {
    check_len(f, &[8])?;
    Ok((u32_at(&f.data, 0), u32_at(&f.data, 4)))
}

/// Encodes Clear_Errors (DLC 1, Identify = 0).
pub(crate) fn encode_clear_errors(node: u8) -> Frame {
    frame(can_id(node, CMD_CLEAR_ERRORS), &[0])
}

/// Decodes Clear_Errors (DLC 0 from firmware 0.5 hosts, 1 from 0.6, 8 from
/// tools following ODrive's DBC).
pub(crate) fn decode_clear_errors(f: &Frame) -> Result<(), DecodeError> {
    check_len_in(f, 0, 8).map(|_| ())
}

/// Encodes Estop.
pub(crate) fn encode_estop(node: u8) -> Frame {
    frame(can_id(node, CMD_ESTOP), &[])
}

/// Decodes Estop (DLC 0, or up to 8 with an ignored payload).
pub(crate) fn decode_estop(f: &Frame) -> Result<(), DecodeError> {
    check_len_in(f, 0, 8).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_node_shifted_by_five() {
        assert_eq!(can_id(1, CMD_SET_INPUT_VEL), 0x02D);
        assert_eq!(can_id(0x3E, CMD_CLEAR_ERRORS), 0x7D8);
        assert_eq!(split_id(0x02D), (1, 0x0D));
    }

    #[test]
    fn non_finite_floats_are_rejected_both_ways() {
        let m = InputVelMsg {
            vel_turns_s: f32::INFINITY,
            torque_ff_nm: 0.0,
        };
        assert!(encode_input_vel(1, &m).is_err());
        let mut f = encode_input_vel(
            1,
            &InputVelMsg {
                vel_turns_s: 1.0,
                torque_ff_nm: 0.0,
            },
        )
        .unwrap();
        f.data[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(
            decode_input_vel(&f),
            Err(DecodeError::NonFinite {
                id: 0x02D,
                field: "Input_Vel"
            })
        );
    }

    #[test]
    fn clear_errors_accepts_both_firmware_lengths() {
        let mut f = encode_clear_errors(3);
        assert_eq!(f.len, 1);
        assert!(decode_clear_errors(&f).is_ok());
        f.len = 0;
        assert!(decode_clear_errors(&f).is_ok());
        f.len = 8;
        assert!(decode_clear_errors(&f).is_ok());
        f.id |= super::super::frame::CAN_RTR_FLAG;
        assert!(decode_clear_errors(&f).is_err(), "a remote request");
    }

    #[test]
    fn eight_byte_commands_from_odrive_tools_decode() {
        // ODrive's DBC declares Set_Axis_State (and every command) with 8
        // bytes; cantools and python-can users send exactly that.
        let mut f = encode_axis_state(1, AXIS_STATE_CLOSED_LOOP);
        f.len = 8;
        assert_eq!(decode_axis_state(&f), Ok(AXIS_STATE_CLOSED_LOOP));
        let mut e = encode_estop(1);
        e.len = 8;
        assert_eq!(decode_estop(&e), Ok(()));
        f.len = 3;
        assert!(decode_axis_state(&f).is_err(), "too short for the u32");
    }

    #[test]
    fn heartbeat_with_an_unknown_axis_state_decodes() {
        let m = HeartbeatMsg {
            axis_error: 0,
            axis_state: AXIS_STATE_MAX + 5,
            extra: [1, 2, 3],
        };
        let f = encode_heartbeat(2, &m);
        assert_eq!(decode_heartbeat(&f), Ok(m));
    }
}
