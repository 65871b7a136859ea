//! Which hops may steer the robot: the noise floor and the interaural
//! coherence gate (cue selection after Faller and Merimaa, the paper's ref. 2).
//!
//! Algorithm: Faller and Merimaa keep a binaural cue only at the instants
//! when the interaural coherence (the maximum of the normalised
//! cross-correlation) is high, because only then does one direct sound
//! dominate both ears; reflections, diffuse reverberation, independent noise
//! and concurrent sources all lower it. Here the coherence is measured per
//! hop in the estimated direction (see [`super::gcc_phat`] and
//! [`super::ncc`]), and a hop is valid only when
//! 1. its samples were all finite and in range,
//! 2. its level is at or above the noise floor,
//! 3. it has not faded: its energy is within `max_fade_db` of the recursive
//!    average of the frame energies (with the spectra's averaging factor).
//!    At the default 3 dB this means that the frames of the past contribute
//!    at most half of the averaged power the estimate rests on, so an
//!    estimate that mostly remembers a sound that stopped (the silence after
//!    a burst) does not steer,
//! 4. its coherence is at or above both `min_coherence` and
//!    `coherence_sigmas` times its chance level, and
//! 5. the correlation peak lies inside the searched lags (a maximum on the
//!    edge means the true one is outside the geometry, i.e. no direction).
//!
//! The chance level is what independent noise at the two microphones
//! yields: the coherence estimate of two independent signals has a standard
//! deviation of about `1/sqrt(D)`, `D` being the number of independent
//! values it averages — the band's FFT bins over the Hann window's noise
//! bandwidth (1.5 bins) for GCC-PHAT, the frame's samples for NCC — times
//! the effective number of independent frames in the recursive average. For
//! an average of factor `α'` per independent frame (a Hann frame every half
//! frame, a rectangular NCC frame every frame), `k` frames after a reset it
//! is `(1 − β^k)²·(1 − β²) / (α'²·(1 − β^{2k}))`, `β = 1 − α'`: one frame at
//! first, `(2 − α')/α'` in the steady state. A threshold in multiples of it
//! keeps the gate's false-alarm rate on noise the same for every band,
//! frame and averaging setting and right from the start, while still letting
//! through the weak but significant coherence of a source at 0 dB SNR in a
//! reverberant room, where Faller and Merimaa's absolute thresholds near 1
//! would reject everything. At the default 5 sigmas (the coherence is the
//! maximum over about 90 lags) independent noise passes in fewer than one
//! hop in ten thousand (`tests/it/localize_gate.rs`).
//!
//! Invariants: the first failing rule, in that order, is the reason given;
//! NaN levels or coherences fail their rule.

/// Why an estimate must not steer the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InvalidReason {
    /// Non-finite or absurdly large samples (|x| > 1e6) are in the frame.
    NonFinite,
    /// The level is below the noise floor: no sound.
    Silent,
    /// The level fell more than `max_fade_db` below its recent average: the
    /// sound the averaged estimate describes has stopped.
    Faded,
    /// The interaural coherence is below its threshold: no single direction.
    Incoherent,
    /// The correlation maximum lies on the edge of the searched lags.
    NoPeak,
}

impl InvalidReason {
    /// The variant's name, as `Debug` writes it (recordings store it).
    pub(crate) fn variant_name(self) -> &'static str {
        match self {
            InvalidReason::NonFinite => "NonFinite",
            InvalidReason::Silent => "Silent",
            InvalidReason::Faded => "Faded",
            InvalidReason::Incoherent => "Incoherent",
            InvalidReason::NoPeak => "NoPeak",
        }
    }

    /// A short lower-case name (as in the JSON output).
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            InvalidReason::NonFinite => "non_finite",
            InvalidReason::Silent => "silent",
            InvalidReason::Faded => "faded",
            InvalidReason::Incoherent => "incoherent",
            InvalidReason::NoPeak => "no_peak",
        }
    }
}

/// The effective number of independent frames in a recursive average of
/// factor `alpha ∈ (0, 1]` per independent frame, `frames` of them after a
/// reset (at least 1).
pub(crate) fn effective_frames(alpha: f64, frames: f64) -> f64 {
    let alpha = alpha.clamp(1e-9, 1.0);
    let beta = 1.0 - alpha;
    let steady = (2.0 - alpha) / alpha;
    if beta <= 0.0 {
        return 1.0;
    }
    let k = frames.max(1.0);
    let bk = beta.powf(k);
    let m = (1.0 - bk).powi(2) * (1.0 - beta * beta) / (alpha * alpha * (1.0 - bk * bk));
    if m.is_finite() {
        m.clamp(1.0, steady)
    } else {
        steady
    }
}

/// The standard deviation of the coherence estimate for independent noise:
/// `1/sqrt(values · frames)`.
pub(crate) fn chance_coherence(values_per_frame: f64, effective_frames: f64) -> f64 {
    1.0 / (values_per_frame.max(1.0) * effective_frames.max(1.0)).sqrt()
}

/// The gate's thresholds and what it needs to know about the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gate {
    /// Levels below this are silent, dB re full scale.
    pub noise_floor_db: f64,
    /// A hop whose energy is more than this below the average is faded, dB.
    pub max_fade_db: f64,
    /// Absolute coherence threshold.
    pub min_coherence: f64,
    /// Coherence threshold in multiples of the chance level.
    pub coherence_sigmas: f64,
    /// Independent values per frame of the coherence estimate.
    pub values_per_frame: f64,
    /// Averaging factor per independent frame.
    pub alpha_independent: f64,
    /// Independent frames per hop (`hop / frame spacing`, at most 1).
    pub independent_per_hop: f64,
}

impl Gate {
    /// The coherence threshold `hops` hops after a reset.
    pub(crate) fn coherence_threshold(&self, hops: u64) -> f64 {
        let frames = effective_frames(
            self.alpha_independent,
            hops as f64 * self.independent_per_hop,
        );
        self.min_coherence
            .max(self.coherence_sigmas * chance_coherence(self.values_per_frame, frames))
    }

    /// The coherence threshold for an average of `hop_frames` effective
    /// hop-spaced frames (onset weighting counts them itself).
    pub(crate) fn coherence_threshold_for_frames(&self, hop_frames: f64) -> f64 {
        let frames = (hop_frames * self.independent_per_hop).max(1.0);
        self.min_coherence
            .max(self.coherence_sigmas * chance_coherence(self.values_per_frame, frames))
    }

    /// The reason a hop is invalid, or `None` when it is valid. `fade_db` is
    /// the hop's energy over the average energy, in dB (≤ 0 when fading).
    pub(crate) fn judge(
        &self,
        samples_ok: bool,
        level_db: f64,
        fade_db: f64,
        coherence: f64,
        coherence_threshold: f64,
        peak_interior: bool,
    ) -> Option<InvalidReason> {
        if !samples_ok {
            Some(InvalidReason::NonFinite)
        } else if level_db.is_nan() || level_db < self.noise_floor_db {
            Some(InvalidReason::Silent)
        } else if fade_db.is_nan() || fade_db < -self.max_fade_db {
            Some(InvalidReason::Faded)
        } else if coherence.is_nan() || coherence < coherence_threshold {
            Some(InvalidReason::Incoherent)
        } else if !peak_interior {
            Some(InvalidReason::NoPeak)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate() -> Gate {
        Gate {
            noise_floor_db: -60.0,
            max_fade_db: 6.0,
            min_coherence: 0.3,
            coherence_sigmas: 5.0,
            values_per_frame: 100.0,
            alpha_independent: 0.1,
            independent_per_hop: 1.0,
        }
    }

    #[test]
    fn the_variant_name_is_what_debug_writes() {
        use InvalidReason::*;
        for r in [NonFinite, Silent, Faded, Incoherent, NoPeak] {
            assert_eq!(r.variant_name(), format!("{r:?}"));
        }
    }

    #[test]
    fn rules_apply_in_order() {
        let g = gate();
        let t = 0.3;
        assert_eq!(g.judge(true, -20.0, 0.0, 0.9, t, true), None);
        assert_eq!(
            g.judge(false, -20.0, 0.0, 0.9, t, true),
            Some(InvalidReason::NonFinite)
        );
        assert_eq!(
            g.judge(true, -61.0, -9.0, 0.1, t, false),
            Some(InvalidReason::Silent)
        );
        assert_eq!(
            g.judge(true, f64::NAN, 0.0, 0.9, t, true),
            Some(InvalidReason::Silent)
        );
        assert_eq!(
            g.judge(true, -20.0, -6.5, 0.1, t, false),
            Some(InvalidReason::Faded)
        );
        assert_eq!(
            g.judge(true, -20.0, -5.0, 0.29, t, false),
            Some(InvalidReason::Incoherent)
        );
        assert_eq!(
            g.judge(true, -20.0, 0.0, f64::NAN, t, true),
            Some(InvalidReason::Incoherent)
        );
        assert_eq!(
            g.judge(true, -20.0, 3.0, 0.5, t, false),
            Some(InvalidReason::NoPeak)
        );
        assert_eq!(InvalidReason::NoPeak.as_str(), "no_peak");
    }

    #[test]
    fn effective_frames_grow_from_one_to_the_steady_state() {
        assert!((effective_frames(0.1, 1.0) - 1.0).abs() < 1e-9);
        assert!((effective_frames(0.1, 1e6) - 19.0).abs() < 1e-6);
        let mut last = 0.0;
        for k in 1..200 {
            let m = effective_frames(0.1, f64::from(k));
            assert!(m > last);
            last = m;
        }
        // No averaging: always one frame.
        assert_eq!(effective_frames(1.0, 50.0), 1.0);
        assert!((chance_coherence(100.0, 1.0) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn threshold_starts_high_and_settles() {
        let g = Gate {
            min_coherence: 0.0,
            ..gate()
        };
        let first = g.coherence_threshold(1);
        let later = g.coherence_threshold(1000);
        assert!((first - 0.5).abs() < 1e-9, "{first}");
        assert!((later - 5.0 / 1900f64.sqrt()).abs() < 1e-9, "{later}");
    }
}
