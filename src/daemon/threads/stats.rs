//! Every counter of the daemon in one place, shared by the threads that bump
//! them and read by the socket thread's status replies and reporter.

use crate::daemon::threads::audio::AudioStats;
use crate::daemon::threads::can_thread::CanStats;
use crate::daemon::threads::control_loop::LoopStats;
use crate::rt::Counter;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

/// Control-socket counters.
#[derive(Debug, Default)]
pub struct SocketStats {
    /// Connections accepted.
    pub connections: Counter,
    /// Connections refused because `socket.max_clients` were connected.
    pub refused: Counter,
    /// Requests that did not parse.
    pub bad_requests: Counter,
    /// Lines over the 64 KiB limit.
    pub lines_too_long: Counter,
    /// Clients dropped for not reading their replies.
    pub slow_clients: Counter,
    /// Clients dropped for sending no complete request for
    /// `socket.idle_timeout_s`.
    pub idle_dropped: Counter,
    /// Telemetry lines dropped because a subscriber fell behind.
    pub telemetry_dropped: Counter,
}

/// How the real-time set-up went (reported in the status).
#[derive(Debug, Default)]
pub struct RtSetup {
    /// The control thread runs SCHED_FIFO.
    pub fifo: AtomicBool,
    /// Memory is locked.
    pub memory_locked: AtomicBool,
    /// 0 = not yet tried, 1 = done.
    pub done: AtomicU8,
}

impl RtSetup {
    /// Records the outcome.
    pub(crate) fn record(&self, fifo: bool, locked: bool) {
        self.fifo.store(fifo, Ordering::Relaxed);
        self.memory_locked.store(locked, Ordering::Relaxed);
        self.done.store(1, Ordering::Relaxed);
    }
}

/// All the daemon's counters.
#[derive(Debug, Default)]
pub struct Stats {
    /// The control thread.
    pub control: LoopStats,
    /// The CAN receive thread.
    pub can: CanStats,
    /// The audio thread.
    pub audio: AudioStats,
    /// The control socket.
    pub socket: SocketStats,
    /// Real-time set-up.
    pub rt: RtSetup,
    /// A thread panicked (set by the panic hook).
    pub panicked: AtomicBool,
    /// The recorder: drops, bytes, file, last error.
    pub record: std::sync::Arc<crate::record::RecorderStats>,
}
