//! The hostile-client suite: the whole daemon in-process (real
//! threads, real socket, in-memory CAN bus, no vcan) and the `phonotaxis`
//! binary as a client, attacked the way a hostile or clumsy user would:
//! floods, slowloris, slot lockout, bad values, broken reloads, a FIFO as
//! the config file, `save` and `reload` against overrides and edits, a
//! closed stdout. Each check asserts that `estop` and `stop` still get
//! through, that nothing moves, and that what the daemon reports is what
//! runs. Runs in plain `cargo test --test it -- daemon_hostile::`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::daemon_support;

use daemon_support::{CONFIG, Client, Daemon, STILL_WITHOUT_SOUND};
use phonotaxis::protocol::can::WireMode;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The test config with a short idle timeout.
fn config_idle() -> String {
    CONFIG.replace(
        "write_timeout_s = 0.3\n",
        "write_timeout_s = 0.3\nidle_timeout_s = 0.5\n",
    )
}

fn get(c: &mut Client, key: &str) -> Value {
    let r = c.request(&json!({"cmd": "get", "key": key}).to_string());
    assert_eq!(r["ok"], true, "get {key}: {r}");
    r["value"].clone()
}

/// One request on a fresh connection, with a deadline on the answer.
fn one_shot(socket: &Path, line: &str, within: Duration) -> Value {
    let mut s = UnixStream::connect(socket).unwrap();
    s.set_read_timeout(Some(within)).unwrap();
    s.write_all(line.as_bytes()).unwrap();
    s.write_all(b"\n").unwrap();
    let mut buf = Vec::new();
    let mut byte = [0u8; 1];
    while buf.last() != Some(&b'\n') {
        match s.read(&mut byte) {
            Ok(0) => break,
            Ok(_) => buf.push(byte[0]),
            Err(e) => panic!("no answer to {line} within {within:?}: {e}"),
        }
    }
    serde_json::from_slice(&buf).unwrap_or_else(|e| panic!("bad reply {buf:?}: {e}"))
}

/// Whether the daemon closed `s` within `within` (EOF or reset).
fn closed_within(s: &mut UnixStream, within: Duration) -> bool {
    s.set_read_timeout(Some(within)).unwrap();
    let mut buf = [0u8; 4096];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return true,
            Err(_) => return false,
        }
    }
}

fn all_zero(setpoints: &[daemon_support::Setpoint]) -> bool {
    setpoints.iter().all(|s| s.1 == 0.0 && s.2 == 0.0)
}

#[test]
fn idle_clients_cannot_lock_out_estop() {
    let d = Daemon::start();
    d.wait_status(5.0, |s| {
        s["active_faults"].as_array().is_some_and(|a| a.is_empty())
    });
    let mut c = d.client();
    assert_eq!(d.start_robot(&mut c, 5.0)["state"], "running");
    // max_clients = 4: with `c`, three silent connections fill every slot.
    let _held: Vec<UnixStream> = (0..3).map(|_| Client::idle(&d.socket)).collect();
    std::thread::sleep(Duration::from_millis(50));
    let r = one_shot(&d.socket, r#"{"cmd":"status"}"#, Duration::from_secs(3));
    assert_eq!(r["code"], "too_many_clients", "{r}");
    let t0 = Instant::now();
    let r = one_shot(&d.socket, r#"{"cmd":"estop"}"#, Duration::from_secs(3));
    assert_eq!(r, json!({"ok": true, "state": "estop"}), "estop refused");
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    let r = one_shot(&d.socket, r#"{"cmd":"stop"}"#, Duration::from_secs(3));
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(c.request(r#"{"cmd":"status"}"#)["state"], "estop");
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(setpoints.iter().any(|s| s.0 == WireMode::Estop));
}

#[test]
fn idle_clients_and_slowloris_are_dropped_and_free_their_slots() {
    let d = Daemon::start_with(&config_idle(), |_| {});
    let mut held: Vec<UnixStream> = (0..4).map(|_| Client::idle(&d.socket)).collect();
    // Slowloris: one byte every 100 ms, never a whole line.
    let mut drip = Client::idle(&d.socket);
    let t0 = Instant::now();
    let mut dropped = false;
    while t0.elapsed() < Duration::from_secs(3) {
        if drip.write_all(b" ").is_err() {
            dropped = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    // (The dripper was the fifth: refused after the overflow deadline; the
    // four silent ones go after the idle timeout.)
    assert!(dropped || closed_within(&mut drip, Duration::from_secs(2)));
    for s in &mut held {
        assert!(
            closed_within(s, Duration::from_secs(2)),
            "an idle client kept its slot"
        );
    }
    // A slot-holding dripper: connect when slots are free, drip for 2 s.
    let mut drip = Client::idle(&d.socket);
    let t0 = Instant::now();
    while drip.write_all(b"{").is_ok() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        t0.elapsed() < Duration::from_secs(2),
        "a slowloris kept its slot for {:?}",
        t0.elapsed()
    );
    let s = d.wait_status(2.0, |s| s["ok"] == true);
    assert!(s["socket"]["idle_dropped"].as_u64().unwrap() >= 5, "{s}");
    d.stop().0.unwrap();
}

#[test]
fn a_client_dropped_as_slow_frees_its_slot() {
    let d = Daemon::start();
    // Four subscribers at 100 Hz that never read hold every slot until the
    // write deadline drops them.
    let stuck: Vec<Client> = (0..4)
        .map(|_| {
            let mut c = d.client();
            c.send_raw(b"{\"cmd\":\"subscribe\",\"rate_hz\":100}\n");
            c
        })
        .collect();
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        let r = one_shot(&d.socket, r#"{"cmd":"status"}"#, Duration::from_secs(3));
        if r["ok"] == true && r["socket"]["slow_clients"].as_u64() >= Some(4) {
            break;
        }
        assert!(
            Instant::now() < end,
            "slots never freed after the slow clients were dropped: {r}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(stuck);
    d.stop().0.unwrap();
}

#[test]
fn a_flood_of_connections_and_garbage_moves_nothing() {
    let d = Daemon::start_with(&format!("{CONFIG}{STILL_WITHOUT_SOUND}"), |_| {});
    let before = d.ticks();
    let socket = d.socket.clone();
    let flood: Vec<_> = (0..8u32)
        .map(|k| {
            let socket = socket.clone();
            std::thread::spawn(move || {
                for i in 0..40u32 {
                    let Ok(mut s) = UnixStream::connect(&socket) else {
                        continue;
                    };
                    let junk: Vec<u8> = match (k + i) % 5 {
                        0 => (0..4096u32)
                            .map(|b| (b.wrapping_mul(2_654_435_761) >> 24) as u8)
                            .collect(),
                        1 => vec![b'['; 70_000],
                        2 => b"{\"cmd\":\"set\",\"key\":\"controller.k_v\",\"value\":1e999}\n"
                            .to_vec(),
                        3 => b"{\"cmd\":\"start\"}\n{\"cmd\":\"start\"}\n".to_vec(),
                        _ => b"{\"cmd\":\"status\"".to_vec(),
                    };
                    let _ = s.write_all(&junk);
                }
            })
        })
        .collect();
    for f in flood {
        f.join().unwrap();
    }
    // Once the flood is over, estop is obeyed, and the loop ran on. (An
    // estop is obeyed even beyond max_clients; only while all 64 overflow
    // slots still hold flood connections is it refused, and those drain
    // within the overflow deadline.)
    let end = Instant::now() + Duration::from_secs(3);
    let r = loop {
        let r = one_shot(&d.socket, r#"{"cmd":"estop"}"#, Duration::from_secs(3));
        if r["code"] != "too_many_clients" || Instant::now() > end {
            break r;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(r["state"], "estop", "{r}");
    d.wait_status(5.0, |s| {
        s["loop"]["ticks"].as_u64().unwrap_or(0) > before + 50
    });
    let mut c = Client::connect_admitted(&d.socket, Duration::from_secs(5));
    assert_eq!(get(&mut c, "controller.k_v"), 5.0);
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(all_zero(&setpoints), "something moved");
}

#[test]
fn bad_values_for_every_live_key_change_nothing() {
    let d = Daemon::start();
    let mut c = d.client();
    let defaults = serde_json::to_value(phonotaxis::config::Config::default()).unwrap();
    let mut leaves = Vec::new();
    fn walk(v: &Value, key: String, out: &mut Vec<(String, Value)>) {
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    let key = if key.is_empty() {
                        k.clone()
                    } else {
                        format!("{key}.{k}")
                    };
                    walk(v, key, out);
                }
            }
            Value::Array(a) if a.iter().all(Value::is_object) => {
                for (i, v) in a.iter().enumerate() {
                    walk(v, format!("{key}[{i}]"), out);
                }
            }
            _ => out.push((key, v.clone())),
        }
    }
    for section in ["controller", "robot", "pilot", "localizer"] {
        walk(&defaults[section], section.to_owned(), &mut leaves);
    }
    assert!(leaves.len() > 40, "{}", leaves.len());
    for (key, value) in &leaves {
        assert_eq!(&get(&mut c, key), value, "{key}");
        let wrong: &[Value] = match value {
            Value::Bool(_) => &[json!(3), json!("yes")],
            Value::String(_) => &[json!(true), json!(1)],
            _ => &[json!("fast"), json!(true), json!(1e300), json!(-1e300)],
        };
        for w in wrong {
            let before = get(&mut c, key);
            let r = c.request(&json!({"cmd": "set", "key": key, "value": w}).to_string());
            if r["ok"] == true {
                // A huge number may be in range for an unbounded key: only
                // numbers may be accepted, and the old value goes back.
                assert!(w.is_number(), "{key} = {w} accepted: {r}");
                if !before.is_null() {
                    let back = json!({"cmd": "set", "key": key, "value": before});
                    assert_eq!(c.request(&back.to_string())["ok"], true, "{key}");
                }
                continue;
            }
            let msg = r["error"].as_str().unwrap();
            assert!(
                msg.contains(key.as_str()) || msg.contains("invalid"),
                "{key} = {w}: {r}"
            );
            assert_eq!(get(&mut c, key), before, "{key} changed by a refused set");
        }
    }
    // Not JSON numbers at all.
    for raw in [
        r#"{"cmd":"set","key":"controller.k_v","value":NaN}"#,
        r#"{"cmd":"set","key":"controller.k_v","value":1e999}"#,
        r#"{"cmd":"set","key":"controller.k_v","value":[1]}"#,
        r#"{"cmd":"set","key":"controller.k_v","value":{"a":1}}"#,
    ] {
        assert_eq!(c.request(raw)["ok"], false, "{raw}");
    }
    assert_eq!(get(&mut c, "controller.k_v"), 5.0);
    let (result, setpoints) = d.stop();
    result.unwrap();
    assert!(all_zero(&setpoints));
}

#[test]
fn broken_reloads_keep_what_runs() {
    let d = Daemon::start();
    let mut c = d.client();
    let path = &d.config_path;
    let restart_only = CONFIG
        .replace("rate_hz = 200.0", "rate_hz = 10.0")
        .replace("heartbeat_timeout_s = 1.0", "heartbeat_timeout_s = 0.005");
    let geometry = format!("{CONFIG}\n[robot]\nwheel_radius_m = 0.2\nhalf_track_m = 0.5\n");
    let cases: &[(&str, &[u8], &str)] = &[
        ("empty", b"", "no settings"),
        ("comment only", b"# nothing\n\n", "no settings"),
        ("binary", b"\x00\xff\xfe garbage", "config"),
        ("bad type", b"[controller]\nk_v = \"x\"\n", "controller.k_v"),
        ("unknown key", b"[controller]\nk_vv = 1.0\n", "k_vv"),
        (
            "out of range",
            b"[controller]\nk_v = -1.0\n",
            "controller.k_v",
        ),
    ];
    for (what, bytes, needle) in cases {
        std::fs::write(path, bytes).unwrap();
        let r = c.request(r#"{"cmd":"reload"}"#);
        assert_eq!(r["ok"], false, "{what}: {r}");
        assert!(r["error"].as_str().unwrap().contains(needle), "{what}: {r}");
        assert_eq!(get(&mut c, "controller.k_v"), 5.0, "{what}");
    }
    // A directory where the file was.
    std::fs::remove_file(path).unwrap();
    std::fs::create_dir(path).unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert!(
        r["error"].as_str().unwrap().contains("not a regular file"),
        "{r}"
    );
    let r = c.request(r#"{"cmd":"save"}"#);
    assert_eq!(r["ok"], false, "{r}");
    std::fs::remove_dir(path).unwrap();
    // Restart-only keys: reported, not applied; `get` says what runs.
    std::fs::write(path, &restart_only).unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["applied"], json!([]), "{r}");
    let need = r["need_restart"].as_array().unwrap();
    assert!(need.contains(&json!("control.rate_hz")), "{r}");
    assert!(need.contains(&json!("control.heartbeat_timeout_s")), "{r}");
    assert_eq!(get(&mut c, "control.rate_hz"), 200.0);
    assert_eq!(get(&mut c, "control.heartbeat_timeout_s"), 1.0);
    // Had the 5 ms heartbeat timeout been applied, the daemon would fault.
    std::thread::sleep(Duration::from_millis(300));
    let s = c.request(r#"{"cmd":"status"}"#);
    assert!(s["active_faults"].as_array().unwrap().is_empty(), "{s}");
    // Geometry of a running daemon: only at restart.
    std::fs::write(path, &geometry).unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], true, "{r}");
    let need = r["need_restart"].as_array().unwrap();
    assert!(need.contains(&json!("robot.wheel_radius_m")), "{r}");
    let default_radius = serde_json::to_value(phonotaxis::config::Config::default().robot).unwrap()
        ["wheel_radius_m"]
        .clone();
    assert_eq!(get(&mut c, "robot.wheel_radius_m"), default_radius);
    d.stop().0.unwrap();
}

fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

#[test]
fn a_fifo_as_config_cannot_stall_estop() {
    let d = Daemon::start();
    let mut c = d.client();
    std::fs::remove_file(&d.config_path).unwrap();
    mkfifo(&d.config_path);
    let mut reloader = d.client();
    reloader.send_raw(b"{\"cmd\":\"reload\"}\n{\"cmd\":\"save\"}\n");
    let t0 = Instant::now();
    let r = one_shot(&d.socket, r#"{"cmd":"estop"}"#, Duration::from_secs(2));
    assert_eq!(r["state"], "estop", "{r}");
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    for _ in 0..2 {
        let r = reloader.read_reply();
        assert_eq!(r["ok"], false, "{r}");
        assert!(
            r["error"].as_str().unwrap().contains("not a regular file"),
            "{r}"
        );
    }
    assert_eq!(c.request(r#"{"cmd":"status"}"#)["ok"], true);
    d.stop().0.unwrap();
}

#[test]
fn save_writes_only_what_was_tuned() {
    // As after `run --autostart` (the harness also overrides socket.path).
    let d = Daemon::start_with(CONFIG, |c| c.daemon.autostart = true);
    let mut c = d.client();
    // An edit that was not reloaded must survive a save.
    let edited = format!("{CONFIG}\n[can]\ninterface = \"can7\"\n");
    std::fs::write(&d.config_path, &edited).unwrap();
    let r = c.request(r#"{"cmd":"set","key":"controller.k_v","value":4}"#);
    assert_eq!(r["ok"], true, "{r}");
    let r = c.request(r#"{"cmd":"save"}"#);
    assert_eq!(r["keys_written"], 1, "{r}");
    let text = std::fs::read_to_string(&d.config_path).unwrap();
    assert!(
        text.contains("k_v = 4.0") && text.contains("# the gain"),
        "{text}"
    );
    assert!(
        text.contains("interface = \"can7\""),
        "edit reverted:\n{text}"
    );
    assert!(!text.contains("autostart"), "override saved:\n{text}");
    assert!(!text.contains("ctl.sock"), "override saved:\n{text}");
    d.stop().0.unwrap();
}

#[test]
fn reload_keeps_overrides_and_calibration_and_applies_pilot() {
    // As `run --sim` does: a calibrated reference level the file lacks.
    let d = Daemon::start_with(CONFIG, |c| c.localizer.reference_level_db = Some(-30.0));
    let mut c = d.client();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r, json!({"ok": true, "applied": [], "need_restart": []}));
    assert_eq!(get(&mut c, "localizer.reference_level_db"), -30.0);
    std::fs::write(
        &d.config_path,
        format!("{CONFIG}\n[pilot.scan]\nenabled = false\n"),
    )
    .unwrap();
    let r = c.request(r#"{"cmd":"reload"}"#);
    assert_eq!(r["applied"], json!(["pilot.scan.enabled"]), "{r}");
    assert_eq!(get(&mut c, "pilot.scan.enabled"), false);
    assert_eq!(get(&mut c, "localizer.reference_level_db"), -30.0);
    d.stop().0.unwrap();
}

fn ctl(socket: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_phonotaxis"));
    cmd.arg("ctl").arg("--socket").arg(socket).args(args);
    cmd
}

#[test]
fn indexed_keys_and_negative_values_work_as_documented() {
    let d = Daemon::start();
    let mut c = d.client();
    let r = c.request(r#"{"cmd":"set","key":"robot.ir_sensors[0].alpha","value":0.25}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(get(&mut c, "robot.ir_sensors[0].alpha"), 0.25);
    let out = ctl(&d.socket, &["set", "localizer.reference_level_db", "-23.5"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(get(&mut c, "localizer.reference_level_db"), -23.5);
    d.stop().0.unwrap();
}

#[test]
fn ctl_survives_a_closed_stdout_and_shows_the_daemons_refusal() {
    let d = Daemon::start();
    for _ in 0..3 {
        let mut child = ctl(&d.socket, &["status"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take()); // `| head -0`
        let out = child.wait_with_output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "stderr: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _held: Vec<UnixStream> = (0..4).map(|_| Client::idle(&d.socket)).collect();
    // The daemon accepts the four held connections asynchronously: on a
    // loaded machine the fifth can still find a free slot for a moment.
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let out = ctl(&d.socket, &["status"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        if out.status.code() == Some(1) {
            assert!(err.contains("too many clients"), "{err}");
            break;
        }
        assert_eq!(out.status.code(), Some(0), "{err}");
        assert!(Instant::now() < end, "a fifth client was never refused");
    }
    d.stop().0.unwrap();
}

#[test]
fn the_socket_file_goes_on_a_clean_exit_and_other_files_stay() {
    let d = Daemon::start();
    let socket = d.socket.clone();
    let stopped = d.stop_full();
    stopped.result.unwrap();
    assert!(!socket.exists(), "socket file left behind");
    // A regular file at the socket path is never removed.
    let victim = stopped.dir.path().join("victim.sock");
    std::fs::write(&victim, "precious").unwrap();
    let mut config = phonotaxis::config::Config::default();
    config.socket.path = victim.display().to_string();
    let opts = phonotaxis::daemon::run::RunOptions {
        config,
        config_path: None,
        clock: std::sync::Arc::new(phonotaxis::clock::MonotonicClock),
        notifier: std::sync::Arc::new(phonotaxis::daemon::adapters::notify::Notifier::disabled()),
    };
    let backend = phonotaxis::daemon::run::Backend {
        open_audio: Box::new(|| Err(phonotaxis::daemon::threads::audio::AudioError::Closed)),
        open_can: Box::new(|| Err(phonotaxis::daemon::adapters::can::CanIoError::Closed)),
        emergency_tx: None,
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let err = phonotaxis::daemon::run::run(&opts, backend, &stop, |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("not a socket"), "{err}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
}

/// Waits for the child to exit, up to `within`; kills it after that.
fn wait_exit(
    child: &mut std::process::Child,
    within: Duration,
) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + within;
    while Instant::now() < end {
        if let Some(st) = child.try_wait().unwrap() {
            return Some(st);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

fn signal(child: &std::process::Child, sig: libc::c_int) {
    let pid = libc::pid_t::try_from(child.id()).unwrap();
    // SAFETY: kill(2) on our own child's pid; no memory is involved.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
}

/// The `[pilot]` tables of the paper's pilot, spelled out whole.
fn paper_pilot_toml() -> String {
    #[derive(serde::Serialize)]
    struct Wrap {
        pilot: phonotaxis::pilot::PilotConfig,
    }
    let pilot = phonotaxis::pilot::PilotConfig::paper();
    toml::to_string(&Wrap { pilot }).unwrap()
}

#[test]
fn estop_is_obeyed_in_the_shutdown_ramp_and_sighup_never_delays_it() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("sim.sock");
    let config = dir.path().join("phonotaxis.toml");
    std::fs::write(
        &config,
        format!(
            // The paper's pilot (with the governor): it drives straight at
            // the source at once, so the stop ramp starts from cruising
            // speed; the shipped pilot's look-round and weave can leave the
            // wheels slow at SIGTERM and the ramp too short to be seen. A
            // gentle ramp (2-4 s) on top, so the test sees "stopping"
            // however loaded the machine is.
            // Sensor timeouts four times daemon_support's CONFIG: this
            // daemon shares the two cores with every other integration test
            // (one crate, so the simulations too), and a stale-sensor fault
            // would end the run without a ramp (seen once in five runs of
            // the whole crate at 0.5 s).
            "[control]\nrt_priority = 0\nlock_memory = false\nir_timeout_s = 2.0\nencoder_timeout_s = 2.0\nheartbeat_timeout_s = 4.0\n[controller]\nstop_decel_radps2 = 1.0\n[socket]\npath = \"{}\"\n{}",
            socket.display(),
            paper_pilot_toml()
        ),
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(["run", "--sim", "--autostart", "--config"])
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the simulated robot to drive.
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < end, "the simulated robot never moved");
        std::thread::sleep(Duration::from_millis(50));
        let Ok(mut s) = UnixStream::connect(&socket) else {
            continue;
        };
        s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let _ = s.write_all(b"{\"cmd\":\"status\"}\n");
        let mut line = String::new();
        let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(s), &mut line);
        let Ok(v) = serde_json::from_str::<Value>(&line) else {
            continue;
        };
        let w = &v["wheels"]["desired_radps"];
        if v["state"] == "running"
            && w[0].as_f64().unwrap_or(0.0).abs() + w[1].as_f64().unwrap_or(0.0).abs() > 4.0
        {
            break;
        }
    }
    // A FIFO as the config file, SIGHUP (reload), then SIGTERM. (The wait
    // above opened and closed a connection per poll: wait until the daemon
    // has freed their slots.)
    let mut c = Client::connect_admitted(&socket, Duration::from_secs(5));
    std::fs::remove_file(&config).unwrap();
    mkfifo(&config);
    signal(&child, libc::SIGHUP);
    std::thread::sleep(Duration::from_millis(20));
    signal(&child, libc::SIGTERM);
    // The daemon ramps down, and the socket still serves: estop cuts it short.
    let end = Instant::now() + Duration::from_secs(3);
    loop {
        let s = c.request(r#"{"cmd":"status"}"#);
        if s["state"] == "stopping" {
            break;
        }
        assert!(Instant::now() < end, "no shutdown ramp seen: {s}");
    }
    let r = c.request(r#"{"cmd":"start"}"#);
    assert_eq!(r["ok"], false, "start accepted during shutdown: {r}");
    let r = c.request(r#"{"cmd":"estop"}"#);
    assert_eq!(r, json!({"ok": true, "state": "estop"}));
    let st = wait_exit(&mut child, Duration::from_secs(3)).expect("the daemon did not exit");
    assert!(st.success(), "{st}");
    assert!(!socket.exists(), "socket file left behind");
}

#[test]
fn save_survives_planted_temp_files_and_keeps_a_symlinked_config() {
    let d = Daemon::start();
    let dir = d.config_path.parent().unwrap().to_path_buf();
    // The config as a symlink to a file elsewhere.
    let real = dir.join("real.toml");
    std::fs::rename(&d.config_path, &real).unwrap();
    std::os::unix::fs::symlink(&real, &d.config_path).unwrap();
    // A victim behind the temporary name a predictable scheme would use
    // (the daemon runs in this process), and a stale temporary file.
    let victim = dir.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    for name in ["phonotaxis.toml", "real.toml"] {
        let planted = dir.join(format!(".{name}.tmp-{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
    }
    std::fs::write(dir.join(".real.toml.tmp-00000000deadbeef"), "stale").unwrap();
    let mut c = d.client();
    let r = c.request(r#"{"cmd":"set","key":"controller.k_v","value":4}"#);
    assert_eq!(r["ok"], true, "{r}");
    let r = c.request(r#"{"cmd":"save"}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let meta = std::fs::symlink_metadata(&d.config_path).unwrap();
    assert!(meta.file_type().is_symlink(), "the symlink became a file");
    assert!(
        std::fs::read_to_string(&real)
            .unwrap()
            .contains("k_v = 4.0")
    );
    let stale = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".real.toml.tmp-")
        })
        .count();
    assert_eq!(stale, 0, "temporary files left beside the config");
    d.stop().0.unwrap();
}
