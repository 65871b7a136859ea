//! Localizer speed: time per hop at the default settings (48 kHz, frame
//! 1024, hop 512), for both methods, and the throughput of the
//! `phonotaxis localize` code path on a 60 s stereo 16-bit file.
//!
//! Run: `cargo bench --bench localize`. Figures and the machine are recorded
//! in BENCHMARKS.md.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::{add_noise_at_snr, white_noise};
use phonotaxis::clock::Time;
use phonotaxis::localize::{Localizer, LocalizerConfig, Method};
use phonotaxis::wav::{Encoding, WavSpec};
use std::hint::black_box;

const FS: u32 = 48_000;

/// `seconds` of a source 12.4 samples nearer the left microphone, 10 dB SNR,
/// interleaved.
fn stereo(seconds: f64) -> Vec<f32> {
    let n = (seconds * f64::from(FS)) as usize;
    let s = white_noise(1, n, 0.1);
    let mut r = delay_signal(&s, 12.4, 32);
    let mut l = s;
    add_noise_at_snr(&mut [&mut l, &mut r], 10.0, None, 2);
    l.iter().zip(&r).flat_map(|(&a, &b)| [a, b]).collect()
}

fn per_hop(c: &mut Criterion) {
    let x = stereo(2.0);
    let x16: Vec<i16> = x.iter().map(|&v| (v * 32_768.0).round() as i16).collect();
    let mut g = c.benchmark_group("localize_hop_48k_frame1024_hop512");
    g.throughput(Throughput::Elements(1));
    for method in [Method::GccPhat, Method::Ncc] {
        let cfg = LocalizerConfig {
            method,
            ..LocalizerConfig::default()
        };
        let mut loc = Localizer::new(&cfg, FS).expect("default config fits 48 kHz");
        let hop = 2 * loc.hop_samples();
        // Warm the averages and the frame.
        loc.push_i16(&x16[..8 * hop], Time::ZERO, |_| {});
        let blocks: Vec<&[i16]> = x16.chunks_exact(hop).collect();
        let mut i = 0;
        g.bench_function(format!("{method:?}_i16"), |b| {
            b.iter(|| {
                let mut sum = 0.0;
                loc.push_i16(black_box(blocks[i % blocks.len()]), Time::ZERO, |e| {
                    sum += e.bearing_rad
                });
                i += 1;
                black_box(sum)
            })
        });
    }
    g.finish();
}

fn file_throughput(c: &mut Criterion) {
    let x = stereo(60.0);
    let spec = WavSpec {
        sample_rate_hz: FS,
        channels: 2,
        encoding: Encoding::Pcm16,
        extensible: false,
    };
    let bytes = phonotaxis::wav::encode(&spec, &x).expect("encode");
    let cfg = LocalizerConfig::default();
    let mut g = c.benchmark_group("localize_file_60s");
    g.sample_size(10);
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("parse_localize_json", |b| {
        b.iter(|| {
            let wav = phonotaxis::wav::parse(black_box(&bytes)).expect("valid WAV");
            let mut out = std::io::sink();
            phonotaxis::cli::localize::process(&wav, &cfg, &mut out, false, |_| {})
                .expect("localize")
        })
    });
    g.finish();
}

criterion_group!(benches, per_hop, file_throughput);
criterion_main!(benches);
