//! The whole-file reader: [`parse`], [`read_from`] and [`read_file`] collect
//! the blocks of the streaming [`WavReader`] (one decoding path).

use super::stream::{Block, WavReader};
use super::{Encoding, Samples, Wav, WavError};
use std::io::Read;
use std::path::Path;

/// Collects every block of `r` (an error anywhere is the result).
fn collect<R: Read>(mut r: WavReader<R>, limit_bytes: Option<usize>) -> Result<Wav, WavError> {
    let (sample_rate_hz, encoding) = (r.sample_rate_hz(), r.encoding());
    // Reserve no more than the input can hold: the declared size may lie.
    let hint = r
        .remaining_bytes()
        .map_or(0, |b| usize::try_from(b).unwrap_or(usize::MAX))
        .min(limit_bytes.unwrap_or(0))
        / encoding.bytes();
    let mut samples = match encoding {
        Encoding::Pcm16 => Samples::I16(Vec::with_capacity(hint)),
        Encoding::Pcm24 | Encoding::Pcm32 => Samples::I32(Vec::with_capacity(hint)),
        Encoding::Float32 => Samples::F32(Vec::with_capacity(hint)),
    };
    loop {
        let block = r.next_block()?;
        if block.is_empty() {
            break;
        }
        match (&mut samples, block) {
            (Samples::I16(v), Block::I16(b)) => v.extend_from_slice(b),
            (Samples::I32(v), Block::I32(b)) => v.extend_from_slice(b),
            (Samples::F32(v), Block::F32(b)) => v.extend_from_slice(b),
            _ => return Err(WavError::Malformed("sample type changed".into())),
        }
    }
    Ok(Wav {
        sample_rate_hz,
        encoding,
        samples,
    })
}

/// Decodes a stereo WAV file held in memory.
pub fn parse(bytes: &[u8]) -> Result<Wav, WavError> {
    let r = WavReader::new(std::io::Cursor::new(bytes), "<memory>", 4096)?;
    collect(r, Some(bytes.len()))
}

/// Reads everything from `r` (which need not seek) and decodes it. I/O
/// errors are reported with `origin` as the path.
pub fn read_from(r: impl Read, origin: &str) -> Result<Wav, WavError> {
    collect(WavReader::from_pipe(r, origin, 4096)?, None)
}

/// Reads and decodes the file at `path`.
pub fn read_file(path: &Path) -> Result<Wav, WavError> {
    let r = WavReader::open(path, 4096)?;
    let len = std::fs::metadata(path).ok().map(|m| m.len() as usize);
    collect(r, len)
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
        assert!(matches!(parse(b"RIF"), Err(WavError::Truncated(_))));
        assert!(matches!(parse(b"hi\n"), Err(WavError::NotRiffWave)));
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
        // The OS error is the source, not repeated in the message.
        assert!(!e.to_string().contains("No such file"));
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
