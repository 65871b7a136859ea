//! Band-limited GCC-PHAT with recursive cross-spectrum averaging and
//! minimum-phase equalization ([`super::equalize`]).
//!
//! Algorithm, per hop, for frames `l`, `r` of `N` samples:
//! 1. One complex FFT of `w·(l + j·r)` (periodic Hann window `w`) gives both
//!    spectra: `L_k = (Z_k + Z*_{N−k})/2`, `R_k = (Z_k − Z*_{N−k})/(2j)`.
//! 2. The cross spectrum `X_k = L*_k·R_k` and the powers `|L_k|²`, `|R_k|²`
//!    are averaged recursively, `S ← S + α·(X − S)` with
//!    `α = 1 − exp(−hop/(f_s·averaging_s))`.
//! 3. Optionally, each channel's minimum-phase part is removed:
//!    `X̃_k = S_k·e^{j(φ_L,k − φ_R,k)}` (see [`super::equalize`]).
//! 4. The phase transform keeps only the phase of the band bins,
//!    `Y_k = X̃_k/|X̃_k|` for `band_low ≤ f_k ≤ band_high`, 0 elsewhere.
//! 5. An inverse real FFT gives `c(τ) = Σ_t l(t)·r(t + τ)` (PHAT-weighted)
//!    at every lag, of which `|τ| ≤ max_lag` is kept. It is done as one
//!    complex FFT of `N/2` points: `x[2m] + j·x[2m+1] = IDFT(E + jO)[m]`
//!    with `E_k = Y_k + Y*_{N/2−k}` and
//!    `O_k = (Y_k − Y*_{N/2−k})·e^{j2πk/N}`. A positive lag means the right
//!    channel lags, i.e. the sound reached the LEFT microphone first, so the
//!    lag is `t_l` directly.
//! 6. The peak of `c` is refined to the exact maximum of the band-limited
//!    correlation: the parabolic estimate ([`super::peak`]) is followed by
//!    a Newton step on `c′(τ) = 0`, with `c′` and `c″` summed directly
//!    over the band bins (removes the parabola's bias on the sharp peak of a
//!    wide band, up to 0.1 sample at 20 kHz).
//! 7. The interaural coherence is the unweighted normalised
//!    cross-correlation of the band-passed (equalized) signals at the
//!    refined peak lag, `Σ Re(X̃_k·e^{jω_kτ}) / sqrt(Σ P_L,k · Σ P_R,k)`,
//!    evaluated directly at that one fractional lag.
//!
//! 8. Optionally, the share of the band's power that is direct sound from
//!    the refined peak's direction ([`super::direct`]).
//!
//! Confidence: the PHAT peak over its largest possible value `2·bins`.
//! Coherence and the Newton sums use eight interleaved phase recurrences
//! `e^{jω_{k+8}τ} = e^{jω_kτ}·e^{j8·2πτ/N}` instead of a sine per bin.
//!
//! Speed: every per-bin loop works on plain `f32` arrays (structure of
//! arrays) so that it vectorizes; on x86-64 CPUs with AVX2 and FMA (checked
//! at run time) the whole hop is compiled for them, which halves the
//! instruction count of those loops. The FFTs are rustfft's, which picks its
//! own SIMD.
//!
//! Invariants: all buffers are allocated in [`GccPhat::new`];
//! [`GccPhat::analyse`] does not allocate and writes exactly
//! `2·max_lag + 1` correlation values.

use super::direct::{DirectFraction, Spectra};
use super::equalize::MinPhase;
use super::fastmath::fast_sin_cos;
use super::kernels::{dot8, sum8};
use super::peak::Peak;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

type C32 = Complex<f32>;

/// Per-hop GCC-PHAT state.
pub(crate) struct GccPhat {
    n: usize,
    k_lo: usize,
    bins: usize,
    max_lag: usize,
    alpha: f32,
    /// AVX2 and FMA are available (x86-64 only).
    wide: bool,
    window: Vec<f32>,
    fft: Arc<dyn Fft<f32>>,
    ifft_half: Arc<dyn Fft<f32>>,
    buf: Vec<C32>,
    half: Vec<C32>,
    scratch: Vec<C32>,
    /// Averaged cross spectrum `4·L*R` and powers `4|L|²`, `4|R|²`, bins
    /// `0..=N/2`.
    cross_re: Vec<f32>,
    cross_im: Vec<f32>,
    pow_l: Vec<f32>,
    pow_r: Vec<f32>,
    /// Equalized cross spectrum, band bins.
    xt_re: Vec<f32>,
    xt_im: Vec<f32>,
    /// PHAT spectrum, bins `0..=N/2` (zero outside the band).
    y_re: Vec<f32>,
    y_im: Vec<f32>,
    /// `2πk/N` of the band bins, and its square.
    omega: Vec<f32>,
    omega2: Vec<f32>,
    /// Scratch for [`Self::band_sums`], band bins.
    tmp: [Vec<f32>; 4],
    /// `e^{j2πk/N}`, `k < N/2`.
    tw_re: Vec<f32>,
    tw_im: Vec<f32>,
    eq: Option<MinPhase>,
    energy_norm: f32,
    /// Onset weighting (precedence), see [`Self::accumulate_onsets`]: the
    /// cross spectrum's powers averaged with the same weights, bins
    /// `0..=N/2` (empty when off).
    onset_pow_l: Vec<f32>,
    onset_pow_r: Vec<f32>,
    /// Each bin's power (both channels) in the previous frame.
    onset_prev: Vec<f32>,
    /// `Σ c_i` and `Σ c_i²` of the band-mean weights of the frames in the
    /// weighted average: its effective number of frames is `S1²/S2`.
    onset_s1: f64,
    onset_s2: f64,
    /// The direct fraction's estimator, when asked for.
    direct: Option<DirectFraction>,
}

impl std::fmt::Debug for GccPhat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GccPhat")
            .field("n", &self.n)
            .field("bins", &self.bins)
            .field("max_lag", &self.max_lag)
            .field("wide", &self.wide)
            .field("eq", &self.eq)
            .finish_non_exhaustive()
    }
}

#[cfg(target_arch = "x86_64")]
fn wide_simd() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn wide_simd() -> bool {
    false
}

impl GccPhat {
    /// A GCC-PHAT over frames of `n` samples (even) for band bins
    /// `k_lo..=k_hi` (`1 ≤ k_lo ≤ k_hi < n/2`), lags `±max_lag`
    /// (`< n/2`), averaging factor `alpha ∈ (0, 1]`, with or without
    /// minimum-phase equalization.
    pub(crate) fn new(
        n: usize,
        k_lo: usize,
        k_hi: usize,
        max_lag: usize,
        alpha: f32,
        equalize: bool,
        onsets: bool,
    ) -> Self {
        let h = n / 2;
        let mut planner = FftPlanner::<f32>::new();
        let fft = planner.plan_fft_forward(n);
        let ifft_half = planner.plan_fft_inverse(h);
        let window = (0..n)
            .map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos()) as f32)
            .collect();
        let bins = k_hi + 1 - k_lo;
        let scratch = vec![
            C32::default();
            fft.get_inplace_scratch_len()
                .max(ifft_half.get_inplace_scratch_len())
        ];
        let tw = |f: fn(f64) -> f64| -> Vec<f32> {
            (0..h)
                .map(|k| f(std::f64::consts::TAU * k as f64 / n as f64) as f32)
                .collect()
        };
        GccPhat {
            n,
            k_lo,
            bins,
            max_lag,
            alpha,
            wide: wide_simd(),
            window,
            fft,
            ifft_half,
            buf: vec![C32::default(); n],
            half: vec![C32::default(); h],
            scratch,
            cross_re: vec![0.0; h + 1],
            cross_im: vec![0.0; h + 1],
            pow_l: vec![0.0; h + 1],
            pow_r: vec![0.0; h + 1],
            xt_re: vec![0.0; bins],
            xt_im: vec![0.0; bins],
            y_re: vec![0.0; h + 1],
            y_im: vec![0.0; h + 1],
            omega: (k_lo..=k_hi)
                .map(|k| (std::f64::consts::TAU * k as f64 / n as f64) as f32)
                .collect(),
            omega2: (k_lo..=k_hi)
                .map(|k| (std::f64::consts::TAU * k as f64 / n as f64).powi(2) as f32)
                .collect(),
            tmp: std::array::from_fn(|_| vec![0.0; bins]),
            tw_re: tw(f64::cos),
            tw_im: tw(f64::sin),
            eq: equalize.then(|| MinPhase::new(n, k_lo, bins)),
            energy_norm: 0.0,
            onset_pow_l: if onsets { vec![0.0; h + 1] } else { Vec::new() },
            onset_pow_r: if onsets { vec![0.0; h + 1] } else { Vec::new() },
            onset_prev: if onsets { vec![0.0; h + 1] } else { Vec::new() },
            onset_s1: 0.0,
            onset_s2: 0.0,
            direct: None,
        }
    }

    /// Also estimates the direct fraction ([`Analysis::direct_fraction`])
    /// for microphones `spacing_lag` samples of sound travel apart.
    pub(crate) fn with_direct_fraction(mut self, spacing_lag: f64) -> Self {
        self.direct = Some(DirectFraction::new(&self.omega, spacing_lag, self.alpha));
        self
    }

    /// Forgets the averaged spectra and the equalization.
    pub(crate) fn reset(&mut self) {
        self.cross_re.fill(0.0);
        self.cross_im.fill(0.0);
        self.pow_l.fill(0.0);
        self.pow_r.fill(0.0);
        self.onset_pow_l.fill(0.0);
        self.onset_pow_r.fill(0.0);
        self.onset_prev.fill(0.0);
        self.onset_s1 = 0.0;
        self.onset_s2 = 0.0;
        if let Some(d) = &mut self.direct {
            d.reset();
        }
        if let Some(eq) = &mut self.eq {
            eq.reset();
        }
    }

    /// With onset weighting: the effective number of frames in the weighted
    /// cross-spectrum average (`None` when onset weighting is off).
    pub(crate) fn onset_frames(&self) -> Option<f64> {
        (!self.onset_pow_l.is_empty())
            .then(|| self.onset_s1 * self.onset_s1 / self.onset_s2.max(1e-300))
    }

    /// Analyses one frame: writes the PHAT correlation `c(τ)` for
    /// `τ = −max_lag..=max_lag` into `corr` (length `2·max_lag + 1`) and
    /// returns its refined peak, confidence and coherence.
    pub(crate) fn analyse(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) -> Analysis {
        #[cfg(target_arch = "x86_64")]
        if self.wide {
            // SAFETY: `wide` is set only when the CPU reports AVX2 and FMA,
            // the features `analyse_wide` is compiled for.
            return unsafe { self.analyse_wide(l, r, corr) };
        }
        self.analyse_body(l, r, corr)
    }

    /// [`Self::analyse_body`] compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn analyse_wide(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) -> Analysis {
        self.analyse_body(l, r, corr)
    }

    #[inline(always)]
    fn analyse_body(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) -> Analysis {
        self.spectra(l, r, corr);
        // Steps 6–7: one pass of band sums at the parabolic peak serves the
        // Newton step and, by a second-order Taylor step, the coherence at
        // the refined lag.
        let mut peak = super::peak::find_peak(corr);
        let tau = peak.index as f64 - self.max_lag as f64 + peak.offset;
        let ([p0, p1, p2], [c0, c1, c2]) = self.band_sums(tau);
        let mut delta = 0.0;
        // c = 2·p0, c′ = −2·p1, c″ = −2·p2: Newton's step δ = −c′/c″. It is
        // skipped when the peak is on the edge, the curvature is wrong, or
        // the step would leave the parabola's ±1-sample neighbourhood.
        if peak.interior && p2 > 0.0 {
            let d = -p1 / p2;
            if (peak.offset + d).abs() <= 1.0 {
                delta = d;
                peak.offset += d;
                peak.value = 2.0 * (p0 + 0.5 * p1 * p1 / p2);
            }
        }
        let confidence = (peak.value / (2.0 * self.bins as f64)).clamp(0.0, 1.0);
        let coherence = if self.energy_norm.is_nan() || self.energy_norm <= 0.0 {
            0.0
        } else {
            let v = c0 - c1 * delta - 0.5 * c2 * delta * delta;
            (v / f64::from(self.energy_norm)).clamp(0.0, 1.0)
        };
        let direct_fraction = self.direct_fraction(tau + delta);
        Analysis {
            peak,
            confidence,
            coherence,
            direct_fraction,
        }
    }

    /// Step 8: the direct fraction at lag `tau` (samples), 1 when not
    /// estimated.
    #[inline(always)]
    fn direct_fraction(&mut self, tau: f64) -> f64 {
        let Some(d) = &mut self.direct else {
            return 1.0;
        };
        let band = self.k_lo..self.k_lo + self.bins;
        let (pl, pr) = if self.onset_pow_l.is_empty() {
            (&self.pow_l[band.clone()], &self.pow_r[band])
        } else {
            (&self.onset_pow_l[band.clone()], &self.onset_pow_r[band])
        };
        d.estimate(
            tau,
            Spectra {
                omega: &self.omega,
                cross_re: &self.xt_re,
                cross_im: &self.xt_im,
                pow_l: pl,
                pow_r: pr,
            },
        )
    }

    /// Steps 1–5 of the module header.
    #[inline(always)]
    fn spectra(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) {
        for (((z, &w), &a), &b) in self.buf.iter_mut().zip(&self.window).zip(l).zip(r) {
            *z = C32::new(w * a, w * b);
        }
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let onsets = !self.onset_pow_l.is_empty();
        if onsets {
            self.accumulate_onsets();
        } else {
            self.accumulate();
        }
        if let Some(eq) = &mut self.eq {
            eq.step(&self.pow_l, &self.pow_r);
        }
        self.phat();
        self.inverse(corr);
        let band = self.k_lo..self.k_lo + self.bins;
        let (pl, pr) = if onsets {
            (&self.onset_pow_l, &self.onset_pow_r)
        } else {
            (&self.pow_l, &self.pow_r)
        };
        // Eight accumulators: a plain `sum()` of f32 is one serial chain of
        // additions (it may not be reordered), a fifth of the hop's time.
        let el = sum8(&pl[band.clone()]);
        let er = sum8(&pr[band]);
        self.energy_norm = (el * er).sqrt() as f32;
    }

    /// Step 2: averages the cross spectrum and the powers of bins `0..=N/2`.
    #[inline(always)]
    fn accumulate(&mut self) {
        let (n, h, alpha) = (self.n, self.n / 2, self.alpha);
        let update = |a: C32, b: C32, cr: &mut f32, ci: &mut f32, pl: &mut f32, pr: &mut f32| {
            // b = Z*_{N−k}; s = 2L, d = 2jR; 4·L*·R = s*·d·(−j).
            let (sr, si, dr, di) = (a.re + b.re, a.im + b.im, a.re - b.re, a.im - b.im);
            let xr = sr * di - si * dr;
            let xi = -(sr * dr + si * di);
            *cr += alpha * (xr - *cr);
            *ci += alpha * (xi - *ci);
            *pl += alpha * (sr * sr + si * si - *pl);
            *pr += alpha * (dr * dr + di * di - *pr);
        };
        let fwd = &self.buf[1..h];
        let rev = &self.buf[h + 1..n];
        let cr = &mut self.cross_re[1..h];
        let ci = &mut self.cross_im[1..h];
        let pl = &mut self.pow_l[1..h];
        let pr = &mut self.pow_r[1..h];
        let m = h - 1;
        for i in 0..m {
            let b = rev[m - 1 - i];
            update(
                fwd[i],
                C32::new(b.re, -b.im),
                &mut cr[i],
                &mut ci[i],
                &mut pl[i],
                &mut pr[i],
            );
        }
        for k in [0, h] {
            let a = self.buf[k];
            update(
                a,
                a.conj(),
                &mut self.cross_re[k],
                &mut self.cross_im[k],
                &mut self.pow_l[k],
                &mut self.pow_r[k],
            );
        }
    }

    /// Step 2 with onset weighting (precedence, after Faller and Merimaa's
    /// cue selection): the powers are averaged as without it, but each
    /// bin's cross spectrum enters its average with the weight
    /// `w = max(0, 1 − P_prev/P)`, `P` the bin's power in this frame (both
    /// channels) and `P_prev` in the previous one — the share of the bin's
    /// power that is new — and divided by `P`, so that a frame counts by
    /// how new its sound is, not by how loud it is. A sound's onset counts
    /// fully, the reverberation building up behind it much less, its
    /// decaying tail not at all; a steady sound as often as its power
    /// fluctuates upwards. The powers that normalise the coherence are
    /// averaged with the same weights, so the coherence stays a normalised
    /// correlation, and the band-mean weight tracks the effective number of
    /// frames for the gate's chance level. No constant.
    #[inline(always)]
    fn accumulate_onsets(&mut self) {
        let (n, h, alpha) = (self.n, self.n / 2, self.alpha);
        let mut wsum = 0.0f32;
        let (k_lo, k_hi) = (self.k_lo, self.k_lo + self.bins);
        for k in 0..=h {
            let a = self.buf[k];
            let b = if k == 0 || k == h {
                a.conj()
            } else {
                let z = self.buf[n - k];
                C32::new(z.re, -z.im)
            };
            let (sr, si, dr, di) = (a.re + b.re, a.im + b.im, a.re - b.re, a.im - b.im);
            let xr = sr * di - si * dr;
            let xi = -(sr * dr + si * di);
            let (el, er) = (sr * sr + si * si, dr * dr + di * di);
            let now = el + er;
            let before = self.onset_prev[k];
            self.onset_prev[k] = now;
            let (w, g) = if now > 0.0 {
                ((1.0 - before / now).max(0.0), 1.0 / now)
            } else {
                (0.0, 0.0)
            };
            if (k_lo..k_hi).contains(&k) {
                wsum += w;
            }
            let aw = alpha * w;
            self.cross_re[k] += aw * (xr * g - self.cross_re[k]);
            self.cross_im[k] += aw * (xi * g - self.cross_im[k]);
            self.onset_pow_l[k] += aw * (el * g - self.onset_pow_l[k]);
            self.onset_pow_r[k] += aw * (er * g - self.onset_pow_r[k]);
            self.pow_l[k] += alpha * (el - self.pow_l[k]);
            self.pow_r[k] += alpha * (er - self.pow_r[k]);
        }
        let a = f64::from(alpha) * f64::from(wsum) / self.bins as f64;
        self.onset_s1 = (1.0 - a) * self.onset_s1 + a;
        self.onset_s2 = (1.0 - a) * (1.0 - a) * self.onset_s2 + a * a;
    }

    /// Steps 3–4: equalize the band bins and keep only their phase.
    #[inline(always)]
    fn phat(&mut self) {
        let (k0, b) = (self.k_lo, self.bins);
        let cr = &self.cross_re[k0..k0 + b];
        let ci = &self.cross_im[k0..k0 + b];
        let (tr, ti) = (&mut self.xt_re[..b], &mut self.xt_im[..b]);
        let (yr, yi) = (&mut self.y_re[k0..k0 + b], &mut self.y_im[k0..k0 + b]);
        let finish = |xr: f32, xi: f32, tr: &mut f32, ti: &mut f32, yr: &mut f32, yi: &mut f32| {
            *tr = xr;
            *ti = xi;
            // A bin without power gives 0, not NaN.
            let g = 1.0 / (xr * xr + xi * xi + 1e-36).sqrt();
            *yr = xr * g;
            *yi = xi * g;
        };
        match &self.eq {
            Some(eq) => {
                let (qr, qi) = (&eq.rot_re[..b], &eq.rot_im[..b]);
                for i in 0..b {
                    let xr = cr[i] * qr[i] - ci[i] * qi[i];
                    let xi = cr[i] * qi[i] + ci[i] * qr[i];
                    finish(xr, xi, &mut tr[i], &mut ti[i], &mut yr[i], &mut yi[i]);
                }
            }
            None => {
                for i in 0..b {
                    finish(cr[i], ci[i], &mut tr[i], &mut ti[i], &mut yr[i], &mut yi[i]);
                }
            }
        }
    }

    /// Step 5: the inverse real FFT of `Y` through an `N/2`-point complex
    /// FFT; copies lags `±max_lag` into `corr`.
    #[inline(always)]
    fn inverse(&mut self, corr: &mut [f32]) {
        let (n, h) = (self.n, self.n / 2);
        {
            let (yr, yi) = (&self.y_re[..h], &self.y_im[..h]);
            // Y_{N/2−k} for k = 0..N/2: indices N/2 down to 1.
            let (rr, ri) = (&self.y_re[1..=h], &self.y_im[1..=h]);
            let (wr, wi) = (&self.tw_re[..h], &self.tw_im[..h]);
            let half = &mut self.half[..h];
            for k in 0..h {
                let (ar, ai) = (yr[k], yi[k]);
                // b = conj(Y_{N/2−k}).
                let (br, bi) = (rr[h - 1 - k], -ri[h - 1 - k]);
                let (er, ei) = (ar + br, ai + bi);
                let (dr, di) = (ar - br, ai - bi);
                let (or, oi) = (dr * wr[k] - di * wi[k], dr * wi[k] + di * wr[k]);
                // Z = E + j·O.
                half[k] = C32::new(er - oi, ei + or);
            }
        }
        self.ifft_half
            .process_with_scratch(&mut self.half, &mut self.scratch);
        let at = |i: usize| {
            let z = self.half[i / 2];
            if i % 2 == 0 { z.re } else { z.im }
        };
        // Lag τ = j − m is stored at index τ mod N: the negative lags at the
        // end of the buffer, the others at its start (no division per lag).
        let m = self.max_lag;
        let (neg, pos) = corr.split_at_mut(m);
        for (j, c) in neg.iter_mut().enumerate() {
            *c = at(n - m + j);
        }
        for (j, c) in pos.iter_mut().enumerate() {
            *c = at(j);
        }
    }

    /// Sums over the band bins of `Z_k·e^{jω_kτ}` (ω_k = 2πk/N) for the
    /// PHAT spectrum `Y` and the equalized spectrum `X̃`:
    /// `[Σ Re, Σ ω·Im, Σ ω²·Re]`, i.e. `c(τ)/2`, `−c′(τ)/2` and `−c″(τ)/2`
    /// for `c(τ) = 2·Σ Re(Z_k·e^{jω_kτ})`. One phasor per bin serves both;
    /// element-wise products first, then dot products, so it vectorizes.
    #[inline(always)]
    fn band_sums(&mut self, tau: f64) -> ([f64; 3], [f64; 3]) {
        let t = tau as f32;
        let (b, k0) = (self.bins, self.k_lo);
        let (yr, yi) = (&self.y_re[k0..k0 + b], &self.y_im[k0..k0 + b]);
        let (xr, xi) = (&self.xt_re[..b], &self.xt_im[..b]);
        let om = &self.omega[..b];
        let [pr, pi, qr, qi] = &mut self.tmp;
        let (pr, pi, qr, qi) = (&mut pr[..b], &mut pi[..b], &mut qr[..b], &mut qi[..b]);
        for i in 0..b {
            let (s, c) = fast_sin_cos(om[i] * t);
            pr[i] = yr[i] * c - yi[i] * s;
            pi[i] = yr[i] * s + yi[i] * c;
            qr[i] = xr[i] * c - xi[i] * s;
            qi[i] = xr[i] * s + xi[i] * c;
        }
        let om2 = &self.omega2[..b];
        (
            [sum8(pr), dot8(om, pi), dot8(om2, pr)],
            [sum8(qr), dot8(om, qi), dot8(om2, qr)],
        )
    }
}

/// What one hop's correlation says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Analysis {
    /// The correlation peak (index into the lags, refined offset).
    pub(crate) peak: Peak,
    /// Normalised peak height, `[0, 1]`.
    pub(crate) confidence: f64,
    /// Interaural coherence at the peak lag, `[0, 1]`.
    pub(crate) coherence: f64,
    /// The share of the band's power that is direct sound from the peak's
    /// direction, `[0, 1]` (1 when not estimated).
    pub(crate) direct_fraction: f64,
}
