//! Unit tests of the CiA 402 host codec.

use super::*;
use crate::protocol::can::cia402::emcy::encode_emcy;
use crate::protocol::can::cia402::nmt::encode_heartbeat;
use crate::protocol::can::cia402::pdo::{Tpdo1, decode_rpdo1, encode_tpdo1, encode_tpdo2};
use crate::protocol::can::cia402::power::{CW_ENABLE_OPERATION, CW_QUICK_STOP, CW_SHUTDOWN};
use crate::protocol::can::cia402::units::VelocityUnit;

fn host(sync: bool) -> Cia402Host {
    let w = |node, invert| HostWheel {
        node,
        scale: WheelScale::new(VelocityUnit::Rpm, 1.0, 4096, 10.0, invert),
    };
    Cia402Host::new([w(1, false), w(2, true)], sync)
}

/// What the snapshot holds after a statusword of `p`.
fn reported(p: PowerState) -> [Option<DriverStatus>; 2] {
    [Some(DriverStatus {
        cia402_state: Some(p),
        ..DriverStatus::state_only(p.driver_state(), 0)
    }); 2]
}

fn rpdos(out: &FrameBatch) -> Vec<Rpdo1> {
    out.as_slice()
        .iter()
        .filter_map(|f| decode_rpdo1(f.std_id().unwrap().wrapping_sub(0x200) as u8, f).ok())
        .collect()
}

#[test]
fn a_moving_setpoint_is_two_rpdos_and_a_sync_in_mode_9() {
    let mut h = host(true);
    h.observe(reported(PowerState::OperationEnabled), true);
    let mut out = FrameBatch::default();
    // 1 wheel rev/s = 600 motor rpm; the right wheel is inverted.
    h.encode_setpoint([std::f64::consts::TAU; 2], true, false, &mut out)
        .unwrap();
    let f = out.as_slice();
    assert_eq!(f.len(), 3);
    assert_eq!(f[0].to_string(), "201#0F0058020000");
    assert_eq!(f[1].to_string(), "202#0F00A8FDFFFF");
    assert_eq!(f[2].to_string(), "080#");
    let mut h = host(false);
    h.observe(reported(PowerState::OperationEnabled), true);
    let mut out = FrameBatch::default();
    h.encode_setpoint([0.0; 2], true, false, &mut out).unwrap();
    assert_eq!(out.len(), 2, "no SYNC in profile velocity mode");
}

#[test]
fn disarmed_and_estop_send_zero_and_never_enable() {
    let mut h = host(true);
    h.observe(reported(PowerState::OperationEnabled), false);
    let mut out = FrameBatch::default();
    h.encode_setpoint([5.0; 2], false, false, &mut out).unwrap();
    let r = rpdos(&out);
    assert!(
        r.iter()
            .all(|m| m.controlword == CW_SHUTDOWN && m.target_velocity == 0)
    );
    h.observe(reported(PowerState::OperationEnabled), true);
    let mut out = FrameBatch::default();
    h.encode_setpoint([5.0; 2], true, true, &mut out).unwrap();
    let r = rpdos(&out);
    assert!(
        r.iter()
            .all(|m| m.controlword == CW_QUICK_STOP && m.target_velocity == 0)
    );
    let mut out = FrameBatch::default();
    h.encode_setpoint([f64::NAN; 2], true, false, &mut out)
        .unwrap_err();
    h.encode_fault_reset(&mut out);
    assert!(rpdos(&out).iter().all(|m| m.controlword == 0x80));
}

#[test]
fn enabling_sends_the_controlword_of_the_reported_state_until_it_changes() {
    let mut h = host(false);
    let mut cw = |p| {
        h.observe(reported(p), true);
        let mut out = FrameBatch::default();
        h.encode_setpoint([0.0; 2], false, false, &mut out).unwrap();
        rpdos(&out)[0].controlword
    };
    // A drive that is slow to report: the same controlword, not a cycle.
    for _ in 0..3 {
        assert_eq!(cw(PowerState::SwitchOnDisabled), 0x06);
    }
    assert_eq!(cw(PowerState::ReadyToSwitchOn), 0x07);
    assert_eq!(cw(PowerState::ReadyToSwitchOn), 0x07);
    assert_eq!(cw(PowerState::SwitchedOn), 0x0F);
    assert_eq!(cw(PowerState::SwitchedOn), 0x0F);
    assert_eq!(cw(PowerState::OperationEnabled), CW_ENABLE_OPERATION);
    // A fault is left alone (disable voltage), never reset here.
    assert_eq!(cw(PowerState::Fault), 0x00);
}

#[test]
fn tpdos_heartbeats_and_emcy_decode_to_the_common_values() {
    let h = host(true);
    let f = encode_tpdo1(
        2,
        &Tpdo1 {
            position: -40_960,
            velocity: -600,
        },
    );
    let Ok(Some(HostInbound::Encoder(WheelSide::Right, fb))) = h.decode(&f) else {
        panic!("{:?}", h.decode(&f));
    };
    assert!((fb.position_rad - std::f64::consts::TAU).abs() < 1e-9);
    assert!((fb.velocity_radps - std::f64::consts::TAU).abs() < 1e-9);
    let st = |sw| match h.decode(&encode_tpdo2(1, sw)) {
        Ok(Some(HostInbound::Status(WheelSide::Left, s))) => Ok(s.state),
        other => Err(other),
    };
    assert_eq!(st(0x0237), Ok(DriverState::Running));
    // The fine state travels with it: the host's controlword needs it.
    let Ok(Some(HostInbound::Status(_, s))) = h.decode(&encode_tpdo2(1, 0x0231)) else {
        panic!("a statusword decodes");
    };
    assert_eq!(s.cia402_state, Some(PowerState::ReadyToSwitchOn));
    assert_eq!(st(0x0231), Ok(DriverState::Disarmed));
    assert_eq!(st(0x0218), Ok(DriverState::Fault));
    assert_eq!(st(0x0217), Ok(DriverState::Estop));
    assert!(st(0x0001).is_err(), "contradictory statusword");
    assert_eq!(
        h.decode(&encode_heartbeat(1, NmtState::Operational)),
        Ok(Some(HostInbound::Heartbeat(WheelSide::Left)))
    );
    assert!(matches!(
        h.decode(&encode_heartbeat(2, NmtState::BootUp)),
        Ok(Some(HostInbound::Status(WheelSide::Right, s))) if s.state == DriverState::Init
    ));
    let e = Emcy {
        error_code: 0x8611,
        error_register: 0x81,
        manufacturer: [0; 5],
    };
    assert_eq!(
        h.decode(&encode_emcy(2, &e)),
        Ok(Some(HostInbound::Emcy(WheelSide::Right, e)))
    );
    assert_eq!(
        h.decode(&Frame::standard(0x183, &[0; 8]).unwrap()),
        Ok(None)
    );
    assert!(h.decode(&Frame::standard(0x181, &[0; 3]).unwrap()).is_err());
    assert_eq!(h.receive_ids()[..5], [0x181, 0x281, 0x701, 0x081, 0x581]);
}
