//! Runtime tuning: `get`/`set` of dotted configuration keys, the leaf-wise
//! difference of two configurations (for `reload`), and `save`, which
//! writes tuned values back into the config file keeping its comments and
//! layout.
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
//! [`changes`] lists the leaves that differ between two configurations and
//! [`apply`] sets such a list, validated as a whole. `save` parses the file
//! with `toml_edit`, overwrites only the given (tuned) keys whose value
//! differs from the file's, and replaces the file atomically (unpredictable
//! `O_EXCL|O_NOFOLLOW` temporary file beside the symlink-resolved target,
//! fsync, rename).
//!
//! Invariants: a `set` or `apply` that returns `Ok` yields a configuration
//! that passed `Config::check`; a failed `set` or `save` changes nothing;
//! `save` never writes a key it was not given.

use crate::config::{Config, FieldError};
use serde_json::Value;
use std::path::Path;

/// Sections whose keys `set` may change while the robot runs; they are
/// applied at a tick boundary. Everything else (devices, CAN ids, rates,
/// timeouts, socket, start-up) only takes effect at restart.
pub(crate) const LIVE_SECTIONS: &[&str] =
    &["controller", "robot", "pilot", "localizer", "safety", "map"];

/// Live sections that a `reload` still does not apply to a running daemon:
/// a file edit of the robot's geometry (or an empty file, which would reset
/// it to the defaults) takes effect at the next restart; a deliberate `set`
/// of one key still applies at once.
pub(crate) const RELOAD_RESTART_SECTIONS: &[&str] = &["robot"];

fn section_of(key: &str) -> &str {
    key.split(['.', '[']).next().unwrap_or("")
}

/// Whether `set` may change `key` while the daemon runs.
pub(crate) fn is_live(key: &str) -> bool {
    LIVE_SECTIONS.contains(&section_of(key))
}

/// Whether a `reload` applies a changed `key` at once (else: at restart).
pub(crate) fn applies_on_reload(key: &str) -> bool {
    is_live(key) && !RELOAD_RESTART_SECTIONS.contains(&section_of(key))
}

/// One leaf of the configuration whose value differs between two versions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Change {
    /// Its key, spelled as `get` takes it (`robot.ir_sensors[0].alpha`).
    pub key: String,
    /// The new value.
    pub value: Value,
}

/// Why a tuning request was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub(crate) enum TuneError {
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
    #[error("invalid value: {}", crate::config::join_field_errors(.0))]
    Invalid(Vec<FieldError>),
}

/// Why `save` failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SaveError {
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
#[derive(Debug, Clone, Copy, PartialEq)]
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

fn render_key(steps: &[Step<'_>]) -> String {
    let mut out = String::new();
    for s in steps {
        match s {
            Step::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(k);
            }
            Step::Index(i) => {
                out.push('[');
                out.push_str(&i.to_string());
                out.push(']');
            }
        }
    }
    out
}

/// The canonical spelling of `key` (`robot.ir_sensors[00].alpha` →
/// `robot.ir_sensors[0].alpha`), or why it names no value.
pub(crate) fn canonical_key(config: &Config, key: &str) -> Result<String, TuneError> {
    let steps = parse_key(key).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    let root = to_json(config);
    match lookup(&root, &steps) {
        None => Err(TuneError::UnknownKey(key.to_owned())),
        Some(v) if v.is_object() || v.is_array() => Err(TuneError::NotALeaf(key.to_owned())),
        Some(_) => Ok(render_key(&steps)),
    }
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
pub(crate) fn get(config: &Config, key: &str) -> Result<Value, TuneError> {
    let steps = parse_key(key).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    let root = to_json(config);
    lookup(&root, &steps)
        .cloned()
        .ok_or_else(|| TuneError::UnknownKey(key.to_owned()))
}

/// A copy of `config` with `key` set to `value`, validated. Only keys in
/// [`LIVE_SECTIONS`] are accepted.
pub(crate) fn set(config: &Config, key: &str, value: Value) -> Result<Config, TuneError> {
    let mut root = to_json(config);
    replace_leaf(&mut root, key, value, true)?;
    from_json_checked(root, key)
}

/// Replaces the leaf `key` of the JSON tree with `value`; with `live_only`
/// a key outside [`LIVE_SECTIONS`] is refused.
fn replace_leaf(
    root: &mut Value,
    key: &str,
    value: Value,
    live_only: bool,
) -> Result<(), TuneError> {
    let steps = parse_key(key).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    let slot = lookup_mut(root, &steps).ok_or_else(|| TuneError::UnknownKey(key.to_owned()))?;
    if (slot.is_object() || slot.is_array()) && !(value.is_object() || value.is_array()) {
        return Err(TuneError::NotALeaf(key.to_owned()));
    }
    if live_only && !is_live(key) {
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
    Ok(())
}

fn from_json_checked(root: Value, key: &str) -> Result<Config, TuneError> {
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

/// The leaves whose values differ from `old` to `new`, in schema order.
/// Lists of tables of equal length compare element by element; any other
/// list counts as one value.
pub(crate) fn changes(old: &Config, new: &Config) -> Vec<Change> {
    let mut out = Vec::new();
    let mut path = Vec::new();
    diff_leaves(&to_json(old), &to_json(new), &mut path, &mut |p, v| {
        out.push(Change {
            key: render_key(p),
            value: v.clone(),
        });
    });
    out
}

/// A copy of `config` with every change applied (any section), validated
/// as a whole; nothing is applied unless all of it passes.
pub(crate) fn apply(config: &Config, changes: &[Change]) -> Result<Config, TuneError> {
    let mut root = to_json(config);
    for c in changes {
        replace_leaf(&mut root, &c.key, c.value.clone(), false)?;
    }
    from_json_checked(root, changes.first().map_or("", |c| c.key.as_str()))
}

/// Writes the running values of the `tuned` keys (those changed by `set`)
/// into the file at `path` where they differ from the file's own values,
/// keeping its comments and every other line as it is (an edit not yet
/// reloaded, a command-line override: neither is touched), then replaces
/// the file atomically. Returns the number of keys written.
pub(crate) fn save<'k>(
    path: &Path,
    running: &Config,
    tuned: impl IntoIterator<Item = &'k str>,
) -> Result<usize, SaveError> {
    let io = |source| SaveError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = crate::config::read_regular_file(path).map_err(io)?;
    let (new_text, changed) =
        merge_into_toml(&text, running, tuned).map_err(|message| SaveError::Parse {
            path: path.display().to_string(),
            message,
        })?;
    if changed > 0 {
        write_atomically(path, new_text.as_bytes()).map_err(io)?;
    }
    Ok(changed)
}

/// The text of `file` with each of the `tuned` keys of `running` whose
/// value differs from the file's (or from the default, where the file omits
/// it) written in.
pub(crate) fn merge_into_toml<'k>(
    file: &str,
    running: &Config,
    tuned: impl IntoIterator<Item = &'k str>,
) -> Result<(String, usize), String> {
    let mut doc: toml_edit::DocumentMut = file
        .parse()
        .map_err(|e: toml_edit::TomlError| e.to_string())?;
    // What the file means today (defaults for omitted keys).
    let on_file: Config = toml::from_str(file).map_err(|e| e.to_string())?;
    let (file_json, live_json) = (to_json(&on_file), to_json(running));
    let mut changed = 0;
    for key in tuned {
        let Some(steps) = parse_key(key) else {
            continue;
        };
        let (Some(old), Some(new)) = (lookup(&file_json, &steps), lookup(&live_json, &steps))
        else {
            continue;
        };
        if old == new {
            continue;
        }
        let parts = &steps;
        if set_toml_leaf(doc.as_table_mut(), parts, new) {
            changed += 1;
            continue;
        }
        // An entry of a list the file does not spell out (its defaults):
        // write the whole list.
        let Some(cut) = steps.iter().position(|s| matches!(s, Step::Index(_))) else {
            continue;
        };
        if let Some(list) = lookup(&live_json, &steps[..cut]) {
            if set_toml_leaf(doc.as_table_mut(), &parts[..cut], list) {
                changed += 1;
            }
        }
    }
    Ok((doc.to_string(), changed))
}

fn diff_leaves<'a>(
    old: &'a Value,
    new: &'a Value,
    path: &mut Vec<Step<'a>>,
    out: &mut dyn FnMut(&[Step<'a>], &Value),
) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, nv) in b {
                path.push(Step::Key(k));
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
                path.push(Step::Index(i));
                diff_leaves(ov, nv, path, out);
                path.pop();
            }
        }
        _ if old != new => out(path, new),
        _ => {}
    }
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
fn set_toml_leaf(root: &mut toml_edit::Table, path: &[Step<'_>], v: &Value) -> bool {
    match json_to_toml(v) {
        Some(item) => set_in(root, path, item),
        None => false,
    }
}

/// Sets `path` (starting with a key) inside the table `t` to `new`.
fn set_in(t: &mut dyn toml_edit::TableLike, path: &[Step<'_>], new: toml_edit::Item) -> bool {
    let Some((Step::Key(k), rest)) = path.split_first() else {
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
fn set_item(cur: &mut toml_edit::Item, path: &[Step<'_>], new: toml_edit::Item) -> bool {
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
        Some(Step::Key(_)) => match cur.as_table_like_mut() {
            Some(t) => set_in(t, path, new),
            None => false,
        },
        Some(Step::Index(i)) => {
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

/// Replaces the file at `path` with `bytes`, atomically.
///
/// A symlinked config is written through: the link stays, its target is
/// replaced (in the target's directory). The temporary file beside it has
/// an unpredictable name (`.NAME.tmp-` and 16 random hex digits) and is
/// created with `O_CREAT|O_EXCL|O_NOFOLLOW`, so nothing planted in a
/// group-writable directory can redirect the write; temporary files left by
/// an earlier crash are removed first. Then fsync, rename, fsync of the
/// directory. The file's permission bits are kept.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let target = match std::fs::canonicalize(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => path.to_path_buf(),
        Err(e) => return Err(e),
    };
    let dir = target
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = target.file_name().unwrap_or_default().to_string_lossy();
    let prefix = format!(".{name}.tmp-");
    remove_stale_temps(dir, &prefix);
    let tmp_path = dir.join(format!("{prefix}{:016x}", random_u64()?));
    let mode = std::fs::metadata(&target).map_or(0o600, |m| {
        std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o7777
    });
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&tmp_path)?;
        // The umask may have cut bits off `mode`.
        f.set_permissions(std::os::unix::fs::PermissionsExt::from_mode(mode))?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp_path, &target)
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

/// Removes `dir/PREFIX*` left by a save that crashed between create and
/// rename (symlinks are removed as links, never followed).
fn remove_stale_temps(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn random_u64() -> std::io::Result<u64> {
    let mut buf = [0u8; 8];
    // SAFETY: `buf` is a valid writable buffer of the length passed.
    let n = unsafe { libc::getrandom(buf.as_mut_ptr().cast(), buf.len(), 0) };
    if n != 8 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(u64::from_ne_bytes(buf))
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
    fn safety_keys_are_live_and_validated() {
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
    fn map_keys_are_live_and_validated() {
        let c = Config::default();
        assert!(is_live("map.decay_time_s"));
        let new = set(&c, "map.decay_time_s", json!(12.0)).unwrap();
        assert_eq!(new.map.decay_time_s, 12.0);
        match set(&c, "map.cell_m", json!(0.5)) {
            Err(TuneError::Invalid(e)) => {
                assert_eq!(e.len(), 1, "{e:?}");
                assert_eq!(e[0].key, "map.cell_m");
                assert!(e[0].message.contains("[0.03, 0.08]"), "{}", e[0].message);
            }
            other => panic!("accepted: {other:?}"),
        }
        match set(&c, "map.guard_near_m", json!("inf")) {
            Err(TuneError::BadValue { key, .. }) => assert_eq!(key, "map.guard_near_m"),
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
        assert_eq!(
            save(&path, &live, ["control.rate_hz"]).unwrap(),
            0,
            "nothing differs"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        live.control.rate_hz = 250.0;
        live.controller.k_v = 4.0;
        assert_eq!(
            save(&path, &live, ["control.rate_hz", "controller.k_v"]).unwrap(),
            2
        );
        let out = std::fs::read_to_string(&path).unwrap();
        assert!(
            out.contains("# top comment") && out.contains("# the rate"),
            "{out}"
        );
        assert!(out.contains("rate_hz = 250.0 # trailing"), "{out}");
        assert!(out.contains("k_v = 4.0"), "{out}");
        assert_eq!(Config::from_toml(&out, "saved").unwrap(), live);
    }

    #[test]
    fn save_writes_only_tuned_keys() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        // The file was edited (can.interface) but not reloaded.
        std::fs::write(&path, "[can]\ninterface = \"can7\"\n").unwrap();
        let mut running = Config::default();
        running.daemon.autostart = true; // `run --autostart`
        running.socket.path = "/tmp/x.sock".into(); // `run --socket`
        running.controller.k_v = 4.0; // `set controller.k_v 4`
        assert_eq!(save(&path, &running, ["controller.k_v"]).unwrap(), 1);
        let out = std::fs::read_to_string(&path).unwrap();
        assert!(out.contains("interface = \"can7\""), "{out}");
        assert!(!out.contains("autostart"), "{out}");
        assert!(!out.contains("x.sock"), "{out}");
        assert!(out.contains("k_v = 4.0"), "{out}");
    }

    #[test]
    fn save_ignores_a_planted_temp_file_and_cleans_stale_ones() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(&path, "[controller]\nk_v = 5.0\n").unwrap();
        let victim = dir.path().join("victim");
        std::fs::write(&victim, "precious").unwrap();
        // The name the old code would have used, planted as a symlink.
        let planted = dir
            .path()
            .join(format!(".p.toml.tmp-{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        let stale = dir.path().join(".p.toml.tmp-0123456789abcdef");
        std::fs::write(&stale, "left by a crash").unwrap();
        let mut live = Config::default();
        live.controller.k_v = 4.0;
        assert_eq!(save(&path, &live, ["controller.k_v"]).unwrap(), 1);
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert!(
            std::fs::read_to_string(&path)
                .unwrap()
                .contains("k_v = 4.0")
        );
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect();
        assert!(left.is_empty(), "temporary files left: {left:?}");
    }

    #[test]
    fn save_writes_through_a_symlinked_config() {
        let dir = tempfile::tempdir().unwrap();
        let real_dir = dir.path().join("real");
        std::fs::create_dir(&real_dir).unwrap();
        let target = real_dir.join("phonotaxis.toml");
        std::fs::write(&target, "[controller]\nk_v = 5.0\n").unwrap();
        std::fs::set_permissions(&target, std::os::unix::fs::PermissionsExt::from_mode(0o640))
            .unwrap();
        let link = dir.path().join("phonotaxis.toml");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let mut live = Config::default();
        live.controller.k_v = 4.0;
        assert_eq!(save(&link, &live, ["controller.k_v"]).unwrap(), 1);
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(
            std::fs::read_to_string(&target)
                .unwrap()
                .contains("k_v = 4.0")
        );
        let mode = std::os::unix::fs::PermissionsExt::mode(
            &std::fs::metadata(&target).unwrap().permissions(),
        );
        assert_eq!(mode & 0o777, 0o640);
    }

    #[test]
    fn changes_name_indexed_leaves_and_apply_validates() {
        let a = Config::default();
        let mut b = a.clone();
        b.robot.ir_sensors[1].alpha = 0.5;
        b.controller.k_v = 7.0;
        let ch = changes(&a, &b);
        let keys: Vec<&str> = ch.iter().map(|c| c.key.as_str()).collect();
        assert!(keys.contains(&"robot.ir_sensors[1].alpha"), "{keys:?}");
        assert!(keys.contains(&"controller.k_v"), "{keys:?}");
        assert_eq!(apply(&a, &ch).unwrap(), b);
        let bad = [Change {
            key: "controller.k_v".into(),
            value: json!(-1.0),
        }];
        assert!(matches!(apply(&a, &bad), Err(TuneError::Invalid(_))));
        assert_eq!(
            canonical_key(&a, "robot.ir_sensors[01].alpha").unwrap(),
            "robot.ir_sensors[1].alpha"
        );
        assert!(applies_on_reload("controller.k_v"));
        assert!(!applies_on_reload("robot.mass_kg"));
        assert!(!applies_on_reload("control.rate_hz"));
    }

    #[test]
    fn save_reports_a_broken_file_and_leaves_it_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(&path, "[control\n").unwrap();
        let mut live = Config::default();
        live.control.rate_hz = 100.0;
        assert!(matches!(
            save(&path, &live, ["control.rate_hz"]),
            Err(SaveError::Parse { .. })
        ));
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "[control\n");
    }
}
