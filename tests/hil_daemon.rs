//! The HIL suite proper: the real `phonotaxis run` on vcan0 and the
//! Loopback capture device, against `phonotaxis sim-node` playing the
//! robot's hardware on vcan0 and the Loopback playback device (cases
//! a–h, and the same cases on the `odrive` profile, estop then start, the
//! drivers' watchdog, bus-off and an interface that goes down; case o:
//! a run recorded with `--record` replays bit-identically).
//!
//! Profiles: [`Profile::Phonotaxis`] (the default), [`Profile::Odrive`]
//! (`[can] profile = "odrive"`: sim-node emulates two ODrive CAN Simple
//! axes) and [`Profile::Cia402`] (two emulated CANopen CiA 402
//! drives, booted over NMT and SDO by the daemon). The cases that exercise
//! the drive link run on all three: reach the speaker, estop then start,
//! the watchdog, SIGTERM; on cia402 also heartbeat loss and garbage.
//!
//! Every test is ignored: a plain `cargo test` on a machine without vcan
//! reports them as not run; `scripts/hil` runs them in the VM (or natively
//! with `--native`), one at a time (they share vcan0 and the card).
//!
//! The rig itself (config, sim-node and the daemon, the bus capture):
//! tests/hil_support/rig.rs.

mod hil_support;
mod venv;

use hil_support::rig::{Capture, Profile, Rig, is_zero, moving, run_ok};
use hil_support::{Candump, can_iface, out_dir};
use phonotaxis::protocol::can::{CAN_ERR_FLAG, WireMode, errframe as ef};
use socketcan::{CanSocket, Socket};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn reaches_the_speaker(profile: Profile) {
    // The shipped pilot: the paper's controller overshoots into the speaker
    // (docs/controller.md), which the settled criterion counts as a collision.
    let mut rig = Rig::start_on("table2-none-p1-s45", true, profile);
    rig.start_robot();
    rig.wait(90.0, "the robot reaches the speaker", || {
        rig.node()["outcome"] == "success"
    });
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn a_without_obstacles_the_robot_reaches_the_speaker() {
    reaches_the_speaker(Profile::Phonotaxis);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn a_odrive_without_obstacles_the_robot_reaches_the_speaker() {
    reaches_the_speaker(Profile::Odrive);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn a_cia402_without_obstacles_the_robot_reaches_the_speaker() {
    reaches_the_speaker(Profile::Cia402);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn b_with_an_obstacle_the_improved_pilot_gets_round_it() {
    // Table II's 60 s limit is too tight on this rig: in lockstep the
    // shipped pilot settles here at 35.6 s, but on the real-time path in
    // the TCG guest (deadline misses, the governor's latency allowance) it
    // once was still creeping into r_s at 60 s (0.49 m from the source, no
    // contact). The rig gives it 110 s of simulated time; the verdict is
    // still "settled", and any contact fails at once.
    let mut s = phonotaxis::sim::Scenario::builtin("table2-high-p1-s0").expect("built in");
    s.timeout_s = 110.0;
    let path = out_dir().join("table2-high-p1-s0-110s.toml");
    std::fs::write(&path, toml::to_string(&s).expect("the scenario serializes"))
        .expect("write the scenario");
    let mut rig = Rig::start(path.to_str().expect("a UTF-8 path"), true);
    rig.start_robot();
    rig.wait(130.0, "the robot gets round the obstacle", || {
        let n = rig.node();
        assert_ne!(n["outcome"], "collision", "{n}");
        n["outcome"] == "success"
    });
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn c_ctl_start_stop_status_and_set_work_on_the_running_daemon() {
    let mut rig = Rig::start("table2-none-p1-s45", false);
    let s = rig.status();
    assert_eq!(s["ok"], true, "{s}");
    assert_eq!(s["state"], "disarmed", "{s}");
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    let (ok, r) = rig.ctl(&["stop"]);
    assert!(ok, "{r}");
    rig.wait(20.0, "the daemon disarms after the ramp", || {
        rig.status()["state"] == "disarmed"
    });
    rig.wait(10.0, "the drivers stop", || !moving(&rig.node()));
    let (ok, r) = rig.ctl(&["set", "controller.k_v", "3.5"]);
    assert!(ok, "{r}");
    let (ok, r) = rig.ctl(&["get", "controller.k_v"]);
    assert!(ok, "{r}");
    assert_eq!(r["value"], 3.5, "{r}");
    let (ok, r) = rig.ctl(&["set", "controller.k_v", "nan"]);
    assert!(!ok, "a NaN gain is refused: {r}");
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn d_infrared_silence_gives_zero_setpoints_within_the_timeout() {
    // The IR timeout is 0.5 s in the rig: 1.5 s is it, one tick and a
    // generous emulation allowance.
    let mut rig = silence_gives_zero(Profile::Phonotaxis, "ir", "infrared", 1500);
    assert_eq!(rig.sigterm().code(), Some(0));
}

/// While the robot drives, sim-node's `mute-WHAT`: the daemon faults
/// naming `fault`, and from `allowance_ms` after the mute on, every
/// setpoint in the raw capture is zero (and they keep coming). Then
/// `unmute-WHAT` and a `start` that is accepted again.
fn silence_gives_zero(profile: Profile, what: &str, fault: &str, allowance_ms: u64) -> Rig {
    let mut rig = Rig::start_on("table2-none-p1-s45", false, profile);
    let cap = Capture::on(profile);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    rig.node_cmd(&format!("mute-{what}"));
    let muted = Instant::now();
    rig.wait_fault(10.0, fault);
    // A whole second of frames past the allowance, however soon the fault
    // came (a fixed sleep after it left a window as short as the
    // detection latency, and an empty one failed "setpoints keep coming").
    let from = muted + Duration::from_millis(allowance_ms);
    let until = from + Duration::from_secs(1);
    std::thread::sleep(until.saturating_duration_since(Instant::now()));
    let after = cap.since(from);
    assert!(!after.is_empty(), "setpoints keep coming");
    assert!(
        after.iter().all(is_zero),
        "non-zero setpoint after the {fault} timeout"
    );
    rig.node_cmd(&format!("unmute-{what}"));
    rig.start_robot();
    rig
}

fn sigterm_leaves_zero(profile: Profile) {
    let mut rig = Rig::start_on("table2-none-p1-s45", false, profile);
    let cap = Capture::on(profile);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    let t = Instant::now();
    assert_eq!(rig.sigterm().code(), Some(0));
    std::thread::sleep(Duration::from_millis(300));
    let frames = cap.since(t);
    let last = frames.last().expect("frames after SIGTERM");
    assert!(is_zero(last), "the last setpoint is zero: {:?}", last.1);
    assert_ne!(last.1, WireMode::Velocity, "the drivers are left disarmed");
    rig.wait(10.0, "the drives stop", || !moving(&rig.node()));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn e_sigterm_leaves_final_zero_setpoints_on_the_bus() {
    sigterm_leaves_zero(Profile::Phonotaxis);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn e_odrive_sigterm_leaves_the_axes_idle() {
    sigterm_leaves_zero(Profile::Odrive);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn e_cia402_sigterm_leaves_the_drives_disabled() {
    sigterm_leaves_zero(Profile::Cia402);
}

fn estop_then_start(profile: Profile) {
    let mut rig = Rig::start_on("table2-none-p1-s45", false, profile);
    let cap = Capture::on(profile);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    let t = Instant::now();
    let (ok, r) = rig.ctl(&["estop"]);
    assert!(ok, "{r}");
    rig.wait(10.0, "the drives stop", || !moving(&rig.node()));
    assert_eq!(rig.status()["state"], "estop");
    // From the first estop frame on the bus (`ctl` itself takes a while to
    // start in the emulated machine), nothing but zero.
    let first = cap
        .since(t)
        .iter()
        .find(|f| f.1 == WireMode::Estop)
        .map(|f| f.0)
        .expect("the estop reached the bus");
    let after = cap.since(first);
    assert!(after.iter().all(is_zero), "motion after the estop frame");
    // The drives latch the estop; start (retried: on ODrive the first one
    // clears the latched axis errors) brings the robot back.
    rig.start_robot();
    rig.wait(30.0, "the wheels turn again", || moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn i_estop_stops_at_once_and_start_recovers() {
    estop_then_start(Profile::Phonotaxis);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn i_odrive_estop_stops_at_once_and_start_recovers() {
    estop_then_start(Profile::Odrive);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn i_cia402_estop_quick_stops_and_start_recovers() {
    estop_then_start(Profile::Cia402);
}

fn watchdog_stops_a_frozen_daemon(profile: Profile) {
    let mut rig = Rig::start_on("table2-none-p1-s45", false, profile);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    // The daemon freezes: no more setpoints. The drives' own watchdog
    // (setpoint_timeout_s = 0.5 in the rig) must stop the wheels.
    rig.signal(libc::SIGSTOP);
    let frozen = Instant::now();
    let end = frozen + Duration::from_secs(10);
    while moving(&rig.node()) {
        assert!(Instant::now() < end, "still driving: {}", rig.node());
        std::thread::sleep(Duration::from_millis(50));
    }
    let drivers = rig.node()["drivers"].clone();
    rig.signal(libc::SIGCONT);
    assert!(
        drivers
            .as_array()
            .is_some_and(|d| d.iter().all(|s| s == "fault")),
        "the watchdog latched: {drivers}"
    );
    // The daemon wakes up to stale feedback ages and a latched driver
    // fault: it must not drive again on its own.
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        !moving(&rig.node()),
        "moved after the watchdog: {}",
        rig.node()
    );
    rig.start_robot();
    rig.wait(30.0, "the wheels turn again", || moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn j_the_drivers_watchdog_stops_the_wheels_when_the_daemon_freezes() {
    watchdog_stops_a_frozen_daemon(Profile::Phonotaxis);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn j_odrive_the_axes_watchdog_stops_the_wheels_when_the_daemon_freezes() {
    watchdog_stops_a_frozen_daemon(Profile::Odrive);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn j_cia402_the_rpdo_deadline_stops_the_wheels_when_the_daemon_freezes() {
    watchdog_stops_a_frozen_daemon(Profile::Cia402);
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn n_cia402_heartbeat_loss_gives_zero_setpoints() {
    // The drives go silent (no heartbeat, no TPDO): stale feedback, as on
    // the other profiles, and nothing but zero on the bus after the
    // heartbeat timeout (1 s in the rig) and an emulation allowance.
    let mut rig = silence_gives_zero(Profile::Cia402, "drivers", "heartbeat", 2000);
    rig.wait(30.0, "the wheels turn again", || moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn f_cia402_garbage_and_a_flood_leave_the_daemon_up() {
    garbage_and_flood(Profile::Cia402);
}

/// Writes `n` standard data frames, 1 ms apart, drawn from a seeded
/// generator: any identifier, length (0 to 8) and payload, except the
/// identifiers the daemon itself transmits on. A frame there is not
/// garbage the daemon receives: on CiA 402 a random RPDO1 with the "enable
/// operation" bits would be the test driving the emulated drives, and the
/// capture would count it as the daemon's (cangen's random identifiers hit
/// 0x201 about twice in 2000 frames, and one such frame failed CI once).
fn flood(profile: Profile, n: usize, seed: u64) {
    use socketcan::{CanFrame, EmbeddedFrame, StandardId};
    let c = profile.can_config();
    let ours = phonotaxis::protocol::can::DeviceCodec::from_config(&c)
        .expect("codec")
        .receive_filters();
    let s = CanSocket::open(&can_iface()).expect("open the CAN interface");
    let mut x = seed | 1;
    let mut next = move || {
        // xorshift64: reproducible, and enough for garbage.
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut sent, end) = (0, Instant::now() + Duration::from_secs(30));
    while sent < n {
        assert!(
            Instant::now() < end,
            "flood: {sent} of {n} frames sent in 30 s"
        );
        let r = next();
        let id = (r & 0x7FF) as u16;
        let len = ((r >> 11) % 9) as usize;
        let data = next().to_le_bytes();
        let Some(ours_too) = phonotaxis::protocol::can::Frame::standard(id, &data[..len]) else {
            continue;
        };
        if ours.passes(&ours_too) {
            continue;
        }
        let f = StandardId::new(id)
            .and_then(|i| CanFrame::new(i, &data[..len]))
            .expect("a classic frame");
        // A full transmit queue (ENOBUFS) drops the frame: the flood is
        // about the receive side, so count only what went out.
        if s.write_frame(&f).is_ok() {
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Writes a Linux error frame (`CAN_ERR_FLAG | classes`, `data[1]` =
/// controller status) on the CAN interface. vcan loops it back to every
/// raw socket whose error mask has one of its classes: the daemon's receive
/// path sees what a real controller's driver would report.
fn inject_error_frame(classes: u32, controller: u8) {
    use std::os::fd::AsRawFd;
    let s = CanSocket::open(&can_iface()).expect("open the CAN interface");
    let mut frame = [0u8; 16]; // struct can_frame
    frame[0..4].copy_from_slice(&(CAN_ERR_FLAG | classes).to_ne_bytes());
    frame[4] = 8;
    frame[9] = controller;
    // SAFETY: write(2) of a 16-byte struct can_frame from a live buffer to
    // our own open raw CAN socket.
    let n = unsafe { libc::write(s.as_raw_fd(), frame.as_ptr().cast(), frame.len()) };
    assert_eq!(
        n,
        16,
        "write an error frame: {}",
        std::io::Error::last_os_error()
    );
}

fn bus(rig: &Rig) -> String {
    rig.status()["can"]["bus"].as_str().unwrap_or("").to_owned()
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn k_bus_off_faults_a_warning_does_not_hide_it_and_a_restart_recovers() {
    let mut rig = Rig::start("table2-none-p1-s45", false);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    inject_error_frame(ef::CAN_ERR_BUSOFF, 0);
    rig.wait(10.0, "bus-off seen", || bus(&rig) == "BusOff");
    rig.wait_fault(10.0, "bus-off");
    rig.wait(10.0, "the drives stop", || !moving(&rig.node()));
    // A warning-level report after bus-off must not make it look better.
    inject_error_frame(ef::CAN_ERR_CRTL, ef::CAN_ERR_CRTL_TX_WARNING);
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(bus(&rig), "BusOff", "{}", rig.status());
    let (ok, r) = rig.ctl(&["start"]);
    assert!(!ok, "start refused while bus-off: {r}");
    // Not subscribed: a bus error (one per bad frame on a real bus).
    let before = rig.status()["can"]["error_frames"].as_u64().unwrap_or(0);
    inject_error_frame(ef::CAN_ERR_BUSERROR, 0);
    // The controller restarted (restart-ms, or `ip link set can0 type can
    // restart`): error-active again, start works.
    inject_error_frame(ef::CAN_ERR_RESTARTED, 0);
    rig.wait(10.0, "error-active again", || bus(&rig) == "ErrorActive");
    let after = rig.status()["can"]["error_frames"].as_u64().unwrap_or(0);
    assert_eq!(after, before + 1, "only the restart frame was delivered");
    rig.start_robot();
    assert_eq!(rig.sigterm().code(), Some(0));
}

fn ip_link(state: &str) {
    let ok = Command::new("ip")
        .args(["link", "set", can_iface().as_str(), state])
        .status()
        .expect("run ip");
    assert!(ok.success(), "ip link set {state}");
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn l_interface_down_faults_and_up_reopens() {
    let mut rig = Rig::start("table2-none-p1-s45", false);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    let opens = rig.status()["can"]["opens"].as_u64().unwrap_or(0);
    ip_link("down");
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        rig.wait_fault(10.0, "interface down");
    }));
    ip_link("up");
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
    rig.wait(20.0, "reopened", || {
        rig.status()["can"]["opens"].as_u64().unwrap_or(0) > opens
    });
    assert_eq!(rig.status()["state"], "fault", "latched until start");
    assert!(
        !moving(&rig.node()),
        "no motion on its own after the reopen"
    );
    rig.start_robot();
    rig.wait(30.0, "the wheels turn again", || moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn m_the_receive_socket_subscribes_to_the_recommended_error_mask() {
    let rx = phonotaxis::daemon::adapters::can_socket::open_rx(
        &can_iface(),
        &[],
        Duration::from_millis(50),
    )
    .expect("open the receive socket");
    assert_eq!(
        rx.error_mask().expect("getsockopt"),
        ef::RECOMMENDED_ERR_MASK,
        "CAN_RAW_ERR_FILTER"
    );
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn f_garbage_and_a_flood_leave_the_daemon_up_and_count_rejections() {
    garbage_and_flood(Profile::Phonotaxis);
}

fn garbage_and_flood(profile: Profile) {
    let mut rig = Rig::start_on("table2-none-p1-s45", false, profile);
    let cap = Capture::on(profile);
    rig.wait(20.0, "feedback heard", || {
        rig.status()["active_faults"]
            .as_array()
            .is_some_and(Vec::is_empty)
    });
    let before = rig.status()["can"]["frames_rejected"].as_u64().unwrap_or(0);
    let t = Instant::now();
    rig.node_cmd("garbage 200");
    flood(profile, 2000, 0x5EED_F100D);
    // Extended frames at random from cangen (can-utils), 1 ms apart: every
    // profile is 11-bit, so the daemon's exact filters drop them all.
    let cangen = Command::new("cangen")
        .args([
            can_iface().as_str(),
            "-e",
            "-i",
            "-g",
            "1",
            "-n",
            "2000",
            "-L",
            "r",
        ])
        .status();
    assert!(
        cangen.as_ref().is_ok_and(|s| s.success()),
        "cangen: {cangen:?}"
    );
    rig.wait(20.0, "rejections counted", || {
        rig.status()["can"]["frames_rejected"].as_u64().unwrap_or(0) > before
    });
    let s = rig.status();
    assert_eq!(s["ok"], true, "still answering: {s}");
    // Disarmed all along: no motion artefact on the bus.
    let moved: Vec<_> = cap.since(t).into_iter().filter(|f| !is_zero(f)).collect();
    assert!(
        moved.is_empty(),
        "motion commands on the bus, {} of them, the first {:?} s after the garbage began: {:?}",
        moved.len(),
        moved.first().map(|f| f.0.duration_since(t).as_secs_f64()),
        moved.first()
    );
    assert!(!moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn g_when_the_audio_stops_the_robot_stops_approaching() {
    let mut rig = Rig::start("table2-none-p1-s45", false);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    rig.node_cmd("mute-audio");
    rig.wait(20.0, "the robot comes to rest", || !moving(&rig.node()));
    let d0 = rig.node()["distance_m"].as_f64().unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let d1 = rig.node()["distance_m"].as_f64().unwrap();
    assert!(
        (d1 - d0).abs() < 0.02,
        "no approach without sound: {d0} -> {d1}"
    );
    assert_eq!(rig.status()["state"], "running", "silence is no fault");
    assert_eq!(rig.sigterm().code(), Some(0));
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn h_a_candump_log_of_a_run_decodes_with_the_dbc() {
    let dump = Candump::start("hil-run.candump");
    let mut rig = Rig::start("table2-none-p1-s45", false);
    rig.start_robot();
    rig.wait(20.0, "the wheels turn", || moving(&rig.node()));
    assert_eq!(rig.sigterm().code(), Some(0));
    let log = dump.stop();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let py = venv::python("the candump check needs cantools");
    let script = r#"
import sys, cantools
db = cantools.database.load_file(sys.argv[1])
ids = {m.frame_id for m in db.messages}
seen = {}
for line in open(sys.argv[2]):
    parts = line.split()
    if len(parts) < 3 or '#' not in parts[2]:
        continue
    fid, data = parts[2].split('#', 1)
    fid = int(fid, 16)
    if fid not in ids:
        continue
    m = db.get_message_by_frame_id(fid)
    m.decode(bytes.fromhex(data))
    seen[m.name] = seen.get(m.name, 0) + 1
print(' '.join(f'{k}={v}' for k, v in sorted(seen.items())))
"#;
    let out = run_ok(
        Command::new(py)
            .arg("-c")
            .arg(script)
            .arg(root.join("config/phonotaxis.dbc"))
            .arg(&log),
    );
    for name in ["Setpoint", "Encoder", "Status", "Ir"] {
        assert!(
            out.split_whitespace()
                .any(|w| w.to_lowercase().starts_with(&name.to_lowercase())),
            "no {name} message decoded: {out}"
        );
    }
}

#[test]
#[ignore = "needs vcan0 and the snd-aloop Loopback card: run by scripts/hil"]
fn o_a_run_recorded_on_the_interfaces_replays_bit_identically() {
    // The daemon records what it took from vcan0 and the Loopback card
    // (`run --record`); `replay` feeds that through the control core on a
    // virtual clock and must give every recorded setpoint bit for bit.
    let dir = tempfile::tempdir().expect("a temp dir");
    let rec = dir.path().join("hil-run.mcap");
    let rec_arg = rec.to_str().expect("a UTF-8 path");
    let mut rig = Rig::launch(
        "table2-none-p1-s45",
        true,
        Profile::Phonotaxis,
        [&[], &["--record", rec_arg]],
        |_| {},
    );
    rig.start_robot();
    rig.wait(30.0, "the wheels turn", || moving(&rig.node()));
    std::thread::sleep(Duration::from_secs(4));
    assert_eq!(rig.sigterm().code(), Some(0));

    let file = phonotaxis::record::mcap_read::McapFile::open(&rec).expect("the recording opens");
    assert!(!file.truncated, "the daemon finished the file at SIGTERM");
    let same = phonotaxis::replay::replay(&file, None).expect("the recording replays");
    eprintln!(
        "replay: {} ticks, {} differ, warnings {:?}",
        same.ticks, same.diverged, same.warnings
    );
    assert!(same.ticks > 200, "{} ticks", same.ticks);
    assert!(
        same.pairs.iter().any(|p| p.recorded[0].abs() > 0.5),
        "the robot drove (otherwise bit-identity proves little)"
    );
    assert!(same.warnings.is_empty(), "{:?}", same.warnings);
    assert_eq!(
        same.diverged, 0,
        "{} of {} ticks differ, first: {:?}",
        same.diverged, same.ticks, same.first_divergence
    );
    let out = Command::new(hil_support::phonotaxis_bin())
        .arg("replay")
        .arg(&rec)
        .output()
        .expect("run replay");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("bit-identical"), "{text}");
}
