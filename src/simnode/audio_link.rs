//! An in-memory stereo link from the simulated microphones to the daemon's
//! audio thread (`run --sim`): the producer pushes samples as the simulated
//! world renders them; the consumer is an [`AudioSource`] that hands out one
//! period at a time, dated on the shared clock. For the daemon
//! ([`as_captured`]) each period is quantized to the configured `[audio]
//! format`, as an ALSA capture at that format delivers it (and as the
//! lockstep simulator does), so the daemon's conversion, its localizer and
//! its recordings see the samples a robot's would; the VM rig's playback
//! thread takes the floats ([`for_config`]) and ALSA converts them.
//!
//! Invariants: lock-free (one SPSC ring of samples); neither end allocates
//! after construction; a full ring drops the newest samples and counts them
//! (the daemon's capture fell behind, like an ALSA overrun).

use crate::clock::{Clock, Time};
use crate::config::{AudioConfig, SampleFormat};
use crate::daemon::threads::audio::{AudioBlock, AudioError, AudioSource};
use crate::rt::Counter;
use crate::wav::pcm;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Shared between the two ends.
#[derive(Debug, Default)]
struct Shared {
    /// Clock time of the first frame ever pushed, ns + 1 (0 = none yet).
    t0_ns: AtomicU64,
    dropped: Counter,
}

/// The simulated microphones' end.
#[derive(Debug)]
pub(crate) struct AudioFeed {
    tx: rtrb::Producer<f32>,
    shared: Arc<Shared>,
}

/// The daemon's end: an [`AudioSource`].
#[derive(Debug)]
pub(crate) struct LinkedSource {
    rx: rtrb::Consumer<f32>,
    shared: Arc<Shared>,
    rate_hz: u32,
    period: Vec<f32>,
    /// The period as handed out.
    out: Out,
    frames_read: u64,
    overrun_reported: u64,
}

/// What [`LinkedSource`] hands out: the floats as rendered, or PCM in a
/// buffer of the period's size.
#[derive(Debug)]
enum Out {
    F32,
    S16(Vec<i16>),
    S32(Vec<i32>),
}

/// A link holding up to `capacity_frames` stereo frames, read in periods of
/// `period_frames`.
pub(crate) fn link(
    capacity_frames: usize,
    period_frames: usize,
    rate_hz: u32,
) -> (AudioFeed, LinkedSource) {
    let (tx, rx) = rtrb::RingBuffer::new(2 * capacity_frames.max(period_frames));
    let shared = Arc::new(Shared::default());
    (
        AudioFeed {
            tx,
            shared: Arc::clone(&shared),
        },
        LinkedSource {
            rx,
            shared,
            rate_hz,
            period: vec![0.0; 2 * period_frames.max(1)],
            out: Out::F32,
            frames_read: 0,
            overrun_reported: 0,
        },
    )
}

/// The link both simulated robots use: half a second of audio at the
/// configured rate, read in the configured periods (enough to ride out a
/// daemon that falls behind for a few periods without an overrun).
pub(crate) fn for_config(audio: &AudioConfig) -> (AudioFeed, LinkedSource) {
    let half_second = audio.rate_hz as usize / 2;
    link(half_second, audio.period_frames as usize, audio.rate_hz)
}

/// [`for_config`], the periods quantized to `audio.format` (rounded, and
/// clipped at full scale, as a capture at that format is).
pub(crate) fn as_captured(audio: &AudioConfig) -> (AudioFeed, LinkedSource) {
    let (feed, mut source) = for_config(audio);
    let n = source.period.len();
    source.out = match audio.format {
        SampleFormat::S16LE => Out::S16(vec![0; n]),
        SampleFormat::S32LE => Out::S32(vec![0; n]),
    };
    (feed, source)
}

impl AudioFeed {
    /// Pushes interleaved stereo frames whose first frame was captured at
    /// `t_first` (only the first call's time is used: the stream is
    /// continuous from there).
    pub(crate) fn push(&mut self, interleaved: &[f32], t_first: Time) {
        let _ = self.shared.t0_ns.compare_exchange(
            0,
            t_first.as_nanos().saturating_add(1),
            Ordering::Relaxed,
            Ordering::Relaxed,
        );
        let room = self.tx.slots() & !1;
        let n = interleaved.len().min(room);
        if n < interleaved.len() {
            self.shared
                .dropped
                .add(((interleaved.len() - n) / 2) as u64);
        }
        if let Ok(mut chunk) = self.tx.write_chunk_uninit(n) {
            let (a, b) = chunk.as_mut_slices();
            let (x, y) = interleaved[..n].split_at(a.len());
            for (d, s) in a.iter_mut().zip(x) {
                d.write(*s);
            }
            for (d, s) in b.iter_mut().zip(y) {
                d.write(*s);
            }
            // SAFETY: every slot of both slices was initialised above
            // (`a.len() + b.len() == n == x.len() + y.len()`).
            unsafe { chunk.commit_all() };
        }
    }
}

impl AudioSource for LinkedSource {
    fn sample_rate_hz(&self) -> u32 {
        self.rate_hz
    }

    fn read(&mut self, clock: &dyn Clock) -> Result<(AudioBlock<'_>, Time), AudioError> {
        let need = self.period.len();
        let deadline = clock.now() + Duration::from_millis(500);
        while self.rx.slots() < need {
            if self.rx.is_abandoned() {
                return Err(AudioError::Closed);
            }
            if clock.now() >= deadline {
                return Err(AudioError::Again);
            }
            // Sleep about until the period is complete (at least 1 ms):
            // a real capture device blocks that long too.
            // (The producer may have filled the ring since the check.)
            let missing = need.saturating_sub(self.rx.slots()) / 2;
            let wait_ns =
                (missing as u64 * 1_000_000_000 / u64::from(self.rate_hz.max(1))).max(1_000_000);
            clock.sleep_until(clock.now() + Duration::from_nanos(wait_ns));
        }
        let dropped = self.shared.dropped.get();
        if dropped != self.overrun_reported {
            // Samples were lost on the way: the stream has a gap (the caller
            // resets its analysis), and their time has passed.
            self.frames_read += dropped - self.overrun_reported;
            self.overrun_reported = dropped;
            return Err(AudioError::Overrun);
        }
        let chunk = self.rx.read_chunk(need).map_err(|_| AudioError::Again)?;
        let (a, b) = chunk.as_slices();
        self.period[..a.len()].copy_from_slice(a);
        self.period[a.len()..].copy_from_slice(b);
        chunk.commit_all();
        let t0 = self.shared.t0_ns.load(Ordering::Relaxed).saturating_sub(1);
        let t_first =
            Time::from_nanos(t0 + self.frames_read * 1_000_000_000 / u64::from(self.rate_hz));
        self.frames_read += (need / 2) as u64;
        let block = match &mut self.out {
            Out::F32 => AudioBlock::F32(&self.period),
            Out::S16(b) => {
                for (d, &x) in b.iter_mut().zip(&self.period) {
                    *d = pcm::to_s16(x);
                }
                AudioBlock::I16(b)
            }
            Out::S32(b) => {
                for (d, &x) in b.iter_mut().zip(&self.period) {
                    *d = pcm::to_s32(x);
                }
                AudioBlock::I32(b)
            }
        };
        Ok((block, t_first))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{MockClock, MockMode};

    #[test]
    fn periods_arrive_in_order_with_their_times() {
        let clock = MockClock::new(Time::ZERO, MockMode::AutoAdvance);
        let (mut feed, mut src) = link(1024, 4, 1000);
        let samples: Vec<f32> = (0..16).map(|i| i as f32).collect();
        feed.push(&samples[..6], Time::from_nanos(7_000_000));
        feed.push(&samples[6..], Time::from_nanos(999));
        let (b, t) = src.read(&clock).unwrap();
        match b {
            AudioBlock::F32(s) => assert_eq!(s, &samples[..8]),
            _ => panic!(),
        }
        assert_eq!(t, Time::from_nanos(7_000_000));
        let (b, t) = src.read(&clock).unwrap();
        match b {
            AudioBlock::F32(s) => assert_eq!(s, &samples[8..16]),
            _ => panic!(),
        }
        assert_eq!(t, Time::from_nanos(11_000_000), "4 frames later at 1 kHz");
        // Nothing more: gives up after its wait, without blocking forever.
        assert!(matches!(src.read(&clock), Err(AudioError::Again)));
        drop(feed);
        assert!(matches!(src.read(&clock), Err(AudioError::Closed)));
    }

    #[test]
    fn the_daemons_end_hands_out_the_configured_pcm() {
        let clock = MockClock::new(Time::ZERO, MockMode::AutoAdvance);
        let x = [0.5f32, -0.25, 1.5, -1.5, 1.0e-5, -3.0e-5, 0.0, f32::NAN];
        for (format, want) in [
            (
                SampleFormat::S16LE,
                vec![16384, -8192, 32767, -32768, 0, -1, 0, 0],
            ),
            (
                SampleFormat::S32LE,
                vec![
                    1 << 30,
                    -(1 << 29),
                    i32::MAX,
                    i32::MIN,
                    21_475,
                    -64_425,
                    0,
                    0,
                ],
            ),
        ] {
            let audio = AudioConfig {
                format,
                period_frames: 4,
                ..AudioConfig::default()
            };
            let (mut feed, mut src) = as_captured(&audio);
            feed.push(&x, Time::ZERO);
            let got: Vec<i64> = match src.read(&clock).unwrap().0 {
                AudioBlock::I16(b) if format == SampleFormat::S16LE => {
                    b.iter().map(|&v| i64::from(v)).collect()
                }
                AudioBlock::I32(b) if format == SampleFormat::S32LE => {
                    b.iter().map(|&v| i64::from(v)).collect()
                }
                _ => panic!("{format:?}: the wrong block"),
            };
            let want: Vec<i64> = want.iter().map(|&v: &i32| i64::from(v)).collect();
            assert_eq!(got, want, "{format:?}");
        }
    }
}
