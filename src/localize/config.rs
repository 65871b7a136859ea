//! `[localizer]`: the microphone pair and every tunable of the localizer.
//!
//! Invariants: after [`Validate`] passes, every number is finite and inside
//! its documented range; the checks that need the sample rate (band edges
//! below Nyquist, lag range inside the frame) are made by
//! [`super::Localizer::new`].

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// How the interaural time difference is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Band-limited generalized cross-correlation with phase transform.
    #[default]
    GccPhat,
    /// The paper's normalized cross-correlation (eqs. 6–7), time domain.
    Ncc,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "gcc-phat" => Ok(Method::GccPhat),
            "ncc" => Ok(Method::Ncc),
            other => Err(format!(
                "unknown method {other:?} (expected gcc-phat or ncc)"
            )),
        }
    }
}

/// `[localizer]`: microphones and the sound localization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalizerConfig {
    /// ITD estimator.
    pub method: Method,
    /// Distance between the microphones `d_m`, metres (Table I: 0.3).
    pub mic_spacing_m: f64,
    /// Air temperature, °C; gives `v_s = 331.3·sqrt(1 + T/273.15)`.
    pub air_temperature_c: f64,
    /// Speed of sound `v_s`, m/s; overrides the temperature when set.
    pub speed_of_sound_mps: Option<f64>,
    /// Analysis frame, samples per channel.
    pub frame_samples: u32,
    /// Hop between analyses, samples; one estimate per hop.
    pub hop_samples: u32,
    /// Lower edge of the GCC-PHAT band, Hz.
    pub band_low_hz: f64,
    /// Upper edge of the GCC-PHAT band, Hz; lowered to 0.45·f_s when the
    /// sample rate is too low for it.
    pub band_high_hz: f64,
    /// Lags searched beyond the geometric limit `d_m / v_s`, samples.
    pub lag_margin_samples: u32,
    /// Time constant of the recursive averaging of the cross-spectrum
    /// (GCC-PHAT) or of the correlation sums (NCC), seconds; 0: none.
    pub averaging_s: f64,
    /// Minimum-phase (cepstral) equalization of each channel before
    /// GCC-PHAT: removes the echo of a reflecting floor near the
    /// microphones.
    pub minimum_phase_equalization: bool,
    /// Onset weighting of the GCC-PHAT cross spectrum (precedence): each
    /// bin's averaged cross spectrum takes the share of its power that is
    /// new in each frame, so onsets count and reverberant tails do not.
    /// Off by default (see docs/benchmarks/localize.md).
    pub onset_weighting: bool,
    /// Eq. 8 from the level of the direct sound alone (GCC-PHAT only): the
    /// level less the share of the power that the interaural coherence
    /// says is diffuse reverberation or noise ([`super::direct`]). On by
    /// default; off is the paper's eq. 8. `reference_level_db` is then the
    /// direct sound's level at `reference_distance_m` (`direct_level_db`
    /// in `ctl status`).
    pub direct_sound_distance: bool,
    /// Hops whose level is below this are `Silent`, dB re full scale.
    pub noise_floor_db: f64,
    /// Hops whose energy is more than this below the recent average are
    /// `Faded` (the sound stopped), dB.
    pub max_fade_db: f64,
    /// Hops whose interaural coherence is below this are `Incoherent`.
    pub min_coherence: f64,
    /// Hops whose interaural coherence is below this many times its chance
    /// level (the standard deviation it has for independent noise at the
    /// two microphones, given the band and the averaging) are `Incoherent`.
    pub coherence_sigmas: f64,
    /// Time constant of the exponential smoothing of valid bearings, s;
    /// 0: none.
    pub bearing_smoothing_s: f64,
    /// Time constant of the exponential smoothing of the level, s; 0: none.
    pub level_smoothing_s: f64,
    /// Distance at which `reference_level_db` was measured, metres.
    pub reference_distance_m: f64,
    /// Level measured at `reference_distance_m`, dB re full scale. Without
    /// it no distance is estimated.
    pub reference_level_db: Option<f64>,
}

impl Default for LocalizerConfig {
    fn default() -> Self {
        LocalizerConfig {
            method: Method::GccPhat,
            mic_spacing_m: 0.30,
            air_temperature_c: 20.0,
            speed_of_sound_mps: None,
            frame_samples: 1024,
            hop_samples: 512,
            band_low_hz: 200.0,
            band_high_hz: 20_000.0,
            lag_margin_samples: 3,
            averaging_s: 0.1,
            minimum_phase_equalization: true,
            onset_weighting: false,
            direct_sound_distance: true,
            noise_floor_db: -70.0,
            max_fade_db: 3.0,
            min_coherence: 0.05,
            coherence_sigmas: 5.0,
            bearing_smoothing_s: 0.0,
            level_smoothing_s: 0.0,
            reference_distance_m: 1.0,
            reference_level_db: None,
        }
    }
}

impl LocalizerConfig {
    /// The speed of sound in use, m/s.
    pub(crate) fn speed_of_sound(&self) -> f64 {
        self.speed_of_sound_mps.unwrap_or_else(|| {
            crate::acoustics::geometry::speed_of_sound_mps(self.air_temperature_c)
        })
    }
}

impl Validate for LocalizerConfig {
    fn validate(&self, v: &mut Validator) {
        v.range("mic_spacing_m", self.mic_spacing_m, 0.01, 10.0);
        v.range("air_temperature_c", self.air_temperature_c, -50.0, 70.0);
        if let Some(c) = self.speed_of_sound_mps {
            v.range("speed_of_sound_mps", c, 200.0, 500.0);
        }
        v.int_range("frame_samples", self.frame_samples.into(), 64, 65_536);
        v.int_range(
            "hop_samples",
            self.hop_samples.into(),
            1,
            self.frame_samples.into(),
        );
        v.range("band_low_hz", self.band_low_hz, 0.0, 1e6);
        v.range("band_high_hz", self.band_high_hz, 1.0, 1e6);
        v.check(
            self.band_high_hz > self.band_low_hz,
            "band_high_hz",
            "must be above band_low_hz",
        );
        v.int_range("lag_margin_samples", self.lag_margin_samples.into(), 1, 256);
        v.range("averaging_s", self.averaging_s, 0.0, 60.0);
        v.range("noise_floor_db", self.noise_floor_db, -200.0, 0.0);
        v.range("max_fade_db", self.max_fade_db, 0.0, 200.0);
        v.range("min_coherence", self.min_coherence, 0.0, 1.0);
        v.range("coherence_sigmas", self.coherence_sigmas, 0.0, 100.0);
        v.range("bearing_smoothing_s", self.bearing_smoothing_s, 0.0, 60.0);
        v.range("level_smoothing_s", self.level_smoothing_s, 0.0, 60.0);
        v.range(
            "reference_distance_m",
            self.reference_distance_m,
            0.01,
            100.0,
        );
        if let Some(l) = self.reference_level_db {
            v.range("reference_level_db", l, -200.0, 20.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        let mut v = Validator::default();
        LocalizerConfig::default().validate(&mut v);
        assert!(v.into_errors().is_empty());
        let bad = LocalizerConfig {
            mic_spacing_m: f64::NAN,
            hop_samples: 2048,
            band_low_hz: 25_000.0,
            min_coherence: 1.5,
            speed_of_sound_mps: Some(0.0),
            ..LocalizerConfig::default()
        };
        let mut v = Validator::default();
        bad.validate(&mut v);
        let keys: Vec<String> = v.into_errors().into_iter().map(|e| e.key).collect();
        for k in [
            "mic_spacing_m",
            "hop_samples",
            "band_high_hz",
            "min_coherence",
            "speed_of_sound_mps",
        ] {
            assert!(keys.iter().any(|x| x == k), "{k} missing in {keys:?}");
        }
    }

    #[test]
    fn speed_of_sound_from_temperature_or_override() {
        let c = LocalizerConfig::default();
        assert!((c.speed_of_sound() - 343.2).abs() < 0.1);
        let c = LocalizerConfig {
            speed_of_sound_mps: Some(340.0),
            ..c
        };
        assert_eq!(c.speed_of_sound(), 340.0);
    }

    #[test]
    fn method_names_parse_in_toml_and_on_the_command_line() {
        let c: LocalizerConfig = toml::from_str("method = \"ncc\"").unwrap();
        assert_eq!(c.method, Method::Ncc);
        assert_eq!("gcc-phat".parse::<Method>(), Ok(Method::GccPhat));
        assert!("music".parse::<Method>().is_err());
        assert!(toml::from_str::<LocalizerConfig>("methd = \"ncc\"").is_err());
    }
}
