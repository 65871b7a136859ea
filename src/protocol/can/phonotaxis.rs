//! The `phonotaxis` CAN profile: byte layouts of its four messages.
//!
//! Purpose: encode and decode single frames. The structs here are the *wire*
//! values (the motor frame: per-wheel inversion is applied by the caller,
//! [`super::CanProfile`]); callers pick the identifier. `config/phonotaxis.dbc`
//! and `docs/can-protocol.md` describe the same layouts; a test decodes
//! frames from this module with the DBC through `cantools`.
//!
//! All four messages are classic CAN, DLC 8, little-endian, and end with an
//! alive counter (byte 6) and a CRC-8/SAE-J1850 over the identifier and
//! bytes 0–6 (byte 7, [`super::crc::frame_crc`]).
//!
//! | message  | bytes 0–5                                                      |
//! |----------|----------------------------------------------------------------|
//! | setpoint | i16 left, i16 right (0.002 rad/s), u8 mode, u8 reserved (0)    |
//! | encoder  | i32 position (counts, wraps), i16 velocity (0.002 rad/s)       |
//! | status   | u8 state, u16 error flags, u8 supply (0.2 V), u8 temp (°C+40), u8 last setpoint counter |
//! | ir       | 4 × 12-bit distance (mm, codes 0xFFD–0xFFF)                    |
//!
//! The decoders do not dispatch: they take the frame's 11 low identifier bits
//! for the CRC and trust the caller ([`super::CanProfile`],
//! [`super::DeviceCodec`]) to have matched the identifier and rejected
//! extended and error frames.
//!
//! Invariants: decoding checks DLC, then CRC, then every field, and returns
//! the first failure as a [`DecodeError`]; an `Ok` value re-encodes to the
//! identical frame. Encoding rejects NaN and out-of-range input rather than
//! clamping it. Nothing here allocates.

use super::crc::frame_crc;
use super::error::{DecodeError, EncodeError};
use super::frame::Frame;
use super::types::{DriverState, WireIrReading, WireMode};

/// Resolution of the velocity signals, rad/s per bit.
pub(crate) const VELOCITY_SCALE_RADPS: f64 = 0.002;
/// Raw velocity code reserved as invalid (never sent).
pub(crate) const VELOCITY_RESERVED_RAW: i16 = i16::MIN;
/// Largest velocity magnitude the wire carries, rad/s (32767 × 0.002).
pub(crate) const MAX_VELOCITY_RADPS: f64 = 32767.0 * VELOCITY_SCALE_RADPS;
// The issue asks for ±40 rad/s at a resolution of 0.002 rad/s or finer.
const _: () = assert!(MAX_VELOCITY_RADPS >= 40.0 && VELOCITY_SCALE_RADPS <= 0.002);

/// Resolution of the supply voltage, V per bit.
pub(crate) const SUPPLY_SCALE_V: f64 = 0.2;
/// Offset of the temperature byte, °C (raw = °C + 40).
pub(crate) const TEMPERATURE_OFFSET_C: f64 = -40.0;
/// Raw code of supply voltage and temperature meaning "not reported".
pub(crate) const NOT_AVAILABLE: u8 = 0xFF;
/// Raw IR codes.
pub(crate) const IR_TOO_CLOSE: u16 = 0xFFD;
/// Raw IR code: sensor fault.
pub(crate) const IR_FAULT: u16 = 0xFFE;
/// Raw IR code: no target within range.
pub(crate) const IR_NO_TARGET: u16 = 0xFFF;
/// Data length of every message of the profile.
pub(crate) const DLC: u8 = 8;

/// Error flag bits of the status message.
pub mod status_flags {
    /// Motor over-current.
    pub const OVERCURRENT: u16 = 1 << 0;
    /// Supply over-voltage.
    pub const OVERVOLTAGE: u16 = 1 << 1;
    /// Supply under-voltage.
    pub const UNDERVOLTAGE: u16 = 1 << 2;
    /// Driver or motor over-temperature.
    pub const OVERTEMPERATURE: u16 = 1 << 3;
    /// Encoder signal lost or implausible.
    pub const ENCODER_FAULT: u16 = 1 << 4;
    /// The drive-side watchdog fired: setpoints stopped arriving.
    pub const SETPOINT_TIMEOUT: u16 = 1 << 5;
    /// A setpoint was rejected (DLC, CRC, repeated counter, reserved value)
    /// since the previous status.
    pub const SETPOINT_REJECTED: u16 = 1 << 6;
    /// The motor is stalled.
    pub const STALL: u16 = 1 << 7;
    /// A hardware emergency-stop input is active.
    pub const ESTOP_INPUT: u16 = 1 << 8;
    /// Any other internal fault.
    pub const INTERNAL: u16 = 1 << 9;
    /// All defined bits; the others are reserved and must be zero.
    pub(crate) const DEFINED: u16 = (1 << 10) - 1;
}

/// The wheel setpoint, daemon → drivers, one frame for both wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointMsg {
    /// Mode. Unless it is `Velocity`, both velocities are zero on the wire.
    pub mode: WireMode,
    /// Left wheel, rad/s (motor frame).
    pub left_radps: f64,
    /// Right wheel, rad/s (motor frame).
    pub right_radps: f64,
    /// Alive counter, +1 per frame, wrapping.
    pub counter: u8,
}

/// Encoder feedback, driver → daemon, one wheel per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderMsg {
    /// Quadrature counts since power-up, wrapping at 2^32.
    pub counts: i32,
    /// Wheel angular velocity, rad/s (motor frame).
    pub velocity_radps: f64,
    /// Alive counter.
    pub counter: u8,
}

/// Driver status, driver → daemon, one wheel per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusMsg {
    /// Driver state.
    pub state: DriverState,
    /// [`status_flags`].
    pub errors: u16,
    /// Supply voltage, V (0–50.8), `None` when not reported.
    pub supply_v: Option<f32>,
    /// Temperature, °C (−40–214), `None` when not reported.
    pub temperature_c: Option<f32>,
    /// Alive counter of the last setpoint accepted (0 before the first).
    pub last_setpoint_counter: u8,
    /// Alive counter.
    pub counter: u8,
}

/// Infrared readings, sensor node → daemon, four sensors per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IrMsg {
    /// The four slots; unused slots carry `NoTarget`.
    pub readings: [WireIrReading; 4],
    /// Alive counter.
    pub counter: u8,
}

// ----- helpers -------------------------------------------------------------

fn velocity_raw(v: f64, field: &'static str) -> Result<i16, EncodeError> {
    if !v.is_finite() {
        return Err(EncodeError::NonFinite { field });
    }
    let raw = (v / VELOCITY_SCALE_RADPS).round();
    if raw.abs() > 32767.0 {
        return Err(EncodeError::OutOfRange { field });
    }
    // In range and integral: the cast is exact.
    Ok(raw as i16)
}

fn velocity_of(id: u16, raw: i16, field: &'static str) -> Result<f64, DecodeError> {
    if raw == VELOCITY_RESERVED_RAW {
        return Err(DecodeError::Reserved {
            id,
            field,
            value: u32::from(raw as u16),
        });
    }
    Ok(f64::from(raw) * VELOCITY_SCALE_RADPS)
}

fn seal(id: u16, mut data: [u8; 8], counter: u8) -> Frame {
    data[6] = counter;
    data[7] = frame_crc(id, &data);
    Frame::from_parts(id, DLC, data)
}

/// Checks DLC and CRC; returns the identifier and the eight bytes.
fn open(f: &Frame) -> Result<(u16, [u8; 8]), DecodeError> {
    let id = (f.id & super::frame::CAN_SFF_MASK) as u16;
    if f.is_remote() {
        return Err(DecodeError::RemoteFrame { id });
    }
    if f.len != DLC {
        return Err(DecodeError::BadLength {
            id,
            expected: DLC,
            got: f.len,
        });
    }
    let expected = frame_crc(id, &f.data);
    if expected != f.data[7] {
        return Err(DecodeError::BadChecksum {
            id,
            expected,
            got: f.data[7],
        });
    }
    Ok((id, f.data))
}

fn i16_at(d: &[u8; 8], at: usize) -> i16 {
    i16::from_le_bytes([d[at], d[at + 1]])
}

// ----- setpoint ------------------------------------------------------------

/// Encodes a setpoint on identifier `id`. Velocities are written only in
/// `Velocity` mode (zero otherwise) and must then be finite and within
/// ±[`MAX_VELOCITY_RADPS`].
pub fn encode_setpoint(id: u16, m: &SetpointMsg) -> Result<Frame, EncodeError> {
    let (l, r) = if m.mode == WireMode::Velocity {
        (
            velocity_raw(m.left_radps, "left_radps")?,
            velocity_raw(m.right_radps, "right_radps")?,
        )
    } else {
        (0, 0)
    };
    let mut d = [0u8; 8];
    d[0..2].copy_from_slice(&l.to_le_bytes());
    d[2..4].copy_from_slice(&r.to_le_bytes());
    d[4] = m.mode as u8;
    Ok(seal(id, d, m.counter))
}

/// Decodes a setpoint frame (any identifier; the caller matched it).
pub fn decode_setpoint(f: &Frame) -> Result<SetpointMsg, DecodeError> {
    let (id, d) = open(f)?;
    let mode = WireMode::from_code(d[4]).ok_or(DecodeError::Reserved {
        id,
        field: "mode",
        value: d[4].into(),
    })?;
    if d[5] != 0 {
        return Err(DecodeError::Reserved {
            id,
            field: "reserved",
            value: d[5].into(),
        });
    }
    let l = i16_at(&d, 0);
    let r = i16_at(&d, 2);
    let left_radps = velocity_of(id, l, "left_velocity")?;
    let right_radps = velocity_of(id, r, "right_velocity")?;
    if mode != WireMode::Velocity && (l != 0 || r != 0) {
        return Err(DecodeError::Inconsistent {
            id,
            what: "non-zero velocity in a setpoint that is not in velocity mode",
        });
    }
    Ok(SetpointMsg {
        mode,
        left_radps,
        right_radps,
        counter: d[6],
    })
}

// ----- encoder -------------------------------------------------------------

/// Encodes encoder feedback on identifier `id`.
pub fn encode_encoder(id: u16, m: &EncoderMsg) -> Result<Frame, EncodeError> {
    let v = velocity_raw(m.velocity_radps, "velocity_radps")?;
    let mut d = [0u8; 8];
    d[0..4].copy_from_slice(&m.counts.to_le_bytes());
    d[4..6].copy_from_slice(&v.to_le_bytes());
    Ok(seal(id, d, m.counter))
}

/// Decodes an encoder frame.
pub fn decode_encoder(f: &Frame) -> Result<EncoderMsg, DecodeError> {
    let (id, d) = open(f)?;
    let velocity_radps = velocity_of(id, i16_at(&d, 4), "velocity")?;
    Ok(EncoderMsg {
        counts: i32::from_le_bytes([d[0], d[1], d[2], d[3]]),
        velocity_radps,
        counter: d[6],
    })
}

// ----- status --------------------------------------------------------------

fn optional_raw(
    value: Option<f32>,
    scale: f64,
    offset: f64,
    field: &'static str,
) -> Result<u8, EncodeError> {
    let Some(v) = value else {
        return Ok(NOT_AVAILABLE);
    };
    if !v.is_finite() {
        return Err(EncodeError::NonFinite { field });
    }
    let raw = ((f64::from(v) - offset) / scale).round();
    if !(0.0..=254.0).contains(&raw) {
        return Err(EncodeError::OutOfRange { field });
    }
    // In 0..=254 and integral: exact.
    Ok(raw as u8)
}

fn optional_of(raw: u8, scale: f64, offset: f64) -> Option<f32> {
    (raw != NOT_AVAILABLE).then(|| (f64::from(raw) * scale + offset) as f32)
}

/// Encodes a driver status on identifier `id`. Reserved flag bits must be
/// zero.
pub fn encode_status(id: u16, m: &StatusMsg) -> Result<Frame, EncodeError> {
    if m.errors & !status_flags::DEFINED != 0 {
        return Err(EncodeError::OutOfRange { field: "errors" });
    }
    let mut d = [0u8; 8];
    d[0] = m.state.code();
    d[1..3].copy_from_slice(&m.errors.to_le_bytes());
    d[3] = optional_raw(m.supply_v, SUPPLY_SCALE_V, 0.0, "supply_v")?;
    d[4] = optional_raw(m.temperature_c, 1.0, TEMPERATURE_OFFSET_C, "temperature_c")?;
    d[5] = m.last_setpoint_counter;
    Ok(seal(id, d, m.counter))
}

/// Decodes a status frame.
pub fn decode_status(f: &Frame) -> Result<StatusMsg, DecodeError> {
    let (id, d) = open(f)?;
    let state = DriverState::from_code(d[0]).ok_or(DecodeError::Reserved {
        id,
        field: "state",
        value: d[0].into(),
    })?;
    let errors = u16::from_le_bytes([d[1], d[2]]);
    if errors & !status_flags::DEFINED != 0 {
        return Err(DecodeError::Reserved {
            id,
            field: "error_flags",
            value: errors.into(),
        });
    }
    Ok(StatusMsg {
        state,
        errors,
        supply_v: optional_of(d[3], SUPPLY_SCALE_V, 0.0),
        temperature_c: optional_of(d[4], 1.0, TEMPERATURE_OFFSET_C),
        last_setpoint_counter: d[5],
        counter: d[6],
    })
}

// ----- infrared ------------------------------------------------------------

fn ir_raw(r: WireIrReading) -> Result<u16, EncodeError> {
    Ok(match r {
        WireIrReading::Distance { mm } if mm <= WireIrReading::MAX_MM => mm,
        WireIrReading::Distance { .. } => return Err(EncodeError::OutOfRange { field: "ir mm" }),
        WireIrReading::TooClose => IR_TOO_CLOSE,
        WireIrReading::NoTarget => IR_NO_TARGET,
        WireIrReading::Fault => IR_FAULT,
    })
}

fn ir_of(id: u16, raw: u16, field: &'static str) -> Result<WireIrReading, DecodeError> {
    Ok(match raw {
        IR_TOO_CLOSE => WireIrReading::TooClose,
        IR_FAULT => WireIrReading::Fault,
        IR_NO_TARGET => WireIrReading::NoTarget,
        mm if mm <= WireIrReading::MAX_MM => WireIrReading::Distance { mm },
        _ => {
            return Err(DecodeError::OutOfRange {
                id,
                field,
                value: raw.into(),
            });
        }
    })
}

const IR_FIELDS: [&str; 4] = ["ir_0", "ir_1", "ir_2", "ir_3"];

/// Encodes an infrared frame on identifier `id`.
pub fn encode_ir(id: u16, m: &IrMsg) -> Result<Frame, EncodeError> {
    let mut packed: u64 = 0;
    for (k, r) in m.readings.iter().enumerate() {
        packed |= u64::from(ir_raw(*r)?) << (12 * k);
    }
    let mut d = [0u8; 8];
    d[0..6].copy_from_slice(&packed.to_le_bytes()[0..6]);
    Ok(seal(id, d, m.counter))
}

/// Decodes an infrared frame.
pub fn decode_ir(f: &Frame) -> Result<IrMsg, DecodeError> {
    let (id, d) = open(f)?;
    let mut b = [0u8; 8];
    b[0..6].copy_from_slice(&d[0..6]);
    let packed = u64::from_le_bytes(b);
    let mut readings = [WireIrReading::NoTarget; 4];
    for (k, slot) in readings.iter_mut().enumerate() {
        let raw = ((packed >> (12 * k)) & 0xFFF) as u16;
        *slot = ir_of(id, raw, IR_FIELDS[k])?;
    }
    Ok(IrMsg {
        readings,
        counter: d[6],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_scaling_covers_the_required_range() {
        // ±40 rad/s at ≤ 0.002 rad/s resolution: checked at
        // compile time next to the constants.
        assert_eq!(velocity_raw(40.0, "x"), Ok(20000));
        assert_eq!(velocity_raw(-65.534, "x"), Ok(-32767));
        assert_eq!(
            velocity_raw(65.536, "x"),
            Err(EncodeError::OutOfRange { field: "x" })
        );
        assert_eq!(
            velocity_raw(f64::NAN, "x"),
            Err(EncodeError::NonFinite { field: "x" })
        );
    }

    #[test]
    fn non_velocity_modes_send_zero() {
        for mode in [WireMode::Disarmed, WireMode::Estop] {
            let f = encode_setpoint(
                0x100,
                &SetpointMsg {
                    mode,
                    left_radps: 3.0,
                    right_radps: f64::NAN,
                    counter: 9,
                },
            )
            .unwrap();
            assert_eq!(&f.data[0..4], &[0, 0, 0, 0]);
            let m = decode_setpoint(&f).unwrap();
            assert_eq!((m.mode, m.left_radps, m.right_radps), (mode, 0.0, 0.0));
        }
    }

    #[test]
    fn status_options_and_flags() {
        let m = StatusMsg {
            state: DriverState::Fault,
            errors: status_flags::SETPOINT_TIMEOUT | status_flags::OVERCURRENT,
            supply_v: Some(24.0),
            temperature_c: None,
            last_setpoint_counter: 200,
            counter: 3,
        };
        let f = encode_status(0x131, &m).unwrap();
        assert_eq!(f.data[3], 120);
        assert_eq!(f.data[4], NOT_AVAILABLE);
        assert_eq!(decode_status(&f).unwrap(), m);
        let bad = StatusMsg {
            errors: 1 << 12,
            ..m
        };
        assert!(encode_status(0x131, &bad).is_err());
        let hot = StatusMsg {
            temperature_c: Some(215.0),
            ..m
        };
        assert_eq!(
            encode_status(0x131, &hot),
            Err(EncodeError::OutOfRange {
                field: "temperature_c"
            })
        );
    }
}
