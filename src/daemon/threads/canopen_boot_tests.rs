//! Tests of the CAN thread's CiA 402 boot over an in-memory link to the
//! emulated drives of sim-node.

use super::*;
use crate::clock::{MockClock, MockMode};
use crate::protocol::can::{CanConfig, CanProfile, ProfileKind};
use crate::simnode::cia402::Cia402Drives;
use crate::simnode::emulator::DriveEmulator;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// The drives behind a pair of ports; `silent` drops everything.
struct Bus {
    drives: Cia402Drives,
    queue: VecDeque<Frame>,
    silent: bool,
}

struct Port(Arc<Mutex<Bus>>);

impl CanTx for Port {
    fn send(&mut self, f: &Frame) -> Result<(), CanIoError> {
        let mut b = self.0.lock().unwrap();
        if !b.silent {
            b.drives.on_frame(f, Time::ZERO);
        }
        Ok(())
    }
}

impl CanRx for Port {
    fn recv(&mut self, clock: &dyn Clock) -> Result<Option<(Frame, Time)>, CanIoError> {
        clock.sleep_until(clock.now() + Duration::from_millis(1));
        let mut b = self.0.lock().unwrap();
        let now = clock.now();
        b.drives.tick(now);
        let mut out = Vec::new();
        b.drives.emit(&mut |f| out.push(*f));
        if !b.silent {
            b.queue.extend(out);
        }
        Ok(b.queue.pop_front().map(|f| (f, now)))
    }
}

fn run(silent: bool) -> (Result<Duration, BootError>, usize) {
    let c = CanConfig {
        profile: ProfileKind::Cia402,
        ..CanConfig::default()
    };
    let bus = Arc::new(Mutex::new(Bus {
        drives: Cia402Drives::new(&c),
        queue: VecDeque::new(),
        silent,
    }));
    let mut nodes = CanProfile::from_config(&c).unwrap().boot_nodes().unwrap();
    let clock = MockClock::new(Time::ZERO, MockMode::AutoAdvance);
    let mut seen = 0;
    let r = boot_nodes(
        &mut nodes,
        &mut Port(Arc::clone(&bus)),
        &mut Port(bus),
        &clock,
        &AtomicBool::new(false),
        |_, _| seen += 1,
    );
    (r, seen)
}

#[test]
fn the_can_thread_boots_both_emulated_drives() {
    let (r, seen) = run(false);
    let d = r.unwrap();
    assert!(d < Duration::from_secs(1), "{d:?}");
    assert!(seen > 100, "every answer reaches the hub too: {seen}");
}

#[test]
fn a_silent_bus_fails_the_boot_naming_the_node() {
    let (r, _) = run(true);
    let e = r.unwrap_err().to_string();
    assert_eq!(
        e,
        "CiA 402 boot failed: node 1: boot-up message after NMT reset communication not seen within 2000 ms"
    );
}
