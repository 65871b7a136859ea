//! The resolved bus plan of a validated `[can]` section, shared by the host
//! codec ([`super::CanProfile`]) and the device codec
//! ([`super::DeviceCodec`]): identifiers, node ids, and the wheel ↔ wire
//! conversions (direction sign, gear ratio, counts per revolution).
//!
//! Conversions (wheel frame ↔ wire/motor frame, per wheel):
//! - `phonotaxis`: wire rad/s = sign × wheel rad/s; wire counts = sign ×
//!   wheel counts, wheel rad = counts × 2π / (counts_per_rev × gear_ratio).
//! - `odrive`: motor turns = sign × wheel rad × gear_ratio / 2π (positions
//!   and velocities alike).

use super::config::{CanConfig, ProfileKind};
use super::error::{EncodeError, ProtocolError};
use super::types::WheelSide;
use crate::config::{Validate, Validator};
use std::f64::consts::TAU;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Wheel {
    pub node: u8,
    pub sign: f64,
    pub gear: f64,
    /// Wheel radians per encoder count.
    pub rad_per_count: f64,
    /// `phonotaxis` identifiers (unused by `odrive`).
    pub encoder_id: u16,
    pub status_id: u16,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plan {
    pub kind: ProfileKind,
    pub setpoint_id: u16,
    pub ir_base_id: u16,
    pub ir_frames: u8,
    pub ir_sensor_count: u8,
    pub wheels: [Wheel; 2],
    /// `[can] status_rate_hz` as a period.
    pub status_period: std::time::Duration,
}

impl Plan {
    pub(crate) fn new(c: &CanConfig) -> Result<Plan, ProtocolError> {
        let mut v = Validator::default();
        c.validate(&mut v);
        let errors = v.into_errors();
        if !errors.is_empty() {
            return Err(ProtocolError::InvalidConfig(errors));
        }
        // Validation guarantees every sum below fits in 11 bits.
        let wheel = |w: super::config::WheelParams| Wheel {
            node: w.node_id,
            sign: w.sign(),
            gear: w.gear_ratio,
            rad_per_count: TAU / (f64::from(c.encoder_counts_per_rev) * w.gear_ratio),
            encoder_id: c.encoder_base_id + u16::from(w.node_id),
            status_id: c.status_base_id + u16::from(w.node_id),
        };
        Ok(Plan {
            kind: c.profile,
            setpoint_id: c.setpoint_id,
            ir_base_id: c.ir_base_id,
            ir_frames: c.ir_frames(),
            ir_sensor_count: c.ir_sensor_count,
            wheels: [wheel(c.left.params()), wheel(c.right.params())],
            // Validated positive and finite.
            status_period: if c.profile == ProfileKind::Cia402 {
                std::time::Duration::from_millis(c.cia402.heartbeat_period_ms.into())
            } else {
                std::time::Duration::from_secs_f64(1.0 / c.status_rate_hz)
            },
        })
    }

    pub(crate) fn wheel(&self, side: WheelSide) -> &Wheel {
        match side {
            WheelSide::Left => &self.wheels[0],
            WheelSide::Right => &self.wheels[1],
        }
    }

    /// The side whose ODrive node id is `node`.
    pub(crate) fn side_of_node(&self, node: u8) -> Option<WheelSide> {
        WheelSide::BOTH
            .into_iter()
            .find(|&s| self.wheel(s).node == node)
    }

    /// ODrive dispatch: the side and command of a data frame addressed to one
    /// of our nodes. `None` for other nodes and for remote requests, which
    /// are ordinary CAN Simple traffic (a host polling a `Get_` message): not
    /// ours to answer, not an error.
    pub(crate) fn odrive_target(&self, id: u16, remote: bool) -> Option<(WheelSide, u8, Wheel)> {
        let (node, cmd) = super::odrive::split_id(id);
        let side = self.side_of_node(node)?;
        (!remote).then(|| (side, cmd, *self.wheel(side)))
    }

    /// The IR frame index of identifier `id`, if it is one of ours.
    pub(crate) fn ir_index(&self, id: u16) -> Option<u8> {
        let k = id.checked_sub(self.ir_base_id)?;
        (k < u16::from(self.ir_frames)).then_some(k as u8)
    }

    /// Configured sensors in IR frame `k` (1–4).
    pub(crate) fn ir_count_in(&self, k: u8) -> u8 {
        self.ir_sensor_count.saturating_sub(4 * k).min(4)
    }
}

impl Wheel {
    /// Wheel rad/s → ODrive motor turns/s (or turns from rad).
    pub(crate) fn turns_of_wheel(
        self,
        wheel_rad: f64,
        field: &'static str,
    ) -> Result<f32, EncodeError> {
        if !wheel_rad.is_finite() {
            return Err(EncodeError::NonFinite { field });
        }
        let t = self.sign * wheel_rad * self.gear / TAU;
        if t.abs() > f64::from(f32::MAX) {
            return Err(EncodeError::OutOfRange { field });
        }
        // Finite and within f32 range: rounding only.
        Ok(t as f32)
    }

    /// ODrive motor turns(/s) → wheel rad(/s).
    pub(crate) fn wheel_of_turns(self, turns: f32) -> f64 {
        self.sign * f64::from(turns) * TAU / self.gear
    }

    /// Wheel rad → wire counts (wrapping at 2^32).
    pub(crate) fn counts_of_wheel(self, wheel_rad: f64) -> Result<i32, EncodeError> {
        if !wheel_rad.is_finite() {
            return Err(EncodeError::NonFinite {
                field: "position_rad",
            });
        }
        let c = (self.sign * wheel_rad / self.rad_per_count).round();
        // Reduce modulo 2^32 exactly in f64 (integers up to 2^53 are exact;
        // beyond that the count is meaningless anyway).
        if c.abs() > 9.007_199_254_740_992e15 {
            return Err(EncodeError::OutOfRange {
                field: "position_rad",
            });
        }
        // |c| < 2^53 fits i64 exactly; the wrap to i32 is the counter's wrap.
        Ok(c as i64 as i32)
    }

    /// Wire counts → wheel-frame counts.
    pub(crate) fn wheel_counts(self, wire: i32) -> i32 {
        if self.sign < 0.0 {
            wire.wrapping_neg()
        } else {
            wire
        }
    }
}
