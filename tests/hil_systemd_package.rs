//! The Debian package on a systemd machine, in the VM rig booted
//! with systemd as init (`scripts/hil --systemd`): `dpkg -i` of the .deb that
//! `scripts/package` built, then the hardened `phonotaxis.service` against
//! vcan0 and the snd-aloop Loopback card.
//!
//! The test plays the robot's hardware on vcan0 itself (both wheel drivers
//! and the infrared node, through the crate's `DeviceCodec`), with an
//! obstacle close on the left so that an armed daemon commands non-zero
//! wheel speeds even without sound. What it checks:
//! - the package creates the user (in `audio`), makes /etc/phonotaxis
//!   writable for its group, and enables and starts nothing;
//! - the service becomes active (READY=1), with the watchdog armed, and the
//!   daemon keeps pinging it over several watchdog periods; under the unit's
//!   hardening it still gets SCHED_FIFO, locked memory, CAN and the sound card;
//! - `systemctl stop` of a running robot leaves a zero setpoint as the last
//!   frame on the bus, and the service exits cleanly;
//! - `phonotaxis ctl set` + `save` survive `systemctl restart`;
//! - the package's udev rules parse, and their two forms (a CAN interface
//!   renamed on `add` with its queue length set, a sound card's ALSA id set)
//!   work with systemd-udevd, on rules derived from them for vcan and the
//!   Loopback card (real adapters are matched by USB ids and serials, which
//!   the VM has not).
//!
//! The rig starts no systemd-udevd; the test starts it (as every real
//! system runs it) so that /dev/snd belongs to group `audio`.
//! The host's /usr/sbin/policy-rc.d (a Docker image's, which makes
//! deb-systemd-invoke skip every start and stop) is removed in the VM's
//! overlay first, so that "the package starts nothing" and "removal stops
//! the daemon" are real observations.
//!
//! Every test is ignored so a plain `cargo test` reports it as not run; each
//! leaves the service stopped. The VM's RAM overlay takes every change away.

mod hil_support;
mod packaging_support;

use phonotaxis::protocol::can::phonotaxis::decode_setpoint;
use phonotaxis::protocol::can::{
    DeviceCodec, DriverState, DriverStatus, Frame, WheelSide, WireIrReading, WireMode,
};
use serde_json::Value as Json;
use socketcan::{CanFilter, CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions};
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const UNIT: &str = "phonotaxis.service";
const CONFIG: &str = "/etc/phonotaxis/phonotaxis.toml";
const BIN: &str = "/usr/bin/phonotaxis";

/// Runs a command; returns (success, stdout, stderr).
fn run(cmd: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(cmd)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run {cmd} {args:?}: {e}"));
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The service's journal, kept as an artifact and quoted in failures.
fn journal() -> String {
    let (_, text, _) = run(
        "journalctl",
        &[
            "-u",
            UNIT,
            "--no-pager",
            "-o",
            "short-monotonic",
            "-n",
            "200",
        ],
    );
    let _ = std::fs::write(hil_support::out_dir().join("phonotaxis-journal.txt"), &text);
    text
}

/// Runs a command that must succeed.
fn ok(cmd: &str, args: &[&str]) -> String {
    let (success, out, err) = run(cmd, args);
    assert!(
        success,
        "{cmd} {args:?} failed:\n{out}\n{err}\n--- journal ---\n{}",
        journal()
    );
    out
}

fn show(prop: &str) -> String {
    ok("systemctl", &["show", "--value", "-p", prop, UNIT])
        .trim()
        .to_owned()
}

/// `phonotaxis ctl --json ...` against the installed daemon.
fn ctl(args: &[&str]) -> Json {
    let mut all = vec!["ctl", "--json"];
    all.extend_from_slice(args);
    let (_, out, err) = run(BIN, &all);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| {
        panic!(
            "phonotaxis {all:?}: not JSON ({e}): {out}\n{err}\n--- journal ---\n{}",
            journal()
        )
    })
}

fn ctl_ok(args: &[&str]) -> Json {
    let r = ctl(args);
    assert_eq!(
        r["ok"],
        Json::Bool(true),
        "ctl {args:?}: {r}\n{}",
        journal()
    );
    r
}

/// Polls `f` until it returns Some, or fails with `what` after `limit` (a
/// hang guard: the emulated CPU is slow).
fn wait_for<T>(what: &str, limit: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}\n--- journal ---\n{}",
            journal()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Installs the package once per VM and points its config at the rig.
fn installed() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        install_fresh();
        start_udev();
    });
}

/// Docker images ship /usr/sbin/policy-rc.d (`exit 101`) so that packages
/// start no services while an image is built; the VM boots the host's root
/// and inherits it. It makes deb-systemd-invoke skip every action: a
/// package's start on install would go unnoticed, and its stop on removal
/// would not happen. A real robot has no such file; in the VM (its RAM
/// overlay) it goes, natively the test refuses to run with it.
fn allow_service_actions() {
    let p = Path::new("/usr/sbin/policy-rc.d");
    if !p.exists() {
        return;
    }
    let in_vm = std::env::var("PHONOTAXIS_HIL_INIT").as_deref() == Ok("systemd");
    assert!(
        in_vm,
        "{} denies deb-systemd-invoke's actions; remove it to run this test natively",
        p.display()
    );
    std::fs::remove_file(p).expect("remove policy-rc.d from the VM's overlay");
}

/// `dpkg -i` on a machine without the package; checks what it left.
fn install_fresh() {
    allow_service_actions();
    let deb = packaging_support::deb();
    ok("dpkg", &["-i", deb.to_str().expect("a UTF-8 path")]);
    // The .deb must be the source tree's: a stale one would test old files.
    for (pkg, src, _) in packaging_support::VERBATIM {
        assert!(
            packaging_support::same_as_source(Path::new("/"), pkg, src),
            "/{pkg} differs from {src}: the .deb is stale; {}",
            packaging_support::BUILD_HINT
        );
    }
    // Fresh from dpkg: nothing enabled, nothing running.
    let (_, enabled, _) = run("systemctl", &["is-enabled", UNIT]);
    assert_eq!(
        enabled.trim(),
        "disabled",
        "the package must not enable {UNIT}"
    );
    let (_, active, _) = run("systemctl", &["is-active", UNIT]);
    assert_eq!(
        active.trim(),
        "inactive",
        "the package must not start {UNIT}"
    );
    configure_for_the_rig();
}

/// systemd-udevd, which the rig does not start (docs/rig.md): on a real
/// system it gives /dev/snd/* to group `audio` (mode 0660), without which
/// the service user cannot open the sound card, and it applies the
/// package's rules. Replays the sound devices' `add` events.
fn start_udev() {
    ok("systemctl", &["start", "systemd-udevd.service"]);
    ok(
        "udevadm",
        &[
            "trigger",
            "--action=add",
            "--subsystem-match=sound",
            "--settle",
        ],
    );
    let control = ok("stat", &["-c", "%G %a", "/dev/snd/controlC0"]);
    assert_eq!(control.trim(), "audio 660", "udev's rules for /dev/snd");
}

/// vcan0 and the Loopback capture side; roomier audio buffers and sensor
/// timeouts for the emulated CPU (the test's node player is not real-time).
fn configure_for_the_rig() {
    let text = std::fs::read_to_string(CONFIG).expect("read the installed config");
    let mut doc: toml_edit::DocumentMut = text.parse().expect("the installed config is TOML");
    doc["can"]["interface"] = toml_edit::value(hil_support::can_iface());
    doc["audio"]["device"] = toml_edit::value(hil_support::LOOPBACK_CAPTURE);
    doc["audio"]["period_frames"] = toml_edit::value(1024);
    doc["audio"]["buffer_frames"] = toml_edit::value(8192);
    doc["control"]["ir_timeout_s"] = toml_edit::value(1.0);
    doc["control"]["encoder_timeout_s"] = toml_edit::value(1.0);
    doc["control"]["heartbeat_timeout_s"] = toml_edit::value(1.5);
    // Written in place (as an operator's editor would): the file keeps the
    // owner and mode dpkg gave it.
    std::fs::write(CONFIG, doc.to_string()).expect("write the config");
    ok(BIN, &["check-config", CONFIG]);
}

/// Plays both wheel drivers and the infrared node on the bus until dropped.
struct Nodes {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Nodes {
    fn start() -> Nodes {
        let cfg = phonotaxis::config::Config::from_file(Path::new(CONFIG))
            .expect("the installed config loads");
        let codec = DeviceCodec::from_config(&cfg.can).expect("a device codec");
        let sock = CanSocket::open(&hil_support::can_iface()).expect("open vcan0");
        sock.set_filter_drop_all().expect("receive nothing");
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let send = |f: Frame| {
                let id = socketcan::StandardId::new(f.id as u16).expect("an 11-bit id");
                let frame = CanFrame::new(id, f.payload()).expect("a classic frame");
                let _ = sock.write_frame(&frame);
            };
            // An obstacle 15 cm in front of the first left sensor.
            let ir = [
                WireIrReading::Distance { mm: 150 },
                WireIrReading::NoTarget,
                WireIrReading::NoTarget,
                WireIrReading::NoTarget,
            ];
            let mut n: u32 = 0;
            while !flag.load(Ordering::Relaxed) {
                let c = n as u8;
                for side in [WheelSide::Left, WheelSide::Right] {
                    send(
                        codec
                            .encode_encoder(side, 0.0, 0.0, c)
                            .expect("encoder frame"),
                    );
                }
                if n % 2 == 0 {
                    send(codec.encode_ir(0, &ir, (n / 2) as u8).expect("IR frame"));
                }
                if n % 10 == 0 {
                    let s = DriverStatus {
                        state: DriverState::Running,
                        errors: 0,
                        supply_v: Some(24.0),
                        temperature_c: Some(30.0),
                        counter: Some((n / 10) as u8),
                        last_setpoint_counter: None,
                        cia402_state: None,
                    };
                    for side in [WheelSide::Left, WheelSide::Right] {
                        send(codec.encode_status(side, &s).expect("status frame"));
                    }
                }
                n = n.wrapping_add(1);
                std::thread::sleep(Duration::from_millis(10));
            }
        });
        Nodes {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Nodes {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One setpoint frame seen on the bus.
#[derive(Debug, Clone, Copy)]
struct Seen {
    at: Instant,
    mode: WireMode,
    left_radps: f64,
    right_radps: f64,
}

/// Records every setpoint frame on the bus (a raw socket, as candump).
struct Capture {
    frames: Arc<Mutex<Vec<Seen>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Capture {
    fn start() -> Capture {
        let setpoint_id = phonotaxis::config::Config::default().can.setpoint_id;
        let sock = CanSocket::open(&hil_support::can_iface()).expect("open vcan0");
        sock.set_filters(&[CanFilter::new(u32::from(setpoint_id), 0x7FF)])
            .expect("filter the setpoint id");
        sock.set_read_timeout(Duration::from_millis(50))
            .expect("read timeout");
        let frames = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (out, flag) = (Arc::clone(&frames), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            while !flag.load(Ordering::Relaxed) {
                let Ok(f) = sock.read_frame() else { continue };
                // Between `open` (which binds) and `set_filters` the socket
                // receives every identifier: the sensor nodes' frames
                // (0x111 in one CI run) can sit in the queue ahead of the
                // filter. Skip them; the filter holds from then on.
                if f.raw_id() != u32::from(setpoint_id) {
                    continue;
                }
                let frame = Frame::standard(setpoint_id, f.data()).expect("a classic frame");
                let m = decode_setpoint(&frame).unwrap_or_else(|e| {
                    // Name the raw frame, so a failure says who sent what.
                    panic!("the daemon's setpoints decode: {e}; raw frame {f:?}")
                });
                out.lock().expect("not poisoned").push(Seen {
                    at: Instant::now(),
                    mode: m.mode,
                    left_radps: m.left_radps,
                    right_radps: m.right_radps,
                });
            }
        });
        Capture {
            frames,
            stop,
            thread: Some(thread),
        }
    }

    fn seen(&self) -> Vec<Seen> {
        self.frames.lock().expect("not poisoned").clone()
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Stops the service when a test ends, however it ends.
struct Stopped;

impl Drop for Stopped {
    fn drop(&mut self) {
        let _ = run("systemctl", &["stop", UNIT]);
        let _ = run("systemctl", &["reset-failed", UNIT]);
    }
}

/// Starts the service (returns once it sent READY=1) and waits until the
/// daemon sees fresh sensor frames (no active fault).
fn start_service() -> Stopped {
    ok("systemctl", &["start", UNIT]);
    wait_for(
        "a disarmed daemon without active faults",
        Duration::from_secs(30),
        || {
            let s = ctl_ok(&["status"]);
            let clear = s["active_faults"].as_array().is_some_and(Vec::is_empty);
            (s["state"] == "disarmed" && clear).then_some(())
        },
    );
    Stopped
}

fn gid_of(group: &str) -> String {
    ok("getent", &["group", group])
        .split(':')
        .nth(2)
        .expect("a gid field")
        .to_owned()
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn package_creates_the_user_and_enables_nothing() {
    installed();
    let (_, groups, _) = run("id", &["-nG", "phonotaxis"]);
    let groups: Vec<&str> = groups.split_whitespace().collect();
    assert!(
        groups.contains(&"phonotaxis") && groups.contains(&"audio"),
        "the phonotaxis user's groups: {groups:?}"
    );
    let shell = ok("getent", &["passwd", "phonotaxis"]);
    assert!(shell.trim().ends_with(":/usr/sbin/nologin"), "{shell}");
    let stat = ok("stat", &["-c", "%U:%G %a", "/etc/phonotaxis"]);
    assert_eq!(stat.trim(), "root:phonotaxis 775");
    let (_, enabled, _) = run("systemctl", &["is-enabled", UNIT]);
    assert_eq!(enabled.trim(), "disabled");
    // The installed unit passes verify with its real paths, too.
    let (success, _, err) = run(
        "systemd-analyze",
        &["verify", "/usr/lib/systemd/system/phonotaxis.service"],
    );
    let ours: Vec<&str> = err.lines().filter(|l| l.contains("phonotaxis")).collect();
    assert!(success && ours.is_empty(), "systemd-analyze verify: {err}");
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn service_runs_hardened_with_the_watchdog_armed() {
    installed();
    let _nodes = Nodes::start();
    let _stopped = start_service();
    let status = ok("systemctl", &["status", "--no-pager", UNIT]);
    assert!(status.contains("Active: active (running)"), "{status}");
    assert_eq!(show("WatchdogUSec"), "2s", "the watchdog is armed");
    // The daemon keeps pinging: the timestamp of the last WATCHDOG=1 moves,
    // and the same process survives several watchdog periods.
    let pid = show("MainPID");
    let ping0 = show("WatchdogTimestampMonotonic");
    std::thread::sleep(Duration::from_secs(7));
    let ping1 = show("WatchdogTimestampMonotonic");
    assert_ne!(ping0, "0");
    assert_ne!(ping0, ping1, "no WATCHDOG=1 over 7 s");
    assert_eq!(show("MainPID"), pid, "the daemon was restarted");
    assert_eq!(show("NRestarts"), "0");
    assert_eq!(show("ActiveState"), "active");
    assert!(!show("StatusText").is_empty(), "the daemon sends STATUS=");

    // Who it runs as: the package's user, in `audio`, without capabilities.
    let proc_status =
        std::fs::read_to_string(format!("/proc/{pid}/status")).expect("the daemon's status");
    let field = |name: &str| {
        proc_status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .unwrap_or_default()
            .split_whitespace()
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    let uid = ok("id", &["-u", "phonotaxis"]).trim().to_owned();
    assert_eq!(field("Uid:").first(), Some(&uid), "{proc_status}");
    assert!(field("Groups:").contains(&gid_of("audio")), "{proc_status}");
    assert_eq!(
        field("CapEff:").first().map(String::as_str),
        Some("0000000000000000")
    );
    assert_eq!(field("NoNewPrivs:").first().map(String::as_str), Some("1"));
    // Locked memory with mlockall(MCL_CURRENT | MCL_FUTURE) (for the record:
    // LimitMEMLOCK=infinity in the unit).
    eprintln!(
        "daemon memory: VmLck {:?} kB, VmRSS {:?} kB, VmSize {:?} kB",
        field("VmLck:").first(),
        field("VmRSS:").first(),
        field("VmSize:").first()
    );

    // Under that hardening the daemon still has what it needs.
    let s = ctl_ok(&["status"]);
    assert_eq!(s["loop"]["sched_fifo"], true, "SCHED_FIFO refused: {s}");
    assert_eq!(s["loop"]["memory_locked"], true, "mlockall refused: {s}");
    assert!(
        s["can"]["frames_rx"].as_u64().unwrap_or(0) > 0,
        "no CAN frames: {s}"
    );
    assert!(
        s["can"]["tx_frames"].as_u64().unwrap_or(0) > 0,
        "no setpoints: {s}"
    );
    let audio = wait_for("audio periods", Duration::from_secs(20), || {
        let s = ctl_ok(&["status"]);
        (s["audio"]["periods"].as_u64().unwrap_or(0) > 0).then_some(s["audio"].clone())
    });
    eprintln!("audio: {audio}");
    // The control socket: 0660, owned by the service user.
    let sock = ok("stat", &["-c", "%U:%G %a", "/run/phonotaxis/control.sock"]);
    assert_eq!(sock.trim(), "phonotaxis:phonotaxis 660");
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn systemctl_stop_leaves_zero_setpoints_on_the_bus() {
    installed();
    let _nodes = Nodes::start();
    let capture = Capture::start();
    let _stopped = start_service();
    // Started but not armed (autostart is off): only zero "disarmed"
    // setpoints, although the obstacle would make an armed robot turn.
    std::thread::sleep(Duration::from_secs(1));
    let before = capture.seen();
    assert!(!before.is_empty(), "no setpoints from the started daemon");
    assert!(
        before
            .iter()
            .all(|f| f.mode == WireMode::Disarmed && f.left_radps == 0.0 && f.right_radps == 0.0),
        "the daemon moved the wheels before `start`: {:?}",
        before.iter().find(|f| f.mode != WireMode::Disarmed)
    );
    ctl_ok(&["start"]);
    // Armed, with the obstacle on the left: the wheels turn.
    wait_for("non-zero setpoints", Duration::from_secs(20), || {
        capture
            .seen()
            .iter()
            .any(|f| f.mode == WireMode::Velocity && (f.left_radps != 0.0 || f.right_radps != 0.0))
            .then_some(())
    });
    let stop_at = Instant::now();
    ok("systemctl", &["stop", UNIT]);
    std::thread::sleep(Duration::from_millis(500));
    let seen = capture.seen();
    drop(capture);
    let _ = std::fs::write(
        hil_support::out_dir().join("stop-setpoints.txt"),
        seen.iter().map(|f| format!("{f:?}\n")).collect::<String>(),
    );
    let last = seen.last().expect("setpoint frames");
    assert!(last.at > stop_at, "no setpoint after `systemctl stop`");
    assert_eq!(
        (last.left_radps, last.right_radps),
        (0.0, 0.0),
        "the last setpoint on the bus is not zero: {last:?}"
    );
    assert_ne!(
        last.mode,
        WireMode::Velocity,
        "the last setpoint still arms the drivers"
    );
    // It stopped on its own (SIGTERM handled, exit 0), not by SIGKILL.
    assert_eq!(show("Result"), "success", "{}", journal());
    assert_eq!(show("ExecMainStatus"), "0");
    assert!(journal().contains("SIGTERM"), "{}", journal());
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn ctl_set_and_save_survive_a_restart() {
    installed();
    let _nodes = Nodes::start();
    let _stopped = start_service();
    let before = ctl_ok(&["get", "controller.k_v"]);
    assert_eq!(before["value"], 5.0, "the default k_v: {before}");
    ctl_ok(&["set", "controller.k_v", "4"]);
    let saved = ctl_ok(&["save"]);
    assert_eq!(saved["keys_written"], 1, "{saved}");
    assert_eq!(saved["path"], CONFIG);
    let text = std::fs::read_to_string(CONFIG).expect("read the saved config");
    assert!(text.contains("k_v = 4.0"), "{text}");
    assert!(
        text.contains("# k_v: approach gain"),
        "save lost the comments:\n{text}"
    );
    let owner = ok("stat", &["-c", "%U %a", CONFIG]);
    assert_eq!(owner.trim(), "phonotaxis 644", "the file the daemon wrote");
    ok(BIN, &["check-config", CONFIG]);

    ok("systemctl", &["restart", UNIT]);
    let after = ctl_ok(&["get", "controller.k_v"]);
    assert_eq!(after["value"], 4.0, "k_v after the restart: {after}");
}

/// The installed rules file.
const RULES: &str = "/etc/udev/rules.d/70-phonotaxis.rules";
/// Rules derived from it for the rig's virtual devices.
const RIG_RULES: &str = "/etc/udev/rules.d/71-phonotaxis-rig.rules";

/// The active rule of the installed file that contains `needle`.
fn rule_with(text: &str, needle: &str) -> String {
    text.lines()
        .find(|l| !l.trim_start().starts_with('#') && l.contains(needle))
        .unwrap_or_else(|| panic!("no active rule with {needle} in {RULES}"))
        .to_owned()
}

/// Removes the derived rules and gives the Loopback card its id back.
struct RigRules;

impl Drop for RigRules {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(RIG_RULES);
        let _ = run("udevadm", &["control", "--reload"]);
        let _ = std::fs::write("/sys/class/sound/card0/id", "Loopback");
        let _ = run("ip", &["link", "del", "robotcan"]);
    }
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn udev_rules_parse_and_their_forms_name_devices() {
    installed();
    // As shipped, udev reads the file and the placeholders match nothing: it
    // says nothing else about the file (a syntax error or a match would be
    // logged as "RULES:LINE ...").
    let (_, out, err) = run(
        "udevadm",
        &["test", "--action=add", "/sys/class/sound/card0"],
    );
    let all = format!("{out}{err}");
    let ours: Vec<&str> = all.lines().filter(|l| l.contains(RULES)).collect();
    let read_line = format!("Reading rules file: {RULES}");
    assert!(
        ours.contains(&read_line.as_str()) && ours.iter().all(|l| *l == read_line),
        "udevadm test on the Loopback card:\n{}",
        ours.join("\n")
    );
    let cards = std::fs::read_to_string("/proc/asound/cards").expect("cards");
    assert!(
        !cards.contains("robotmic"),
        "the shipped rule matched: {cards}"
    );

    // The same rules with the hardware match keys swapped for the rig's
    // devices: the gs_usb rule (renames a CAN interface, sets its queue) and
    // the sound rule (sets the ALSA card id).
    let text = std::fs::read_to_string(RULES).expect("the installed rules");
    let can = rule_with(&text, "ATTRS{serial}==\"YOUR_ADAPTER_SERIAL\"")
        .replace(
            "KERNEL==\"can*\", ATTRS{idVendor}==\"1d50\", ATTRS{idProduct}==\"606f\", ATTRS{serial}==\"YOUR_ADAPTER_SERIAL\"",
            "KERNEL==\"vcanrig*\"",
        )
        .replace("ATTR{tx_queue_len}=\"1000\"", "ATTR{tx_queue_len}=\"777\"");
    let sound = rule_with(&text, "ATTR{id}=\"robotmic\"").replace(
        "ATTRS{idVendor}==\"YOUR_VENDOR_ID\", ATTRS{idProduct}==\"YOUR_PRODUCT_ID\"",
        "DRIVERS==\"snd_aloop\"",
    );
    assert!(
        can.contains("vcanrig") && sound.contains("snd_aloop"),
        "{can}\n{sound}"
    );
    let _cleanup = RigRules;
    std::fs::write(RIG_RULES, format!("{can}\n{sound}\n")).expect("write the rig rules");
    ok("udevadm", &["control", "--reload"]);

    ok("ip", &["link", "add", "vcanrig0", "type", "vcan"]);
    ok("udevadm", &["settle"]);
    let link = wait_for(
        "the interface renamed to robotcan",
        Duration::from_secs(20),
        || {
            let (found, out, _) = run("ip", &["link", "show", "robotcan"]);
            found.then_some(out)
        },
    );
    assert!(link.contains("qlen 777"), "tx_queue_len not set: {link}");

    ok(
        "udevadm",
        &[
            "trigger",
            "--action=add",
            "--settle",
            "/sys/class/sound/card0",
        ],
    );
    let cards = std::fs::read_to_string("/proc/asound/cards").expect("cards");
    assert!(
        cards.contains("[robotmic"),
        "the card id was not set:\n{cards}"
    );
    // ALSA opens the card by its new id.
    let (found, out, err) = run("arecord", &["-l"]);
    assert!(found && out.contains("robotmic"), "{out}{err}");
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init and the .deb: run by scripts/test"]
fn purge_stops_the_daemon_and_removes_the_package_s_files() {
    installed();
    let _nodes = Nodes::start();
    let stopped = start_service();
    // A save makes the daemon's user own the config file.
    ctl_ok(&["set", "controller.k_phi", "2.5"]);
    ctl_ok(&["save"]);
    ok("dpkg", &["--purge", "phonotaxis"]);
    // The unit is gone after the purge: what systemd still knows of it, and
    // the daemon's own last words.
    let state = ["ActiveState", "Result"].map(|p| {
        let (_, v, _) = run("systemctl", &["show", "--value", "-p", p, UNIT]);
        format!("{p}={}", v.trim())
    });
    let log = journal();
    let left: Vec<&str> = [
        BIN,
        "/etc/phonotaxis",
        RULES,
        "/usr/lib/systemd/system/phonotaxis.service",
        "/usr/lib/sysusers.d/phonotaxis.conf",
    ]
    .into_iter()
    .filter(|p| Path::new(p).exists())
    .collect();
    // The user stays (Debian practice), so a reinstall finds it.
    let (user_kept, _, _) = run("id", &["phonotaxis"]);
    drop(stopped);
    // Put the package back for the other tests (any order), then judge.
    install_fresh();
    assert_eq!(
        state,
        ["ActiveState=inactive", "Result=success"].map(str::to_owned),
        "purge must stop the daemon cleanly:\n{log}"
    );
    assert!(
        log.contains("phonotaxis stopped; last setpoint was zero"),
        "no clean stop in the journal:\n{log}"
    );
    assert!(!log.contains("Watchdog timeout"), "{log}");
    assert!(left.is_empty(), "purge left {left:?}");
    assert!(user_kept, "purge removed the phonotaxis user");
    let stat = ok("stat", &["-c", "%U:%G %a", "/etc/phonotaxis"]);
    assert_eq!(stat.trim(), "root:phonotaxis 775");
}
