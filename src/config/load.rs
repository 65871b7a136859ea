//! Parsing a configuration file into a validated [`Config`].

use super::{Config, FieldError, Validate, Validator};
use serde::de::DeserializeOwned;
use std::fmt::Write as _;
use std::path::Path;

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// TOML syntax, a wrong type, or an unknown key.
    #[error("{origin}:{line}: {key}{message}")]
    Parse {
        /// File name or other origin.
        origin: String,
        /// 1-based line (0 when unknown).
        line: usize,
        /// Dotted key path followed by ": ", or empty when the error is not
        /// about one key.
        key: String,
        /// The parser's message.
        message: String,
    },
    /// Values outside their documented ranges (all of them, one per line).
    #[error("{origin}: invalid configuration:\n{}", render(.origin, .errors))]
    Invalid {
        /// File name or other origin.
        origin: String,
        /// Each invalid key with its line (0 when the key is not in the file).
        errors: Vec<(FieldError, usize)>,
    },
}

fn render(origin: &str, errors: &[(FieldError, usize)]) -> String {
    let mut s = String::new();
    for (i, (e, line)) in errors.iter().enumerate() {
        if i > 0 {
            s.push('\n');
        }
        if *line > 0 {
            let _ = write!(s, "  {origin}:{line}: {e}");
        } else {
            let _ = write!(s, "  {e} (default value)");
        }
    }
    s
}

pub(super) fn read(path: &Path) -> Result<Config, ConfigError> {
    read_as(path)
}

pub(super) fn parse(text: &str, origin: &str) -> Result<Config, ConfigError> {
    parse_as(text, origin)
}

/// Reads, parses and validates any `deny_unknown_fields` TOML document type
/// (the simulator's scenario files use this), with the same errors as the
/// configuration file.
pub(crate) fn read_as<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_as(&text, &path.display().to_string())
}

/// Parses and validates any TOML document type; see [`read_as`].
pub(crate) fn parse_as<T: DeserializeOwned + Validate>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let de = toml::Deserializer::parse(text).map_err(|e| parse_error(text, origin, "", &e))?;
    let config: T = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        parse_error(text, origin, &key, e.inner())
    })?;
    let mut v = Validator::default();
    config.validate(&mut v);
    let errors = v.into_errors();
    if errors.is_empty() {
        Ok(config)
    } else {
        let errors = errors
            .into_iter()
            .map(|e| {
                let line = key_line(text, &e.key);
                (e, line)
            })
            .collect();
        Err(ConfigError::Invalid {
            origin: origin.to_owned(),
            errors,
        })
    }
}

fn parse_error(text: &str, origin: &str, key: &str, e: &toml::de::Error) -> ConfigError {
    let line = match e.span() {
        Some(span) => line_of(text, span.start),
        None => key_line(text, key),
    };
    let key = if key.is_empty() || key == "." {
        String::new()
    } else {
        format!("{key}: ")
    };
    ConfigError::Parse {
        origin: origin.to_owned(),
        line,
        key,
        message: e.message().trim().to_owned(),
    }
}

/// 1-based line number of byte offset `at`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Line of the dotted key `path` in `text`, or 0 when it is not there.
pub(crate) fn key_line(text: &str, path: &str) -> usize {
    use toml::de::{DeTable, DeValue};
    let Ok(root) = DeTable::parse(text) else {
        return 0;
    };
    let mut table = root.get_ref();
    let mut parts = path.split('.').peekable();
    while let Some(part) = parts.next() {
        // Array elements appear as `name[3]` in serde_path_to_error paths.
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let Some((k, v)) = table.get_key_value(name) else {
            return 0;
        };
        let mut value = v;
        if let Some(i) = index {
            match value.get_ref() {
                DeValue::Array(a) => match a.get(i) {
                    Some(el) => value = el,
                    None => return line_of(text, k.span().start),
                },
                _ => return line_of(text, k.span().start),
            }
        }
        if parts.peek().is_none() {
            return line_of(text, k.span().start);
        }
        match value.get_ref() {
            DeValue::Table(t) => table = t,
            _ => return line_of(text, k.span().start),
        }
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_line_finds_nested_and_array_keys() {
        let t = "a = 1\n[s]\nx = 2\n[[arr]]\ny = 1\n[[arr]]\ny = 3\n";
        assert_eq!(key_line(t, "a"), 1);
        assert_eq!(key_line(t, "s.x"), 3);
        assert_eq!(key_line(t, "arr[1].y"), 7);
        assert_eq!(key_line(t, "nope"), 0);
    }
}
