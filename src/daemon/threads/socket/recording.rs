//! `ctl record start NAME` / `ctl record stop`: the control
//! socket's side of the recorder thread.
//!
//! Purpose: start and stop an MCAP recording of a running daemon without a
//! restart, and tell the client whether its file was opened.
//!
//! Algorithm: a start is refused while a recording runs (stop it first:
//! nothing is ended by accident). Otherwise the recorder is asked to open
//! `record_dir/NAME` — a plain `*.mcap` file name the request parser has
//! checked, so a client can only write there — and never to replace a file
//! that exists. The reply waits, polling every [`POLL`] up to
//! [`START_TIMEOUT`], until the recorder has handled that start (its
//! `starts` counter moved on), then reports the open file or the
//! recorder's error. A stop waits likewise until the file is finished.
//!
//! Invariants: no file I/O on the socket runtime (the recorder thread opens
//! and checks the file); the control loop never sees any of this — its tap
//! only reads the recorder's `recording` flag.

use crate::record::recorder::RecordHandle;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// How long a start or stop waits for the recorder thread.
pub(crate) const START_TIMEOUT: Duration = Duration::from_secs(2);
/// How often it looks.
pub(crate) const POLL: Duration = Duration::from_millis(5);

/// Why `record start` or `record stop` failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum RecordingError {
    /// A recording runs already.
    #[error("already recording to {0}; `record stop` first")]
    AlreadyRecording(String),
    /// Nothing is being recorded.
    #[error("not recording")]
    NotRecording,
    /// The recorder could not open the file (the reason is its message).
    #[error("recording not started: {0}")]
    Failed(String),
    /// The recorder thread did not answer in time or is gone.
    #[error("the recorder did not answer within {0:?}")]
    Timeout(Duration),
}

/// The recorder as the control socket drives it.
#[derive(Debug, Clone)]
pub(crate) struct Recording {
    handle: RecordHandle,
    dir: PathBuf,
}

impl Recording {
    /// Recordings go to `dir` (`telemetry.record_dir`).
    pub(crate) fn new(handle: RecordHandle, dir: &Path) -> Recording {
        Recording {
            handle,
            dir: dir.to_path_buf(),
        }
    }

    fn recording(&self) -> bool {
        self.handle.stats().recording.load(Ordering::SeqCst)
    }

    /// Starts recording to `name` (already checked by the request parser)
    /// with `config_json` as the configuration in force; the file's path.
    pub(crate) async fn start(
        &self,
        name: &str,
        config_json: String,
    ) -> Result<PathBuf, RecordingError> {
        let st = self.handle.stats();
        if self.recording() {
            let now = st.info().path.unwrap_or_default();
            return Err(RecordingError::AlreadyRecording(now));
        }
        let path = self.dir.join(name);
        let before = st.starts.get();
        self.handle
            .start(path.clone(), Some(config_json), true)
            .map_err(|_| RecordingError::Timeout(START_TIMEOUT))?;
        self.wait(|| st.starts.get() > before).await?;
        let info = st.info();
        let ours = info.path.as_deref() == Some(&*path.display().to_string());
        if self.recording() && ours {
            return Ok(path);
        }
        Err(RecordingError::Failed(
            info.error
                .unwrap_or_else(|| "the recorder gave no reason".into()),
        ))
    }

    /// Stops the recording; the path of the finished file.
    pub(crate) async fn stop(&self) -> Result<String, RecordingError> {
        let st = self.handle.stats();
        if !self.recording() {
            return Err(RecordingError::NotRecording);
        }
        let path = st.info().path.unwrap_or_default();
        self.handle
            .stop()
            .map_err(|_| RecordingError::Timeout(START_TIMEOUT))?;
        self.wait(|| st.info().path.is_none()).await?;
        Ok(path)
    }

    /// Records a configuration change (no-op while not recording).
    pub(crate) fn config_changed(&self, config_json: impl FnOnce() -> Option<String>) {
        if self.recording() {
            if let Some(j) = config_json() {
                self.handle.config_changed(j);
            }
        }
    }

    async fn wait(&self, done: impl Fn() -> bool) -> Result<(), RecordingError> {
        let end = tokio::time::Instant::now() + START_TIMEOUT;
        while !done() {
            if tokio::time::Instant::now() >= end {
                return Err(RecordingError::Timeout(START_TIMEOUT));
            }
            tokio::time::sleep(POLL).await;
        }
        Ok(())
    }
}
