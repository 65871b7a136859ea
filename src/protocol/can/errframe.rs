//! Linux CAN error frames (linux/can/error.h) classified into bus events.
//!
//! Purpose: the kernel reports controller and bus trouble as frames with
//! [`CAN_ERR_FLAG`](super::CAN_ERR_FLAG) set in `can_id`, delivered only for the classes enabled
//! with `setsockopt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, mask)`. Without that
//! mask a daemon never sees bus-off at all. [`RECOMMENDED_ERR_MASK`] is the
//! mask the daemon should set; [`classify`] turns a frame into
//! [`BusErrors`], whose [`BusErrors::is_fault`] says whether the daemon must
//! go to `fault` (bus-off, error-passive) and [`BusErrors::is_recovery`]
//! whether the controller came back (restarted, error-active again) — after
//! which the daemon stays disarmed until `start`.
//!
//! Layout: the class bits are in `can_id & CAN_ERR_MASK`; `data[1]` holds
//! controller details, `data[2..4]` protocol-violation type and location,
//! `data[4]` transceiver status, `data[6..8]` the TX/RX error counters when
//! [`CAN_ERR_CNT`] is set. Missing bytes (a DLC below 8) read as zero.

use super::frame::Frame;

/// The class bits of an error frame's `can_id`.
pub(crate) const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
/// TX timeout (by netdevice driver).
pub(crate) const CAN_ERR_TX_TIMEOUT: u32 = 0x0000_0001;
/// Lost arbitration (`data[0]`: bit).
pub(crate) const CAN_ERR_LOSTARB: u32 = 0x0000_0002;
/// Controller problems (`data[1]`).
pub const CAN_ERR_CRTL: u32 = 0x0000_0004;
/// Protocol violations (`data[2..4]`).
pub(crate) const CAN_ERR_PROT: u32 = 0x0000_0008;
/// Transceiver status (`data[4]`).
pub(crate) const CAN_ERR_TRX: u32 = 0x0000_0010;
/// No acknowledge on transmission.
pub(crate) const CAN_ERR_ACK: u32 = 0x0000_0020;
/// Bus off.
pub const CAN_ERR_BUSOFF: u32 = 0x0000_0040;
/// Bus error (may flood).
pub const CAN_ERR_BUSERROR: u32 = 0x0000_0080;
/// Controller restarted.
pub const CAN_ERR_RESTARTED: u32 = 0x0000_0100;
/// TX/RX error counters in `data[6]`/`data[7]`.
pub(crate) const CAN_ERR_CNT: u32 = 0x0000_0200;

/// `data[1]`: RX buffer overflow.
pub(crate) const CAN_ERR_CRTL_RX_OVERFLOW: u8 = 0x01;
/// `data[1]`: TX buffer overflow.
pub(crate) const CAN_ERR_CRTL_TX_OVERFLOW: u8 = 0x02;
/// `data[1]`: reached warning level for RX errors.
pub const CAN_ERR_CRTL_RX_WARNING: u8 = 0x04;
/// `data[1]`: reached warning level for TX errors.
pub const CAN_ERR_CRTL_TX_WARNING: u8 = 0x08;
/// `data[1]`: reached error-passive status RX.
pub(crate) const CAN_ERR_CRTL_RX_PASSIVE: u8 = 0x10;
/// `data[1]`: reached error-passive status TX.
pub(crate) const CAN_ERR_CRTL_TX_PASSIVE: u8 = 0x20;
/// `data[1]`: recovered to error-active state.
pub(crate) const CAN_ERR_CRTL_ACTIVE: u8 = 0x40;

/// The error classes the daemon should subscribe to. Bus errors, protocol
/// violations, lost arbitration and missing ACKs are left out: they can
/// arrive once per frame, and the error counters they drive show up as
/// warning / passive / bus-off transitions anyway.
pub const RECOMMENDED_ERR_MASK: u32 =
    CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_TRX | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED;

/// The controller's fault-confinement state, most severe last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BusState {
    /// Normal operation.
    ErrorActive,
    /// An error counter reached 96.
    ErrorWarning,
    /// An error counter reached 128: the node may no longer signal errors.
    ErrorPassive,
    /// The TX error counter passed 255: the controller left the bus.
    BusOff,
}

/// One kind of event an error frame can report (for counters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BusEvent {
    /// Bus off.
    BusOff,
    /// Error-passive reached (RX or TX).
    ErrorPassive,
    /// Warning level reached (RX or TX).
    ErrorWarning,
    /// Back to error-active.
    ErrorActive,
    /// The controller was restarted (after bus-off).
    Restarted,
    /// Controller RX overflow: frames were lost.
    RxOverflow,
    /// Controller TX overflow.
    TxOverflow,
    /// Transmission timed out.
    TxTimeout,
    /// Arbitration lost.
    LostArbitration,
    /// Protocol violation.
    ProtocolViolation,
    /// No ACK: nobody else on the bus.
    NoAck,
    /// Bus error.
    BusError,
    /// Transceiver reported a problem.
    Transceiver,
}

impl BusEvent {}

/// What one error frame reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BusErrors {
    /// Class bits (`can_id & CAN_ERR_MASK`).
    pub classes: u32,
    /// Controller details (`data[1]`).
    pub controller: u8,
    /// Protocol violation type (`data[2]`) and location (`data[3]`).
    pub protocol: [u8; 2],
    /// Transceiver status (`data[4]`).
    pub transceiver: u8,
    /// TX error counter, when reported.
    pub tx_error_count: Option<u8>,
    /// RX error counter, when reported.
    pub rx_error_count: Option<u8>,
}

/// Classifies an error frame; `None` when `f` is not one.
pub fn classify(f: &Frame) -> Option<BusErrors> {
    if !f.is_error() {
        return None;
    }
    let mut d = [0u8; 8];
    let p = f.payload();
    d[..p.len()].copy_from_slice(p);
    let classes = f.id & CAN_ERR_MASK;
    let counted = classes & CAN_ERR_CNT != 0;
    Some(BusErrors {
        classes,
        controller: d[1],
        protocol: [d[2], d[3]],
        transceiver: d[4],
        tx_error_count: counted.then_some(d[6]),
        rx_error_count: counted.then_some(d[7]),
    })
}

impl BusErrors {
    fn class(&self, bit: u32) -> bool {
        self.classes & bit != 0
    }

    fn crtl(&self, bits: u8) -> bool {
        self.class(CAN_ERR_CRTL) && self.controller & bits != 0
    }

    /// Whether the frame reports `event`.
    pub(crate) fn has(&self, event: BusEvent) -> bool {
        match event {
            BusEvent::BusOff => self.class(CAN_ERR_BUSOFF),
            BusEvent::ErrorPassive => self.crtl(CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE),
            BusEvent::ErrorWarning => self.crtl(CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING),
            BusEvent::ErrorActive => self.crtl(CAN_ERR_CRTL_ACTIVE),
            BusEvent::Restarted => self.class(CAN_ERR_RESTARTED),
            BusEvent::RxOverflow => self.crtl(CAN_ERR_CRTL_RX_OVERFLOW),
            BusEvent::TxOverflow => self.crtl(CAN_ERR_CRTL_TX_OVERFLOW),
            BusEvent::TxTimeout => self.class(CAN_ERR_TX_TIMEOUT),
            BusEvent::LostArbitration => self.class(CAN_ERR_LOSTARB),
            BusEvent::ProtocolViolation => self.class(CAN_ERR_PROT),
            BusEvent::NoAck => self.class(CAN_ERR_ACK),
            BusEvent::BusError => self.class(CAN_ERR_BUSERROR),
            BusEvent::Transceiver => self.class(CAN_ERR_TRX),
        }
    }

    /// The most severe fault-confinement state the frame reports, if any.
    pub(crate) fn state(&self) -> Option<BusState> {
        if self.has(BusEvent::BusOff) {
            Some(BusState::BusOff)
        } else if self.has(BusEvent::ErrorPassive) {
            Some(BusState::ErrorPassive)
        } else if self.has(BusEvent::ErrorWarning) {
            Some(BusState::ErrorWarning)
        } else if self.has(BusEvent::ErrorActive) || self.has(BusEvent::Restarted) {
            Some(BusState::ErrorActive)
        } else {
            None
        }
    }

    /// Bus-off or error-passive: the daemon goes to `fault` with zero
    /// setpoints.
    pub fn is_fault(&self) -> bool {
        matches!(
            self.state(),
            Some(BusState::BusOff | BusState::ErrorPassive)
        )
    }

    /// The controller restarted or returned to error-active. The daemon
    /// stays disarmed until the next `start`.
    pub(crate) fn is_recovery(&self) -> bool {
        !self.is_fault() && (self.has(BusEvent::Restarted) || self.has(BusEvent::ErrorActive))
    }
}

impl BusState {
    /// The state after error frame `e`, starting from `self`.
    ///
    /// Bus-off is left only by a recovery (`CAN_ERR_RESTARTED`, or the
    /// controller reporting error-active again) or by reopening the
    /// interface: a controller that is off the bus sends nothing, so a
    /// warning- or passive-level report arriving after bus-off (queued
    /// before it, or from a second controller state field) must not make it
    /// look better. Below bus-off the kernel reports decreasing error
    /// counters as the lower state, which is taken as it is. A frame
    /// reporting no state (overflow, TX timeout, ...) changes nothing.
    pub(crate) fn after(self, e: &BusErrors) -> BusState {
        if e.is_recovery() {
            return BusState::ErrorActive;
        }
        match e.state() {
            Some(s) if self == BusState::BusOff && s != BusState::BusOff => BusState::BusOff,
            Some(s) => s,
            None => self,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::frame::CAN_ERR_FLAG;
    use super::*;

    fn err(classes: u32, data: [u8; 8]) -> Frame {
        Frame {
            id: CAN_ERR_FLAG | classes,
            len: 8,
            data,
        }
    }

    #[test]
    fn data_frames_are_not_error_frames() {
        assert!(classify(&Frame::standard(0x40, &[]).unwrap()).is_none());
    }

    #[test]
    fn bus_off_is_a_fault() {
        let e = classify(&err(CAN_ERR_BUSOFF, [0; 8])).unwrap();
        assert_eq!(e.state(), Some(BusState::BusOff));
        assert!(e.is_fault());
        assert!(!e.is_recovery());
    }

    #[test]
    fn controller_states_grid() {
        let cases = [
            (CAN_ERR_CRTL_RX_WARNING, Some(BusState::ErrorWarning), false),
            (CAN_ERR_CRTL_TX_WARNING, Some(BusState::ErrorWarning), false),
            (CAN_ERR_CRTL_RX_PASSIVE, Some(BusState::ErrorPassive), true),
            (CAN_ERR_CRTL_TX_PASSIVE, Some(BusState::ErrorPassive), true),
            (CAN_ERR_CRTL_ACTIVE, Some(BusState::ErrorActive), false),
            (CAN_ERR_CRTL_RX_OVERFLOW, None, false),
            (0, None, false),
        ];
        for (bits, state, fault) in cases {
            let e = classify(&err(CAN_ERR_CRTL, [0, bits, 0, 0, 0, 0, 0, 0])).unwrap();
            assert_eq!(e.state(), state, "{bits:#x}");
            assert_eq!(e.is_fault(), fault, "{bits:#x}");
            // Without the CRTL class bit, data[1] means nothing.
            let e = classify(&err(CAN_ERR_PROT, [0, bits, 0, 0, 0, 0, 0, 0])).unwrap();
            assert_eq!(e.state(), None);
        }
        let e = classify(&err(
            CAN_ERR_CRTL,
            [0, CAN_ERR_CRTL_RX_OVERFLOW, 0, 0, 0, 0, 0, 0],
        ))
        .unwrap();
        assert!(e.has(BusEvent::RxOverflow));
    }

    #[test]
    fn restart_is_recovery_and_counters_are_read() {
        let e = classify(&err(
            CAN_ERR_RESTARTED | CAN_ERR_CNT,
            [0, 0, 0, 0, 0, 0, 12, 34],
        ))
        .unwrap();
        assert!(e.is_recovery());
        assert_eq!(e.state(), Some(BusState::ErrorActive));
        assert_eq!((e.tx_error_count, e.rx_error_count), (Some(12), Some(34)));
        let short = Frame {
            id: CAN_ERR_FLAG | CAN_ERR_CRTL,
            len: 0,
            data: [0xFF; 8],
        };
        // A short error frame reads its missing bytes as zero.
        assert_eq!(classify(&short).unwrap().controller, 0);
    }

    #[test]
    fn only_a_recovery_leaves_bus_off() {
        let warn = classify(&err(
            CAN_ERR_CRTL,
            [0, CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 0, 0],
        ))
        .unwrap();
        let passive = classify(&err(
            CAN_ERR_CRTL,
            [0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 0, 0],
        ))
        .unwrap();
        let overflow = classify(&err(
            CAN_ERR_CRTL,
            [0, CAN_ERR_CRTL_RX_OVERFLOW, 0, 0, 0, 0, 0, 0],
        ))
        .unwrap();
        let restarted = classify(&err(CAN_ERR_RESTARTED, [0; 8])).unwrap();
        let busoff = classify(&err(CAN_ERR_BUSOFF, [0; 8])).unwrap();
        let s = BusState::ErrorActive.after(&busoff);
        assert_eq!(s, BusState::BusOff);
        assert_eq!(s.after(&warn), BusState::BusOff);
        assert_eq!(s.after(&passive), BusState::BusOff);
        assert_eq!(s.after(&overflow), BusState::BusOff);
        assert_eq!(s.after(&restarted), BusState::ErrorActive);
        // Below bus-off, decreasing counters are reported as the lower state.
        assert_eq!(BusState::ErrorPassive.after(&warn), BusState::ErrorWarning);
        assert_eq!(
            BusState::ErrorWarning.after(&overflow),
            BusState::ErrorWarning
        );
    }

    #[test]
    fn recommended_mask_sees_bus_off_and_passive() {
        assert_ne!(RECOMMENDED_ERR_MASK & CAN_ERR_BUSOFF, 0);
        assert_ne!(RECOMMENDED_ERR_MASK & CAN_ERR_CRTL, 0);
        assert_ne!(RECOMMENDED_ERR_MASK & CAN_ERR_RESTARTED, 0);
        assert_eq!(RECOMMENDED_ERR_MASK & CAN_ERR_BUSERROR, 0);
    }
}
