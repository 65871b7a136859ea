//! The recorder thread: drains the taps' queues, encodes, writes MCAP
//! files, rotates them by size, and fails alone.
//!
//! Algorithm: every 20 ms (or at once on a command) drain the queues;
//! while a file is open, encode each event onto its channel; between files
//! the queues are drained and discarded. A file past `max_file_bytes` is
//! finished and the next one (`NAME.1.mcap`, `NAME.2.mcap`, …) opened, the
//! configuration repeated at its start. Any I/O error (unwritable path,
//! disk full) or a panic while writing ends the recording: the flag the
//! taps read goes off, the error is kept for `status` and logged once.
//!
//! Invariants: nothing here can block a real-time thread: they only see
//! their queues and the `recording` flag. The thread exits when its
//! [`RecordControl`] is dropped, finishing any open file.

use super::RecordError;
use super::channels::topic;
use super::file::{Open, Queues, Scratch, drain, io_err, live_only, open_file, rotated_path};
use super::tap::{self, AudioTap, CanTap, TickTap};
use crate::clock::Time;
use crate::rt::Counter;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Opens a file for writing (a seam for tests that fail mid-file).
pub type OpenSink = Box<dyn FnMut(&Path) -> std::io::Result<Box<dyn Write + Send>> + Send>;

/// Shared counters and state, read by `status`.
#[derive(Debug, Default)]
pub struct RecorderStats {
    /// The taps record only while this is set.
    pub recording: AtomicBool,
    /// Events dropped because a queue was full.
    pub dropped: Counter,
    /// Messages written.
    pub messages: Counter,
    /// Bytes written.
    pub bytes: Counter,
    /// Files finished or open.
    pub files: Counter,
    /// Start commands handled (opened or failed), so a client can wait
    /// for the outcome of its own.
    pub starts: Counter,
    /// The file being written, and the error that ended the last recording.
    pub info: Mutex<RecordInfo>,
}

/// The recorder's state for `status`.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct RecordInfo {
    /// The file being written.
    pub path: Option<String>,
    /// Why the last recording stopped on its own.
    pub error: Option<String>,
}

impl RecorderStats {
    pub(super) fn drop_one(&self) {
        self.dropped.inc();
    }

    /// A copy of the path and error.
    pub fn info(&self) -> RecordInfo {
        self.info.lock().map(|i| i.clone()).unwrap_or_default()
    }

    fn set_info(&self, f: impl FnOnce(&mut RecordInfo)) {
        if let Ok(mut i) = self.info.lock() {
            f(&mut i);
        }
    }
}

enum Cmd {
    /// Path, configuration, and whether an existing file is refused.
    Start(PathBuf, Option<String>, bool),
    Stop,
    Config(String),
    Shutdown,
}

/// The handle of the recorder thread: start, stop, configuration changes.
#[derive(Debug)]
pub struct RecordControl {
    tx: mpsc::Sender<Cmd>,
    stats: Arc<RecorderStats>,
    join: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for Cmd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Cmd")
    }
}

/// A clonable handle for other threads (the control socket): start,
/// stop, configuration changes. It cannot end the recorder thread; only
/// [`RecordControl`] does.
#[derive(Debug, Clone)]
pub(crate) struct RecordHandle {
    tx: mpsc::Sender<Cmd>,
    stats: Arc<RecorderStats>,
}

impl RecordHandle {
    /// Starts recording to `path` with `config` (JSON) as the first
    /// message, ending any recording in progress. With `fresh`, a file
    /// already at `path` is refused (the recording fails), never replaced.
    pub(crate) fn start(
        &self,
        path: PathBuf,
        config_json: Option<String>,
        fresh: bool,
    ) -> Result<(), RecordError> {
        self.tx
            .send(Cmd::Start(path, config_json, fresh))
            .map_err(|_| RecordError::NotRunning)
    }

    /// Stops recording and finishes the file.
    pub(crate) fn stop(&self) -> Result<(), RecordError> {
        self.tx.send(Cmd::Stop).map_err(|_| RecordError::NotRunning)
    }

    /// Records a new configuration in force (JSON).
    pub(crate) fn config_changed(&self, config_json: String) {
        let _ = self.tx.send(Cmd::Config(config_json));
    }

    /// The shared counters.
    pub(crate) fn stats(&self) -> &Arc<RecorderStats> {
        &self.stats
    }
}

impl RecordControl {
    /// A handle for another thread.
    pub(crate) fn handle(&self) -> RecordHandle {
        RecordHandle {
            tx: self.tx.clone(),
            stats: Arc::clone(&self.stats),
        }
    }

    /// Starts recording to `path`, replacing a file there (`run --record`).
    pub fn start(&self, path: PathBuf, config_json: Option<String>) -> Result<(), RecordError> {
        self.handle().start(path, config_json, false)
    }

    /// The shared counters.
    pub fn stats(&self) -> &Arc<RecorderStats> {
        &self.stats
    }

    /// Stops the thread, finishing any open file, and waits for it.
    pub(crate) fn shutdown(mut self) {
        self.finish();
    }

    fn finish(&mut self) {
        // Explicit: a [`RecordHandle`] still held elsewhere keeps the
        // channel open, so disconnection alone cannot end the thread.
        let _ = self.tx.send(Cmd::Shutdown);
        let (dead_tx, _) = mpsc::channel();
        drop(std::mem::replace(&mut self.tx, dead_tx));
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

impl Drop for RecordControl {
    fn drop(&mut self) {
        self.finish();
    }
}

/// What [`spawn_recorder`] returns: the handle and one tap per thread.
#[derive(Debug)]
pub struct Recorder {
    /// Start/stop.
    pub control: RecordControl,
    /// For the CAN receive thread.
    pub can: CanTap,
    /// For the audio thread.
    pub audio: AudioTap,
    /// For the control thread.
    pub tick: TickTap,
}

/// Options of the recorder thread.
pub struct RecorderOptions {
    /// Rotate after this many bytes.
    pub max_file_bytes: u64,
    /// Opens each file.
    pub open: OpenSink,
    /// The Foxglove live view's sender (`record::live`), if on.
    pub live: Option<super::live::LiveTx>,
}

impl std::fmt::Debug for RecorderOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecorderOptions")
            .field("max_file_bytes", &self.max_file_bytes)
            .finish_non_exhaustive()
    }
}

/// Opens real files, buffered.
pub fn file_sink() -> OpenSink {
    Box::new(|p: &Path| {
        let f = std::fs::File::create(p)?;
        Ok(Box::new(std::io::BufWriter::with_capacity(256 * 1024, f)) as Box<dyn Write + Send>)
    })
}

/// Starts the recorder thread (idle until [`RecordControl::start`]).
/// `stats` is shared with `status` (the daemon's `Stats::record`).
pub fn spawn_recorder(
    opts: RecorderOptions,
    stats: Arc<RecorderStats>,
) -> Result<Recorder, RecordError> {
    let (can_p, can) = rtrb::RingBuffer::new(tap::CAN_EVENTS);
    let (audio_p, audio) = rtrb::RingBuffer::new(tap::AUDIO_EVENTS);
    let (samples_p, samples) = rtrb::RingBuffer::new(tap::AUDIO_SAMPLES);
    let (tick_p, tick) = rtrb::RingBuffer::new(tap::TICK_EVENTS);
    let (map_p, map) = rtrb::RingBuffer::new(tap::MAP_EVENTS);
    let (tx, rx) = mpsc::channel();
    let st = Arc::clone(&stats);
    let queues = Queues {
        can,
        audio,
        samples,
        tick,
        map,
    };
    let join = std::thread::Builder::new()
        .name("recorder".into())
        .stack_size(crate::daemon::run::THREAD_STACK_BYTES)
        .spawn(move || run(&rx, queues, opts, &st))
        .map_err(|e| RecordError::Io {
            path: "recorder thread".into(),
            error: e.to_string(),
        })?;
    Ok(Recorder {
        can: CanTap::new(can_p, Arc::clone(&stats)),
        audio: AudioTap::new(audio_p, samples_p, Arc::clone(&stats)),
        tick: TickTap::new(tick_p, map_p, Arc::clone(&stats)),
        control: RecordControl {
            tx,
            stats,
            join: Some(join),
        },
    })
}

/// The `record` object of `status`: whether a file is being written, the
/// events dropped (queue full), what was written, and the last error.
pub(crate) fn status_json(st: &RecorderStats) -> serde_json::Value {
    let info = st.info();
    serde_json::json!({
        "recording": st.recording.load(Ordering::Relaxed),
        "path": info.path,
        "dropped": st.dropped.get(),
        "messages": st.messages.get(),
        "bytes": st.bytes.get(),
        "files": st.files.get(),
        "error": info.error,
    })
}

/// Waits (bounded) until a `start` has opened its file or failed, so a
/// recording from the start sees the first events.
pub(crate) fn wait_started(st: &RecorderStats, timeout: Duration) {
    let end = std::time::Instant::now() + timeout;
    while std::time::Instant::now() < end {
        let i = st.info();
        if st.recording.load(Ordering::SeqCst) || i.error.is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// How often an open recording drains the taps' queues: a fiftieth of the
/// shortest ring (the audio's 1 s, the ticks' 1.3 s), and a frame of the
/// live view at 50 Hz. It was 5 ms; each wake costs a futex round trip
/// and a context switch: going to 20 ms took the thread from 1.05–1.20 %
/// to 0.65–0.70 % of a core (BENCHMARKS.md, the recorder's CPU rows).
const DRAIN_EVERY: Duration = Duration::from_millis(20);

fn run(rx: &mpsc::Receiver<Cmd>, mut q: Queues, mut opts: RecorderOptions, st: &RecorderStats) {
    let mut file: Option<Open> = idle(&opts, Time::ZERO, st);
    let mut buf = Scratch::default();
    loop {
        // With nothing open, the taps queue nothing (`recording` is false),
        // so the thread sleeps until a command instead of polling.
        let next = if file.is_none() {
            rx.recv()
                .map_err(|mpsc::RecvError| mpsc::RecvTimeoutError::Disconnected)
        } else {
            rx.recv_timeout(DRAIN_EVERY)
        };
        let cmd = match next {
            Err(mpsc::RecvTimeoutError::Timeout) => None,
            Ok(Cmd::Shutdown) | Err(mpsc::RecvTimeoutError::Disconnected) => {
                st.recording.store(false, Ordering::SeqCst);
                let _ = step(&mut q, &mut file, &mut buf, &mut opts, st);
                close(&mut file, st);
                return;
            }
            Ok(c) => Some(c),
        };
        let was_start = matches!(cmd, Some(Cmd::Start(..)));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            if let Some(c) = cmd {
                command(c, &mut q, &mut file, &mut buf, &mut opts, st)?;
            }
            step(&mut q, &mut file, &mut buf, &mut opts, st)
        }));
        let err = match result {
            Ok(Ok(())) => None,
            Ok(Err(e)) => Some(e),
            Err(_) => Some("the recorder panicked; recording stopped".to_owned()),
        };
        if let Some(e) = err {
            st.recording.store(false, Ordering::SeqCst);
            tracing::error!(error = %e, "recording stopped; the robot is not affected");
            st.set_info(|i| {
                i.path = None;
                i.error = Some(e);
            });
            // The sink may be broken: drop it without finishing.
            file = idle(&opts, file.map_or(Time::ZERO, |o| o.last_t), st);
        }
        if was_start {
            st.starts.inc();
        }
    }
}

fn command(
    c: Cmd,
    q: &mut Queues,
    file: &mut Option<Open>,
    buf: &mut Scratch,
    opts: &mut RecorderOptions,
    st: &RecorderStats,
) -> Result<(), String> {
    match c {
        Cmd::Start(path, config, fresh) => {
            let first = rotated_path(&path, 0);
            if fresh && std::fs::symlink_metadata(&first).is_ok() {
                // Refused before anything changes: a recording in
                // progress goes on.
                st.set_info(|i| {
                    i.error = Some(format!(
                        "{}: exists; refusing to overwrite a recording",
                        first.display()
                    ));
                });
                return Ok(());
            }
            st.recording.store(false, Ordering::SeqCst);
            step(q, file, buf, opts, st)?;
            let at = file.as_ref().map_or(Time::ZERO, |o| o.last_t);
            close(file, st);
            let o = open_file(opts, path.clone(), 0, config, at)?;
            st.files.inc();
            *file = Some(o);
            st.set_info(|i| {
                i.path = Some(path.display().to_string());
                i.error = None;
            });
            st.recording.store(true, Ordering::SeqCst);
        }
        Cmd::Stop => {
            st.recording.store(false, Ordering::SeqCst);
            step(q, file, buf, opts, st)?;
            let at = file.as_ref().map_or(Time::ZERO, |o| o.last_t);
            close(file, st);
            st.set_info(|i| i.path = None);
            *file = idle(opts, at, st);
        }
        Cmd::Shutdown => {}
        Cmd::Config(c) => {
            if let Some(o) = file.as_mut() {
                o.config = Some(c.clone());
                let t = o.last_t;
                o.put(topic::CONFIG, t, c.as_bytes())
                    .map_err(|e| io_err(&o.base, &e))?;
            }
        }
    }
    Ok(())
}

fn step(
    q: &mut Queues,
    file: &mut Option<Open>,
    buf: &mut Scratch,
    opts: &mut RecorderOptions,
    st: &RecorderStats,
) -> Result<(), String> {
    let before = file
        .as_ref()
        .map_or((0, 0), |o| (o.w.bytes_written(), o.w.message_count()));
    drain(q, file, buf).map_err(|e| {
        let p = file.as_ref().map(|o| rotated_path(&o.base, o.index));
        io_err(&p.unwrap_or_default(), &e)
    })?;
    if let Some(o) = file.as_ref().filter(|o| o.is_file) {
        st.bytes.add(o.w.bytes_written().saturating_sub(before.0));
        st.messages
            .add(o.w.message_count().saturating_sub(before.1));
    }
    if file
        .as_ref()
        .is_some_and(|o| o.is_file && o.w.bytes_written() >= opts.max_file_bytes)
    {
        if let Some(o) = file.take() {
            let (base, index, config, at) =
                (o.base.clone(), o.index + 1, o.config.clone(), o.last_t);
            finish(o, st)?;
            *file = Some(open_file(opts, base, index, config, at)?);
            st.files.inc();
        }
    }
    Ok(())
}

fn finish(o: Open, st: &RecorderStats) -> Result<(), String> {
    let path = rotated_path(&o.base, o.index);
    let _ = st;
    o.w.finish().map_err(|e| io_err(&path, &e))?;
    Ok(())
}

fn close(file: &mut Option<Open>, st: &RecorderStats) {
    if let Some(o) = file.take().filter(|o| o.is_file) {
        if let Err(e) = finish(o, st) {
            tracing::error!(error = %e, "recording stopped");
            st.set_info(|i| i.error = Some(e));
        }
    }
}

/// Between files: the live view alone (the taps stay on for it), or
/// nothing (the taps off).
fn idle(opts: &RecorderOptions, at: Time, st: &RecorderStats) -> Option<Open> {
    let o = opts.live.clone().and_then(|l| live_only(l, at));
    st.recording.store(o.is_some(), Ordering::SeqCst);
    o
}
