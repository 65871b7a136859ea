//! `ctl record start NAME` / `ctl record stop` against the daemon in-process
//! (real threads, real socket, in-memory CAN bus): the file lands
//! in `telemetry.record_dir`, holds the ticks and every configuration in
//! force — the one at the start and each applied `set` — and no client can
//! overwrite a recording, write outside the directory, or start a second
//! recording over a running one. None of it disturbs the control loop.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::daemon_support;

use daemon_support::{CONFIG, Daemon};
use phonotaxis::record::channels::topic;
use phonotaxis::record::mcap_read::McapFile;
use serde_json::Value;

#[test]
fn ctl_records_ticks_and_every_config_change_and_refuses_what_would_lose_data() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().to_path_buf();
    let d = Daemon::start_with(CONFIG, |c| {
        c.telemetry.record_dir = dir.display().to_string();
    });
    let mut c = d.client();
    // Names that would leave the directory, or are not MCAP, are refused by
    // the parser with the argument named.
    for bad in ["../x.mcap", "/tmp/x.mcap", ".hidden.mcap", "x.txt", ".mcap"] {
        let line = format!(r#"{{"cmd":"record","action":"start","name":"{bad}"}}"#);
        let r = c.request(&line);
        assert_eq!(r["ok"], false, "{bad}: {r}");
        assert!(
            r["error"].as_str().unwrap().contains("\"name\""),
            "{bad}: {r}"
        );
    }
    let r = c.request(r#"{"cmd":"record","action":"stop"}"#);
    assert_eq!(r["ok"], false, "{r}");
    assert!(
        r["error"].as_str().unwrap().contains("not recording"),
        "{r}"
    );

    let r = c.request(r#"{"cmd":"record","action":"start","name":"run-1.mcap"}"#);
    assert_eq!(r["ok"], true, "{r}");
    let path = dir.join("run-1.mcap");
    assert_eq!(r["path"], path.display().to_string());
    let s = c.request(r#"{"cmd":"status"}"#);
    assert_eq!(s["record"]["recording"], true, "{s}");
    // A second start while recording is refused and ends nothing.
    let r = c.request(r#"{"cmd":"record","action":"start","name":"run-2.mcap"}"#);
    assert_eq!(r["ok"], false, "{r}");
    assert!(
        r["error"].as_str().unwrap().contains("already recording"),
        "{r}"
    );
    d.wait_ticks(40);
    // A tuning change mid-run is recorded as the new configuration.
    let r = c.request(r#"{"cmd":"set","key":"controller.k_v","value":4.25}"#);
    assert_eq!(r["ok"], true, "{r}");
    d.wait_ticks(40);
    let r = c.request(r#"{"cmd":"record","action":"stop"}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["path"], path.display().to_string());
    assert_eq!(
        c.request(r#"{"cmd":"status"}"#)["record"]["recording"],
        false
    );

    // The same name again: refused, and the finished file is untouched.
    let before = std::fs::read(&path).unwrap();
    let r = c.request(r#"{"cmd":"record","action":"start","name":"run-1.mcap"}"#);
    assert_eq!(r["ok"], false, "{r}");
    assert!(r["error"].as_str().unwrap().contains("exists"), "{r}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(
        c.request(r#"{"cmd":"status"}"#)["record"]["recording"],
        false
    );

    let f = McapFile::open(&path).unwrap();
    let configs: Vec<Value> = f
        .on(topic::CONFIG)
        .map(|m| serde_json::from_slice(f.data(m)).unwrap())
        .collect();
    assert_eq!(configs.len(), 2, "the start's and the set's");
    assert_eq!(configs[0]["controller"]["k_v"], 5.0);
    assert_eq!(configs[1]["controller"]["k_v"], 4.25);
    let ticks_recorded = f.on(topic::TICK).count();
    assert!(ticks_recorded >= 80, "{ticks_recorded} ticks recorded");
    // The loop ran on through all of it.
    let (result, _) = d.stop();
    result.unwrap();
}
