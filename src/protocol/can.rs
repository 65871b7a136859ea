//! CAN profile (issue 5). Placeholder until the module lands.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// `[can]`: interface and identifiers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CanConfig {}

impl Validate for CanConfig {
    fn validate(&self, _v: &mut Validator) {}
}
