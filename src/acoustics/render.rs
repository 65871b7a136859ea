//! Streaming rendering of a moving source to a moving microphone pair in
//! the free field: what the simulator feeds the localizer sample by sample.
//!
//! Purpose: the image-source responses of [`super::room`] are for static
//! scenes; a robot that turns and drives changes every path length while it
//! listens. This renders the direct path only, with exact per-sample
//! propagation delays and spherical spreading.
//!
//! Algorithm: for each output sample, the path `r_i = |source − mic_i|`
//! gives the delay `r_i / v_s` (a [`FractionalDelay`] per microphone, whose
//! delay may change every sample) and the gain `r_ref / r_i` (1 at
//! `r_ref`, −6 dB per doubling, the law eq. 8 inverts). Both channels share
//! the delay lines' fixed latency, so interaural differences are exact.
//!
//! Invariants: no allocation after construction; distances below 1 cm are
//! treated as 1 cm (no infinite gain); delays beyond `max_distance_m` are
//! clamped to it.

use super::fractional_delay::FractionalDelay;
use super::geometry::{MicPair, Point3, distance};

/// A source rendered to two microphones, sample by sample.
#[derive(Debug, Clone)]
pub(crate) struct FreeFieldPair {
    left: FractionalDelay,
    right: FractionalDelay,
    samples_per_m: f64,
    reference_m: f64,
}

impl FreeFieldPair {
    /// A renderer at `sample_rate_hz` for sound at `speed_mps`, for paths up
    /// to `max_distance_m`, with unit gain at `reference_m`.
    pub(crate) fn new(
        sample_rate_hz: f64,
        speed_mps: f64,
        max_distance_m: f64,
        reference_m: f64,
    ) -> Self {
        let samples_per_m = sample_rate_hz / speed_mps;
        let max_delay = (max_distance_m * samples_per_m).max(1.0);
        FreeFieldPair {
            left: FractionalDelay::new(max_delay, 32),
            right: FractionalDelay::new(max_delay, 32),
            samples_per_m,
            reference_m,
        }
    }

    /// The latency every output has on top of the propagation delay,
    /// samples.
    pub(crate) fn latency_samples(&self) -> usize {
        self.left.latency_samples()
    }

    /// Renders one source sample `x` emitted at `source`, heard by `mics`
    /// (positions at this sample's time): `(left, right)`.
    pub(crate) fn process(&mut self, x: f32, source: Point3, mics: &MicPair) -> (f32, f32) {
        let rl = distance(source, mics.left).max(0.01);
        let rr = distance(source, mics.right).max(0.01);
        let l = self.left.process(x, rl * self.samples_per_m);
        let r = self.right.process(x, rr * self.samples_per_m);
        (
            l * (self.reference_m / rl) as f32,
            r * (self.reference_m / rr) as f32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_scene_has_the_geometric_itd_and_gains() {
        let fs = 48_000.0;
        let mics = MicPair::on_robot([0.0, 0.0, 0.0], 0.0, 0.3);
        let src = [1.0, 1.0, 0.0];
        let mut ff = FreeFieldPair::new(fs, 343.0, 10.0, 1.0);
        let mut l = Vec::new();
        let mut r = Vec::new();
        // An impulse, then silence.
        for i in 0..2000 {
            let (a, b) = ff.process(if i == 0 { 1.0 } else { 0.0 }, src, &mics);
            l.push(a);
            r.push(b);
        }
        let peak = |v: &[f32]| {
            v.iter()
                .enumerate()
                .fold((0, 0.0f32), |m, (i, &x)| if x > m.1 { (i, x) } else { m })
        };
        let (il, vl) = peak(&l);
        let (ir, vr) = peak(&r);
        let want_l = distance(src, mics.left) / 343.0 * fs + ff.latency_samples() as f64;
        let want_r = distance(src, mics.right) / 343.0 * fs + ff.latency_samples() as f64;
        assert_eq!(il, want_l.round() as usize);
        assert_eq!(ir, want_r.round() as usize);
        // Left is nearer: earlier and louder.
        assert!(il < ir && vl > vr);
        let sum_l: f32 = l.iter().sum();
        assert!((f64::from(sum_l) - 1.0 / distance(src, mics.left)).abs() < 0.01);
    }

    #[test]
    fn a_turning_robot_sees_the_itd_change_sign() {
        let fs = 16_000.0;
        let mut ff = FreeFieldPair::new(fs, 343.0, 10.0, 1.0);
        let src = [3.0, 0.0, 0.0];
        let mut noise = super::super::signal::WhiteNoise::new(1, 0.1);
        // Yaw from +60° to −60°: the source goes from the robot's right to
        // its left. Correlate short blocks at the start and the end.
        let n = 32_000;
        let mut l = Vec::with_capacity(n);
        let mut r = Vec::with_capacity(n);
        for i in 0..n {
            let yaw = (60.0 - 120.0 * i as f64 / n as f64).to_radians();
            let mics = MicPair::on_robot([0.0, 0.0, 0.0], yaw, 0.3);
            let (a, b) = ff.process(noise.next_sample() as f32, src, &mics);
            l.push(a);
            r.push(b);
        }
        let best_lag = |from: usize| {
            (-14i32..=14)
                .max_by(|&a, &b| {
                    let c = |lag: i32| -> f32 {
                        (from..from + 2000)
                            .map(|t| l[t] * r[(t as i32 + lag) as usize])
                            .sum()
                    };
                    c(a).total_cmp(&c(b))
                })
                .unwrap_or(0)
        };
        // Source on the right at first (right hears first: negative lag),
        // on the left at the end.
        assert!(best_lag(1000) < -5, "{}", best_lag(1000));
        assert!(best_lag(29_000) > 5, "{}", best_lag(29_000));
    }
}
