//! A classic CAN frame as the codecs see it, independent of any socket crate.
//!
//! Purpose: the codecs take and return [`Frame`]s; the daemon's SocketCAN
//! adapter, the simulator and the tests convert to and from their own types.
//!
//! Layout: `id` is the Linux `can_id` word exactly as in `struct can_frame`
//! (linux/can.h): the identifier in the low 11 (standard) or 29 (extended)
//! bits, plus the flag bits [`CAN_EFF_FLAG`], [`CAN_RTR_FLAG`] and
//! [`CAN_ERR_FLAG`]. An adapter can therefore copy the kernel's word
//! unchanged, and a codec can never mistake an extended, remote or error
//! frame for one of our standard data frames.
//!
//! Invariants: frames built by the constructors have `len <= 8` and zero
//! bytes past `len`. The fields are public, so decoders never trust `len`:
//! [`Frame::payload`] clamps it, and every decoder checks it.

/// Extended (29-bit) frame flag of the Linux `can_id`.
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// Remote transmission request flag of the Linux `can_id`.
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// Error frame flag of the Linux `can_id` (see [`super::errframe`]).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// The 11-bit standard identifier bits.
pub const CAN_SFF_MASK: u32 = 0x0000_07FF;
/// The 29-bit extended identifier bits.
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// Most data bytes of a classic CAN frame.
pub(super) const CAN_MAX_DLEN: usize = 8;

/// One classic CAN frame: Linux `can_id` word, data length, data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Frame {
    /// Linux `can_id`: identifier plus the EFF/RTR/ERR flag bits.
    pub id: u32,
    /// Data length code, 0–8 for classic CAN.
    pub len: u8,
    /// Data bytes; those past `len` are zero in frames built here.
    pub data: [u8; 8],
}

impl Frame {
    /// A standard (11-bit) data frame. `None` when `id > 0x7FF` or
    /// `data.len() > 8`.
    pub fn standard(id: u16, data: &[u8]) -> Option<Frame> {
        if u32::from(id) > CAN_SFF_MASK || data.len() > CAN_MAX_DLEN {
            return None;
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Some(Frame {
            id: u32::from(id),
            // Cannot truncate: checked above.
            len: data.len() as u8,
            data: d,
        })
    }

    /// A standard data frame from a full 8-byte buffer and a length; used by
    /// the encoders, whose ids were validated at construction.
    pub(crate) const fn from_parts(id: u16, len: u8, data: [u8; 8]) -> Frame {
        Frame {
            id: (id as u32) & CAN_SFF_MASK,
            len,
            data,
        }
    }

    /// Whether the extended-format flag is set.
    pub const fn is_extended(&self) -> bool {
        self.id & CAN_EFF_FLAG != 0
    }

    /// Whether this is a remote transmission request.
    pub const fn is_remote(&self) -> bool {
        self.id & CAN_RTR_FLAG != 0
    }

    /// Whether this is a Linux error frame.
    pub const fn is_error(&self) -> bool {
        self.id & CAN_ERR_FLAG != 0
    }

    /// The 11-bit identifier of a standard data or remote frame; `None` for
    /// extended and error frames, and for a malformed word with bits set
    /// between the identifier and the flags (the kernel never delivers one;
    /// a codec must not read it as one of ours).
    pub const fn std_id(&self) -> Option<u16> {
        if self.id & !(CAN_SFF_MASK | CAN_RTR_FLAG) != 0 {
            None
        } else {
            Some((self.id & CAN_SFF_MASK) as u16)
        }
    }

    /// The data bytes, `len` clamped to 8.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len).min(CAN_MAX_DLEN)]
    }
}

impl std::fmt::Display for Frame {
    /// candump style: `123#DEADBEEF`, `12345678#…` for extended frames,
    /// `123#R` for remote frames, `20000040#…` for error frames.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_error() {
            // candump prints error frames with the flag in the id word.
            write!(f, "{:08X}#", self.id & (CAN_EFF_MASK | CAN_ERR_FLAG))?;
        } else if self.is_extended() {
            write!(f, "{:08X}#", self.id & CAN_EFF_MASK)?;
        } else {
            write!(f, "{:03X}#", self.id & CAN_SFF_MASK)?;
        }
        if self.is_remote() {
            return write!(f, "R");
        }
        for b in self.payload() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_checks_id_and_length() {
        assert!(Frame::standard(0x800, &[]).is_none());
        assert!(Frame::standard(0x7FF, &[0; 9]).is_none());
        let f = Frame::standard(0x123, &[0xDE, 0xAD]).unwrap();
        assert_eq!(f.len, 2);
        assert_eq!(f.data, [0xDE, 0xAD, 0, 0, 0, 0, 0, 0]);
        assert_eq!(f.std_id(), Some(0x123));
        assert_eq!(f.to_string(), "123#DEAD");
    }

    #[test]
    fn flags_are_recognised_and_payload_is_clamped() {
        let mut f = Frame::standard(0x100, &[1; 8]).unwrap();
        f.len = 200;
        assert_eq!(f.payload().len(), 8);
        f.id |= CAN_EFF_FLAG;
        assert!(f.is_extended());
        assert_eq!(f.std_id(), None);
        f.id = CAN_ERR_FLAG | 0x40;
        assert!(f.is_error());
        assert_eq!(f.std_id(), None);
        assert_eq!(f.to_string(), "20000040#0101010101010101");
        f.id = 0x0808_0808;
        assert_eq!(f.std_id(), None);
        f.id = CAN_RTR_FLAG | 0x100;
        assert!(f.is_remote());
        assert_eq!(f.std_id(), Some(0x100));
        assert_eq!(f.to_string(), "100#R");
    }
}
