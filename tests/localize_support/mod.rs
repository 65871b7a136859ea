//! Shared helpers of the `localize_*` integration tests: synthetic
//! two-microphone signals with a known geometry, run through the localizer.

#![allow(dead_code)]

use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::{add_noise_at_snr, white_noise};
use phonotaxis::clock::Time;
use phonotaxis::localize::{Estimate, Localizer, LocalizerConfig};

pub const FS: u32 = 48_000;
pub const SPACING_M: f64 = 0.30;
pub const SPEED: f64 = 343.0;

/// A configuration with the test geometry's speed of sound.
pub fn config() -> LocalizerConfig {
    LocalizerConfig {
        speed_of_sound_mps: Some(SPEED),
        mic_spacing_m: SPACING_M,
        ..LocalizerConfig::default()
    }
}

/// The ITD of a far source at `bearing_deg` (positive on the left), samples.
pub fn itd_samples(bearing_deg: f64) -> f64 {
    SPACING_M * bearing_deg.to_radians().sin() / SPEED * f64::from(FS)
}

/// A far-field pair: the source `s` reaches the left microphone
/// `itd_samples` before the right one (negative: after). Both channels are
/// delayed by a common offset so that every delay is causal.
pub fn far_field_pair(s: &[f32], itd_samples: f64) -> (Vec<f32>, Vec<f32>) {
    let base = 50.0;
    let l = delay_signal(s, base - itd_samples / 2.0, 32);
    let r = delay_signal(s, base + itd_samples / 2.0, 32);
    (l, r)
}

/// White noise at `bearing_deg`, `seconds` long, with independent noise at
/// `snr_db`, interleaved.
pub fn noisy_source(bearing_deg: f64, seconds: f64, snr_db: f64, seed: u64) -> Vec<f32> {
    let n = (seconds * f64::from(FS)) as usize;
    let s = white_noise(seed, n, 0.1);
    let (mut l, mut r) = far_field_pair(&s, itd_samples(bearing_deg));
    add_noise_at_snr(&mut [&mut l, &mut r], snr_db, None, seed ^ 0xABCD);
    interleave(&l, &r)
}

/// Interleaves two channels.
pub fn interleave(l: &[f32], r: &[f32]) -> Vec<f32> {
    l.iter().zip(r).flat_map(|(&a, &b)| [a, b]).collect()
}

/// Swaps the channels of an interleaved signal.
pub fn swap_channels(x: &[f32]) -> Vec<f32> {
    x.chunks_exact(2).flat_map(|p| [p[1], p[0]]).collect()
}

/// All estimates of `x` under `cfg`, fed in blocks of `block` frames.
pub fn run_blocks(cfg: &LocalizerConfig, x: &[f32], block: usize) -> Vec<Estimate> {
    let mut loc = Localizer::new(cfg, FS).expect("valid test configuration");
    let mut out = Vec::new();
    for (i, chunk) in x.chunks(2 * block).enumerate() {
        let t = Time::from_secs_f64((i * block) as f64 / f64::from(FS));
        loc.push_f32(chunk, t, |e| out.push(*e));
    }
    out
}

/// All estimates of `x` under `cfg`, fed in one call.
pub fn run(cfg: &LocalizerConfig, x: &[f32]) -> Vec<Estimate> {
    run_blocks(cfg, x, x.len() / 2 + 1)
}

/// Median of the valid bearings, degrees.
pub fn median_valid_deg(est: &[Estimate]) -> Option<f64> {
    let mut v: Vec<f64> = est
        .iter()
        .filter(|e| e.valid)
        .map(|e| e.bearing_rad.to_degrees())
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}
