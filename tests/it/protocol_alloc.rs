//! The CAN per-frame paths allocate nothing: encode a setpoint, decode every
//! inbound message, classify an error frame, and the device side, all under
//! the counting allocator.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::protocol::can::{
    CAN_ERR_FLAG, CanConfig, CanProfile, DeviceCodec, DriverState, DriverStatus, Frame,
    ProfileKind, Transition, WheelSide, WireIrReading, WireMode, errframe,
};
use phonotaxis::rt::alloc_count::count_allocations;

fn exercise(c: &CanConfig) -> u64 {
    let mut host = CanProfile::from_config(c).unwrap();
    let dev = DeviceCodec::from_config(c).unwrap();
    let status = DriverStatus {
        state: DriverState::Running,
        errors: 0,
        supply_v: Some(24.0),
        temperature_c: Some(30.0),
        counter: Some(1),
        last_setpoint_counter: Some(2),
        cia402_state: None,
    };
    let ((), n) = count_allocations(|| {
        let mut sum = 0usize;
        for i in 0..1000u32 {
            let v = f64::from(i) * 0.01;
            let sp = host.encode_setpoint(v, -v, WireMode::Velocity).unwrap();
            for f in &sp {
                sum += usize::from(dev.decode_command(f).unwrap().is_some());
            }
            let fb = [
                dev.encode_encoder(WheelSide::Left, v, v, i as u8).unwrap(),
                dev.encode_status(WheelSide::Right, &status).unwrap(),
                dev.encode_ir(0, &[WireIrReading::Distance { mm: 100 }; 4], i as u8)
                    .unwrap(),
                Frame {
                    id: CAN_ERR_FLAG | errframe::CAN_ERR_CRTL,
                    len: 8,
                    data: [0, 0x20, 0, 0, 0, 0, 0, 0],
                },
                Frame::standard(0x7FF, &[1, 2, 3]).unwrap(),
            ];
            for f in &fb {
                sum += usize::from(matches!(host.decode_inbound(f), Ok(Some(_))));
            }
            sum += host.encode_transition(Transition::Arm).len();
            sum += host.receive_filters().as_slice().len();
        }
        std::hint::black_box(sum);
    });
    n
}

#[test]
fn can_per_frame_paths_do_not_allocate() {
    assert_eq!(exercise(&CanConfig::default()), 0);
    let odrive = CanConfig {
        profile: ProfileKind::Odrive,
        ..CanConfig::default()
    };
    assert_eq!(exercise(&odrive), 0);
}

/// The CiA 402 per-tick paths (observe, RPDO1 + SYNC, fault
/// reset) and every inbound decode (TPDO1, TPDO2, heartbeat, EMCY, garbage)
/// allocate nothing.
#[test]
fn cia402_per_tick_paths_do_not_allocate() {
    use phonotaxis::protocol::can::cia402::{emcy, nmt, pdo};
    let c = CanConfig {
        profile: ProfileKind::Cia402,
        ..CanConfig::default()
    };
    let mut host = CanProfile::from_config(&c).unwrap();
    let inbound = [
        pdo::encode_tpdo1(
            1,
            &pdo::Tpdo1 {
                position: 1000,
                velocity: -20,
            },
        ),
        pdo::encode_tpdo2(2, 0x0237),
        nmt::encode_heartbeat(1, nmt::NmtState::Operational),
        emcy::encode_emcy(2, &emcy::Emcy::default()),
        Frame::standard(0x181, &[1, 2, 3]).unwrap(),
        Frame::standard(0x282, &[0x01, 0x00]).unwrap(),
    ];
    let ((), n) = count_allocations(|| {
        let mut sum = 0usize;
        for i in 0..1000u32 {
            let v = f64::from(i) * 0.01;
            let state = if i % 3 == 0 {
                DriverState::Disarmed
            } else {
                DriverState::Running
            };
            let st = phonotaxis::protocol::can::DriverStatus::state_only(state, 0);
            host.observe_drivers([Some(st); 2], i % 7 != 0);
            let mode = [WireMode::Velocity, WireMode::Disarmed, WireMode::Estop][(i % 3) as usize];
            sum += host.encode_setpoint(v, -v, mode).unwrap().len();
            sum += host.encode_transition(Transition::ClearErrors).len();
            for f in &inbound {
                sum += usize::from(matches!(host.decode_inbound(f), Ok(Some(_))));
            }
        }
        std::hint::black_box(sum);
    });
    assert_eq!(n, 0);
}
