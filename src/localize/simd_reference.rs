//! Tests: the GCC-PHAT hop as compiled for this CPU against a plain scalar
//! `f64` reference.
//!
//! [`super::gcc_phat`] runs its per-bin loops vectorized: on x86-64 with
//! AVX2 and FMA through its runtime dispatch, on aarch64 as the portable
//! code that the compiler turns into NEON (docs/benchmarks/arm64.md shows
//! the instructions). These tests run whichever path the CPU gets — the
//! arm64 CI stage (scripts/test-arm64) runs them under qemu-aarch64 — and
//! compare it with a direct implementation of the module header's steps
//! 1, 2, 4, 5 and 6 in `f64`: a DFT by definition of each band bin, the
//! recursive average, the phase transform, the correlation summed lag by
//! lag and its exact maximum (Newton iterations to convergence).
//!
//! The minimum-phase equalization (step 3) is off here: it has its own
//! tests in [`super::equalize`]; with it off the reference needs nothing of
//! the production code.
//!
//! Tolerances, from `f32` arithmetic (ε ≈ 6·10⁻⁸) over a 1024-point FFT
//! and ~420 band bins: the correlation to 10⁻⁴ of its largest possible
//! value `2·bins`, the refined lag to 10⁻³ sample (0.001 sample is 0.004°
//! at broadside for 0.30 m at 48 kHz), the confidence to 10⁻⁴ and the
//! coherence to 10⁻³.

use super::gcc_phat::GccPhat;
use crate::acoustics::fractional_delay::delay_signal;
use crate::acoustics::signal::{add_noise_at_snr, white_noise};

const N: usize = 1024;
const HOP: usize = 512;
/// The default band (200 Hz – 20 kHz at 48 kHz) and lags (0.30 m, 3
/// samples of margin), as [`super::Localizer::new`] derives them.
const K_LO: usize = 5;
const K_HI: usize = 426;
const MAX_LAG: usize = 45;

/// The scalar reference: averaged cross spectrum and powers of the band
/// bins.
struct Reference {
    alpha: f64,
    cross: Vec<(f64, f64)>,
    pow_l: Vec<f64>,
    pow_r: Vec<f64>,
}

/// What the reference says of one hop.
struct Hop {
    corr: Vec<f64>,
    /// Refined lag, samples (positive: the right channel lags).
    lag: f64,
    confidence: f64,
    coherence: f64,
}

fn omega(k: usize) -> f64 {
    std::f64::consts::TAU * k as f64 / N as f64
}

impl Reference {
    fn new(alpha: f64) -> Self {
        let b = K_HI + 1 - K_LO;
        Reference {
            alpha,
            cross: vec![(0.0, 0.0); b],
            pow_l: vec![0.0; b],
            pow_r: vec![0.0; b],
        }
    }

    /// `Σ_k Y_k·e^{jω_kτ}·ω_k^p` over the band (`Y` = `phat`), as
    /// (real part, imaginary part).
    fn sum(phat: &[(f64, f64)], tau: f64, p: i32) -> (f64, f64) {
        phat.iter()
            .enumerate()
            .map(|(i, &(yr, yi))| {
                let w = omega(K_LO + i);
                let (s, c) = (w * tau).sin_cos();
                let g = w.powi(p);
                ((yr * c - yi * s) * g, (yr * s + yi * c) * g)
            })
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    fn hop(&mut self, l: &[f32], r: &[f32]) -> Hop {
        let w: Vec<f64> = (0..N)
            .map(|t| 0.5 - 0.5 * (std::f64::consts::TAU * t as f64 / N as f64).cos())
            .collect();
        let dft = |x: &[f32], k: usize| -> (f64, f64) {
            let (mut re, mut im) = (0.0, 0.0);
            for t in 0..N {
                let a = -omega((k * t) % N);
                let v = w[t] * f64::from(x[t]);
                re += v * a.cos();
                im += v * a.sin();
            }
            (re, im)
        };
        let a = self.alpha;
        for i in 0..self.cross.len() {
            let (lr, li) = dft(l, K_LO + i);
            let (rr, ri) = dft(r, K_LO + i);
            // X = L*·R.
            let (xr, xi) = (lr * rr + li * ri, lr * ri - li * rr);
            let s = &mut self.cross[i];
            s.0 += a * (xr - s.0);
            s.1 += a * (xi - s.1);
            self.pow_l[i] += a * (lr * lr + li * li - self.pow_l[i]);
            self.pow_r[i] += a * (rr * rr + ri * ri - self.pow_r[i]);
        }
        let phat: Vec<(f64, f64)> = self
            .cross
            .iter()
            .map(|&(xr, xi)| {
                let m = xr.hypot(xi);
                if m > 0.0 {
                    (xr / m, xi / m)
                } else {
                    (0.0, 0.0)
                }
            })
            .collect();
        let m = MAX_LAG as i64;
        let corr: Vec<f64> = (-m..=m)
            .map(|tau| 2.0 * Self::sum(&phat, tau as f64, 0).0)
            .collect();
        let best = (0..corr.len())
            .max_by(|&i, &j| corr[i].total_cmp(&corr[j]))
            .expect("lags");
        // Newton on c′(τ) = 0 from the best integer lag, to convergence.
        let mut lag = best as f64 - MAX_LAG as f64;
        for _ in 0..50 {
            let c1 = -Self::sum(&phat, lag, 1).1;
            let c2 = -Self::sum(&phat, lag, 2).0;
            let step = -c1 / c2;
            lag += step;
            if step.abs() < 1e-12 {
                break;
            }
        }
        assert!(
            (lag - (best as f64 - MAX_LAG as f64)).abs() < 1.0,
            "the reference's Newton iteration left the peak"
        );
        let peak = 2.0 * Self::sum(&phat, lag, 0).0;
        let bins = self.cross.len() as f64;
        let cross_at: f64 = self
            .cross
            .iter()
            .enumerate()
            .map(|(i, &(xr, xi))| {
                let (s, c) = (omega(K_LO + i) * lag).sin_cos();
                xr * c - xi * s
            })
            .sum();
        let energy = (self.pow_l.iter().sum::<f64>() * self.pow_r.iter().sum::<f64>()).sqrt();
        Hop {
            corr,
            lag,
            confidence: (peak / (2.0 * bins)).clamp(0.0, 1.0),
            coherence: (cross_at / energy).clamp(0.0, 1.0),
        }
    }
}

/// Runs `hops` hops of both on white noise that reaches the right
/// microphone `itd` samples after the left one, with independent noise at
/// `snr_db`; checks every hop.
fn compare(itd: f64, snr_db: f64, seed: u64, hops: usize) {
    let len = N + (hops - 1) * HOP;
    let s = white_noise(seed, len + 200, 0.1);
    let mut l = delay_signal(&s, 60.0 - itd / 2.0, 32);
    let mut r = delay_signal(&s, 60.0 + itd / 2.0, 32);
    add_noise_at_snr(&mut [&mut l, &mut r], snr_db, None, seed ^ 0x5EED);
    let alpha = 1.0 - (-(HOP as f64) / (48_000.0 * 0.1)).exp();
    let mut fast = GccPhat::new(N, K_LO, K_HI, MAX_LAG, alpha as f32, false, false);
    let mut reference = Reference::new(f64::from(alpha as f32));
    let mut corr = vec![0.0f32; 2 * MAX_LAG + 1];
    let bins = (K_HI + 1 - K_LO) as f64;
    let case = format!("itd {itd} samples, SNR {snr_db} dB");
    for h in 0..hops {
        let (fl, fr) = (&l[h * HOP..h * HOP + N], &r[h * HOP..h * HOP + N]);
        let got = fast.analyse(fl, fr, &mut corr);
        let want = reference.hop(fl, fr);
        let worst = corr
            .iter()
            .zip(&want.corr)
            .map(|(&a, &b)| (f64::from(a) - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-4 * 2.0 * bins,
            "{case}, hop {h}: |Δc| = {worst}"
        );
        let lag = got.peak.index as f64 - MAX_LAG as f64 + got.peak.offset;
        assert!(
            (lag - want.lag).abs() <= 1e-3,
            "{case}, hop {h}: lag {lag} vs reference {}",
            want.lag
        );
        assert!(
            (got.confidence - want.confidence).abs() <= 1e-4,
            "{case}, hop {h}: confidence {} vs {}",
            got.confidence,
            want.confidence
        );
        assert!(
            (got.coherence - want.coherence).abs() <= 1e-3,
            "{case}, hop {h}: coherence {} vs {}",
            got.coherence,
            want.coherence
        );
    }
}

#[test]
fn simd_hop_matches_scalar_reference_at_high_snr() {
    for (i, itd) in [-31.7, -8.25, 0.0, 3.4, 17.9, 40.5].into_iter().enumerate() {
        compare(itd, 30.0, 11 + i as u64, 4);
    }
}

#[test]
fn simd_hop_matches_scalar_reference_in_noise() {
    for (i, itd) in [-12.3, 6.6].into_iter().enumerate() {
        compare(itd, 0.0, 31 + i as u64, 6);
    }
}
