//! Sound level and the distance estimate of the paper's eq. 8.
//!
//! Algorithm: the level of a channel over one analysis frame is
//! `10·log10(mean(x²))` in dB re full scale, for samples normalised to
//! ±1.0 (a full-scale square wave is 0 dB, a full-scale sine −3.01 dB); the
//! hop's level is the mean of the two channels' levels in dB, the paper's
//! choice ("the average of the sound levels of two microphones"). Eq. 8,
//! `l_d = 20·log10(r_d / r_s)`, with the level falling 20 dB per decade of
//! distance (free field), gives the distance from a calibration pair
//! (`L_ref` measured at `r_ref`): `r_d = r_ref·10^((L_ref − L)/20)`.
//!
//! Invariants: levels are finite (silence is floored at −200 dB) and so are
//! distances. In a room the level falls more slowly than 1/r beyond the
//! critical distance, so the estimate is biased towards the reference
//! distance there; calibrate at the distance the robot should keep.

/// The floor of every level, dB: the level of digital silence.
pub(crate) const LEVEL_FLOOR_DB: f64 = -200.0;

/// `10·log10(energy / n)`, floored at [`LEVEL_FLOOR_DB`].
pub(crate) fn level_db(energy: f64, n: usize) -> f64 {
    if n == 0 || energy.is_nan() || energy <= 0.0 {
        return LEVEL_FLOOR_DB;
    }
    (10.0 * (energy / n as f64).log10()).clamp(LEVEL_FLOOR_DB, 400.0)
}

/// The paper's level: the mean of the two channels' levels in dB.
pub(crate) fn mean_level_db(energy_left: f64, energy_right: f64, n: usize) -> f64 {
    0.5 * (level_db(energy_left, n) + level_db(energy_right, n))
}

/// The smallest direct fraction [`direct_level_db`] credits: the level is
/// lowered by at most 20 dB, the distance raised at most tenfold.
pub(crate) const MIN_DIRECT_FRACTION: f64 = 0.01;

/// The level of the direct sound, dB, from the total `level_db` and the
/// direct fraction of the power: `level_db + 10·log10(fraction)`, the
/// fraction floored at [`MIN_DIRECT_FRACTION`] (NaN counts as the floor);
/// exactly `level_db` for a fraction of 1.
pub(crate) fn direct_level_db(level_db: f64, fraction: f64) -> f64 {
    if fraction >= 1.0 {
        level_db
    } else {
        level_db + 10.0 * fraction.max(MIN_DIRECT_FRACTION).log10()
    }
}

/// Eq. 8 solved for `r_d`: `r_ref·10^((L_ref − L)/20)`, metres.
pub(crate) fn distance_m(level_db: f64, reference_level_db: f64, reference_distance_m: f64) -> f64 {
    reference_distance_m * 10f64.powf((reference_level_db - level_db) / 20.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_of_known_signals() {
        // Full-scale square wave: 0 dB; half amplitude: −6.02 dB.
        assert!(level_db(1000.0, 1000).abs() < 1e-12);
        assert!((level_db(250.0, 1000) + 6.0206).abs() < 1e-3);
        assert_eq!(level_db(0.0, 10), LEVEL_FLOOR_DB);
        assert_eq!(level_db(f64::NAN, 10), LEVEL_FLOOR_DB);
        assert!((mean_level_db(1000.0, 10.0, 1000) + 10.0).abs() < 1e-9);
    }

    #[test]
    fn distance_doubles_when_the_level_drops_six_db() {
        assert!((distance_m(-30.0, -30.0, 1.5) - 1.5).abs() < 1e-12);
        let d = distance_m(-30.0 - 20.0 * 2f64.log10(), -30.0, 1.0);
        assert!((d - 2.0).abs() < 1e-12);
        assert!(distance_m(LEVEL_FLOOR_DB, 20.0, 100.0).is_finite());
    }

    #[test]
    fn the_direct_level_is_the_total_less_the_diffuse_share() {
        assert_eq!(direct_level_db(-30.0, 1.0), -30.0);
        assert!((direct_level_db(-30.0, 0.5) + 33.0103).abs() < 1e-3);
        // Floored at 1 %: -20 dB at most, also for 0 and NaN.
        assert_eq!(direct_level_db(-30.0, 0.0), -50.0);
        assert_eq!(direct_level_db(-30.0, f64::NAN), -50.0);
        // A quarter of the power direct: the distance doubles.
        let d = distance_m(direct_level_db(-30.0, 0.25), -30.0, 1.0);
        assert!((d - 2.0).abs() < 1e-12);
    }
}
