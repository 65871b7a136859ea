//! The simulated robot on real interfaces (`phonotaxis sim-node`): the
//! motor drivers and the infrared node on a CAN interface (vcan0), the
//! microphones on an ALSA playback device (the snd-aloop Loopback's
//! playback side).
//!
//! Threads: the node loop ([`super::realtime::run`], 1 kHz absolute deadlines), a
//! CAN receive thread feeding it through the in-memory bus, and an ALSA
//! playback thread fed through the in-memory audio link, so its blocking
//! writes never stall the node.
//!
//! Invariants: every interface is opened before any thread starts, so a
//! missing one fails cleanly; a bus error or a vanished interface never
//! ends the receive thread (it retries); all three threads stop only on
//! [`NodeThreads::stop`] (or, for playback, a lost device).

use super::alsa_play::AlsaPlayback;
use super::node::{HardwareNode, NodeStatus};
use super::realtime::{NodeControl, NodeThread};
use super::{BUS_FRAMES, BUS_POLL, audio_link};
use crate::clock::Clock;
use crate::config::Config;
use crate::daemon::adapters::can::{CanIoError, CanRx as _, CanTx as _, MemoryBus};
use crate::daemon::adapters::can_socket;
use crate::daemon::threads::audio::{AudioBlock, AudioError, AudioSource as _};
use crate::protocol::can::{DeviceCodec, ProtocolError};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Why the node could not start.
#[derive(Debug, thiserror::Error)]
pub(crate) enum InterfacesError {
    /// The CAN configuration.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// The CAN interface.
    #[error("CAN interface {interface}: {error}")]
    Can {
        /// The interface name.
        interface: String,
        /// What failed.
        error: CanIoError,
    },
    /// The ALSA playback device.
    #[error("ALSA playback device {device}: {error}")]
    Audio {
        /// The device name.
        device: String,
        /// What failed.
        error: AudioError,
    },
    /// A thread could not be spawned.
    #[error("cannot start a thread: {0}")]
    Spawn(#[from] std::io::Error),
}

/// How long a receive on the CAN socket waits before it checks `stop`.
const RX_POLL: Duration = Duration::from_millis(50);

/// The node's three threads.
#[derive(Debug)]
pub(crate) struct NodeThreads {
    control: Arc<NodeControl>,
    joins: [std::thread::JoinHandle<()>; 3],
}

impl NodeThreads {
    /// Stops every thread and waits for them.
    pub(crate) fn stop(self) {
        self.control.stop.store(true, Ordering::Relaxed);
        for j in self.joins {
            let _ = j.join();
        }
    }
}

/// Opens `config.can.interface` and the ALSA playback `audio_device`, then
/// starts `node` and its I/O threads. `control` carries the injected
/// faults; `on_status` runs on the node thread every `status_every`.
pub(crate) fn start(
    node: HardwareNode,
    config: &Config,
    audio_device: &str,
    control: &Arc<NodeControl>,
    clock: &Arc<dyn Clock>,
    status_every: Duration,
    on_status: impl FnMut(&NodeStatus) + Send + 'static,
) -> Result<NodeThreads, InterfacesError> {
    let iface = config.can.interface.clone();
    let can_err = |error| InterfacesError::Can {
        interface: iface.clone(),
        error,
    };
    let dev = DeviceCodec::from_config(&config.can)?;
    let filters: Vec<(u32, u32)> = dev
        .receive_filters()
        .as_slice()
        .iter()
        .map(|f| (f.id, f.mask))
        .collect();
    let mut rx = can_socket::open_rx(&iface, &filters, RX_POLL).map_err(can_err)?;
    let tx = can_socket::open_tx(&iface).map_err(can_err)?;
    let a = &config.audio;
    let mut playback = AlsaPlayback::open(
        audio_device,
        a.format,
        a.rate_hz,
        a.period_frames,
        a.buffer_frames,
    )
    .map_err(|error| InterfacesError::Audio {
        device: audio_device.to_owned(),
        error,
    })?;
    let (mut to_node, from_daemon) = MemoryBus::link(BUS_FRAMES, BUS_POLL);
    let (feed, mut source) = audio_link::for_config(a);
    // A thread that failed to spawn stops the ones already running.
    let stop_on_err = |e: std::io::Error| {
        control.stop.store(true, Ordering::Relaxed);
        InterfacesError::Spawn(e)
    };

    let can_rx = {
        let (control, clock) = (Arc::clone(control), Arc::clone(clock));
        std::thread::Builder::new()
            .name("node-can-rx".into())
            .spawn(move || {
                while !control.stop.load(Ordering::Relaxed) {
                    match rx.recv(clock.as_ref()) {
                        Ok(Some((f, _))) => {
                            let _ = to_node.send(&f);
                        }
                        Ok(None) => {}
                        // A bus error frame or a vanished interface: keep going.
                        Err(_) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            })
            .map_err(stop_on_err)?
    };
    let play = {
        let (control, clock) = (Arc::clone(control), Arc::clone(clock));
        std::thread::Builder::new()
            .name("node-playback".into())
            .spawn(move || {
                while !control.stop.load(Ordering::Relaxed) {
                    match source.read(clock.as_ref()) {
                        Ok((AudioBlock::F32(b), _)) => {
                            let _ = playback.write(b);
                        }
                        Ok(_) | Err(AudioError::Again | AudioError::Overrun) => {}
                        Err(_) => return,
                    }
                }
            })
            .map_err(stop_on_err)?
    };
    let thread = NodeThread {
        node,
        from_daemon,
        to_daemon: tx,
        feed,
        control: Arc::clone(control),
        can: config.can.clone(),
        clock: Arc::clone(clock),
        status_every,
    };
    let builder = std::thread::Builder::new().name("node".into());
    let node_loop = thread.spawn(builder, on_status).map_err(stop_on_err)?;
    Ok(NodeThreads {
        control: Arc::clone(control),
        joins: [node_loop, can_rx, play],
    })
}
