//! Range checks for configuration values, collected with their key paths.

use std::fmt;

/// One invalid value: its dotted key path and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path, e.g. `controller.k_v`.
    pub key: String,
    /// What is wrong, e.g. `must be finite and in [0, 100], got NaN`.
    pub message: String,
}

/// The errors of one validation, `; `-separated, as every config error
/// message shows them.
pub(crate) fn join_field_errors(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// A configuration section that can check its own values.
pub(crate) trait Validate {
    /// Reports every invalid value to `v`.
    fn validate(&self, v: &mut Validator);
}

/// Collects [`FieldError`]s, tracking the current key prefix.
#[derive(Debug, Default)]
pub(crate) struct Validator {
    prefix: Vec<String>,
    errors: Vec<FieldError>,
}

impl Validator {
    fn path(&self, key: &str) -> String {
        let mut p = self.prefix.join(".");
        if !p.is_empty() {
            p.push('.');
        }
        p.push_str(key);
        p
    }

    /// Runs `f` with `name` appended to the key prefix.
    pub(crate) fn section(&mut self, name: &str, f: impl FnOnce(&mut Validator)) {
        self.prefix.push(name.to_owned());
        f(self);
        self.prefix.pop();
    }

    /// Records an error for `key` unconditionally.
    pub(crate) fn error(&mut self, key: &str, message: impl Into<String>) {
        let key = self.path(key);
        self.errors.push(FieldError {
            key,
            message: message.into(),
        });
    }

    /// `value` must be finite and within `[lo, hi]`.
    pub(crate) fn range(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        if !(value.is_finite() && value >= lo && value <= hi) {
            self.error(
                key,
                format!("must be finite and in [{lo}, {hi}], got {value}"),
            );
        }
    }

    #[cfg(test)]
    /// `value` must be finite and strictly positive.
    pub(crate) fn positive(&mut self, key: &str, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            self.error(key, format!("must be finite and > 0, got {value}"));
        }
    }

    /// An integer within `[lo, hi]`.
    pub(crate) fn int_range(&mut self, key: &str, value: i64, lo: i64, hi: i64) {
        if value < lo || value > hi {
            self.error(key, format!("must be in [{lo}, {hi}], got {value}"));
        }
    }

    /// Records `message` for `key` when `ok` is false.
    pub(crate) fn check(&mut self, ok: bool, key: &str, message: &str) {
        if !ok {
            self.error(key, message);
        }
    }

    /// The errors collected.
    pub(crate) fn into_errors(self) -> Vec<FieldError> {
        self.errors
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_and_ranges() {
        let mut v = Validator::default();
        v.section("a", |v| {
            v.range("x", f64::NAN, 0.0, 1.0);
            v.range("y", 0.5, 0.0, 1.0);
            v.section("b", |v| v.positive("z", 0.0));
        });
        v.int_range("n", 7, 0, 5);
        let e = v.into_errors();
        let keys: Vec<_> = e.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys, ["a.x", "a.b.z", "n"]);
        assert!(e[0].message.contains("NaN"));
    }
}
