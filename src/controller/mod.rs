//! Reference-model controller (issue 3). Placeholder until the module lands.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// `[robot]`: the physical robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {}

impl Validate for RobotConfig {
    fn validate(&self, _v: &mut Validator) {}
}

/// `[controller]`: gains and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {}

impl Validate for ControllerConfig {
    fn validate(&self, _v: &mut Validator) {}
}
