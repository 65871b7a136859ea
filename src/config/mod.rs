//! The daemon's one configuration file: schema, loading and validation.
//!
//! Purpose: every tunable lives in one TOML file (`config/phonotaxis.toml` is
//! the documented default). Each module owns the struct of its own section
//! and its checks; this module composes them, parses the file and turns every
//! failure into an error that names the key and the line.
//!
//! Algorithm: parse with `toml` through `serde_path_to_error`, so a type error
//! or an unknown key reports its dotted path; then run [`Validate`] over every
//! section, collecting all range errors at once; finally look each failing key
//! up in the span-preserving TOML tree to report its line.
//!
//! Invariants:
//! - Every struct is `deny_unknown_fields`: a typo is an error, never ignored.
//! - A [`Config`] that [`Config::from_toml`] returned has passed validation:
//!   every number is finite and inside its documented range.
//! - Missing sections and keys take the documented defaults (Table I of the
//!   paper for the robot and the controller).

mod daemon;
mod load;
mod validate;

pub use daemon::{AudioConfig, ControlConfig, DaemonConfig, SampleFormat, SocketConfig};
pub(crate) use load::{ConfigError, read_regular_file};
pub(crate) use load::{parse_as, read_as};
pub(crate) use validate::{FieldError, Validate, Validator, join_field_errors};

use serde::{Deserialize, Serialize};

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Physical robot: mass, inertia, wheel geometry, infrared sensors.
    pub robot: crate::controller::RobotConfig,
    /// Reference-model gains, limits and sound fading.
    pub controller: crate::controller::ControllerConfig,
    /// Microphones and the sound localization.
    pub localizer: crate::localize::LocalizerConfig,
    /// The pilot's improvements over the paper's controller (all on by
    /// default; `config/paper.toml` switches them off).
    pub pilot: crate::pilot::PilotConfig,
    /// The safety governor after the pilot (on by default).
    pub safety: crate::safety::SafetyConfig,
    /// The occupancy grid the governor reads (on by default).
    pub map: crate::map::MapConfig,
    /// CAN interface, identifiers and timeouts.
    pub can: crate::protocol::can::CanConfig,
    /// ALSA capture.
    pub audio: AudioConfig,
    /// The fixed-rate control thread and the sensor timeouts.
    pub control: ControlConfig,
    /// The control socket.
    pub socket: SocketConfig,
    /// Start-up behaviour.
    pub daemon: DaemonConfig,
    /// Recording and the live view.
    pub telemetry: crate::record::TelemetryConfig,
}

impl Validate for Config {
    fn validate(&self, v: &mut Validator) {
        v.section("robot", |v| self.robot.validate(v));
        v.section("controller", |v| self.controller.validate(v));
        v.section("localizer", |v| self.localizer.validate(v));
        v.section("pilot", |v| self.pilot.validate(v));
        v.section("safety", |v| self.safety.validate(v));
        v.section("map", |v| self.map.validate(v));
        v.section("can", |v| self.can.validate(v));
        v.section("audio", |v| self.audio.validate(v));
        v.section("control", |v| self.control.validate(v));
        v.section("socket", |v| self.socket.validate(v));
        v.section("daemon", |v| self.daemon.validate(v));
        v.section("telemetry", |v| self.telemetry.validate(v));
        // Across sections: the infrared node reports one reading per
        // configured sensor, in the order of the robot's sensor list.
        if usize::from(self.can.ir_sensor_count) != self.robot.ir_sensors.len() {
            v.error(
                "can.ir_sensor_count",
                format!(
                    "must equal the number of [[robot.ir_sensors]] ({}), got {}",
                    self.robot.ir_sensors.len(),
                    self.can.ir_sensor_count
                ),
            );
        }
    }
}

impl Config {
    /// What a valid configuration still leaves to the installer's judgement,
    /// one sentence each (printed by `check-config`, logged at start).
    pub fn advisories(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if let Some(w) =
            crate::pilot::scan::blind_wedge_deg(&self.robot.ir_sensors, &self.pilot.scan)
        {
            notes.push(format!(
                "no infrared beam ever looks within ±{w:.1}° of the heading (the nearest \
                 forward beam less [pilot.scan]'s weave): a post or a bar end narrower than \
                 that wedge straight ahead is not seen before it touches the body; a sensor \
                 looking ahead, or amplitude_deg beyond the nearest beam's angle, closes it"
            ));
        }
        notes
    }

    /// Parses and validates a TOML document. `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Config, ConfigError> {
        load::parse(text, origin)
    }

    /// Reads, parses and validates a file.
    pub fn from_file(path: &std::path::Path) -> Result<Config, ConfigError> {
        load::read(path)
    }

    /// The shipped configuration (config/phonotaxis.toml), which is the
    /// built-in default: every `[pilot]` improvement and the safety
    /// governor on. `run`, `simulate` and `sim-node` use it when no file is
    /// given, and every key a file omits takes its value from it.
    pub fn shipped() -> Config {
        Config::default()
    }

    #[cfg(test)]
    /// The paper's controller exactly as published: every `[pilot]`
    /// improvement off and no safety governor.
    pub(crate) fn paper() -> Config {
        Config {
            pilot: crate::pilot::PilotConfig::paper(),
            safety: crate::safety::SafetyConfig::off(),
            map: crate::map::MapConfig::off(),
            localizer: crate::localize::LocalizerConfig {
                direct_sound_distance: false,
                ..crate::localize::LocalizerConfig::default()
            },
            ..Config::default()
        }
    }

    /// The validation errors of this value (empty when valid). Used to check
    /// a tuning change before it is applied.
    pub(crate) fn check(&self) -> Vec<FieldError> {
        let mut v = Validator::default();
        self.validate(&mut v);
        v.into_errors()
    }
}

/// The documented default configuration shipped with the crate.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../config/phonotaxis.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_default_file_parses_validates_and_matches_defaults() {
        let c = Config::from_toml(DEFAULT_CONFIG_TOML, "config/phonotaxis.toml").unwrap();
        // The file documents the built-in defaults: they must not drift
        // apart.
        assert_eq!(c, Config::shipped());
        assert_eq!(c, Config::default());
        assert!(Config::default().check().is_empty());
        assert!(c.safety.enabled && c.pilot.any_enabled());
    }

    #[test]
    fn a_partial_file_never_falls_back_to_the_paper_controller() {
        // The trap this closes: a file holding only the robot's CAN wiring,
        // or one pilot sub-table without its switch, used to get the
        // paper's pilot (every improvement off), which drives into the
        // speaker.
        for text in [
            "",
            "[can]\ninterface = \"can1\"\n",
            "[pilot.memory]\nduration_s = 5.0\n",
            "[pilot]\n[pilot.steer]\n",
        ] {
            let c = Config::from_toml(text, "t.toml").unwrap();
            let p = &c.pilot;
            assert!(
                p.all_enabled() && c.safety.enabled,
                "{text:?} fell back to something less than the shipped pilot: {p:?}"
            );
        }
    }

    #[test]
    fn the_paper_file_is_the_paper_without_governor() {
        let text = include_str!("../../config/paper.toml");
        let c = Config::from_toml(text, "config/paper.toml").unwrap();
        assert_eq!(c, Config::paper());
        assert!(!c.safety.enabled && !c.pilot.any_enabled());
    }

    #[test]
    fn a_bad_safety_value_in_the_file_is_named_with_its_line() {
        let e = Config::from_toml("[safety]\nmargin_m = 0.9\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("safety.margin_m") && e.contains("t.toml:2"),
            "{e}"
        );
        assert!(e.contains("[0, 0.5]"), "{e}");
        let e = Config::from_toml("[safety]\ndecel_mps2 = nan\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("safety.decel_mps2") && e.contains("NaN"), "{e}");
    }

    #[test]
    fn empty_file_gives_defaults() {
        assert_eq!(Config::from_toml("", "empty").unwrap(), Config::default());
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let e = Config::from_toml("[daemon]\nautostart = false\nautostrat = true\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("autostrat"), "{e}");
        assert!(e.contains("t.toml:3"), "{e}");
    }

    #[test]
    fn wrong_type_is_named_with_its_path() {
        let e = Config::from_toml("[control]\nrate_hz = \"fast\"\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("control.rate_hz"), "{e}");
        assert!(e.contains("t.toml:2"), "{e}");
    }

    #[test]
    fn out_of_range_value_is_named_with_its_line() {
        let e = Config::from_toml("\n[control]\nrate_hz = 0.0\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("control.rate_hz"), "{e}");
        assert!(e.contains("t.toml:3"), "{e}");
    }

    #[test]
    fn infrared_counts_must_agree_between_sections() {
        let e = Config::from_toml("[can]\nir_sensor_count = 3\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("can.ir_sensor_count") && e.contains("t.toml:2"),
            "{e}"
        );
    }

    #[test]
    fn syntax_error_has_a_line() {
        let e = Config::from_toml("[control\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml:1"), "{e}");
    }
}
