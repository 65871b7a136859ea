//! Test and simulation sources: Gaussian white noise, 200 ms-style bursts,
//! and independent sensor noise added at a chosen signal-to-noise ratio.
//!
//! Purpose: the excitation signals of the accuracy benchmark, the tests and
//! the simulator. Everything is deterministic for a seed.
//!
//! Algorithm: a ChaCha8 stream (`rand_chacha`) gives uniform 53-bit floats;
//! the Box–Muller transform turns pairs of them into standard normal samples.
//! Different channels use different ChaCha streams of the same seed
//! ([`rand_chacha::ChaCha8Rng::set_stream`]), so their noises are independent
//! yet reproducible. [`Bursts`] is an on/off envelope with raised-cosine ramps
//! so that a burst has no click at its edges.
//!
//! Invariants: the same seed and arguments give bit-identical output on every
//! platform; nothing here reads a clock or the OS entropy pool.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A stream of Gaussian white noise with a given RMS value.
#[derive(Debug, Clone)]
pub struct WhiteNoise {
    rng: ChaCha8Rng,
    rms: f64,
    spare: Option<f64>,
}

impl WhiteNoise {
    /// White noise of RMS `rms` from `seed`, on ChaCha stream 0.
    pub(crate) fn new(seed: u64, rms: f64) -> Self {
        Self::with_stream(seed, 0, rms)
    }

    /// White noise of RMS `rms` from `seed` on ChaCha stream `stream`:
    /// streams of one seed are independent of each other.
    pub fn with_stream(seed: u64, stream: u64, rms: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        WhiteNoise {
            rng,
            rms,
            spare: None,
        }
    }

    /// A uniform sample in `(0, 1]`.
    fn uniform_open0(&mut self) -> f64 {
        // 53 random bits; +1 keeps the value away from 0 (ln(0) = −∞).
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// The next standard normal sample (mean 0, variance 1).
    pub(crate) fn next_standard(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform_open0();
        let u2 = self.uniform_open0();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// The next sample, scaled to the stream's RMS.
    pub(crate) fn next_sample(&mut self) -> f64 {
        self.rms * self.next_standard()
    }

    /// Fills `out` with the next samples.
    pub fn fill(&mut self, out: &mut [f32]) {
        for x in out {
            *x = self.next_sample() as f32;
        }
    }

    /// Adds the next samples to `out`.
    pub(crate) fn add_to(&mut self, out: &mut [f32]) {
        for x in out {
            *x += self.next_sample() as f32;
        }
    }
}

/// An on/off envelope: `on_s` of sound, `off_s` of silence, repeating, with
/// raised-cosine ramps of `ramp_s` inside each burst.
#[derive(Debug, Clone)]
pub struct Bursts {
    on: u64,
    period: u64,
    ramp: u64,
    pos: u64,
}

impl Bursts {
    /// The envelope at `sample_rate_hz`, starting `start_offset_s` into its
    /// period (0: at the start of a burst). Durations are rounded to whole
    /// samples; the ramp is at most half a burst.
    pub fn new(
        on_s: f64,
        off_s: f64,
        ramp_s: f64,
        sample_rate_hz: f64,
        start_offset_s: f64,
    ) -> Self {
        let n = |s: f64| (s.max(0.0) * sample_rate_hz).round() as u64;
        let on = n(on_s).max(1);
        let period = on + n(off_s);
        let ramp = n(ramp_s).min(on / 2);
        Bursts {
            on,
            period,
            ramp,
            pos: n(start_offset_s) % period,
        }
    }

    /// Whether sample index `pos` (within a period) lies inside a burst.
    fn gain_at(&self, pos: u64) -> f32 {
        if pos >= self.on {
            return 0.0;
        }
        let edge = pos.min(self.on - 1 - pos);
        if self.ramp == 0 || edge >= self.ramp {
            1.0
        } else {
            let x = (edge as f64 + 0.5) / self.ramp as f64;
            (0.5 - 0.5 * (std::f64::consts::PI * x).cos()) as f32
        }
    }

    /// The next envelope value in `[0, 1]`.
    pub(crate) fn next_gain(&mut self) -> f32 {
        let g = self.gain_at(self.pos);
        self.pos = (self.pos + 1) % self.period;
        g
    }

    /// Whether the next sample (the one [`Self::next_gain`] returns next) is
    /// inside a burst.
    pub(crate) fn is_active(&self) -> bool {
        self.pos < self.on
    }
}

/// `n` samples of white noise of RMS `rms`.
pub fn white_noise(seed: u64, n: usize, rms: f64) -> Vec<f32> {
    let mut v = vec![0.0; n];
    WhiteNoise::new(seed, rms).fill(&mut v);
    v
}

/// `n` samples of bursty white noise (RMS `rms` inside the bursts) and, per
/// sample, whether it lies inside a burst.
pub fn burst_noise(seed: u64, n: usize, rms: f64, envelope: &mut Bursts) -> (Vec<f32>, Vec<bool>) {
    let mut noise = WhiteNoise::new(seed, rms);
    let mut x = Vec::with_capacity(n);
    let mut active = Vec::with_capacity(n);
    for _ in 0..n {
        active.push(envelope.is_active());
        let g = envelope.next_gain();
        x.push(g * noise.next_sample() as f32);
    }
    (x, active)
}

/// Mean square of `x` over the samples where `active` is true (all samples
/// when `active` is `None`); 0 for no samples.
pub(crate) fn mean_power(x: &[f32], active: Option<&[bool]>) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for (i, &v) in x.iter().enumerate() {
        if active.is_none_or(|a| a.get(i).copied().unwrap_or(false)) {
            sum += f64::from(v) * f64::from(v);
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Adds independent white noise to every channel so that the mean signal
/// power over the channels (over the `active` samples only, when given)
/// is `snr_db` above the noise power. Channel `i` uses ChaCha stream `i` of
/// `seed`. Returns the noise RMS (0 when the signal is silent).
pub fn add_noise_at_snr(
    channels: &mut [&mut [f32]],
    snr_db: f64,
    active: Option<&[bool]>,
    seed: u64,
) -> f64 {
    if channels.is_empty() {
        return 0.0;
    }
    let p_signal =
        channels.iter().map(|c| mean_power(c, active)).sum::<f64>() / channels.len() as f64;
    let rms = (p_signal / 10f64.powf(snr_db / 10.0)).sqrt();
    if !(rms.is_finite() && rms > 0.0) {
        return 0.0;
    }
    for (i, c) in channels.iter_mut().enumerate() {
        WhiteNoise::with_stream(seed, i as u64, rms).add_to(c);
    }
    rms
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_noise_has_requested_moments_and_is_deterministic() {
        let x = white_noise(7, 200_000, 0.25);
        let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len() as f64;
        let rms = mean_power(&x, None).sqrt();
        assert!(mean.abs() < 0.003, "mean {mean}");
        assert!((rms - 0.25).abs() < 0.003, "rms {rms}");
        assert_eq!(x, white_noise(7, 200_000, 0.25));
        assert_ne!(x[..100], white_noise(8, 100, 0.25)[..]);
    }

    #[test]
    fn streams_of_one_seed_are_uncorrelated() {
        let mut a = vec![0.0; 100_000];
        let mut b = vec![0.0; 100_000];
        WhiteNoise::with_stream(3, 0, 1.0).fill(&mut a);
        WhiteNoise::with_stream(3, 1, 1.0).fill(&mut b);
        let c: f64 = a
            .iter()
            .zip(&b)
            .map(|(&x, &y)| f64::from(x * y))
            .sum::<f64>()
            / 1e5;
        assert!(c.abs() < 0.015, "correlation {c}");
    }

    #[test]
    fn bursts_follow_their_duty_cycle() {
        let fs = 48_000.0;
        let mut env = Bursts::new(0.2, 0.2, 0.005, fs, 0.0);
        let (x, active) = burst_noise(1, 48_000, 1.0, &mut env);
        let on = active.iter().filter(|&&a| a).count();
        // 1 s = 2.5 periods of 0.4 s: 0.2 + 0.2 + 0.2 s of sound.
        assert_eq!(on, 28_800);
        // Silent where inactive, loud where active.
        assert!(x.iter().zip(&active).all(|(&v, &a)| a || v == 0.0));
        let p_on = mean_power(&x, Some(&active));
        assert!((p_on - 1.0).abs() < 0.05, "{p_on}");
        // Ramps: the first sample of a burst is small.
        assert!(x[0].abs() < 0.1);
    }

    #[test]
    fn noise_is_added_at_the_requested_snr() {
        for snr in [30.0, 10.0, 0.0] {
            let clean_l = white_noise(1, 50_000, 0.1);
            let clean_r = white_noise(2, 50_000, 0.2);
            let (mut l, mut r) = (clean_l.clone(), clean_r.clone());
            let rms = add_noise_at_snr(&mut [&mut l, &mut r], snr, None, 9);
            let p_sig = (mean_power(&clean_l, None) + mean_power(&clean_r, None)) / 2.0;
            let noise: Vec<f32> = l.iter().zip(&clean_l).map(|(a, b)| a - b).collect();
            let p_noise = mean_power(&noise, None);
            let got = 10.0 * (p_sig / p_noise).log10();
            assert!((got - snr).abs() < 0.1, "snr {snr}: {got}");
            assert!((rms * rms - p_noise).abs() / p_noise < 0.05);
        }
    }

    #[test]
    fn silent_signal_gets_no_noise() {
        let mut l = vec![0.0f32; 100];
        assert_eq!(add_noise_at_snr(&mut [&mut l], 0.0, None, 1), 0.0);
        assert!(l.iter().all(|&v| v == 0.0));
    }
}
