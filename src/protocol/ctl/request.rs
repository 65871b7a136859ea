//! Control-socket requests: one JSON object per line, `{"cmd": …, args…}`.
//!
//! Algorithm: check UTF-8, parse the line with serde_json into a top-level
//! object whose keys are checked for duplicates (serde_json's own `Value`
//! would keep the last silently), then dispatch on `cmd` and check each
//! argument: required ones present, types right, numbers finite and in range,
//! no unknown arguments (a typo is an error, not a silent default).
//!
//! Invariants: [`parse_request`] never panics and never allocates more than
//! a small multiple of the input; every failure is a [`RequestError`] whose
//! `Display` is the human message sent back to the client and whose
//! [`RequestError::code`] is a stable machine-readable tag. Echoed user text
//! is truncated to [`ECHO_MAX_CHARS`].
//! [`Request::to_line`] and [`parse_request`] round-trip.

use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::Value as Json;
use std::fmt;

use super::framer::MAX_LINE_BYTES;

/// Longest piece of client text echoed in an error message, in characters.
pub const ECHO_MAX_CHARS: usize = 64;
/// Longest tuning key, bytes.
pub const MAX_KEY_BYTES: usize = 128;
/// Longest string value of `set`, bytes.
pub const MAX_TEXT_BYTES: usize = 1024;
/// Slowest telemetry rate a client may subscribe to, Hz.
pub const SUBSCRIBE_MIN_RATE_HZ: f64 = 0.1;
/// Fastest telemetry rate a client may subscribe to, Hz.
pub const SUBSCRIBE_MAX_RATE_HZ: f64 = 100.0;
/// Telemetry rate of a `subscribe` without `rate_hz`, Hz.
pub const SUBSCRIBE_DEFAULT_RATE_HZ: f64 = 10.0;

/// The commands, in the order the help text lists them.
pub const COMMANDS: [&str; 11] = [
    "status",
    "start",
    "stop",
    "estop",
    "get",
    "set",
    "reload",
    "save",
    "subscribe",
    "unsubscribe",
    "record",
];

/// Longest recording file name, bytes (a file name on Linux).
pub(super) const MAX_RECORDING_NAME_BYTES: usize = 255;

/// Whether `name` may name a recording that a client asks for: a plain
/// file name ending in `.mcap`, written in the daemon's recording
/// directory, so that no client can point the daemon's writes anywhere
/// else. `Err` is the reason.
pub(super) fn check_recording_name(name: &str) -> Result<(), &'static str> {
    if name.len() > MAX_RECORDING_NAME_BYTES {
        return Err("longer than 255 bytes");
    }
    if name.contains('/') || name.contains('\0') {
        return Err("must be a plain file name (no '/'), written in telemetry.record_dir");
    }
    if name.starts_with('.') {
        return Err("must not start with '.'");
    }
    if name.len() <= ".mcap".len() || !name.ends_with(".mcap") {
        return Err("must end in .mcap");
    }
    Ok(())
}

/// A value for `set`.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A finite number (JSON integers become `f64`).
    Number(f64),
    /// A boolean.
    Bool(bool),
    /// A string (at most [`MAX_TEXT_BYTES`]).
    Text(String),
}

impl Value {
    /// Reads a command-line word the way `phonotaxis ctl set KEY WORD` means
    /// it: `true`/`false`, a finite number, or else text.
    pub(crate) fn from_cli(word: &str) -> Value {
        match word {
            "true" => Value::Bool(true),
            "false" => Value::Bool(false),
            _ => match word.parse::<f64>() {
                Ok(x) if x.is_finite() => Value::Number(x),
                _ => Value::Text(word.to_owned()),
            },
        }
    }

    /// The JSON form of the value.
    pub(crate) fn to_json(&self) -> Json {
        match self {
            // A non-finite number has no JSON form; serde_json would write
            // null, which the server rejects as a bad value.
            Value::Number(x) => serde_json::Number::from_f64(*x).map_or(Json::Null, Json::Number),
            Value::Bool(b) => Json::Bool(*b),
            Value::Text(s) => Json::String(s.clone()),
        }
    }
}

/// A control-socket request.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// State, fault reason, estimates, sensor ages, timing, counters.
    Status,
    /// Arm: the wheels may move.
    Start,
    /// Ramp to zero and disarm.
    Stop,
    /// Zero at once.
    Estop,
    /// Read a tuning value.
    Get {
        /// Dotted key, e.g. `controller.k_v`.
        key: String,
    },
    /// Change a tuning value (validated and applied at a tick boundary).
    Set {
        /// Dotted key.
        key: String,
        /// New value.
        value: Value,
    },
    /// Re-read the config file.
    Reload,
    /// Write the current tuning back to the config file.
    Save,
    /// Stream telemetry lines on this connection.
    Subscribe {
        /// Lines per second, in [`SUBSCRIBE_MIN_RATE_HZ`,
        /// `SUBSCRIBE_MAX_RATE_HZ`].
        rate_hz: f64,
    },
    /// Stop the telemetry stream of this connection.
    Unsubscribe,
    /// Start recording to `name` in the recording directory.
    RecordStart {
        /// A plain file name ending in `.mcap` ([`check_recording_name`]).
        name: String,
    },
    /// Stop recording and finish the file.
    RecordStop,
}

impl Request {
    /// The `cmd` string.
    pub(crate) fn command(&self) -> &'static str {
        match self {
            Request::Status => "status",
            Request::Start => "start",
            Request::Stop => "stop",
            Request::Estop => "estop",
            Request::Get { .. } => "get",
            Request::Set { .. } => "set",
            Request::Reload => "reload",
            Request::Save => "save",
            Request::Subscribe { .. } => "subscribe",
            Request::Unsubscribe => "unsubscribe",
            Request::RecordStart { .. } | Request::RecordStop => "record",
        }
    }

    /// The request as one JSON line, newline included (the client's side).
    pub fn to_line(&self) -> String {
        let mut m = serde_json::Map::new();
        m.insert("cmd".into(), Json::String(self.command().into()));
        match self {
            Request::Get { key } => {
                m.insert("key".into(), Json::String(key.clone()));
            }
            Request::Set { key, value } => {
                m.insert("key".into(), Json::String(key.clone()));
                m.insert("value".into(), value.to_json());
            }
            Request::Subscribe { rate_hz } => {
                m.insert(
                    "rate_hz".into(),
                    serde_json::Number::from_f64(*rate_hz).map_or(Json::Null, Json::Number),
                );
            }
            Request::RecordStart { name } => {
                m.insert("action".into(), Json::String("start".into()));
                m.insert("name".into(), Json::String(name.clone()));
            }
            Request::RecordStop => {
                m.insert("action".into(), Json::String("stop".into()));
            }
            _ => {}
        }
        let mut s = Json::Object(m).to_string();
        s.push('\n');
        s
    }
}

/// Why a request line was refused. `Display` is the message for the client.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// The line is longer than [`MAX_LINE_BYTES`].
    #[error("request line longer than {limit} bytes")]
    LineTooLong {
        /// The limit.
        limit: usize,
    },
    /// Invalid UTF-8.
    #[error("request is not valid UTF-8 (invalid byte at offset {offset})")]
    NotUtf8 {
        /// Byte offset of the first invalid sequence.
        offset: usize,
    },
    /// Nothing but whitespace.
    #[error("empty request: send one JSON object per line, e.g. {{\"cmd\":\"status\"}}")]
    Empty,
    /// JSON syntax error.
    #[error("malformed JSON: {message}")]
    Json {
        /// serde_json's message, with line and column.
        message: String,
    },
    /// Valid JSON, but not an object.
    #[error("request must be a JSON object, got {found}")]
    NotAnObject {
        /// What it is: `an array`, `a string`, …
        found: &'static str,
    },
    /// The same key twice.
    #[error("duplicate key \"{key}\" in request")]
    DuplicateKey {
        /// The key (truncated).
        key: String,
    },
    /// No `cmd` field.
    #[error("request has no \"cmd\" field; e.g. {{\"cmd\":\"status\"}}")]
    MissingCmd,
    /// `cmd` is not a string.
    #[error("\"cmd\" must be a string, got {found}")]
    CmdNotString {
        /// What it is.
        found: &'static str,
    },
    /// `cmd` names no command.
    #[error("unknown command \"{cmd}\"; commands: {}", COMMANDS.join(", "))]
    UnknownCommand {
        /// The command (truncated).
        cmd: String,
    },
    /// A required argument is missing.
    #[error("{cmd}: missing argument \"{arg}\"")]
    MissingArgument {
        /// The command.
        cmd: &'static str,
        /// The argument.
        arg: &'static str,
    },
    /// An argument has the wrong type or value.
    #[error("{cmd}: bad argument \"{arg}\": {reason}")]
    BadArgument {
        /// The command.
        cmd: &'static str,
        /// The argument.
        arg: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// An argument the command does not take.
    #[error("{cmd}: unexpected argument \"{arg}\"")]
    UnexpectedArgument {
        /// The command.
        cmd: &'static str,
        /// The argument (truncated).
        arg: String,
    },
}

impl RequestError {
    /// A stable machine-readable tag for the reply's `code` field.
    pub fn code(&self) -> &'static str {
        match self {
            RequestError::LineTooLong { .. } => "line_too_long",
            RequestError::NotUtf8 { .. } => "not_utf8",
            RequestError::Empty => "empty",
            RequestError::Json { .. } => "bad_json",
            RequestError::NotAnObject { .. } => "not_object",
            RequestError::DuplicateKey { .. } => "duplicate_key",
            RequestError::MissingCmd => "missing_cmd",
            RequestError::CmdNotString { .. } => "bad_cmd",
            RequestError::UnknownCommand { .. } => "unknown_command",
            RequestError::MissingArgument { .. } => "missing_argument",
            RequestError::BadArgument { .. } => "bad_argument",
            RequestError::UnexpectedArgument { .. } => "unexpected_argument",
        }
    }
}

impl From<super::framer::LineTooLong> for RequestError {
    /// The framer's over-long line, as the error the client is sent.
    fn from(e: super::framer::LineTooLong) -> Self {
        RequestError::LineTooLong { limit: e.limit }
    }
}

/// `s`, cut to [`ECHO_MAX_CHARS`] characters with an ellipsis.
pub(crate) fn echo(s: &str) -> String {
    match s.char_indices().nth(ECHO_MAX_CHARS) {
        None => s.to_owned(),
        Some((at, _)) => format!("{}…", &s[..at]),
    }
}

pub(crate) fn kind_of(v: &Json) -> &'static str {
    match v {
        Json::Null => "null",
        Json::Bool(_) => "a boolean",
        Json::Number(_) => "a number",
        Json::String(_) => "a string",
        Json::Array(_) => "an array",
        Json::Object(_) => "an object",
    }
}

/// The top level of a line: an object as ordered pairs (duplicates
/// detected), or the kind of the non-object value.
pub(crate) enum TopLevel {
    Object(Vec<(String, Json)>),
    Duplicate(String),
    Other(&'static str),
}

impl<'de> de::Deserialize<'de> for TopLevel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(TopVisitor)
    }
}

struct TopVisitor;

impl<'de> Visitor<'de> for TopVisitor {
    type Value = TopLevel;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<TopLevel, A::Error> {
        let mut pairs: Vec<(String, Json)> = Vec::new();
        let mut dup = None;
        while let Some(k) = map.next_key::<String>()? {
            let v: Json = map.next_value()?;
            if dup.is_none() && pairs.iter().any(|(x, _)| *x == k) {
                dup = Some(echo(&k));
            }
            pairs.push((k, v));
        }
        Ok(match dup {
            Some(k) => TopLevel::Duplicate(k),
            None => TopLevel::Object(pairs),
        })
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<TopLevel, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(TopLevel::Other("an array"))
    }

    fn visit_bool<E>(self, _: bool) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("a boolean"))
    }
    fn visit_i64<E>(self, _: i64) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("a number"))
    }
    fn visit_u64<E>(self, _: u64) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("a number"))
    }
    fn visit_f64<E>(self, _: f64) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("a number"))
    }
    fn visit_str<E>(self, _: &str) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("a string"))
    }
    fn visit_unit<E>(self) -> Result<TopLevel, E> {
        Ok(TopLevel::Other("null"))
    }
}

/// Parses a line (without or with its trailing newline) into its top-level
/// object pairs. Shared with the reply parser.
pub(crate) fn parse_top(line: &[u8]) -> Result<TopLevel, RequestError> {
    if line.len() > MAX_LINE_BYTES + 2 {
        return Err(RequestError::LineTooLong {
            limit: MAX_LINE_BYTES,
        });
    }
    let text = std::str::from_utf8(line).map_err(|e| RequestError::NotUtf8 {
        offset: e.valid_up_to(),
    })?;
    if text.trim().is_empty() {
        return Err(RequestError::Empty);
    }
    serde_json::from_str::<TopLevel>(text).map_err(|e| RequestError::Json {
        message: e.to_string(),
    })
}

/// The arguments of one request, consumed one by one.
struct Args {
    cmd: &'static str,
    pairs: Vec<(String, Json)>,
}

impl Args {
    fn take(&mut self, arg: &str) -> Option<Json> {
        let i = self.pairs.iter().position(|(k, _)| k == arg)?;
        Some(self.pairs.swap_remove(i).1)
    }

    fn required(&mut self, arg: &'static str) -> Result<Json, RequestError> {
        self.take(arg)
            .ok_or(RequestError::MissingArgument { cmd: self.cmd, arg })
    }

    fn bad(&self, arg: &'static str, reason: impl Into<String>) -> RequestError {
        RequestError::BadArgument {
            cmd: self.cmd,
            arg,
            reason: reason.into(),
        }
    }

    fn key(&mut self) -> Result<String, RequestError> {
        match self.required("key")? {
            Json::String(k) if valid_key(&k) => Ok(k),
            Json::String(k) => Err(self.bad(
                "key",
                format!(
                    "\"{}\" is not a dotted key such as \"controller.k_v\" or \
                     \"robot.ir_sensors[0].alpha\" (lower-case letters, digits, _ \
                     and [index], at most {MAX_KEY_BYTES} bytes)",
                    echo(&k)
                ),
            )),
            other => Err(self.bad("key", format!("must be a string, got {}", kind_of(&other)))),
        }
    }

    fn finish(self) -> Result<(), RequestError> {
        match self.pairs.into_iter().next() {
            None => Ok(()),
            Some((arg, _)) => Err(RequestError::UnexpectedArgument {
                cmd: self.cmd,
                arg: echo(&arg),
            }),
        }
    }
}

/// `a.b_c.d2` or `robot.ir_sensors[0].alpha`: non-empty segments of
/// `[a-z0-9_]`, each optionally followed by list indices `[N]` (decimal
/// digits), at most [`MAX_KEY_BYTES`].
fn valid_key(k: &str) -> bool {
    !k.is_empty() && k.len() <= MAX_KEY_BYTES && k.split('.').all(valid_segment)
}

fn valid_segment(seg: &str) -> bool {
    let name_end = seg.find('[').unwrap_or(seg.len());
    let (name, mut rest) = seg.split_at(name_end);
    if name.is_empty()
        || !name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
    {
        return false;
    }
    while !rest.is_empty() {
        let Some(inner) = rest.strip_prefix('[') else {
            return false;
        };
        let Some(close) = inner.find(']') else {
            return false;
        };
        let digits = &inner[..close];
        if digits.is_empty() || digits.len() > 6 || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return false;
        }
        rest = &inner[close + 1..];
    }
    true
}

/// Parses one request line.
pub fn parse_request(line: &[u8]) -> Result<Request, RequestError> {
    let mut pairs = match parse_top(line)? {
        TopLevel::Object(p) => p,
        TopLevel::Duplicate(key) => return Err(RequestError::DuplicateKey { key }),
        TopLevel::Other(found) => return Err(RequestError::NotAnObject { found }),
    };
    let i = pairs
        .iter()
        .position(|(k, _)| k == "cmd")
        .ok_or(RequestError::MissingCmd)?;
    let cmd = match pairs.swap_remove(i).1 {
        Json::String(s) => s,
        other => {
            return Err(RequestError::CmdNotString {
                found: kind_of(&other),
            });
        }
    };
    let Some(&name) = COMMANDS.iter().find(|&&c| c == cmd) else {
        return Err(RequestError::UnknownCommand { cmd: echo(&cmd) });
    };
    let mut a = Args { cmd: name, pairs };
    let req = match name {
        "status" => Request::Status,
        "start" => Request::Start,
        "stop" => Request::Stop,
        "estop" => Request::Estop,
        "reload" => Request::Reload,
        "save" => Request::Save,
        "unsubscribe" => Request::Unsubscribe,
        "get" => Request::Get { key: a.key()? },
        "set" => {
            let key = a.key()?;
            let value = match a.required("value")? {
                Json::Bool(b) => Value::Bool(b),
                Json::Number(n) => match n.as_f64() {
                    Some(x) if x.is_finite() => Value::Number(x),
                    _ => return Err(a.bad("value", "number is not finite")),
                },
                Json::String(s) if s.len() <= MAX_TEXT_BYTES => Value::Text(s),
                Json::String(_) => {
                    return Err(a.bad(
                        "value",
                        format!("string longer than {MAX_TEXT_BYTES} bytes"),
                    ));
                }
                other => {
                    return Err(a.bad(
                        "value",
                        format!(
                            "must be a number, a boolean or a string, got {}",
                            kind_of(&other)
                        ),
                    ));
                }
            };
            Request::Set { key, value }
        }
        "subscribe" => {
            let rate_hz = match a.take("rate_hz") {
                None => SUBSCRIBE_DEFAULT_RATE_HZ,
                Some(Json::Number(n)) => match n.as_f64() {
                    Some(x) if (SUBSCRIBE_MIN_RATE_HZ..=SUBSCRIBE_MAX_RATE_HZ).contains(&x) => x,
                    _ => {
                        return Err(a.bad(
                            "rate_hz",
                            format!(
                                "must be in [{SUBSCRIBE_MIN_RATE_HZ}, {SUBSCRIBE_MAX_RATE_HZ}] Hz, got {n}"
                            ),
                        ));
                    }
                },
                Some(other) => {
                    return Err(a.bad(
                        "rate_hz",
                        format!("must be a number, got {}", kind_of(&other)),
                    ));
                }
            };
            Request::Subscribe { rate_hz }
        }
        "record" => match a.required("action")? {
            Json::String(s) if s == "start" => {
                let name = match a.required("name")? {
                    Json::String(n) => n,
                    other => {
                        return Err(
                            a.bad("name", format!("must be a string, got {}", kind_of(&other)))
                        );
                    }
                };
                check_recording_name(&name).map_err(|why| a.bad("name", why))?;
                Request::RecordStart { name }
            }
            Json::String(s) if s == "stop" => Request::RecordStop,
            other => {
                let got = match &other {
                    Json::String(s) => format!("\"{}\"", echo(s)),
                    o => kind_of(o).to_owned(),
                };
                return Err(a.bad(
                    "action",
                    format!("must be \"start\" or \"stop\", got {got}"),
                ));
            }
        },
        // COMMANDS and this match list the same names; a unit test checks it.
        _ => return Err(RequestError::UnknownCommand { cmd: echo(&cmd) }),
    };
    a.finish()?;
    Ok(req)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_command_parses() {
        for c in COMMANDS {
            let line = match c {
                "get" => r#"{"cmd":"get","key":"a.b"}"#.to_owned(),
                "set" => r#"{"cmd":"set","key":"a.b","value":1}"#.to_owned(),
                "record" => r#"{"cmd":"record","action":"stop"}"#.to_owned(),
                _ => format!(r#"{{"cmd":"{c}"}}"#),
            };
            let r = parse_request(line.as_bytes()).unwrap();
            assert_eq!(r.command(), c);
        }
    }

    #[test]
    fn keys() {
        for ok in ["a", "controller.k_v", "robot.ir.0_alpha"] {
            assert!(valid_key(ok), "{ok}");
        }
        for bad in ["", ".", "a.", ".a", "A.b", "a b", "a-b", &"x".repeat(129)] {
            assert!(!valid_key(bad), "{bad}");
        }
    }

    #[test]
    fn indexed_keys_are_valid() {
        for ok in ["robot.ir_sensors[0].alpha", "a[12][3].b", "x.y[7]"] {
            assert!(valid_key(ok), "{ok}");
            let line = format!(r#"{{"cmd":"set","key":"{ok}","value":1}}"#);
            assert!(parse_request(line.as_bytes()).is_ok(), "{ok}");
        }
        for bad in [
            "[0]",
            "a[]",
            "a[x]",
            "a[0",
            "a]0[",
            "a[0]b",
            "a[-1]",
            "a[1234567]",
            "a.[0]",
        ] {
            assert!(!valid_key(bad), "{bad}");
        }
    }

    #[test]
    fn record_names_stay_in_the_directory_and_actions_are_checked() {
        let start = |n: &str| {
            let line = serde_json::json!({"cmd": "record", "action": "start", "name": n});
            parse_request(line.to_string().as_bytes())
        };
        assert_eq!(
            start("kitchen 1.mcap").unwrap(),
            Request::RecordStart {
                name: "kitchen 1.mcap".into()
            }
        );
        let long = format!("{}.mcap", "a".repeat(251));
        for (bad, why) in [
            ("../x.mcap", "plain file name"),
            ("a/b.mcap", "plain file name"),
            ("x\0.mcap", "plain file name"),
            (".x.mcap", "start with '.'"),
            ("x.mcap.tmp", "end in .mcap"),
            (".mcap", "start with '.'"),
            (&long, "255 bytes"),
        ] {
            let e = start(bad).unwrap_err().to_string();
            assert!(
                e.contains("record: bad argument \"name\"") && e.contains(why),
                "{bad}: {e}"
            );
        }
        assert!(start(&format!("{}.mcap", "a".repeat(250))).is_ok());
        for (line, why) in [
            (r#"{"cmd":"record"}"#, "missing argument \"action\""),
            (r#"{"cmd":"record","action":"pause"}"#, "\"pause\""),
            (r#"{"cmd":"record","action":1}"#, "a number"),
            (
                r#"{"cmd":"record","action":"start"}"#,
                "missing argument \"name\"",
            ),
            (
                r#"{"cmd":"record","action":"start","name":7}"#,
                "must be a string",
            ),
            (
                r#"{"cmd":"record","action":"stop","name":"a.mcap"}"#,
                "name",
            ),
        ] {
            let e = parse_request(line.as_bytes()).unwrap_err().to_string();
            assert!(e.contains(why), "{line}: {e}");
        }
    }

    #[test]
    fn echo_truncates_on_char_boundaries() {
        let s = "é".repeat(100);
        let e = echo(&s);
        assert_eq!(e.chars().count(), ECHO_MAX_CHARS + 1);
        assert!(e.ends_with('…'));
        assert_eq!(echo("short"), "short");
    }

    #[test]
    fn cli_values() {
        assert_eq!(Value::from_cli("true"), Value::Bool(true));
        assert_eq!(Value::from_cli("2.5e-1"), Value::Number(0.25));
        assert_eq!(Value::from_cli("inf"), Value::Text("inf".into()));
        assert_eq!(Value::from_cli("NaN"), Value::Text("NaN".into()));
        assert_eq!(Value::from_cli("hw:1,0"), Value::Text("hw:1,0".into()));
    }
}
