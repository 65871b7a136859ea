//! Shared helpers for the hardware-in-the-loop tests (`tests/hil_*.rs`).
//!
//! Purpose: one place for what every HIL test needs from the rig: the CAN
//! interface and ALSA device names, the artifacts directory, and a child
//! process guard. Include it with `mod hil_support;` (it is a directory, so
//! cargo does not build it as a test of its own, and `scripts/hil`, which
//! runs every `tests/hil_*.rs`, does not pick it up).
//!
//! Invariants: the tests run where vcan0 and the snd-aloop Loopback card
//! exist: inside the VM rig or natively (`scripts/hil [--native]`), which set
//! the `PHONOTAXIS_HIL*` environment variables read here. Every HIL test is
//! `#[ignore = ...]`d so a plain `cargo test` reports it as not run.
#![allow(dead_code)] // each test binary uses its own subset

pub mod rig;

use std::path::PathBuf;
use std::process::Child;

/// The CAN interface under test: `$PHONOTAXIS_HIL_CAN`, else `vcan0`.
pub fn can_iface() -> String {
    std::env::var("PHONOTAXIS_HIL_CAN").unwrap_or_else(|_| "vcan0".to_owned())
}

/// The snd-aloop playback side: what is played here is captured on
/// [`LOOPBACK_CAPTURE`]. Card `Loopback`, device 0, subdevice 0.
pub const LOOPBACK_PLAYBACK: &str = "hw:Loopback,0,0";
/// The snd-aloop capture side matching [`LOOPBACK_PLAYBACK`]: device 1,
/// subdevice 0.
pub const LOOPBACK_CAPTURE: &str = "hw:Loopback,1,0";

/// A writable directory for artifacts a test wants to keep (candump logs,
/// daemon logs): `$PHONOTAXIS_HIL_OUT`, which `scripts/hil` maps to
/// `target/hil/out` on the host. Falls back to the system temp directory.
pub fn out_dir() -> PathBuf {
    std::env::var_os("PHONOTAXIS_HIL_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir)
}

/// The `phonotaxis` binary that cargo built for the integration tests.
pub fn phonotaxis_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_phonotaxis"))
}

/// `candump -L` of the whole bus, into `name` under [`out_dir`].
#[derive(Debug)]
pub struct Candump {
    guard: ChildGuard,
    /// The log file.
    pub log: PathBuf,
}

impl Candump {
    /// Starts candump, and gives it a moment to bind in the emulated
    /// machine.
    pub fn start(name: &str) -> Candump {
        let log = out_dir().join(name);
        let file = std::fs::File::create(&log).expect("create the candump log");
        let guard = ChildGuard::new(
            std::process::Command::new("candump")
                .args(["-L", can_iface().as_str()])
                .stdout(file)
                .spawn()
                .expect("start candump"),
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
        Candump { guard, log }
    }

    /// Stops it after a moment for the last frames; the log stays.
    pub fn stop(mut self) -> PathBuf {
        std::thread::sleep(std::time::Duration::from_millis(300));
        let _ = self.guard.child().kill();
        let _ = self.guard.child().wait();
        self.log
    }
}

/// Kills and reaps a child process when dropped, so a failing assertion
/// never leaves a daemon or a candump running into the next test.
#[derive(Debug)]
pub struct ChildGuard(pub Option<Child>);

impl ChildGuard {
    pub fn new(child: Child) -> Self {
        Self(Some(child))
    }

    /// The child, for `try_wait` and its pipes.
    pub fn child(&mut self) -> &mut Child {
        self.0
            .as_mut()
            .expect("the child is taken only by into_inner")
    }

    /// Gives the child back without killing it.
    pub fn into_inner(mut self) -> Child {
        self.0.take().expect("the child is taken only once")
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
