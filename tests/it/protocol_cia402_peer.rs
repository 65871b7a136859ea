//! Interop with a CANopen stack nobody here wrote: the daemon's
//! CiA 402 master (the boot machines of its receive thread, its sensor
//! hub and its control core, frame for frame as on the bus) against two
//! wheel drives built on the Python `canopen` package (pinned in
//! scripts/setup's venv; tests/canopen/cia402_peer.py, the object
//! dictionary tests/canopen/cia402_drive.eds). The package's SdoServer
//! answers every configuration transfer and its NmtSlave takes the NMT
//! commands; the drives then exchange PDOs as the mapping the master wrote
//! into their object dictionaries says.
//!
//! The bus is a pipe on simulated time (1 ms steps, 5 ms control ticks),
//! not vcan: the same exchange in the VM rig is still to do.
//! The peer returns the whole exchange as candump lines, each decoded with
//! the package's object dictionary, and the test checks its sequence.
//!
//! Needs the venv that `scripts/setup` creates under `.cache/venv`. Without
//! it this test FAILS (it does not skip): run `scripts/setup`.

#![allow(clippy::unwrap_used)]

use crate::canopen;
use crate::loop_support;
use crate::venv;

use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::control::{ControlCore, CoreConfig};
use phonotaxis::daemon::logic::sensors::SensorHub;
use phonotaxis::daemon::logic::state::{OperatorCommand as Op, RunState};
use phonotaxis::protocol::can::{CanProfile, DeviceCodec, Frame, WireIrReading};
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// The drives' object dictionary.
const EDS: &str = "tests/canopen/cia402_drive.eds";

/// The Python drives behind a pipe.
struct Peer {
    child: Child,
    to: ChildStdin,
    from: BufReader<ChildStdout>,
}

impl Peer {
    fn start(nodes: [u8; 2], eds: &Path) -> Peer {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let py = venv::python("the CANopen interop test needs Python canopen");
        let mut child = Command::new(py)
            .arg(root.join("tests/canopen/cia402_peer.py"))
            .arg(eds)
            .args(nodes.map(|n| n.to_string()))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let to = child.stdin.take().unwrap();
        let from = BufReader::new(child.stdout.take().unwrap());
        Peer { child, to, from }
    }

    /// One line to the peer; the frames its drives send in answer.
    fn say(&mut self, line: &str) -> Vec<Frame> {
        writeln!(self.to, "{line}").unwrap();
        self.to.flush().unwrap();
        let mut out = Vec::new();
        loop {
            let mut l = String::new();
            assert!(self.from.read_line(&mut l).unwrap() > 0, "the peer exited");
            let l = l.trim();
            if l == "." {
                return out;
            }
            let mut p = l.split(' ').skip(1);
            let id = u16::from_str_radix(p.next().unwrap(), 16).unwrap();
            let data: Vec<u8> = p
                .next()
                .map(|h| {
                    (0..h.len())
                        .step_by(2)
                        .map(|i| u8::from_str_radix(&h[i..i + 2], 16).unwrap())
                        .collect()
                })
                .unwrap_or_default();
            out.push(Frame::standard(id, &data).unwrap());
        }
    }

    fn frame(&mut self, ms: u64, f: &Frame) -> Vec<Frame> {
        let hex: String = f.data[..usize::from(f.len)]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        self.say(&format!("F {ms} {:X} {hex}", f.id))
    }

    fn finish(mut self) -> Value {
        writeln!(self.to, "Q").unwrap();
        drop(self.to);
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut self.from, &mut rest).unwrap();
        assert!(self.child.wait().unwrap().success(), "the peer failed");
        serde_json::from_str(rest.trim()).unwrap()
    }
}

/// The master side: what the daemon runs, on simulated time.
struct Master {
    core: ControlCore,
    hub: SensorHub,
    dev: DeviceCodec,
    peer: Peer,
    ms: u64,
    counter: u8,
    to_peer: Vec<Frame>,
}

impl Master {
    fn new(cfg: &Config, autostart: bool) -> Master {
        Master::with_eds(
            cfg,
            autostart,
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(EDS),
        )
    }

    fn with_eds(cfg: &Config, autostart: bool, eds: &Path) -> Master {
        let nodes = [cfg.can.left.node_id, cfg.can.right.node_id];
        Master {
            core: ControlCore::new(
                CoreConfig::from_config(cfg).unwrap(),
                CanProfile::from_config(&cfg.can).unwrap(),
                autostart,
            ),
            hub: SensorHub::new(CanProfile::from_config(&cfg.can).unwrap()),
            dev: DeviceCodec::from_config(&cfg.can).unwrap(),
            peer: Peer::start(nodes, eds),
            ms: 0,
            counter: 0,
            to_peer: Vec::new(),
        }
    }

    fn now(&self) -> Time {
        Time::from_nanos(self.ms * 1_000_000)
    }

    /// One ms of bus: the master's pending frames to the drives, then the
    /// drives' timed output; returns what the drives sent.
    fn bus_ms(&mut self) -> Vec<Frame> {
        let mut heard = Vec::new();
        for f in std::mem::take(&mut self.to_peer) {
            heard.extend(self.peer.frame(self.ms, &f));
        }
        heard.extend(self.peer.say(&format!("T {}", self.ms)));
        let now = self.now();
        for f in &heard {
            self.hub.on_frame(f, now);
        }
        // The robot's own infrared node (not CANopen): nothing in sight.
        if self.ms % 20 == 0 {
            self.counter = self.counter.wrapping_add(1);
            let ir = self
                .dev
                .encode_ir(0, &[WireIrReading::NoTarget; 4], self.counter)
                .unwrap();
            self.hub.on_frame(&ir, now);
        }
        heard
    }

    /// Boots both drives as the daemon's receive thread does; the ms taken.
    fn boot(&mut self) -> Result<u64, String> {
        let mut nodes = self.hub.profile().boot_nodes().unwrap();
        let t0 = self.ms;
        let now = self.now();
        self.to_peer = nodes.iter_mut().map(|n| n.start(now)).collect();
        loop {
            let heard = self.bus_ms();
            let now = self.now();
            for f in &heard {
                for n in nodes.iter_mut() {
                    self.to_peer.extend(n.on_frame(f, now));
                }
            }
            for n in nodes.iter_mut() {
                self.to_peer.extend(n.poll(now));
            }
            self.ms += 1;
            if let Some(v) = loop_support::boot_verdict(&nodes) {
                return v.map(|()| self.ms - t0);
            }
            if self.ms - t0 > 5000 {
                return Err("no boot in 5 s".into());
            }
        }
    }

    /// `ms` of control at 200 Hz, a source 2 m away 0.3 rad to the left;
    /// `cmd` goes to the first tick. The reply to it, if any.
    fn run(&mut self, ms: u64, mut cmd: Option<Op>) -> Option<Result<RunState, String>> {
        let mut reply = None;
        for _ in 0..ms {
            self.bus_ms();
            if self.ms % 5 == 0 {
                let now = self.now();
                let out = loop_support::tick(
                    &mut self.core,
                    &self.hub,
                    now,
                    (0.3, 2.0),
                    cmd.take(),
                    &mut reply,
                );
                self.to_peer.extend_from_slice(out.frames.as_slice());
            }
            self.ms += 1;
        }
        reply
    }
}

fn example_config() -> Config {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/cia402.toml"))
        .unwrap();
    Config::from_toml(&text, "config/cia402.toml").unwrap()
}

/// The decoded exchange lines that contain `what`.
fn lines<'a>(v: &'a Value, what: &str) -> Vec<&'a str> {
    v["decoded"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .filter(|l| l.contains(what))
        .collect()
}

#[test]
fn the_master_boots_configures_enables_drives_and_stops_python_canopen_drives() {
    for mode in [9, 3] {
        let mut cfg = example_config();
        cfg.can.cia402.mode = mode;
        let mut m = Master::new(&cfg, false);
        let boot_ms = m.boot().unwrap_or_else(|e| panic!("mode {mode}: {e}"));
        m.run(300, None);
        assert_eq!(m.core.state(), RunState::Disarmed, "mode {mode}");
        assert_eq!(m.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
        m.run(2000, None);
        let stop = m.run(10, Some(Op::Stop));
        assert!(matches!(stop, Some(Ok(_))), "mode {mode}: {stop:?}");
        m.run(3000, None);
        let v = m.peer.finish();
        if let Ok(dir) = std::env::var("PHONOTAXIS_PEER_LOG") {
            let decoded: Vec<&str> = lines(&v, "");
            std::fs::write(
                format!("{dir}/cia402-peer-mode{mode}.log"),
                decoded.join("\n"),
            )
            .unwrap();
            let dump: Vec<&str> = v["candump"]
                .as_array()
                .unwrap()
                .iter()
                .map(|l| l.as_str().unwrap())
                .collect();
            std::fs::write(
                format!("{dir}/cia402-peer-mode{mode}.candump"),
                dump.join("\n"),
            )
            .unwrap();
        }
        println!("mode {mode}: boot {boot_ms} ms");
        for (node, want_cob) in [("1", 0x201), ("2", 0x202)] {
            let n = &v["nodes"][node];
            // What the master configured through the package's SDO server.
            canopen::assert_configured(
                n,
                node,
                mode.into(),
                cfg.can.cia402.heartbeat_period_ms,
                want_cob,
            );
            // Enabled only after `start`, driven, stopped.
            let enabled = n["enabled_ms"].as_u64().unwrap();
            assert!(
                enabled >= boot_ms + 300,
                "mode {mode} node {node}: enabled at {enabled} ms, before start"
            );
            assert!(
                n["max_target_velocity"].as_i64().unwrap() > 0,
                "mode {mode} node {node}: never driven: {n}"
            );
            assert_ne!(n["cia402"], "operation enabled", "stopped: {n}");
        }
        // The sequence, as the package decodes the candump.
        let first = |what: &str| {
            v["decoded"]
                .as_array()
                .unwrap()
                .iter()
                .position(|l| l.as_str().unwrap().contains(what))
                .unwrap_or_else(|| panic!("mode {mode}: no '{what}' in the exchange"))
        };
        let order = [
            "master NMT reset communication node 1",
            "drive  boot-up node 1",
            "SDO request node 1 download 0x6060.0 Modes of operation",
            "SDO request node 1 download 0x1600.1 RPDO1 mapping parameter/Mapped object 1",
            "master NMT start node 1",
            "drive  heartbeat node 1 OPERATIONAL",
            "master RPDO1 node 1 Controlword=6 ",
            "master RPDO1 node 1 Controlword=15 ",
        ];
        let at: Vec<usize> = order.iter().map(|w| first(w)).collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "mode {mode}: {at:?}");
        assert!(
            lines(&v, "abort")
                .iter()
                .all(|l| l.contains("0x1400.5") || l.contains("0x6007")),
            "only optional objects may abort: {:?}",
            lines(&v, "abort")
        );
        let driven = lines(&v, "master RPDO1 node 2 Controlword=15 Target velocity=");
        assert!(
            driven.iter().any(|l| !l.ends_with("Target velocity=0")),
            "mode {mode}: node 2 never got a velocity"
        );
        let last = lines(&v, "master RPDO1 node 1");
        assert!(
            last.last()
                .is_some_and(|l| l.ends_with("Target velocity=0")),
            "mode {mode}: the last setpoint is not zero: {:?}",
            last.last()
        );
        if mode == 9 {
            assert!(!lines(&v, "master SYNC").is_empty(), "mode 9 runs on SYNC");
        }
        let candump = v["candump"].as_array().unwrap();
        assert!(candump.len() > 500, "{}", candump.len());
    }
}

#[test]
fn python_canopen_drives_go_from_nmt_reset_to_operation_enabled_within_1_s() {
    for mode in [9, 3] {
        let mut cfg = example_config();
        cfg.can.cia402.mode = mode;
        let mut m = Master::new(&cfg, true);
        let boot_ms = m.boot().unwrap_or_else(|e| panic!("mode {mode}: {e}"));
        m.run(1500, None);
        assert_eq!(m.core.state(), RunState::Running, "mode {mode}");
        let v = m.peer.finish();
        for node in ["1", "2"] {
            let n = &v["nodes"][node];
            // The NMT reset went out at 0 ms.
            let enabled = n["enabled_ms"].as_u64().unwrap();
            println!(
                "mode {mode} node {node}: boot {boot_ms} ms, operation enabled at {enabled} ms"
            );
            assert!(enabled <= 1000, "mode {mode} node {node}: {enabled} ms");
            assert_eq!(n["cia402"], "operation enabled", "mode {mode} node {node}");
            assert!(n["max_target_velocity"].as_i64().unwrap() > 0, "{n}");
        }
    }
}

#[test]
fn a_python_canopen_drive_without_velocity_mode_objects_fails_the_boot_by_name() {
    // The same drive without 0x6060 (modes of operation): the package's SDO
    // server aborts "object does not exist"; the boot must fail naming the
    // node, the object and the reason, and the master sends no NMT start.
    let eds = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(EDS)).unwrap();
    let start = eds.find("[6060]").unwrap();
    let end = start + eds[start..].find("\n\n").unwrap();
    let without = eds[..start].to_owned() + &eds[end..];
    let without = without.replace("=0x6060\n", "=0x6061\n");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-6060.eds");
    std::fs::write(&path, without).unwrap();
    let mut m = Master::with_eds(&example_config(), true, &path);
    let e = m.boot().unwrap_err();
    assert!(
        e.contains("node 1") && e.contains("6060sub0") && e.contains("06020000"),
        "{e}"
    );
    m.run(500, None);
    assert_ne!(m.core.state(), RunState::Running);
    let v = m.peer.finish();
    assert!(lines(&v, "master NMT start").is_empty());
    // (The daemon's receive thread would not even hand the control thread
    // its port after a failed boot; this harness ticks the core anyway, and
    // its frames only ever say "disable voltage", which the
    // pre-operational drives ignore.)
    let rpdo = lines(&v, "master RPDO1");
    assert!(
        rpdo.iter().all(|l| l.contains("Controlword=0")),
        "{:?}",
        &rpdo[..rpdo.len().min(5)]
    );
    assert_eq!(v["nodes"]["1"]["max_target_velocity"], 0);
}
