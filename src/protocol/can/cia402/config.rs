//! `[can.cia402]`: the settings of the CANopen CiA 402 profile (used when
//! `[can] profile = "cia402"`; the node ids, inversion and gear ratio stay
//! in `[can.left]` / `[can.right]`, position counts per motor revolution in
//! `[can] encoder_counts_per_rev`).
//!
//! Invariants after validation: the mode is 3 or 9; every period and
//! timeout is finite and inside its documented range; the heartbeat
//! consumer timeout is longer than the producer period.

use super::units::VelocityUnit;
use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// Mode of operation 0x6060: profile velocity.
pub(crate) const MODE_PROFILE_VELOCITY: i8 = 3;
/// Mode of operation 0x6060: cyclic synchronous velocity.
pub(crate) const MODE_CYCLIC_SYNC_VELOCITY: i8 = 9;

/// `[can.cia402]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Cia402Config {
    /// Mode of operation written to 0x6060: 3 (profile velocity) or 9
    /// (cyclic synchronous velocity; the daemon then sends SYNC at the
    /// control rate and the PDOs are synchronous).
    pub mode: i8,
    /// Unit of the drive's velocity objects 0x60FF and 0x606C.
    pub velocity_unit: VelocityUnit,
    /// rpm (or counts/s) per drive velocity unit.
    pub velocity_per_unit: f64,
    /// Heartbeat producer time written to 0x1017, ms.
    pub heartbeat_period_ms: u16,
    /// A node whose last heartbeat is older than this is stale, s.
    pub heartbeat_timeout_s: f64,
    /// TPDO event timer in profile velocity mode, ms (0x1800/0x1801 sub 5).
    pub tpdo_period_ms: u16,
    /// Time a node has for its boot-up message, and for reaching
    /// operational after NMT start, s.
    pub boot_timeout_s: f64,
    /// Time the drive has to answer each SDO request, s.
    pub sdo_timeout_s: f64,
}

impl Default for Cia402Config {
    fn default() -> Self {
        Cia402Config {
            mode: MODE_CYCLIC_SYNC_VELOCITY,
            velocity_unit: VelocityUnit::Rpm,
            velocity_per_unit: 1.0,
            heartbeat_period_ms: 50,
            heartbeat_timeout_s: 0.2,
            tpdo_period_ms: 10,
            boot_timeout_s: 2.0,
            sdo_timeout_s: 0.1,
        }
    }
}

impl Validate for Cia402Config {
    fn validate(&self, v: &mut Validator) {
        v.check(
            self.mode == MODE_PROFILE_VELOCITY || self.mode == MODE_CYCLIC_SYNC_VELOCITY,
            "mode",
            "must be 3 (profile velocity) or 9 (cyclic synchronous velocity)",
        );
        v.range("velocity_per_unit", self.velocity_per_unit, 1e-6, 1e6);
        v.int_range(
            "heartbeat_period_ms",
            self.heartbeat_period_ms.into(),
            10,
            1000,
        );
        v.range("heartbeat_timeout_s", self.heartbeat_timeout_s, 0.02, 5.0);
        if self.heartbeat_timeout_s.is_finite()
            && self.heartbeat_timeout_s * 1000.0 <= f64::from(self.heartbeat_period_ms) * 1.5
        {
            v.error(
                "heartbeat_timeout_s",
                format!(
                    "must exceed 1.5 × heartbeat_period_ms ({} ms), got {} s",
                    self.heartbeat_period_ms, self.heartbeat_timeout_s
                ),
            );
        }
        v.int_range("tpdo_period_ms", self.tpdo_period_ms.into(), 1, 1000);
        v.range("boot_timeout_s", self.boot_timeout_s, 0.05, 30.0);
        v.range("sdo_timeout_s", self.sdo_timeout_s, 0.005, 5.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(c: &Cia402Config) -> Vec<String> {
        let mut v = Validator::default();
        c.validate(&mut v);
        v.into_errors().iter().map(ToString::to_string).collect()
    }

    #[test]
    fn default_is_valid_and_bad_values_name_their_key() {
        assert!(errors(&Cia402Config::default()).is_empty());
        let c = Cia402Config {
            mode: 1,
            velocity_per_unit: f64::NAN,
            heartbeat_timeout_s: 0.05,
            sdo_timeout_s: 0.0,
            ..Cia402Config::default()
        };
        let e = errors(&c);
        for k in [
            "mode:",
            "velocity_per_unit:",
            "heartbeat_timeout_s:",
            "sdo_timeout_s:",
        ] {
            assert!(e.iter().any(|m| m.starts_with(k)), "{k} missing in {e:?}");
        }
    }

    #[test]
    fn parses_from_toml_and_rejects_unknown_keys() {
        let c: Cia402Config =
            toml::from_str("mode = 3\nvelocity_unit = \"counts_per_s\"\n").unwrap();
        assert_eq!(c.mode, 3);
        assert_eq!(c.velocity_unit, VelocityUnit::CountsPerS);
        assert!(toml::from_str::<Cia402Config>("modes = 3\n").is_err());
        assert!(toml::from_str::<Cia402Config>("velocity_unit = \"rps\"\n").is_err());
    }
}
