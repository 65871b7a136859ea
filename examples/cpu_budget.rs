//! The workload of the CPU budget (docs/benchmarks/arm64.md):
//! `N` localizer hops or `N` control ticks of the daemon's shipped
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
//! cycled from one precomputed second; the daemon's control core
//! (`ControlCore::tick`, as the control thread runs it) at `[control]
//! rate_hz`, armed by autostart, with a moving bearing given a new hop at
//! the localizer's hop rate (93.75 a second: the source estimator runs on
//! about every second tick, as on the control thread), two sensors seeing
//! an obstacle and advancing wheel angles, so that every branch of a normal
//! drive runs, the governor's included (not the fault path).

use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::{add_noise_at_snr, white_noise};
use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::control::{ControlCore, CoreConfig, TickIn};
use phonotaxis::daemon::logic::sensors::{SensorSnapshot, Stamped};
use phonotaxis::daemon::logic::state::Faults;
use phonotaxis::localize::{Estimate, Localizer};
use phonotaxis::protocol::can::{
    CanProfile, DriverState, DriverStatus, EncoderFeedback, WireIrReading,
};
use std::hint::black_box;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (what, n) = match args.as_slice() {
        [w, n] => (w.as_str(), n.parse::<usize>()?),
        _ => anyhow::bail!("usage: cpu_budget localize|control N"),
    };
    // The shipped configuration (config/phonotaxis.toml): what `run`
    // uses without a file, improved pilot and safety governor included.
    let cfg = Config::from_toml(
        phonotaxis::config::DEFAULT_CONFIG_TOML,
        "config/phonotaxis.toml",
    )?;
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

/// `n` control ticks at the control rate: the daemon's whole tick
/// ([`ControlCore::tick`]: state machine, staleness checks, pilot, safety
/// governor, limits, setpoint frames), of the shipped configuration.
fn control(cfg: &Config, n: usize) -> anyhow::Result<()> {
    let mut core = ControlCore::new(
        CoreConfig::from_config(cfg)?,
        CanProfile::from_config(&cfg.can)?,
        true,
    );
    let dt = 1.0 / cfg.control.rate_hz;
    let hop_s = f64::from(cfg.localizer.hop_samples) / f64::from(cfg.audio.rate_hz);
    let mut snap = SensorSnapshot::default();
    let mut wheels = [0.0f64; 2];
    let mut moving = 0usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let now = Time::from_secs_f64(t);
        // What the CAN thread would hold: every sensor read this period,
        // two of them seeing an obstacle, the others clear.
        for (i, slot) in snap.ir.iter_mut().enumerate() {
            let value = match i {
                0 => WireIrReading::Distance {
                    mm: (1000.0 * (0.3 + 0.1 * t.sin())) as u16,
                },
                2 => WireIrReading::Distance { mm: 200 },
                _ => WireIrReading::NoTarget,
            };
            *slot = Some(Stamped { value, t: now });
        }
        for (side, &angle_rad) in wheels.iter().enumerate() {
            snap.encoders[side] = Some(Stamped {
                value: EncoderFeedback {
                    position_rad: angle_rad,
                    velocity_radps: 0.0,
                    counts: None,
                    counter: None,
                },
                t: now,
            });
            let state = if k == 0 {
                DriverState::Disarmed
            } else {
                DriverState::Running
            };
            snap.drivers[side] = Some(Stamped {
                value: DriverStatus::state_only(state, 0),
                t: now,
            });
        }
        snap.newest_t = Some(now);
        // A fresh, valid estimate each hop of a moving source, at the
        // configuration's hop rate (512 samples at 48 kHz: 93.75 a second,
        // so about every second tick is given a new hop, as on the control
        // thread; the source estimator runs on those).
        let t_hop = (t / hop_s).floor() * hop_s;
        let estimate = Estimate {
            t: Time::from_secs_f64(t_hop),
            itd_s: 0.0,
            bearing_rad: 0.4 * (0.7 * t_hop).sin(),
            level_db: -30.0,
            distance_m: Some(1.5 + 0.5 * t_hop.cos()),
            confidence: 0.8,
            coherence: 0.9,
            direct_fraction: 1.0,
            valid: true,
            invalid_reason: None,
        };
        let out = core.tick(TickIn {
            now,
            sensors: black_box(&snap),
            estimate: Some(&estimate),
            command: None,
            tx_failed: false,
            extra_faults: Faults::NONE,
        });
        let (l, r) = (out.status.desired_radps[0], out.status.desired_radps[1]);
        wheels[0] += l * dt;
        wheels[1] += r * dt;
        moving += usize::from(l != 0.0 || r != 0.0);
    }
    println!("control: {n} ticks, {moving} moving");
    anyhow::ensure!(
        moving + 10 > n,
        "the core did not drive: only {moving} of {n} ticks moved"
    );
    Ok(())
}
