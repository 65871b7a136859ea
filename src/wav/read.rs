//! The WAV reader: chunk walking and sample decoding with checked offsets.

use super::{Encoding, Samples, Wav, WavError};
use std::io::Read;
use std::path::Path;

const TAG_PCM: u16 = 0x0001;
const TAG_FLOAT: u16 = 0x0003;
const TAG_EXTENSIBLE: u16 = 0xFFFE;
/// The GUID tail shared by the KSDATAFORMAT subformats of PCM and float.
const GUID_TAIL: [u8; 14] = [
    0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
];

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
    let field = |v: Option<u16>| v.ok_or(WavError::Truncated("fmt chunk shorter than 16 bytes"));
    let mut f = Format {
        tag: field(u16_at(c, 0))?,
        channels: field(u16_at(c, 2))?,
        rate: u32_at(c, 4).ok_or(WavError::Truncated("fmt chunk shorter than 16 bytes"))?,
        block_align: field(u16_at(c, 12))?,
        bits: field(u16_at(c, 14))?,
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

/// Decodes a stereo WAV file held in memory.
pub fn parse(bytes: &[u8]) -> Result<Wav, WavError> {
    if bytes.len() < 12 {
        return if bytes.len() >= 4 && &bytes[..4] != b"RIFF" {
            Err(WavError::NotRiffWave)
        } else if bytes.is_empty() {
            Err(WavError::Truncated("empty file"))
        } else {
            Err(WavError::Truncated("shorter than the 12-byte RIFF header"))
        };
    }
    if &bytes[..4] != b"RIFF" || &bytes[8..12] != b"WAVE" {
        return Err(WavError::NotRiffWave);
    }
    let mut fmt: Option<Format> = None;
    let mut data: Option<&[u8]> = None;
    let mut at = 12usize;
    while at < bytes.len() {
        let id = bytes
            .get(at..at + 4)
            .ok_or(WavError::Truncated("inside a chunk header"))?;
        let size = u32_at(bytes, at + 4).ok_or(WavError::Truncated("inside a chunk header"))?;
        let body = at + 8;
        let rest = &bytes[body.min(bytes.len())..];
        if id == b"data" {
            let d = if size == u32::MAX {
                rest
            } else {
                rest.get(..size as usize)
                    .ok_or(WavError::Truncated("data chunk ends early"))?
            };
            data = Some(d);
            if fmt.is_some() {
                break;
            }
            at = body.saturating_add(d.len()).saturating_add(d.len() & 1);
            continue;
        }
        let chunk = rest.get(..size as usize);
        if id == b"fmt " {
            fmt = Some(parse_fmt(
                chunk.ok_or(WavError::Truncated("fmt chunk ends early"))?,
            )?);
            if data.is_some() {
                break;
            }
        } else if chunk.is_none() {
            // An unknown trailing chunk cut short: ignore it if we have all
            // we need, as players do.
            if fmt.is_some() && data.is_some() {
                break;
            }
            return Err(WavError::Truncated("a chunk ends early"));
        }
        let padded = (size as usize).saturating_add(size as usize & 1);
        at = body.saturating_add(padded);
    }
    let fmt = fmt.ok_or_else(|| WavError::Malformed("no fmt chunk".into()))?;
    let data = data.ok_or_else(|| WavError::Malformed("no data chunk".into()))?;
    if fmt.channels != 2 {
        return Err(WavError::Channels {
            channels: fmt.channels,
        });
    }
    let encoding = encoding_of(&fmt)?;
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
    if data.is_empty() {
        return Err(WavError::Empty);
    }
    if data.len() % frame != 0 {
        return Err(WavError::Truncated("data chunk ends inside a frame"));
    }
    let samples = decode(data, encoding);
    Ok(Wav {
        sample_rate_hz: fmt.rate,
        encoding,
        samples,
    })
}

fn decode(data: &[u8], encoding: Encoding) -> Samples {
    match encoding {
        Encoding::Pcm16 => Samples::I16(
            data.chunks_exact(2)
                .map(|b| i16::from_le_bytes([b[0], b[1]]))
                .collect(),
        ),
        Encoding::Pcm24 => Samples::I32(
            data.chunks_exact(3)
                .map(|b| i32::from_le_bytes([0, b[0], b[1], b[2]]))
                .collect(),
        ),
        Encoding::Pcm32 => Samples::I32(
            data.chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        ),
        Encoding::Float32 => Samples::F32(
            data.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        ),
    }
}

/// Reads everything from `r` and decodes it. I/O errors are reported with
/// `origin` as the path.
pub fn read_from(mut r: impl Read, origin: &str) -> Result<Wav, WavError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(|source| WavError::Io {
        path: origin.to_owned(),
        source,
    })?;
    parse(&bytes)
}

/// Reads and decodes the file at `path`.
pub fn read_file(path: &Path) -> Result<Wav, WavError> {
    let bytes = std::fs::read(path).map_err(|source| WavError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&bytes)
}

#[cfg(test)]
mod tests {
    use super::super::{WavSpec, encode};
    use super::*;
    use proptest::prelude::*;

    fn spec(encoding: Encoding, extensible: bool) -> WavSpec {
        WavSpec {
            sample_rate_hz: 44_100,
            channels: 2,
            encoding,
            extensible,
        }
    }

    fn stereo_ramp(n: usize) -> Vec<f32> {
        (0..2 * n)
            .map(|i| (i as f32 / (2 * n) as f32) * 1.6 - 0.8)
            .collect()
    }

    #[test]
    fn every_encoding_round_trips_plain_and_extensible() {
        let x = stereo_ramp(100);
        for enc in [
            Encoding::Pcm16,
            Encoding::Pcm24,
            Encoding::Pcm32,
            Encoding::Float32,
        ] {
            for ext in [false, true] {
                let bytes = encode(&spec(enc, ext), &x).unwrap();
                let w = parse(&bytes).unwrap();
                assert_eq!(w.sample_rate_hz, 44_100);
                assert_eq!(w.encoding, enc);
                assert_eq!(w.frames(), 100);
                let tol = match enc {
                    Encoding::Pcm16 => 1.0 / 32_768.0,
                    Encoding::Pcm24 => 1.0 / 8_388_608.0,
                    _ => 1e-7,
                };
                for (i, &v) in x.iter().enumerate() {
                    assert!((w.samples.get_f32(i) - v).abs() <= tol, "{enc:?} {ext} {i}");
                }
            }
        }
    }

    #[test]
    fn typed_errors_for_bad_files() {
        let good = encode(&spec(Encoding::Pcm16, false), &stereo_ramp(10)).unwrap();
        assert!(matches!(parse(b""), Err(WavError::Truncated(_))));
        assert!(matches!(
            parse(b"OggS\0\0\0\0\0\0\0\0\0\0"),
            Err(WavError::NotRiffWave)
        ));
        let mut bad = good.clone();
        bad[8..12].copy_from_slice(b"AVI ");
        assert!(matches!(parse(&bad), Err(WavError::NotRiffWave)));
        // Mono and 6 channels.
        for ch in [1u16, 6] {
            let s = WavSpec {
                channels: ch,
                ..spec(Encoding::Pcm16, false)
            };
            let b = encode(&s, &vec![0.1; 6 * ch as usize]).unwrap();
            assert!(matches!(parse(&b), Err(WavError::Channels { channels }) if channels == ch));
        }
        // 8-bit PCM and A-law are unsupported.
        let mut b8 = good.clone();
        b8[34] = 8;
        assert!(matches!(
            parse(&b8),
            Err(WavError::UnsupportedEncoding { bits: 8, .. })
        ));
        let mut alaw = good.clone();
        alaw[20] = 6;
        assert!(matches!(
            parse(&alaw),
            Err(WavError::UnsupportedEncoding { format_tag: 6, .. })
        ));
        // Truncated inside the data: by a whole frame and inside a frame.
        assert!(matches!(
            parse(&good[..good.len() - 4]),
            Err(WavError::Truncated(_))
        ));
        assert!(matches!(
            parse(&good[..good.len() - 1]),
            Err(WavError::Truncated(_))
        ));
        assert!(matches!(parse(&good[..30]), Err(WavError::Truncated(_))));
        // Zero-length audio.
        let empty = encode(&spec(Encoding::Float32, false), &[]).unwrap();
        assert!(matches!(parse(&empty), Err(WavError::Empty)));
    }

    #[test]
    fn unknown_chunks_are_skipped_and_streaming_size_is_accepted() {
        let good = encode(&spec(Encoding::Pcm16, false), &stereo_ramp(10)).unwrap();
        // Insert an odd-sized LIST chunk (padded) between fmt and data.
        let mut b = good[..36].to_vec();
        b.extend_from_slice(b"LIST\x03\0\0\0abc\0");
        b.extend_from_slice(&good[36..]);
        assert_eq!(parse(&b).unwrap().frames(), 10);
        // Streaming recorder: data size 0xFFFFFFFF.
        let mut s = good.clone();
        s[40..44].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(parse(&s).unwrap().frames(), 10);
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let e = read_file(Path::new("/nonexistent/x.wav")).unwrap_err();
        assert!(
            matches!(&e, WavError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
        );
        assert!(e.to_string().contains("/nonexistent/x.wav"));
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(b in proptest::collection::vec(any::<u8>(), 0..256)) {
            let _ = parse(&b);
        }

        #[test]
        fn corrupted_valid_files_never_panic(
            cut in 0usize..200,
            flips in proptest::collection::vec((0usize..200, any::<u8>()), 0..6),
            enc in 0usize..4,
        ) {
            let enc = [Encoding::Pcm16, Encoding::Pcm24, Encoding::Pcm32, Encoding::Float32][enc];
            let mut b = encode(&spec(enc, enc != Encoding::Pcm16), &stereo_ramp(12)).unwrap();
            for (at, v) in flips {
                if let Some(x) = b.get_mut(at) { *x = v; }
            }
            b.truncate(cut.min(b.len()));
            if let Ok(w) = parse(&b) {
                prop_assert!(w.frames() >= 1);
                prop_assert!(w.samples.len() * w.encoding.bytes() <= b.len());
            }
        }
    }
}
