//! Wiring the daemon together: threads, queues, the socket runtime,
//! signals, panics and shutdown.
//!
//! Purpose: `phonotaxis run` (with real hardware or `--sim`) and the
//! integration tests call [`run`] with a [`Backend`] that opens the audio
//! and CAN ports; everything else is the same code.
//!
//! Algorithm:
//! 1. build every fallible piece first (controller, codecs, localizer,
//!    socket), so a bad configuration fails before anything starts;
//! 2. lock memory if configured; start the audio, CAN receive and control
//!    threads (the last one asks for SCHED_FIFO);
//! 3. on the calling thread, run a current-thread tokio runtime with the
//!    control socket, the reply pump, the reporter and the signal handlers
//!    (SIGTERM/SIGINT: shut down; SIGHUP: reload); notify READY=1;
//! 4. on shutdown: STOPPING=1, the control thread ramps to zero and sends a
//!    final zero frame, then the other threads stop. The control socket
//!    keeps serving until the ramp is over, so `estop` is obeyed during it
//!    (`start` is refused); then it closes and its file is removed.
//!
//! A panic in any thread (caught at the thread's top) sets a flag the
//! control thread turns into a `PANIC` fault (zero setpoints at the next
//! tick) and starts the shutdown; a panicking socket task does the same;
//! if the control thread itself died, a last zero frame goes out on the
//! backend's emergency port. Either way [`run`] returns an error, so the
//! process exits non-zero and systemd restarts it.

mod shutdown;
mod spawn;

use shutdown::{serve_until_shutdown, verdict};
use spawn::{Ctx, join_all, start_threads};

use crate::clock::Clock;
use crate::config::Config;
use crate::daemon::adapters::can::{CanIoError, CanTx};
use crate::daemon::adapters::notify::Notifier;
use crate::daemon::logic::control::{ControlCore, CoreConfig};
use crate::daemon::threads::audio::{AudioError, AudioSource};
use crate::daemon::threads::can_thread::PortPair;
use crate::daemon::threads::control_loop::ReplyMsg;
use crate::daemon::threads::socket::hub::{ControlEnds, Hub};
use crate::daemon::threads::socket::{self, SocketError};
use crate::daemon::threads::stats::Stats;
use crate::localize::{LocalizeError, Localizer};
use crate::protocol::can::{CanProfile, ProtocolError};
use crate::record::{RecordError, Recorder, RecorderOptions, recorder};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Opens the audio source (called again after a loss).
pub(crate) type OpenAudio = Box<dyn FnMut() -> Result<Box<dyn AudioSource>, AudioError> + Send>;
/// Opens the CAN ports (called again after a loss).
pub(crate) type OpenCan = Box<dyn FnMut() -> Result<PortPair, CanIoError> + Send>;

/// The hardware side of the daemon.
pub struct Backend {
    /// Opens the audio source.
    pub open_audio: OpenAudio,
    /// Opens the CAN receive and transmit ports.
    pub open_can: OpenCan,
    /// A separate transmit port for the last zero frame after a panic of
    /// the control thread (None: rely on the drivers' own watchdog).
    pub emergency_tx: Option<Box<dyn CanTx>>,
}

impl std::fmt::Debug for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Backend").finish_non_exhaustive()
    }
}

/// What the daemon runs with.
#[derive(Debug)]
pub struct RunOptions {
    /// The validated configuration.
    pub config: Config,
    /// The file it came from (for `reload`, `save` and SIGHUP).
    pub config_path: Option<PathBuf>,
    /// The clock of every thread.
    pub clock: Arc<dyn Clock>,
    /// systemd's notify socket.
    pub notifier: Arc<Notifier>,
}

/// Why the daemon stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The control socket could not be set up.
    #[error(transparent)]
    Socket(#[from] SocketError),
    /// The controller configuration is unusable.
    #[error(transparent)]
    Pilot(#[from] crate::pilot::PilotError),
    /// The localizer configuration is unusable.
    #[error(transparent)]
    Localizer(#[from] LocalizeError),
    /// The CAN configuration is unusable.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// The async runtime or a thread could not start.
    #[error("cannot start: {0}")]
    Start(std::io::Error),
    /// A thread panicked.
    #[error("the {0} thread panicked; wheels were zeroed")]
    Panicked(&'static str),
    /// The recorder thread could not start.
    #[error(transparent)]
    Record(#[from] RecordError),
}

impl std::fmt::Debug for dyn Clock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("dyn Clock")
    }
}

/// Stack of each daemon thread. With `mlockall` every page of a stack is
/// resident, so the default 2 MiB per thread would be most of the RSS; the
/// threads keep their buffers on the heap (allocated at start-up) and need
/// far less.
pub(crate) const THREAD_STACK_BYTES: usize = 512 * 1024;

/// The fallible pieces of the threads, built before anything starts.
struct Pieces {
    core: ControlCore,
    rx_profile: CanProfile,
    localizer: Localizer,
}

impl Pieces {
    fn build(cfg: &Config) -> Result<Pieces, DaemonError> {
        let core_cfg = CoreConfig::from_config(cfg)?;
        let tx_profile = CanProfile::from_config(&cfg.can)?;
        Ok(Pieces {
            core: ControlCore::new(core_cfg, tx_profile, cfg.daemon.autostart),
            rx_profile: CanProfile::from_config(&cfg.can)?,
            localizer: Localizer::new(&cfg.localizer, cfg.audio.rate_hz)?,
        })
    }
}

/// The ends of the queues that the socket side keeps.
struct SocketEnds {
    control: ControlEnds,
    replies: rtrb::Consumer<ReplyMsg>,
}

/// Runs the daemon until `shutdown` is set (by a signal or the caller).
/// `on_ready` is called once everything runs, with the hub and stats (tests
/// use it; `phonotaxis run --sim` prints progress from it).
pub fn run(
    opts: &RunOptions,
    backend: Backend,
    shutdown: &Arc<AtomicBool>,
    on_ready: impl FnOnce(&Arc<Hub>, &Arc<Stats>),
) -> Result<(), DaemonError> {
    let cfg = &opts.config;
    for note in cfg.advisories() {
        tracing::warn!("configuration: {note}");
    }
    let pieces = Pieces::build(cfg)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(DaemonError::Start)?;
    let (listener, socket_file) = runtime.block_on(async { socket::bind(&cfg.socket) })?;
    // What the file itself says (without command-line overrides or the
    // simulator's calibration): `reload` and `save` work against it.
    let file_config = opts
        .config_path
        .as_deref()
        .and_then(|p| Config::from_file(p).ok())
        .unwrap_or_else(|| cfg.clone());

    let stats = Arc::new(Stats::default());
    let (live, rec) = start_recorder(cfg, &stats)?;
    let Backend {
        open_audio,
        open_can,
        mut emergency_tx,
    } = backend;
    // The input threads stop only after the control thread: its stop ramp
    // needs fresh sensors, or it would fault to an abrupt zero.
    let io_stop = Arc::new(AtomicBool::new(false));
    let ctx = Ctx {
        clock: &opts.clock,
        stats: &stats,
        shutdown,
        io_stop: &io_stop,
    };
    let taps = (rec.audio, rec.can, rec.tick);
    let (threads, ends) = start_threads(&ctx, opts, pieces, taps, open_audio, open_can)?;
    let hub = Arc::new(
        Hub::new(
            cfg.clone(),
            file_config,
            opts.config_path.clone(),
            ends.control,
            Arc::clone(&opts.clock),
        )
        .with_recording(socket::recording::Recording::new(
            rec.control.handle(),
            Path::new(&cfg.telemetry.record_dir),
        )),
    );
    let serving = serve_until_shutdown(
        &ctx,
        opts,
        listener,
        &hub,
        ends.replies,
        &threads.control,
        on_ready,
    );
    runtime.block_on(serving);
    socket_file.remove();
    // A reload or save stuck in the file system must not hold the exit.
    runtime.shutdown_background();
    let joined = join_all(threads, &io_stop);
    // Every thread has stopped: the recorder writes what is queued and
    // finishes the file.
    rec.control.shutdown();
    drop(live);
    verdict(joined, cfg, &mut emergency_tx, &stats, &hub)
}

/// Starts the recorder (and the Foxglove live view, off by default) before
/// the threads, so `--record` sees the first frame and tick. A failure to
/// open the file only ends the recording; a failure to bind the live view
/// is an error of the start, like the control socket's.
fn start_recorder(
    cfg: &Config,
    stats: &Stats,
) -> Result<(Option<crate::record::live::LiveServer>, Recorder), DaemonError> {
    let live = match cfg.telemetry.foxglove_ws.parse() {
        Ok(addr) => Some(crate::record::live::spawn_live(addr)?),
        Err(_) => None,
    };
    let rec = recorder::spawn_recorder(
        RecorderOptions {
            max_file_bytes: u64::from(cfg.telemetry.record_max_file_mb) * 1_000_000,
            open: recorder::file_sink(),
            live: live.as_ref().map(|l| l.tx.clone()),
        },
        Arc::clone(&stats.record),
    )?;
    if !cfg.telemetry.record.is_empty() {
        rec.control.start(
            PathBuf::from(&cfg.telemetry.record),
            serde_json::to_string(cfg).ok(),
        )?;
        recorder::wait_started(&stats.record, Duration::from_secs(2));
    }
    Ok((live, rec))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_configuration_fails_before_anything_starts() {
        let mut cfg = Config::default();
        cfg.socket.path = "/proc/definitely/not/here.sock".into();
        let opts = RunOptions {
            config: cfg,
            config_path: None,
            clock: Arc::new(crate::clock::MonotonicClock),
            notifier: Arc::new(Notifier::disabled()),
        };
        let backend = Backend {
            open_audio: Box::new(|| Err(AudioError::Closed)),
            open_can: Box::new(|| Err(CanIoError::Closed)),
            emergency_tx: None,
        };
        let err = run(&opts, backend, &Arc::new(AtomicBool::new(false)), |_, _| {}).unwrap_err();
        assert!(matches!(err, DaemonError::Socket(_)), "{err}");
    }
}
