//! Runtime tuning: `get`/`set` of dotted configuration keys, and `save`,
//! which writes the live values back into the config file keeping its
//! comments and layout.
//!
//! Purpose: the control socket's `get {key}` / `set {key, value}` work on
//! the same schema as the file (`controller.k_v`, `robot.ir_sensors[0].alpha`)
//! so what an operator tunes is exactly what `save` writes and `reload` reads.
//!
//! Algorithm: the configuration is mapped to a JSON tree with serde; `set`
//! replaces one leaf, maps the tree back (so serde checks the type and the
//! schema's `deny_unknown_fields` rejects typos), then runs the full
//! validation. Nothing is applied unless all of that passes. Keys outside the
//! live-tunable sections are refused with a reason (they need a restart).
//! `save` parses the file with `toml_edit`, overwrites only the leaves whose
//! value differs from the file, and replaces the file atomically (temporary
//! file in the same directory, fsync, rename).
//!
//! Invariants: a `set` that returns `Ok` yields a configuration that passed
//! `Config::check`; a failed `set` or `save` changes nothing.

use crate::config::{Config, FieldError};
use serde_json::Value;
use std::path::Path;

/// Sections whose keys may change while the robot runs; they are applied at
/// a tick boundary. Everything else (devices, CAN ids, rates, socket) only
/// takes effect at restart.
pub const LIVE_SECTIONS: &[&str] = &["controller", "robot", "pilot", "localizer", "safety"];

/// Why a tuning request was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TuneError {
    /// The key is not in the schema.
    #[error("unknown key `{0}`")]
    UnknownKey(String),
    /// The key names a whole section or list, not a value.
    #[error("`{0}` is a section, not a value; name one of its keys")]
    NotALeaf(String),
    /// The key exists but cannot change at runtime.
    #[error("`{0}` cannot be changed while running (edit the file and restart)")]
    NotLive(String),
    /// The value has the wrong type for the key.
    #[error("bad value for `{key}`: {message}")]
    BadValue {
        /// The key.
        key: String,
        /// serde's message.
        message: String,
    },
    /// The value is out of its documented range.
    #[error("invalid value: {}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldError>),
}

/// Why `save` failed.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// Reading or writing the file failed.
    #[error("cannot save to {path}: {source}")]
    Io {
        /// The config file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file on disk is not valid TOML any more.
    #[error("cannot save: {path} is not valid TOML: {message}")]
    Parse {
        /// The config file.
        path: String,
        /// The parser's message.
        message: String,
    },
}

/// One step of a dotted key: a table key or a list index.
#[derive(Debug, Clone, PartialEq)]
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn parse_key(key: &str) -> Option<Vec<Step<'_>>> {
    let mut steps = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return None;
        }
        steps.push(Step::Key(name));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let idx = rest.get(1..close)?.parse().ok()?;
            steps.push(Step::Index(idx));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return None;
            }
        }
    }
    Some(steps)
}

fn to_json(config: &Config) -> Value {
    serde_json::to_value(config).expect("Config always serialises to JSON")
}

fn lookup<'v>(root: &'v Value, steps: &[Step<'_>]) -> Option<&'v Value> {
    steps.iter().try_fold(root, |v, s| match s {
        Step::Key(k) => v.get(*k),
        Step::Index(i) => v.get(*i),
    })
}

fn lookup_mut<'v>(root: &'v mut Value, steps: &[Step<'_>]) -> Option<&'v mut Value> {
    steps.iter().try_fold(root, |v, s| match s {
        Step::Key(k) => v.get_mut(*k),
        Step::Index(i) => v.get_mut(*i),
    })
}

/// The current value of `key`.
pub fn get(config: &Config, key: &str) -> Result<Value, TuneError> {
    let steps = parse_key(key).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    let root = to_json(config);
    lookup(&root, &steps)
        .cloned()
        .ok_or_else(|| TuneError::UnknownKey(key.to_owned()))
}

/// A copy of `config` with `key` set to `value`, validated. Only keys in
/// [`LIVE_SECTIONS`] are accepted.
pub fn set(config: &Config, key: &str, value: Value) -> Result<Config, TuneError> {
    let steps = parse_key(key).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    let mut root = to_json(config);
    let slot =
        lookup_mut(&mut root, &steps).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    if slot.is_object() || slot.is_array() {
        return Err(TuneError::NotALeaf(key.to_owned()));
    }
    let live = matches!(steps.first(), Some(Step::Key(s)) if LIVE_SECTIONS.contains(s));
    if !live {
        return Err(TuneError::NotLive(key.to_owned()));
    }
    // JSON has one number type: let an integer stand for a float key and keep
    // integers integral for integer keys (serde rejects 3.0 for a u32).
    let value = match (&*slot, value) {
        (Value::Number(old), Value::Number(new)) if old.is_f64() => {
            match new.as_f64().and_then(serde_json::Number::from_f64) {
                Some(n) => Value::Number(n),
                None => Value::Number(new),
            }
        }
        (_, v) => v,
    };
    *slot = value;
    let new: Config = serde_json::from_value(root).map_err(|e| TuneError::BadValue {
        key: key.to_owned(),
        message: e.to_string(),
    })?;
    let errors = new.check();
    if errors.is_empty() {
        Ok(new)
    } else {
        Err(TuneError::Invalid(errors))
    }
}

/// Writes the values of `live` that differ from the file's into the file at
/// `path`, keeping its comments, then replaces it atomically. Returns the
/// number of keys written.
pub fn save(path: &Path, live: &Config) -> Result<usize, SaveError> {
    let io = |source| SaveError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = std::fs::read_to_string(path).map_err(io)?;
    let (new_text, changed) = merge_into_toml(&text, live).map_err(|message| SaveError::Parse {
        path: path.display().to_string(),
        message,
    })?;
    if changed > 0 {
        write_atomically(path, new_text.as_bytes()).map_err(io)?;
    }
    Ok(changed)
}

/// The text of `file` with every leaf of `live` that differs from the file's
/// own value (or its default, where the file omits it) written in.
pub(crate) fn merge_into_toml(file: &str, live: &Config) -> Result<(String, usize), String> {
    let mut doc: toml_edit::DocumentMut = file
        .parse()
        .map_err(|e: toml_edit::TomlError| e.to_string())?;
    // What the file means today (defaults for omitted keys).
    let on_file: Config = toml::from_str(file).map_err(|e| e.to_string())?;
    let mut changed = 0;
    let mut path = Vec::new();
    diff_leaves(
        &to_json(&on_file),
        &to_json(live),
        &mut path,
        &mut |p, v| {
            if set_toml_leaf(doc.as_table_mut(), p, v) {
                changed += 1;
            }
        },
    );
    Ok((doc.to_string(), changed))
}

fn diff_leaves<'a>(
    old: &'a Value,
    new: &'a Value,
    path: &mut Vec<PathPart<'a>>,
    out: &mut dyn FnMut(&[PathPart<'a>], &Value),
) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, nv) in b {
                path.push(PathPart::Key(k));
                match a.get(k) {
                    Some(ov) => diff_leaves(ov, nv, path, out),
                    None => out(path, nv),
                }
                path.pop();
            }
        }
        // Lists of tables of equal length: element-wise (keeps comments).
        (Value::Array(a), Value::Array(b))
            if a.len() == b.len() && b.iter().all(Value::is_object) =>
        {
            for (i, (ov, nv)) in a.iter().zip(b).enumerate() {
                path.push(PathPart::Index(i));
                diff_leaves(ov, nv, path, out);
                path.pop();
            }
        }
        _ if old != new => out(path, new),
        _ => {}
    }
}

#[derive(Debug, Clone, Copy)]
enum PathPart<'a> {
    Key(&'a str),
    Index(usize),
}

fn json_to_toml(v: &Value) -> Option<toml_edit::Item> {
    use toml_edit::{Array, InlineTable, value};
    Some(match v {
        Value::Bool(b) => value(*b),
        Value::Number(n) if n.is_i64() => value(n.as_i64()?),
        Value::Number(n) if n.is_u64() => value(i64::try_from(n.as_u64()?).ok()?),
        Value::Number(n) => value(n.as_f64()?),
        Value::String(s) => value(s.as_str()),
        Value::Array(a) => {
            let mut arr = Array::new();
            for el in a {
                arr.push(json_to_toml(el)?.into_value().ok()?);
            }
            value(arr)
        }
        Value::Object(o) => {
            let mut t = InlineTable::new();
            for (k, el) in o {
                t.insert(k, json_to_toml(el)?.into_value().ok()?);
            }
            value(t)
        }
        Value::Null => return None,
    })
}

/// Sets one leaf, creating tables on the way; returns whether it was written.
fn set_toml_leaf(root: &mut toml_edit::Table, path: &[PathPart<'_>], v: &Value) -> bool {
    match json_to_toml(v) {
        Some(item) => set_in(root, path, item),
        None => false,
    }
}

/// Sets `path` (starting with a key) inside the table `t` to `new`.
fn set_in(t: &mut dyn toml_edit::TableLike, path: &[PathPart<'_>], new: toml_edit::Item) -> bool {
    let Some((PathPart::Key(k), rest)) = path.split_first() else {
        return false;
    };
    if t.get(k).is_none() {
        if rest.is_empty() {
            t.insert(k, new);
            return true;
        }
        t.insert(k, toml_edit::table());
    }
    match t.get_mut(k) {
        Some(child) => set_item(child, rest, new),
        None => false,
    }
}

/// Sets `path` below the item `cur` (the item itself when `path` is empty).
fn set_item(cur: &mut toml_edit::Item, path: &[PathPart<'_>], new: toml_edit::Item) -> bool {
    use toml_edit::Item;
    match path.first() {
        None => {
            // Keep the existing decoration (comments) when replacing a value.
            match (cur.as_value_mut(), new) {
                (Some(old), Item::Value(mut v)) => {
                    *v.decor_mut() = old.decor().clone();
                    *old = v;
                }
                (_, new) => *cur = new,
            }
            true
        }
        Some(PathPart::Key(_)) => match cur.as_table_like_mut() {
            Some(t) => set_in(t, path, new),
            None => false,
        },
        Some(PathPart::Index(i)) => {
            let rest = &path[1..];
            match cur {
                Item::ArrayOfTables(a) => match a.get_mut(*i) {
                    Some(t) => set_in(t, rest, new),
                    None => false,
                },
                Item::Value(toml_edit::Value::Array(a)) => match a.get_mut(*i) {
                    Some(toml_edit::Value::InlineTable(t)) => set_in(t, rest, new),
                    _ => false,
                },
                _ => false,
            }
        }
    }
}

/// Replaces `path` with `bytes`: temporary file in the same directory, fsync,
/// rename, fsync of the directory. Keeps the file's permissions.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp_path = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp_path)?;
        if let Ok(meta) = std::fs::metadata(path) {
            f.set_permissions(meta.permissions())?;
        }
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp_path, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp_path);
    }
    result?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn keys_parse_with_indices() {
        assert_eq!(
            parse_key("robot.ir_sensors[1].alpha"),
            Some(vec![
                Step::Key("robot"),
                Step::Key("ir_sensors"),
                Step::Index(1),
                Step::Key("alpha")
            ])
        );
        assert_eq!(parse_key("a..b"), None);
        assert_eq!(parse_key("a[x]"), None);
        assert_eq!(parse_key("a[1]b"), None);
    }

    #[test]
    fn get_reads_values_and_rejects_unknown_keys() {
        let c = Config::default();
        assert_eq!(get(&c, "control.rate_hz").unwrap(), json!(200.0));
        assert_eq!(
            get(&c, "nope.k").unwrap_err(),
            TuneError::UnknownKey("nope.k".into())
        );
    }

    #[test]
    fn set_refuses_non_live_keys_sections_and_bad_types() {
        let c = Config::default();
        assert_eq!(
            set(&c, "control.rate_hz", json!(100)).unwrap_err(),
            TuneError::NotLive("control.rate_hz".into())
        );
        assert!(matches!(
            set(&c, "audio", json!(1)),
            Err(TuneError::NotALeaf(_))
        ));
        assert!(matches!(
            set(&c, "nope", json!(1)),
            Err(TuneError::UnknownKey(_))
        ));
    }

    #[test]
    fn issue_11_safety_keys_are_live_and_validated() {
        let c = Config::default();
        let new = set(&c, "safety.margin_m", json!(0.08)).unwrap();
        assert_eq!(new.safety.margin_m, 0.08);
        let off = set(&c, "safety.enabled", json!(false)).unwrap();
        assert!(!off.safety.enabled);
        // Out of range: refused with the key and the reason; `c` unchanged.
        match set(&c, "safety.decel_mps2", json!(50.0)) {
            Err(TuneError::Invalid(e)) => {
                assert_eq!(e.len(), 1, "{e:?}");
                assert_eq!(e[0].key, "safety.decel_mps2");
                assert!(e[0].message.contains("[0.05, 5]"), "{}", e[0].message);
            }
            other => panic!("accepted: {other:?}"),
        }
        match set(&c, "safety.margin_m", json!(-0.01)) {
            Err(TuneError::Invalid(e)) => assert_eq!(e[0].key, "safety.margin_m"),
            other => panic!("accepted: {other:?}"),
        }
        // JSON has no NaN: a string is a type error naming the key.
        match set(&c, "safety.driver_latency_s", json!("NaN")) {
            Err(TuneError::BadValue { key, .. }) => assert_eq!(key, "safety.driver_latency_s"),
            other => panic!("accepted: {other:?}"),
        }
        assert_eq!(c, Config::default());
    }

    #[test]
    fn save_keeps_comments_and_writes_only_changes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        let text = "# top comment\n[control]\n# the rate\nrate_hz = 200.0 # trailing\n";
        std::fs::write(&path, text).unwrap();
        let mut live = Config::default();
        assert_eq!(save(&path, &live).unwrap(), 0, "nothing differs");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        live.control.rate_hz = 250.0;
        live.daemon.autostart = true;
        assert_eq!(save(&path, &live).unwrap(), 2);
        let out = std::fs::read_to_string(&path).unwrap();
        assert!(
            out.contains("# top comment") && out.contains("# the rate"),
            "{out}"
        );
        assert!(out.contains("rate_hz = 250.0 # trailing"), "{out}");
        assert!(out.contains("autostart = true"), "{out}");
        assert_eq!(Config::from_toml(&out, "saved").unwrap(), live);
    }

    #[test]
    fn save_reports_a_broken_file_and_leaves_it_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(&path, "[control\n").unwrap();
        let mut live = Config::default();
        live.control.rate_hz = 100.0;
        assert!(matches!(save(&path, &live), Err(SaveError::Parse { .. })));
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "[control\n");
    }
}
