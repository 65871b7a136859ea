//! The one error type of the CANopen / CiA 402 cores.
//!
//! Every variant is `Copy` and carries only integers and static strings, so
//! the real-time paths can produce, count and forward it without
//! allocating; the message names the node, the object and the reason.

use super::abort::abort_meaning;

/// A CANopen failure: an SDO transfer, a boot step, a PDO or an EMCY.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CanopenError {
    /// The server (drive) aborted the transfer with a CiA 301 abort code.
    #[error(
        "node {node}: SDO {index:04X}sub{sub}: aborted by the drive, code {code:08X} ({})",
        abort_meaning(*code)
    )]
    SdoAbort {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The abort code.
        code: u32,
    },
    /// No answer within the SDO timeout (the client sent abort 0x05040000).
    #[error("node {node}: SDO {index:04X}sub{sub}: no answer within the timeout")]
    SdoTimeout {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// The server's answer breaks the protocol (wrong command specifier,
    /// multiplexer, toggle bit or length); the client sent an abort.
    #[error("node {node}: SDO {index:04X}sub{sub}: protocol error: {what}")]
    SdoProtocol {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// What was wrong.
        what: &'static str,
    },
    /// A transfer was started while another one was running.
    #[error("node {node}: SDO {index:04X}sub{sub}: client busy")]
    SdoBusy {
        /// Node id.
        node: u8,
        /// Object index of the refused transfer.
        index: u16,
        /// Sub-index of the refused transfer.
        sub: u8,
    },
    /// An uploaded value is longer than the client's buffer.
    #[error("node {node}: SDO {index:04X}sub{sub}: value of {len} bytes is too long")]
    SdoTooLong {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The length the server announced or sent.
        len: u32,
    },
    /// A value read back differs from the value written.
    #[error("node {node}: {index:04X}sub{sub}: read back {read:#X}, wrote {written:#X}")]
    ReadBackMismatch {
        /// Node id.
        node: u8,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Written value.
        written: u32,
        /// Value read back.
        read: u32,
    },
    /// The node sent no boot-up (or no heartbeat in the expected NMT
    /// state) within the boot timeout.
    #[error("node {node}: {what} not seen within {timeout_ms} ms")]
    NoResponse {
        /// Node id.
        node: u8,
        /// What was awaited.
        what: &'static str,
        /// The timeout.
        timeout_ms: u32,
    },
    /// A node reported an NMT or CiA 402 state the sequence does not allow.
    #[error("node {node}: unexpected state: {what}")]
    UnexpectedState {
        /// Node id.
        node: u8,
        /// What was seen.
        what: &'static str,
    },
    /// A frame on one of the node's identifiers has the wrong layout.
    #[error("frame {id:03X}: {what}")]
    Malformed {
        /// 11-bit identifier.
        id: u16,
        /// What is wrong.
        what: &'static str,
    },
    /// A value cannot be carried by the object (NaN, out of range).
    #[error("{field}: cannot be encoded ({what})")]
    Unencodable {
        /// The argument.
        field: &'static str,
        /// Why.
        what: &'static str,
    },
}

impl CanopenError {
    /// A static reason, for the per-frame [`crate::protocol::can::DecodeError`].
    pub(crate) fn static_reason(&self) -> &'static str {
        match *self {
            CanopenError::Malformed { what, .. } | CanopenError::Unencodable { what, .. } => what,
            CanopenError::UnexpectedState { what, .. } => what,
            CanopenError::SdoProtocol { what, .. } => what,
            _ => "CANopen protocol error",
        }
    }

    #[cfg(test)]
    /// The node the error concerns, when it names one.
    pub(crate) fn node(&self) -> Option<u8> {
        match *self {
            CanopenError::SdoAbort { node, .. }
            | CanopenError::SdoTimeout { node, .. }
            | CanopenError::SdoProtocol { node, .. }
            | CanopenError::SdoBusy { node, .. }
            | CanopenError::SdoTooLong { node, .. }
            | CanopenError::ReadBackMismatch { node, .. }
            | CanopenError::NoResponse { node, .. }
            | CanopenError::UnexpectedState { node, .. } => Some(node),
            CanopenError::Malformed { .. } | CanopenError::Unencodable { .. } => None,
        }
    }
}
