//! The odrive profile end to end without a kernel: the daemon's control
//! core and sensor hub on `[can] profile = "odrive"` against sim-node's
//! emulated ODrive axes (`simnode::HardwareNode`), frame by frame, as
//! `run --sim` wires them (but in lockstep, on simulated time).
//!
//! Before the fix the robot sat "running … drivers disarmed": sim-node
//! ignored every ODrive command and the daemon never checked the arming.
//! The sound estimate is the world's truth (bearing and distance to the
//! speaker): what is under test is the drive link, not the localizer.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use crate::loop_support;

use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::control::{ControlCore, CoreConfig};
use phonotaxis::daemon::logic::sensors::SensorHub;
use phonotaxis::daemon::logic::state::{OperatorCommand as Op, RunState};
use phonotaxis::protocol::can::{CanProfile, DriverState, Frame, ProfileKind};
use phonotaxis::sim::LoopParams;
use phonotaxis::sim::scenario::Scenario;
use phonotaxis::simnode::node::HardwareNode;
use std::time::Duration;

struct Loop {
    core: ControlCore,
    hub: SensorHub,
    node: HardwareNode,
    ms: u64,
    /// Whether the daemon's ticks reach the node (false: a frozen host).
    host_alive: bool,
}

impl Loop {
    fn new(autostart: bool) -> Loop {
        let mut cfg = Config::default();
        cfg.can.profile = ProfileKind::Odrive;
        let sc = Scenario::builtin("table2-none-p1-s45").unwrap();
        Loop {
            core: ControlCore::new(
                CoreConfig::from_config(&cfg).unwrap(),
                CanProfile::from_config(&cfg.can).unwrap(),
                autostart,
            ),
            hub: SensorHub::new(CanProfile::from_config(&cfg.can).unwrap()),
            node: HardwareNode::new(&cfg, &sc, &LoopParams::default()).unwrap(),
            ms: 0,
            host_alive: true,
        }
    }

    fn now(&self) -> Time {
        Time::from_nanos(self.ms * 1_000_000)
    }

    /// Runs `ms` milliseconds; `cmd` goes to the first control tick.
    fn run(&mut self, ms: u64, mut cmd: Option<Op>) -> Option<Result<RunState, String>> {
        let mut reply = None;
        for _ in 0..ms {
            let now = self.now();
            let mut heard: Vec<Frame> = Vec::new();
            self.node.step(now, |f| heard.push(*f), |_, _| {});
            for f in &heard {
                self.hub.on_frame(f, now);
            }
            if self.ms % 5 == 0 && self.host_alive {
                let st = self.node.status();
                let out = loop_support::tick(
                    &mut self.core,
                    &self.hub,
                    now,
                    (st.bearing_rad, st.distance_m),
                    cmd.take(),
                    &mut reply,
                );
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

#[test]
fn run_sim_odrive_autostart_arms_and_approaches_the_speaker() {
    let mut l = Loop::new(true);
    let d0 = l.node.status().distance_m;
    // 8 s: the shipped pilot first turns for ~4 s (front/back check on a
    // source at 45°), then drives.
    l.run(8000, None);
    let st = l.node.status();
    assert_eq!(st.drivers, [DriverState::Running; 2], "{st:?}");
    assert_eq!(l.core.state(), RunState::Running);
    assert!(l.moving(), "{st:?}");
    assert!(
        st.distance_m < d0 - 0.2,
        "approaches: {d0} -> {}",
        st.distance_m
    );
}

#[test]
fn odrive_watchdog_then_clear_errors_then_start_drives_again() {
    let mut l = Loop::new(false);
    l.run(300, None);
    assert_eq!(l.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
    l.run(1500, None);
    assert!(l.moving());
    // The host freezes: the axes' watchdog (setpoint_timeout_s) disarms.
    l.host_alive = false;
    l.run(500, None);
    assert!(!l.moving());
    assert_eq!(l.node.status().drivers, [DriverState::Fault; 2]);
    // The host is back: the latched error is seen, nothing moves by itself.
    l.host_alive = true;
    l.run(500, None);
    assert!(!l.moving());
    assert_ne!(l.core.state(), RunState::Running);
    // The first start is refused and clears the errors; the second arms.
    let r = l.run(10, Some(Op::Start));
    assert!(
        matches!(&r, Some(Err(e)) if e.contains("motor driver")),
        "{r:?}"
    );
    l.run(300, None);
    assert_eq!(l.node.status().drivers, [DriverState::Disarmed; 2]);
    assert!(!l.moving(), "clearing errors never arms");
    assert_eq!(l.run(10, Some(Op::Start)), Some(Ok(RunState::Running)));
    l.run(1000, None);
    assert!(l.moving(), "{:?}", l.node.status());
}
