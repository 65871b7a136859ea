//! The rig of the daemon's HIL cases: a config for the emulated machine,
//! sim-node and the daemon started together ([`Rig`]), and a capture of
//! the drive commands on the bus decoded for every profile ([`Capture`]).
//!
//! The rig's configuration (`rig_config`) differs from the shipped default
//! only where the emulated machine needs it: feedback timeouts of 0.5–1 s
//! instead of 0.1–0.35 s (a TCG guest stalls for tens of ms), the CiA 402
//! boot's SDO and heartbeat allowances, and the socket in the test's
//! directory. Waits are deadlines on conditions, never sleeps that assert
//! speed.

use super::{ChildGuard, LOOPBACK_CAPTURE, LOOPBACK_PLAYBACK, can_iface, out_dir, phonotaxis_bin};
use phonotaxis::protocol::can::cia402::host::HostWheel;
use phonotaxis::protocol::can::cia402::{pdo, power};
use phonotaxis::protocol::can::{
    CanConfig, CanProfile, DeviceCodec, DriverCommand, Frame, ProfileKind, WheelSide, WireMode,
    odrive as od,
};
use serde_json::Value;
use socketcan::{CanFilter, CanSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The drive protocol of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// The project's own drivers (the default).
    Phonotaxis,
    /// Two ODrive CAN Simple axes.
    Odrive,
    /// Two CANopen CiA 402 drives.
    Cia402,
}

impl Profile {
    pub fn can_config(self) -> CanConfig {
        CanConfig {
            profile: match self {
                Profile::Phonotaxis => ProfileKind::Phonotaxis,
                Profile::Odrive => ProfileKind::Odrive,
                Profile::Cia402 => ProfileKind::Cia402,
            },
            ..CanConfig::default()
        }
    }

    pub fn toml(self) -> &'static str {
        match self {
            Profile::Phonotaxis => "",
            Profile::Odrive => "profile = \"odrive\"\n",
            // The TCG guest stalls for tens of ms: the boot's SDO answers
            // and the heartbeats get the rig's allowance (shipped: 0.1 s,
            // 0.2 s, 2 s).
            Profile::Cia402 => {
                "profile = \"cia402\"\n\n[can.cia402]\nsdo_timeout_s = 0.5\n\
                 heartbeat_timeout_s = 1.0\nboot_timeout_s = 10.0\n"
            }
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Profile::Phonotaxis => "phonotaxis",
            Profile::Odrive => "odrive",
            Profile::Cia402 => "cia402",
        }
    }
}

/// The `[pilot]` tables of `pilot`, spelled out whole, so the rig cannot
/// drift from `PilotConfig::improved()` (the shipped pilot, also every
/// switch's built-in default) or `PilotConfig::paper()`.
pub fn pilot_toml(pilot: phonotaxis::pilot::PilotConfig) -> String {
    #[derive(serde::Serialize)]
    struct Wrap {
        pilot: phonotaxis::pilot::PilotConfig,
    }
    format!(
        "\n{}",
        toml::to_string(&Wrap { pilot }).expect("the pilot serializes")
    )
}

/// The daemon's config for the rig: `improved` runs the shipped pilot,
/// else the paper's controller (with the safety governor, on by default).
pub fn rig_config(dir: &Path, reference_level_db: f64, improved: bool, profile: Profile) -> String {
    let pilot = pilot_toml(phonotaxis::pilot::PilotConfig::improved_if(improved));
    format!(
        "# HIL rig\n[can]\ninterface = \"{}\"\nsetpoint_timeout_s = 0.5\n{}\n\
         [audio]\ndevice = \"{LOOPBACK_CAPTURE}\"\n\n\
         [control]\nir_timeout_s = 0.5\nencoder_timeout_s = 0.5\nheartbeat_timeout_s = 1.0\n\n\
         [localizer]\nreference_level_db = {reference_level_db}\n\n\
         [socket]\npath = \"{}\"\n{pilot}",
        can_iface(),
        profile.toml(),
        dir.join("control.sock").display()
    )
}

/// Everything a test runs: sim-node, the daemon, their directory.
pub struct Rig {
    pub dir: tempfile::TempDir,
    config: PathBuf,
    node: ChildGuard,
    node_in: ChildStdin,
    node_status: Arc<Mutex<Option<Value>>>,
    pub daemon: ChildGuard,
}

pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("run a command");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

impl Rig {
    pub fn start(scenario: &str, improved: bool) -> Rig {
        Rig::start_on(scenario, improved, Profile::Phonotaxis)
    }

    pub fn start_on(scenario: &str, improved: bool, profile: Profile) -> Rig {
        Rig::launch(scenario, improved, profile, [&[], &[]], |_| {})
    }

    /// [`Rig::start_on`] with more arguments for sim-node and the daemon
    /// (`args`), and `before_daemon` run with the config file's path after
    /// sim-node started and before the daemon does.
    pub fn launch(
        scenario: &str,
        improved: bool,
        profile: Profile,
        args: [&[&str]; 2],
        before_daemon: impl FnOnce(&Path),
    ) -> Rig {
        let [node_args, daemon_args] = args;
        let dir = tempfile::tempdir().expect("a temp dir");
        let cal = run_ok(Command::new(phonotaxis_bin()).args([
            "sim-node",
            "--scenario",
            scenario,
            "--print-calibration",
        ]));
        let cal: f64 = cal.trim().parse().expect("a calibration level");
        let config = dir.path().join("phonotaxis.toml");
        std::fs::write(&config, rig_config(dir.path(), cal, improved, profile))
            .expect("write the config");
        let mut node = ChildGuard::new(
            Command::new(phonotaxis_bin())
                .args(["sim-node", "--config"])
                .arg(&config)
                .args([
                    "--scenario",
                    scenario,
                    "--audio",
                    LOOPBACK_PLAYBACK,
                    "--status-every-s",
                    "0.2",
                ])
                .args(node_args)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .expect("start sim-node"),
        );
        let node_in = node.child().stdin.take().expect("sim-node's stdin");
        let out = node.child().stdout.take().expect("sim-node's stdout");
        let node_status = Arc::new(Mutex::new(None));
        {
            let st = Arc::clone(&node_status);
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { return };
                    if let Ok(v) = serde_json::from_str::<Value>(&line) {
                        *st.lock().expect("not poisoned") = Some(v);
                    }
                }
            });
        }
        let log = std::fs::File::create(out_dir().join(format!(
                "daemon-{}-{}.log",
                Path::new(scenario)
                    .file_stem()
                    .map_or(scenario.into(), |s| s.to_string_lossy()),
                profile.name()
            )))
        .ok();
        before_daemon(&config);
        let daemon = ChildGuard::new(
            Command::new(phonotaxis_bin())
                .args(["run", "--config"])
                .arg(&config)
                .args(daemon_args)
                .stderr(log.map_or_else(Stdio::inherit, Stdio::from))
                .spawn()
                .expect("start the daemon"),
        );
        let rig = Rig {
            dir,
            config,
            node,
            node_in,
            node_status,
            daemon,
        };
        rig.wait(30.0, "the daemon's socket", || rig.sock().exists());
        rig
    }

    pub fn sock(&self) -> PathBuf {
        self.dir.path().join("control.sock")
    }

    /// `phonotaxis ctl --json ARGS`: exit status and the parsed reply.
    pub fn ctl(&self, args: &[&str]) -> (bool, Value) {
        let out = Command::new(phonotaxis_bin())
            .arg("ctl")
            .arg("--socket")
            .arg(self.sock())
            .arg("--json")
            .args(args)
            .output()
            .expect("run phonotaxis ctl");
        let v = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        (out.status.success(), v)
    }

    pub fn status(&self) -> Value {
        self.ctl(&["status"]).1
    }

    pub fn node(&self) -> Value {
        self.node_status
            .lock()
            .expect("not poisoned")
            .clone()
            .unwrap_or(Value::Null)
    }

    pub fn node_cmd(&mut self, line: &str) {
        writeln!(self.node_in, "{line}").expect("write to sim-node");
    }

    pub fn wait(&self, secs: f64, what: &str, mut cond: impl FnMut() -> bool) {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        while !cond() {
            assert!(
                Instant::now() < end,
                "{what}: not within {secs} s; daemon {}; node {}",
                self.status(),
                self.node()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Waits until the daemon's `fault` names `what`.
    pub fn wait_fault(&self, secs: f64, what: &str) {
        self.wait(secs, &format!("fault: {what}"), || {
            self.status()["fault"]
                .as_str()
                .is_some_and(|f| f.contains(what))
        });
    }

    /// `ctl start`, retried until no fault refuses it (feedback arriving;
    /// on the `odrive` profile a refused start clears latched axis errors,
    /// so the next one arms).
    pub fn start_robot(&self) {
        let mut last = Value::Null;
        self.wait(30.0, "start accepted", || {
            let (ok, v) = self.ctl(&["start"]);
            last = v;
            ok
        });
        assert_eq!(last["state"], "running", "{last}");
    }

    pub fn signal(&mut self, sig: i32) {
        let pid = self.daemon.child().id();
        // SAFETY: kill(2) on our own child's pid with a valid signal number.
        unsafe { libc::kill(pid as i32, sig) };
    }

    pub fn sigterm(&mut self) -> std::process::ExitStatus {
        self.signal(libc::SIGTERM);
        let end = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(s) = self.daemon.child().try_wait().expect("wait for the daemon") {
                return s;
            }
            assert!(
                Instant::now() < end,
                "the daemon did not stop after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = writeln!(self.node_in, "quit");
        // Give sim-node a moment to quit on its own; the guard kills it.
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            if matches!(self.node.child().try_wait(), Ok(Some(_))) {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = &self.config;
    }
}

/// One setpoint seen on the bus: arrival, mode, left and right rad/s.
pub type Seen = (Instant, WireMode, f64, f64);

/// Records the setpoint frames on the bus, decoded, with their arrival.
pub struct Capture {
    stop: Arc<AtomicBool>,
    frames: Arc<Mutex<Vec<Seen>>>,
}

/// Turns the drive commands of every profile into [`Seen`] setpoints:
/// `odrive` velocities count as `Velocity` only while the axes were last
/// told closed loop (an idle axis ignores them); a `cia402` RPDO1 counts
/// as `Velocity` only with the controlword "enable operation", as
/// `Estop` with "quick stop", else as `Disarmed`.
#[derive(Default)]
pub struct Decoder {
    armed: bool,
    wheels: [f64; 2],
    /// The two CiA 402 drives (node id, scale), on that profile.
    cia: Option<[HostWheel; 2]>,
}

impl Decoder {
    pub fn new(c: &CanConfig) -> Decoder {
        let cia = CanProfile::from_config(c)
            .expect("the rig's CAN config")
            .cia402()
            .map(|h| *h.wheels());
        Decoder {
            cia,
            ..Decoder::default()
        }
    }

    pub fn frame(&mut self, dev: &DeviceCodec, fr: &Frame) -> Option<(WireMode, f64, f64)> {
        let Some(wheels) = self.cia else {
            return self.seen(dev.decode_command(fr).ok()??);
        };
        let (i, w) = wheels
            .iter()
            .enumerate()
            .find(|(_, w)| pdo::decode_rpdo1(w.node, fr).is_ok())?;
        let m = pdo::decode_rpdo1(w.node, fr).ok()?;
        let mode = if m.controlword & 0x8F == power::CW_ENABLE_OPERATION {
            WireMode::Velocity
        } else if m.controlword & 0x86 == power::CW_QUICK_STOP {
            WireMode::Estop
        } else {
            WireMode::Disarmed
        };
        self.wheels[i] = if mode == WireMode::Velocity {
            w.scale.wheel_radps(m.target_velocity)
        } else {
            0.0
        };
        Some((mode, self.wheels[0], self.wheels[1]))
    }

    pub fn seen(&mut self, cmd: DriverCommand) -> Option<(WireMode, f64, f64)> {
        match cmd {
            DriverCommand::Setpoint {
                mode,
                left_radps,
                right_radps,
                ..
            } => Some((mode, left_radps, right_radps)),
            DriverCommand::WheelVelocity { side, radps, .. } => {
                self.wheels[usize::from(side == WheelSide::Right)] = radps;
                let mode = if self.armed {
                    WireMode::Velocity
                } else {
                    WireMode::Disarmed
                };
                Some((mode, self.wheels[0], self.wheels[1]))
            }
            DriverCommand::AxisState { requested, .. } => {
                self.armed = requested == od::AXIS_STATE_CLOSED_LOOP;
                None
            }
            DriverCommand::Estop { .. } => {
                self.armed = false;
                Some((WireMode::Estop, 0.0, 0.0))
            }
            DriverCommand::ControllerMode { .. } | DriverCommand::ClearErrors { .. } => None,
        }
    }
}

impl Capture {
    pub fn on(profile: Profile) -> Capture {
        let c = profile.can_config();
        let dev = DeviceCodec::from_config(&c).expect("codec");
        let s = CanSocket::open(&can_iface()).expect("open the CAN interface");
        let filters: Vec<CanFilter> = dev
            .receive_filters()
            .as_slice()
            .iter()
            .map(|f| CanFilter::new(f.id, f.mask))
            .collect();
        s.set_filters(&filters).expect("filter");
        s.set_read_timeout(Duration::from_millis(50))
            .expect("timeout");
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(Mutex::new(Vec::new()));
        {
            let (stop, frames) = (Arc::clone(&stop), Arc::clone(&frames));
            std::thread::spawn(move || {
                let mut decoder = Decoder::new(&c);
                while !stop.load(Ordering::Relaxed) {
                    let Ok(f) = s.read_frame() else { continue };
                    let raw = f.raw_id() as u16;
                    let Some(fr) = Frame::standard(raw, f.data()) else {
                        continue;
                    };
                    if let Some((mode, l, r)) = decoder.frame(&dev, &fr) {
                        frames
                            .lock()
                            .expect("not poisoned")
                            .push((Instant::now(), mode, l, r));
                    }
                }
            });
        }
        Capture { stop, frames }
    }

    pub fn since(&self, t: Instant) -> Vec<Seen> {
        self.frames
            .lock()
            .expect("not poisoned")
            .iter()
            .filter(|f| f.0 >= t)
            .copied()
            .collect()
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

pub fn is_zero(f: &Seen) -> bool {
    f.1 != WireMode::Velocity || (f.2 == 0.0 && f.3 == 0.0)
}

pub fn moving(node: &Value) -> bool {
    node["command_radps"]
        .as_array()
        .is_some_and(|a| a.iter().any(|w| w.as_f64().is_some_and(|x| x.abs() > 0.5)))
}
