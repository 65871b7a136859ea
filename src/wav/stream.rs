//! The streaming reader: a WAV header walked on any [`Read`], or raw
//! interleaved PCM, then the samples in fixed blocks.
//!
//! Purpose: `phonotaxis localize` runs over recordings of any length (a file,
//! or `arecord … | phonotaxis localize -`) in bounded memory: the reader
//! holds one block of bytes and one block of decoded samples, whatever the
//! length of the input.
//!
//! Algorithm: the header walk is the one described in the module header of
//! [`super`] — `RIFF … WAVE`, then chunks, skipping unknown ones by reading
//! them into a small scratch buffer — and it stops at the `data` chunk once
//! the `fmt ` chunk is known. A `data` chunk before the `fmt ` chunk is
//! skipped over and, once `fmt ` has been read, returned to by seeking
//! (only on seekable inputs; a pipe gives [`WavError::Malformed`]). Then
//! [`WavReader::next_block`] fills its byte buffer (never past the declared
//! data size), decodes every complete frame and keeps the bytes of a partial
//! frame for the next call.
//!
//! Invariants:
//! - Every input gives `Ok` or a typed [`WavError`], never a panic.
//! - The samples delivered are exactly those [`super::parse`] returns for
//!   the same bytes (it is built on this reader), block after block.
//! - A truncated input first delivers every complete frame it holds; the
//!   next call then gives [`WavError::Truncated`] (and keeps giving it).
//! - Memory: `block_frames` frames of bytes and of samples, plus a
//!   64-byte scratch; nothing grows with the input.

use super::{Encoding, WavError};
use std::io::{Read, Seek, SeekFrom};

const TAG_PCM: u16 = 0x0001;
const TAG_FLOAT: u16 = 0x0003;
const TAG_EXTENSIBLE: u16 = 0xFFFE;
/// The GUID tail shared by the KSDATAFORMAT subformats of PCM and float.
const GUID_TAIL: [u8; 14] = [
    0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
];
/// The largest `fmt ` prefix that matters (WAVE_FORMAT_EXTENSIBLE).
const FMT_MAX: usize = 40;
/// Frames per block unless the caller asks otherwise.
pub const DEFAULT_BLOCK_FRAMES: usize = 16_384;

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(
        b.get(at..at.checked_add(2)?)?.try_into().ok()?,
    ))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// The fields of a `fmt ` chunk that matter.
struct Format {
    tag: u16,
    channels: u16,
    rate: u32,
    block_align: u16,
    bits: u16,
}

fn parse_fmt(c: &[u8]) -> Result<Format, WavError> {
    let short = || WavError::Truncated("fmt chunk shorter than 16 bytes");
    let mut f = Format {
        tag: u16_at(c, 0).ok_or_else(short)?,
        channels: u16_at(c, 2).ok_or_else(short)?,
        rate: u32_at(c, 4).ok_or_else(short)?,
        block_align: u16_at(c, 12).ok_or_else(short)?,
        bits: u16_at(c, 14).ok_or_else(short)?,
    };
    if f.tag == TAG_EXTENSIBLE {
        // cbSize(2) validBits(2) channelMask(4) subformat GUID(16).
        let guid = c.get(24..40).ok_or(WavError::Truncated(
            "WAVE_FORMAT_EXTENSIBLE fmt chunk shorter than 40 bytes",
        ))?;
        if guid[2..] != GUID_TAIL {
            return Err(WavError::UnsupportedEncoding {
                format_tag: TAG_EXTENSIBLE,
                bits: f.bits,
            });
        }
        f.tag = u16::from_le_bytes([guid[0], guid[1]]);
    }
    Ok(f)
}

fn encoding_of(f: &Format) -> Result<Encoding, WavError> {
    match (f.tag, f.bits) {
        (TAG_PCM, 16) => Ok(Encoding::Pcm16),
        (TAG_PCM, 24) => Ok(Encoding::Pcm24),
        (TAG_PCM, 32) => Ok(Encoding::Pcm32),
        (TAG_FLOAT, 32) => Ok(Encoding::Float32),
        (format_tag, bits) => Err(WavError::UnsupportedEncoding { format_tag, bits }),
    }
}

/// Checks a `fmt ` chunk for a stereo file this reader decodes.
fn validate(fmt: &Format) -> Result<Encoding, WavError> {
    if fmt.channels != 2 {
        return Err(WavError::Channels {
            channels: fmt.channels,
        });
    }
    let encoding = encoding_of(fmt)?;
    if fmt.rate == 0 {
        return Err(WavError::Malformed("sample rate 0".into()));
    }
    let frame = 2 * encoding.bytes();
    if usize::from(fmt.block_align) != frame {
        return Err(WavError::Malformed(format!(
            "block align {} for 2 channels of {} bits (expected {frame})",
            fmt.block_align, fmt.bits
        )));
    }
    Ok(encoding)
}

/// The sample layouts of raw PCM input (ALSA's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawFormat {
    /// Signed 16-bit little-endian.
    S16Le,
    /// Signed 32-bit little-endian.
    S32Le,
    /// 32-bit IEEE float little-endian, full scale ±1.0.
    FloatLe,
}

impl RawFormat {
    /// The encoding of such samples.
    pub(crate) fn encoding(self) -> Encoding {
        match self {
            RawFormat::S16Le => Encoding::Pcm16,
            RawFormat::S32Le => Encoding::Pcm32,
            RawFormat::FloatLe => Encoding::Float32,
        }
    }
}

impl std::str::FromStr for RawFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "S16_LE" => Ok(RawFormat::S16Le),
            "S32_LE" => Ok(RawFormat::S32Le),
            "FLOAT_LE" => Ok(RawFormat::FloatLe),
            other => Err(format!(
                "unknown raw format {other:?} (S16_LE, S32_LE or FLOAT_LE)"
            )),
        }
    }
}

/// One block of decoded interleaved samples (left, right, left, …).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Block<'a> {
    /// From 16-bit PCM.
    I16(&'a [i16]),
    /// From 24-bit (left-justified: `x << 8`) or 32-bit PCM.
    I32(&'a [i32]),
    /// From 32-bit float.
    F32(&'a [f32]),
}

impl Block<'_> {
    /// Samples in the block (both channels).
    pub(crate) fn len(&self) -> usize {
        match self {
            Block::I16(v) => v.len(),
            Block::I32(v) => v.len(),
            Block::F32(v) => v.len(),
        }
    }

    /// Whether the block is empty (the end of the input).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The decoded-sample buffer, in the input's type.
#[derive(Debug)]
enum Decoded {
    I16(Vec<i16>),
    I32(Vec<i32>),
    F32(Vec<f32>),
}

/// Where the reader stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// More may come.
    Reading,
    /// The input ended cleanly.
    Done,
    /// The input ended with this error; it is given again on every call.
    Failed(&'static str),
}

/// A stereo sample stream in fixed blocks. See the module header.
#[derive(Debug)]
pub struct WavReader<R> {
    inner: R,
    /// Named in I/O errors.
    origin: String,
    sample_rate_hz: u32,
    encoding: Encoding,
    raw: bool,
    /// Data bytes not yet read; `None`: to the end of the input.
    remaining: Option<u64>,
    bytes: Vec<u8>,
    /// Bytes of a partial frame at the start of `bytes`.
    carry: usize,
    decoded: Decoded,
    /// Frames delivered so far.
    frames: u64,
    state: State,
}

/// Reads until `buf` is full or the input ends; the count read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Reads and drops `n` bytes; the count actually there.
fn skip(r: &mut impl Read, n: u64) -> std::io::Result<u64> {
    std::io::copy(&mut r.by_ref().take(n), &mut std::io::sink())
}

/// Seeks a reader back to a data chunk, if it can.
trait Rewind {
    fn rewind_to(&mut self, pos: u64) -> std::io::Result<bool>;
    fn position(&mut self) -> std::io::Result<Option<u64>>;
}

/// An input that cannot seek (a pipe).
struct NoSeek<R>(R);

impl<R: Read> Read for NoSeek<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl<R> Rewind for NoSeek<R> {
    fn rewind_to(&mut self, _: u64) -> std::io::Result<bool> {
        Ok(false)
    }
    fn position(&mut self) -> std::io::Result<Option<u64>> {
        Ok(None)
    }
}

/// An input that can seek (a file, a slice).
struct CanSeek<R>(R);

impl<R: Read> Read for CanSeek<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl<R: Seek> Rewind for CanSeek<R> {
    fn rewind_to(&mut self, pos: u64) -> std::io::Result<bool> {
        self.0.seek(SeekFrom::Start(pos)).map(|_| true)
    }
    fn position(&mut self) -> std::io::Result<Option<u64>> {
        self.0.stream_position().map(Some)
    }
}

/// What the header walk found.
#[derive(Clone, Copy)]
struct Header {
    rate: u32,
    encoding: Encoding,
    /// `None`: the data runs to the end of the input.
    data_len: Option<u64>,
}

/// Walks the chunks up to the start of the samples (see the module header).
fn walk(r: &mut (impl Read + Rewind), origin: &str) -> Result<Header, WavError> {
    let io = |source| WavError::Io {
        path: origin.to_owned(),
        source,
    };
    let mut riff = [0u8; 12];
    let n = read_full(r, &mut riff).map_err(io)?;
    if !b"RIFF".starts_with(&riff[..n.min(4)]) {
        return Err(WavError::NotRiffWave);
    }
    if n < 12 {
        return Err(WavError::Truncated(if n == 0 {
            "empty file"
        } else {
            "shorter than the 12-byte RIFF header"
        }));
    }
    if &riff[..4] != b"RIFF" || &riff[8..12] != b"WAVE" {
        return Err(WavError::NotRiffWave);
    }
    let mut fmt: Option<Format> = None;
    // A data chunk met before the fmt chunk: (offset of its body, size).
    let mut early_data: Option<(u64, Option<u64>)> = None;
    loop {
        let mut head = [0u8; 8];
        let got = read_full(r, &mut head).map_err(io)?;
        if got == 0 {
            break;
        }
        if got < 8 {
            return Err(WavError::Truncated("inside a chunk header"));
        }
        let id = &head[..4];
        let size = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        let len = (size != u32::MAX).then_some(u64::from(size));
        if id == b"data" {
            if let Some(f) = &fmt {
                return Ok(Header {
                    rate: f.rate,
                    encoding: validate(f)?,
                    data_len: len,
                });
            }
            let Some(pos) = r.position().map_err(io)? else {
                return Err(WavError::Malformed(
                    "the data chunk comes before the fmt chunk, which needs a seekable input \
                     (not a pipe)"
                        .into(),
                ));
            };
            early_data = Some((pos, len));
            match len {
                Some(l) => {
                    if skip(r, l).map_err(io)? < l {
                        return Err(WavError::Truncated("data chunk ends early"));
                    }
                    skip(r, l & 1).map_err(io)?;
                }
                // "To the end of the file": no fmt chunk can follow.
                None => break,
            }
            continue;
        }
        let size = u64::from(size);
        if id == b"fmt " {
            let mut body = [0u8; FMT_MAX];
            let want = size.min(FMT_MAX as u64) as usize;
            let got = read_full(r, &mut body[..want]).map_err(io)?;
            let rest = size - want as u64;
            if got < want || skip(r, rest).map_err(io)? < rest {
                return Err(WavError::Truncated("fmt chunk ends early"));
            }
            let f = parse_fmt(&body[..want])?;
            if let Some((pos, data_len)) = early_data {
                let encoding = validate(&f)?;
                if !r.rewind_to(pos).map_err(io)? {
                    return Err(WavError::Malformed("cannot seek back to the data".into()));
                }
                return Ok(Header {
                    rate: f.rate,
                    encoding,
                    data_len,
                });
            }
            fmt = Some(f);
        } else if skip(r, size).map_err(io)? < size {
            return Err(WavError::Truncated("a chunk ends early"));
        }
        // A missing pad byte at the very end is harmless.
        skip(r, size & 1).map_err(io)?;
    }
    Err(WavError::Malformed(
        if fmt.is_none() {
            "no fmt chunk"
        } else {
            "no data chunk"
        }
        .into(),
    ))
}

impl<R: Read> WavReader<R> {
    /// A WAV file read from a stream that cannot seek (a pipe, stdin).
    /// I/O errors are reported with `origin` as the path.
    pub fn from_pipe(mut r: R, origin: &str, block_frames: usize) -> Result<Self, WavError> {
        let h = walk(&mut NoSeek(&mut r), origin)?;
        Ok(Self::with_header(r, origin, h, false, block_frames))
    }

    /// Raw interleaved stereo PCM at `sample_rate_hz` (no header).
    pub(crate) fn raw(
        r: R,
        origin: &str,
        sample_rate_hz: u32,
        format: RawFormat,
        block_frames: usize,
    ) -> Result<Self, WavError> {
        if sample_rate_hz == 0 {
            return Err(WavError::Malformed("sample rate 0".into()));
        }
        let h = Header {
            rate: sample_rate_hz,
            encoding: format.encoding(),
            data_len: None,
        };
        Ok(Self::with_header(r, origin, h, true, block_frames))
    }
}

impl<R: Read + Seek> WavReader<R> {
    /// A WAV file read from a seekable input (a file, a byte slice).
    /// I/O errors are reported with `origin` as the path.
    pub fn new(mut r: R, origin: &str, block_frames: usize) -> Result<Self, WavError> {
        let h = walk(&mut CanSeek(&mut r), origin)?;
        Ok(Self::with_header(r, origin, h, false, block_frames))
    }
}

impl WavReader<std::fs::File> {
    /// Opens the WAV file at `path`.
    pub fn open(path: &std::path::Path, block_frames: usize) -> Result<Self, WavError> {
        let origin = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| WavError::Io {
            path: origin.clone(),
            source,
        })?;
        Self::new(f, &origin, block_frames)
    }
}

impl<R: Read> WavReader<R> {
    fn with_header(inner: R, origin: &str, h: Header, raw: bool, block_frames: usize) -> Self {
        let (sample_rate_hz, encoding, remaining) = (h.rate, h.encoding, h.data_len);
        let frames = block_frames.max(1);
        let decoded = match encoding {
            Encoding::Pcm16 => Decoded::I16(Vec::with_capacity(2 * frames)),
            Encoding::Pcm24 | Encoding::Pcm32 => Decoded::I32(Vec::with_capacity(2 * frames)),
            Encoding::Float32 => Decoded::F32(Vec::with_capacity(2 * frames)),
        };
        WavReader {
            inner,
            origin: origin.to_owned(),
            sample_rate_hz,
            encoding,
            raw,
            remaining,
            bytes: vec![0; frames * 2 * encoding.bytes()],
            carry: 0,
            decoded,
            frames: 0,
            state: State::Reading,
        }
    }

    /// Boxes the input (one type for files, pipes and raw input).
    pub(crate) fn boxed(self) -> WavReader<Box<dyn Read>>
    where
        R: 'static,
    {
        WavReader {
            inner: Box::new(self.inner),
            origin: self.origin,
            sample_rate_hz: self.sample_rate_hz,
            encoding: self.encoding,
            raw: self.raw,
            remaining: self.remaining,
            bytes: self.bytes,
            carry: self.carry,
            decoded: self.decoded,
            frames: self.frames,
            state: self.state,
        }
    }

    /// Frames per block from now on (at least 1); blocks then hold exactly
    /// this many frames except at the end of the input.
    pub(crate) fn set_block_frames(&mut self, frames: usize) {
        let frames = frames.max(1);
        let bytes = frames * 2 * self.encoding.bytes();
        // The carried partial frame (shorter than a frame) stays at the start.
        self.bytes.resize(bytes, 0);
        self.bytes.shrink_to_fit();
        let samples = 2 * frames;
        match &mut self.decoded {
            Decoded::I16(v) => *v = Vec::with_capacity(samples),
            Decoded::I32(v) => *v = Vec::with_capacity(samples),
            Decoded::F32(v) => *v = Vec::with_capacity(samples),
        }
    }

    #[cfg(test)]
    /// Frames per block.
    pub(crate) fn block_frames(&self) -> usize {
        self.bytes.len() / (2 * self.encoding.bytes())
    }

    /// Sample rate, Hz (> 0).
    pub(crate) fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// Encoding of the samples.
    pub(crate) fn encoding(&self) -> Encoding {
        self.encoding
    }

    #[cfg(test)]
    /// Stereo frames delivered so far.
    pub(crate) fn frames_read(&self) -> u64 {
        self.frames
    }

    /// Data bytes still expected (`None`: to the end of the input), a
    /// capacity hint.
    pub(crate) fn remaining_bytes(&self) -> Option<u64> {
        self.remaining
    }

    /// The next block of complete frames; an empty block at the clean end
    /// of the input. After the last complete frames of a truncated input
    /// the next call gives [`WavError::Truncated`]; an input without any
    /// frame gives [`WavError::Empty`].
    pub fn next_block(&mut self) -> Result<Block<'_>, WavError> {
        match self.state {
            State::Done => return Ok(self.empty()),
            State::Failed(why) => return Err(WavError::Truncated(why)),
            State::Reading => {}
        }
        let frame = 2 * self.encoding.bytes();
        let cap = match self.remaining {
            Some(r) => (self.carry as u64 + r).min(self.bytes.len() as u64) as usize,
            None => self.bytes.len(),
        };
        let want = cap - self.carry;
        let got =
            read_full(&mut self.inner, &mut self.bytes[self.carry..cap]).map_err(|source| {
                WavError::Io {
                    path: self.origin.clone(),
                    source,
                }
            })?;
        if let Some(r) = &mut self.remaining {
            *r -= got as u64;
        }
        let have = self.carry + got;
        let whole = have - have % frame;
        let ended = got < want || self.remaining == Some(0);
        if ended {
            self.state = if have > whole {
                State::Failed(if self.raw {
                    "the input ends inside a frame"
                } else {
                    "data chunk ends inside a frame"
                })
            } else if self.remaining.is_some_and(|r| r > 0) {
                State::Failed("data chunk ends early")
            } else if self.frames == 0 && whole == 0 {
                return Err(WavError::Empty);
            } else {
                State::Done
            };
        }
        self.decode(whole);
        self.bytes.copy_within(whole..have, 0);
        self.carry = have - whole;
        self.frames += (whole / frame) as u64;
        if whole == 0 {
            return match self.state {
                State::Failed(why) => Err(WavError::Truncated(why)),
                _ => Ok(self.empty()),
            };
        }
        Ok(self.block())
    }

    fn empty(&mut self) -> Block<'_> {
        match &mut self.decoded {
            Decoded::I16(v) => {
                v.clear();
                Block::I16(v)
            }
            Decoded::I32(v) => {
                v.clear();
                Block::I32(v)
            }
            Decoded::F32(v) => {
                v.clear();
                Block::F32(v)
            }
        }
    }

    fn block(&self) -> Block<'_> {
        match &self.decoded {
            Decoded::I16(v) => Block::I16(v),
            Decoded::I32(v) => Block::I32(v),
            Decoded::F32(v) => Block::F32(v),
        }
    }

    /// Decodes the first `len` bytes (whole frames) into `decoded`.
    fn decode(&mut self, len: usize) {
        let data = &self.bytes[..len];
        match (&mut self.decoded, self.encoding) {
            (Decoded::I16(v), _) => {
                v.clear();
                v.extend(
                    data.chunks_exact(2)
                        .map(|b| i16::from_le_bytes([b[0], b[1]])),
                );
            }
            (Decoded::I32(v), Encoding::Pcm24) => {
                v.clear();
                v.extend(
                    data.chunks_exact(3)
                        .map(|b| i32::from_le_bytes([0, b[0], b[1], b[2]])),
                );
            }
            (Decoded::I32(v), _) => {
                v.clear();
                v.extend(
                    data.chunks_exact(4)
                        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
            (Decoded::F32(v), _) => {
                v.clear();
                v.extend(
                    data.chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Samples, WavSpec, encode, parse};
    use super::*;
    use proptest::prelude::*;

    /// Hands out its bytes in pieces of the given sizes, cyclically.
    struct Pieces<'a> {
        data: &'a [u8],
        sizes: Vec<usize>,
        at: usize,
    }

    impl Read for Pieces<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let want = self.sizes[self.at % self.sizes.len()].max(1);
            self.at += 1;
            let n = want.min(buf.len()).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    const ENCODINGS: [Encoding; 4] = [
        Encoding::Pcm16,
        Encoding::Pcm24,
        Encoding::Pcm32,
        Encoding::Float32,
    ];

    fn wav_bytes(enc: Encoding, frames: usize) -> Vec<u8> {
        let spec = WavSpec {
            sample_rate_hz: 48_000,
            channels: 2,
            encoding: enc,
            extensible: enc == Encoding::Pcm32,
        };
        let x: Vec<f32> = (0..2 * frames)
            .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        encode(&spec, &x).unwrap()
    }

    /// Every sample as `f64` bits, and the outcome.
    fn drain<R: Read>(mut r: WavReader<R>) -> (Vec<u64>, Result<(), WavError>) {
        let mut v = Vec::new();
        loop {
            match r.next_block() {
                Ok(b) if b.is_empty() => return (v, Ok(())),
                Ok(Block::I16(b)) => v.extend(b.iter().map(|&x| f64::from(x).to_bits())),
                Ok(Block::I32(b)) => v.extend(b.iter().map(|&x| f64::from(x).to_bits())),
                Ok(Block::F32(b)) => v.extend(b.iter().map(|&x| f64::from(x).to_bits())),
                Err(e) => return (v, Err(e)),
            }
        }
    }

    fn bits(s: &Samples) -> Vec<u64> {
        match s {
            Samples::I16(v) => v.iter().map(|&x| f64::from(x).to_bits()).collect(),
            Samples::I32(v) => v.iter().map(|&x| f64::from(x).to_bits()).collect(),
            Samples::F32(v) => v.iter().map(|&x| f64::from(x).to_bits()).collect(),
        }
    }

    #[test]
    fn truncated_data_gives_every_complete_frame_then_the_error() {
        for enc in ENCODINGS {
            let full = wav_bytes(enc, 100);
            let frame = 2 * enc.bytes();
            let whole = bits(&parse(&full).unwrap().samples);
            let head = full.len() - 100 * frame;
            // Cut after 37 frames and a half.
            let cut = &full[..head + 37 * frame + frame / 2];
            let r = WavReader::from_pipe(cut, "cut", 8).unwrap();
            let (got, end) = drain(r);
            assert_eq!(got, whole[..2 * 37], "{enc:?}");
            assert!(
                matches!(end, Err(WavError::Truncated(m)) if m.contains("inside a frame")),
                "{enc:?} {end:?}"
            );
            // Cut on a frame boundary: the declared size is not reached.
            let r = WavReader::from_pipe(&full[..head + 40 * frame], "cut", 16).unwrap();
            let (got, end) = drain(r);
            assert_eq!(got.len(), 80);
            assert!(matches!(
                end,
                Err(WavError::Truncated("data chunk ends early"))
            ));
        }
    }

    #[test]
    fn the_error_repeats_and_the_clean_end_stays_clean() {
        let full = wav_bytes(Encoding::Pcm16, 10);
        let mut r = WavReader::from_pipe(&full[..full.len() - 2], "x", 4).unwrap();
        let mut frames = 0;
        while let Ok(b) = r.next_block() {
            assert!(!b.is_empty());
            frames += b.len() / 2;
        }
        assert_eq!(frames, 9);
        assert!(r.next_block().is_err());
        let mut r = WavReader::from_pipe(&full[..], "x", 4).unwrap();
        while !r.next_block().unwrap().is_empty() {}
        assert!(r.next_block().unwrap().is_empty());
        assert_eq!(r.frames_read(), 10);
    }

    #[test]
    fn raw_input_in_every_format() {
        let x: Vec<i16> = (0..20).map(|i| i * 100 - 1000).collect();
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        let r = WavReader::raw(&bytes[..], "-", 16_000, RawFormat::S16Le, 3).unwrap();
        assert_eq!(r.sample_rate_hz(), 16_000);
        let (got, end) = drain(r);
        assert!(end.is_ok());
        assert_eq!(got.len(), 20);
        assert_eq!(f64::from_bits(got[3]), -700.0);
        let f: Vec<u8> = [0.5f32, -0.25, 1.0, 0.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let (got, _) = drain(WavReader::raw(&f[..], "-", 8_000, RawFormat::FloatLe, 64).unwrap());
        assert_eq!(f64::from_bits(got[1]), -0.25);
        let i: Vec<u8> = [i32::MIN, 7].iter().flat_map(|v| v.to_le_bytes()).collect();
        let (got, _) = drain(WavReader::raw(&i[..], "-", 8_000, RawFormat::S32Le, 64).unwrap());
        assert_eq!(f64::from_bits(got[0]), f64::from(i32::MIN));
        // Half a frame at the end, nothing at all, rate 0.
        let (got, end) =
            drain(WavReader::raw(&bytes[..6], "-", 8_000, RawFormat::S16Le, 2).unwrap());
        assert_eq!(got.len(), 2);
        assert!(matches!(end, Err(WavError::Truncated(m)) if m.contains("input ends")));
        let (_, end) = drain(WavReader::raw(&b""[..], "-", 8_000, RawFormat::S16Le, 2).unwrap());
        assert!(matches!(end, Err(WavError::Empty)));
        assert!(WavReader::raw(&b""[..], "-", 0, RawFormat::S16Le, 2).is_err());
        assert_eq!("FLOAT_LE".parse::<RawFormat>(), Ok(RawFormat::FloatLe));
        assert!("U8".parse::<RawFormat>().is_err());
    }

    #[test]
    fn data_before_fmt_needs_a_seekable_input() {
        let good = wav_bytes(Encoding::Pcm16, 10);
        // RIFF header, then data, then fmt.
        let mut b = good[..12].to_vec();
        b.extend_from_slice(&good[36..]);
        b.extend_from_slice(&good[12..36]);
        let w = parse(&b).unwrap();
        assert_eq!(w.frames(), 10);
        assert_eq!(bits(&w.samples), bits(&parse(&good).unwrap().samples));
        let e = WavReader::from_pipe(&b[..], "pipe", 4).unwrap_err();
        assert!(
            matches!(&e, WavError::Malformed(m) if m.contains("seekable")),
            "{e}"
        );
    }

    #[test]
    fn block_size_can_change_between_blocks() {
        let full = wav_bytes(Encoding::Pcm24, 50);
        let whole = bits(&parse(&full).unwrap().samples);
        let mut r = WavReader::from_pipe(&full[..], "x", 7).unwrap();
        let mut got = Vec::new();
        for size in [3, 11, 1, 20, 64] {
            r.set_block_frames(size);
            assert_eq!(r.block_frames(), size);
            if let Ok(Block::I32(b)) = r.next_block() {
                assert!(b.len() <= 2 * size);
                got.extend(b.iter().map(|&x| f64::from(x).to_bits()));
            }
        }
        assert_eq!(got, whole);
    }

    proptest! {
        #[test]
        fn streaming_equals_parse_for_any_pieces_and_blocks(
            enc in 0usize..4,
            frames in 1usize..300,
            cut in proptest::option::of(0usize..3000),
            block in 1usize..100,
            sizes in proptest::collection::vec(1usize..50, 1..5),
        ) {
            let enc = ENCODINGS[enc];
            let mut b = wav_bytes(enc, frames);
            let head = b.len() - frames * 2 * enc.bytes();
            if let Some(c) = cut {
                b.truncate(c);
            }
            let whole = parse(&b);
            let piped = WavReader::from_pipe(Pieces { data: &b, sizes, at: 0 }, "p", block);
            match (whole, piped) {
                (Ok(w), Ok(r)) => {
                    let (got, end) = drain(r);
                    prop_assert!(end.is_ok());
                    prop_assert_eq!(got, bits(&w.samples));
                }
                (Err(a), Ok(r)) => {
                    // Only the samples can be at fault: the stream gives
                    // the complete frames, then the same error.
                    let (got, end) = drain(r);
                    let frame = 2 * enc.bytes();
                    let body = b.len().saturating_sub(head);
                    prop_assert_eq!(got.len(), 2 * (body / frame));
                    let end = end.expect_err("parse failed");
                    prop_assert_eq!(a.to_string(), end.to_string());
                }
                (Ok(_), Err(e)) => prop_assert!(false, "stream refused: {}", e),
                (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
            }
        }
    }
}
