//! Booting one CiA 402 node, as a sans-IO state machine: NMT reset
//! communication → boot-up → SDO configuration with read-back → NMT start
//! → operational heartbeat.
//!
//! Algorithm: [`BootNode::start`] sends the node-addressed NMT
//! reset-communication (no other node is touched) and waits for the
//! boot-up message. Each [`super::plan::Write`] is downloaded, then
//! uploaded and compared (on the bits the write names); an optional write
//! the device does not offer (abort "object/sub-index does not exist" or
//! "unsupported access") is skipped and counted. After the last write the
//! node gets NMT start and must send an operational heartbeat. Every
//! waiting step has a deadline (boot timeout or SDO timeout).
//!
//! Invariants: pure (caller-given time), no allocation; once failed, the
//! node stays failed until the next `start` and sends nothing more (except
//! the SDO abort of the failing transfer); the failure names node, object
//! and reason.

use super::abort::is_not_offered;
use super::config::Cia402Config;
use super::error::CanopenError;
use super::nmt::{NmtCommand, NmtState, decode_heartbeat, encode_nmt, heartbeat_id};
use super::plan::ConfigPlan;
use super::sdo::{SdoClient, SdoStep};
use crate::clock::Time;
use crate::protocol::can::Frame;
use std::time::Duration;

/// Where the node's boot stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BootStatus {
    /// Not started.
    Idle,
    /// In progress.
    Booting,
    /// Operational and configured.
    Operational,
    /// Failed; see the error.
    Failed(CanopenError),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    AwaitBootUp { since: Time },
    Writing(usize),
    Verifying(usize),
    AwaitOperational { since: Time },
    Done,
    Failed(CanopenError),
}

/// The boot of one node. See the module documentation.
#[derive(Debug, Clone)]
pub struct BootNode {
    node: u8,
    plan: ConfigPlan,
    sdo: SdoClient,
    boot_timeout: Duration,
    phase: Phase,
    skipped: u32,
}

impl BootNode {
    /// The boot of `node` with `c`; `rpdo_timeout_ms` as in
    /// [`ConfigPlan::new`].
    pub(crate) fn new(node: u8, c: &Cia402Config, rpdo_timeout_ms: u16) -> Self {
        BootNode {
            node,
            plan: ConfigPlan::new(node, c, rpdo_timeout_ms),
            sdo: SdoClient::new(node, Duration::from_secs_f64(c.sdo_timeout_s)),
            boot_timeout: Duration::from_secs_f64(c.boot_timeout_s),
            phase: Phase::Idle,
            skipped: 0,
        }
    }

    /// The node id.
    pub fn node(&self) -> u8 {
        self.node
    }

    #[cfg(test)]
    /// Optional writes the device did not offer.
    pub(crate) fn skipped(&self) -> u32 {
        self.skipped
    }

    /// Where the boot stands.
    pub fn status(&self) -> BootStatus {
        match self.phase {
            Phase::Idle => BootStatus::Idle,
            Phase::Done => BootStatus::Operational,
            Phase::Failed(e) => BootStatus::Failed(e),
            _ => BootStatus::Booting,
        }
    }

    /// (Re)starts the boot at `now`: the NMT reset-communication frame.
    pub fn start(&mut self, now: Time) -> Frame {
        self.sdo.cancel();
        self.skipped = 0;
        self.phase = Phase::AwaitBootUp { since: now };
        encode_nmt(NmtCommand::ResetCommunication, self.node)
    }

    fn fail(&mut self, e: CanopenError) {
        self.sdo.cancel();
        self.phase = Phase::Failed(e);
    }

    /// Deadlines at `now`; a frame to send, if any.
    pub fn poll(&mut self, now: Time) -> Option<Frame> {
        match self.phase {
            Phase::AwaitBootUp { since } | Phase::AwaitOperational { since }
                if now.saturating_since(since) >= self.boot_timeout =>
            {
                let what = if matches!(self.phase, Phase::AwaitBootUp { .. }) {
                    "boot-up message after NMT reset communication"
                } else {
                    "operational heartbeat after NMT start"
                };
                self.fail(CanopenError::NoResponse {
                    node: self.node,
                    what,
                    timeout_ms: self.boot_timeout.as_millis().min(u128::from(u32::MAX)) as u32,
                });
                None
            }
            Phase::Writing(_) | Phase::Verifying(_) => {
                let step = self.sdo.poll(now);
                self.on_sdo(step, now)
            }
            _ => None,
        }
    }

    /// A received frame at `now`; a frame to send, if any.
    pub fn on_frame(&mut self, f: &Frame, now: Time) -> Option<Frame> {
        if f.std_id() == Some(heartbeat_id(self.node)) {
            let state = decode_heartbeat(f);
            return self.on_heartbeat(state, now);
        }
        match self.phase {
            Phase::Writing(_) | Phase::Verifying(_) => {
                let step = self.sdo.on_frame(f, now);
                self.on_sdo(step, now)
            }
            _ => None,
        }
    }

    fn on_heartbeat(&mut self, state: Result<NmtState, CanopenError>, now: Time) -> Option<Frame> {
        match (self.phase, state) {
            (Phase::AwaitBootUp { .. }, Ok(NmtState::BootUp)) => self.begin_write(0, now),
            (Phase::AwaitOperational { .. }, Ok(NmtState::Operational)) => {
                self.phase = Phase::Done;
                None
            }
            (Phase::Writing(_) | Phase::Verifying(_), Ok(NmtState::BootUp)) => {
                self.fail(CanopenError::UnexpectedState {
                    node: self.node,
                    what: "boot-up message during configuration (the node reset)",
                });
                None
            }
            _ => None,
        }
    }

    fn begin_write(&mut self, i: usize, now: Time) -> Option<Frame> {
        let Some(w) = self.plan.writes().get(i).copied() else {
            self.phase = Phase::AwaitOperational { since: now };
            return Some(encode_nmt(NmtCommand::Start, self.node));
        };
        let (bytes, n) = w.bytes();
        match self.sdo.download(w.index, w.sub, &bytes[..n], now) {
            Ok(f) => {
                self.phase = Phase::Writing(i);
                Some(f)
            }
            Err(e) => {
                self.fail(e);
                None
            }
        }
    }

    fn on_sdo(&mut self, step: SdoStep, now: Time) -> Option<Frame> {
        let (i, verifying) = match self.phase {
            Phase::Writing(i) => (i, false),
            Phase::Verifying(i) => (i, true),
            _ => return None,
        };
        let w = self.plan.writes()[i];
        match step {
            SdoStep::Wait => None,
            SdoStep::Send(f) => Some(f),
            SdoStep::Failed {
                error: CanopenError::SdoAbort { code, .. },
                ..
            } if w.optional && !verifying && is_not_offered(code) => {
                self.skipped += 1;
                self.begin_write(i + 1, now)
            }
            SdoStep::Failed { error, abort } => {
                self.fail(error);
                abort
            }
            SdoStep::Done if !verifying && w.compare != 0 => {
                match self.sdo.upload(w.index, w.sub, now) {
                    Ok(f) => {
                        self.phase = Phase::Verifying(i);
                        Some(f)
                    }
                    Err(e) => {
                        self.fail(e);
                        None
                    }
                }
            }
            SdoStep::Done if !verifying => self.begin_write(i + 1, now),
            SdoStep::Done => {
                let read = self.sdo.data_u32();
                if read & w.compare != w.value & w.compare {
                    self.fail(CanopenError::ReadBackMismatch {
                        node: self.node,
                        index: w.index,
                        sub: w.sub,
                        written: w.value,
                        read,
                    });
                    return None;
                }
                self.begin_write(i + 1, now)
            }
        }
    }
}

#[cfg(test)]
#[path = "boot_tests.rs"]
mod tests;
