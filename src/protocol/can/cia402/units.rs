//! Wheel ↔ drive unit conversion of one CiA 402 wheel.
//!
//! Algorithm: a wheel angular velocity ω (rad/s, wheel frame, positive
//! forward) is ω·g/2π motor revolutions per second for gear ratio g (motor
//! revolutions per wheel revolution). The drive's velocity unit is either
//! `rpm` or `counts_per_s`, scaled by `velocity_per_unit` (how many rpm or
//! counts/s one drive unit is, e.g. 0.1 for a drive in 0.1 rpm). Position
//! actual 0x6064 is in encoder counts, `counts_per_rev` per motor
//! revolution. An inverted wheel flips the sign both ways.
//!
//! Invariants: pure, no allocation; a NaN or a velocity that does not fit
//! in the drive's i32 is an error, never a saturated or wrapped value.

use super::error::CanopenError;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The velocity unit of 0x60FF / 0x606C.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VelocityUnit {
    /// Revolutions per minute of the motor (times `velocity_per_unit`).
    #[default]
    Rpm,
    /// Encoder counts per second (times `velocity_per_unit`).
    CountsPerS,
}

/// The conversions of one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelScale {
    /// Drive velocity units per wheel rad/s, sign included.
    units_per_radps: f64,
    /// Wheel rad per position count, sign included.
    rad_per_count: f64,
}

impl WheelScale {
    /// The scale of a wheel. Inputs come from a validated config: every
    /// factor finite and positive.
    pub(crate) fn new(
        unit: VelocityUnit,
        velocity_per_unit: f64,
        counts_per_rev: u32,
        gear_ratio: f64,
        invert: bool,
    ) -> Self {
        let sign = if invert { -1.0 } else { 1.0 };
        let motor_per_unit_rev_s = match unit {
            VelocityUnit::Rpm => 60.0,
            VelocityUnit::CountsPerS => f64::from(counts_per_rev),
        };
        WheelScale {
            units_per_radps: sign * gear_ratio / TAU * motor_per_unit_rev_s / velocity_per_unit,
            rad_per_count: sign * TAU / (f64::from(counts_per_rev) * gear_ratio),
        }
    }

    /// The target velocity 0x60FF for a wheel angular velocity.
    pub(crate) fn velocity_units(&self, wheel_radps: f64) -> Result<i32, CanopenError> {
        let u = (wheel_radps * self.units_per_radps).round();
        if !u.is_finite() {
            return Err(CanopenError::Unencodable {
                field: "target velocity",
                what: "not finite",
            });
        }
        if u < f64::from(i32::MIN) || u > f64::from(i32::MAX) {
            return Err(CanopenError::Unencodable {
                field: "target velocity",
                what: "outside the drive's 32-bit range",
            });
        }
        // In range: checked above.
        Ok(u as i32)
    }

    /// The wheel angular velocity of a velocity actual 0x606C.
    pub fn wheel_radps(&self, units: i32) -> f64 {
        f64::from(units) / self.units_per_radps
    }

    /// The wheel angle of a position actual 0x6064.
    pub(crate) fn wheel_rad(&self, counts: i32) -> f64 {
        f64::from(counts) * self.rad_per_count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpm_with_gear_and_tenths() {
        // 1 wheel rev/s with a 10:1 gear = 600 motor rpm = 6000 units of 0.1 rpm.
        let s = WheelScale::new(VelocityUnit::Rpm, 0.1, 4096, 10.0, false);
        assert_eq!(s.velocity_units(TAU).unwrap(), 6000);
        assert!((s.wheel_radps(6000) - TAU).abs() < 1e-12);
        // 4096 counts per motor rev, 10 motor revs per wheel rev.
        assert!((s.wheel_rad(40_960) - TAU).abs() < 1e-12);
    }

    #[test]
    fn counts_per_second_and_inversion() {
        let s = WheelScale::new(VelocityUnit::CountsPerS, 1.0, 2000, 1.0, true);
        assert_eq!(s.velocity_units(TAU).unwrap(), -2000);
        assert!((s.wheel_radps(-2000) - TAU).abs() < 1e-12);
        assert!((s.wheel_rad(-500) - TAU / 4.0).abs() < 1e-12);
    }

    #[test]
    fn nan_and_overflow_are_errors() {
        let s = WheelScale::new(VelocityUnit::CountsPerS, 0.001, 1 << 24, 100.0, false);
        assert!(s.velocity_units(f64::NAN).is_err());
        assert!(s.velocity_units(1.0e6).is_err());
        assert!(s.velocity_units(-1.0e6).is_err());
        assert_eq!(s.velocity_units(0.0).unwrap(), 0);
    }
}
