//! The direct fraction: how much of the sound the two microphones hear
//! arrives straight from the source, and how much is reverberation or noise.
//!
//! Purpose: eq. 8 reads the distance from the level, which holds in a free
//! field only. Beyond a room's critical distance the reverberant field
//! dominates the level and hardly falls with distance, so eq. 8 says
//! "arrived" metres early. The level of the direct sound alone still falls
//! 6 dB per doubling of distance; this module estimates its share of the
//! total, from the interaural coherence, so that eq. 8 can be applied to
//! it (`[localizer] direct_sound_distance`).
//!
//! Algorithm (a coherent-to-diffuse ratio estimate with a known direction,
//! after Thiergart, Del Galdo and Habets 2012 and Schwarz and Kellermann
//! 2015, reduced to one share over the band):
//! - Model, per bin `k` of the averaged spectra: the normalised cross
//!   spectrum is `Γ_k = D·m_k·e^{−jω_kτ} + (1 − D)·Γn_k`: a share `D` of
//!   the power is direct sound from the lag `τ` of the correlation peak,
//!   the rest a diffuse field, whose coherence for microphones `δ` samples
//!   of sound travel apart is `Γn_k = sinc(ω_k·δ)`, real (uncorrelated
//!   noise, coherence 0, is counted with it: both are "not direct").
//! - `m_k` is what the recursive averaging (factor `α` per hop) leaves of
//!   a direct sound whose lag drifts by `r` samples per hop (the robot
//!   turns): `|α / (1 − (1 − α)·e^{jω_k r})|`. `r` is the averaged hop-to-
//!   hop change of the peak lag; steps of more than one sample are jumps of
//!   the peak, not drift, and are left out. Without this the share falls
//!   by half while the robot turns and the distance rises by 40 %, the
//!   unsafe direction (measured in the closed-loop simulator).
//! - Projecting on the direct phasor, `Re(Γ_k·e^{jω_kτ}) − Γn_k·cos(ω_kτ)
//!   = D·(m_k − Γn_k·cos(ω_kτ))`, one real equation per bin. `D` is their
//!   least-squares solution weighted by each bin's power
//!   `g_k = sqrt(P_L,k·P_R,k)`, so no bin is divided by its own power:
//!   `D = Σ a_k·(Re(X_k·e^{jω_kτ}) − Γn_k·cos(ω_kτ)·g_k) / Σ g_k·a_k²`
//!   with `a_k = m_k − Γn_k·cos(ω_kτ)`, clamped to `[0, 1]`.
//! - Where `Γn_k ≈ 1` (low frequencies, `ω_k·δ ≪ 1`) direct and diffuse
//!   sound look alike; `a_k ≈ 0` gives those bins no weight. With the
//!   default 0.3 m spacing the diffuse coherence is below 0.22 above
//!   600 Hz, so most of the band informs `D`.
//!
//! Errors, and their direction: the real part of a diffuse field's averaged
//! cross spectrum is unbiased, so `D` has no bias from the averaging; a
//! wrong lag or a drift faster than `r` lowers `D` (the distance rises);
//! early reflections arriving from other directions count as not direct,
//! as they should (a free-field calibration holds no reflections); a sound
//! diffracted round an obstacle counts as direct, at its weakened level.
//!
//! Invariants: all buffers are allocated in [`DirectFraction::new`];
//! [`DirectFraction::estimate`] does not allocate and returns a number in
//! `[0, 1]`, 0 for spectra without power or with non-finite values.

use super::fastmath::fast_sin_cos;
use super::kernels::sum8;

/// The averaged spectra of the band bins that the estimate reads.
#[derive(Clone, Copy)]
pub(crate) struct Spectra<'a> {
    /// `ω_k = 2πk/N` of the band bins, rad per sample.
    pub(crate) omega: &'a [f32],
    /// The averaged (equalized) cross spectrum `L*·R`.
    pub(crate) cross_re: &'a [f32],
    pub(crate) cross_im: &'a [f32],
    /// The averaged powers of the two channels, on the cross spectrum's
    /// scale.
    pub(crate) pow_l: &'a [f32],
    pub(crate) pow_r: &'a [f32],
}

/// The direct fraction's state: the diffuse coherence of the band bins and
/// the drift of the peak lag.
#[derive(Debug, Clone)]
pub(crate) struct DirectFraction {
    /// `sinc(ω_k·δ)` of the band bins.
    diffuse: Vec<f32>,
    /// The spectra's averaging factor per hop.
    alpha: f32,
    /// The previous hop's peak lag, samples (NaN before the first).
    last_tau: f64,
    /// The averaged drift of the peak lag, samples per hop.
    tau_rate: f64,
    /// Scratch of the two sums' terms, band bins.
    num: Vec<f32>,
    den: Vec<f32>,
}

impl DirectFraction {
    /// An estimator for the band bins `omega` (rad per sample), microphones
    /// `spacing_lag` samples of sound travel apart, and spectra averaged by
    /// `alpha` per hop.
    pub(crate) fn new(omega: &[f32], spacing_lag: f64, alpha: f32) -> Self {
        let diffuse = omega
            .iter()
            .map(|&w| {
                let x = f64::from(w) * spacing_lag;
                (if x.abs() < 1e-9 { 1.0 } else { x.sin() / x }) as f32
            })
            .collect();
        DirectFraction {
            diffuse,
            alpha,
            last_tau: f64::NAN,
            tau_rate: 0.0,
            num: vec![0.0; omega.len()],
            den: vec![0.0; omega.len()],
        }
    }

    /// Forgets the drift.
    pub(crate) fn reset(&mut self) {
        self.last_tau = f64::NAN;
        self.tau_rate = 0.0;
    }

    /// The direct fraction of this hop's spectra for the peak lag `tau`
    /// (samples); also follows the lag's drift. Every slice of `s` holds
    /// the band bins (as many as `omega` had in [`Self::new`]).
    #[inline(always)]
    pub(crate) fn estimate(&mut self, tau: f64, s: Spectra<'_>) -> f64 {
        let step = tau - self.last_tau;
        self.last_tau = tau;
        if step.abs() <= 1.0 {
            self.tau_rate += f64::from(self.alpha) * (step - self.tau_rate);
        }
        let b = self.diffuse.len();
        let (om, gn) = (&s.omega[..b], &self.diffuse[..b]);
        let (xr, xi) = (&s.cross_re[..b], &s.cross_im[..b]);
        let (pl, pr) = (&s.pow_l[..b], &s.pow_r[..b]);
        let (t, rate) = (tau as f32, self.tau_rate as f32);
        let (alpha, beta) = (self.alpha, 1.0 - self.alpha);
        let (nt, dt) = (&mut self.num[..b], &mut self.den[..b]);
        // Element-wise first, then the sums with eight accumulators, so
        // that the loop vectorizes.
        for i in 0..b {
            let (sn, cs) = fast_sin_cos(om[i] * t);
            let (_, drift) = fast_sin_cos(om[i] * rate);
            let m = alpha / (1.0 - 2.0 * beta * drift + beta * beta).sqrt();
            let g = (pl[i] * pr[i]).sqrt();
            let q = xr[i] * cs - xi[i] * sn;
            let a = m - gn[i] * cs;
            nt[i] = a * (q - gn[i] * cs * g);
            dt[i] = g * a * a;
        }
        let (num, den) = (sum8(nt), sum8(dt));
        let d = num / den;
        if den > 0.0 && d.is_finite() {
            d.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acoustics::diffuse::{DiffuseTail, TailParams};
    use crate::acoustics::fractional_delay::{FractionalDelay, delay_signal};
    use crate::acoustics::signal::white_noise;
    use crate::clock::Time;
    use crate::localize::{Localizer, LocalizerConfig};

    const FS: u32 = 48_000;
    const SPACING_M: f64 = 0.3;
    const SPEED: f64 = 343.0;

    fn config() -> LocalizerConfig {
        LocalizerConfig {
            speed_of_sound_mps: Some(SPEED),
            mic_spacing_m: SPACING_M,
            direct_sound_distance: true,
            ..LocalizerConfig::default()
        }
    }

    /// The median direct fraction of the valid hops after the first 0.8 s
    /// (the diffuse tail's build-up).
    fn median_fraction(l: &[f32], r: &[f32]) -> f64 {
        let mut loc = Localizer::new(&config(), FS).unwrap();
        let x: Vec<f32> = l.iter().zip(r).flat_map(|(&a, &b)| [a, b]).collect();
        let mut v = Vec::new();
        loc.push_f32(&x, Time::ZERO, |e| {
            if e.valid && e.t.as_secs_f64() > 0.8 {
                v.push(e.direct_fraction);
            }
        });
        assert!(v.len() > 50, "only {} valid hops", v.len());
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    /// A source `itd` samples nearer the left microphone, and a diffuse
    /// field of `diffuse_energy` times its power (an independent source
    /// through the simulator's feedback delay network).
    fn scene(itd: f64, diffuse_energy: f64, seed: u64) -> (Vec<f32>, Vec<f32>) {
        let n = FS as usize * 2;
        let s = white_noise(seed, n, 0.1);
        let mut l = delay_signal(&s, 50.0 - itd / 2.0, 32);
        let mut r = delay_signal(&s, 50.0 + itd / 2.0, 32);
        if diffuse_energy > 0.0 {
            let mut tail = DiffuseTail::new(TailParams {
                sample_rate_hz: f64::from(FS),
                rt60_s: 0.6,
                mic_spacing_m: SPACING_M,
                speed_of_sound_mps: SPEED,
                pre_delay_s: 0.0,
                energy: diffuse_energy,
                seed,
                origin_m: [0.0, 0.0],
                reach_m: 1.0,
            })
            .unwrap();
            let other = white_noise(seed + 99, n, 0.1);
            let (mut dl, mut dr) = (vec![0.0; n], vec![0.0; n]);
            tail.process(
                &other,
                [[0.0, SPACING_M / 2.0], [0.0, -SPACING_M / 2.0]],
                &mut dl,
                &mut dr,
            );
            for i in 0..n.min(l.len()) {
                l[i] += dl[i];
                r[i] += dr[i];
            }
        }
        (l, r)
    }

    #[test]
    fn a_free_field_source_is_all_direct() {
        for (itd, seed) in [(0.0, 1), (12.0, 2), (-30.0, 3)] {
            let (l, r) = scene(itd, 0.0, seed);
            let d = median_fraction(&l, &r);
            assert!(d > 0.95, "itd {itd}: direct fraction {d:.3}");
        }
    }

    #[test]
    fn a_diffuse_field_beside_the_source_takes_its_share() {
        // Direct : diffuse = 1 : e, so D = 1/(1 + e).
        for (e, seed) in [(0.5, 4), (1.0, 5), (3.0, 6)] {
            let (l, r) = scene(10.0, e, seed);
            let d = median_fraction(&l, &r);
            let want = 1.0 / (1.0 + e);
            assert!(
                (d - want).abs() < 0.1,
                "diffuse energy {e}: direct fraction {d:.3}, want {want:.3}"
            );
        }
    }

    #[test]
    fn a_drifting_lag_is_still_direct_sound() {
        // The robot turning at about 1 rad/s: the lag drifts 0.4 samples
        // per 512-sample hop, rendered by the simulator's per-sample
        // fractional delay line.
        let n = FS as usize * 2;
        let s = white_noise(7, n, 0.1);
        let render = |itd_at: &dyn Fn(usize) -> f64| {
            let mut dl = FractionalDelay::new(100.0, 32);
            let mut dr = FractionalDelay::new(100.0, 32);
            let l: Vec<f32> = (0..n)
                .map(|i| dl.process(s[i], 50.0 - itd_at(i) / 2.0))
                .collect();
            let r: Vec<f32> = (0..n)
                .map(|i| dr.process(s[i], 50.0 + itd_at(i) / 2.0))
                .collect();
            (l, r)
        };
        let (l0, r0) = render(&|_| 10.0);
        let (l, r) = render(&|i| -37.0 + 0.4 / 512.0 * i as f64);
        let still = median_fraction(&l0, &r0);
        let turning = median_fraction(&l, &r);
        assert!(still > 0.95, "static: {still:.3}");
        // Without the drift in the model: 0.26.
        assert!(turning > 0.85, "drifting: {turning:.3}");
    }

    #[test]
    fn independent_noise_is_not_direct() {
        let n = FS as usize * 2;
        let l = white_noise(8, n, 0.1);
        let r = white_noise(9, n, 0.1);
        let mut loc = Localizer::new(&config(), FS).unwrap();
        let x: Vec<f32> = l.iter().zip(&r).flat_map(|(&a, &b)| [a, b]).collect();
        let mut v = Vec::new();
        loc.push_f32(&x, Time::ZERO, |e| v.push(e.direct_fraction));
        let mean = v[30..].iter().sum::<f64>() / (v.len() - 30) as f64;
        assert!(mean < 0.1, "mean direct fraction {mean:.3}");
    }

    #[test]
    fn spectra_without_power_or_with_nan_give_zero() {
        const OMEGA: [f32; 3] = [0.1, 0.2, 0.3];
        let mut d = DirectFraction::new(&OMEGA, 42.0, 0.1);
        let spectra = |x: &'static [f32; 3]| Spectra {
            omega: &OMEGA,
            cross_re: x,
            cross_im: &[0.0; 3],
            pow_l: x,
            pow_r: x,
        };
        assert_eq!(d.estimate(0.0, spectra(&[0.0; 3])), 0.0);
        assert_eq!(d.estimate(f64::NAN, spectra(&[1.0; 3])), 0.0);
        assert_eq!(d.estimate(0.0, spectra(&[f32::NAN; 3])), 0.0);
        let one = d.estimate(0.0, spectra(&[1.0; 3]));
        assert!((0.0..=1.0).contains(&one), "{one}");
    }
}
