//! Two emulated CANopen CiA 402 wheel drives behind [`DriveEmulator`]: NMT,
//! the SDO server over [`DriveObjects`], PDOs by their configured mapping,
//! SYNC, heartbeat, EMCY, the CiA 402 power state machine and an RPDO
//! deadline.
//!
//! Algorithm, per drive:
//! - NMT: reset communication (or node) restores the communication
//!   defaults and sends the boot-up message, then pre-operational; start →
//!   operational; stop / pre-operational leave it (an enabled drive then
//!   quick-stops, as abort option 3 says). PDOs only flow in operational.
//! - RPDO1, decoded by its mapping: synchronous transmission types are
//!   acted on at the next SYNC, 254/255 at once. A wrong length is counted
//!   and answered with EMCY 0x8210 ("PDO not processed, length error").
//! - The controlword drives [`drive_transition`]; the wheel turns only in
//!   operation enabled, at the target velocity through [`WheelScale`].
//! - RPDO deadline (0x1400 sub 5, if non-zero): no RPDO for that long while
//!   operation enabled → fault, EMCY 0x8250 ("RPDO timeout").
//! - TPDOs: synchronous ones after each SYNC; asynchronous ones when the
//!   node asks for encoder and status frames (`[can]` rates).
//! - Heartbeat at 0x1017's period in every NMT state but the boot-up.
//!
//! Invariants: pure (caller-given time); no allocation per call (a fixed
//! output queue; frames past it are dropped and counted).

use super::cia402_od::DriveObjects;
use super::emulator::{DriveEmulator, index};
use crate::clock::Time;
use crate::protocol::can::cia402::emcy::{Emcy, encode_emcy};
use crate::protocol::can::cia402::nmt::{self, NmtCommand, NmtState, decode_nmt, encode_heartbeat};
use crate::protocol::can::cia402::power::{PowerState, drive_transition};
use crate::protocol::can::cia402::sdo_server::SdoServer;
use crate::protocol::can::cia402::units::WheelScale;
use crate::protocol::can::{
    CanConfig, DecodeError, DeviceCodec, DriverCommand, DriverState, EncodeError, Frame, WheelSide,
};
use std::time::Duration;

const QUEUE: usize = 16;
/// EMCY: PDO not processed due to length error.
pub(crate) const EMCY_PDO_LENGTH: u16 = 0x8210;
/// EMCY: RPDO timeout.
pub(crate) const EMCY_RPDO_TIMEOUT: u16 = 0x8250;
/// Statusword bit 9 (remote), always set by the emulated drive.
const SW_REMOTE: u16 = 1 << 9;

/// One emulated drive.
#[derive(Debug, Clone)]
pub(crate) struct Cia402Drive {
    od: DriveObjects,
    sdo: SdoServer,
    nmt: Option<NmtState>,
    power: PowerState,
    pending: Option<[u8; 8]>,
    last_rpdo: Option<Time>,
    next_heartbeat: Option<Time>,
    scale: WheelScale,
    queue: [Frame; QUEUE],
    queued: usize,
    /// RPDOs rejected for their length.
    pub rejected: u32,
    /// Frames dropped because the queue was full.
    pub dropped: u32,
}

impl Cia402Drive {
    /// A powered, not yet booted drive (it boots on the first NMT reset).
    pub(crate) fn new(node: u8, scale: WheelScale) -> Self {
        Cia402Drive {
            od: DriveObjects::new(node),
            sdo: SdoServer::new(node),
            nmt: None,
            power: PowerState::SwitchOnDisabled,
            pending: None,
            last_rpdo: None,
            next_heartbeat: None,
            scale,
            queue: [Frame::default(); QUEUE],
            queued: 0,
            rejected: 0,
            dropped: 0,
        }
    }

    fn push(&mut self, f: Frame) {
        if let Some(slot) = self.queue.get_mut(self.queued) {
            *slot = f;
            self.queued += 1;
        } else {
            self.dropped += 1;
        }
    }

    #[cfg(test)]
    /// The CiA 402 state.
    pub(crate) fn power(&self) -> PowerState {
        self.power
    }

    #[cfg(test)]
    /// The objects (for tests).
    pub(crate) fn objects(&self) -> &DriveObjects {
        &self.od
    }

    fn operational(&self) -> bool {
        self.nmt == Some(NmtState::Operational)
    }

    fn set_power(&mut self, p: PowerState) {
        self.power = p;
        self.od.statusword = p.statusword_bits() | SW_REMOTE;
    }

    fn fault(&mut self, code: u16) {
        self.set_power(PowerState::Fault);
        self.od.error_register |= 0x11;
        let e = Emcy {
            error_code: code,
            error_register: self.od.error_register,
            manufacturer: [0; 5],
        };
        self.push(encode_emcy(self.od.node, &e));
    }

    fn leave_operational(&mut self, to: NmtState) {
        if self.power == PowerState::OperationEnabled {
            self.set_power(PowerState::QuickStopActive);
        }
        self.nmt = Some(to);
    }

    fn on_nmt(&mut self, cmd: NmtCommand, now: Time) {
        match cmd {
            NmtCommand::ResetCommunication | NmtCommand::ResetNode => {
                if cmd == NmtCommand::ResetNode {
                    self.od = DriveObjects::new(self.od.node);
                    self.set_power(PowerState::SwitchOnDisabled);
                }
                self.leave_operational(NmtState::PreOperational);
                self.od.reset_communication();
                self.sdo = SdoServer::new(self.od.node);
                self.pending = None;
                self.push(encode_heartbeat(self.od.node, NmtState::BootUp));
                self.next_heartbeat = Some(now);
            }
            NmtCommand::Start => {
                self.nmt = Some(NmtState::Operational);
                self.last_rpdo = Some(now);
            }
            NmtCommand::Stop => self.leave_operational(NmtState::Stopped),
            NmtCommand::PreOperational => self.leave_operational(NmtState::PreOperational),
        }
    }

    fn apply_rpdo(&mut self, data: [u8; 8]) {
        let mut at = 0usize;
        let rpdo = self.od.rpdo;
        for &e in rpdo.entries() {
            let n = usize::from((e & 0xFF) as u8 / 8);
            let mut b = [0u8; 4];
            b[..n].copy_from_slice(&data[at..at + n]);
            let v = u32::from_le_bytes(b);
            match (e >> 16) as u16 {
                0x6040 => {
                    let prev = self.od.controlword;
                    self.od.controlword = v as u16;
                    let next = drive_transition(self.power, v as u16, prev);
                    if self.power == PowerState::Fault && next != PowerState::Fault {
                        self.od.error_register = 0;
                        let reset = Emcy::default();
                        self.push(encode_emcy(self.od.node, &reset));
                    }
                    self.set_power(next);
                }
                0x60FF => self.od.target_velocity = v as i32,
                _ => {}
            }
            at += n;
        }
    }

    fn rpdo_len(&self) -> usize {
        self.od
            .rpdo
            .entries()
            .iter()
            .map(|e| usize::from((e & 0xFF) as u8 / 8))
            .sum()
    }

    fn tpdo(&self, k: usize) -> Option<Frame> {
        let p = self.od.tpdo[k];
        if !self.operational() || !p.valid() {
            return None;
        }
        let mut d = [0u8; 8];
        let mut at = 0usize;
        for &e in p.entries() {
            let (v, n) = self.od.mapped_value(e)?;
            if at + n > 8 {
                return None;
            }
            d[at..at + n].copy_from_slice(&v.to_le_bytes()[..n]);
            at += n;
        }
        Frame::standard(p.id(), &d[..at])
    }

    /// A frame from the bus at `now`.
    pub(crate) fn on_frame(&mut self, f: &Frame, now: Time) {
        let Some(id) = f.std_id() else { return };
        if f.is_remote() {
            return;
        }
        let node = self.od.node;
        if id == nmt::NMT_ID {
            if let Ok((cmd, n)) = decode_nmt(f)
                && (n == 0 || n == node)
            {
                self.on_nmt(cmd, now);
            }
            return;
        }
        if self.nmt.is_none() || self.nmt == Some(NmtState::Stopped) {
            return;
        }
        if id == nmt::sdo_rx_id(node) {
            let mut od = self.od;
            if let Some(a) = self.sdo.on_request(f, &mut od) {
                self.push(a);
            }
            self.od = od;
            return;
        }
        if !self.operational() {
            return;
        }
        if id == nmt::SYNC_ID {
            if let Some(d) = self.pending.take() {
                self.apply_rpdo(d);
            }
            for k in 0..2 {
                if self.od.tpdo[k].synchronous()
                    && let Some(t) = self.tpdo(k)
                {
                    self.push(t);
                }
            }
            return;
        }
        let rpdo = self.od.rpdo;
        if rpdo.valid() && id == rpdo.id() {
            if f.payload().len() != self.rpdo_len() {
                self.rejected += 1;
                let e = Emcy {
                    error_code: EMCY_PDO_LENGTH,
                    error_register: self.od.error_register | 0x10,
                    manufacturer: [0; 5],
                };
                self.push(encode_emcy(node, &e));
                return;
            }
            self.last_rpdo = Some(now);
            if rpdo.synchronous() {
                self.pending = Some(f.data);
            } else {
                self.apply_rpdo(f.data);
            }
        }
    }

    /// Deadlines and the heartbeat at `now`.
    pub(crate) fn tick(&mut self, now: Time) {
        let deadline = self.od.rpdo.timer_ms;
        if deadline > 0
            && self.power == PowerState::OperationEnabled
            && self
                .last_rpdo
                .is_some_and(|t| now.saturating_since(t) > Duration::from_millis(deadline.into()))
        {
            self.fault(EMCY_RPDO_TIMEOUT);
        }
        let period = self.od.heartbeat_ms;
        if let (Some(state), Some(due)) = (self.nmt, self.next_heartbeat)
            && period > 0
            && now >= due
        {
            self.push(encode_heartbeat(self.od.node, state));
            self.next_heartbeat = Some(now + Duration::from_millis(period.into()));
        } else if self.nmt.is_some() && self.next_heartbeat.is_none() {
            self.next_heartbeat = Some(now);
        }
    }

    /// Sends the queued frames through `out`.
    pub(crate) fn drain(&mut self, out: &mut dyn FnMut(&Frame)) {
        for f in &self.queue[..self.queued] {
            out(f);
        }
        self.queued = 0;
    }

    /// The wheel velocity the drive's loop tracks, rad/s.
    pub(crate) fn command_radps(&self) -> f64 {
        if self.power == PowerState::OperationEnabled && self.operational() {
            self.scale.wheel_radps(self.od.target_velocity)
        } else {
            0.0
        }
    }

    /// Takes the plant's wheel angle and velocity; the asynchronous TPDO
    /// `k` (0: position and velocity, 1: statusword), if it is one.
    pub(crate) fn feedback(
        &mut self,
        position_rad: f64,
        velocity_radps: f64,
        k: usize,
    ) -> Option<Frame> {
        let per_count = self.scale.wheel_rad(1);
        self.od.position = (position_rad / per_count).round() as i32;
        self.od.velocity = self.scale.velocity_units(velocity_radps).unwrap_or(0);
        if self.od.tpdo[k].synchronous() {
            return None;
        }
        self.tpdo(k)
    }
}

/// The two drives of `[can] profile = "cia402"`.
#[derive(Debug, Clone)]
pub struct Cia402Drives {
    drives: [Cia402Drive; 2],
}

impl Cia402Drives {
    /// The drives of `c` (node ids and scaling from `[can]`).
    pub fn new(c: &CanConfig) -> Self {
        let k = &c.cia402;
        let drive = |w: crate::protocol::can::WheelParams| {
            let scale = WheelScale::new(
                k.velocity_unit,
                k.velocity_per_unit,
                c.encoder_counts_per_rev,
                w.gear_ratio,
                w.invert,
            );
            Cia402Drive::new(w.node_id, scale)
        };
        Cia402Drives {
            drives: [drive(c.left.params()), drive(c.right.params())],
        }
    }

    #[cfg(test)]
    /// One drive.
    pub(crate) fn drive(&self, side: WheelSide) -> &Cia402Drive {
        &self.drives[index(side)]
    }
}

impl DriveEmulator for Cia402Drives {
    fn on_command(&mut self, _cmd: Result<Option<DriverCommand>, DecodeError>, _now: Time) {}

    fn on_frame(&mut self, f: &Frame, now: Time) {
        for d in &mut self.drives {
            d.on_frame(f, now);
        }
    }

    fn tick(&mut self, now: Time) {
        for d in &mut self.drives {
            d.tick(now);
        }
    }

    fn emit(&mut self, out: &mut dyn FnMut(&Frame)) {
        for d in &mut self.drives {
            d.drain(out);
        }
    }

    fn command_radps(&self) -> [f64; 2] {
        [
            self.drives[0].command_radps(),
            self.drives[1].command_radps(),
        ]
    }

    fn states(&self) -> [DriverState; 2] {
        self.drives.each_ref().map(|d| match d.nmt {
            Some(NmtState::Operational) => d.power.driver_state(),
            _ => DriverState::Init,
        })
    }

    fn encoder_frame(
        &mut self,
        _dev: &DeviceCodec,
        side: WheelSide,
        position_rad: f64,
        velocity_radps: f64,
    ) -> Result<Frame, EncodeError> {
        self.drives[index(side)]
            .feedback(position_rad, velocity_radps, 0)
            .ok_or(EncodeError::NotInProfile {
                what: "an asynchronous TPDO1 now",
            })
    }

    fn status_frame(&mut self, _dev: &DeviceCodec, side: WheelSide) -> Result<Frame, EncodeError> {
        let d = &self.drives[index(side)];
        if d.od.tpdo[1].synchronous() {
            return Err(EncodeError::NotInProfile {
                what: "an asynchronous TPDO2 now",
            });
        }
        d.tpdo(1).ok_or(EncodeError::NotInProfile {
            what: "TPDO2 (not operational or off)",
        })
    }
}

#[cfg(test)]
#[path = "cia402_tests.rs"]
mod tests;
