//! The Foxglove live view. A WebSocket client (written here
//! from RFC 6455, independent of the server's framing code) does the
//! `foxglove.websocket.v1` handshake, reads `serverInfo` and `advertise`,
//! subscribes to every channel, and receives at least one message on each
//! channel the daemon's ticks, frames and estimates feed, with the
//! subscription id and the log time in the binary header.

#![allow(clippy::unwrap_used)]

use phonotaxis::clock::Time;
use phonotaxis::daemon::logic::control::ControlStatus;
use phonotaxis::daemon::logic::sensors::SensorSnapshot;
use phonotaxis::daemon::logic::state::Faults;
use phonotaxis::localize::Estimate;
use phonotaxis::pilot::PilotStatus;
use phonotaxis::protocol::can::{CanConfig, CanProfile, Frame, WireMode};
use phonotaxis::record::TickRecord;
use phonotaxis::record::live::spawn_live;
use phonotaxis::record::recorder::{RecorderOptions, RecorderStats, file_sink, spawn_recorder};
use phonotaxis::record::tap::CanEvent;
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn read_frame(s: &mut TcpStream) -> (u8, Vec<u8>) {
    let mut h = [0u8; 2];
    s.read_exact(&mut h).unwrap();
    assert_eq!(h[1] & 0x80, 0, "server frames are not masked");
    let mut len = u64::from(h[1] & 0x7F);
    if len == 126 {
        let mut b = [0u8; 2];
        s.read_exact(&mut b).unwrap();
        len = u64::from(u16::from_be_bytes(b));
    } else if len == 127 {
        let mut b = [0u8; 8];
        s.read_exact(&mut b).unwrap();
        len = u64::from_be_bytes(b);
    }
    let mut p = vec![0u8; len as usize];
    s.read_exact(&mut p).unwrap();
    (h[0] & 0x0F, p)
}

fn send_text(s: &mut TcpStream, text: &str) {
    let mask = [0x12u8, 0x34, 0x56, 0x78];
    let p = text.as_bytes();
    let mut f = vec![0x81u8];
    assert!(p.len() < 65_536);
    if p.len() < 126 {
        f.push(0x80 | p.len() as u8);
    } else {
        f.push(0x80 | 126);
        f.extend_from_slice(&(p.len() as u16).to_be_bytes());
    }
    f.extend_from_slice(&mask);
    f.extend(p.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
    s.write_all(&f).unwrap();
}

fn tick(i: u64) -> TickRecord {
    let t = Time::from_nanos(1_000_000_000 + i * 5_000_000);
    let frames = CanProfile::from_config(&CanConfig::default())
        .unwrap()
        .encode_setpoint(0.0, 0.0, WireMode::Disarmed)
        .unwrap();
    let status = ControlStatus {
        t,
        tick: i,
        estimate: Some(Estimate {
            t,
            itd_s: 1e-4,
            bearing_rad: 0.3,
            level_db: -30.0,
            distance_m: Some(1.0),
            confidence: 0.9,
            coherence: 0.9,
            direct_fraction: 1.0,
            valid: true,
            invalid_reason: None,
        }),
        ..ControlStatus::default()
    };
    TickRecord {
        now: t,
        command: None,
        tx_failed: false,
        extra_faults: Faults::NONE,
        port_replaced: false,
        config_changed: false,
        sensors: SensorSnapshot::default(),
        estimate_t: Some(t),
        status,
        pilot: PilotStatus::default(),
        frames,
    }
}

#[test]
fn foxglove_ws_handshake_advertise_subscribe_and_a_message_per_channel() {
    let live = spawn_live("127.0.0.1:0".parse().unwrap()).unwrap();
    let mut rec = spawn_recorder(
        RecorderOptions {
            max_file_bytes: u64::MAX,
            open: file_sink(),
            live: Some(live.tx.clone()),
        },
        Arc::new(RecorderStats::default()),
    )
    .unwrap();

    let mut s = TcpStream::connect(live.addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let key = "dGhlIHNhbXBsZSBub25jZQ==";
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
    )
    .unwrap();
    let mut resp = Vec::new();
    while !resp.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        s.read_exact(&mut b).unwrap();
        resp.push(b[0]);
    }
    let resp = String::from_utf8(resp).unwrap();
    assert!(resp.starts_with("HTTP/1.1 101"), "{resp}");
    // RFC 6455's own example of the accept key.
    assert!(
        resp.contains("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo="),
        "{resp}"
    );
    assert!(
        resp.contains("Sec-WebSocket-Protocol: foxglove.websocket.v1"),
        "{resp}"
    );

    let (op, p) = read_frame(&mut s);
    assert_eq!(op, 1);
    let info: Value = serde_json::from_slice(&p).unwrap();
    assert_eq!(info["op"], "serverInfo");
    let (op, p) = read_frame(&mut s);
    assert_eq!(op, 1);
    let adv: Value = serde_json::from_slice(&p).unwrap();
    assert_eq!(adv["op"], "advertise");
    let mut topic_of = BTreeMap::new();
    let mut subs = Vec::new();
    for (k, c) in adv["channels"].as_array().unwrap().iter().enumerate() {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        assert!(serde_json::from_str::<Value>(c["schema"].as_str().unwrap()).is_ok());
        topic_of.insert(100 + k as u64, c["topic"].as_str().unwrap().to_owned());
        subs.push(json!({"id": 100 + k, "channelId": c["id"]}));
    }
    assert!(topic_of.values().any(|t| t == "/tf"));
    send_text(
        &mut s,
        &json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    );
    std::thread::sleep(Duration::from_millis(200));

    let want: BTreeSet<&str> = [
        "/replay/tick",
        "/can/tx",
        "/can/rx",
        "/control",
        "/safety",
        "/localizer/estimate",
        "/ir",
        "/tf",
        "/scene",
    ]
    .into_iter()
    .collect();
    let mut seen = BTreeSet::new();
    let end = Instant::now() + Duration::from_secs(20);
    let mut i = 0;
    while seen.len() < want.len() {
        assert!(Instant::now() < end, "saw only {seen:?}");
        for _ in 0..10 {
            let r = tick(i);
            rec.can
                .push(CanEvent::Rx(Frame::standard(0x101, &[9]).unwrap(), r.now));
            rec.tick.push(&r, None);
            i += 1;
        }
        s.set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        loop {
            let mut h = [0u8; 1];
            match s.peek(&mut h) {
                Ok(n) if n > 0 => {}
                _ => break,
            }
            let (op, p) = read_frame(&mut s);
            assert_eq!(op, 2, "message data is binary");
            assert_eq!(p[0], 1, "opcode MessageData");
            let sub = u64::from(u32::from_le_bytes(p[1..5].try_into().unwrap()));
            let t_ns = u64::from_le_bytes(p[5..13].try_into().unwrap());
            let topic = topic_of.get(&sub).expect("a subscription we made");
            let body: Value = serde_json::from_slice(&p[13..]).unwrap();
            if let Some(ts) = body.get("timestamp") {
                let ns = ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap();
                assert_eq!(ns, t_ns, "{topic}");
            }
            seen.insert(topic.clone());
        }
    }
    for w in want {
        assert!(seen.contains(w), "{w}");
    }
}
