//! The CANopen CiA 402 profile on vcan0 in the VM rig: the real `phonotaxis run` as CANopen
//! master of CiA 402 drives, timed and checked from a `candump -L` of the
//! bus that the Python `canopen` package decodes
//! (tests/canopen/cia402_peer.py `--decode`: the log replayed through the
//! package's own SDO server, so the PDO mapping the daemon configured is
//! what decodes the PDOs).
//!
//! - Against two drives that nobody here wrote: the package's LocalNode,
//!   SdoServer and NmtSlave on python-can's socketcan interface
//!   (`cia402_peer.py --bus vcan0`), with sim-node playing only the
//!   infrared node and the microphones (`--mute-drivers`: its emulated
//!   drives hear the commands and move the simulated world, but send
//!   nothing). The daemon must boot, configure, enable, drive and stop
//!   them.
//! - Against sim-node's emulated drives, the same timing.
//!
//! Target: NMT reset → "operation enabled" (the drive's own statusword,
//! TPDO2) on both nodes in ≤ 1 s. The daemon runs with `--autostart`, so
//! the time is the boot plus the power state machine, no client in it.
//! The emulated drives are held to it. The Python drives are not: in the
//! TCG guest the package answers each SDO transfer in tens of ms (the
//! boot is 48 of them per node), so the test holds the daemon's own share,
//! its turnaround after each answer, to ≤ 5 ms, and prints the figures.
//! The rig's SDO allowance (0.5 s per answer) is wider than shipped; with
//! the Python drives the control loop runs at 50 Hz (Python in the TCG
//! guest cannot answer SYNC at 200 Hz next to the daemon and sim-node).
//!
//! Ignored in a plain `cargo test` (no vcan); `scripts/hil` runs it. Needs
//! the venv of `scripts/setup` (`.cache/venv`), visible in the guest
//! through the rig's read-only host root.

mod canopen;
mod hil_support;
mod venv;

use hil_support::rig::{Profile, Rig, run_ok};
use hil_support::{Candump, ChildGuard, can_iface};
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const EDS: &str = "tests/canopen/cia402_drive.eds";
const PEER: &str = "tests/canopen/cia402_peer.py";
const NODES: [&str; 2] = ["1", "2"];
/// The drives' heartbeat period with the Python drives, ms.
const HEARTBEAT_MS: u16 = 500;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn python() -> PathBuf {
    venv::python("the CANopen interop test needs Python canopen")
}

/// The log decoded by the package: `"<ms> ms <who> <what>"` lines.
fn decode(log: &Path) -> Vec<String> {
    let out = run_ok(
        Command::new(python())
            .arg(root().join(PEER))
            .arg("--decode")
            .arg(log)
            .arg(root().join(EDS))
            .args(NODES),
    );
    let v: Value = serde_json::from_str(out.trim()).expect("the decoder's JSON");
    let lines: Vec<String> = v["decoded"]
        .as_array()
        .expect("decoded lines")
        .iter()
        .map(|l| l.as_str().expect("a line").to_owned())
        .collect();
    std::fs::write(log.with_extension("decoded"), lines.join("\n")).expect("keep the decoding");
    lines
}

fn ms(line: &str) -> u64 {
    line.split_whitespace()
        .next()
        .and_then(|m| m.parse().ok())
        .expect("a time")
}

/// ms from the last NMT reset before the first "operation enabled"
/// statusword of `node` to that statusword.
fn reset_to_enabled_ms(lines: &[String], node: &str) -> u64 {
    let enabled = lines
        .iter()
        .position(|l| {
            l.contains(&format!("drive  TPDO2 node {node} Statusword="))
                && l.rsplit('=')
                    .next()
                    .and_then(|v| v.parse::<u16>().ok())
                    .is_some_and(|sw| sw & 0x6F == 0x27)
        })
        .unwrap_or_else(|| panic!("node {node} never reported operation enabled"));
    let reset = lines[..enabled]
        .iter()
        .rposition(|l| l.contains("master NMT reset communication"))
        .expect("an NMT reset before it");
    ms(&lines[enabled]) - ms(&lines[reset])
}

/// The SDO exchange of `node`'s boot from the candump: the drive's answer
/// times (request → response) and the master's turnarounds (response →
/// its next request), ms.
fn sdo_times(lines: &[String], node: &str) -> (Vec<u64>, Vec<u64>) {
    let req = format!("master SDO request node {node} ");
    let resp = format!("drive  SDO response node {node} ");
    let (mut answer, mut turn) = (Vec::new(), Vec::new());
    let (mut asked, mut answered) = (None, None);
    for l in lines {
        if l.contains(&req) {
            if let Some(t) = answered.take() {
                turn.push(ms(l) - t);
            }
            asked = Some(ms(l));
        } else if l.contains(&resp)
            && let Some(t) = asked.take()
        {
            answer.push(ms(l) - t);
            answered = Some(ms(l));
        }
    }
    (answer, turn)
}

fn median(v: &mut [u64]) -> u64 {
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

/// Prints and returns `node`'s NMT reset → operation enabled and the
/// daemon's median SDO turnaround, ms.
fn boot_timing(lines: &[String], node: &str, who: &str) -> (u64, u64) {
    let t = reset_to_enabled_ms(lines, node);
    let (mut answer, mut turn) = sdo_times(lines, node);
    let transfers = answer.len();
    let (a, m) = (median(&mut answer), median(&mut turn));
    eprintln!(
        "{who} drive node {node}: NMT reset -> operation enabled {t} ms (candump); \
         {transfers} SDO transfers, the drive answers in {a} ms (median), \
         the daemon asks again {m} ms after each answer (median)"
    );
    (t, m)
}

/// The order of the boot and the enable, as the package decodes the bus.
fn assert_sequence(lines: &[String]) {
    let first = |what: &str| {
        lines
            .iter()
            .position(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no '{what}' on the bus"))
    };
    for node in NODES {
        let order = [
            "master NMT reset communication".to_owned(),
            format!("drive  boot-up node {node}"),
            format!("SDO request node {node} download 0x6060.0 Modes of operation"),
            format!(
                "SDO request node {node} download 0x1600.1 RPDO1 mapping parameter/Mapped object 1"
            ),
            format!("master NMT start node {node}"),
            format!("drive  heartbeat node {node} OPERATIONAL"),
            format!("master RPDO1 node {node} Controlword=15 "),
        ];
        let at: Vec<usize> = order.iter().map(|w| first(w)).collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "node {node}: {at:?}");
    }
    let aborts: Vec<&String> = lines.iter().filter(|l| l.contains("abort")).collect();
    assert!(
        aborts
            .iter()
            .all(|l| l.contains("0x1400.5") || l.contains("0x6007")),
        "only optional objects may abort: {aborts:?}"
    );
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn python_canopen_drives_are_booted_enabled_driven_and_stopped_over_vcan() {
    let dump = Candump::start("hil-cia402-python.candump");
    let mut peer = None;
    let mut rig = Rig::launch(
        "table2-none-p1-s45",
        true,
        Profile::Cia402,
        [&["--mute-drivers"], &["--autostart"]],
        |config| {
            // Python in the emulated machine cannot keep up with SYNC and
            // two RPDOs at 200 Hz next to the daemon and sim-node: the
            // control loop (and so SYNC) runs at 50 Hz for this test, and
            // the drives' feedback may be as late as the peer lags (it
            // reports the lag: 0.3-1.4 s median, up to 3.3 s, measured).
            // The daemon waits 3 heartbeat periods for each of its 3
            // attempts to see a drive enabled: 500 ms periods give the
            // lagging peer 4.5 s.
            let text = std::fs::read_to_string(config).expect("the rig's config");
            let text = text
                .replacen("[control]\n", "[control]\nrate_hz = 50.0\n", 1)
                .replacen("encoder_timeout_s = 0.5", "encoder_timeout_s = 8.0", 1)
                .replacen(
                    "heartbeat_timeout_s = 1.0\nboot",
                    &format!(
                        "heartbeat_timeout_s = 5.0\nheartbeat_period_ms = {HEARTBEAT_MS}\nboot"
                    ),
                    1,
                );
            assert!(text.contains("encoder_timeout_s = 8.0") && text.contains("= 5.0\nheart"));
            std::fs::write(config, text).expect("write the config");
            let mut child = ChildGuard::new(
                Command::new(python())
                    .arg(root().join(PEER))
                    .args(["--bus", can_iface().as_str()])
                    .arg(root().join(EDS))
                    .args(NODES)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::piped())
                    .spawn()
                    .expect("start the Python drives"),
            );
            let mut out = BufReader::new(child.child().stdout.take().expect("its stdout"));
            let mut line = String::new();
            out.read_line(&mut line).expect("the peer's first line");
            assert_eq!(line.trim(), "ready", "the Python drives did not start");
            peer = Some((child, out));
        },
    );
    rig.wait(30.0, "running on the Python drives", || {
        rig.status()["state"] == "running"
    });
    // Driving: the daemon's setpoints reach the Python drives, their
    // TPDOs (position and velocity actual) keep its feedback fresh.
    std::thread::sleep(Duration::from_secs(5));
    let s = rig.status();
    assert_eq!(
        s["state"], "running",
        "still running on their feedback: {s}"
    );
    let (ok, r) = rig.ctl(&["stop"]);
    assert!(ok, "{r}");
    rig.wait(20.0, "disarmed after the ramp", || {
        rig.status()["state"] == "disarmed"
    });
    std::thread::sleep(Duration::from_secs(1));
    let (mut child, mut out) = peer.expect("the peer started");
    let mut stdin = child.child().stdin.take().expect("its stdin");
    writeln!(stdin, "Q").expect("quit the peer");
    drop(stdin);
    let mut summary = String::new();
    std::io::Read::read_to_string(&mut out, &mut summary).expect("the summary");
    assert!(child.child().wait().expect("the peer exits").success());
    let v: Value = serde_json::from_str(summary.trim()).expect("the summary's JSON");
    assert_eq!(rig.sigterm().code(), Some(0));
    let log = dump.stop();

    let reset = v["reset_ms"].as_u64().expect("the peer heard an NMT reset");
    eprintln!(
        "python drives: frame handling lag {} ms median, {} ms max; {} frames in, \
         {} s of CPU in {} s",
        v["lag_ms"]["median"], v["lag_ms"]["max"], v["frames_in"], v["cpu_s"], v["wall_s"]
    );
    for (node, cob) in [("1", 0x201), ("2", 0x202)] {
        let n = &v["nodes"][node];
        // What the daemon configured through the package's SDO server.
        canopen::assert_configured(n, node, 9, HEARTBEAT_MS, cob);
        let enabled = n["enabled_ms"].as_u64().expect("enabled once");
        eprintln!(
            "python drive node {node}: NMT reset -> operation enabled {} ms (its own clock)",
            enabled - reset
        );
        assert!(
            n["max_target_velocity"].as_i64().unwrap_or(0) > 0,
            "node {node} never driven: {n}"
        );
        assert_ne!(n["cia402"], "operation enabled", "stopped: {n}");
    }
    let lines = decode(&log);
    assert_sequence(&lines);
    for node in NODES {
        let (t, m) = boot_timing(&lines, node, "python");
        // ≤ 1 s is the target; Python in the TCG guest answers each SDO
        // transfer in tens of ms, so here the bound is the rig's: the
        // daemon's own share is its turnaround, held to a few ms.
        assert!(t <= 5000, "node {node}: {t} ms");
        assert!(m <= 5, "node {node}: the daemon's turnaround {m} ms");
        let rpdo: Vec<&String> = lines
            .iter()
            .filter(|l| l.contains(&format!("master RPDO1 node {node} ")))
            .collect();
        assert!(
            rpdo.iter()
                .any(|l| l.contains("Controlword=15 ") && !l.ends_with("Target velocity=0")),
            "node {node} never got a velocity"
        );
        assert!(
            rpdo.last()
                .is_some_and(|l| l.ends_with("Target velocity=0") && !l.contains("=15 ")),
            "node {node}: the last RPDO is not a disabled zero: {:?}",
            rpdo.last()
        );
    }
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn emulated_drives_go_from_nmt_reset_to_operation_enabled_within_1_s_over_vcan() {
    let dump = Candump::start("hil-cia402-emulated.candump");
    let mut rig = Rig::launch(
        "table2-none-p1-s45",
        true,
        Profile::Cia402,
        [&[], &["--autostart"]],
        |_| {},
    );
    rig.wait(30.0, "running on the emulated drives", || {
        rig.status()["state"] == "running"
    });
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(rig.sigterm().code(), Some(0));
    let log = dump.stop();
    let lines = decode(&log);
    assert_sequence(&lines);
    for node in NODES {
        let (t, _) = boot_timing(&lines, node, "emulated");
        assert!(t <= 1000, "node {node}: {t} ms");
    }
}
