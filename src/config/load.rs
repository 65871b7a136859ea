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
    let text = read_regular_file(path).map_err(|source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_as(&text, &path.display().to_string())
}

/// Reads a configuration-like file as UTF-8 text, refusing anything that is
/// not a regular file (after following symlinks): a FIFO, a device or a
/// directory at the path would block or feed the reader forever. The open
/// is non-blocking, so even a FIFO without a writer returns at once.
pub(crate) fn read_regular_file(path: &Path) -> std::io::Result<String> {
    use std::io::Read as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let mut text = String::new();
    f.read_to_string(&mut text)?;
    Ok(text)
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
    fn a_fifo_or_directory_is_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo.toml");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // Without the check this read would block forever (no writer).
        let e = read_regular_file(&fifo).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let e = read_regular_file(dir.path()).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let file = dir.path().join("ok.toml");
        std::fs::write(&file, "a = 1\n").unwrap();
        let link = dir.path().join("link.toml");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert_eq!(read_regular_file(&link).unwrap(), "a = 1\n");
    }

    #[test]
    fn key_line_finds_nested_and_array_keys() {
        let t = "a = 1\n[s]\nx = 2\n[[arr]]\ny = 1\n[[arr]]\ny = 3\n";
        assert_eq!(key_line(t, "a"), 1);
        assert_eq!(key_line(t, "s.x"), 3);
        assert_eq!(key_line(t, "arr[1].y"), 7);
        assert_eq!(key_line(t, "nope"), 0);
    }
}
