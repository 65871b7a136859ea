//! The paper's normalized cross-correlation (eqs. 6–7), in the time domain.
//!
//! Algorithm: for a frame of `N` samples and lags `|τ| ≤ M`, the fixed core
//! `C = [M, N − M)` of the left channel is correlated with the right channel
//! shifted by `τ`:
//! `S(τ) = Σ_C l(t)·r(t+τ) / sqrt(Σ_C l(t)² · Σ_C r(t+τ)²)`,
//! so every lag sums the same number of products and `S ∈ [−1, 1]` is a true
//! correlation coefficient. This is eq. 6 with the time averages
//! `lim 1/T ∫` replaced by an exponential average over hops (numerator and
//! both energies are averaged separately with the same `α` as GCC-PHAT), and
//! with the sign of `τ` flipped: the paper's `⟨L(t+τ), R(t)⟩` peaks at
//! `τ = −t_l`, ours at `τ = +t_l`, so a positive lag means the LEFT
//! microphone heard the sound first (REP-103). Eq. 7 is the arg max. Each
//! frame's mean is removed first (a DC offset is not sound).
//!
//! Confidence and coherence are both `S` at the peak (Faller and Merimaa's
//! interaural coherence is exactly the maximum of this function).
//!
//! Invariants: buffers are allocated in [`Ncc::new`]; [`Ncc::analyse`]
//! does not allocate.

use super::kernels::dot;

/// Per-hop NCC state.
#[derive(Debug)]
pub(crate) struct Ncc {
    n: usize,
    max_lag: usize,
    alpha: f64,
    lc: Vec<f32>,
    rc: Vec<f32>,
    prefix: Vec<f64>,
    num: Vec<f64>,
    e_r: Vec<f64>,
    e_l: f64,
}

impl Ncc {
    /// An NCC over frames of `n` samples, lags `±max_lag` (`2·max_lag < n`),
    /// averaging factor `alpha ∈ (0, 1]`.
    pub(crate) fn new(n: usize, max_lag: usize, alpha: f64) -> Self {
        let lags = 2 * max_lag + 1;
        Ncc {
            n,
            max_lag,
            alpha,
            lc: vec![0.0; n],
            rc: vec![0.0; n],
            prefix: vec![0.0; n + 1],
            num: vec![0.0; lags],
            e_r: vec![0.0; lags],
            e_l: 0.0,
        }
    }

    /// Forgets the averages.
    pub(crate) fn reset(&mut self) {
        self.num.fill(0.0);
        self.e_r.fill(0.0);
        self.e_l = 0.0;
    }

    /// Analyses one frame; writes `S(τ)` for `τ = −max_lag..=max_lag`.
    pub(crate) fn analyse(&mut self, l: &[f32], r: &[f32], corr: &mut [f32]) {
        let (n, m) = (self.n, self.max_lag);
        let mean = |x: &[f32]| (x.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64) as f32;
        let (ml, mr) = (mean(l), mean(r));
        for (d, &s) in self.lc.iter_mut().zip(l) {
            *d = s - ml;
        }
        for (d, &s) in self.rc.iter_mut().zip(r) {
            *d = s - mr;
        }
        let mut acc = 0.0f64;
        self.prefix[0] = 0.0;
        for (i, &v) in self.rc.iter().enumerate() {
            acc += f64::from(v) * f64::from(v);
            self.prefix[i + 1] = acc;
        }
        let core = &self.lc[m..n - m];
        let e_l_now = f64::from(dot::<16>(core, core));
        let a = self.alpha;
        self.e_l += a * (e_l_now - self.e_l);
        let e_l = self.e_l;
        for (j, ((out, num), e_r)) in corr
            .iter_mut()
            .zip(self.num.iter_mut())
            .zip(self.e_r.iter_mut())
            .enumerate()
        {
            // τ = j − m; the shifted right core starts at m + τ = j.
            let seg = &self.rc[j..j + n - 2 * m];
            let num_now = f64::from(dot::<16>(core, seg));
            let e_r_now = self.prefix[j + n - 2 * m] - self.prefix[j];
            *num += a * (num_now - *num);
            *e_r += a * (e_r_now - *e_r);
            let den = (e_l * *e_r).sqrt();
            *out = if den > 1e-30 {
                (*num / den) as f32
            } else {
                0.0
            };
        }
    }
}
