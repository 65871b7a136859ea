//! The simulated robot's real-time loop: steps a [`HardwareNode`] once per
//! plant step on the shared clock, moving frames and audio between it and
//! the daemon's interfaces.
//!
//! Purpose: the thread body of both `run --sim` (memory bus, audio link)
//! and `sim-node` (vcan, ALSA playback).
//!
//! Algorithm: absolute deadlines `t_k = start + k·step`. At each: drain the
//! frames the daemon sent (dated at their arrival), apply the injected
//! faults requested through [`NodeControl`], step the node, hand its frames
//! to the transmit port and its audio to the audio sink. A loop that falls
//! behind catches up step by step (the world's time stays tied to the
//! clock); one more than [`MAX_LAG`] behind skips ahead and counts a slip.
//! `on_status` runs every `status_every`, and at once on the step where
//! the world reaches its verdict and on each step where a new contact
//! begins.
//!
//! Invariants: the world's time never runs ahead of the clock; a failing
//! transmit never stops the loop (counted, like a real node that lost the
//! bus); the loop ends only on `stop`.

use super::audio_link::AudioFeed;
use super::node::{HardwareNode, Injected, NodeStatus};
use crate::clock::{Clock, Time};
use crate::daemon::adapters::can::{CanTx, MemoryRx};
use crate::protocol::can::{CanConfig, Frame};
use crate::rt::Counter;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::Duration;

/// A node loop on a thread of its own, with its ports owned by the thread.
pub(crate) struct NodeThread<T> {
    /// The simulated robot.
    pub node: HardwareNode,
    /// Frames from the daemon.
    pub from_daemon: MemoryRx,
    /// Frames to the daemon.
    pub to_daemon: T,
    /// Where the microphones' signals go.
    pub feed: AudioFeed,
    /// Stop and the injected faults.
    pub control: Arc<NodeControl>,
    /// The CAN profile and ids.
    pub can: CanConfig,
    /// The shared clock.
    pub clock: Arc<dyn Clock>,
    /// Time between `on_status` calls.
    pub status_every: Duration,
}

impl<T: CanTx + Send + 'static> NodeThread<T> {
    /// Spawns [`run`] on `builder`'s thread.
    pub(crate) fn spawn(
        self,
        builder: std::thread::Builder,
        mut on_status: impl FnMut(&NodeStatus) + Send + 'static,
    ) -> std::io::Result<std::thread::JoinHandle<()>> {
        let NodeThread {
            mut node,
            from_daemon,
            mut to_daemon,
            mut feed,
            control,
            can,
            clock,
            status_every,
        } = self;
        builder.spawn(move || {
            let mut audio = |b: &[f32], t| feed.push(b, t);
            let ports = Ports {
                from_daemon,
                to_daemon: &mut to_daemon,
                audio: &mut audio,
            };
            run(
                &mut node,
                clock.as_ref(),
                ports,
                &control,
                &can,
                status_every,
                &mut on_status,
            );
        })
    }
}

impl<T> std::fmt::Debug for NodeThread<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeThread").finish_non_exhaustive()
    }
}

/// How far behind the loop may fall before it skips ahead.
pub(crate) const MAX_LAG: Duration = Duration::from_millis(200);

/// Commands to a running node, from any thread.
#[derive(Debug, Default)]
pub(crate) struct NodeControl {
    /// End the loop.
    pub stop: AtomicBool,
    /// Stop the infrared frames.
    pub mute_ir: AtomicBool,
    /// Silence the microphones.
    pub mute_audio: AtomicBool,
    /// Stop the drivers' encoder and status frames.
    pub mute_drivers: AtomicBool,
    /// Garbage frames still to send.
    pub garbage: AtomicU32,
    /// Frames the transmit port refused.
    pub tx_errors: Counter,
    /// Times the loop skipped ahead.
    pub slips: Counter,
}

/// The `k`-th garbage frame: each violates the profile in its own way
/// (wrong length on our ids, a zero-length frame, foreign ids). On
/// `cia402` the drive feedback ids are TPDO1 of the left node (3 bytes, 8
/// mapped) and TPDO2 of the right one (empty, 2 mapped).
pub(crate) fn garbage_frame(cfg: &crate::protocol::can::CanConfig, k: u32) -> Frame {
    use crate::protocol::can::ProfileKind;
    use crate::protocol::can::cia402::nmt::tpdo_id;
    let b = (k & 0xff) as u8;
    let (encoder_id, status_id) = match cfg.profile {
        ProfileKind::Cia402 => (tpdo_id(1, cfg.left.node_id), tpdo_id(2, cfg.right.node_id)),
        _ => (cfg.encoder_base_id, cfg.status_base_id + 1),
    };
    let (id, data): (u16, &[u8]) = match k % 5 {
        0 => (cfg.ir_base_id, &[b, 1, 2]),
        1 => (encoder_id, &[b; 3]),
        2 => (status_id, &[]),
        3 => (0x7ff, &[b; 8]),
        _ => (0x000, &[b, b, b, b]),
    };
    Frame::standard(id & 0x7ff, data).unwrap_or_default()
}

/// Where the node's output goes.
pub(crate) struct Ports<'a> {
    /// Frames from the daemon (a receive thread or an in-memory bus fills it).
    pub from_daemon: MemoryRx,
    /// Frames to the daemon.
    pub to_daemon: &'a mut dyn CanTx,
    /// Audio: interleaved stereo f32 frames, and the clock time of the
    /// first of them.
    pub audio: &'a mut dyn FnMut(&[f32], Time),
}

impl std::fmt::Debug for Ports<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ports").finish_non_exhaustive()
    }
}

/// Runs `node` until `control.stop`; `on_status` every `status_every`.
pub(crate) fn run(
    node: &mut HardwareNode,
    clock: &dyn Clock,
    ports: Ports<'_>,
    control: &NodeControl,
    can: &crate::protocol::can::CanConfig,
    status_every: Duration,
    mut on_status: impl FnMut(&NodeStatus),
) {
    let Ports {
        mut from_daemon,
        to_daemon,
        audio,
    } = ports;
    let step = Duration::from_nanos(node.step_ns());
    let start = clock.now();
    let mut next = start;
    let mut next_status = start;
    let mut garbage_k = 0u32;
    let rate = f64::from(node.hardware().mic_params().sample_rate_hz);
    let mut frames_out = 0u64;
    let mut verdict_reported = false;
    let mut contacts_reported = 0u64;
    while !control.stop.load(Ordering::Relaxed) {
        let now = clock.now();
        if now < next {
            clock.sleep_until(next);
        } else if now.saturating_since(next) > MAX_LAG {
            control.slips.inc();
            next = now;
        }
        let t = next;
        while let Some(f) = from_daemon.try_recv() {
            node.on_frame(&f, t);
        }
        let want = Injected {
            mute_ir: control.mute_ir.load(Ordering::Relaxed),
            mute_audio: control.mute_audio.load(Ordering::Relaxed),
            mute_drivers: control.mute_drivers.load(Ordering::Relaxed),
        };
        if want != node.injected() {
            node.inject(want);
        }
        let mut send = |f: &Frame| {
            if to_daemon.send(f).is_err() {
                control.tx_errors.inc();
            }
        };
        while control.garbage.load(Ordering::Relaxed) > 0 {
            control.garbage.fetch_sub(1, Ordering::Relaxed);
            send(&garbage_frame(can, garbage_k));
            garbage_k = garbage_k.wrapping_add(1);
        }
        let ended = node
            .step(t, &mut send, |block, frames| {
                let ns = (frames_out as f64 / rate * 1e9) as u64;
                audio(block, start + Duration::from_nanos(ns));
                frames_out += frames as u64;
            })
            .is_some();
        // The verdict and each new contact are reported on the step they
        // happen, not a period late.
        let contacts = node.hardware().contact().events;
        if (ended && !verdict_reported) || contacts != contacts_reported {
            verdict_reported |= ended;
            contacts_reported = contacts;
            on_status(&node.status());
        } else if t >= next_status {
            next_status = next_status + status_every;
            on_status(&node.status());
        }
        next = next + step;
    }
}
