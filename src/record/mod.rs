//! Recording a run to MCAP: what the robot heard, sensed and
//! did, for Foxglove and for `phonotaxis replay`.
//!
//! Purpose: the real-time threads hand copies of what passes through them
//! (CAN frames in, audio periods, each control tick's inputs and outputs)
//! to bounded lock-free queues ([`tap`]); a recorder thread
//! ([`recorder`]) drains them, encodes the channels ([`channels`], with
//! Foxglove's schemas in [`foxglove`]; audio losslessly by
//! [`audio_codec`]) and writes MCAP files ([`mcap`]), rotating by size.
//! [`mcap_read`] reads them back for `replay`.
//!
//! Invariants: a tap never waits and never allocates: a full queue drops
//! the event and counts it (`status` shows the drops). Any failure of the
//! recorder (unwritable path, disk full, a panic) stops the recording with
//! a message in `status` and the log; the robot keeps running.

pub mod audio_codec;
pub mod channels;
pub(crate) mod config;
mod file;
mod foxglove;
pub mod live;
pub(crate) mod mcap;
pub mod mcap_read;
pub mod recorder;
pub(crate) mod sim;
pub mod tap;
pub(crate) mod ws;

pub(crate) use config::TelemetryConfig;
pub use recorder::{RecordControl, Recorder, RecorderOptions, RecorderStats, spawn_recorder};
pub use tap::{AudioTap, CanTap, TickRecord, TickTap};

/// Why recording or reading a recording failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created, written or read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        error: String,
    },
    /// The file is not a readable MCAP file.
    #[error("not a readable recording: {0}")]
    Format(&'static str),
    /// An audio message does not decode.
    #[error("bad audio message: {0}")]
    Audio(&'static str),
    /// A message does not parse.
    #[error("bad message on {topic}: {error}")]
    Message {
        /// The topic.
        topic: &'static str,
        /// What was wrong.
        error: String,
    },
    /// The recorder thread is gone.
    #[error("the recorder is not running")]
    NotRunning,
}
