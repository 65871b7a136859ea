//! Band-limited fractional delays: a Kaiser-windowed sinc kernel table and a
//! streaming delay line built on it.
//!
//! Purpose: the simulator and the tests need each microphone to hear the
//! source a non-integer number of samples late (0.3 m at 48 kHz spans ±42
//! samples, and a bearing is only as good as the sub-sample part of its
//! delay), and the delay changes sample by sample when the robot turns.
//!
//! Algorithm: the ideal fractional delay `x(n − D)` is the band-limited
//! (sinc) interpolation of the samples. We truncate the sinc to `2·half`
//! taps and taper it with a Kaiser window (β = 8, about −80 dB sidelobes):
//! with the default 64 taps the delay is flat and the gain within 0.01 dB up
//! to about 0.8 of Nyquist (19 kHz at 48 kHz), for every fractional part.
//! Why windowed sinc and not Thiran or Lagrange: a Thiran all-pass has a
//! frequency-dependent group delay (exact only near DC) and transients when
//! its delay changes; Lagrange interpolation is maximally flat at DC but
//! droops towards Nyquist (a low-pass error that grows with the fraction).
//! Both would bias a broadband ITD by a frequency-dependent amount; the
//! windowed sinc is linear-phase with the same delay at all frequencies, and
//! can change its delay every sample without state to settle. The kernel is
//! tabulated at 512 fractional phases and linearly interpolated between
//! them (error below −100 dB), so a time-varying delay costs 128
//! multiply-adds per sample and no transcendental functions.
//!
//! Invariants: a [`FractionalDelay`] adds a fixed latency of `half` samples
//! (causality), so its output is `x(n − half − d)` for the requested `d`;
//! requested delays are clamped to `[0, max_delay]`; nothing allocates after
//! construction.

/// Kaiser window shape parameter of the kernels.
pub(crate) const KAISER_BETA: f64 = 8.0;
/// Fractional phases tabulated per sample.
const PHASES: usize = 512;

/// Modified Bessel function of the first kind, order 0 (power series).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let mut term = 1.0;
    let mut sum = 1.0;
    for k in 1..64i32 {
        term *= q / f64::from(k * k);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    sum
}

/// Kaiser-windowed sinc, evaluated directly. `x` in samples from the centre;
/// zero outside `|x| < half`.
pub(crate) fn windowed_sinc(x: f64, half: usize, beta: f64) -> f64 {
    let h = half as f64;
    if x.abs() >= h {
        return 0.0;
    }
    let sinc = if x.abs() < 1e-12 {
        1.0
    } else {
        let px = std::f64::consts::PI * x;
        px.sin() / px
    };
    let r = x / h;
    sinc * bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / bessel_i0(beta)
}

/// The tabulated kernel: for a fraction `f ∈ [0, 1)`, the `2·half` taps
/// `h_j = sinc(j − f)·w(j − f)` for `j = −half+1 ..= half`.
#[derive(Debug, Clone)]
pub(crate) struct SincTable {
    half: usize,
    /// `(PHASES + 1) × 2·half` taps, row `p` for fraction `p / PHASES`.
    table: Vec<f32>,
}

impl SincTable {
    /// A table for kernels of `2·half` taps (`half ≥ 1`).
    pub(crate) fn new(half: usize) -> Self {
        let half = half.max(1);
        let taps = 2 * half;
        let mut table = Vec::with_capacity((PHASES + 1) * taps);
        for p in 0..=PHASES {
            let f = p as f64 / PHASES as f64;
            for t in 0..taps {
                let j = t as f64 - (half as f64 - 1.0);
                table.push(windowed_sinc(j - f, half, KAISER_BETA) as f32);
            }
        }
        SincTable { half, table }
    }

    /// Taps on each side of the centre.
    pub(crate) fn half(&self) -> usize {
        self.half
    }

    /// Writes the `2·half` taps for fraction `frac` (clamped to `[0, 1]`)
    /// into `out[..2·half]`; tap `t` weighs the sample `t − half + 1` after
    /// the integer part of the delay (the first tap is the newest sample).
    pub(crate) fn taps(&self, frac: f64, out: &mut [f32]) {
        let taps = 2 * self.half;
        let pos = frac.clamp(0.0, 1.0) * PHASES as f64;
        let p = (pos as usize).min(PHASES - 1);
        let a = (pos - p as f64) as f32;
        let r0 = &self.table[p * taps..(p + 1) * taps];
        let r1 = &self.table[(p + 1) * taps..(p + 2) * taps];
        for ((o, &x0), &x1) in out.iter_mut().zip(r0).zip(r1) {
            *o = x0 + a * (x1 - x0);
        }
    }
}

/// A streaming delay line with a per-sample fractional delay.
#[derive(Debug, Clone)]
pub(crate) struct FractionalDelay {
    kernel: SincTable,
    taps: Vec<f32>,
    history: Vec<f32>,
    mask: usize,
    pos: usize,
    max_delay: f64,
}

impl FractionalDelay {
    /// A delay line for delays up to `max_delay_samples` (on top of the fixed
    /// latency of `half` samples), with a `2·half`-tap kernel. `half = 32`
    /// is a good default.
    pub(crate) fn new(max_delay_samples: f64, half: usize) -> Self {
        let kernel = SincTable::new(half);
        let half = kernel.half();
        let max_delay = if max_delay_samples.is_finite() {
            max_delay_samples.max(0.0)
        } else {
            0.0
        };
        let need = max_delay.ceil() as usize + 2 * half + 2;
        let cap = need.next_power_of_two();
        FractionalDelay {
            taps: vec![0.0; 2 * half],
            kernel,
            history: vec![0.0; cap],
            mask: cap - 1,
            pos: 0,
            max_delay,
        }
    }

    /// The fixed latency added to every delay, samples.
    pub(crate) fn latency_samples(&self) -> usize {
        self.kernel.half()
    }

    /// Pushes `x` and returns the output delayed by `latency + delay_samples`
    /// (the delay clamped to `[0, max_delay]`; NaN counts as 0).
    pub(crate) fn process(&mut self, x: f32, delay_samples: f64) -> f32 {
        self.pos = (self.pos + 1) & self.mask;
        self.history[self.pos] = x;
        let d = if delay_samples.is_nan() {
            0.0
        } else {
            delay_samples.clamp(0.0, self.max_delay)
        };
        let total = d + self.kernel.half() as f64;
        let whole = total.floor();
        let frac = total - whole;
        self.kernel.taps(frac, &mut self.taps);
        // Tap t weighs sample n − whole − (t − half + 1).
        let newest = whole as usize + 1 - self.kernel.half();
        let mut acc = 0.0f32;
        for (t, &h) in self.taps.iter().enumerate() {
            let back = newest + t;
            acc += h * self.history[self.pos.wrapping_sub(back) & self.mask];
        }
        acc
    }
}

/// Delays a whole signal by a constant `delay_samples` (no latency: output
/// sample `n` is `x(n − delay_samples)`, samples before the start read as 0).
pub fn delay_signal(x: &[f32], delay_samples: f64, half: usize) -> Vec<f32> {
    let mut line = FractionalDelay::new(delay_samples.max(0.0), half);
    let lat = line.latency_samples();
    let mut out = Vec::with_capacity(x.len());
    for i in 0..x.len() + lat {
        let v = line.process(x.get(i).copied().unwrap_or(0.0), delay_samples);
        if i >= lat {
            out.push(v);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_delay_is_exact() {
        let x: Vec<f32> = (0..200).map(|i| ((i * 37) % 11) as f32 - 5.0).collect();
        let y = delay_signal(&x, 7.0, 32);
        for i in 7..200 {
            assert!((y[i] - x[i - 7]).abs() < 1e-5, "{i}");
        }
        assert!(y[..7].iter().all(|v| v.abs() < 1e-5));
    }

    #[test]
    fn fractional_delay_of_a_sine_has_the_right_phase_and_gain() {
        let fs = 48_000.0;
        for &f_hz in &[200.0, 1_000.0, 5_000.0, 12_000.0, 18_000.0] {
            for &d in &[0.0, 0.25, 0.5, 0.731, 3.3, 41.9] {
                let w = std::f64::consts::TAU * f_hz / fs;
                let x: Vec<f32> = (0..4000u32)
                    .map(|n| (w * f64::from(n)).sin() as f32)
                    .collect();
                let y = delay_signal(&x, d, 32);
                let mut err = 0.0f64;
                for (n, &v) in y.iter().enumerate().take(3800).skip(200) {
                    let want = (w * (n as f64 - d)).sin();
                    err = err.max((f64::from(v) - want).abs());
                }
                assert!(err < 2e-3, "f {f_hz} d {d}: {err}");
            }
        }
    }

    #[test]
    fn time_varying_delay_follows_the_ramp() {
        // A slowly increasing delay: the output of a sine tracks the
        // instantaneous delay.
        let w = std::f64::consts::TAU * 500.0 / 48_000.0;
        let mut line = FractionalDelay::new(20.0, 32);
        let lat = line.latency_samples() as f64;
        let mut worst = 0.0f64;
        for n in 0..20_000u32 {
            let d = 2.0 + 10.0 * f64::from(n) / 20_000.0;
            let y = line.process((w * f64::from(n)).sin() as f32, d);
            if n > 100 {
                let want = (w * (f64::from(n) - lat - d)).sin();
                worst = worst.max((f64::from(y) - want).abs());
            }
        }
        assert!(worst < 2e-3, "{worst}");
    }

    #[test]
    fn out_of_range_and_nan_delays_are_clamped() {
        let mut line = FractionalDelay::new(4.0, 8);
        for _ in 0..100 {
            let y = line.process(1.0, f64::NAN);
            assert!(y.is_finite());
            let y = line.process(1.0, 1e9);
            assert!(y.is_finite());
        }
    }

    #[test]
    fn kernel_is_unity_at_dc_and_interpolates() {
        let t = SincTable::new(16);
        let mut taps = vec![0.0; 32];
        for f in [0.0, 0.1, 0.5, 0.99] {
            t.taps(f, &mut taps);
            let dc: f32 = taps.iter().sum();
            assert!((dc - 1.0).abs() < 2e-3, "{f}: {dc}");
        }
        t.taps(0.0, &mut taps);
        // Fraction 0: a unit impulse at tap half − 1.
        assert!((taps[15] - 1.0).abs() < 1e-6);
        assert!(
            taps.iter()
                .enumerate()
                .all(|(i, v)| i == 15 || v.abs() < 1e-6)
        );
    }
}
