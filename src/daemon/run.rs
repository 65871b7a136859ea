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

use crate::clock::{Clock, Time};
use crate::config::Config;
use crate::daemon::adapters::can::{CanIoError, CanTx};
use crate::daemon::adapters::notify::Notifier;
use crate::daemon::adapters::rtsched;
use crate::daemon::logic::control::{ControlCore, ControlStatus, CoreConfig};
use crate::daemon::logic::sensors::{SensorHub, SensorSnapshot};
use crate::daemon::logic::state::RunState;
use crate::daemon::threads::audio::{AudioBlock, AudioError, AudioSource, BlockSink, run_capture};
use crate::daemon::threads::can_thread::{PortPair, run_can_rx};
use crate::daemon::threads::control_loop::{
    ControlPorts, NoTx, ReplyMsg, SHUTDOWN_RAMP_MAX, run_control,
};
use crate::daemon::threads::reporter::Reporter;
use crate::daemon::threads::socket::{self, SocketError, hub::Hub};
use crate::daemon::threads::stats::Stats;
use crate::localize::{Estimate, LocalizeError, Localizer};
use crate::protocol::can::{CanProfile, ProtocolError, WireMode};
use crate::record::tap::AudioFormat;
use crate::record::{AudioTap, RecordError, RecorderOptions, recorder};
use crate::rt::{latest, mailbox};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Opens the audio source (called again after a loss).
pub type OpenAudio = Box<dyn FnMut() -> Result<Box<dyn AudioSource>, AudioError> + Send>;
/// Opens the CAN ports (called again after a loss).
pub type OpenCan = Box<dyn FnMut() -> Result<PortPair, CanIoError> + Send>;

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

/// Feeds audio blocks to the localizer and publishes its estimates.
struct LocalizerSink {
    localizer: Localizer,
    swap: mailbox::Taker<Localizer>,
    out: latest::Writer<Option<Estimate>>,
    tap: AudioTap,
}

impl BlockSink for LocalizerSink {
    fn block(&mut self, block: AudioBlock<'_>, t_first: Time) {
        // A retuned localizer takes over at a block boundary.
        if self.swap.take_into(&mut self.localizer) {
            self.localizer.reset();
        }
        let n = match block {
            AudioBlock::I16(s) => s.len(),
            AudioBlock::I32(s) => s.len(),
            AudioBlock::F32(s) => s.len(),
        };
        match block {
            AudioBlock::I16(s) => {
                let w = s.iter().map(|&x| i32::from(x));
                self.tap.block(t_first, AudioFormat::I16, n, w);
            }
            AudioBlock::I32(s) => self
                .tap
                .block(t_first, AudioFormat::I32, n, s.iter().copied()),
            AudioBlock::F32(s) => {
                let w = s.iter().map(|x| x.to_bits() as i32);
                self.tap.block(t_first, AudioFormat::F32, n, w);
            }
        }
        let out = &mut self.out;
        let mut publish = |e: &Estimate| out.publish(Some(*e));
        match block {
            AudioBlock::I16(s) => self.localizer.push_i16(s, t_first, &mut publish),
            AudioBlock::I32(s) => self.localizer.push_i32(s, t_first, &mut publish),
            AudioBlock::F32(s) => self.localizer.push_f32(s, t_first, &mut publish),
        }
    }

    fn gap(&mut self) {
        self.tap.gap();
        self.localizer.reset();
    }
}

/// Stack of each daemon thread. With `mlockall` every page of a stack is
/// resident, so the default 2 MiB per thread would be most of the RSS; the
/// threads keep their buffers on the heap (allocated at start-up) and need
/// far less.
pub const THREAD_STACK_BYTES: usize = 512 * 1024;

/// Starts a named thread whose panic flags the daemon (the control thread
/// zeroes the wheels at its next tick) and starts the shutdown, then
/// propagates to `join`.
fn spawn<F: FnOnce() + Send + 'static>(
    name: &'static str,
    stats: &Arc<Stats>,
    shutdown: &Arc<AtomicBool>,
    f: F,
) -> Result<std::thread::JoinHandle<()>, DaemonError> {
    let (stats, shutdown) = (Arc::clone(stats), Arc::clone(shutdown));
    std::thread::Builder::new()
        .name(name.into())
        .stack_size(THREAD_STACK_BYTES)
        .spawn(move || {
            if let Err(p) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
                stats.panicked.store(true, Ordering::SeqCst);
                shutdown.store(true, Ordering::SeqCst);
                std::panic::resume_unwind(p);
            }
        })
        .map_err(DaemonError::Start)
}

/// Runs the daemon until `shutdown` is set (by a signal or the caller).
/// `on_ready` is called once everything runs, with the hub and stats (tests
/// use it; `phonotaxis run --sim` prints progress from it).
pub fn run(
    opts: &RunOptions,
    mut backend: Backend,
    shutdown: &Arc<AtomicBool>,
    on_ready: impl FnOnce(&Arc<Hub>, &Arc<Stats>),
) -> Result<(), DaemonError> {
    let cfg = opts.config.clone();
    let clock = Arc::clone(&opts.clock);
    let core_cfg = CoreConfig::from_config(&cfg)?;
    let tx_profile = CanProfile::from_config(&cfg.can)?;
    let rx_profile = CanProfile::from_config(&cfg.can)?;
    let localizer = Localizer::new(&cfg.localizer, cfg.audio.rate_hz)?;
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
    let locked = cfg.control.lock_memory && rtsched::lock_all_memory().is_ok();
    // The recorder starts first, so `--record` sees the first
    // frame and tick; a failure to open the file only ends the recording.
    // The Foxglove live view (off by default): a failure to bind is an
    // error of the start, like the control socket's.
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
            serde_json::to_string(&cfg).ok(),
        )?;
        recorder::wait_started(&stats.record, Duration::from_secs(2));
    }
    let (record_control, mut can_tap) = (rec.control, rec.can);

    // Queues between the threads.
    let (sensors_w, sensors_r) = latest::channel(SensorSnapshot::default());
    let (sound_w, sound_r) = latest::channel(None::<Estimate>);
    let (status_w, status_r) = latest::channel(ControlStatus::default());
    let (cmd_p, cmd_c) = rtrb::RingBuffer::new(16);
    let (rep_p, mut rep_c) = rtrb::RingBuffer::<ReplyMsg>::new(16);
    let (core_post, core_take) = mailbox::mailbox::<CoreConfig>();
    let (loc_post, loc_take) = mailbox::mailbox::<Localizer>();
    let (mut tx_post, tx_take) = mailbox::mailbox::<Box<dyn CanTx>>();

    // The input threads stop only after the control thread: its stop ramp
    // needs fresh sensors, or it would fault to an abrupt zero.
    let io_stop = Arc::new(AtomicBool::new(false));

    // Audio thread.
    let audio = {
        let (clock, st, sd) = (Arc::clone(&clock), Arc::clone(&stats), Arc::clone(&io_stop));
        let mut open = backend.open_audio;
        let backoff = Duration::from_secs_f64(cfg.audio.reopen_backoff_max_s);
        let mut sink = LocalizerSink {
            localizer,
            swap: loc_take,
            out: sound_w,
            tap: rec.audio,
        };
        spawn("audio", &stats, shutdown, move || {
            run_capture(&mut open, &mut sink, &*clock, &st.audio, &sd, backoff);
        })?
    };

    // CAN receive thread.
    let can_rx = {
        let (clock, st, sd) = (Arc::clone(&clock), Arc::clone(&stats), Arc::clone(&io_stop));
        let mut open = backend.open_can;
        let mut hub = SensorHub::new(rx_profile);
        let mut out = sensors_w;
        spawn("can-rx", &stats, shutdown, move || {
            run_can_rx(
                &mut open,
                &mut hub,
                &mut can_tap,
                &mut tx_post,
                &mut out,
                &*clock,
                &st.can,
                &st.control,
                &sd,
                Duration::from_secs(5),
            );
        })?
    };

    // Control thread.
    let control = {
        let (clock, st, sd) = (Arc::clone(&clock), Arc::clone(&stats), Arc::clone(shutdown));
        let notifier = Arc::clone(&opts.notifier);
        let priority = cfg.control.rt_priority;
        let mut core = ControlCore::new(core_cfg, tx_profile, cfg.daemon.autostart);
        let mut ports = ControlPorts {
            tx: Box::new(NoTx),
            tx_replace: tx_take,
            sensors: sensors_r,
            sound: sound_r,
            commands: cmd_c,
            replies: rep_p,
            config: core_take,
            status: status_w,
            record: rec.tick,
        };
        spawn("control", &stats, shutdown, move || {
            let fifo = priority > 0 && rtsched::set_fifo_priority(priority).is_ok();
            st.rt.record(fifo, locked);
            run_control(
                &mut core,
                &mut ports,
                &*clock,
                &st.control,
                &sd,
                &st.panicked,
                &notifier,
            );
        })?
    };

    let hub = Arc::new(
        Hub::new(
            cfg.clone(),
            file_config,
            opts.config_path.clone(),
            cmd_p,
            core_post,
            loc_post,
            status_r,
            Arc::clone(&clock),
        )
        .with_recording(socket::recording::Recording::new(
            record_control.handle(),
            Path::new(&cfg.telemetry.record_dir),
        )),
    );
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let notifier = Arc::clone(&opts.notifier);
    runtime.block_on(async {
        let server = tokio::spawn(socket::serve(
            listener,
            Arc::clone(&hub),
            Arc::clone(&stats),
            cfg.socket.clone(),
            cfg.control.rate_hz,
            stop_rx.clone(),
        ));
        // Replies of the control thread, routed to their waiting commands.
        let pump_hub = Arc::clone(&hub);
        let pump = tokio::spawn(async move {
            let mut every = tokio::time::interval(Duration::from_millis(5));
            loop {
                every.tick().await;
                while let Ok(r) = rep_c.pop() {
                    pump_hub.deliver(r);
                }
            }
        });
        let mut reporter =
            Reporter::new(Arc::clone(&hub), Arc::clone(&stats), Arc::clone(&notifier));
        let report = tokio::spawn(async move { reporter.run().await });
        notifier.ready();
        tracing::info!(
            socket = %cfg.socket.path,
            autostart = cfg.daemon.autostart,
            "phonotaxis ready; the wheels move only after `start`"
        );
        on_ready(&hub, &stats);
        wait_for_shutdown(&hub, shutdown).await;
        hub.begin_shutdown();
        notifier.stopping();
        shutdown.store(true, Ordering::SeqCst);
        // The socket keeps serving (estop!) while the control thread ramps
        // down; it gives up after SHUTDOWN_RAMP_MAX, so this wait is bounded.
        let ramp_end = tokio::time::Instant::now() + SHUTDOWN_RAMP_MAX + Duration::from_secs(1);
        while !control.is_finished() && tokio::time::Instant::now() < ramp_end {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // The clients get the control thread's last replies (the pump runs
        // on) before their connections close; bounded.
        let _ = stop_tx.send(true);
        let _ = tokio::time::timeout(Duration::from_secs(1), server).await;
        socket_file.remove();
        pump.abort();
        report.abort();
    });
    // A reload or save stuck in the file system must not hold the exit.
    runtime.shutdown_background();

    let control_result = control.join();
    io_stop.store(true, Ordering::SeqCst);
    let audio_result = audio.join();
    let can_result = can_rx.join();
    // Every thread has stopped: the recorder writes what is queued and
    // finishes the file.
    record_control.shutdown();
    drop(live);
    if control_result.is_err() {
        if let Some(tx) = backend.emergency_tx.as_mut() {
            emergency_zero(&cfg, tx.as_mut());
        }
        return Err(DaemonError::Panicked("control"));
    }
    if audio_result.is_err() {
        return Err(DaemonError::Panicked("audio"));
    }
    if can_result.is_err() {
        return Err(DaemonError::Panicked("can-rx"));
    }
    if stats.panicked.load(Ordering::SeqCst) {
        return Err(DaemonError::Panicked("socket"));
    }
    let st = hub.status().state;
    tracing::info!(
        state = st.name(),
        "phonotaxis stopped; last setpoint was zero"
    );
    debug_assert!(st != RunState::Running);
    Ok(())
}

/// Sends a zero "disarmed" setpoint on the emergency port.
fn emergency_zero(cfg: &Config, tx: &mut dyn CanTx) {
    if let Ok(mut p) = CanProfile::from_config(&cfg.can) {
        if let Ok(frames) = p.encode_setpoint(0.0, 0.0, WireMode::Disarmed) {
            for f in frames.as_slice() {
                let _ = tx.send(f);
            }
        }
    }
}

/// Waits for SIGTERM/SIGINT or the shutdown flag; SIGHUP reloads.
async fn wait_for_shutdown(hub: &Arc<Hub>, shutdown: &AtomicBool) {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate()).ok();
    let mut int = signal(SignalKind::interrupt()).ok();
    let mut hup = signal(SignalKind::hangup()).ok();
    let mut poll = tokio::time::interval(Duration::from_millis(20));
    loop {
        tokio::select! {
            _ = async { match term.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                tracing::info!("SIGTERM: stopping");
                return;
            }
            _ = async { match int.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                tracing::info!("SIGINT: stopping");
                return;
            }
            _ = async { match hup.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                // A task of its own: the file system must not hold up the
                // signal loop (a SIGTERM right after must still be seen).
                let hub = Arc::clone(hub);
                tokio::spawn(async move {
                    match hub.reload().await {
                        Ok(r) => tracing::info!(applied = ?r.applied, need_restart = ?r.need_restart, "SIGHUP: configuration reloaded"),
                        Err(e) => tracing::warn!(error = %e, "SIGHUP: reload failed; the old configuration stays"),
                    }
                });
            }
            _ = poll.tick() => {
                if shutdown.load(Ordering::SeqCst) {
                    return;
                }
            }
        }
    }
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
