//! Band-limited GCC-PHAT with recursive cross-spectrum averaging and an
//! optional coherence weighting per bin.
//!
//! Algorithm, per hop, for frames `l`, `r` of `N` samples:
//! 1. One complex FFT of `w·(l + j·r)` (periodic Hann window `w`) gives both
//!    spectra: `L_k = (Z_k + Z*_{N−k})/2`, `R_k = (Z_k − Z*_{N−k})/(2j)`.
//! 2. For the bins `k` inside `[band_low_hz, band_high_hz]` only: the cross
//!    spectrum `X_k = L*_k·R_k` and the powers `|L_k|²`, `|R_k|²` are
//!    averaged recursively, `S ← S + α·(X − S)` with
//!    `α = 1 − exp(−hop/(f_s·averaging_s))` (one hop: α = 1).
//! 3. The phase transform keeps only the phase, `Y_k = S_k/|S_k|·γ_k^p`,
//!    optionally weighting each bin by its interaural coherence
//!    `γ_k = |S_k| / sqrt(P_L,k·P_R,k)` (Faller–Merimaa cue selection in
//!    frequency; `p = 0` is plain PHAT).
//! 4. One inverse real FFT of `Y` gives `c(τ) = Σ_t l(t)·r(t + τ)`
//!    (PHAT-weighted) at every lag; only `|τ| ≤ max_lag` is copied out. A
//!    positive lag means the right channel lags, i.e. the sound reached the
//!    LEFT microphone first, so the lag is `t_l` directly.
//!
//! Confidence: the peak of `c` over its largest possible value `2·Σ|Y_k|`
//! (1 for a single clean delay). Coherence: the unweighted normalised
//! cross-correlation of the band-passed signals at the peak lag,
//! `Σ Re(S_k·e^{jω_kτ}) / sqrt(Σ P_L,k · Σ P_R,k)`, evaluated at the three
//! integer lags around the peak through a twiddle table and interpolated.
//!
//! Invariants: all buffers are allocated in [`GccPhat::new`];
//! [`GccPhat::analyse`] does not allocate and writes exactly
//! `2·max_lag + 1` correlation values.

use super::peak::{Peak, parabolic};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Per-hop GCC-PHAT state.
pub(crate) struct GccPhat {
    n: usize,
    k_lo: usize,
    max_lag: usize,
    alpha: f32,
    exponent: f32,
    window: Vec<f32>,
    fft: Arc<dyn Fft<f32>>,
    ifft: Arc<dyn realfft::ComplexToReal<f32>>,
    buf: Vec<Complex<f32>>,
    scratch: Vec<Complex<f32>>,
    spec: Vec<Complex<f32>>,
    out: Vec<f32>,
    iscratch: Vec<Complex<f32>>,
    cross: Vec<Complex<f32>>,
    pow_l: Vec<f32>,
    pow_r: Vec<f32>,
    twiddle: Vec<Complex<f32>>,
    weight_sum: f32,
    energy_norm: f32,
}

impl std::fmt::Debug for GccPhat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GccPhat")
            .field("n", &self.n)
            .field("bins", &self.cross.len())
            .field("max_lag", &self.max_lag)
            .finish_non_exhaustive()
    }
}

impl GccPhat {
    /// A GCC-PHAT over frames of `n` samples for band bins `k_lo..=k_hi`
    /// (`1 ≤ k_lo ≤ k_hi < n/2`), lags `±max_lag` (`< n/2`), averaging
    /// factor `alpha ∈ (0, 1]` and coherence exponent `exponent ≥ 0`.
    pub(crate) fn new(
        n: usize,
        k_lo: usize,
        k_hi: usize,
        max_lag: usize,
        alpha: f32,
        exponent: f32,
    ) -> Self {
        let mut planner = FftPlanner::<f32>::new();
        let fft = planner.plan_fft_forward(n);
        let ifft = realfft::RealFftPlanner::<f32>::new().plan_fft_inverse(n);
        let window = (0..n)
            .map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos()) as f32)
            .collect();
        let bins = k_hi + 1 - k_lo;
        let twiddle = (0..n)
            .map(|i| {
                let (s, c) = (std::f64::consts::TAU * i as f64 / n as f64).sin_cos();
                Complex::new(c as f32, s as f32)
            })
            .collect();
        GccPhat {
            n,
            k_lo,
            max_lag,
            alpha,
            exponent,
            window,
            scratch: vec![Complex::default(); fft.get_inplace_scratch_len()],
            fft,
            buf: vec![Complex::default(); n],
            spec: ifft.make_input_vec(),
            out: ifft.make_output_vec(),
            iscratch: ifft.make_scratch_vec(),
            ifft,
            cross: vec![Complex::default(); bins],
            pow_l: vec![0.0; bins],
            pow_r: vec![0.0; bins],
            twiddle,
            weight_sum: 0.0,
            energy_norm: 0.0,
        }
    }

    /// Forgets the averaged spectra.
    pub(crate) fn reset(&mut self) {
        self.cross.fill(Complex::default());
        self.pow_l.fill(0.0);
        self.pow_r.fill(0.0);
    }

    /// Analyses one frame; writes `c(τ)` for `τ = −max_lag..=max_lag` into
    /// `corr` (length `2·max_lag + 1`).
    pub(crate) fn analyse(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) {
        let n = self.n;
        for (((z, &w), &a), &b) in self.buf.iter_mut().zip(&self.window).zip(l).zip(r) {
            *z = Complex::new(w * a, w * b);
        }
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        self.spec.fill(Complex::default());
        let alpha = self.alpha;
        let (mut wsum, mut el, mut er) = (0.0f32, 0.0f32, 0.0f32);
        for (i, ((c, pl), pr)) in self
            .cross
            .iter_mut()
            .zip(self.pow_l.iter_mut())
            .zip(self.pow_r.iter_mut())
            .enumerate()
        {
            let k = self.k_lo + i;
            let a = self.buf[k];
            let b = self.buf[n - k].conj();
            // s = 2L, d = 2jR; 4·L*·R = s*·d·(−j).
            let s = a + b;
            let d = a - b;
            let m = s.conj() * d;
            let x = Complex::new(m.im, -m.re);
            *c += (x - *c) * alpha;
            *pl += alpha * (s.norm_sqr() - *pl);
            *pr += alpha * (d.norm_sqr() - *pr);
            el += *pl;
            er += *pr;
            let mag = c.norm();
            if mag > 1e-30 {
                let w = match self.exponent {
                    0.0 => 1.0,
                    e => {
                        let g = (mag / (*pl * *pr).sqrt().max(1e-30)).min(1.0);
                        if e == 1.0 {
                            g
                        } else if e == 2.0 {
                            g * g
                        } else {
                            g.powf(e)
                        }
                    }
                };
                self.spec[k] = *c * (w / mag);
                wsum += w;
            }
        }
        self.weight_sum = wsum;
        self.energy_norm = (el * er).sqrt();
        // The lengths are the plan's own and DC/Nyquist are zero: no error.
        let _ = self
            .ifft
            .process_with_scratch(&mut self.spec, &mut self.out, &mut self.iscratch);
        let m = self.max_lag;
        corr[m..].copy_from_slice(&self.out[..=m]);
        corr[..m].copy_from_slice(&self.out[n - m..]);
    }

    /// Normalised peak height in `[0, 1]`.
    pub(crate) fn confidence(&self, peak: &Peak) -> f64 {
        if self.weight_sum <= 0.0 {
            return 0.0;
        }
        (peak.value / (2.0 * f64::from(self.weight_sum))).clamp(0.0, 1.0)
    }

    /// The unweighted normalised cross-correlation at integer lag `lag`.
    fn coherence_at_lag(&self, lag: isize) -> f64 {
        let n = self.n as isize;
        let step = lag.rem_euclid(n) as usize;
        let mut idx = (self.k_lo * step) % self.n;
        let mut acc = 0.0f32;
        for c in &self.cross {
            let t = self.twiddle[idx];
            acc += c.re * t.re - c.im * t.im;
            idx += step;
            if idx >= self.n {
                idx -= self.n;
            }
        }
        f64::from(acc)
    }

    /// Interaural coherence in the direction of `peak` (an index into the
    /// correlation written by [`Self::analyse`]), in `[0, 1]`.
    pub(crate) fn coherence(&self, peak: &Peak) -> f64 {
        if self.energy_norm.is_nan() || self.energy_norm <= 0.0 {
            return 0.0;
        }
        let lag = peak.index as isize - self.max_lag as isize;
        let (ym, y0, yp) = (
            self.coherence_at_lag(lag - 1),
            self.coherence_at_lag(lag),
            self.coherence_at_lag(lag + 1),
        );
        let v = if y0 >= ym && y0 >= yp {
            parabolic(ym, y0, yp).1
        } else {
            y0.max(ym).max(yp)
        };
        (v / f64::from(self.energy_norm)).clamp(0.0, 1.0)
    }
}
