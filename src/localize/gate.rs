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
//! 3. its coherence is at or above `min_coherence`, and
//! 4. the correlation peak lies inside the searched lags (a maximum on the
//!    edge means the true one is outside the geometry, i.e. no direction).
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
    /// The interaural coherence is below its threshold: no single direction.
    Incoherent,
    /// The correlation maximum lies on the edge of the searched lags.
    NoPeak,
}

impl InvalidReason {
    /// A short lower-case name (as in the JSON output).
    pub fn as_str(self) -> &'static str {
        match self {
            InvalidReason::NonFinite => "non_finite",
            InvalidReason::Silent => "silent",
            InvalidReason::Incoherent => "incoherent",
            InvalidReason::NoPeak => "no_peak",
        }
    }
}

/// The thresholds of the gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Levels below this are silent, dB re full scale.
    pub noise_floor_db: f64,
    /// Coherences below this are incoherent.
    pub min_coherence: f64,
}

impl Gate {
    /// The reason a hop is invalid, or `None` when it is valid.
    pub fn judge(
        &self,
        samples_ok: bool,
        level_db: f64,
        coherence: f64,
        peak_interior: bool,
    ) -> Option<InvalidReason> {
        if !samples_ok {
            Some(InvalidReason::NonFinite)
        } else if level_db.is_nan() || level_db < self.noise_floor_db {
            Some(InvalidReason::Silent)
        } else if coherence.is_nan() || coherence < self.min_coherence {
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

    #[test]
    fn rules_apply_in_order() {
        let g = Gate {
            noise_floor_db: -60.0,
            min_coherence: 0.3,
        };
        assert_eq!(g.judge(true, -20.0, 0.9, true), None);
        assert_eq!(
            g.judge(false, -20.0, 0.9, true),
            Some(InvalidReason::NonFinite)
        );
        assert_eq!(
            g.judge(true, -61.0, 0.1, false),
            Some(InvalidReason::Silent)
        );
        assert_eq!(
            g.judge(true, f64::NAN, 0.9, true),
            Some(InvalidReason::Silent)
        );
        assert_eq!(
            g.judge(true, -20.0, 0.29, false),
            Some(InvalidReason::Incoherent)
        );
        assert_eq!(
            g.judge(true, -20.0, f64::NAN, true),
            Some(InvalidReason::Incoherent)
        );
        assert_eq!(
            g.judge(true, -20.0, 0.5, false),
            Some(InvalidReason::NoPeak)
        );
        assert_eq!(InvalidReason::NoPeak.as_str(), "no_peak");
    }
}
