//! Stereo WAV files: a reader that never panics and a writer for tests,
//! benchmarks and the simulator.
//!
//! Purpose: `phonotaxis localize` reads recordings of the two microphones
//! (or raw PCM from a pipe) block by block with [`WavReader`], in bounded
//! memory; the tests, the accuracy benchmark and the simulator write them.
//!
//! Algorithm: RIFF is a sequence of `id, little-endian u32 size, payload`
//! chunks (payloads padded to an even length) inside a `RIFF … WAVE`
//! header. The reader walks the chunks with checked arithmetic, takes the
//! `fmt ` and `data` chunks in any order and skips every other chunk. It
//! accepts integer PCM of 16, 24 or 32 bits and 32-bit IEEE float, plain or
//! as `WAVE_FORMAT_EXTENSIBLE`, at any sample rate, with exactly two
//! channels (channel 0 = left microphone). A `data` size of `0xFFFFFFFF`
//! (written by streaming recorders that never patch the header) means "to
//! the end of the file". A truncated file still yields every complete frame
//! before its [`WavError::Truncated`].
//!
//! Invariants:
//! - [`parse`] is total: any byte string gives `Ok` or a typed [`WavError`],
//!   never a panic (proptest and the `wav_parse` fuzz target check this),
//!   and it allocates at most one sample buffer no larger than the input.
//!   [`parse`] and [`read_file`] collect the blocks of [`WavReader`], so the
//!   whole-file and the streaming readers decode the same samples.
//! - [`WavReader`] holds one block whatever the input's length.
//! - 24-bit samples are returned left-justified in `i32` (`x << 8`), so every
//!   integer format has its full scale at its type's limit.

pub mod pcm;
mod read;
mod stream;
mod write;

pub use read::{parse, read_file, read_from};
pub use stream::{Block, DEFAULT_BLOCK_FRAMES, RawFormat, WavReader};
pub use write::{WavSpec, encode, write};

/// Why a WAV file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum WavError {
    /// The file could not be opened or read (the OS error is the source).
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The data does not start with a `RIFF … WAVE` header.
    #[error("not a WAV file (no RIFF/WAVE header)")]
    NotRiffWave,
    /// Not two channels.
    #[error("{channels} channel(s): a stereo file (left, right microphone) is needed")]
    Channels {
        /// Channels in the file.
        channels: u16,
    },
    /// A sample encoding this reader does not support.
    #[error(
        "unsupported encoding: format tag {format_tag:#06x} with {bits} bits per sample \
         (supported: PCM 16/24/32-bit, IEEE float 32-bit)"
    )]
    UnsupportedEncoding {
        /// The WAVE format tag (1 PCM, 3 float, 0xFFFE extensible's subformat).
        format_tag: u16,
        /// Bits per sample.
        bits: u16,
    },
    /// The file ends inside a header or chunk.
    #[error("truncated file: {0}")]
    Truncated(&'static str),
    /// The data chunk holds no audio frames.
    #[error("no audio: the data chunk is empty")]
    Empty,
    /// A header field is inconsistent.
    #[error("malformed WAV: {0}")]
    Malformed(String),
}

/// How the samples are stored in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Signed 16-bit integer PCM.
    Pcm16,
    /// Signed 24-bit integer PCM (3 bytes per sample).
    Pcm24,
    /// Signed 32-bit integer PCM.
    Pcm32,
    /// 32-bit IEEE float, full scale ±1.0.
    Float32,
}

impl Encoding {
    /// Bytes per sample in the file.
    pub(crate) fn bytes(self) -> usize {
        match self {
            Encoding::Pcm16 => 2,
            Encoding::Pcm24 => 3,
            Encoding::Pcm32 | Encoding::Float32 => 4,
        }
    }
}

/// Interleaved samples, as decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    /// From 16-bit PCM.
    I16(Vec<i16>),
    /// From 24-bit (left-justified: `x << 8`) or 32-bit PCM.
    I32(Vec<i32>),
    /// From 32-bit float.
    F32(Vec<f32>),
}

impl Samples {
    /// Number of samples (all channels).
    pub fn len(&self) -> usize {
        match self {
            Samples::I16(v) => v.len(),
            Samples::I32(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[cfg(test)]
    /// Sample `i` scaled to full scale ±1.0 (0 outside the buffer).
    pub(crate) fn get_f32(&self, i: usize) -> f32 {
        match self {
            Samples::I16(v) => v.get(i).map_or(0.0, |&x| f32::from(x) / 32_768.0),
            Samples::I32(v) => v.get(i).map_or(0.0, |&x| x as f32 / 2_147_483_648.0),
            Samples::F32(v) => v.get(i).copied().unwrap_or(0.0),
        }
    }
}

/// A decoded stereo WAV file.
#[derive(Debug, Clone, PartialEq)]
pub struct Wav {
    /// Sample rate, Hz (> 0).
    pub sample_rate_hz: u32,
    /// Encoding in the file.
    pub encoding: Encoding,
    /// Interleaved left/right samples; at least one frame.
    pub samples: Samples,
}

impl Wav {
    /// Number of stereo frames.
    pub fn frames(&self) -> usize {
        self.samples.len() / 2
    }
}
