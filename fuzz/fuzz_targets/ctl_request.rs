//! Fuzzes the control-socket protocol: the line framer, the request parser
//! and the reply parser.
//!
//! Input: byte 0 sets the framer's chunk size; the rest is the byte stream a
//! client sends. Nothing may panic; every request that parses must survive
//! `to_line` → `parse_request` unchanged, and every reply that parses must
//! survive `to_line` → `parse_reply` unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use phonotaxis::protocol::ctl::{LineFramer, parse_reply, parse_request};

fn check(line: &[u8]) {
    if let Ok(r) = parse_request(line) {
        assert_eq!(
            parse_request(r.to_line().as_bytes()),
            Ok(r.clone()),
            "{r:?}"
        );
    }
    if let Ok(r) = parse_reply(line) {
        assert_eq!(parse_reply(r.to_line().as_bytes()), Ok(r.clone()), "{r:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, stream)) = data.split_first() else {
        return;
    };
    check(stream);
    let mut framer = LineFramer::with_limit(256);
    let step = usize::from(sel).max(1);
    for chunk in stream.chunks(step) {
        let mut rest = chunk;
        while let Some(line) = framer.next_line(&mut rest) {
            if let Ok(l) = line {
                assert!(l.len() <= 256);
                check(l);
            }
        }
        assert!(rest.is_empty());
        assert!(framer.pending() <= 257);
    }
    if let Some(l) = framer.finish() {
        check(l);
    }
});
