//! The audio capture thread: a source of stereo blocks, the localizer, and
//! the recovery rules around them.
//!
//! Purpose: read one period at a time from an [`AudioSource`] (ALSA, or the
//! simulator), run the sound localization on it in the same thread (the DSP
//! takes a few µs per hop, far less than a period, so no ring buffer or
//! second thread is needed between capture and DSP), and publish each new
//! estimate for the control thread.
//!
//! Algorithm: `run_capture` loops until shutdown. Overruns are counted and
//! reset the analysis (the stream has a gap, so a frame that spans it would
//! mix unrelated audio). A vanished device is dropped and reopened with
//! exponential backoff (0.1 s doubling to `audio.reopen_backoff_max_s`); while
//! it is gone the status says so and no estimate is published, so estimates
//! age and the controller fades the sound terms out.
//!
//! Invariants: in steady state the loop allocates nothing, takes no lock and
//! formats no log line: events go to atomic counters and the status word.

use crate::clock::{Clock, Time};
use crate::rt::Counter;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU8, Ordering};
use std::time::Duration;

/// One period of interleaved stereo samples (channel 0 = left).
#[derive(Debug, Clone, Copy)]
pub enum AudioBlock<'a> {
    /// S16_LE samples.
    I16(&'a [i16]),
    /// S32_LE samples.
    I32(&'a [i32]),
    /// Float samples, full scale ±1.0.
    F32(&'a [f32]),
}

impl AudioBlock<'_> {
    #[cfg(test)]
    /// Number of stereo frames.
    pub(crate) fn frames(&self) -> usize {
        match self {
            AudioBlock::I16(s) => s.len() / 2,
            AudioBlock::I32(s) => s.len() / 2,
            AudioBlock::F32(s) => s.len() / 2,
        }
    }
}

/// A capture failure.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// The device could not be opened or configured.
    #[error("audio device {device}: {what} failed (errno {errno})")]
    Open {
        /// PCM name.
        device: String,
        /// The step that failed.
        what: &'static str,
        /// ALSA's errno.
        errno: i32,
    },
    /// The device does not support the configured rate exactly.
    #[error("audio device {device} runs at {got_hz} Hz, not the configured {wanted_hz} Hz")]
    RateMismatch {
        /// PCM name.
        device: String,
        /// Configured rate.
        wanted_hz: u32,
        /// Rate the device chose.
        got_hz: u32,
    },
    /// An overrun (or suspend) happened and was recovered: samples were lost.
    #[error("capture overrun")]
    Overrun,
    /// Nothing to read yet; try again.
    #[error("no data yet")]
    Again,
    /// The device vanished (unplugged, driver gone).
    #[error("audio device gone (errno {errno})")]
    DeviceGone {
        /// The errno that said so.
        errno: i32,
    },
    /// The source ended (a simulator shut down).
    #[error("audio source closed")]
    Closed,
}

/// Something that yields stereo audio one period at a time.
pub trait AudioSource: Send {
    /// The sample rate in Hz.
    fn sample_rate_hz(&self) -> u32;

    /// Blocks until the next period is available; returns it with the time
    /// of its first frame on `clock`.
    fn read(&mut self, clock: &dyn Clock) -> Result<(AudioBlock<'_>, Time), AudioError>;
}

/// Streaming state, as an atomic for the status reporter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum AudioState {
    /// Not opened yet.
    Starting = 0,
    /// Capturing.
    Streaming = 1,
    /// Lost, waiting to reopen.
    Reopening = 2,
    /// Stopped for shutdown.
    Stopped = 3,
}

impl AudioState {
    /// The name used in status replies.
    pub(crate) fn name(self) -> &'static str {
        match self {
            AudioState::Starting => "starting",
            AudioState::Streaming => "streaming",
            AudioState::Reopening => "reopening",
            AudioState::Stopped => "stopped",
        }
    }

    fn from_u8(v: u8) -> Self {
        match v {
            1 => AudioState::Streaming,
            2 => AudioState::Reopening,
            3 => AudioState::Stopped,
            _ => AudioState::Starting,
        }
    }
}

/// Counters and state of the capture thread, read by the reporter.
#[derive(Debug, Default)]
pub struct AudioStats {
    state: AtomicU8,
    /// Periods read.
    pub periods: Counter,
    /// Overruns recovered.
    pub overruns: Counter,
    /// Times the device was (re)opened successfully.
    pub opens: Counter,
    /// Failed open attempts.
    pub open_failures: Counter,
    last_errno: AtomicI32,
}

impl AudioStats {
    /// The current state.
    pub(crate) fn state(&self) -> AudioState {
        AudioState::from_u8(self.state.load(Ordering::Relaxed))
    }

    fn set_state(&self, s: AudioState) {
        self.state.store(s as u8, Ordering::Relaxed);
    }

    /// The errno of the last failure (0 if none).
    pub(crate) fn last_errno(&self) -> i32 {
        self.last_errno.load(Ordering::Relaxed)
    }
}

/// What the capture loop feeds each block to (the localizer, in the daemon).
pub(crate) trait BlockSink {
    /// Processes one block whose first frame was captured at `t_first`.
    fn block(&mut self, block: AudioBlock<'_>, t_first: Time);
    /// The stream had a gap (overrun, reopen): forget partial frames.
    fn gap(&mut self);
}

/// Runs the capture loop until `shutdown` is set. `open` (re)opens the
/// source; it may allocate, it runs only at start and after a loss.
pub(crate) fn run_capture(
    mut open: impl FnMut() -> Result<Box<dyn AudioSource>, AudioError>,
    sink: &mut dyn BlockSink,
    clock: &dyn Clock,
    stats: &AudioStats,
    shutdown: &AtomicBool,
    backoff_max: Duration,
) {
    let mut backoff = Duration::from_millis(100);
    while !shutdown.load(Ordering::Relaxed) {
        let mut source = match open() {
            Ok(s) => s,
            Err(e) => {
                stats.open_failures.inc();
                stats.last_errno.store(errno_of(&e), Ordering::Relaxed);
                stats.set_state(AudioState::Reopening);
                sleep_checking(clock, backoff, shutdown);
                backoff = (backoff * 2).min(backoff_max);
                continue;
            }
        };
        stats.opens.inc();
        stats.set_state(AudioState::Streaming);
        backoff = Duration::from_millis(100);
        sink.gap();
        while !shutdown.load(Ordering::Relaxed) {
            match source.read(clock) {
                Ok((block, t_first)) => {
                    stats.periods.inc();
                    sink.block(block, t_first);
                }
                Err(AudioError::Overrun) => {
                    stats.overruns.inc();
                    sink.gap();
                }
                Err(AudioError::Again) => {}
                Err(e) => {
                    stats.last_errno.store(errno_of(&e), Ordering::Relaxed);
                    stats.set_state(AudioState::Reopening);
                    break;
                }
            }
        }
    }
    stats.set_state(AudioState::Stopped);
}

fn errno_of(e: &AudioError) -> i32 {
    match e {
        AudioError::Open { errno, .. } | AudioError::DeviceGone { errno } => *errno,
        _ => -1,
    }
}

/// Sleeps `d` on `clock` in slices of at most 50 ms, returning early on
/// shutdown.
pub(crate) fn sleep_checking(clock: &dyn Clock, d: Duration, shutdown: &AtomicBool) {
    let end = clock.now() + d;
    loop {
        let now = clock.now();
        if now >= end || shutdown.load(Ordering::Relaxed) {
            return;
        }
        let slice = (end - now).min(Duration::from_millis(50));
        clock.sleep_until(now + slice);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{MockClock, MockMode};
    use std::collections::VecDeque;

    /// A scripted source: each entry is a block of frames or an error.
    struct Script {
        steps: VecDeque<Result<usize, AudioError>>,
        buf: Vec<f32>,
        shutdown_when_empty: &'static AtomicBool,
    }

    impl AudioSource for Script {
        fn sample_rate_hz(&self) -> u32 {
            48_000
        }
        fn read(&mut self, clock: &dyn Clock) -> Result<(AudioBlock<'_>, Time), AudioError> {
            match self.steps.pop_front() {
                Some(Ok(frames)) => {
                    self.buf.resize(frames * 2, 0.25);
                    Ok((AudioBlock::F32(&self.buf), clock.now()))
                }
                Some(Err(e)) => Err(e),
                None => {
                    self.shutdown_when_empty.store(true, Ordering::Relaxed);
                    Err(AudioError::Closed)
                }
            }
        }
    }

    #[derive(Default)]
    struct Sink {
        frames: usize,
        gaps: usize,
    }

    impl BlockSink for Sink {
        fn block(&mut self, block: AudioBlock<'_>, _t: Time) {
            self.frames += block.frames();
        }
        fn gap(&mut self) {
            self.gaps += 1;
        }
    }

    #[test]
    fn overruns_are_counted_and_a_lost_device_is_reopened_with_backoff() {
        static SHUTDOWN: AtomicBool = AtomicBool::new(false);
        let clock = MockClock::new(Time::ZERO, MockMode::AutoAdvance);
        let stats = AudioStats::default();
        let mut sink = Sink::default();
        let mut opens = 0;
        run_capture(
            || {
                opens += 1;
                match opens {
                    // First open: two blocks, an overrun, one block, then gone.
                    1 => Ok(Box::new(Script {
                        steps: VecDeque::from([
                            Ok(512),
                            Ok(512),
                            Err(AudioError::Overrun),
                            Ok(256),
                            Err(AudioError::DeviceGone {
                                errno: libc::ENODEV,
                            }),
                        ]),
                        buf: Vec::new(),
                        shutdown_when_empty: &SHUTDOWN,
                    }) as Box<dyn AudioSource>),
                    // Two failed reopen attempts.
                    2 | 3 => Err(AudioError::Open {
                        device: "hw:9".into(),
                        what: "open",
                        errno: libc::ENOENT,
                    }),
                    // Back: one block, then the script ends (shutdown).
                    _ => Ok(Box::new(Script {
                        steps: VecDeque::from([Ok(128)]),
                        buf: Vec::new(),
                        shutdown_when_empty: &SHUTDOWN,
                    })),
                }
            },
            &mut sink,
            &clock,
            &stats,
            &SHUTDOWN,
            Duration::from_secs(5),
        );
        assert_eq!(sink.frames, 512 + 512 + 256 + 128);
        assert_eq!(stats.periods.get(), 4);
        assert_eq!(stats.overruns.get(), 1);
        assert_eq!(stats.opens.get(), 2);
        assert_eq!(stats.open_failures.get(), 2);
        // A gap at each open and at the overrun.
        assert_eq!(sink.gaps, 3);
        // Backoff 0.1 s then 0.2 s of (virtual) waiting.
        assert_eq!(clock.now(), Time::from_nanos(300_000_000));
        assert_eq!(stats.state(), AudioState::Stopped);
    }
}
