//! Fuzz target: the WAV readers — whole-file and streaming, seekable and
//! from a pipe — and, for inputs they accept, the localizer behind
//! `phonotaxis localize`, never panic on any byte string.
//!
//! Checks besides "no panic": the streaming reader from a pipe that returns
//! the bytes in odd pieces, with a block size taken from the input, gives
//! the same samples as `parse` whenever `parse` accepts the input, and when
//! it fails part-way the error is the same kind as `parse`'s.
//!
//! Run: `cargo +nightly fuzz run wav_parse` (from the repository root).

#![no_main]

use libfuzzer_sys::fuzz_target;
use phonotaxis::wav::{Block, WavReader};
use std::io::Read;

/// Hands out its bytes in pieces of 1..=7 bytes (a pipe's short reads).
struct Dribble<'a> {
    data: &'a [u8],
    step: usize,
}

impl Read for Dribble<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.step = self.step % 7 + 1;
        let n = self.step.min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

fuzz_target!(|data: &[u8]| {
    let whole = phonotaxis::wav::parse(data);
    if let Ok(wav) = &whole {
        assert!(wav.frames() >= 1);
        assert!(wav.sample_rate_hz > 0);
    }
    let block = 1 + usize::from(data.first().copied().unwrap_or(0) % 64);
    let mut got = Vec::new();
    let streamed = WavReader::from_pipe(Dribble { data, step: 0 }, "<fuzz>", block).and_then(
        |mut r| loop {
            match r.next_block()? {
                b if b.is_empty() => break Ok(()),
                Block::I16(v) => got.extend(v.iter().map(|&x| f64::from(x))),
                Block::I32(v) => got.extend(v.iter().map(|&x| f64::from(x))),
                Block::F32(v) => got.extend(v.iter().map(|&x| f64::from(x))),
            }
        },
    );
    // A data chunk before the fmt chunk needs a seekable input.
    let needs_seek = matches!(&streamed, Err(e) if e.to_string().contains("seekable"));
    match (&whole, &streamed) {
        _ if needs_seek => {}
        (Ok(wav), Ok(())) => {
            assert_eq!(got.len(), wav.samples.len());
            assert!((0..got.len()).all(|i| {
                let want = match &wav.samples {
                    phonotaxis::wav::Samples::I16(v) => f64::from(v[i]),
                    phonotaxis::wav::Samples::I32(v) => f64::from(v[i]),
                    phonotaxis::wav::Samples::F32(v) => f64::from(v[i]),
                };
                want.to_bits() == got[i].to_bits()
            }));
        }
        (Ok(_), Err(e)) => panic!("parse accepted what the stream refused: {e}"),
        (Err(a), Err(b)) => {
            assert_eq!(std::mem::discriminant(a), std::mem::discriminant(b), "{a} vs {b}")
        }
        (Err(e), Ok(())) => panic!("the stream accepted what parse refused: {e}"),
    }
    // Keep each run short: the localizer itself is covered by proptests;
    // here it meets odd sample rates and extreme sample values.
    if whole.as_ref().is_ok_and(|w| w.frames() <= 8_192) {
        let cfg = phonotaxis::localize::LocalizerConfig {
            frame_samples: 256,
            hop_samples: 128,
            ..Default::default()
        };
        if let Ok(mut r) = WavReader::new(std::io::Cursor::new(data), "<fuzz>", block) {
            let _ = phonotaxis::cli::localize::process(
                &mut r,
                &cfg,
                &mut std::io::sink(),
                false,
                |e| assert!(e.bearing_rad.is_finite() && e.level_db.is_finite()),
            );
        }
    }
});
