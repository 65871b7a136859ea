//! The object dictionary of the emulated CiA 402 drive: communication
//! parameters (PDOs, heartbeat), the drive objects, and the checks a real
//! drive makes on every SDO write.
//!
//! Rules (CiA 301 §7.4.8, as common drives apply them): a PDO mapping is
//! changed only while its count is 0; a count must fit the PDO (≤ 64 bits)
//! and name mappable objects (RPDO: controlword, target velocity; TPDO:
//! statusword, position and velocity actual); a write with the wrong length
//! aborts 0x06070010; read-only objects abort 0x06010002; unknown objects
//! 0x06020000, unknown sub-indices 0x06090011. Only modes 3 and 9 are
//! supported (0x06090030 otherwise). A reset of communication restores the
//! communication parameters' defaults (RPDO1 maps the controlword only,
//! TPDO2 is off, no heartbeat), so the host's configuration is needed.
//!
//! Invariants: pure, fixed size, no allocation.

use crate::protocol::can::cia402::abort;
use crate::protocol::can::cia402::nmt::{rpdo_id, tpdo_id};
use crate::protocol::can::cia402::pdo::{self, map_entry};
use crate::protocol::can::cia402::plan::COB_INVALID;
use crate::protocol::can::cia402::sdo::SDO_MAX_LEN;
use crate::protocol::can::cia402::sdo_server::ObjectDictionary;

/// The device name 0x1008 (long enough for a segmented upload).
pub(crate) const DEVICE_NAME: &[u8] = b"phonotaxis sim-node CiA 402 drive";

/// One PDO's communication and mapping parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PdoParams {
    /// COB-ID (bit 31: not valid).
    pub cob: u32,
    /// Transmission type.
    pub tx_type: u8,
    /// Event timer (TPDO) or deadline (RPDO), ms; 0 = off.
    pub timer_ms: u16,
    /// Mapping entries.
    pub map: [u32; 8],
    /// Entries in use.
    pub count: u8,
}

impl PdoParams {
    fn new(cob: u32, first: u32) -> Self {
        let mut map = [0; 8];
        map[0] = first;
        PdoParams {
            cob,
            tx_type: 0xFF,
            timer_ms: 0,
            map,
            count: 1,
        }
    }

    /// Whether the PDO is valid (enabled).
    pub(crate) fn valid(&self) -> bool {
        self.cob & COB_INVALID == 0
    }

    /// The 11-bit identifier.
    pub(crate) fn id(&self) -> u16 {
        (self.cob & 0x7FF) as u16
    }

    /// The mapped entries.
    pub(crate) fn entries(&self) -> &[u32] {
        &self.map[..usize::from(self.count.min(8))]
    }

    /// Whether the PDO is sent/acted on at SYNC.
    pub(crate) fn synchronous(&self) -> bool {
        self.tx_type <= 240
    }
}

/// The drive's objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct DriveObjects {
    /// Node id.
    pub node: u8,
    /// RPDO1.
    pub rpdo: PdoParams,
    /// TPDO1, TPDO2.
    pub tpdo: [PdoParams; 2],
    /// Heartbeat producer time 0x1017, ms.
    pub heartbeat_ms: u16,
    /// Abort connection option code 0x6007.
    pub abort_option: i16,
    /// Mode of operation 0x6060.
    pub mode: i8,
    /// Controlword 0x6040 (last received).
    pub controlword: u16,
    /// Statusword 0x6041.
    pub statusword: u16,
    /// Target velocity 0x60FF.
    pub target_velocity: i32,
    /// Position actual 0x6064.
    pub position: i32,
    /// Velocity actual 0x606C.
    pub velocity: i32,
    /// Error register 0x1001.
    pub error_register: u8,
}

fn le(v: u32, n: usize, out: &mut [u8; SDO_MAX_LEN]) -> usize {
    out[..n].copy_from_slice(&v.to_le_bytes()[..n]);
    n
}

impl DriveObjects {
    /// The objects after power-on of `node`.
    pub(crate) fn new(node: u8) -> Self {
        let mut o = DriveObjects {
            node,
            rpdo: PdoParams::new(0, 0),
            tpdo: [PdoParams::new(0, 0); 2],
            heartbeat_ms: 0,
            abort_option: 1,
            mode: 0,
            controlword: 0,
            statusword: 0,
            target_velocity: 0,
            position: 0,
            velocity: 0,
            error_register: 0,
        };
        o.reset_communication();
        o
    }

    /// Restores the communication parameters' defaults.
    pub(crate) fn reset_communication(&mut self) {
        let n = self.node;
        self.rpdo = PdoParams::new(u32::from(rpdo_id(1, n)), map_entry(pdo::CONTROLWORD, 0, 16));
        self.tpdo = [
            PdoParams::new(u32::from(tpdo_id(1, n)), map_entry(pdo::STATUSWORD, 0, 16)),
            PdoParams::new(
                u32::from(tpdo_id(2, n)) | COB_INVALID,
                map_entry(pdo::STATUSWORD, 0, 16),
            ),
        ];
        self.heartbeat_ms = 0;
    }

    /// The value and byte length of a mappable object.
    pub(crate) fn mapped_value(&self, entry: u32) -> Option<(u32, usize)> {
        let v = match (entry >> 16) as u16 {
            pdo::CONTROLWORD => u32::from(self.controlword),
            pdo::STATUSWORD => u32::from(self.statusword),
            pdo::TARGET_VELOCITY => self.target_velocity as u32,
            pdo::POSITION_ACTUAL => self.position as u32,
            pdo::VELOCITY_ACTUAL => self.velocity as u32,
            _ => return None,
        };
        Some((v, usize::from((entry & 0xFF) as u8 / 8)))
    }

    fn pdo_mut(&mut self, index: u16) -> Option<(&mut PdoParams, bool)> {
        match index {
            0x1400 | 0x1600 => Some((&mut self.rpdo, true)),
            0x1800 | 0x1A00 => Some((&mut self.tpdo[0], false)),
            0x1801 | 0x1A01 => Some((&mut self.tpdo[1], false)),
            _ => None,
        }
    }
}

fn mappable(entry: u32, rx: bool) -> bool {
    let index = (entry >> 16) as u16;
    let ok = if rx {
        matches!(index, pdo::CONTROLWORD | pdo::TARGET_VELOCITY)
    } else {
        matches!(
            index,
            pdo::STATUSWORD | pdo::POSITION_ACTUAL | pdo::VELOCITY_ACTUAL
        )
    };
    let bits = entry & 0xFF;
    let want = if matches!(index, pdo::CONTROLWORD | pdo::STATUSWORD) {
        16
    } else {
        32
    };
    ok && (entry >> 8) & 0xFF == 0 && bits == want
}

fn value_of(data: &[u8], len: usize) -> Result<u32, u32> {
    if data.len() != len {
        return Err(abort::LENGTH_MISMATCH);
    }
    let mut b = [0u8; 4];
    b[..len].copy_from_slice(data);
    Ok(u32::from_le_bytes(b))
}

impl ObjectDictionary for DriveObjects {
    fn read(&self, index: u16, sub: u8, out: &mut [u8; SDO_MAX_LEN]) -> Result<usize, u32> {
        let pdo = |p: &PdoParams, comm: bool, out: &mut [u8; SDO_MAX_LEN]| match (comm, sub) {
            (true, 0) => Ok(le(5, 1, out)),
            (true, 1) => Ok(le(p.cob, 4, out)),
            (true, 2) => Ok(le(p.tx_type.into(), 1, out)),
            (true, 5) => Ok(le(p.timer_ms.into(), 2, out)),
            (false, 0) => Ok(le(p.count.into(), 1, out)),
            (false, 1..=8) => Ok(le(p.map[usize::from(sub - 1)], 4, out)),
            _ => Err(abort::NO_SUBINDEX),
        };
        match (index, sub) {
            (0x1000, 0) => Ok(le(0x0002_0192, 4, out)),
            (0x1001, 0) => Ok(le(self.error_register.into(), 1, out)),
            (0x1008, 0) => {
                out[..DEVICE_NAME.len()].copy_from_slice(DEVICE_NAME);
                Ok(DEVICE_NAME.len())
            }
            (0x1017, 0) => Ok(le(self.heartbeat_ms.into(), 2, out)),
            (0x1400, _) => pdo(&self.rpdo, true, out),
            (0x1600, _) => pdo(&self.rpdo, false, out),
            (0x1800, _) => pdo(&self.tpdo[0], true, out),
            (0x1801, _) => pdo(&self.tpdo[1], true, out),
            (0x1A00, _) => pdo(&self.tpdo[0], false, out),
            (0x1A01, _) => pdo(&self.tpdo[1], false, out),
            (0x6007, 0) => Ok(le(u32::from(self.abort_option as u16), 2, out)),
            (0x6040, 0) => Ok(le(self.controlword.into(), 2, out)),
            (0x6041, 0) => Ok(le(self.statusword.into(), 2, out)),
            (0x6060, 0) | (0x6061, 0) => Ok(le(u32::from(self.mode as u8), 1, out)),
            (0x6064, 0) => Ok(le(self.position as u32, 4, out)),
            (0x606C, 0) => Ok(le(self.velocity as u32, 4, out)),
            (0x60FF, 0) => Ok(le(self.target_velocity as u32, 4, out)),
            (0x1000 | 0x1001 | 0x1008 | 0x1017 | 0x6007 | 0x6040 | 0x6041, _)
            | (0x6060 | 0x6061 | 0x6064 | 0x606C | 0x60FF, _) => Err(abort::NO_SUBINDEX),
            _ => Err(abort::NO_OBJECT),
        }
    }

    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
        match (index, sub) {
            (0x1017, 0) => self.heartbeat_ms = value_of(data, 2)? as u16,
            (0x6007, 0) => self.abort_option = value_of(data, 2)? as u16 as i16,
            (0x6040, 0) => self.controlword = value_of(data, 2)? as u16,
            (0x60FF, 0) => self.target_velocity = value_of(data, 4)? as i32,
            (0x6060, 0) => {
                let m = value_of(data, 1)? as u8 as i8;
                if m != 3 && m != 9 {
                    return Err(abort::INVALID_VALUE);
                }
                self.mode = m;
            }
            (0x1000 | 0x1001 | 0x1008 | 0x6041 | 0x6061 | 0x6064 | 0x606C, 0) => {
                return Err(abort::READ_ONLY);
            }
            (0x1400 | 0x1800 | 0x1801, _) => {
                let (p, _) = self.pdo_mut(index).ok_or(abort::NO_OBJECT)?;
                match sub {
                    1 => {
                        let v = value_of(data, 4)?;
                        if v & 0x7FF != p.cob & 0x7FF && p.valid() && v & COB_INVALID == 0 {
                            return Err(abort::INVALID_VALUE);
                        }
                        p.cob = v;
                    }
                    2 => p.tx_type = value_of(data, 1)? as u8,
                    5 => p.timer_ms = value_of(data, 2)? as u16,
                    0 => return Err(abort::READ_ONLY),
                    _ => return Err(abort::NO_SUBINDEX),
                }
            }
            (0x1600 | 0x1A00 | 0x1A01, _) => {
                let (p, rx) = self.pdo_mut(index).ok_or(abort::NO_OBJECT)?;
                match sub {
                    0 => {
                        let n = value_of(data, 1)? as u8;
                        let bits: u32 = p.map[..usize::from(n.min(8))]
                            .iter()
                            .map(|e| e & 0xFF)
                            .sum();
                        if n > 8 || bits > 64 {
                            return Err(0x0604_0042);
                        }
                        if n > 0 && !p.map[..usize::from(n)].iter().all(|&e| mappable(e, rx)) {
                            return Err(0x0604_0041);
                        }
                        p.count = n;
                    }
                    1..=8 => {
                        let e = value_of(data, 4)?;
                        if p.count != 0 || p.valid() {
                            return Err(abort::DEVICE_STATE);
                        }
                        if !mappable(e, rx) {
                            return Err(0x0604_0041);
                        }
                        p.map[usize::from(sub - 1)] = e;
                    }
                    _ => return Err(abort::NO_SUBINDEX),
                }
            }
            (0x1017 | 0x6007 | 0x6040 | 0x60FF | 0x6060, _) => return Err(abort::NO_SUBINDEX),
            _ => return Err(abort::NO_OBJECT),
        }
        Ok(())
    }
}
