//! The CAN codecs against golden frames written out by hand from the
//! documented layouts (docs/can-protocol.md, config/phonotaxis.dbc), and
//! their rejection of malformed frames, unknown identifiers and bad configs.
//!
//! The CRC bytes below were computed with an independent bitwise
//! CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the id as two
//! little-endian bytes followed by data bytes 0–6, not with the codec.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::protocol::can::{
    AliveMonitor, AliveStatus, CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_RTR_FLAG, CanConfig, CanProfile,
    DecodeError, DeviceCodec, DriverCommand, DriverState, DriverStatus, EncodeError, Filter, Frame,
    Inbound, LeftWheelCanConfig, ProfileKind, ProtocolError, RightWheelCanConfig, Transition,
    WheelSide, WireIrReading, WireMode, errframe, phonotaxis as pt,
};
use std::f64::consts::TAU;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn frame(id: u16, bytes: &str) -> Frame {
    Frame::standard(id, &hex(bytes)).unwrap()
}

fn host() -> CanProfile {
    CanProfile::from_config(&CanConfig::default()).unwrap()
}

fn device() -> DeviceCodec {
    DeviceCodec::from_config(&CanConfig::default()).unwrap()
}

fn odrive_config() -> CanConfig {
    CanConfig {
        profile: ProfileKind::Odrive,
        ..CanConfig::default()
    }
}

fn with_counter(p: &mut CanProfile, n: u8) {
    for _ in 0..n {
        p.encode_setpoint(0.0, 0.0, WireMode::Disarmed).unwrap();
    }
}

// ----- golden frames: phonotaxis profile ------------------------------------

#[test]
fn golden_setpoint_velocity() {
    // left 1.0 rad/s = 500 = 0x01F4, right -2.5 rad/s = -1250 = 0xFB1E,
    // mode 1, reserved 0, counter 0x2A, crc.
    let mut p = host();
    with_counter(&mut p, 0x2A);
    let f = p.encode_setpoint(1.0, -2.5, WireMode::Velocity).unwrap();
    assert_eq!(f.as_slice(), [frame(0x100, "F4 01 1E FB 01 00 2A 6F")]);
    assert_eq!(p.next_counter(), 0x2B);
    match device().decode_command(&f.as_slice()[0]).unwrap() {
        Some(DriverCommand::Setpoint {
            mode,
            left_radps,
            right_radps,
            counter,
        }) => {
            assert_eq!(mode, WireMode::Velocity);
            assert!((left_radps - 1.0).abs() < 1e-12);
            assert!((right_radps + 2.5).abs() < 1e-12);
            assert_eq!(counter, 0x2A);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn golden_setpoint_estop_ignores_velocities() {
    let mut p = host();
    with_counter(&mut p, 0xFF);
    let f = p.encode_setpoint(f64::NAN, 7.0, WireMode::Estop).unwrap();
    assert_eq!(f.as_slice(), [frame(0x100, "00 00 00 00 02 00 FF E4")]);
    // The counter wraps.
    assert_eq!(p.next_counter(), 0);
}

#[test]
fn golden_setpoint_with_mirrored_right_motor() {
    // right inverted: +1.0 rad/s wheel is -1.0 rad/s on the wire = 0xFE0C;
    // left 0.002 rad/s = 1.
    let c = CanConfig {
        right: RightWheelCanConfig {
            node_id: 2,
            invert: true,
            gear_ratio: 1.0,
        },
        ..CanConfig::default()
    };
    let mut p = CanProfile::from_config(&c).unwrap();
    let f = p.encode_setpoint(0.002, 1.0, WireMode::Velocity).unwrap();
    assert_eq!(f.as_slice(), [frame(0x100, "01 00 0C FE 01 00 00 08")]);
    // The device side with the same config undoes the inversion.
    let d = DeviceCodec::from_config(&c).unwrap();
    let Some(DriverCommand::Setpoint { right_radps, .. }) =
        d.decode_command(&f.as_slice()[0]).unwrap()
    else {
        panic!()
    };
    assert!((right_radps - 1.0).abs() < 1e-12);
}

#[test]
fn golden_encoder() {
    // 0x111 = encoder_base 0x110 + left node 1: counts 123456 = 0x0001E240,
    // velocity -0.5 rad/s = -250 = 0xFF06, counter 7.
    let f = frame(0x111, "40 E2 01 00 06 FF 07 AF");
    let Some(Inbound::Encoder { side, feedback }) = host().decode_inbound(&f).unwrap() else {
        panic!()
    };
    assert_eq!(side, WheelSide::Left);
    assert_eq!(feedback.counts, Some(123_456));
    assert_eq!(feedback.counter, Some(7));
    assert!((feedback.velocity_radps + 0.5).abs() < 1e-12);
    // 2000 counts per wheel revolution (gear 1).
    assert!((feedback.position_rad - 123_456.0 / 2000.0 * TAU).abs() < 1e-9);
    // And the device side builds the same bytes from the physical values.
    let pos = 123_456.0 / 2000.0 * TAU;
    assert_eq!(
        device()
            .encode_encoder(WheelSide::Left, pos, -0.5, 7)
            .unwrap(),
        f
    );
}

#[test]
fn golden_status() {
    // 0x132 = status_base 0x130 + right node 2: state running (2), flags
    // setpoint_rejected | overtemperature = 0x0048, 24.2 V = 121 = 0x79,
    // 35 °C = 75 = 0x4B, last setpoint counter 0x2A, counter 1.
    let f = frame(0x132, "02 48 00 79 4B 2A 01 9B");
    let Some(Inbound::Status { side, status }) = host().decode_inbound(&f).unwrap() else {
        panic!()
    };
    assert_eq!(side, WheelSide::Right);
    assert_eq!(status.state, DriverState::Running);
    assert_eq!(
        status.errors,
        u32::from(pt::status_flags::SETPOINT_REJECTED | pt::status_flags::OVERTEMPERATURE)
    );
    assert_eq!(status.supply_v, Some(24.2));
    assert_eq!(status.temperature_c, Some(35.0));
    assert_eq!(status.last_setpoint_counter, Some(0x2A));
    assert_eq!(status.counter, Some(1));
    assert_eq!(
        device().encode_status(WheelSide::Right, &status).unwrap(),
        f
    );
}

#[test]
fn golden_ir() {
    // 12-bit slots, little-endian: 250 mm (0x0FA), no target (0xFFF),
    // too close (0xFFD), fault (0xFFE) → FA F0 FF FD EF FF; counter 9.
    let f = frame(0x120, "FA F0 FF FD EF FF 09 DE");
    let Some(Inbound::Ir(ir)) = host().decode_inbound(&f).unwrap() else {
        panic!()
    };
    let expect = [
        WireIrReading::Distance { mm: 250 },
        WireIrReading::NoTarget,
        WireIrReading::TooClose,
        WireIrReading::Fault,
    ];
    assert_eq!(ir.readings, expect);
    assert_eq!(
        (ir.frame_index, ir.first_sensor, ir.count, ir.counter),
        (0, 0, 4, 9)
    );
    assert_eq!(ir.sensors()[0].distance_m(), Some(0.25));
    assert_eq!(device().encode_ir(0, &expect, 9).unwrap(), f);
}

// ----- golden frames: odrive profile ------------------------------------------

#[test]
fn golden_odrive_setpoint_gear_and_sign() {
    // Left: node 1, gear 1: 2 wheel turns/s → Set_Input_Vel 0x02D, f32 2.0 =
    // 0x40000000. Right: node 2, gear 3, inverted: 1 wheel turn/s → -3.0
    // motor turns/s = 0xC0400000 on 0x04D. Torque feed-forward 0.
    let c = CanConfig {
        right: RightWheelCanConfig {
            node_id: 2,
            invert: true,
            gear_ratio: 3.0,
        },
        ..odrive_config()
    };
    let mut p = CanProfile::from_config(&c).unwrap();
    let f = p
        .encode_setpoint(2.0 * TAU, TAU, WireMode::Velocity)
        .unwrap();
    assert_eq!(
        f.as_slice(),
        [
            frame(0x02D, "00 00 00 40 00 00 00 00"),
            frame(0x04D, "00 00 40 C0 00 00 00 00")
        ]
    );
    let d = DeviceCodec::from_config(&c).unwrap();
    let Some(DriverCommand::WheelVelocity { side, radps, .. }) =
        d.decode_command(&f.as_slice()[1]).unwrap()
    else {
        panic!()
    };
    assert_eq!(side, WheelSide::Right);
    assert!((radps - TAU).abs() < 1e-6);
}

#[test]
fn golden_odrive_disarm_estop_and_transitions() {
    let mut p = CanProfile::from_config(&odrive_config()).unwrap();
    let zero = p.encode_setpoint(1.0, 1.0, WireMode::Disarmed).unwrap();
    assert_eq!(
        zero.as_slice(),
        [
            frame(0x02D, "00 00 00 00 00 00 00 00"),
            frame(0x04D, "00 00 00 00 00 00 00 00")
        ]
    );
    let stop = p.encode_setpoint(f64::NAN, 1.0, WireMode::Estop).unwrap();
    assert_eq!(stop.as_slice(), [frame(0x022, ""), frame(0x042, "")]);
    let arm = p.encode_transition(Transition::Arm);
    assert_eq!(
        arm.as_slice(),
        [
            frame(0x02B, "02 00 00 00 01 00 00 00"), // velocity, passthrough
            frame(0x027, "08 00 00 00"),             // closed loop
            frame(0x04B, "02 00 00 00 01 00 00 00"),
            frame(0x047, "08 00 00 00"),
        ]
    );
    // Errors are cleared only on the operator's request, never as
    // a side effect of arming, and a retry repeats only the state request.
    let clear = p.encode_transition(Transition::ClearErrors);
    assert_eq!(clear.as_slice(), [frame(0x038, "00"), frame(0x058, "00")]);
    let retry = p.encode_transition(Transition::RetryArm);
    assert_eq!(
        retry.as_slice(),
        [frame(0x027, "08 00 00 00"), frame(0x047, "08 00 00 00")]
    );
    let disarm = p.encode_transition(Transition::Disarm);
    assert_eq!(
        disarm.as_slice(),
        [frame(0x027, "01 00 00 00"), frame(0x047, "01 00 00 00")]
    );
    // Our profile carries arming in the mode field: no extra frames.
    assert!(host().encode_transition(Transition::Arm).is_empty());
}

#[test]
fn golden_odrive_feedback() {
    let p = CanProfile::from_config(&odrive_config()).unwrap();
    // Get_Encoder_Estimates node 1 (0x029): 1.5 turns, -0.25 turns/s.
    let f = frame(0x029, "00 00 C0 3F 00 00 80 BE");
    let Some(Inbound::Encoder { side, feedback }) = p.decode_inbound(&f).unwrap() else {
        panic!()
    };
    assert_eq!(side, WheelSide::Left);
    assert!((feedback.position_rad - 1.5 * TAU).abs() < 1e-9);
    assert!((feedback.velocity_radps + 0.25 * TAU).abs() < 1e-9);
    assert_eq!((feedback.counts, feedback.counter), (None, None));
    // Heartbeat node 2 (0x041): no error, closed loop → running.
    let hb = |bytes| match p.decode_inbound(&frame(0x041, bytes)).unwrap() {
        Some(Inbound::Status {
            side: WheelSide::Right,
            status,
        }) => status.state,
        other => panic!("{other:?}"),
    };
    assert_eq!(hb("00 00 00 00 08 00 00 00"), DriverState::Running);
    assert_eq!(hb("00 00 00 00 01 00 00 00"), DriverState::Disarmed);
    assert_eq!(hb("00 00 00 00 03 00 00 00"), DriverState::Init);
    assert_eq!(hb("00 40 00 00 01 00 00 00"), DriverState::Fault);
    // Node 3 is not ours; a remote request for node 1's estimates is
    // ordinary bus traffic.
    assert_eq!(
        p.decode_inbound(&frame(0x069, "00 00 00 00 00 00 00 00")),
        Ok(None)
    );
    let mut rtr = frame(0x029, "");
    rtr.id |= CAN_RTR_FLAG;
    assert_eq!(p.decode_inbound(&rtr), Ok(None));
}

// ----- rejection --------------------------------------------------------------

fn sealed(id: u16, mut d: [u8; 8]) -> Frame {
    d[7] = phonotaxis::protocol::can::crc::frame_crc(id, &d);
    Frame::standard(id, &d).unwrap()
}

#[test]
fn wrong_dlc_is_rejected_on_every_message() {
    let h = host();
    for id in [0x111u16, 0x112, 0x131, 0x132, 0x120] {
        for len in [0u8, 1, 7, 9, 15] {
            let mut f = sealed(id, [0; 8]);
            f.len = len;
            assert_eq!(
                h.decode_inbound(&f),
                Err(DecodeError::BadLength {
                    id,
                    expected: 8,
                    got: len
                }),
                "{id:#x} len {len}"
            );
        }
    }
    let mut f = sealed(0x100, [0; 8]);
    f.len = 6;
    assert!(matches!(
        device().decode_command(&f),
        Err(DecodeError::BadLength { .. })
    ));
}

#[test]
fn bad_checksum_is_rejected() {
    let mut f = frame(0x111, "40 E2 01 00 06 FF 07 AF");
    f.data[2] ^= 0x10;
    assert!(matches!(
        host().decode_inbound(&f),
        Err(DecodeError::BadChecksum { id: 0x111, .. })
    ));
    // The same bytes on another of our ids fail: the id is in the CRC.
    let moved = Frame {
        id: 0x112,
        ..frame(0x111, "40 E2 01 00 06 FF 07 AF")
    };
    assert!(matches!(
        host().decode_inbound(&moved),
        Err(DecodeError::BadChecksum { id: 0x112, .. })
    ));
}

#[test]
fn reserved_and_out_of_range_values_are_rejected() {
    let d = device();
    let h = host();
    let cases: [(Frame, DecodeError); 7] = [
        (
            sealed(0x100, [0, 0, 0, 0, 3, 0, 0, 0]),
            DecodeError::Reserved {
                id: 0x100,
                field: "mode",
                value: 3,
            },
        ),
        (
            sealed(0x100, [0, 0, 0, 0, 1, 9, 0, 0]),
            DecodeError::Reserved {
                id: 0x100,
                field: "reserved",
                value: 9,
            },
        ),
        (
            sealed(0x100, [0x00, 0x80, 0, 0, 1, 0, 0, 0]),
            DecodeError::Reserved {
                id: 0x100,
                field: "left_velocity",
                value: 0x8000,
            },
        ),
        (
            sealed(0x100, [1, 0, 0, 0, 0, 0, 0, 0]),
            DecodeError::Inconsistent {
                id: 0x100,
                what: "non-zero velocity in a setpoint that is not in velocity mode",
            },
        ),
        (
            sealed(0x131, [5, 0, 0, 0, 0, 0, 0, 0]),
            DecodeError::Reserved {
                id: 0x131,
                field: "state",
                value: 5,
            },
        ),
        (
            sealed(0x131, [1, 0, 0x04, 0, 0, 0, 0, 0]),
            DecodeError::Reserved {
                id: 0x131,
                field: "error_flags",
                value: 0x0400,
            },
        ),
        (
            // ir_1 = 4001 mm (0xFA1): past the 4000 mm range.
            sealed(0x120, [0xFF, 0x1F, 0xFA, 0xFF, 0xFF, 0xFF, 0, 0]),
            DecodeError::OutOfRange {
                id: 0x120,
                field: "ir_1",
                value: 4001,
            },
        ),
    ];
    for (f, e) in cases {
        let got = if f.std_id() == Some(0x100) {
            d.decode_command(&f).map(|_| ())
        } else {
            h.decode_inbound(&f).map(|_| ())
        };
        assert_eq!(got, Err(e), "{f}");
    }
}

#[test]
fn encoder_velocity_reserved_code_is_rejected() {
    let f = sealed(0x112, [0, 0, 0, 0, 0x00, 0x80, 0, 0]);
    assert_eq!(
        host().decode_inbound(&f),
        Err(DecodeError::Reserved {
            id: 0x112,
            field: "velocity",
            value: 0x8000
        })
    );
}

#[test]
fn extended_remote_and_unknown_frames() {
    let h = host();
    let good = frame(0x111, "40 E2 01 00 06 FF 07 AF");
    // Same numeric id as extended frame: not ours.
    let ext = Frame {
        id: CAN_EFF_FLAG | 0x111,
        ..good
    };
    assert_eq!(h.decode_inbound(&ext), Ok(None));
    // A remote request on our id is an error (nobody should send it).
    let rtr = Frame {
        id: CAN_RTR_FLAG | 0x111,
        len: 0,
        data: [0; 8],
    };
    assert_eq!(
        h.decode_inbound(&rtr),
        Err(DecodeError::RemoteFrame { id: 0x111 })
    );
    // Our own setpoint is not inbound for the host.
    assert_eq!(h.decode_inbound(&sealed(0x100, [0; 8])), Ok(None));
    // An error frame is classified.
    let err = Frame {
        id: CAN_ERR_FLAG | errframe::CAN_ERR_BUSOFF,
        len: 8,
        data: [0; 8],
    };
    match h.decode_inbound(&err).unwrap() {
        Some(Inbound::BusError(e)) => assert!(e.is_fault()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn velocity_encode_errors_and_the_safe_fallback() {
    let mut p = host();
    assert_eq!(
        p.encode_setpoint(f64::NAN, 0.0, WireMode::Velocity),
        Err(EncodeError::NonFinite {
            field: "left_radps"
        })
    );
    assert_eq!(
        p.encode_setpoint(0.0, 70.0, WireMode::Velocity),
        Err(EncodeError::OutOfRange {
            field: "right_radps"
        })
    );
    // Failed encodes do not consume a counter value.
    assert_eq!(p.next_counter(), 0);
    let mut o = CanProfile::from_config(&odrive_config()).unwrap();
    assert!(
        o.encode_setpoint(f64::INFINITY, 0.0, WireMode::Velocity)
            .is_err()
    );
    for mode in [WireMode::Disarmed, WireMode::Estop] {
        assert!(p.encode_setpoint(f64::NAN, f64::INFINITY, mode).is_ok());
        assert!(o.encode_setpoint(f64::NAN, f64::INFINITY, mode).is_ok());
    }
}

#[test]
fn ir_frames_beyond_four_sensors() {
    let c = CanConfig {
        ir_sensor_count: 6,
        ..CanConfig::default()
    };
    let h = CanProfile::from_config(&c).unwrap();
    let d = DeviceCodec::from_config(&c).unwrap();
    let r = [
        WireIrReading::Distance { mm: 4000 },
        WireIrReading::Distance { mm: 0 },
        WireIrReading::NoTarget,
        WireIrReading::NoTarget,
    ];
    let f = d.encode_ir(1, &r, 0).unwrap();
    assert_eq!(f.std_id(), Some(0x121));
    let Some(Inbound::Ir(ir)) = h.decode_inbound(&f).unwrap() else {
        panic!()
    };
    assert_eq!((ir.frame_index, ir.first_sensor, ir.count), (1, 4, 2));
    assert_eq!(ir.sensors(), &r[..2]);
    assert!(matches!(
        d.encode_ir(2, &r, 0),
        Err(EncodeError::NotInProfile { .. })
    ));
    assert!(
        d.encode_ir(0, &[WireIrReading::Distance { mm: 4001 }; 4], 0)
            .is_err()
    );
    // 0x122 is not an IR frame with 6 sensors.
    assert_eq!(h.decode_inbound(&sealed(0x122, [0; 8])), Ok(None));
}

#[test]
fn invalid_config_is_refused_with_the_key() {
    let c = CanConfig {
        setpoint_id: 0x800,
        ..CanConfig::default()
    };
    let e = CanProfile::from_config(&c).unwrap_err();
    let ProtocolError::InvalidConfig(errs) = &e;
    assert_eq!(errs.len(), 1);
    assert_eq!(errs[0].key, "setpoint_id");
    assert!(e.to_string().contains("setpoint_id"), "{e}");
    assert!(DeviceCodec::from_config(&c).is_err());
}

// ----- filters ----------------------------------------------------------------

/// The standard ids on which `decode` says anything but `Ok(None)` for an
/// arbitrary 8-byte payload.
fn claimed(decode: impl Fn(&Frame) -> bool) -> Vec<u16> {
    (0..=0x7FFu16)
        .filter(|&id| {
            [[0u8; 8], [0x5A; 8], [0xFF; 8]]
                .iter()
                .any(|d| decode(&Frame::standard(id, d).unwrap()))
        })
        .collect()
}

fn passed(filters: &phonotaxis::protocol::can::FilterList) -> Vec<u16> {
    (0..=0x7FFu16)
        .filter(|&id| filters.passes(&Frame::standard(id, &[0; 8]).unwrap()))
        .collect()
}

#[test]
fn filters_cover_exactly_the_ids_the_codecs_decode() {
    let configs = [
        CanConfig::default(),
        CanConfig {
            ir_sensor_count: 16,
            ..CanConfig::default()
        },
        odrive_config(),
        CanConfig {
            ir_sensor_count: 9,
            left: LeftWheelCanConfig {
                node_id: 0x3E,
                invert: true,
                gear_ratio: 2.0,
            },
            ..odrive_config()
        },
    ];
    for c in &configs {
        let h = CanProfile::from_config(c).unwrap();
        let hf = h.receive_filters();
        assert_eq!(
            passed(&hf),
            claimed(|f| h.decode_inbound(f) != Ok(None)),
            "{c:?}"
        );
        let d = DeviceCodec::from_config(c).unwrap();
        let df = d.receive_filters();
        assert_eq!(
            passed(&df),
            claimed(|f| d.decode_command(f) != Ok(None)),
            "{c:?}"
        );
        for fl in hf.as_slice().iter().chain(df.as_slice()) {
            assert_eq!(fl.mask, Filter::EXACT_STD_MASK);
        }
    }
    // The default host list, spelled out.
    let ids: Vec<u32> = host()
        .receive_filters()
        .as_slice()
        .iter()
        .map(|f| f.id)
        .collect();
    assert_eq!(ids, [0x111, 0x131, 0x112, 0x132, 0x120]);
}

// ----- counters ---------------------------------------------------------------

#[test]
fn a_driver_detects_a_replayed_setpoint() {
    let mut p = host();
    let d = device();
    let mut alive = AliveMonitor::new();
    let a = p
        .encode_setpoint(1.0, 1.0, WireMode::Velocity)
        .unwrap()
        .as_slice()[0];
    let b = p
        .encode_setpoint(1.0, 1.0, WireMode::Velocity)
        .unwrap()
        .as_slice()[0];
    let counter = |f: &Frame| match d.decode_command(f).unwrap() {
        Some(DriverCommand::Setpoint { counter, .. }) => counter,
        other => panic!("{other:?}"),
    };
    assert_eq!(alive.observe(counter(&a)), AliveStatus::First);
    assert_eq!(alive.observe(counter(&b)), AliveStatus::InSequence);
    // The same frame again (a stale frame left in a queue): repeated.
    assert_eq!(alive.observe(counter(&b)), AliveStatus::Repeated);
}

#[test]
fn status_round_trip_through_odrive_heartbeat() {
    let c = odrive_config();
    let h = CanProfile::from_config(&c).unwrap();
    let d = DeviceCodec::from_config(&c).unwrap();
    let s = DriverStatus {
        state: DriverState::Running,
        errors: 0,
        supply_v: None,
        temperature_c: None,
        counter: None,
        last_setpoint_counter: None,
        cia402_state: None,
    };
    let f = d.encode_status(WheelSide::Left, &s).unwrap();
    assert_eq!(f, frame(0x021, "00 00 00 00 08 00 00 00"));
    assert_eq!(
        h.decode_inbound(&f).unwrap(),
        Some(Inbound::Status {
            side: WheelSide::Left,
            status: s
        })
    );
}

// ----- config file --------------------------------------------------------------

#[test]
fn shipped_config_documents_every_can_key_with_its_default() {
    let file: toml::Table = toml::from_str(phonotaxis::config::DEFAULT_CONFIG_TOML).unwrap();
    let can = file["can"].as_table().unwrap();
    let default: toml::Table = toml::Table::try_from(CanConfig::default()).unwrap();
    let keys = |t: &toml::Table| {
        let mut k: Vec<String> = t
            .iter()
            .flat_map(|(k, v)| match v.as_table() {
                Some(sub) => sub.keys().map(|s| format!("{k}.{s}")).collect::<Vec<_>>(),
                None => vec![k.clone()],
            })
            .collect();
        k.sort();
        k
    };
    assert_eq!(keys(can), keys(&default));
    let c = Config::from_toml(phonotaxis::config::DEFAULT_CONFIG_TOML, "phonotaxis.toml").unwrap();
    assert_eq!(c.can, CanConfig::default());
}

#[test]
fn profile_and_hex_ids_parse_from_toml() {
    let c = Config::from_toml(
        "[can]\nprofile = \"odrive\"\nir_base_id = 0x300\n[can.right]\nnode_id = 5\ninvert = true\n",
        "t.toml",
    )
    .unwrap();
    assert_eq!(c.can.profile, ProfileKind::Odrive);
    assert_eq!(c.can.ir_base_id, 0x300);
    assert!(c.can.right.invert);
    let e = Config::from_toml("[can]\nprofile = \"canopen\"\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("can.profile"), "{e}");
    let e = Config::from_toml("[can.left]\nnode = 3\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("node"), "{e}");
}

#[test]
fn fuzz_id_word_with_junk_bits_is_not_ours() {
    // Found by fuzz/can_decode: a can_id with bits set between the 11-bit id
    // and the flags used to be read as standard id `id & 0x7FF`.
    let good = frame(0x111, "40 E2 01 00 06 FF 07 AF");
    let junk = Frame {
        id: 0x0808_0000 | 0x111,
        ..good
    };
    assert_eq!(junk.std_id(), None);
    assert_eq!(host().decode_inbound(&junk), Ok(None));
    let sp = Frame {
        id: 0x0001_0000 | 0x100,
        ..frame(0x100, "F4 01 1E FB 01 00 2A 6F")
    };
    assert_eq!(device().decode_command(&sp), Ok(None));
}
