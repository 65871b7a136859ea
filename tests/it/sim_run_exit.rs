//! `phonotaxis run --sim --exit-on-arrival` exits 1 on a
//! collision, and says so — also when the body first passes through the
//! arrival band (which the earlier first-entry criterion took for a
//! success before the body ran into the speaker).
//!
//! The collision is made certain by the world, not by a pilot: a constant
//! 200 N disturbance (`[plant]`) pushes the robot at the speaker harder
//! than its stalled drivers (≈ 100 N) can hold, whatever the daemon
//! commands. No hardware needed: `run --sim` is all in-process.

#![allow(clippy::unwrap_used)]

use std::io::Read as _;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SCENARIO: &str = r#"
name = "pushed-into-the-speaker"
timeout_s = 30.0
[room]
walls_m = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]
[speaker]
position_m = [1.0, 2.0]
body_radius_m = 0.1
[robot]
position_m = [2.6, 2.0]
heading_deg = 180.0
[plant]
disturbance_force_n = [-200.0, 0.0]
"#;

#[test]
fn run_sim_exit_on_arrival_exits_1_on_a_collision() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("pushed.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let config = dir.path().join("empty.toml");
    std::fs::write(&config, "").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(["run", "--sim", "--exit-on-arrival"])
        .arg("--config")
        .arg(&config)
        .arg("--scenario")
        .arg(&scenario)
        .arg("--socket")
        .arg(dir.path().join("ctl.sock"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("run --sim did not exit on the collision");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        err.contains("simulated robot: collision with the speaker"),
        "{err}"
    );
    assert!(err.contains("CONTACT"), "the progress line says so: {err}");
    assert_eq!(status.code(), Some(1), "{err}");
}
