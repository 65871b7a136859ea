//! Sound localization (issue 2). Placeholder until the module lands.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// `[localizer]`: microphones and the sound localization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LocalizerConfig {}

impl Validate for LocalizerConfig {
    fn validate(&self, _v: &mut Validator) {}
}
