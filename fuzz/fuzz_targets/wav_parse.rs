//! Fuzz target: the WAV reader (and, for files it accepts, the localizer
//! behind `phonotaxis localize`) never panics on any byte string.
//!
//! Run: `cargo +nightly fuzz run wav_parse` (from the repository root).

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(wav) = phonotaxis::wav::parse(data) {
        assert!(wav.frames() >= 1);
        assert!(wav.sample_rate_hz > 0);
        // Keep each run short: the localizer itself is covered by proptests;
        // here it meets odd sample rates and extreme sample values.
        if wav.frames() <= 8_192 {
            let cfg = phonotaxis::localize::LocalizerConfig {
                frame_samples: 256,
                hop_samples: 128,
                ..Default::default()
            };
            let _ = phonotaxis::cli::localize::process(&wav, &cfg, &mut std::io::sink(), false, |e| {
                assert!(e.bearing_rad.is_finite() && e.level_db.is_finite());
            });
        }
    }
});
