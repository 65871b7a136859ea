//! The recorder's audio encoder keeps its scratch: once it has encoded a
//! period, encoding periods of that length or shorter allocates nothing
//! (only the output buffer, reused by the caller, may grow, and it is
//! reserved here beforehand).

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::record::audio_codec::{self, Decoded, Encoder};
use phonotaxis::rt::alloc_count::count_allocations;

/// A 512-frame stereo period: a tone with some noise, `k` its seed.
fn period(k: u32) -> Vec<i16> {
    let mut x = k.wrapping_mul(2_654_435_761) | 1;
    (0..1024)
        .map(|i| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            let tone = (f64::from(i / 2) * 0.05).sin() * 8000.0;
            (tone + f64::from(x % 512) - 256.0) as i16
        })
        .collect()
}

#[test]
fn a_warm_encoder_allocates_nothing_and_writes_what_a_fresh_one_does() {
    let periods: Vec<Vec<i16>> = (0..50).map(period).collect();
    let mut enc = Encoder::default();
    let mut out = Vec::with_capacity(1 << 16);
    enc.encode_i16(&periods[0], &mut out);
    let ((), n) = count_allocations(|| {
        for p in &periods {
            out.clear();
            enc.encode_i16(p, &mut out);
            std::hint::black_box(out.len());
        }
    });
    assert_eq!(n, 0, "{n} allocations in 50 warm periods");
    // Reusing the scratch changes no byte: each period as a fresh encoder
    // writes it, and it decodes back to the period.
    for p in &periods {
        out.clear();
        enc.encode_i16(p, &mut out);
        let mut fresh = Vec::new();
        audio_codec::encode_i16(p, &mut fresh);
        assert_eq!(out, fresh);
        assert_eq!(audio_codec::decode(&out).unwrap(), Decoded::I16(p.clone()));
    }
}
