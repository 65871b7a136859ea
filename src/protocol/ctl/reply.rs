//! Control-socket replies: `{"ok":true, …}` or `{"ok":false,"error":"…"}`,
//! one JSON object per line, built by the daemon and parsed by the client.
//!
//! Telemetry lines of a subscription are `ok` replies with an `"event"`
//! field (`{"ok":true,"event":"telemetry",…}`), so a client tells them from
//! the reply to its last request by that field alone.
//!
//! Invariants: [`Reply::to_line`] writes `"ok"` first and ends with one `\n`;
//! a payload key named `ok` is never written twice (the reply's own wins);
//! [`parse_reply`] accepts every line `to_line` writes and gives back an
//! equal [`Reply`]; it never panics on arbitrary bytes.

use serde_json::{Map, Value as Json};

use super::request::{RequestError, TopLevel, parse_top};

/// A reply or a telemetry event.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// Success, with the payload fields (may be empty).
    Ok(Map<String, Json>),
    /// Failure.
    Error {
        /// Human-readable message.
        message: String,
        /// Machine-readable tag ([`RequestError::code`]), when known.
        code: Option<String>,
    },
}

impl Reply {
    /// A success reply with these fields.
    pub fn ok(fields: Map<String, Json>) -> Reply {
        Reply::Ok(fields)
    }

    /// A success reply without fields.
    pub(crate) fn ok_empty() -> Reply {
        Reply::Ok(Map::new())
    }

    /// A failure reply.
    pub fn error(message: impl Into<String>) -> Reply {
        Reply::Error {
            message: message.into(),
            code: None,
        }
    }

    /// A failure reply with a machine-readable code.
    pub fn error_with_code(message: impl Into<String>, code: &str) -> Reply {
        Reply::Error {
            message: message.into(),
            code: Some(code.to_owned()),
        }
    }

    /// The reply to a request that could not be parsed.
    pub fn from_request_error(e: &RequestError) -> Reply {
        Reply::error_with_code(e.to_string(), e.code())
    }

    /// A telemetry line: an `ok` reply whose `event` field is `name`.
    pub(crate) fn event(name: &str, mut fields: Map<String, Json>) -> Reply {
        fields.insert("event".into(), Json::String(name.into()));
        Reply::Ok(fields)
    }

    /// Whether this is a success.
    pub(crate) fn is_ok(&self) -> bool {
        matches!(self, Reply::Ok(_))
    }

    #[cfg(test)]
    /// The event name of a telemetry line.
    pub(crate) fn event_name(&self) -> Option<&str> {
        match self {
            Reply::Ok(m) => m.get("event").and_then(Json::as_str),
            Reply::Error { .. } => None,
        }
    }

    /// The reply as one JSON line with its newline.
    pub fn to_line(&self) -> String {
        let mut s = String::with_capacity(64);
        match self {
            Reply::Ok(fields) => {
                s.push_str("{\"ok\":true");
                for (k, v) in fields {
                    if k == "ok" {
                        continue;
                    }
                    push_pair(&mut s, k, v);
                }
            }
            Reply::Error { message, code } => {
                s.push_str("{\"ok\":false");
                push_pair(&mut s, "error", &Json::String(message.clone()));
                if let Some(c) = code {
                    push_pair(&mut s, "code", &Json::String(c.clone()));
                }
            }
        }
        s.push_str("}\n");
        s
    }
}

fn push_pair(s: &mut String, k: &str, v: &Json) {
    s.push(',');
    // Serialising a string or a Value into a String cannot fail.
    s.push_str(&Json::String(k.to_owned()).to_string());
    s.push(':');
    s.push_str(&v.to_string());
}

/// Why a reply line could not be understood (the client's side).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// Not a JSON object line (UTF-8, syntax, type, duplicate key).
    #[error("malformed reply: {0}")]
    Malformed(String),
    /// No boolean `ok` field.
    #[error("reply has no boolean \"ok\" field")]
    MissingOk,
    /// `ok` is false but there is no string `error`.
    #[error("failure reply has no string \"error\" field")]
    MissingError,
}

/// Parses a reply line.
pub fn parse_reply(line: &[u8]) -> Result<Reply, ReplyError> {
    let pairs = match parse_top(line) {
        Ok(TopLevel::Object(p)) => p,
        Ok(TopLevel::Duplicate(k)) => {
            return Err(ReplyError::Malformed(format!("duplicate key \"{k}\"")));
        }
        Ok(TopLevel::Other(found)) => {
            return Err(ReplyError::Malformed(format!(
                "expected an object, got {found}"
            )));
        }
        Err(e) => return Err(ReplyError::Malformed(e.to_string())),
    };
    let mut fields: Map<String, Json> = pairs.into_iter().collect();
    let ok = match fields.remove("ok") {
        Some(Json::Bool(b)) => b,
        _ => return Err(ReplyError::MissingOk),
    };
    if ok {
        return Ok(Reply::Ok(fields));
    }
    let message = match fields.remove("error") {
        Some(Json::String(m)) => m,
        _ => return Err(ReplyError::MissingError),
    };
    // A code that is not a string is not one we wrote: ignore it.
    let code = match fields.remove("code") {
        Some(Json::String(c)) => Some(c),
        _ => None,
    };
    Ok(Reply::Error { message, code })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn lines_put_ok_first() {
        let mut m = Map::new();
        m.insert("state".into(), json!("disarmed"));
        m.insert("ok".into(), json!(false));
        assert_eq!(
            Reply::ok(m).to_line(),
            "{\"ok\":true,\"state\":\"disarmed\"}\n"
        );
        assert_eq!(
            Reply::error("no \"x\"").to_line(),
            "{\"ok\":false,\"error\":\"no \\\"x\\\"\"}\n"
        );
        assert_eq!(Reply::ok_empty().to_line(), "{\"ok\":true}\n");
    }

    #[test]
    fn events_are_marked() {
        let r = Reply::event("telemetry", Map::new());
        assert_eq!(r.event_name(), Some("telemetry"));
        let back = parse_reply(r.to_line().as_bytes()).unwrap();
        assert_eq!(back, r);
        assert_eq!(Reply::ok_empty().event_name(), None);
    }

    #[test]
    fn bad_replies() {
        assert_eq!(parse_reply(b"{\"state\":1}"), Err(ReplyError::MissingOk));
        assert_eq!(parse_reply(b"{\"ok\":\"yes\"}"), Err(ReplyError::MissingOk));
        assert_eq!(
            parse_reply(b"{\"ok\":false}"),
            Err(ReplyError::MissingError)
        );
        assert!(matches!(parse_reply(b"[1]"), Err(ReplyError::Malformed(_))));
        assert!(matches!(
            parse_reply(b"{\"ok\":true,\"ok\":false}"),
            Err(ReplyError::Malformed(_))
        ));
    }
}
