//! The daemon in-process (real threads, real socket, in-memory CAN bus):
//! the control-socket protocol, its bad-input suite, tuning, save/reload,
//! and shutdown. None of the bad inputs may disturb the control loop.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::daemon_support;

use daemon_support::{CONFIG, Client, Daemon, STILL_WITHOUT_SOUND};
use phonotaxis::protocol::can::{Frame, WireMode};
use serde_json::Value;
use std::io::Read;
use std::time::Duration;

#[test]
fn start_stop_status_and_shutdown_leaves_zero_on_the_bus() {
    let d = Daemon::start();
    let s = d.wait_status(5.0, |s| {
        s["active_faults"].as_array().is_some_and(|a| a.is_empty())
    });
    assert_eq!(s["ok"], true);
    assert_eq!(s["state"], "disarmed");
    let mut c = d.client();
    let r = d.start_robot(&mut c, 5.0);
    assert_eq!(r, serde_json::json!({"ok": true, "state": "running"}));
    d.wait_status(2.0, |s| s["state"] == "running");
    let r = c.request(r#"{"cmd":"stop"}"#);
    assert_eq!(r["ok"], true);
    d.wait_status(2.0, |s| s["state"] == "disarmed");
    let r = c.request(r#"{"cmd":"estop"}"#);
    assert_eq!(r["state"], "estop");
    let sent = d.ticks();
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(
        setpoints.len() as u64 >= sent,
        "a setpoint every tick: {} < {sent}",
        setpoints.len()
    );
    let last = setpoints.last().unwrap();
    assert_eq!((last.1, last.2), (0.0, 0.0));
    assert!(setpoints.iter().any(|s| s.0 == WireMode::Estop));
}

#[test]
fn bad_requests_get_clear_errors_and_the_connection_survives() {
    let d = Daemon::start();
    let before = d.ticks();
    let mut c = d.client();
    let cases: &[(&str, &str)] = &[
        ("{not json", "json"),
        ("[1,2,3]", "object"),
        (r#"{"nocmd": 1}"#, "cmd"),
        (r#"{"cmd": "fly"}"#, "fly"),
        (r#"{"cmd": 7}"#, "cmd"),
        (r#"{"cmd": "get"}"#, "key"),
        (r#"{"cmd": "set", "key": "controller.k_v"}"#, "value"),
        (
            r#"{"cmd": "set", "key": "controller.k_v", "value": "fast"}"#,
            "controller.k_v",
        ),
        (
            r#"{"cmd": "set", "key": "controller.k_v", "value": -3}"#,
            "controller.k_v",
        ),
        (
            r#"{"cmd": "set", "key": "control.rate_hz", "value": 100}"#,
            "restart",
        ),
        (
            r#"{"cmd": "set", "key": "no.such", "value": 1}"#,
            "unknown key",
        ),
        (r#"{"cmd": "status", "extra": 1}"#, "extra"),
        (r#"{"cmd": "subscribe", "rate_hz": 1e9}"#, "rate_hz"),
    ];
    for (line, needle) in cases {
        let r = c.request(line);
        assert_eq!(r["ok"], false, "{line} -> {r}");
        let msg = r["error"].as_str().unwrap().to_lowercase();
        assert!(msg.contains(&needle.to_lowercase()), "{line} -> {msg}");
    }
    // Not UTF-8.
    c.send_raw(b"\xff\xfe\n");
    assert_eq!(c.read_reply()["ok"], false);
    // A line over 64 KiB: one error, then the connection works again.
    let mut long = vec![b'x'; 70 * 1024];
    long.push(b'\n');
    c.send_raw(&long);
    let r = c.read_reply();
    assert_eq!(r["ok"], false);
    assert_eq!(r["code"], "line_too_long");
    assert_eq!(c.request(r#"{"cmd":"status"}"#)["ok"], true);
    // The loop kept ticking through all of it, and nothing moved.
    d.wait_status(5.0, |s| s["loop"]["ticks"].as_u64().unwrap_or(0) > before);
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(
        setpoints
            .iter()
            .all(|s| s.0 == WireMode::Disarmed && s.1 == 0.0 && s.2 == 0.0)
    );
}

#[test]
fn set_get_save_and_reload_keep_the_file_valid_and_commented() {
    let d = Daemon::start();
    let mut c = d.client();
    let r = c.request(r#"{"cmd":"set","key":"controller.k_v","value":4}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["value"], 4.0);
    assert_eq!(
        c.request(r#"{"cmd":"get","key":"controller.k_v"}"#)["value"],
        4.0
    );
    let r = c.request(r#"{"cmd":"save"}"#);
    assert_eq!(r["ok"], true, "{r}");
    let text = std::fs::read_to_string(&d.config_path).unwrap();
    assert!(
        text.contains("# the gain") && text.contains("k_v = 4.0"),
        "{text}"
    );
    // A broken file: reload refuses and the old value stays.
    std::fs::write(&d.config_path, "[controller]\nk_v = \"x\"\n").unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], false);
    assert!(
        r["error"].as_str().unwrap().contains("controller.k_v"),
        "{r}"
    );
    assert_eq!(
        c.request(r#"{"cmd":"get","key":"controller.k_v"}"#)["value"],
        4.0
    );
    // A good file: reload applies it.
    std::fs::write(
        &d.config_path,
        daemon_support::CONFIG.replace("k_v = 5.0", "k_v = 6.5"),
    )
    .unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["applied"], serde_json::json!(["controller.k_v"]));
    assert_eq!(
        c.request(r#"{"cmd":"get","key":"controller.k_v"}"#)["value"],
        6.5
    );
    d.stop().0.unwrap();
}

#[test]
fn too_many_clients_and_a_stuck_subscriber_do_not_disturb_the_loop() {
    let d = Daemon::start();
    // max_clients = 4 in the test config: hold four, the fifth is refused.
    let held: Vec<Client> = (0..4).map(|_| d.client()).collect();
    let mut fifth = d.client();
    let mut line = String::new();
    fifth
        .stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    fifth.stream.read_to_string(&mut line).unwrap();
    let v: Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(v["code"], "too_many_clients");
    drop(held);
    std::thread::sleep(Duration::from_millis(100));
    // A subscriber at 100 Hz that never reads: dropped by the write deadline.
    let mut stuck = d.client();
    stuck.send_raw(b"{\"cmd\":\"subscribe\",\"rate_hz\":100}\n");
    let before = d.ticks();
    let s = d.wait_status(20.0, |s| {
        s["socket"]["slow_clients"].as_u64() >= Some(1)
            || s["socket"]["connections"]
                .as_u64()
                .is_some_and(|n| n > 1000)
    });
    assert!(s["socket"]["slow_clients"].as_u64().unwrap() >= 1, "{s}");
    assert!(d.ticks() > before + 20, "the loop kept its rate");
    d.stop().0.unwrap();
}

#[test]
fn garbage_frames_are_counted_and_never_move_the_robot() {
    let d = Daemon::start_with(&format!("{CONFIG}{STILL_WITHOUT_SOUND}"), |_| {});
    d.wait_status(5.0, |s| {
        s["active_faults"].as_array().is_some_and(|a| a.is_empty())
    });
    let mut c = d.client();
    assert_eq!(d.start_robot(&mut c, 5.0)["state"], "running");
    {
        let mut g = d.inject.lock().unwrap();
        let tx = g.as_mut().unwrap();
        use phonotaxis::daemon::adapters::can::CanTx;
        // Our IR id with a wrong length, a bad checksum, and foreign ids.
        let ir_id = phonotaxis::protocol::can::CanConfig::default().ir_base_id;
        for k in 0..200u16 {
            let _ = tx.send(&Frame::standard(ir_id, &[1, 2, 3]).unwrap());
            let _ = tx.send(&Frame::standard(ir_id, &[0xFF; 8]).unwrap());
            let _ = tx.send(&Frame::standard(0x500 + (k % 16), &[k as u8; 8]).unwrap());
        }
    }
    let s = d.wait_status(5.0, |s| s["can"]["frames_rejected"].as_u64() >= Some(400));
    assert!(s["can"]["frames_ignored"].as_u64().unwrap() >= 200, "{s}");
    assert!(s["can"]["last_rejection"].is_string());
    // Still running, and silent audio means no sound: the wheels stay at zero.
    assert_eq!(s["state"], "running");
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(
        setpoints
            .iter()
            .all(|s| s.1.abs() < 1e-9 && s.2.abs() < 1e-9)
    );
}

#[test]
fn infrared_silence_is_a_fault_with_zero_setpoints_and_start_recovers() {
    let d = Daemon::start();
    d.wait_status(5.0, |s| {
        s["active_faults"].as_array().is_some_and(|a| a.is_empty())
    });
    let mut c = d.client();
    assert_eq!(d.start_robot(&mut c, 5.0)["state"], "running");
    d.devices
        .mute_ir
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let s = d.wait_status(2.0, |s| s["state"] == "fault");
    assert!(s["fault"].as_str().unwrap().contains("infrared"), "{s}");
    let r = c.request(r#"{"cmd":"start"}"#);
    assert_eq!(r["ok"], false);
    assert!(r["error"].as_str().unwrap().contains("infrared"), "{r}");
    d.devices
        .mute_ir
        .store(false, std::sync::atomic::Ordering::Relaxed);
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(d.start_robot(&mut c, 5.0)["state"], "running");
    d.stop().0.unwrap();
}
