//! Smoke suite of the rig booted with systemd as init (`scripts/hil
//! --systemd`): systemd is PID 1, answers `systemctl`, and a service it
//! starts reaches vcan0 and the Loopback card, as the packaged daemon's unit
//! will have to.
//!
//! `tests/hil_systemd_*.rs` run only under `--systemd`; every test is
//! ignored so a plain `cargo test` reports it as not run.

mod hil_support;

use hil_support::can_iface;
use socketcan::{CanFilter, CanSocket, EmbeddedFrame, Socket, SocketOptions, StandardId};
use std::process::Command;
use std::time::Duration;

fn output(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init: run by scripts/hil --systemd"]
fn pid_1_is_systemd_and_runs_this_suite_as_a_service() {
    let comm = std::fs::read_to_string("/proc/1/comm").expect("read /proc/1/comm");
    assert_eq!(comm.trim(), "systemd");
    // The suite is hil-run.service, a oneshot still starting while it runs.
    let state = Command::new("systemctl")
        .args(["is-active", "hil-run.service"])
        .output()
        .expect("run systemctl");
    assert_eq!(String::from_utf8_lossy(&state.stdout).trim(), "activating");
    let pid = output(Command::new("systemctl").args([
        "show",
        "--property=MainPID",
        "--value",
        "hil-run.service",
    ]));
    assert_ne!(pid.trim(), "0", "hil-run.service has a main process");
}

#[test]
#[ignore = "needs the VM rig booted with systemd as init: run by scripts/hil --systemd"]
fn a_service_started_by_systemd_reaches_vcan0_and_the_loopback_card() {
    let rx = CanSocket::open(&can_iface()).expect("open the CAN interface");
    rx.set_filters(&[CanFilter::new(0x7F0, 0x7FF)])
        .expect("set the kernel filter");
    // A transient service with the address families the daemon's unit allows.
    output(Command::new("systemd-run").args([
        "--wait",
        "--quiet",
        "--property=RestrictAddressFamilies=AF_UNIX AF_CAN",
        "cansend",
        &can_iface(),
        "7F0#5A",
    ]));
    let got = rx
        .read_frame_timeout(Duration::from_secs(10))
        .expect("the service's frame");
    assert_eq!(
        got.id(),
        socketcan::Id::Standard(StandardId::new(0x7F0).expect("an 11-bit id"))
    );
    assert_eq!(got.data(), &[0x5A]);

    let cards = output(Command::new("systemd-run").args([
        "--wait",
        "--pipe",
        "--quiet",
        "--property=DevicePolicy=closed",
        "--property=DeviceAllow=char-alsa rw",
        "aplay",
        "-l",
    ]));
    assert!(
        cards.contains("Loopback"),
        "aplay -l in a service lists no Loopback card:\n{cards}"
    );
}
