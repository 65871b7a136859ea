//! The simulated robot inside the daemon's process (`phonotaxis run
//! --sim`): a [`Backend`] whose CAN ports are an in-memory bus and whose
//! audio source is an in-memory link, both ending at a [`HardwareNode`]
//! that a thread of its own steps in real time ([`super::realtime::run`]).
//!
//! Purpose: the daemon's real threads, control socket and safety logic run
//! unchanged; only the backend differs. Tests and the CLI start the same
//! pair with [`start`].
//!
//! Invariants: the backend opens its ports once (a reopen after a loss
//! fails, as an unplugged device would); the robot thread stops only on
//! [`RobotThread::stop`]; `on_status` runs on the robot thread, so it must
//! not block for long (it delays the simulated world, which catches up).

use super::node::{HardwareNode, NodeStatus};
use super::realtime::{NodeControl, NodeThread};
use super::{BUS_FRAMES, BUS_POLL, audio_link};
use crate::clock::Clock;
use crate::config::Config;
use crate::daemon::adapters::can::{CanIoError, CanRx, CanTx, MemoryBus};
use crate::daemon::run::{Backend, THREAD_STACK_BYTES};
use crate::daemon::threads::audio::{AudioError, AudioSource};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Why the simulated robot could not start.
#[derive(Debug, thiserror::Error)]
pub(crate) enum InProcessError {
    /// The robot thread could not be spawned.
    #[error("cannot start the simulated robot's thread: {0}")]
    Spawn(#[from] std::io::Error),
}

/// The running robot thread.
#[derive(Debug)]
pub(crate) struct RobotThread {
    control: Arc<NodeControl>,
    join: std::thread::JoinHandle<()>,
}

impl RobotThread {
    /// Stops the robot thread and waits for it.
    pub(crate) fn stop(self) {
        self.control.stop.store(true, Ordering::Relaxed);
        let _ = self.join.join();
    }
}

/// Starts `node` on its own thread and returns the daemon's backend wired
/// to it. `on_status` runs every `status_every` (and at the world's
/// verdict and each new contact, see [`super::realtime::run`]).
pub(crate) fn start(
    node: HardwareNode,
    cfg: &Config,
    clock: Arc<dyn Clock>,
    status_every: Duration,
    on_status: impl FnMut(&NodeStatus) + Send + 'static,
) -> Result<(Backend, RobotThread), InProcessError> {
    let (to_node, from_daemon) = MemoryBus::link(BUS_FRAMES, BUS_POLL);
    let (to_daemon, daemon_rx) = MemoryBus::link_waking(BUS_FRAMES, BUS_POLL);
    let (feed, source) = audio_link::as_captured(&cfg.audio);
    let can_ports = Mutex::new(Some((
        Box::new(daemon_rx) as Box<dyn CanRx>,
        Box::new(to_node) as Box<dyn CanTx>,
    )));
    let audio_port = Mutex::new(Some(Box::new(source) as Box<dyn AudioSource>));
    let backend = Backend {
        open_can: Box::new(move || {
            can_ports
                .lock()
                .ok()
                .and_then(|mut g| g.take())
                .ok_or(CanIoError::Closed)
        }),
        open_audio: Box::new(move || {
            audio_port
                .lock()
                .ok()
                .and_then(|mut g| g.take())
                .ok_or_else(|| AudioError::Open {
                    device: "sim".to_owned(),
                    what: "reopen of the simulated microphones",
                    errno: libc::ENODEV,
                })
        }),
        emergency_tx: None,
    };
    let control = Arc::new(NodeControl::default());
    let thread = NodeThread {
        node,
        from_daemon,
        to_daemon,
        feed,
        control: Arc::clone(&control),
        can: cfg.can.clone(),
        clock,
        status_every,
    };
    let builder = std::thread::Builder::new()
        .name("sim-robot".into())
        .stack_size(THREAD_STACK_BYTES);
    let join = thread.spawn(builder, on_status)?;
    Ok((backend, RobotThread { control, join }))
}
