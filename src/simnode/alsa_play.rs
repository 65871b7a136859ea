//! ALSA stereo playback for `sim-node`: the simulated microphone signals go
//! out on a playback device (the snd-aloop Loopback's playback side), so the
//! daemon captures them on the other side exactly as from a real sound card.
//!
//! Invariants: `write` blocks at most one buffer's worth (ALSA paces it in
//! real time), converts without allocating, and recovers from an underrun
//! (EPIPE) in place, counting it.

use crate::config::SampleFormat;
use crate::daemon::threads::audio::AudioError;
use crate::wav::pcm::{to_s16, to_s32};
use alsa::pcm::{Access, Format, HwParams, PCM};
use alsa::{Direction, ValueOr};

/// An open playback stream.
pub(crate) struct AlsaPlayback {
    pcm: PCM,
    format: SampleFormat,
    s16: Vec<i16>,
    s32: Vec<i32>,
    /// Underruns recovered.
    pub underruns: u64,
}

impl std::fmt::Debug for AlsaPlayback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlsaPlayback")
            .field("format", &self.format)
            .finish_non_exhaustive()
    }
}

fn err(device: &str, what: &'static str, e: alsa::Error) -> AudioError {
    AudioError::Open {
        device: device.to_owned(),
        what,
        errno: e.errno(),
    }
}

impl AlsaPlayback {
    /// Opens `device` for interleaved stereo playback.
    pub(crate) fn open(
        device: &str,
        format: SampleFormat,
        rate_hz: u32,
        period_frames: u32,
        buffer_frames: u32,
    ) -> Result<Self, AudioError> {
        let pcm =
            PCM::new(device, Direction::Playback, false).map_err(|e| err(device, "open", e))?;
        {
            let hwp = HwParams::any(&pcm).map_err(|e| err(device, "hw params", e))?;
            hwp.set_access(Access::RWInterleaved)
                .map_err(|e| err(device, "access", e))?;
            hwp.set_format(match format {
                SampleFormat::S16LE => Format::S16LE,
                SampleFormat::S32LE => Format::S32LE,
            })
            .map_err(|e| err(device, "format", e))?;
            hwp.set_channels(2)
                .map_err(|e| err(device, "channels", e))?;
            hwp.set_rate(rate_hz, ValueOr::Nearest)
                .map_err(|e| err(device, "rate", e))?;
            hwp.set_period_size_near(alsa::pcm::Frames::from(period_frames), ValueOr::Nearest)
                .map_err(|e| err(device, "period", e))?;
            hwp.set_buffer_size_near(alsa::pcm::Frames::from(buffer_frames))
                .map_err(|e| err(device, "buffer", e))?;
            pcm.hw_params(&hwp)
                .map_err(|e| err(device, "apply hw params", e))?;
        }
        let cap = 2 * buffer_frames as usize;
        Ok(AlsaPlayback {
            pcm,
            format,
            s16: Vec::with_capacity(cap),
            s32: Vec::with_capacity(cap),
            underruns: 0,
        })
    }

    /// Plays interleaved stereo samples (full scale ±1.0, channel 0 left).
    pub(crate) fn write(&mut self, interleaved: &[f32]) -> Result<(), AudioError> {
        for chunk in interleaved.chunks(self.s16.capacity().max(2) & !1) {
            let r = match self.format {
                SampleFormat::S16LE => {
                    self.s16.clear();
                    self.s16.extend(chunk.iter().map(|&x| to_s16(x)));
                    self.pcm.io_i16().and_then(|io| io.writei(&self.s16))
                }
                SampleFormat::S32LE => {
                    self.s32.clear();
                    self.s32.extend(chunk.iter().map(|&x| to_s32(x)));
                    self.pcm.io_i32().and_then(|io| io.writei(&self.s32))
                }
            };
            if let Err(e) = r {
                if e.errno() == libc::EPIPE && self.pcm.try_recover(e, true).is_ok() {
                    self.underruns += 1;
                } else {
                    return Err(AudioError::DeviceGone { errno: e.errno() });
                }
            }
        }
        Ok(())
    }
}
