//! Booting the CANopen CiA 402 wheel nodes on a freshly opened link
//! (`[can] profile = "cia402"`), before the control thread gets the
//! transmit port.
//!
//! Purpose: the boot is a conversation (NMT, boot-up, SDO requests and
//! answers); the receive thread owns both ports while it runs, so no
//! setpoint can reach a drive that is not configured. Both nodes boot at
//! once, each through its pure [`BootNode`].
//!
//! Algorithm: send each node's NMT reset communication; then receive with
//! the port's poll interval, feed every frame to both boot machines (and
//! to `seen`, so infrared and status frames still reach the sensor hub),
//! send what they answer, and poll their deadlines, until both are
//! operational or one fails.
//!
//! Invariants: returns only when both nodes are operational and
//! configured, or with an error that names the node, the object and the
//! reason; nothing is sent after a failure except the failing transfer's
//! SDO abort. Not on the real-time path (it runs at open time; it may log).

use crate::clock::{Clock, Time};
use crate::daemon::adapters::can::{CanIoError, CanRx, CanTx};
use crate::protocol::can::Frame;
use crate::protocol::can::cia402::CanopenError;
use crate::protocol::can::cia402::boot::{BootNode, BootStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Why the boot did not complete.
#[derive(Debug, thiserror::Error)]
pub(crate) enum BootError {
    /// A node failed its boot.
    #[error("CiA 402 boot failed: {0}")]
    Node(#[from] CanopenError),
    /// The link failed while booting.
    #[error("CiA 402 boot: CAN link failed: {0}")]
    Link(#[from] CanIoError),
    /// The daemon is shutting down.
    #[error("CiA 402 boot interrupted by shutdown")]
    Shutdown,
}

fn send(tx: &mut dyn CanTx, f: &Frame) -> Result<(), BootError> {
    match tx.send(f) {
        // A full queue drops the frame; the SDO timeout then names it.
        Ok(()) | Err(CanIoError::QueueFull) => Ok(()),
        Err(e) => Err(BootError::Link(e)),
    }
}

/// Boots `nodes` over `rx`/`tx`; `seen` gets every frame received. Returns
/// the time from the first NMT reset to both nodes operational.
pub(crate) fn boot_nodes(
    nodes: &mut [BootNode; 2],
    rx: &mut dyn CanRx,
    tx: &mut dyn CanTx,
    clock: &dyn Clock,
    shutdown: &AtomicBool,
    mut seen: impl FnMut(&Frame, Time),
) -> Result<Duration, BootError> {
    let start = clock.now();
    for n in nodes.iter_mut() {
        let f = n.start(start);
        send(tx, &f)?;
    }
    loop {
        if shutdown.load(Ordering::Relaxed) {
            return Err(BootError::Shutdown);
        }
        if let Some((f, t)) = rx.recv(clock)? {
            seen(&f, t);
            for n in nodes.iter_mut() {
                if let Some(out) = n.on_frame(&f, t) {
                    send(tx, &out)?;
                }
            }
        }
        let now = clock.now();
        for n in nodes.iter_mut() {
            if let Some(out) = n.poll(now) {
                send(tx, &out)?;
            }
        }
        let mut done = true;
        for n in nodes.iter() {
            match n.status() {
                BootStatus::Failed(e) => return Err(BootError::Node(e)),
                BootStatus::Operational => {}
                BootStatus::Idle | BootStatus::Booting => done = false,
            }
        }
        if done {
            return Ok(clock.now().saturating_since(start));
        }
    }
}

#[cfg(test)]
#[path = "canopen_boot_tests.rs"]
mod tests;
