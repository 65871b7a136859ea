//! The CiA 402 profile end to end without a kernel: the daemon's CiA 402 boot
//! machines, control core and sensor hub on `[can] profile = "cia402"`
//! against sim-node's emulated CiA 402 drives (`simnode::HardwareNode`),
//! frame by frame on simulated time (1 ms plant steps, 5 ms control ticks).
//!
//! The sound estimate is the world's truth: what is under test is the
//! drive link, not the localizer.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use crate::loop_support;

use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::control::{ControlCore, CoreConfig};
use phonotaxis::daemon::logic::sensors::SensorHub;
use phonotaxis::daemon::logic::state::{Faults, OperatorCommand as Op, RunState};
use phonotaxis::protocol::can::{CanProfile, DriverState, Frame, ProfileKind};
use phonotaxis::sim::LoopParams;
use phonotaxis::sim::scenario::Scenario;
use phonotaxis::simnode::node::{HardwareNode, Injected};
use std::time::Duration;

struct Loop {
    core: ControlCore,
    hub: SensorHub,
    node: HardwareNode,
    ms: u64,
    /// Drop the nodes' heartbeats on the way to the daemon (PDOs still flow).
    drop_heartbeats: bool,
    /// The fault causes of the last control tick.
    active: Faults,
}

fn config(mode: i8) -> Config {
    let mut cfg = Config::default();
    cfg.can.profile = ProfileKind::Cia402;
    cfg.can.cia402.mode = mode;
    cfg
}

impl Loop {
    fn new(cfg: &Config, autostart: bool) -> Loop {
        let sc = Scenario::builtin("table2-none-p1-s45").unwrap();
        Loop {
            core: ControlCore::new(
                CoreConfig::from_config(cfg).unwrap(),
                CanProfile::from_config(&cfg.can).unwrap(),
                autostart,
            ),
            hub: SensorHub::new(CanProfile::from_config(&cfg.can).unwrap()),
            node: HardwareNode::new(cfg, &sc, &LoopParams::default()).unwrap(),
            ms: 0,
            drop_heartbeats: false,
            active: Faults::NONE,
        }
    }

    fn now(&self) -> Time {
        Time::from_nanos(self.ms * 1_000_000)
    }

    /// Boots both nodes as the daemon's receive thread does; the
    /// simulated ms from the NMT reset to both operational.
    fn boot(&mut self) -> Result<u64, String> {
        let mut nodes = self.hub.profile().boot_nodes().unwrap();
        let t0 = self.ms;
        let mut to_node: Vec<Frame> = nodes.iter_mut().map(|n| n.start(self.now())).collect();
        loop {
            let now = self.now();
            for f in to_node.drain(..) {
                self.node.on_frame(&f, now);
            }
            let mut heard: Vec<Frame> = Vec::new();
            self.node.step(now, |f| heard.push(*f), |_, _| {});
            for f in &heard {
                self.hub.on_frame(f, now);
                for n in nodes.iter_mut() {
                    to_node.extend(n.on_frame(f, now));
                }
            }
            for n in nodes.iter_mut() {
                to_node.extend(n.poll(now));
            }
            self.ms += 1;
            if let Some(v) = loop_support::boot_verdict(&nodes) {
                return v.map(|()| self.ms - t0);
            }
        }
    }

    /// Runs `ms` milliseconds; `cmd` goes to the first control tick.
    fn run(&mut self, ms: u64, mut cmd: Option<Op>) -> Option<Result<RunState, String>> {
        let mut reply = None;
        for _ in 0..ms {
            let now = self.now();
            let mut heard: Vec<Frame> = Vec::new();
            self.node.step(now, |f| heard.push(*f), |_, _| {});
            for f in &heard {
                let heartbeat = (0x701..=0x77F).contains(&f.id);
                if !(heartbeat && self.drop_heartbeats) {
                    self.hub.on_frame(f, now);
                }
            }
            if self.ms % 5 == 0 {
                let st = self.node.status();
                let out = loop_support::tick(
                    &mut self.core,
                    &self.hub,
                    now,
                    (st.bearing_rad, st.distance_m),
                    cmd.take(),
                    &mut reply,
                );
                self.active = out.status.active;
                for f in out.frames.as_slice() {
                    self.node.on_frame(f, now + Duration::from_micros(100));
                }
            }
            self.ms += 1;
        }
        reply
    }

    fn moving(&self) -> bool {
        self.node
            .status()
            .command_radps
            .iter()
            .any(|w| w.abs() > 0.1)
    }
}

/// Runs until both drives report `state` (at most `limit` ms); the ms taken.
fn until(l: &mut Loop, state: DriverState, limit: u64) -> u64 {
    let t0 = l.ms;
    while l.node.status().drivers != [state; 2] {
        l.run(1, None);
        assert!(
            l.ms - t0 < limit,
            "{:?} after {limit} ms",
            l.node.status().drivers
        );
    }
    l.ms - t0
}

#[test]
fn autostart_boots_enables_both_drives_within_1_s_and_approaches() {
    for mode in [9, 3] {
        let cfg = config(mode);
        let mut l = Loop::new(&cfg, true);
        let d0 = l.node.status().distance_m;
        let boot_ms = l.boot().unwrap();
        let enable_ms = until(&mut l, DriverState::Running, 1000);
        assert!(
            boot_ms + enable_ms <= 1000,
            "mode {mode}: NMT reset → operation enabled in {} ms",
            boot_ms + enable_ms
        );
        println!("mode {mode}: boot {boot_ms} ms + enable {enable_ms} ms (simulated)");
        // 8 s: the shipped pilot first turns for ~4 s (front/back check on
        // a source at 45°), then drives.
        l.run(8000, None);
        assert_eq!(l.core.state(), RunState::Running, "mode {mode}");
        assert!(l.moving(), "mode {mode}: {:?}", l.node.status());
        let d = l.node.status().distance_m;
        assert!(d < d0 - 0.2, "mode {mode}: approaches: {d0} -> {d}");
    }
}

#[test]
fn estop_quick_stops_then_start_drives_again() {
    let cfg = config(9);
    let mut l = Loop::new(&cfg, false);
    l.boot().unwrap();
    l.run(300, None);
    assert!(!l.moving(), "nothing moves before start");
    assert_eq!(l.node.status().drivers, [DriverState::Disarmed; 2]);
    assert_eq!(l.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
    l.run(1500, None);
    assert!(l.moving());
    l.run(10, Some(Op::EStop));
    assert_eq!(
        l.node.status().drivers,
        [DriverState::Estop; 2],
        "quick stop"
    );
    assert!(!l.moving());
    l.run(500, None);
    assert!(!l.moving(), "estop holds");
    let r = l.run(10, Some(Op::Start));
    assert_eq!(r, Some(Ok(RunState::Running)), "start after estop");
    l.run(1000, None);
    assert!(l.moving(), "{:?}", l.node.status());
}

#[test]
fn a_drive_fault_needs_a_start_to_reset_and_another_to_drive() {
    let cfg = config(9);
    let mut l = Loop::new(&cfg, false);
    l.boot().unwrap();
    l.run(300, None);
    assert_eq!(l.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
    l.run(1000, None);
    assert!(l.moving());
    // The control thread freezes (the receive side still listens): the
    // drives' RPDO deadline (setpoint_timeout_s) faults them.
    let now = l.now();
    for k in 0..300 {
        let t = now + Duration::from_millis(k);
        let mut heard: Vec<Frame> = Vec::new();
        l.node.step(t, |f| heard.push(*f), |_, _| {});
        for f in &heard {
            l.hub.on_frame(f, t);
        }
    }
    l.ms += 300;
    assert_eq!(l.node.status().drivers, [DriverState::Fault; 2]);
    l.run(500, None);
    assert!(!l.moving(), "a fault is never reset by itself");
    assert_eq!(l.node.status().drivers, [DriverState::Fault; 2]);
    assert_eq!(l.hub.snapshot().emcy[0].count, 1, "the EMCY is counted");
    assert_eq!(l.hub.snapshot().emcy[0].last.map(|e| e.0), Some(0x8250));
    let r = l.run(10, Some(Op::Start));
    assert!(
        matches!(&r, Some(Err(e)) if e.contains("motor driver")),
        "{r:?}"
    );
    l.run(300, None);
    assert_eq!(l.node.status().drivers, [DriverState::Disarmed; 2]);
    assert!(!l.moving(), "a fault reset never enables");
    assert_eq!(l.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
    l.run(1000, None);
    assert!(l.moving(), "{:?}", l.node.status());
}

#[test]
fn heartbeat_loss_is_stale_feedback_and_stops_the_robot() {
    let cfg = config(9);
    let mut l = Loop::new(&cfg, true);
    l.boot().unwrap();
    l.run(1500, None);
    assert!(l.moving());
    l.node.inject(Injected {
        mute_drivers: true,
        ..Injected::default()
    });
    l.run(500, None);
    assert!(!l.moving(), "{:?}", l.node.status());
    assert_ne!(l.core.state(), RunState::Running);
}

#[test]
fn a_lost_heartbeat_alone_is_stale_even_while_pdos_flow() {
    let cfg = config(9);
    let mut l = Loop::new(&cfg, true);
    l.boot().unwrap();
    l.run(1500, None);
    assert!(l.moving());
    l.drop_heartbeats = true;
    l.run(500, None);
    assert!(!l.moving(), "{:?}", l.node.status());
    assert!(l.active.contains(Faults::HEARTBEAT_LOST), "{:?}", l.active);
}

#[test]
fn the_example_config_boots_and_drives_the_emulated_drives() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/cia402.toml"))
        .unwrap();
    let cfg = Config::from_toml(&text, "cia402.toml").unwrap();
    assert_eq!(cfg.can.profile, ProfileKind::Cia402);
    // The file holds only the drive wiring: every other key, the pilot's
    // included, is the shipped default.
    assert_eq!(cfg.pilot, phonotaxis::pilot::PilotConfig::improved());
    assert!(cfg.safety.enabled);
    let mut l = Loop::new(&cfg, true);
    let d0 = l.node.status().distance_m;
    l.boot().unwrap();
    until(&mut l, DriverState::Running, 1000);
    l.run(8000, None);
    assert!(l.moving(), "{:?}", l.node.status());
    let d = l.node.status().distance_m;
    assert!(d < d0 - 0.2, "approaches: {d0} -> {d}");
}
