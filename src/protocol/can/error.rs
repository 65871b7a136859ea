//! Errors of the CAN codecs.
//!
//! [`DecodeError`] and [`EncodeError`] sit on the per-frame path: they are
//! `Copy`, carry only integers and static strings, and never allocate, so the
//! receive thread can count them and hand them to a rate-limited reporter.
//! [`ProtocolError`] is the construction-time error (an invalid `[can]`
//! section) and may allocate.

use crate::config::FieldError;

/// Why a frame on one of our identifiers was rejected. The daemon counts it,
/// logs it rate-limited, and otherwise ignores the frame: a rejected frame
/// never moves the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The data length code is not the one the message defines.
    #[error("frame {id:03X}: DLC {got}, expected {expected}")]
    BadLength {
        /// 11-bit identifier.
        id: u16,
        /// The DLC the message defines.
        expected: u8,
        /// The DLC received.
        got: u8,
    },
    /// The end-to-end checksum (byte 7) does not match.
    #[error("frame {id:03X}: checksum {got:02X}, expected {expected:02X}")]
    BadChecksum {
        /// 11-bit identifier.
        id: u16,
        /// The CRC computed over the frame.
        expected: u8,
        /// The CRC in the frame.
        got: u8,
    },
    /// A field holds a value the layout reserves (a reserved mode or state
    /// code, a reserved flag bit, a reserved byte that is not zero, the
    /// reserved velocity code 0x8000).
    #[error("frame {id:03X}: {field} holds reserved value {value:#X}")]
    Reserved {
        /// 11-bit identifier.
        id: u16,
        /// Signal name as in the DBC.
        field: &'static str,
        /// The raw value.
        value: u32,
    },
    /// A numeric field is outside its documented range.
    #[error("frame {id:03X}: {field} = {value} is out of range")]
    OutOfRange {
        /// 11-bit identifier.
        id: u16,
        /// Signal name.
        field: &'static str,
        /// The raw value.
        value: i64,
    },
    /// A float field is NaN or infinite (ODrive profile).
    #[error("frame {id:03X}: {field} is not finite")]
    NonFinite {
        /// 11-bit identifier.
        id: u16,
        /// Signal name.
        field: &'static str,
    },
    /// The fields contradict each other (e.g. a non-zero velocity in a
    /// setpoint whose mode is not `Velocity`).
    #[error("frame {id:03X}: {what}")]
    Inconsistent {
        /// 11-bit identifier.
        id: u16,
        /// What is wrong.
        what: &'static str,
    },
    /// A remote-request frame on one of our data identifiers.
    #[error("frame {id:03X}: unexpected remote request")]
    RemoteFrame {
        /// 11-bit identifier.
        id: u16,
    },
}

/// Why a frame could not be built. The daemon answers it by sending a zero
/// (`Estop`) setpoint instead: a value it cannot encode is never sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// NaN or infinite input.
    #[error("{field} is not finite")]
    NonFinite {
        /// The argument or field.
        field: &'static str,
    },
    /// A finite value the wire cannot carry.
    #[error("{field} is outside the range the frame can carry")]
    OutOfRange {
        /// The argument or field.
        field: &'static str,
    },
    /// The message does not exist in the configured profile (e.g. an IR
    /// frame index past the configured sensors, or an ODrive-only message in
    /// the `phonotaxis` profile).
    #[error("{what} is not part of the configured CAN profile")]
    NotInProfile {
        /// The message.
        what: &'static str,
    },
}

/// The `[can]` section cannot be used to build a codec.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    /// Values outside their ranges, or identifiers that collide.
    #[error("invalid [can] configuration: {}", crate::config::join_field_errors(.0))]
    InvalidConfig(Vec<FieldError>),
}
