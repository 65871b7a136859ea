//! Minimum-phase (cepstral) equalization of the two channels, for GCC-PHAT.
//!
//! Purpose: a microphone close to a reflecting floor hears the source twice,
//! `s(t) + a·s(t − δ)`, with a slightly different echo delay `δ` at each
//! microphone. The cross-correlation then has extra peaks at `t_l − δ_L` and
//! `t_l + δ_R`, inside the lag range when `δ` is under `2·d_m/v_s`, and they
//! can outgrow the true peak: the main failure of plain GCC-PHAT in the
//! accuracy benchmark (robot microphones 0.2–0.5 m above the floor).
//!
//! Algorithm (cepstral prefiltering, after Stéphenne and Champagne, 1995):
//! such an echo `1 + a·e^{−jωδ}` (`a < 1`) is minimum phase, so its phase is
//! fixed by its log-magnitude: with the real cepstrum `c = IDFT(ln|L|)`
//! folded onto positive quefrencies (`c₀`, `2c_n`, `c_{N/2}`, zeros),
//! `φ_L = Im DFT(c_folded)`. Removing that phase from each channel,
//! `X̃_k = X_k·e^{j(φ_L,k − φ_R,k)}`, cancels the echo terms of the cross
//! spectrum and keeps every pure delay (a delay has a flat magnitude, hence
//! no minimum-phase part), so the time difference is untouched. The log
//! spectra are the recursively averaged powers, so with a white source the
//! source drops out and only the channels' filters remain. Both channels
//! share one complex FFT each way (`ln|L| + j·ln|R|`: two real even
//! sequences give two real cepstra).
//!
//! The work is spread over a cycle of [`EQ_CYCLE`] hops: hop 0 takes the
//! logarithms and the inverse FFT, hop 1 folds and takes the forward FFT,
//! hop 2 computes the rotations; the rest are idle. What it removes changes
//! slowly: the floor echo's delay `δ ≈ 2·h_source·h_mic / r` depends on the
//! heights and the distance, not on where the robot points, so a refresh
//! every 171 ms (at 48 kHz, hop 512) follows a moving robot; the averaged
//! spectra themselves change over `averaging_s` (100 ms).
//!
//! Invariants: buffers are allocated in [`MinPhase::new`]; [`MinPhase::step`]
//! does not allocate; the rotations always have unit magnitude (1 before the
//! first refresh).

use super::fastmath::{fast_ln, fast_sin_cos};
use super::kernels::sum8;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

type C32 = Complex<f32>;

/// Hops per refresh cycle (16 hops of 512 samples are 171 ms at 48 kHz).
pub(crate) const EQ_CYCLE: u8 = 16;

/// The equalizer's state.
pub(crate) struct MinPhase {
    n: usize,
    k_lo: usize,
    fwd: Arc<dyn Fft<f32>>,
    inv: Arc<dyn Fft<f32>>,
    buf: Vec<C32>,
    scratch: Vec<C32>,
    phase_l: Vec<f32>,
    phase_r: Vec<f32>,
    /// `cos(φ_L − φ_R)` and `sin(φ_L − φ_R)` per band bin.
    pub(crate) rot_re: Vec<f32>,
    pub(crate) rot_im: Vec<f32>,
    stage: u8,
}

impl std::fmt::Debug for MinPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MinPhase")
            .field("n", &self.n)
            .field("stage", &self.stage)
            .finish_non_exhaustive()
    }
}

impl MinPhase {
    /// An equalizer for frames of `n` samples and band bins `k_lo..k_lo+bins`.
    pub(crate) fn new(n: usize, k_lo: usize, bins: usize) -> Self {
        let mut planner = FftPlanner::<f32>::new();
        let fwd = planner.plan_fft_forward(n);
        let inv = planner.plan_fft_inverse(n);
        let scratch = vec![
            C32::default();
            fwd.get_inplace_scratch_len()
                .max(inv.get_inplace_scratch_len())
        ];
        MinPhase {
            n,
            k_lo,
            fwd,
            inv,
            buf: vec![C32::default(); n],
            scratch,
            phase_l: vec![0.0; bins],
            phase_r: vec![0.0; bins],
            rot_re: vec![1.0; bins],
            rot_im: vec![0.0; bins],
            stage: 0,
        }
    }

    /// Back to no equalization.
    pub(crate) fn reset(&mut self) {
        self.rot_re.fill(1.0);
        self.rot_im.fill(0.0);
        self.stage = 0;
    }

    /// One hop of the refresh cycle, from the averaged powers of bins
    /// `0..=n/2` of each channel. Inlined so that it is compiled with the
    /// caller's SIMD features.
    #[inline(always)]
    pub(crate) fn step(&mut self, pow_l: &[f32], pow_r: &[f32]) {
        let (n, h) = (self.n, self.n / 2);
        match self.stage {
            0 => {
                let mean = ((sum8(pow_l) + sum8(pow_r)) / (2 * pow_l.len()) as f64) as f32;
                // A floor keeps empty bins (digital silence) out of −∞.
                let eps = 1e-6 * mean + 1e-30;
                for ((z, &pl), &pr) in self.buf[..=h].iter_mut().zip(pow_l).zip(pow_r) {
                    *z = C32::new(0.5 * fast_ln(pl + eps), 0.5 * fast_ln(pr + eps));
                }
                let (lo, hi) = self.buf.split_at_mut(h + 1);
                for (d, s) in hi.iter_mut().zip(lo[1..h].iter().rev()) {
                    *d = *s;
                }
                self.inv
                    .process_with_scratch(&mut self.buf, &mut self.scratch);
            }
            1 => {
                // Real even cepstra c_L + j·c_R, folded onto n ≥ 0.
                let inv = 1.0 / n as f32;
                self.buf[0] *= inv;
                for z in &mut self.buf[1..h] {
                    *z *= 2.0 * inv;
                }
                self.buf[h] *= inv;
                self.buf[h + 1..].fill(C32::default());
                self.fwd
                    .process_with_scratch(&mut self.buf, &mut self.scratch);
                // F = A + jB with A = DFT(c_L), B = DFT(c_R):
                // Im A_k = (Im F_k − Im F_{n−k})/2, Im B_k = −(Re F_k − Re F_{n−k})/2.
                for (i, (pl, pr)) in self.phase_l.iter_mut().zip(&mut self.phase_r).enumerate() {
                    let k = self.k_lo + i;
                    let (f, g) = (self.buf[k], self.buf[n - k]);
                    *pl = 0.5 * (f.im - g.im);
                    *pr = -0.5 * (f.re - g.re);
                }
            }
            2 => {
                for (((re, im), &pl), &pr) in self
                    .rot_re
                    .iter_mut()
                    .zip(self.rot_im.iter_mut())
                    .zip(&self.phase_l)
                    .zip(&self.phase_r)
                {
                    let (s, c) = fast_sin_cos(pl - pr);
                    *re = c;
                    *im = s;
                }
            }
            _ => {}
        }
        self.stage = (self.stage + 1) % EQ_CYCLE;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Powers of `|1 + a·e^{−jωδ}|²` over bins `0..=n/2`.
    fn echo_power(n: usize, a: f32, delay: f32) -> Vec<f32> {
        (0..=n / 2)
            .map(|k| {
                let w = std::f32::consts::TAU * k as f32 / n as f32 * delay;
                let (re, im) = (1.0 + a * w.cos(), -a * w.sin());
                re * re + im * im
            })
            .collect()
    }

    #[test]
    fn recovers_the_phase_of_an_echo() {
        let n = 1024;
        let (a, d) = (0.7f32, 23.0f32);
        let pl = echo_power(n, a, d);
        let pr = vec![1.0; n / 2 + 1];
        let mut eq = MinPhase::new(n, 1, n / 2 - 1);
        for _ in 0..EQ_CYCLE {
            eq.step(&pl, &pr);
        }
        // Expected rotation: e^{j·arg(1 + a e^{−jωd})}.
        for i in (0..n / 2 - 1).step_by(7) {
            let k = 1 + i;
            let w = std::f32::consts::TAU * k as f32 / n as f32 * d;
            let want = (-a * w.sin()).atan2(1.0 + a * w.cos());
            let got = eq.rot_im[i].atan2(eq.rot_re[i]);
            assert!((got - want).abs() < 2e-3, "bin {k}: {got} vs {want}");
            assert!((eq.rot_re[i].hypot(eq.rot_im[i]) - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn flat_spectra_give_no_rotation() {
        let n = 256;
        let p = vec![3.0; n / 2 + 1];
        let mut eq = MinPhase::new(n, 2, 100);
        for _ in 0..EQ_CYCLE {
            eq.step(&p, &p);
        }
        assert!(eq.rot_im.iter().all(|v| v.abs() < 1e-5));
        let z = vec![0.0; n / 2 + 1];
        for _ in 0..EQ_CYCLE {
            eq.step(&z, &z);
        }
        assert!(eq.rot_re.iter().all(|v| v.is_finite()));
    }
}
