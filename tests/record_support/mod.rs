//! Shared by the recording tests: a short `run --sim --record` of the
//! shipped configuration, ended by SIGTERM like systemd would.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The shipped configuration.
pub fn shipped_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/phonotaxis.toml")
}

/// Runs the daemon on the simulator for `secs`, recording to
/// `dir/run.mcap`; returns the path and the daemon's stderr.
pub fn record_sim_run(dir: &Path, secs: f64, extra: &[&str]) -> (PathBuf, String) {
    let file = dir.join("run.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(["run", "--sim", "--autostart"])
        .arg("--config")
        .arg(shipped_config())
        .arg("--socket")
        .arg(dir.join("ctl.sock"))
        .arg("--record")
        .arg(&file)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start phonotaxis run --sim");
    std::thread::sleep(Duration::from_secs_f64(secs));
    // SAFETY: kill(2) on our own child's pid.
    let rc = unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    assert_eq!(rc, 0, "SIGTERM");
    let started = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("the daemon did not stop after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut err = String::new();
    use std::io::Read as _;
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("read stderr");
    (file, err)
}
