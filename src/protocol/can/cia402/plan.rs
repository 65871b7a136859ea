//! The SDO writes that configure one drive at boot, in order, with what is
//! read back to check each of them.
//!
//! Order (CiA 301 §7.4.8: a PDO is disabled before its mapping changes):
//! mode of operation 0x6060; for RPDO1, TPDO1 and TPDO2 in turn: COB-ID
//! with the invalid bit, transmission type, (TPDO) event timer, mapping
//! count 0, the entries, the count, the COB-ID without the invalid bit;
//! heartbeat producer time 0x1017; then the drive's own communication
//! timeout where the device offers one (optional: RPDO1 deadline 0x1400
//! sub 5 and abort-connection option 0x6007 = quick stop).
//!
//! Transmission types: in cyclic synchronous velocity (mode 9) the RPDO is
//! acted on at the next SYNC (type 1) and the TPDOs are sent on every SYNC
//! (type 1); in profile velocity (mode 3) the RPDO acts at once and the
//! TPDOs are sent on their event timer (type 0xFF).
//!
//! Invariants: pure, fixed capacity, no allocation.

use super::config::{Cia402Config, MODE_CYCLIC_SYNC_VELOCITY};
use super::nmt::{rpdo_id, tpdo_id};
use super::pdo::{MODES_OF_OPERATION, RPDO1_MAP, TPDO1_MAP, TPDO2_MAP};

/// Most writes in a plan.
pub(crate) const PLAN_CAPACITY: usize = 40;

/// CiA 301 COB-ID bit 31: PDO not valid.
pub(crate) const COB_INVALID: u32 = 0x8000_0000;
/// The COB-ID bits compared on read-back (bit 30 "no RTR" and bit 29 are
/// the device's to choose).
pub(crate) const COB_COMPARE: u32 = 0x8000_07FF;

/// One configuration write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Write {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// Value, little-endian on the wire.
    pub value: u32,
    /// Length in bytes (1, 2 or 4).
    pub len: u8,
    /// Bits compared on read-back (0 = not read back).
    pub compare: u32,
    /// A device that does not offer the object may skip it.
    pub optional: bool,
    /// What it is, for messages.
    pub what: &'static str,
}

impl Write {
    const fn new(index: u16, sub: u8, value: u32, len: u8, what: &'static str) -> Write {
        let compare = match len {
            1 => 0xFF,
            2 => 0xFFFF,
            _ => 0xFFFF_FFFF,
        };
        Write {
            index,
            sub,
            value,
            len,
            compare,
            optional: false,
            what,
        }
    }

    /// The value's bytes on the wire.
    pub(crate) fn bytes(&self) -> ([u8; 4], usize) {
        (self.value.to_le_bytes(), usize::from(self.len))
    }
}

/// The ordered writes of one node.
#[derive(Debug, Clone)]
pub(crate) struct ConfigPlan {
    writes: [Write; PLAN_CAPACITY],
    len: usize,
}

impl ConfigPlan {
    /// The plan for `node` with `c`; `rpdo_timeout_ms` is the drive-side
    /// setpoint deadline (`[can] setpoint_timeout_s`).
    pub(crate) fn new(node: u8, c: &Cia402Config, rpdo_timeout_ms: u16) -> ConfigPlan {
        let mut p = ConfigPlan {
            writes: [Write::new(0, 0, 0, 1, ""); PLAN_CAPACITY],
            len: 0,
        };
        let sync = c.mode == MODE_CYCLIC_SYNC_VELOCITY;
        p.push(Write::new(
            MODES_OF_OPERATION,
            0,
            u32::from(c.mode as u8),
            1,
            "mode of operation",
        ));
        let rx_type = if sync { 1 } else { 0xFF };
        p.pdo(
            0x1400,
            0x1600,
            u32::from(rpdo_id(1, node)),
            rx_type,
            None,
            &RPDO1_MAP,
        );
        let tx_type = if sync { 1 } else { 0xFF };
        let timer = (!sync).then_some(c.tpdo_period_ms);
        p.pdo(
            0x1800,
            0x1A00,
            u32::from(tpdo_id(1, node)),
            tx_type,
            timer,
            &TPDO1_MAP,
        );
        p.pdo(
            0x1801,
            0x1A01,
            u32::from(tpdo_id(2, node)),
            tx_type,
            timer,
            &TPDO2_MAP,
        );
        p.push(Write::new(
            0x1017,
            0,
            u32::from(c.heartbeat_period_ms),
            2,
            "heartbeat producer time",
        ));
        p.push(Write {
            optional: true,
            ..Write::new(0x1400, 5, u32::from(rpdo_timeout_ms), 2, "RPDO1 deadline")
        });
        p.push(Write {
            optional: true,
            ..Write::new(0x6007, 0, 3, 2, "abort connection option: quick stop")
        });
        p
    }

    fn pdo(
        &mut self,
        comm: u16,
        map: u16,
        cob: u32,
        tx_type: u32,
        timer_ms: Option<u16>,
        entries: &[u32],
    ) {
        let compare_cob = |w: Write| Write {
            compare: COB_COMPARE,
            ..w
        };
        self.push(compare_cob(Write::new(
            comm,
            1,
            cob | COB_INVALID,
            4,
            "PDO COB-ID (off)",
        )));
        self.push(Write::new(comm, 2, tx_type, 1, "PDO transmission type"));
        if let Some(t) = timer_ms {
            self.push(Write::new(comm, 5, u32::from(t), 2, "PDO event timer"));
        }
        self.push(Write::new(map, 0, 0, 1, "PDO mapping count (clear)"));
        for (k, &e) in entries.iter().enumerate() {
            self.push(Write::new(map, k as u8 + 1, e, 4, "PDO mapping entry"));
        }
        self.push(Write::new(
            map,
            0,
            entries.len() as u32,
            1,
            "PDO mapping count",
        ));
        self.push(compare_cob(Write::new(comm, 1, cob, 4, "PDO COB-ID (on)")));
    }

    fn push(&mut self, w: Write) {
        if let Some(slot) = self.writes.get_mut(self.len) {
            *slot = w;
            self.len += 1;
        }
    }

    /// The writes in order.
    pub(crate) fn writes(&self) -> &[Write] {
        &self.writes[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sync_mode_plan_maps_the_pdos_with_synchronous_types() {
        let p = ConfigPlan::new(3, &Cia402Config::default(), 100);
        let w = p.writes();
        assert_eq!((w[0].index, w[0].value, w[0].len), (0x6060, 9, 1));
        let find = |i, s| {
            w.iter()
                .filter(|x| (x.index, x.sub) == (i, s))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            find(0x1400, 1).iter().map(|x| x.value).collect::<Vec<_>>(),
            [0x8000_0203, 0x203]
        );
        assert_eq!(find(0x1400, 2)[0].value, 1);
        assert_eq!(find(0x1A00, 1)[0].value, 0x6064_0020);
        assert_eq!(find(0x1A00, 2)[0].value, 0x606C_0020);
        assert_eq!(find(0x1A01, 1)[0].value, 0x6041_0010);
        assert_eq!(find(0x1801, 1)[1].value, 0x283);
        assert!(find(0x1800, 5).is_empty(), "no event timer in sync mode");
        assert_eq!(find(0x1017, 0)[0].value, 50);
        assert!(find(0x6007, 0)[0].optional && find(0x1400, 5)[0].optional);
        assert!(w.len() <= PLAN_CAPACITY);
        // Every mapping is cleared before it is written and counted after.
        let counts: Vec<u32> = find(0x1600, 0).iter().map(|x| x.value).collect();
        assert_eq!(counts, [0, 2]);
    }

    #[test]
    fn profile_velocity_plan_uses_event_timers() {
        let c = Cia402Config {
            mode: 3,
            tpdo_period_ms: 20,
            ..Cia402Config::default()
        };
        let p = ConfigPlan::new(1, &c, 100);
        let w = p.writes();
        assert_eq!(w[0].value, 3);
        let t: Vec<_> = w
            .iter()
            .filter(|x| x.sub == 5 && x.index >= 0x1800)
            .collect();
        assert_eq!(t.len(), 2);
        assert!(t.iter().all(|x| x.value == 20));
        assert!(
            w.iter()
                .filter(|x| x.sub == 2 && x.index & 0xFF00 != 0x1600 && x.index & 0xFF00 != 0x1A00)
                .all(|x| x.value == 0xFF)
        );
    }
}
