//! ALSA stereo capture: the real [`AudioSource`].
//!
//! Purpose: open the configured PCM (`hw:1,0`, `plughw:…`, `default`, a card
//! id) for interleaved stereo capture in S16_LE or S32_LE at the configured
//! rate, period and buffer sizes, and hand out one period at a time.
//!
//! Algorithm: blocking `readi` of one period into a buffer allocated at open.
//! An overrun (EPIPE) or a suspend (ESTRPIPE) is recovered in place with
//! `snd_pcm_recover` and reported as [`AudioError::Overrun`] so the caller can
//! count it and reset its analysis (the stream has a gap). A vanished device
//! (ENODEV, EBADFD, ENXIO) is [`AudioError::DeviceGone`]: the caller drops the
//! source and reopens with backoff.
//!
//! Invariants: `read` allocates nothing; the rate, channel count and format
//! are exactly what the config asked for, or `open` fails (the localizer's
//! geometry depends on the true sample rate).

use crate::clock::{Clock, Time};
use crate::config::{AudioConfig, SampleFormat};
use crate::daemon::threads::audio::{AudioBlock, AudioError, AudioSource};
use alsa::pcm::{Access, Format, HwParams, PCM};
use alsa::{Direction, ValueOr};
use std::time::Duration;

/// An open ALSA capture stream.
pub(crate) struct AlsaCapture {
    pcm: PCM,
    format: SampleFormat,
    rate_hz: u32,
    period_frames: usize,
    buf16: Vec<i16>,
    buf32: Vec<i32>,
    started: bool,
}

impl std::fmt::Debug for AlsaCapture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlsaCapture")
            .field("format", &self.format)
            .field("rate_hz", &self.rate_hz)
            .field("period_frames", &self.period_frames)
            .finish_non_exhaustive()
    }
}

fn open_err(device: &str, what: &'static str, e: alsa::Error) -> AudioError {
    AudioError::Open {
        device: device.to_owned(),
        what,
        errno: e.errno(),
    }
}

impl AlsaCapture {
    /// Opens and configures the capture device.
    pub(crate) fn open(cfg: &AudioConfig) -> Result<Self, AudioError> {
        let dev = cfg.device.as_str();
        let pcm = PCM::new(dev, Direction::Capture, false).map_err(|e| open_err(dev, "open", e))?;
        let (period, buffer) = {
            let hwp = HwParams::any(&pcm).map_err(|e| open_err(dev, "hw params", e))?;
            hwp.set_access(Access::RWInterleaved)
                .map_err(|e| open_err(dev, "interleaved access", e))?;
            let fmt = match cfg.format {
                SampleFormat::S16LE => Format::S16LE,
                SampleFormat::S32LE => Format::S32LE,
            };
            hwp.set_format(fmt)
                .map_err(|e| open_err(dev, "sample format", e))?;
            hwp.set_channels(2)
                .map_err(|e| open_err(dev, "2 channels", e))?;
            hwp.set_rate(cfg.rate_hz, ValueOr::Nearest)
                .map_err(|e| open_err(dev, "sample rate", e))?;
            hwp.set_period_size_near(
                i64::from(cfg.period_frames) as alsa::pcm::Frames,
                ValueOr::Nearest,
            )
            .map_err(|e| open_err(dev, "period size", e))?;
            hwp.set_buffer_size_near(i64::from(cfg.buffer_frames) as alsa::pcm::Frames)
                .map_err(|e| open_err(dev, "buffer size", e))?;
            pcm.hw_params(&hwp)
                .map_err(|e| open_err(dev, "apply hw params", e))?;
            let cur = pcm
                .hw_params_current()
                .map_err(|e| open_err(dev, "read hw params", e))?;
            let rate = cur.get_rate().map_err(|e| open_err(dev, "read rate", e))?;
            if rate != cfg.rate_hz {
                return Err(AudioError::RateMismatch {
                    device: dev.to_owned(),
                    wanted_hz: cfg.rate_hz,
                    got_hz: rate,
                });
            }
            (
                cur.get_period_size()
                    .map_err(|e| open_err(dev, "read period", e))?,
                cur.get_buffer_size()
                    .map_err(|e| open_err(dev, "read buffer", e))?,
            )
        };
        {
            let swp = pcm
                .sw_params_current()
                .map_err(|e| open_err(dev, "sw params", e))?;
            swp.set_avail_min(period)
                .map_err(|e| open_err(dev, "avail_min", e))?;
            // Never start by itself: `read` starts the stream explicitly.
            swp.set_start_threshold(buffer.saturating_add(1))
                .map_err(|e| open_err(dev, "start threshold", e))?;
            pcm.sw_params(&swp)
                .map_err(|e| open_err(dev, "apply sw params", e))?;
        }
        let period_frames = usize::try_from(period)
            .unwrap_or(cfg.period_frames as usize)
            .max(1);
        let (buf16, buf32) = match cfg.format {
            SampleFormat::S16LE => (vec![0i16; period_frames * 2], Vec::new()),
            SampleFormat::S32LE => (Vec::new(), vec![0i32; period_frames * 2]),
        };
        Ok(AlsaCapture {
            pcm,
            format: cfg.format,
            rate_hz: cfg.rate_hz,
            period_frames,
            buf16,
            buf32,
            started: false,
        })
    }

    fn classify(&self, e: alsa::Error) -> AudioError {
        match e.errno() {
            libc::EPIPE | libc::ESTRPIPE => {
                if self.pcm.try_recover(e, true).is_ok() {
                    AudioError::Overrun
                } else {
                    AudioError::DeviceGone { errno: e.errno() }
                }
            }
            libc::EAGAIN | libc::EINTR => AudioError::Again,
            errno => AudioError::DeviceGone { errno },
        }
    }
}

impl AudioSource for AlsaCapture {
    fn sample_rate_hz(&self) -> u32 {
        self.rate_hz
    }

    fn read(&mut self, clock: &dyn Clock) -> Result<(AudioBlock<'_>, Time), AudioError> {
        if !self.started {
            self.pcm.start().map_err(|e| self.classify(e))?;
            self.started = true;
        }
        let frames = match self.format {
            SampleFormat::S16LE => {
                let io = self
                    .pcm
                    .io_i16()
                    .map_err(|e| AudioError::DeviceGone { errno: e.errno() })?;
                io.readi(&mut self.buf16)
            }
            SampleFormat::S32LE => {
                let io = self
                    .pcm
                    .io_i32()
                    .map_err(|e| AudioError::DeviceGone { errno: e.errno() })?;
                io.readi(&mut self.buf32)
            }
        };
        let frames = match frames {
            Ok(n) => n,
            Err(e) => {
                let err = self.classify(e);
                if matches!(err, AudioError::Overrun) {
                    // After recovery the stream must be started again.
                    self.started = false;
                }
                return Err(err);
            }
        };
        // The last frame of the block has just arrived: date the first one a
        // block earlier.
        let now = clock.now();
        let span = Duration::from_nanos(frames as u64 * 1_000_000_000 / u64::from(self.rate_hz));
        let t_first = Time::from_nanos(now.as_nanos().saturating_sub(span.as_nanos() as u64));
        let block = match self.format {
            SampleFormat::S16LE => AudioBlock::I16(&self.buf16[..frames * 2]),
            SampleFormat::S32LE => AudioBlock::I32(&self.buf32[..frames * 2]),
        };
        Ok((block, t_first))
    }
}
