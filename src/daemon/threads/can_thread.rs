//! The CAN receive thread: frames in, sensor snapshots out, and the
//! recovery of a lost interface.
//!
//! Purpose: block on the receive port, decode every frame into the
//! [`SensorHub`], and publish the snapshot for the control thread. When the
//! interface goes away (unplugged adapter, `ip link set can0 down`), mark
//! the link down (a fault for the control thread), reopen both ports with
//! exponential backoff, and hand the new transmit port to the control thread
//! through its mailbox.
//!
//! An interface that is down but present opens fine and then fails its
//! first receive (`ENETDOWN`): a link that fails before it delivered a
//! single frame counts as a failed open, so the backoff applies and the
//! thread does not spin reopening it.
//!
//! CiA 402 (`[can] profile = "cia402"`): after each open the drives are
//! booted and configured ([`crate::daemon::threads::canopen_boot`]) before the control
//! thread gets the transmit port; a failed boot is logged with node,
//! object and reason, kept in the snapshot, and retried as a failed open.
//!
//! Invariants: in steady state nothing here allocates, locks or logs;
//! rejected frames are counted in the snapshot for the reporter. The
//! snapshot is republished after every frame and every poll timeout, so its
//! ages never depend on traffic.

use crate::clock::Clock;
use crate::daemon::adapters::can::{CanIoError, CanRx, CanTx};
use crate::daemon::logic::sensors::{FrameOutcome, SensorHub, SensorSnapshot};
use crate::daemon::threads::audio::sleep_checking;
use crate::daemon::threads::canopen_boot::{BootError, boot_nodes};
use crate::daemon::threads::control_loop::LoopStats;
use crate::record::tap::{CanEvent, CanTap};
use crate::rt::{Counter, latest, mailbox};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Counters of the receive thread.
#[derive(Debug, Default)]
pub struct CanStats {
    /// Frames received.
    pub frames: Counter,
    /// Error frames received.
    pub error_frames: Counter,
    /// Successful (re)opens of the interface.
    pub opens: Counter,
    /// Failed open attempts.
    pub open_failures: Counter,
    /// Receive errors that were not a lost interface.
    pub rx_errors: Counter,
}

/// A pair of ports on one interface.
pub(crate) type PortPair = (Box<dyn CanRx>, Box<dyn CanTx>);

/// A failed open (or boot): the link is down; wait `backoff`, then double it.
fn failed_open(
    hub: &mut SensorHub,
    out: &mut latest::Writer<SensorSnapshot>,
    stats: &CanStats,
    clock: &dyn Clock,
    shutdown: &AtomicBool,
    backoff: &mut Duration,
    backoff_max: Duration,
) {
    stats.open_failures.inc();
    hub.set_link_down(true);
    out.publish(*hub.snapshot());
    sleep_checking(clock, *backoff, shutdown);
    *backoff = (*backoff * 2).min(backoff_max);
}

/// Runs until `shutdown`. `open` (re)opens the interface.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_can_rx(
    mut open: impl FnMut() -> Result<PortPair, CanIoError>,
    hub: &mut SensorHub,
    tap: &mut CanTap,
    tx_poster: &mut mailbox::Poster<Box<dyn CanTx>>,
    out: &mut latest::Writer<SensorSnapshot>,
    clock: &dyn Clock,
    stats: &CanStats,
    loop_stats: &LoopStats,
    shutdown: &AtomicBool,
    backoff_max: Duration,
) {
    let mut backoff = Duration::from_millis(100);
    while !shutdown.load(Ordering::Relaxed) {
        let (mut rx, mut tx) = match open() {
            Ok(p) => p,
            Err(_) => {
                tap.push(CanEvent::Link(true, clock.now()));
                failed_open(hub, out, stats, clock, shutdown, &mut backoff, backoff_max);
                continue;
            }
        };
        stats.opens.inc();
        if let Some(mut nodes) = hub.profile().boot_nodes() {
            // CiA 402: boot and configure the drives before any setpoint.
            let booted = boot_nodes(&mut nodes, &mut *rx, &mut *tx, clock, shutdown, |f, t| {
                stats.frames.inc();
                tap.push(CanEvent::Rx(*f, t));
                hub.on_frame(f, t);
            });
            match booted {
                Ok(d) => {
                    hub.set_boot_failure(None);
                    tracing::info!(ms = d.as_millis() as u64, "CiA 402 drives operational");
                }
                Err(e) => {
                    tracing::error!("{e}");
                    if let BootError::Node(n) = e {
                        hub.set_boot_failure(Some(n));
                    }
                    tap.push(CanEvent::Link(true, clock.now()));
                    failed_open(hub, out, stats, clock, shutdown, &mut backoff, backoff_max);
                    continue;
                }
            }
        }
        tx_poster.post(tx);
        loop_stats.tx_down.store(false, Ordering::Relaxed);
        hub.set_link_down(false);
        tap.push(CanEvent::Link(false, clock.now()));
        out.publish(*hub.snapshot());
        let mut delivered = false;
        while !shutdown.load(Ordering::Relaxed) {
            match rx.recv(clock) {
                Ok(Some((frame, t))) => {
                    if !delivered {
                        delivered = true;
                        backoff = Duration::from_millis(100);
                    }
                    stats.frames.inc();
                    tap.push(CanEvent::Rx(frame, t));
                    if hub.on_frame(&frame, t) == FrameOutcome::Bus {
                        stats.error_frames.inc();
                    }
                }
                Ok(None) => {}
                Err(e) if e.is_down() => break,
                Err(_) => stats.rx_errors.inc(),
            }
            tx_poster.collect();
            out.publish(*hub.snapshot());
            if loop_stats.tx_down.load(Ordering::Relaxed) {
                // The transmit side lost the interface: reopen both.
                break;
            }
        }
        hub.set_link_down(true);
        tap.push(CanEvent::Link(true, clock.now()));
        out.publish(*hub.snapshot());
        if !delivered && !shutdown.load(Ordering::Relaxed) {
            // Down right after opening (ENETDOWN on a down interface):
            // back off as after a failed open.
            stats.open_failures.inc();
            sleep_checking(clock, backoff, shutdown);
            backoff = (backoff * 2).min(backoff_max);
        }
    }
}
