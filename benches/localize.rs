//! Localizer speed: time per hop at the default settings (48 kHz, frame
//! 1024, hop 512), for both methods, and the throughput of the
//! `phonotaxis localize` code path on a 60 s stereo 16-bit file.
//!
//! Each is measured twice: by wall-clock time (criterion's default) and by
//! the CPU time of the benchmarking thread (`CLOCK_THREAD_CPUTIME_ID`, the
//! `_cpu` ids). On a quiet machine the two agree; on a shared one (the
//! 2-core development guest runs other builds beside it) the wall clock also
//! counts the time the thread waits for a core, and the CPU time is the
//! figure that describes this code.
//!
//! Run: `cargo bench --bench localize`. Figures and the machine are recorded
//! in docs/benchmarks/localize.md.

use criterion::{Bencher, Criterion, Throughput, criterion_group, criterion_main};
use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::{add_noise_at_snr, white_noise};
use phonotaxis::clock::Time;
use phonotaxis::localize::{Localizer, LocalizerConfig, Method};
use phonotaxis::wav::{Encoding, WavSpec};
use std::hint::black_box;
use std::time::Duration;

const FS: u32 = 48_000;

/// CPU time consumed so far by the calling thread.
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable `timespec` that outlives the call;
    // `CLOCK_THREAD_CPUTIME_ID` is a clock every Linux kernel provides.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// Runs `f` once per iteration, timed by the wall clock or by the thread's
/// CPU time.
fn run<O>(b: &mut Bencher<'_>, cpu: bool, mut f: impl FnMut() -> O) {
    if cpu {
        b.iter_custom(|iters| {
            let t0 = thread_cpu_time();
            for _ in 0..iters {
                black_box(f());
            }
            thread_cpu_time() - t0
        });
    } else {
        b.iter(f);
    }
}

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
    // The default (GCC-PHAT with minimum-phase equalization, whose refresh
    // is spread over 16 hops and so is included here averaged, and the
    // direct fraction), GCC-PHAT without the direct fraction, without
    // either, and the paper's NCC.
    for (name, method, equalize, direct) in [
        ("GccPhat", Method::GccPhat, true, true),
        ("GccPhat_nodirect", Method::GccPhat, true, false),
        ("GccPhat_noeq_nodirect", Method::GccPhat, false, false),
        ("Ncc", Method::Ncc, true, false),
    ] {
        let cfg = LocalizerConfig {
            method,
            minimum_phase_equalization: equalize,
            direct_sound_distance: direct,
            ..LocalizerConfig::default()
        };
        let mut loc = Localizer::new(&cfg, FS).expect("default config fits 48 kHz");
        let hop = 2 * loc.hop_samples();
        // Warm the averages and the frame.
        loc.push_i16(&x16[..8 * hop], Time::ZERO, |_| {});
        let blocks: Vec<&[i16]> = x16.chunks_exact(hop).collect();
        let mut i = 0;
        for (suffix, cpu) in [("", false), ("_cpu", true)] {
            g.bench_function(format!("{name}_i16{suffix}"), |b| {
                run(b, cpu, || {
                    let mut sum = 0.0;
                    loc.push_i16(black_box(blocks[i % blocks.len()]), Time::ZERO, |e| {
                        sum += e.bearing_rad
                    });
                    i += 1;
                    sum
                })
            });
        }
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
    for (suffix, cpu) in [("", false), ("_cpu", true)] {
        g.bench_function(format!("parse_localize_json{suffix}"), |b| {
            run(b, cpu, || {
                let mut wav = phonotaxis::wav::WavReader::new(
                    std::io::Cursor::new(black_box(&bytes[..])),
                    "<memory>",
                    phonotaxis::wav::DEFAULT_BLOCK_FRAMES,
                )
                .expect("valid WAV");
                let mut out = std::io::sink();
                phonotaxis::cli::localize::process(&mut wav, &cfg, &mut out, false, |_| {})
                    .expect("localize")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_hop, file_throughput);
criterion_main!(benches);
