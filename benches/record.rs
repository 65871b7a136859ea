//! The recorder's per-event costs. `cargo bench --bench record`
//!
//! - `audio_encode_period`: one 512-frame S16 stereo period through the
//!   lossless codec with a fresh encoder (its scratch allocated);
//! - `audio_encode_period_warm`: the same through one encoder that keeps
//!   its scratch (what the recorder thread does ~94 times a second);
//! - `audio_decode_period`: the same period back (replay);
//!
//! The whole-run cost (CPU and RSS of `run --sim --record` against
//! `run --sim`) and the replay speed are measured by the commands in
//! BENCHMARKS.md.

use criterion::{Criterion, criterion_group, criterion_main};
use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::white_noise;
use phonotaxis::record::audio_codec;
use std::hint::black_box;

fn period() -> Vec<i16> {
    // Band-limited noise at a realistic level with an interaural delay.
    let s = white_noise(7, 4096, 0.05);
    let r = delay_signal(&s, 9.4, 32);
    s.iter()
        .zip(&r)
        .take(512)
        .flat_map(|(&a, &b)| [(a * 32_767.0) as i16, (b * 32_767.0) as i16])
        .collect()
}

fn bench(c: &mut Criterion) {
    let p = period();
    let mut out = Vec::with_capacity(4096);
    c.bench_function("audio_encode_period", |b| {
        b.iter(|| {
            out.clear();
            audio_codec::encode_i16(black_box(&p), &mut out);
            black_box(out.len())
        })
    });
    // As the recorder thread encodes: one encoder, its scratch kept.
    let mut enc = audio_codec::Encoder::default();
    c.bench_function("audio_encode_period_warm", |b| {
        b.iter(|| {
            out.clear();
            enc.encode_i16(black_box(&p), &mut out);
            black_box(out.len())
        })
    });
    out.clear();
    audio_codec::encode_i16(&p, &mut out);
    eprintln!(
        "white-noise period: {} bytes encoded / {} raw = {:.1} %",
        out.len(),
        p.len() * 2,
        100.0 * out.len() as f64 / (p.len() * 2) as f64
    );
    c.bench_function("audio_decode_period", |b| {
        b.iter(|| black_box(audio_codec::decode(black_box(&out))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
