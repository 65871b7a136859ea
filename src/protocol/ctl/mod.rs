//! The control socket's wire protocol, pure part: requests,
//! replies and line framing. The daemon's tokio server and `phonotaxis ctl`
//! both build on it.
//!
//! Protocol: a Unix stream socket carrying one JSON object per line, each
//! way. A request is `{"cmd": "<command>", <arguments>}`; a reply is
//! `{"ok": true, …}` or `{"ok": false, "error": "<message>", "code": "<tag>"}`.
//! Lines are at most [`MAX_LINE_BYTES`] (64 KiB) long without their newline;
//! a trailing `\r` is ignored.
//!
//! | cmd           | arguments                                   |
//! |---------------|---------------------------------------------|
//! | `status`      | —                                           |
//! | `start`       | —                                           |
//! | `stop`        | —                                           |
//! | `estop`       | —                                           |
//! | `get`         | `key`: dotted key, e.g. `"controller.k_v"`  |
//! | `set`         | `key`, `value`: number, boolean or string   |
//! | `reload`      | —                                           |
//! | `save`        | —                                           |
//! | `subscribe`   | `rate_hz` (optional, 0.1–100, default 10)   |
//! | `unsubscribe` | —                                           |
//!
//! Invariants: parsing never panics on any bytes; a request with an unknown
//! or misspelt argument is refused, never half-applied; the framer's memory
//! is bounded by the line limit.

mod framer;
mod reply;
mod request;

pub use framer::{LineFramer, LineTooLong, MAX_LINE_BYTES};
pub use reply::{Reply, ReplyError, parse_reply};
pub use request::{
    COMMANDS, ECHO_MAX_CHARS, MAX_KEY_BYTES, MAX_TEXT_BYTES, Request, RequestError,
    SUBSCRIBE_DEFAULT_RATE_HZ, SUBSCRIBE_MAX_RATE_HZ, SUBSCRIBE_MIN_RATE_HZ, Value, parse_request,
};
