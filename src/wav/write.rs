//! The WAV writer: canonical headers, plain or `WAVE_FORMAT_EXTENSIBLE`.

use super::{Encoding, pcm};
use std::io::Write;

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WavSpec {
    /// Sample rate, Hz.
    pub sample_rate_hz: u32,
    /// Channels (the reader accepts only 2; others are for tests).
    pub channels: u16,
    /// Sample encoding.
    pub encoding: Encoding,
    /// Write a 40-byte `WAVE_FORMAT_EXTENSIBLE` fmt chunk instead of the
    /// 16-byte plain one.
    pub extensible: bool,
}

/// Writes interleaved `samples` (full scale ±1.0; integer encodings clip
/// and round) as a WAV file.
pub fn write(mut w: impl Write, spec: &WavSpec, samples: &[f32]) -> std::io::Result<()> {
    let bytes = encode(spec, samples)?;
    w.write_all(&bytes)
}

/// The bytes of a WAV file holding `samples`.
pub fn encode(spec: &WavSpec, samples: &[f32]) -> std::io::Result<Vec<u8>> {
    let bps = spec.encoding.bytes();
    let data_len = samples.len() * bps;
    let too_big = || std::io::Error::new(std::io::ErrorKind::InvalidInput, "WAV data over 4 GiB");
    let fmt_len: usize = if spec.extensible { 40 } else { 16 };
    let riff_len = u32::try_from(4 + 8 + fmt_len + 8 + data_len).map_err(|_| too_big())?;
    let tag: u16 = if spec.encoding == Encoding::Float32 {
        3
    } else {
        1
    };
    let bits = (bps * 8) as u16;
    let block = spec.channels.saturating_mul(bps as u16);
    let mut b = Vec::with_capacity(12 + 8 + fmt_len + 8 + data_len);
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&riff_len.to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&(fmt_len as u32).to_le_bytes());
    b.extend_from_slice(&(if spec.extensible { 0xFFFE } else { tag }).to_le_bytes());
    b.extend_from_slice(&spec.channels.to_le_bytes());
    b.extend_from_slice(&spec.sample_rate_hz.to_le_bytes());
    b.extend_from_slice(
        &spec
            .sample_rate_hz
            .saturating_mul(u32::from(block))
            .to_le_bytes(),
    );
    b.extend_from_slice(&block.to_le_bytes());
    b.extend_from_slice(&bits.to_le_bytes());
    if spec.extensible {
        b.extend_from_slice(&22u16.to_le_bytes());
        b.extend_from_slice(&bits.to_le_bytes());
        // Front left | front right.
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&[
            0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
        ]);
    }
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(data_len as u32).to_le_bytes());
    for &x in samples {
        let x = if x.is_nan() { 0.0 } else { x };
        match spec.encoding {
            Encoding::Pcm16 => {
                b.extend_from_slice(&pcm::to_s16(x).to_le_bytes());
            }
            Encoding::Pcm24 => {
                b.extend_from_slice(&pcm::quantize(x, 24).0.to_le_bytes()[..3]);
            }
            Encoding::Pcm32 => {
                b.extend_from_slice(&pcm::to_s32(x).to_le_bytes());
            }
            Encoding::Float32 => b.extend_from_slice(&x.to_le_bytes()),
        }
    }
    Ok(b)
}
