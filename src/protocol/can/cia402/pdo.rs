//! The process data objects of the profile: their mapping (what the daemon
//! writes into 0x1600/0x1A00/0x1A01) and their codecs.
//!
//! Layout (little-endian, CiA 301 §7.4.7):
//! - RPDO1 (host → drive, 0x200 + node, 6 bytes): controlword 0x6040 (u16),
//!   target velocity 0x60FF (i32).
//! - TPDO1 (drive → host, 0x180 + node, 8 bytes): position actual 0x6064
//!   (i32), velocity actual 0x606C (i32): the encoder feedback.
//! - TPDO2 (drive → host, 0x280 + node, 2 bytes): statusword 0x6041 (u16):
//!   the drive status.
//!
//! Invariants: pure, no allocation; a PDO whose length is not the mapped
//! length is [`CanopenError::Malformed`] (a drive that mapped something
//! else must not be read as ours).

use super::error::CanopenError;
use super::nmt::{rpdo_id, tpdo_id};
use crate::protocol::can::Frame;

/// One mapping entry: index << 16 | sub << 8 | bit length.
pub(crate) const fn map_entry(index: u16, sub: u8, bits: u8) -> u32 {
    ((index as u32) << 16) | ((sub as u32) << 8) | bits as u32
}

/// Controlword.
pub(crate) const CONTROLWORD: u16 = 0x6040;
/// Statusword.
pub(crate) const STATUSWORD: u16 = 0x6041;
/// Mode of operation.
pub(crate) const MODES_OF_OPERATION: u16 = 0x6060;
/// Position actual value.
pub(crate) const POSITION_ACTUAL: u16 = 0x6064;
/// Velocity actual value.
pub(crate) const VELOCITY_ACTUAL: u16 = 0x606C;
/// Target velocity.
pub(crate) const TARGET_VELOCITY: u16 = 0x60FF;

/// RPDO1 mapping.
pub(crate) const RPDO1_MAP: [u32; 2] = [
    map_entry(CONTROLWORD, 0, 16),
    map_entry(TARGET_VELOCITY, 0, 32),
];
/// TPDO1 mapping.
pub(crate) const TPDO1_MAP: [u32; 2] = [
    map_entry(POSITION_ACTUAL, 0, 32),
    map_entry(VELOCITY_ACTUAL, 0, 32),
];
/// TPDO2 mapping.
pub(crate) const TPDO2_MAP: [u32; 1] = [map_entry(STATUSWORD, 0, 16)];

/// What RPDO1 carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rpdo1 {
    /// Controlword 0x6040.
    pub controlword: u16,
    /// Target velocity 0x60FF, drive units.
    pub target_velocity: i32,
}

/// What TPDO1 carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tpdo1 {
    /// Position actual 0x6064, counts.
    pub position: i32,
    /// Velocity actual 0x606C, drive units.
    pub velocity: i32,
}

fn check(f: &Frame, id: u16, len: usize, what: &'static str) -> Result<(), CanopenError> {
    if f.std_id() != Some(id) || f.is_remote() || f.payload().len() != len {
        return Err(CanopenError::Malformed { id, what });
    }
    Ok(())
}

fn i32_at(d: &[u8; 8], k: usize) -> i32 {
    i32::from_le_bytes([d[k], d[k + 1], d[k + 2], d[k + 3]])
}

/// RPDO1 of `node`.
pub(crate) fn encode_rpdo1(node: u8, m: &Rpdo1) -> Frame {
    let c = m.controlword.to_le_bytes();
    let v = m.target_velocity.to_le_bytes();
    Frame::from_parts(
        rpdo_id(1, node),
        6,
        [c[0], c[1], v[0], v[1], v[2], v[3], 0, 0],
    )
}

/// Decodes RPDO1 of `node` (the drive side).
pub fn decode_rpdo1(node: u8, f: &Frame) -> Result<Rpdo1, CanopenError> {
    check(f, rpdo_id(1, node), 6, "RPDO1 must be 6 data bytes")?;
    Ok(Rpdo1 {
        controlword: u16::from_le_bytes([f.data[0], f.data[1]]),
        target_velocity: i32_at(&f.data, 2),
    })
}

/// TPDO1 of `node`: position and velocity actual.
pub fn encode_tpdo1(node: u8, m: &Tpdo1) -> Frame {
    let p = m.position.to_le_bytes();
    let v = m.velocity.to_le_bytes();
    Frame::from_parts(
        tpdo_id(1, node),
        8,
        [p[0], p[1], p[2], p[3], v[0], v[1], v[2], v[3]],
    )
}

/// Decodes TPDO1 of `node`.
pub(crate) fn decode_tpdo1(node: u8, f: &Frame) -> Result<Tpdo1, CanopenError> {
    check(f, tpdo_id(1, node), 8, "TPDO1 must be 8 data bytes")?;
    Ok(Tpdo1 {
        position: i32_at(&f.data, 0),
        velocity: i32_at(&f.data, 4),
    })
}

/// TPDO2 of `node`: statusword.
pub fn encode_tpdo2(node: u8, statusword: u16) -> Frame {
    let s = statusword.to_le_bytes();
    Frame::from_parts(tpdo_id(2, node), 2, [s[0], s[1], 0, 0, 0, 0, 0, 0])
}

/// Decodes TPDO2 of `node`: statusword.
pub(crate) fn decode_tpdo2(node: u8, f: &Frame) -> Result<u16, CanopenError> {
    check(f, tpdo_id(2, node), 2, "TPDO2 must be 2 data bytes")?;
    Ok(u16::from_le_bytes([f.data[0], f.data[1]]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_entries_are_the_cia301_words() {
        assert_eq!(RPDO1_MAP, [0x6040_0010, 0x60FF_0020]);
        assert_eq!(TPDO1_MAP, [0x6064_0020, 0x606C_0020]);
        assert_eq!(TPDO2_MAP, [0x6041_0010]);
    }

    #[test]
    fn pdos_round_trip_with_little_endian_bytes() {
        let r = Rpdo1 {
            controlword: 0x000F,
            target_velocity: -1000,
        };
        let f = encode_rpdo1(1, &r);
        assert_eq!(f.to_string(), "201#0F0018FCFFFF");
        assert_eq!(decode_rpdo1(1, &f), Ok(r));
        let t = Tpdo1 {
            position: i32::MIN,
            velocity: 123_456,
        };
        let f = encode_tpdo1(2, &t);
        assert_eq!(f.to_string(), "182#0000008040E20100");
        assert_eq!(decode_tpdo1(2, &f), Ok(t));
        let f = encode_tpdo2(2, 0x0637);
        assert_eq!(f.to_string(), "282#3706");
        assert_eq!(decode_tpdo2(2, &f), Ok(0x0637));
    }

    #[test]
    fn wrong_lengths_and_ids_are_malformed() {
        let f = Frame::standard(0x182, &[0x37, 0x06, 0, 0, 0]).unwrap();
        assert!(decode_tpdo1(2, &f).is_err());
        let f = Frame::standard(0x183, &[0; 8]).unwrap();
        assert!(decode_tpdo1(2, &f).is_err(), "other node");
        let f = Frame::standard(0x282, &[0x37, 0x06, 0]).unwrap();
        assert!(decode_tpdo2(2, &f).is_err());
        let mut f = encode_tpdo2(2, 5);
        f.id |= crate::protocol::can::CAN_RTR_FLAG;
        assert!(decode_tpdo2(2, &f).is_err());
    }
}
