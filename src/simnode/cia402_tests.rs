//! Unit tests of the emulated CiA 402 drives against the host's pure
//! cores (boot machines, host codec), frame by frame on simulated time.

use super::*;
use crate::protocol::can::cia402::boot::{BootNode, BootStatus};
use crate::protocol::can::cia402::host::HostInbound;
use crate::protocol::can::cia402::pdo::{Rpdo1, encode_rpdo1};
use crate::protocol::can::{CanProfile, FrameBatch, ProfileKind, WireMode};

fn ms(n: u64) -> Time {
    Time::from_nanos(n * 1_000_000)
}

fn cfg() -> CanConfig {
    CanConfig {
        profile: ProfileKind::Cia402,
        ..CanConfig::default()
    }
}

/// Boots both drives; returns the simulated ms it took.
fn boot(d: &mut Cia402Drives, c: &CanConfig) -> u64 {
    let p = CanProfile::from_config(c).unwrap();
    let mut nodes = p.boot_nodes().unwrap();
    let mut to_drive: Vec<Frame> = nodes.iter_mut().map(|n| n.start(ms(0))).collect();
    for t in 0..5000 {
        for f in to_drive.drain(..) {
            d.on_frame(&f, ms(t));
        }
        d.tick(ms(t));
        let mut heard = Vec::new();
        d.emit(&mut |f| heard.push(*f));
        for f in &heard {
            for n in nodes.iter_mut() {
                to_drive.extend(n.on_frame(f, ms(t)));
            }
        }
        for n in nodes.iter_mut() {
            to_drive.extend(n.poll(ms(t)));
        }
        if nodes.iter().all(|n| n.status() == BootStatus::Operational) {
            return t;
        }
        assert!(
            nodes
                .iter()
                .all(|n| !matches!(n.status(), BootStatus::Failed(_))),
            "{:?}",
            nodes.iter().map(BootNode::status).collect::<Vec<_>>()
        );
    }
    panic!("never booted");
}

/// One control tick of the host at `t`: setpoint frames to the drives,
/// their answers decoded; returns what came back.
fn tick(d: &mut Cia402Drives, p: &mut CanProfile, t: u64, mode: WireMode, v: f64) -> Vec<Frame> {
    // What the host's snapshot holds: the common state and, from the
    // statusword, the drive's power state.
    let states = d.states();
    let states = WheelSide::BOTH.map(|side| {
        Some(crate::protocol::can::DriverStatus {
            cia402_state: Some(d.drive(side).power()),
            ..crate::protocol::can::DriverStatus::state_only(states[index(side)], 0)
        })
    });
    p.observe_drivers(states, mode != WireMode::Estop);
    let frames = p.encode_setpoint(v, v, mode).unwrap();
    for f in frames.as_slice() {
        d.on_frame(f, ms(t));
    }
    d.tick(ms(t));
    let mut heard = Vec::new();
    d.emit(&mut |f| heard.push(*f));
    heard
}

#[test]
fn boots_both_drives_and_configures_their_pdos() {
    let c = cfg();
    let mut d = Cia402Drives::new(&c);
    let t = boot(&mut d, &c);
    assert!(t < 100, "booted in {t} simulated ms");
    let o = d.drive(WheelSide::Right).objects();
    assert_eq!(o.mode, 9);
    assert_eq!(o.rpdo.entries(), &[0x6040_0010, 0x60FF_0020]);
    assert_eq!(o.tpdo[0].entries(), &[0x6064_0020, 0x606C_0020]);
    assert_eq!(o.tpdo[1].entries(), &[0x6041_0010]);
    assert!(o.tpdo[1].valid() && o.tpdo[0].synchronous());
    assert_eq!(o.heartbeat_ms, 50);
    assert_eq!(d.states(), [DriverState::Disarmed; 2]);
}

#[test]
fn enables_drives_quick_stops_and_faults_on_a_missing_rpdo() {
    let c = cfg();
    let mut d = Cia402Drives::new(&c);
    let t0 = boot(&mut d, &c);
    let mut p = CanProfile::from_config(&c).unwrap();
    let host = p.cia402().unwrap().clone();
    let mut t = t0;
    // Arm: zero velocity with the enable target until both report running.
    while d.states() != [DriverState::Running; 2] {
        t += 5;
        tick(&mut d, &mut p, t, WireMode::Disarmed, 0.0);
        assert!(t - t0 < 100, "not enabled");
    }
    t += 5;
    let heard = tick(&mut d, &mut p, t, WireMode::Velocity, 2.0);
    // 1 rpm units: the command is quantized to 2π/60 rad/s.
    assert!(
        (d.command_radps()[0] - 2.0).abs() < 0.06,
        "{:?}",
        d.command_radps()
    );
    let statuses: Vec<_> = heard
        .iter()
        .filter_map(|f| match host.decode(f) {
            Ok(Some(HostInbound::Status(_, s))) => Some(s.state),
            _ => None,
        })
        .collect();
    assert_eq!(statuses, [DriverState::Running; 2], "TPDO2 after the SYNC");
    // Estop: quick stop, zero at once.
    t += 5;
    tick(&mut d, &mut p, t, WireMode::Estop, 2.0);
    assert_eq!(d.states(), [DriverState::Estop; 2]);
    assert_eq!(d.command_radps(), [0.0; 2]);
    // Re-arm, then the host goes silent: the RPDO deadline faults the drive.
    while d.states() != [DriverState::Running; 2] {
        t += 5;
        tick(&mut d, &mut p, t, WireMode::Disarmed, 0.0);
    }
    let mut emcy = Vec::new();
    for k in 1..=150 {
        d.tick(ms(t + k));
        d.emit(&mut |f| emcy.extend(host.decode(f).ok().flatten()));
    }
    assert_eq!(d.states(), [DriverState::Fault; 2]);
    assert!(
        emcy.iter()
            .any(|m| matches!(m, HostInbound::Emcy(_, e) if e.error_code == EMCY_RPDO_TIMEOUT))
    );
    // A fault reset (the operator's start) leaves the fault.
    let mut out = FrameBatch::default();
    host.encode_fault_reset(&mut out);
    for f in out.as_slice() {
        d.on_frame(f, ms(t + 200));
    }
    assert_eq!(d.states(), [DriverState::Disarmed; 2]);
}

#[test]
fn garbage_pdos_move_nothing_and_are_answered_with_emcy() {
    let c = cfg();
    let mut d = Cia402Drives::new(&c);
    let t = boot(&mut d, &c);
    let short = Frame::standard(0x201, &[0x0F, 0, 0xFF]).unwrap();
    d.on_frame(&short, ms(t + 1));
    d.on_frame(&crate::protocol::can::cia402::nmt::encode_sync(), ms(t + 1));
    assert_eq!(d.drive(WheelSide::Left).rejected, 1);
    let mut heard = Vec::new();
    d.emit(&mut |f| heard.push(*f));
    assert!(
        heard
            .iter()
            .any(|f| f.std_id() == Some(0x081) && f.data[..2] == [0x10, 0x82])
    );
    assert_eq!(d.command_radps(), [0.0; 2]);
    // Before NMT start a well-formed RPDO does nothing either.
    let mut fresh = Cia402Drives::new(&c);
    let f = encode_rpdo1(
        1,
        &Rpdo1 {
            controlword: 0x0F,
            target_velocity: 100,
        },
    );
    fresh.on_frame(&f, ms(0));
    assert_eq!(fresh.states(), [DriverState::Init; 2]);
}
