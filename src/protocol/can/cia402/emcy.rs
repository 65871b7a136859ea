//! Emergency messages (CiA 301 §7.2.7): encoding, decoding and classes. The
//! per-node record of what arrived is the daemon's sensor hub
//! (`SensorSnapshot::emcy`).
//!
//! Layout (0x080 + node, 8 bytes): error code (u16 LE), error register
//! 0x1001 (u8), manufacturer-specific error field (5 bytes). Error code
//! 0x0000 is "error reset or no error": the node left its error state.
//!
//! Invariants: pure, no allocation; decoders never panic.

use super::error::CanopenError;
use super::nmt::emcy_id;
use crate::protocol::can::Frame;

/// One emergency message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Emcy {
    /// Emergency error code (CiA 301 table 21, CiA 402 for drive codes).
    pub error_code: u16,
    /// Error register 0x1001.
    pub error_register: u8,
    /// Manufacturer-specific error field.
    pub manufacturer: [u8; 5],
}

impl Emcy {
    #[cfg(test)]
    /// Whether this message says the error is gone.
    pub(crate) fn is_reset(&self) -> bool {
        self.error_code == 0
    }

    #[cfg(test)]
    /// The class of the error code (its high byte), as CiA 301 names it.
    pub(crate) fn class(&self) -> &'static str {
        match self.error_code >> 8 {
            0x00 => "error reset or no error",
            0x10 => "generic error",
            0x20..=0x2F => "current",
            0x30..=0x3F => "voltage",
            0x40..=0x4F => "temperature",
            0x50 => "device hardware",
            0x60..=0x6F => "device software",
            0x70 => "additional modules",
            0x80..=0x8F => "monitoring (communication or control)",
            0x90 => "external error",
            0xF0 => "additional functions",
            0xFF => "device specific",
            _ => "reserved",
        }
    }
}

/// Encodes an EMCY of `node` (the drive side).
pub fn encode_emcy(node: u8, e: &Emcy) -> Frame {
    let c = e.error_code.to_le_bytes();
    let m = e.manufacturer;
    Frame::from_parts(
        emcy_id(node),
        8,
        [c[0], c[1], e.error_register, m[0], m[1], m[2], m[3], m[4]],
    )
}

/// Decodes an EMCY of `node`.
pub(crate) fn decode_emcy(node: u8, f: &Frame) -> Result<Emcy, CanopenError> {
    let id = emcy_id(node);
    if f.std_id() != Some(id) || f.is_remote() || f.payload().len() != 8 {
        return Err(CanopenError::Malformed {
            id,
            what: "EMCY must be 8 data bytes",
        });
    }
    let d = f.data;
    Ok(Emcy {
        error_code: u16::from_le_bytes([d[0], d[1]]),
        error_register: d[2],
        manufacturer: [d[3], d[4], d[5], d[6], d[7]],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emcy_round_trips_and_classifies() {
        let e = Emcy {
            error_code: 0x3210,
            error_register: 0x05,
            manufacturer: [1, 2, 3, 4, 5],
        };
        let f = encode_emcy(4, &e);
        assert_eq!(f.to_string(), "084#1032050102030405");
        assert_eq!(decode_emcy(4, &f), Ok(e));
        assert_eq!(e.class(), "voltage");
        assert!(!e.is_reset());
        assert!(Emcy::default().is_reset());
        assert_eq!(Emcy::default().class(), "error reset or no error");
    }

    #[test]
    fn short_emcy_is_malformed() {
        let f = Frame::standard(0x084, &[0x10, 0x32, 5]).unwrap();
        assert!(decode_emcy(4, &f).is_err());
    }
}
