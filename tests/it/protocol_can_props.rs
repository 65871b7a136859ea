//! Property tests of the CAN codecs: round trips of every message through
//! both sides, re-encoding of every frame that decodes, CRC error detection,
//! and robustness of every decoder against arbitrary frames.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::protocol::can::{
    CanConfig, CanProfile, DeviceCodec, DriverCommand, DriverState, DriverStatus, Frame, Inbound,
    LeftWheelCanConfig, ProfileKind, RightWheelCanConfig, WheelSide, WireIrReading, WireMode, crc,
    errframe, odrive, phonotaxis as pt,
};
use proptest::prelude::*;
use std::f64::consts::TAU;

fn config(
    profile: ProfileKind,
    invert_l: bool,
    invert_r: bool,
    gear_l: f64,
    gear_r: f64,
) -> CanConfig {
    CanConfig {
        profile,
        left: LeftWheelCanConfig {
            node_id: 1,
            invert: invert_l,
            gear_ratio: gear_l,
        },
        right: RightWheelCanConfig {
            node_id: 2,
            invert: invert_r,
            gear_ratio: gear_r,
        },
        ir_sensor_count: 16,
        ..CanConfig::default()
    }
}

fn any_config() -> impl Strategy<Value = CanConfig> {
    (
        prop_oneof![Just(ProfileKind::Phonotaxis), Just(ProfileKind::Odrive)],
        any::<bool>(),
        any::<bool>(),
        prop_oneof![Just(1.0), 0.1f64..50.0],
        prop_oneof![Just(1.0), 0.1f64..50.0],
    )
        .prop_map(|(p, a, b, g, h)| config(p, a, b, g, h))
}

fn any_ir() -> impl Strategy<Value = WireIrReading> {
    prop_oneof![
        (0u16..=4000).prop_map(|mm| WireIrReading::Distance { mm }),
        Just(WireIrReading::TooClose),
        Just(WireIrReading::NoTarget),
        Just(WireIrReading::Fault),
    ]
}

fn any_frame() -> impl Strategy<Value = Frame> {
    (any::<u32>(), any::<u8>(), any::<[u8; 8]>(), 0u8..4).prop_map(|(id, len, data, shape)| {
        // Bias towards standard ids in our range and sane lengths, but keep
        // arbitrary flags and lengths in the mix.
        let id = match shape {
            0 => id & 0x7FF,
            1 => (id & 0x7F) | 0x100,
            2 => id & 0x7F,
            _ => id,
        };
        let len = if shape < 3 { len % 10 } else { len };
        Frame { id, len, data }
    })
}

fn sealed(id: u16, mut d: [u8; 8]) -> Frame {
    d[7] = crc::frame_crc(id, &d);
    Frame::standard(id, &d).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn setpoint_round_trips_host_to_device(
        c in any_config(),
        l in -40.0f64..40.0,
        r in -40.0f64..40.0,
        skip in 0u8..=255,
    ) {
        let mut h = CanProfile::from_config(&c).unwrap();
        let d = DeviceCodec::from_config(&c).unwrap();
        for _ in 0..skip {
            h.encode_setpoint(0.0, 0.0, WireMode::Disarmed).unwrap();
        }
        let frames = h.encode_setpoint(l, r, WireMode::Velocity).unwrap();
        match c.profile {
            ProfileKind::Phonotaxis => {
                prop_assert_eq!(frames.len(), 1);
                let got = d.decode_command(&frames.as_slice()[0]).unwrap();
                let Some(DriverCommand::Setpoint { mode, left_radps, right_radps, counter }) = got else {
                    return Err(TestCaseError::fail(format!("{got:?}")));
                };
                prop_assert_eq!(mode, WireMode::Velocity);
                prop_assert!((left_radps - l).abs() <= 0.001 + 1e-12);
                prop_assert!((right_radps - r).abs() <= 0.001 + 1e-12);
                prop_assert_eq!(counter, skip);
            }
            ProfileKind::Odrive => {
                prop_assert_eq!(frames.len(), 2);
                for (f, side, want) in [(frames.as_slice()[0], WheelSide::Left, l), (frames.as_slice()[1], WheelSide::Right, r)] {
                    let got = d.decode_command(&f).unwrap();
                    let Some(DriverCommand::WheelVelocity { side: s, radps, torque_ff_nm }) = got else {
                        return Err(TestCaseError::fail(format!("{got:?}")));
                    };
                    prop_assert_eq!(s, side);
                    prop_assert_eq!(torque_ff_nm, 0.0);
                    // f32 carries ~7 significant digits.
                    prop_assert!((radps - want).abs() <= 1e-6 * want.abs().max(1.0));
                }
            }
            // The CiA 402 codecs have their own tests (cia402::host, sim-node).
            ProfileKind::Cia402 => return Err(TestCaseError::fail("cia402 is not drawn")),
        }
    }

    #[test]
    fn encoder_round_trips_device_to_host(
        c in any_config(),
        side in prop_oneof![Just(WheelSide::Left), Just(WheelSide::Right)],
        pos in -1.0e4f64..1.0e4,
        vel in -40.0f64..40.0,
        counter in any::<u8>(),
    ) {
        let h = CanProfile::from_config(&c).unwrap();
        let d = DeviceCodec::from_config(&c).unwrap();
        let f = d.encode_encoder(side, pos, vel, counter).unwrap();
        let got = h.decode_inbound(&f).unwrap();
        let Some(Inbound::Encoder { side: s, feedback }) = got else {
            return Err(TestCaseError::fail(format!("{got:?}")));
        };
        prop_assert_eq!(s, side);
        let gear = c.wheel(side).gear_ratio;
        match c.profile {
            ProfileKind::Phonotaxis => {
                // Half a count of the wheel angle, half a bit of velocity.
                let rad_per_count = TAU / (2000.0 * gear);
                prop_assert!((feedback.position_rad - pos).abs() <= 0.5 * rad_per_count + 1e-9);
                prop_assert!((feedback.velocity_radps - vel).abs() <= 0.001 + 1e-12);
                prop_assert_eq!(feedback.counter, Some(counter));
            }
            ProfileKind::Odrive => {
                prop_assert!((feedback.position_rad - pos).abs() <= 1e-6 * pos.abs().max(1.0));
                prop_assert!((feedback.velocity_radps - vel).abs() <= 1e-6 * vel.abs().max(1.0));
            }
            ProfileKind::Cia402 => return Err(TestCaseError::fail("cia402 is not drawn")),
        }
    }

    #[test]
    fn encoder_counts_wrap_consistently(base in any::<i32>(), delta in -100_000i32..100_000, inv in any::<bool>()) {
        // Increments computed with wrapping_sub are right across the wrap.
        let c = config(ProfileKind::Phonotaxis, inv, false, 1.0, 1.0);
        let h = CanProfile::from_config(&c).unwrap();
        let counts = |n: i32| {
            let wire = if inv { n.wrapping_neg() } else { n };
            let f = pt::encode_encoder(0x111, &pt::EncoderMsg { counts: wire, velocity_radps: 0.0, counter: 0 }).unwrap();
            match h.decode_inbound(&f).unwrap() {
                Some(Inbound::Encoder { feedback, .. }) => feedback.counts.unwrap(),
                other => panic!("{other:?}"),
            }
        };
        prop_assert_eq!(counts(base.wrapping_add(delta)).wrapping_sub(counts(base)), delta);
    }

    #[test]
    fn status_round_trips(
        state in prop_oneof![
            Just(DriverState::Init), Just(DriverState::Disarmed), Just(DriverState::Running),
            Just(DriverState::Estop), Just(DriverState::Fault)
        ],
        errors in 0u16..(1 << 10),
        supply_raw in proptest::option::of(0u8..=254),
        temp_raw in proptest::option::of(0u8..=254),
        last in any::<u8>(),
        counter in any::<u8>(),
        side in prop_oneof![Just(WheelSide::Left), Just(WheelSide::Right)],
    ) {
        let c = CanConfig::default();
        let h = CanProfile::from_config(&c).unwrap();
        let d = DeviceCodec::from_config(&c).unwrap();
        let s = DriverStatus {
            state,
            errors: errors.into(),
            supply_v: supply_raw.map(|r| (f64::from(r) * 0.2) as f32),
            temperature_c: temp_raw.map(|r| f32::from(r) - 40.0),
            counter: Some(counter),
            last_setpoint_counter: Some(last),
            cia402_state: None,
        };
        let f = d.encode_status(side, &s).unwrap();
        prop_assert_eq!(h.decode_inbound(&f).unwrap(), Some(Inbound::Status { side, status: s }));
    }

    #[test]
    fn ir_round_trips(readings in proptest::array::uniform4(any_ir()), k in 0u8..4, counter in any::<u8>()) {
        let c = config(ProfileKind::Odrive, false, false, 1.0, 1.0);
        let h = CanProfile::from_config(&c).unwrap();
        let d = DeviceCodec::from_config(&c).unwrap();
        let f = d.encode_ir(k, &readings, counter).unwrap();
        let got = h.decode_inbound(&f).unwrap();
        let Some(Inbound::Ir(ir)) = got else {
            return Err(TestCaseError::fail(format!("{got:?}")));
        };
        prop_assert_eq!(ir.readings, readings);
        prop_assert_eq!((ir.frame_index, ir.first_sensor, ir.counter), (k, 4 * k, counter));
    }

    #[test]
    fn every_phonotaxis_frame_that_decodes_re_encodes_identically(
        which in 0usize..4,
        d in any::<[u8; 8]>(),
    ) {
        let ids = [0x100u16, 0x111, 0x131, 0x120];
        let f = sealed(ids[which], d);
        let again = match which {
            0 => pt::decode_setpoint(&f).map(|m| pt::encode_setpoint(0x100, &m).unwrap()),
            1 => pt::decode_encoder(&f).map(|m| pt::encode_encoder(0x111, &m).unwrap()),
            2 => pt::decode_status(&f).map(|m| pt::encode_status(0x131, &m).unwrap()),
            _ => pt::decode_ir(&f).map(|m| pt::encode_ir(0x120, &m).unwrap()),
        };
        if let Ok(g) = again {
            prop_assert_eq!(g, f);
        }
    }

    #[test]
    fn every_odrive_frame_that_decodes_re_encodes_identically(cmd in 0usize..4, d in any::<[u8; 8]>()) {
        let node = 1;
        let again = match cmd {
            0 => {
                let f = Frame::standard(odrive::can_id(node, odrive::CMD_SET_INPUT_VEL), &d).unwrap();
                odrive::decode_input_vel(&f).map(|m| (f, odrive::encode_input_vel(node, &m).unwrap()))
            }
            1 => {
                let f = Frame::standard(odrive::can_id(node, odrive::CMD_ENCODER_ESTIMATES), &d).unwrap();
                odrive::decode_encoder_estimates(&f).map(|m| (f, odrive::encode_encoder_estimates(node, &m).unwrap()))
            }
            2 => {
                let f = Frame::standard(odrive::can_id(node, odrive::CMD_HEARTBEAT), &d).unwrap();
                odrive::decode_heartbeat(&f).map(|m| (f, odrive::encode_heartbeat(node, &m)))
            }
            _ => {
                let f = Frame::standard(odrive::can_id(node, odrive::CMD_SET_AXIS_STATE), &d[..4]).unwrap();
                odrive::decode_axis_state(&f).map(|s| (f, odrive::encode_axis_state(node, s)))
            }
        };
        if let Ok((f, g)) = again {
            prop_assert_eq!(g, f);
        }
    }

    #[test]
    fn crc_detects_every_single_and_double_bit_error(d in any::<[u8; 8]>(), a in 0usize..64, b in 0usize..64) {
        // Poly 0x1D is primitive (period 255): every 1- and 2-bit error in a
        // codeword shorter than 255 bits (here 72 + 8) is detected.
        let f = sealed(0x111, d);
        let mut g = f;
        g.data[a / 8] ^= 1 << (a % 8);
        if b != a {
            g.data[b / 8] ^= 1 << (b % 8);
        }
        let h = CanProfile::from_config(&CanConfig::default()).unwrap();
        let bad_crc = matches!(
            h.decode_inbound(&g),
            Err(phonotaxis::protocol::can::DecodeError::BadChecksum { .. })
        );
        prop_assert!(bad_crc, "flip of bits {} and {} undetected", a, b);
    }

    #[test]
    fn decoders_never_panic(c in any_config(), f in any_frame()) {
        let h = CanProfile::from_config(&c).unwrap();
        let d = DeviceCodec::from_config(&c).unwrap();
        let _ = h.decode_inbound(&f);
        let _ = d.decode_command(&f);
        let _ = errframe::classify(&f);
        let _ = f.to_string();
        let _ = pt::decode_setpoint(&f);
        let _ = pt::decode_encoder(&f);
        let _ = pt::decode_status(&f);
        let _ = pt::decode_ir(&f);
        let _ = odrive::decode_heartbeat(&f);
        let _ = odrive::decode_encoder_estimates(&f);
        let _ = odrive::decode_input_vel(&f);
        let _ = odrive::decode_axis_state(&f);
        let _ = odrive::decode_controller_mode(&f);
    }

    #[test]
    fn host_ignores_everything_not_on_its_ids(c in any_config(), f in any_frame()) {
        // Anything the host decodes (Ok(Some) or Err) passes its kernel
        // filters or is an error frame.
        let h = CanProfile::from_config(&c).unwrap();
        if h.decode_inbound(&f) != Ok(None) {
            prop_assert!(f.is_error() || h.receive_filters().passes(&f) || f.is_remote());
        }
    }
}
