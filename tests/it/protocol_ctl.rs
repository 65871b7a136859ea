//! The control-socket protocol: a bad-input suite for the request parser,
//! the framer's limits, reply lines, and property tests (round trips,
//! arbitrary bytes never panic, chunking does not change the lines).

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::protocol::ctl::{
    LineFramer, LineTooLong, MAX_LINE_BYTES, Reply, ReplyError, Request, RequestError, Value,
    parse_reply, parse_request,
};
use proptest::prelude::*;
use serde_json::{Map, Value as Json, json};

fn err(line: &str) -> RequestError {
    match parse_request(line.as_bytes()) {
        Err(e) => e,
        Ok(r) => panic!("{line:?} parsed as {r:?}"),
    }
}

#[test]
fn good_requests() {
    let cases: [(&str, Request); 12] = [
        (r#"{"cmd":"status"}"#, Request::Status),
        (r#"  {"cmd" : "start"}  "#, Request::Start),
        ("{\"cmd\":\"stop\"}\r\n", Request::Stop),
        (r#"{"cmd":"estop"}"#, Request::Estop),
        (
            r#"{"cmd":"get","key":"controller.k_v"}"#,
            Request::Get {
                key: "controller.k_v".into(),
            },
        ),
        (
            r#"{"key":"controller.k_v","value":5,"cmd":"set"}"#,
            Request::Set {
                key: "controller.k_v".into(),
                value: Value::Number(5.0),
            },
        ),
        (
            r#"{"cmd":"set","key":"daemon.autostart","value":true}"#,
            Request::Set {
                key: "daemon.autostart".into(),
                value: Value::Bool(true),
            },
        ),
        (
            r#"{"cmd":"set","key":"audio.device","value":"hw:1,0"}"#,
            Request::Set {
                key: "audio.device".into(),
                value: Value::Text("hw:1,0".into()),
            },
        ),
        (r#"{"cmd":"reload"}"#, Request::Reload),
        (r#"{"cmd":"save"}"#, Request::Save),
        (
            r#"{"cmd":"subscribe","rate_hz":2.5}"#,
            Request::Subscribe { rate_hz: 2.5 },
        ),
        (
            r#"{"cmd":"subscribe"}"#,
            Request::Subscribe { rate_hz: 10.0 },
        ),
    ];
    for (line, want) in cases {
        assert_eq!(parse_request(line.as_bytes()), Ok(want), "{line}");
    }
}

#[test]
fn bad_input_suite() {
    // (line, code, a fragment the message must contain)
    let cases: &[(&[u8], &str, &str)] = &[
        (b"\xff\xfe{}", "not_utf8", "offset 0"),
        (b"{\"cmd\":\"st\xc3\x28\"}", "not_utf8", "offset 10"),
        (b"", "empty", "one JSON object per line"),
        (b"   \t", "empty", "empty request"),
        (b"{\"cmd\":\"status\"", "bad_json", "line 1 column"),
        (b"{cmd:status}", "bad_json", "key must be a string"),
        (
            b"{\"cmd\":\"status\"} {}",
            "bad_json",
            "trailing characters",
        ),
        (b"{\"cmd\":\"status\",}", "bad_json", "trailing comma"),
        (b"[\"status\"]", "not_object", "got an array"),
        (b"\"status\"", "not_object", "got a string"),
        (b"42", "not_object", "got a number"),
        (b"null", "not_object", "got null"),
        (b"{}", "missing_cmd", "no \"cmd\""),
        (b"{\"command\":\"status\"}", "missing_cmd", "no \"cmd\""),
        (b"{\"cmd\":7}", "bad_cmd", "got a number"),
        (b"{\"cmd\":[\"status\"]}", "bad_cmd", "got an array"),
        (
            b"{\"cmd\":\"statsu\"}",
            "unknown_command",
            "unknown command \"statsu\"; commands: status, start",
        ),
        (b"{\"cmd\":\"STATUS\"}", "unknown_command", "STATUS"),
        (
            b"{\"cmd\":\"status\",\"cmd\":\"estop\"}",
            "duplicate_key",
            "duplicate key \"cmd\"",
        ),
        (
            b"{\"cmd\":\"get\"}",
            "missing_argument",
            "get: missing argument \"key\"",
        ),
        (
            b"{\"cmd\":\"get\",\"key\":3}",
            "bad_argument",
            "get: bad argument \"key\": must be a string",
        ),
        (
            b"{\"cmd\":\"get\",\"key\":\"Controller.K\"}",
            "bad_argument",
            "not a dotted key",
        ),
        (
            b"{\"cmd\":\"get\",\"key\":\"a..b\"}",
            "bad_argument",
            "\"key\"",
        ),
        (
            b"{\"cmd\":\"get\",\"key\":\"a.b\",\"keyy\":1}",
            "unexpected_argument",
            "get: unexpected argument \"keyy\"",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\"}",
            "missing_argument",
            "set: missing argument \"value\"",
        ),
        (
            b"{\"cmd\":\"set\",\"value\":1}",
            "missing_argument",
            "\"key\"",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\",\"value\":null}",
            "bad_argument",
            "got null",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\",\"value\":[1,2]}",
            "bad_argument",
            "got an array",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\",\"value\":{\"x\":1}}",
            "bad_argument",
            "got an object",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\",\"value\":1e999}",
            "bad_json",
            "number out of range",
        ),
        (
            b"{\"cmd\":\"set\",\"key\":\"a.b\",\"value\":NaN}",
            "bad_json",
            "",
        ),
        (
            b"{\"cmd\":\"subscribe\",\"rate_hz\":0}",
            "bad_argument",
            "rate_hz\": must be in [0.1, 100] Hz, got 0",
        ),
        (
            b"{\"cmd\":\"subscribe\",\"rate_hz\":1000}",
            "bad_argument",
            "got 1000",
        ),
        (
            b"{\"cmd\":\"subscribe\",\"rate_hz\":-5}",
            "bad_argument",
            "got -5",
        ),
        (
            b"{\"cmd\":\"subscribe\",\"rate_hz\":\"fast\"}",
            "bad_argument",
            "must be a number, got a string",
        ),
        (
            b"{\"cmd\":\"subscribe\",\"rate\":5}",
            "unexpected_argument",
            "\"rate\"",
        ),
        (
            b"{\"cmd\":\"status\",\"verbose\":true}",
            "unexpected_argument",
            "status: unexpected argument \"verbose\"",
        ),
        (
            b"{\"cmd\":\"estop\",\"now\":1}",
            "unexpected_argument",
            "estop",
        ),
    ];
    for &(line, code, fragment) in cases {
        let e = match parse_request(line) {
            Err(e) => e,
            Ok(r) => panic!("{:?} parsed as {r:?}", String::from_utf8_lossy(line)),
        };
        assert_eq!(e.code(), code, "{:?}: {e}", String::from_utf8_lossy(line));
        let msg = e.to_string();
        assert!(
            msg.contains(fragment),
            "{:?}: {msg}",
            String::from_utf8_lossy(line)
        );
        // Every error becomes a well-formed failure reply.
        let reply = Reply::from_request_error(&e);
        let back = parse_reply(reply.to_line().as_bytes()).unwrap();
        assert_eq!(
            back,
            Reply::Error {
                message: msg,
                code: Some(code.into())
            }
        );
    }
}

#[test]
fn long_user_text_is_not_echoed_in_full() {
    let cmd = "x".repeat(10_000);
    let msg = err(&format!("{{\"cmd\":\"{cmd}\"}}")).to_string();
    assert!(msg.len() < 300, "{}", msg.len());
    let arg = "y".repeat(10_000);
    let msg = err(&format!("{{\"cmd\":\"status\",\"{arg}\":1}}")).to_string();
    assert!(msg.len() < 300, "{}", msg.len());
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let deep = format!(
        "{{\"cmd\":\"set\",\"key\":\"a\",\"value\":{}{}}}",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    // Over 64 KiB: refused before parsing.
    assert_eq!(err(&deep).code(), "line_too_long");
    let deep = format!(
        "{{\"cmd\":\"set\",\"key\":\"a\",\"value\":{}{}}}",
        "[".repeat(5_000),
        "]".repeat(5_000)
    );
    assert_eq!(err(&deep).code(), "bad_json");
}

#[test]
fn requests_serialise_to_one_line() {
    let r = Request::Set {
        key: "controller.k_v".into(),
        value: Value::Number(0.1),
    };
    assert_eq!(
        r.to_line(),
        "{\"cmd\":\"set\",\"key\":\"controller.k_v\",\"value\":0.1}\n"
    );
    // A NaN has no JSON form: it goes out as null and the server refuses it.
    let bad = Request::Set {
        key: "a.b".into(),
        value: Value::Number(f64::NAN),
    };
    assert_eq!(
        parse_request(bad.to_line().as_bytes()).unwrap_err().code(),
        "bad_argument"
    );
}

#[test]
fn framer_limit_is_64_kib_and_it_resyncs() {
    let mut f = LineFramer::new();
    let prefix = "{\"cmd\":\"set\",\"key\":\"a\",\"value\":\"";
    let ok_line = format!(
        "{prefix}{}\"}}",
        "v".repeat(MAX_LINE_BYTES - prefix.len() - 2)
    );
    assert_eq!(ok_line.len(), MAX_LINE_BYTES);
    let mut stream = Vec::new();
    stream.extend_from_slice(ok_line.as_bytes());
    stream.push(b'\n');
    stream.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES + 1));
    stream.push(b'\n');
    stream.extend_from_slice(b"{\"cmd\":\"status\"}\n");
    let mut out = Vec::new();
    for chunk in stream.chunks(4096) {
        let mut rest = chunk;
        while let Some(l) = f.next_line(&mut rest) {
            out.push(l.map(|l| l.len()));
        }
    }
    assert_eq!(
        out,
        [
            Ok(MAX_LINE_BYTES),
            Err(LineTooLong {
                limit: MAX_LINE_BYTES
            }),
            Ok(16)
        ]
    );
    // The long-but-legal line is a valid request whose value is too long.
    assert_eq!(err(&ok_line).code(), "bad_argument");
}

#[test]
fn replies() {
    let mut m = Map::new();
    m.insert("state".into(), json!("fault"));
    m.insert("reason".into(), json!("ir timeout"));
    m.insert("bearing_rad".into(), json!(0.25));
    let r = Reply::ok(m.clone());
    let line = r.to_line();
    assert!(line.starts_with("{\"ok\":true,"));
    assert!(line.ends_with("}\n") && line.matches('\n').count() == 1);
    assert_eq!(parse_reply(line.as_bytes()), Ok(Reply::Ok(m)));
    assert_eq!(
        parse_reply(b"{\"ok\":false,\"error\":\"unknown key\"}\n"),
        Ok(Reply::error("unknown key"))
    );
    assert!(matches!(
        parse_reply(b"\xff"),
        Err(ReplyError::Malformed(_))
    ));
}

fn key() -> impl Strategy<Value = String> {
    "[a-z0-9_]{1,12}(\\.[a-z0-9_]{1,12}){0,3}"
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<f64>()
            .prop_filter("finite", |x| x.is_finite())
            .prop_map(Value::Number),
        any::<i32>().prop_map(|i| Value::Number(f64::from(i))),
        any::<bool>().prop_map(Value::Bool),
        ".{0,40}".prop_map(Value::Text),
    ]
}

fn request() -> impl Strategy<Value = Request> {
    prop_oneof![
        Just(Request::Status),
        Just(Request::Start),
        Just(Request::Stop),
        Just(Request::Estop),
        Just(Request::Reload),
        Just(Request::Save),
        Just(Request::Unsubscribe),
        key().prop_map(|key| Request::Get { key }),
        (key(), value()).prop_map(|(key, value)| Request::Set { key, value }),
        (0.1f64..=100.0).prop_map(|rate_hz| Request::Subscribe { rate_hz }),
        Just(Request::RecordStop),
        "[a-zA-Z0-9_ -][a-zA-Z0-9._ -]{0,30}".prop_map(|n| Request::RecordStart {
            name: format!("{n}.mcap")
        }),
    ]
}

fn json_scalar() -> impl Strategy<Value = Json> {
    prop_oneof![
        Just(Json::Null),
        any::<bool>().prop_map(Json::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        any::<f64>()
            .prop_filter("finite", |x| x.is_finite())
            .prop_map(|x| json!(x)),
        ".{0,20}".prop_map(Json::String),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn requests_round_trip(r in request()) {
        let line = r.to_line();
        prop_assert!(line.ends_with('\n'));
        prop_assert_eq!(line.matches('\n').count(), 1);
        prop_assert_eq!(parse_request(line.as_bytes()), Ok(r));
    }

    #[test]
    fn replies_round_trip(fields in proptest::collection::btree_map("[a-z_]{1,8}", json_scalar(), 0..6), error in ".{0,40}") {
        let mut m: Map<String, Json> = fields.into_iter().collect();
        m.remove("ok");
        let r = Reply::ok(m);
        prop_assert_eq!(parse_reply(r.to_line().as_bytes()), Ok(r));
        let e = Reply::error_with_code(error, "bad_json");
        prop_assert_eq!(parse_reply(e.to_line().as_bytes()), Ok(e));
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = parse_request(&bytes);
        let _ = parse_reply(&bytes);
        let mut f = LineFramer::with_limit(64);
        let mut rest = &bytes[..];
        while let Some(l) = f.next_line(&mut rest) {
            if let Ok(l) = l {
                let _ = parse_request(l);
            }
        }
        let _ = f.finish();
    }

    #[test]
    fn json_shaped_garbage_never_panics(
        parts in proptest::collection::vec(prop_oneof![
            Just("{"), Just("}"), Just("["), Just("]"), Just(","), Just(":"), Just("\"cmd\""),
            Just("\"set\""), Just("\"key\""), Just("\"value\""), Just("\"rate_hz\""), Just("1e308"),
            Just("-0"), Just("null"), Just("true"), Just("\"\\u0000\""), Just("\"\\ud800\""),
        ], 0..30)
    ) {
        let line: String = parts.concat();
        let _ = parse_request(line.as_bytes());
        let _ = parse_reply(line.as_bytes());
    }

    #[test]
    fn chunking_does_not_change_the_lines(
        lines in proptest::collection::vec("[ -~]{0,40}", 0..8),
        cuts in proptest::collection::vec(0usize..400, 0..10),
        limit in 1usize..48,
        crlf in any::<bool>(),
    ) {
        let nl = if crlf { "\r\n" } else { "\n" };
        let stream: String = lines.iter().map(|l| format!("{l}{nl}")).collect();
        let bytes = stream.as_bytes();
        // Reference: split and judge each line on its own.
        let want: Vec<Result<Vec<u8>, LineTooLong>> = lines
            .iter()
            .map(|l| if l.len() > limit { Err(LineTooLong { limit }) } else { Ok(l.as_bytes().to_vec()) })
            .collect();
        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(bytes.len())).collect();
        cuts.push(0);
        cuts.push(bytes.len());
        cuts.sort_unstable();
        let mut f = LineFramer::with_limit(limit);
        let mut got = Vec::new();
        for w in cuts.windows(2) {
            let mut rest = &bytes[w[0]..w[1]];
            while let Some(l) = f.next_line(&mut rest) {
                got.push(l.map(<[u8]>::to_vec));
            }
            prop_assert!(rest.is_empty());
            prop_assert!(f.pending() <= limit + 1);
        }
        prop_assert_eq!(got, want);
        prop_assert_eq!(f.finish(), None);
    }
}
