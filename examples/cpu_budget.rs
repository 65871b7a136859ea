//! The workload of the CPU budget (issue 18, docs/benchmarks/arm64.md):
//! `N` localizer hops or `N` pilot (control) ticks of the daemon's default
//! configuration, nothing else, so that an instruction counter run twice,
//! with two values of `N`, gives the instructions of one hop or one tick by
//! difference (the set-up — FFT plans, the test signal — cancels out).
//!
//! Run: `cpu_budget localize N` or `cpu_budget control N` (release build:
//! `cargo build --release --example cpu_budget [--target ...]`);
//! `scripts/cpu-budget` runs it under callgrind (x86-64) and under
//! qemu-aarch64 with an instruction-count plugin (arm64).
//!
//! Workload: the localizer of `config/phonotaxis.toml`'s defaults (48 kHz,
//! 1024-sample frame, 512-sample hop, GCC-PHAT 200 Hz–20 kHz, the gate) fed
//! 16-bit stereo blocks of `[audio] period_frames` (ALSA S16_LE, as the
//! daemon's capture thread does) of white noise from 30° at 20 dB SNR,
//! cycled from one precomputed second; the pilot of the defaults, armed, at
//! `[control] rate_hz`, with a moving bearing, two sensors seeing an
//! obstacle and advancing wheel angles, so that every branch of a normal
//! drive runs (not the fault path).

use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::{add_noise_at_snr, white_noise};
use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::controller::{IrReading, SoundInput};
use phonotaxis::localize::Localizer;
use phonotaxis::pilot::{Pilot, PilotInputs};
use std::hint::black_box;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (what, n) = match args.as_slice() {
        [w, n] => (w.as_str(), n.parse::<usize>()?),
        _ => anyhow::bail!("usage: cpu_budget localize|control N"),
    };
    let cfg = Config::from_toml("", "defaults")?;
    match what {
        "localize" => localize(&cfg, n),
        "control" => control(&cfg, n),
        _ => anyhow::bail!("usage: cpu_budget localize|control N"),
    }
}

/// `n` hops: `n · hop` frames in blocks of the capture period.
fn localize(cfg: &Config, n: usize) -> anyhow::Result<()> {
    let fs = cfg.audio.rate_hz;
    let mut loc = Localizer::new(&cfg.localizer, fs)?;
    let period = cfg.audio.period_frames as usize;
    let frames = fs as usize;
    let itd = 0.30 * 30f64.to_radians().sin() / 343.0 * f64::from(fs);
    let s = white_noise(7, frames, 0.1);
    let mut l = delay_signal(&s, 50.0 - itd / 2.0, 32);
    let mut r = delay_signal(&s, 50.0 + itd / 2.0, 32);
    add_noise_at_snr(&mut [&mut l, &mut r], 20.0, None, 9);
    let pcm: Vec<i16> = l
        .iter()
        .zip(&r)
        .flat_map(|(&a, &b)| [a, b])
        .map(|x| (x * 32_767.0).clamp(-32_768.0, 32_767.0) as i16)
        .collect();
    let blocks = pcm.len() / (2 * period);
    // The first frame needs `frame - hop` samples more than `n` hops.
    let total = n * loc.hop_samples() + (loc.frame_samples() - loc.hop_samples());
    let (mut fed, mut hops, mut valid) = (0usize, 0usize, 0usize);
    let mut k = 0;
    while fed < total {
        let take = period.min(total - fed);
        let b = &pcm[(k % blocks) * 2 * period..][..2 * take];
        let t = Time::from_secs_f64(fed as f64 / f64::from(fs));
        loc.push_i16(black_box(b), t, |e| {
            hops += 1;
            valid += usize::from(e.valid);
        });
        fed += take;
        k += 1;
    }
    println!("localize: {hops} hops, {valid} valid");
    anyhow::ensure!(hops == n, "expected {n} hops, got {hops}");
    Ok(())
}

/// `n` pilot steps at the control rate.
fn control(cfg: &Config, n: usize) -> anyhow::Result<()> {
    let mut pilot = Pilot::new(cfg)?;
    pilot.arm();
    let dt = 1.0 / cfg.control.rate_hz;
    let mut wheels = [0.0f64; 2];
    let mut moving = 0usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let mut inputs = PilotInputs {
            sound: SoundInput::fresh(0.4 * (0.7 * t).sin(), Some(1.5 + 0.5 * t.cos())),
            wheel_angles_rad: Some(wheels),
            ..PilotInputs::default()
        };
        inputs.ir[0] = IrReading::at(0.3 + 0.1 * t.sin());
        inputs.ir[2] = IrReading::at(0.2);
        let out = pilot.step(black_box(&inputs), dt);
        wheels[0] += out.wheel_left_radps * dt;
        wheels[1] += out.wheel_right_radps * dt;
        moving += usize::from(out.wheel_left_radps != 0.0 || out.wheel_right_radps != 0.0);
    }
    println!("control: {n} ticks, {moving} moving");
    Ok(())
}
