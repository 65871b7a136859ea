//! `[safety]`: the governor's switch and its physical parameters, with the
//! validation that owns their bounds.
//!
//! Every number is a property of the robot and its drives, not of a test
//! layout: the deceleration the drives achieve, the clearance to keep, and
//! the delays between an obstacle being measured and the wheels acting on a
//! setpoint. The defaults and what they rest on are documented field by
//! field (and in docs/controller.md, "The safety governor").
//!
//! Invariants: after [`Validate`] passes every number is finite and within
//! the bounds below; `ctl set safety.*` goes through the same checks.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// Bounds of `decel_mps2`, m/s².
pub(crate) const DECEL_BOUNDS_MPS2: (f64, f64) = (0.05, 5.0);
/// Bounds of `margin_m`, m.
pub(crate) const MARGIN_BOUNDS_M: (f64, f64) = (0.0, 0.5);
/// Bounds of `sensor_delay_s` and `driver_latency_s`, s.
pub(crate) const DELAY_BOUNDS_S: (f64, f64) = (0.0, 0.5);

/// `[safety]`: the safety governor after the pilot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Switch. On by default; `simulate --pilot paper` turns it off so the
    /// paper's controller runs exactly as published.
    pub enabled: bool,
    /// Deceleration the stopping model assumes, m/s². Default 0.3 =
    /// `[controller] stop_decel_radps2` (10 rad/s²) × `wheel_radius_m`
    /// (0.03 m): the stop ramp the drives are already asked to follow, well
    /// inside what the Table I motors deliver (they stall at several m/s²).
    pub decel_mps2: f64,
    /// Clearance kept between the body's edge and anything seen, m.
    pub margin_m: f64,
    /// Delay from an infrared measurement to its arrival at the control
    /// core, added to each reading's measured age, s (the sensor's own
    /// conversion time; 10 ms for the 50 Hz node).
    pub sensor_delay_s: f64,
    /// Delay from a setpoint leaving the control core to the wheels
    /// following it: CAN transport plus the drivers' PI response, s
    /// (20 ms: the simulated drivers' speed loop settles a step in about
    /// 15 ms).
    pub driver_latency_s: f64,
    /// Also hold the remembered obstacle points (`[pilot.memory]`'s
    /// durations and spacing) so what left the beams still counts: the
    /// unseen strip ahead. Recorded even when `[pilot.memory]` is off.
    pub use_memory: bool,
    /// Let the robot back up blind. Off (the default): on a robot none of
    /// whose beams looks backwards, a backward setpoint counts the map's
    /// unknown cells behind it as obstacles, so it backs up only into space
    /// a beam has seen free or its own body has covered (without `[map]`,
    /// not at all), because it cannot stop for what it never saw; it can
    /// still turn on the spot. A robot with a beam pointing backwards
    /// (|direction| > 90°) reverses under the stopping model whatever this
    /// says.
    pub blind_reverse: bool,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            enabled: true,
            decel_mps2: 0.3,
            margin_m: 0.05,
            sensor_delay_s: 0.01,
            driver_latency_s: 0.02,
            use_memory: true,
            blind_reverse: false,
        }
    }
}

impl SafetyConfig {
    #[cfg(test)]
    /// The governor off (the paper's controller as published).
    pub(crate) fn off() -> SafetyConfig {
        SafetyConfig {
            enabled: false,
            ..SafetyConfig::default()
        }
    }
}

impl Validate for SafetyConfig {
    fn validate(&self, v: &mut Validator) {
        let (lo, hi) = DECEL_BOUNDS_MPS2;
        v.range("decel_mps2", self.decel_mps2, lo, hi);
        let (lo, hi) = MARGIN_BOUNDS_M;
        v.range("margin_m", self.margin_m, lo, hi);
        let (lo, hi) = DELAY_BOUNDS_S;
        v.range("sensor_delay_s", self.sensor_delay_s, lo, hi);
        v.range("driver_latency_s", self.driver_latency_s, lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(c: &SafetyConfig) -> Vec<String> {
        let mut v = Validator::default();
        v.section("safety", |v| c.validate(v));
        v.into_errors().iter().map(ToString::to_string).collect()
    }

    #[test]
    fn defaults_are_valid_and_on() {
        let c = SafetyConfig::default();
        assert!(c.enabled);
        assert!(errors(&c).is_empty());
        assert!(!SafetyConfig::off().enabled);
    }

    #[test]
    fn out_of_range_and_non_finite_values_are_named() {
        let c = SafetyConfig {
            decel_mps2: f64::NAN,
            margin_m: -0.1,
            sensor_delay_s: f64::INFINITY,
            driver_latency_s: 2.0,
            ..SafetyConfig::default()
        };
        let e = errors(&c);
        assert_eq!(e.len(), 4, "{e:?}");
        assert!(e[0].starts_with("safety.decel_mps2") && e[0].contains("NaN"));
        assert!(e[1].starts_with("safety.margin_m") && e[1].contains("-0.1"));
        assert!(e[2].starts_with("safety.sensor_delay_s") && e[2].contains("inf"));
        assert!(e[3].starts_with("safety.driver_latency_s"));
    }
}
