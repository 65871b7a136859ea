//! Seeded random streams for the simulator's noise and dropout.
//!
//! Purpose: every noisy component draws from its own ChaCha8 stream derived
//! from the scenario seed and a fixed stream number, so adding draws in one
//! component never shifts the numbers another component sees, and the same
//! seed gives bit-identical runs on any platform.
//!
//! Algorithm: `ChaCha8Rng::seed_from_u64(seed)` with `set_stream(stream)`;
//! normal variates by the Box–Muller transform (both values of a pair are
//! used, the spare is cached), uniform `f64` in [0, 1) from the top 53 bits.
//!
//! Invariants: no allocation; the sequence depends only on (seed, stream).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Stream numbers, one per consumer.
pub(crate) mod stream {
    /// Infrared sensors.
    pub(crate) const INFRARED: u64 = 1;
    /// Wheel encoders.
    pub(crate) const ENCODERS: u64 = 2;
    /// The speaker's noise loop (microphone synthesis).
    pub(crate) const MIC_SOURCE: u64 = 16;
    /// Self-noise loop of the left microphone.
    pub(crate) const MIC_NOISE_LEFT: u64 = 17;
    /// Self-noise loop of the right microphone.
    pub(crate) const MIC_NOISE_RIGHT: u64 = 18;
    /// Offsets into the self-noise loops.
    pub(crate) const MIC_NOISE_OFFSETS: u64 = 19;
}

/// A seeded random stream with a normal-variate helper.
#[derive(Debug, Clone)]
pub(crate) struct Stream {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Stream {
    /// The stream `stream` of seed `seed`.
    pub(crate) fn new(seed: u64, stream: u64) -> Stream {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Stream { rng, spare: None }
    }

    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }

    /// True with probability `p`. Draws nothing when `p <= 0`, so switching
    /// dropout off leaves the other draws of the stream unchanged.
    pub(crate) fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.uniform() < p
    }

    /// Standard normal variate.
    pub(crate) fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1]: 1 − [0, 1).
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_streams_differ() {
        let mut a = Stream::new(7, 1);
        let mut b = Stream::new(7, 1);
        let mut c = Stream::new(7, 2);
        let xa: Vec<f64> = (0..10).map(|_| a.normal()).collect();
        let xb: Vec<f64> = (0..10).map(|_| b.normal()).collect();
        let xc: Vec<f64> = (0..10).map(|_| c.normal()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut s = Stream::new(1, 1);
        let n = 200_000;
        let (mut m1, mut m2) = (0.0, 0.0);
        for _ in 0..n {
            let z = s.normal();
            m1 += z;
            m2 += z * z;
        }
        let mean = m1 / f64::from(n);
        let var = m2 / f64::from(n) - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn chance_matches_probability() {
        let mut s = Stream::new(3, 1);
        let n = 100_000;
        let hits = (0..n).filter(|_| s.chance(0.25)).count();
        let p = hits as f64 / f64::from(n);
        assert!((p - 0.25).abs() < 0.01, "{p}");
        assert!(!(0..1000).any(|_| s.chance(0.0)));
    }
}
