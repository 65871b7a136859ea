//! Cross-check of config/phonotaxis.dbc and config/odrive.dbc against the
//! codecs: frames built by
//! the Rust encoders are decoded by Python `cantools` with the DBC, and the
//! signals must equal the physical values the frames were built from; the
//! CRC byte is recomputed by `crccheck`, a third implementation.
//!
//! Needs the venv that `scripts/setup` creates under `.cache/venv`. Without
//! it this test FAILS (it does not skip): run `scripts/setup`.

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use crate::venv;

use phonotaxis::config::ControlConfig;
use phonotaxis::protocol::can::{
    CanConfig, CanProfile, DeviceCodec, DriverState, DriverStatus, Frame, ProfileKind, Transition,
    WheelSide, WireIrReading, WireMode, odrive as od, phonotaxis as pt,
};
use serde_json::{Value, json};
use std::f64::consts::TAU;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// What a frame was built from, in DBC terms.
enum Expect {
    Setpoint {
        l: f64,
        r: f64,
        mode: u8,
        counter: u8,
    },
    Encoder {
        counts: i64,
        vel: f64,
        counter: u8,
    },
    Status {
        s: DriverStatus,
    },
    Ir {
        raw: [u16; 4],
        counter: u8,
    },
}

/// A small deterministic generator (no dependency, reproducible inputs).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 11
    }
    fn unit(&mut self) -> f64 {
        (self.next() as f64) / ((1u64 << 53) as f64)
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn byte(&mut self) -> u8 {
        (self.next() & 0xFF) as u8
    }
}

fn build(rng: &mut Lcg) -> (CanConfig, Vec<(Frame, Expect)>) {
    let c = CanConfig {
        ir_sensor_count: 16,
        ..CanConfig::default()
    };
    let mut host = CanProfile::from_config(&c).unwrap();
    let dev = DeviceCodec::from_config(&c).unwrap();
    let mut out = Vec::new();
    for i in 0..60 {
        let mode = [
            WireMode::Velocity,
            WireMode::Velocity,
            WireMode::Disarmed,
            WireMode::Estop,
        ][i % 4];
        let (l, r) = (rng.range(-40.0, 40.0), rng.range(-40.0, 40.0));
        let counter = host.next_counter();
        let f = host.encode_setpoint(l, r, mode).unwrap().as_slice()[0];
        let (l, r) = if mode == WireMode::Velocity {
            (l, r)
        } else {
            (0.0, 0.0)
        };
        out.push((
            f,
            Expect::Setpoint {
                l,
                r,
                mode: mode as u8,
                counter,
            },
        ));
    }
    for i in 0..60 {
        let side = WheelSide::BOTH[i % 2];
        let pos = rng.range(-5.0e4, 5.0e4);
        let vel = rng.range(-65.0, 65.0);
        let counter = rng.byte();
        let f = dev.encode_encoder(side, pos, vel, counter).unwrap();
        let counts = (pos / (TAU / 2000.0)).round() as i64;
        out.push((
            f,
            Expect::Encoder {
                counts,
                vel,
                counter,
            },
        ));
    }
    let states = [
        DriverState::Init,
        DriverState::Disarmed,
        DriverState::Running,
        DriverState::Estop,
        DriverState::Fault,
    ];
    for i in 0..40 {
        let side = WheelSide::BOTH[i % 2];
        let s = DriverStatus {
            state: states[i % 5],
            errors: (rng.next() & 0x3FF) as u32,
            supply_v: (i % 3 != 0).then(|| rng.range(0.0, 50.8) as f32),
            temperature_c: (i % 4 != 0).then(|| rng.range(-40.0, 214.0) as f32),
            counter: Some(rng.byte()),
            last_setpoint_counter: Some(rng.byte()),
            cia402_state: None,
        };
        out.push((dev.encode_status(side, &s).unwrap(), Expect::Status { s }));
    }
    for i in 0..40 {
        let k = (i % 4) as u8;
        let mut readings = [WireIrReading::NoTarget; 4];
        let mut raw = [0u16; 4];
        for (slot, rw) in readings.iter_mut().zip(raw.iter_mut()) {
            let mm = (rng.next() % 4300) as u16;
            (*slot, *rw) = match mm {
                0..=4000 => (WireIrReading::Distance { mm }, mm),
                4001..=4100 => (WireIrReading::TooClose, 4093),
                4101..=4200 => (WireIrReading::Fault, 4094),
                _ => (WireIrReading::NoTarget, 4095),
            };
        }
        let counter = rng.byte();
        let f = dev.encode_ir(k, &readings, counter).unwrap();
        out.push((f, Expect::Ir { raw, counter }));
    }
    (c, out)
}

fn num(sig: &Value, name: &str) -> f64 {
    sig.get(name)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("signal {name} missing or not a number in {sig}"))
}

/// Every identifier the host and device codecs of `cfg` use, sorted.
fn codec_ids(cfg: &CanConfig) -> Vec<u64> {
    let host = CanProfile::from_config(cfg).unwrap();
    let dev = DeviceCodec::from_config(cfg).unwrap();
    let mut ids: Vec<u64> = host
        .receive_filters()
        .as_slice()
        .iter()
        .chain(dev.receive_filters().as_slice())
        .map(|f| u64::from(f.id))
        .collect();
    ids.sort_unstable();
    ids
}

/// Decodes `frames` with `dbc` (under config/) through the cantools helper.
fn cantools(dbc: &str, frames: &[Frame]) -> Value {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let req = json!({
        "dbc": root.join("config").join(dbc),
        "frames": frames.iter().map(|f| json!({
            "id": f.id,
            "data": f.payload().iter().map(|b| format!("{b:02x}")).collect::<String>(),
        })).collect::<Vec<_>>(),
    });
    let mut child = Command::new(venv::python("the DBC cross-check needs cantools"))
        .arg(root.join("tests/protocol_dbc.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the cantools helper");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(req.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "cantools helper failed (run scripts/setup?):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn dbc_decodes_codec_frames_to_the_values_they_were_built_from() {
    let mut rng = Lcg(0x5eed);
    let (cfg, frames) = build(&mut rng);
    let only: Vec<Frame> = frames.iter().map(|(f, _)| *f).collect();
    let reply = cantools("phonotaxis.dbc", &only);

    // The DBC lists exactly the identifiers both codecs use, all DLC 8, with
    // cycle times matching the default rates.
    let ours = codec_ids(&cfg);
    let msgs = reply["messages"].as_array().unwrap();
    let mut in_dbc: Vec<u64> = msgs.iter().map(|m| m["id"].as_u64().unwrap()).collect();
    in_dbc.sort_unstable();
    assert_eq!(in_dbc, ours);
    let period_ms = |hz: f64| (1000.0 / hz).round() as u64;
    for m in msgs {
        assert_eq!(m["length"], 8, "{m}");
        let id = m["id"].as_u64().unwrap();
        let want = match id {
            0x100 => period_ms(ControlConfig::default().rate_hz),
            0x111 | 0x112 => period_ms(cfg.encoder_rate_hz),
            0x120..=0x123 => period_ms(cfg.ir_rate_hz),
            _ => period_ms(cfg.status_rate_hz),
        };
        assert_eq!(m["cycle_time_ms"].as_u64(), Some(want), "{m}");
    }

    let decoded = reply["decoded"].as_array().unwrap();
    assert_eq!(decoded.len(), frames.len());
    for ((f, expect), d) in frames.iter().zip(decoded) {
        let sig = &d["signals"];
        assert_eq!(d["crc_ok"], true, "{f}: {d}");
        match expect {
            Expect::Setpoint {
                l,
                r,
                mode,
                counter,
            } => {
                assert_eq!(d["name"], "Setpoint");
                assert!(
                    (num(sig, "left_velocity") - l).abs() <= 0.001 + 1e-9,
                    "{f}: {sig}"
                );
                assert!(
                    (num(sig, "right_velocity") - r).abs() <= 0.001 + 1e-9,
                    "{f}: {sig}"
                );
                assert_eq!(num(sig, "mode"), f64::from(*mode));
                assert_eq!(num(sig, "reserved"), 0.0);
                assert_eq!(num(sig, "counter"), f64::from(*counter));
            }
            Expect::Encoder {
                counts,
                vel,
                counter,
            } => {
                assert!(d["name"].as_str().unwrap().starts_with("Encoder"));
                assert_eq!(num(sig, "position"), *counts as f64, "{f}: {sig}");
                assert!(
                    (num(sig, "velocity") - vel).abs() <= 0.001 + 1e-9,
                    "{f}: {sig}"
                );
                assert_eq!(num(sig, "counter"), f64::from(*counter));
            }
            Expect::Status { s } => {
                assert!(d["name"].as_str().unwrap().starts_with("Status"));
                assert_eq!(num(sig, "state"), f64::from(s.state.code()));
                let flags = [
                    ("err_overcurrent", pt::status_flags::OVERCURRENT),
                    ("err_overvoltage", pt::status_flags::OVERVOLTAGE),
                    ("err_undervoltage", pt::status_flags::UNDERVOLTAGE),
                    ("err_overtemperature", pt::status_flags::OVERTEMPERATURE),
                    ("err_encoder_fault", pt::status_flags::ENCODER_FAULT),
                    ("err_setpoint_timeout", pt::status_flags::SETPOINT_TIMEOUT),
                    ("err_setpoint_rejected", pt::status_flags::SETPOINT_REJECTED),
                    ("err_stall", pt::status_flags::STALL),
                    ("err_estop_input", pt::status_flags::ESTOP_INPUT),
                    ("err_internal", pt::status_flags::INTERNAL),
                ];
                for (name, bit) in flags {
                    let set = s.errors & u32::from(bit) != 0;
                    assert_eq!(num(sig, name), f64::from(u8::from(set)), "{name} in {f}");
                }
                assert_eq!(num(sig, "err_reserved"), 0.0);
                match s.supply_v {
                    Some(v) => {
                        assert!((num(sig, "supply_voltage") - f64::from(v)).abs() <= 0.1 + 1e-6)
                    }
                    None => assert_eq!(num(sig, "supply_voltage"), 255.0 * 0.2),
                }
                match s.temperature_c {
                    Some(t) => {
                        assert!((num(sig, "temperature") - f64::from(t)).abs() <= 0.5 + 1e-6)
                    }
                    None => assert_eq!(num(sig, "temperature"), 255.0 - 40.0),
                }
                assert_eq!(num(sig, "counter"), f64::from(s.counter.unwrap()));
                assert_eq!(
                    num(sig, "last_setpoint_counter"),
                    f64::from(s.last_setpoint_counter.unwrap())
                );
            }
            Expect::Ir { raw, counter } => {
                let name = d["name"].as_str().unwrap();
                let k: usize = name.trim_start_matches("Ir").parse().unwrap();
                assert_eq!(f.std_id(), Some(0x120 + k as u16));
                for (s, r) in raw.iter().enumerate() {
                    assert_eq!(num(sig, &format!("ir_{}", 4 * k + s)), f64::from(*r), "{f}");
                }
                assert_eq!(num(sig, "counter"), f64::from(*counter));
            }
        }
    }
}

/// config/odrive.dbc, the `odrive` profile's frames through
/// cantools: every identifier the two codecs use is in it, and every signal
/// decodes to what the frame was built from.
#[test]
fn odrive_dbc_decodes_the_odrive_profile() {
    let cfg = CanConfig {
        profile: ProfileKind::Odrive,
        ..CanConfig::default()
    };
    let mut host = CanProfile::from_config(&cfg).unwrap();
    let dev = DeviceCodec::from_config(&cfg).unwrap();
    let mut rng = Lcg(0x0d21);
    let mut frames = Vec::new();
    // (frame, expected signals)
    let mut expect: Vec<Vec<(&str, f64)>> = Vec::new();
    for _ in 0..20 {
        let (l, r) = (rng.range(-40.0, 40.0), rng.range(-40.0, 40.0));
        for (k, f) in host
            .encode_setpoint(l, r, WireMode::Velocity)
            .unwrap()
            .as_slice()
            .iter()
            .enumerate()
        {
            let wheel = [l, r][k];
            frames.push(*f);
            expect.push(vec![("Input_Vel", wheel / TAU), ("Input_Torque_FF", 0.0)]);
        }
    }
    for t in [
        Transition::Arm,
        Transition::RetryArm,
        Transition::Disarm,
        Transition::ClearErrors,
    ] {
        for f in host.encode_transition(t).as_slice() {
            let (_, cmd) = od::split_id(f.std_id().unwrap());
            let d =
                |at: usize| f64::from(u32::from_le_bytes(f.data[at..at + 4].try_into().unwrap()));
            frames.push(*f);
            expect.push(match cmd {
                od::CMD_SET_AXIS_STATE => vec![("Axis_Requested_State", d(0))],
                od::CMD_SET_CONTROLLER_MODE => vec![("Control_Mode", 2.0), ("Input_Mode", 1.0)],
                od::CMD_CLEAR_ERRORS => vec![("Identify", 0.0)],
                other => panic!("unexpected command {other:#x}"),
            });
        }
    }
    for f in host
        .encode_setpoint(0.0, 0.0, WireMode::Estop)
        .unwrap()
        .as_slice()
    {
        frames.push(*f);
        expect.push(vec![]);
    }
    for i in 0..20 {
        let side = WheelSide::BOTH[i % 2];
        let (pos, vel) = (rng.range(-500.0, 500.0), rng.range(-40.0, 40.0));
        frames.push(dev.encode_encoder(side, pos, vel, 0).unwrap());
        expect.push(vec![
            ("Pos_Estimate", pos / TAU),
            ("Vel_Estimate", vel / TAU),
        ]);
        let m = od::HeartbeatMsg {
            axis_error: (rng.next() & 0xFFFF_FFFF) as u32,
            axis_state: rng.byte(),
            extra: [0; 3],
        };
        frames.push(dev.encode_heartbeat(side, &m).unwrap());
        expect.push(vec![
            ("Axis_Error", f64::from(m.axis_error)),
            ("Axis_State", f64::from(m.axis_state)),
        ]);
    }
    frames.push(
        dev.encode_ir(0, &[WireIrReading::Distance { mm: 250 }; 4], 7)
            .unwrap(),
    );
    expect.push(vec![("ir_0", 250.0), ("counter", 7.0)]);
    let reply = cantools("odrive.dbc", &frames);

    let ours = codec_ids(&cfg);
    let mut in_dbc: Vec<u64> = reply["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["id"].as_u64().unwrap())
        .collect();
    in_dbc.sort_unstable();
    assert_eq!(
        in_dbc, ours,
        "the DBC lists exactly the profile's identifiers"
    );

    let decoded = reply["decoded"].as_array().unwrap();
    assert_eq!(decoded.len(), frames.len());
    for ((f, want), d) in frames.iter().zip(&expect).zip(decoded) {
        let sig = &d["signals"];
        for (name, v) in want {
            let got = num(sig, name);
            // f32 on the wire: relative precision 2^-24.
            assert!(
                (got - v).abs() <= 1e-6 * v.abs().max(1.0),
                "{f}: {name} {got} != {v}"
            );
        }
    }
    // The 8-byte Set_Axis_State that ODrive's own DBC declares decodes too.
    let long = Frame::standard(
        od::can_id(1, od::CMD_SET_AXIS_STATE),
        &[8, 0, 0, 0, 0, 0, 0, 0],
    )
    .unwrap();
    let reply = cantools("odrive.dbc", &[long]);
    assert_eq!(
        num(&reply["decoded"][0]["signals"], "Axis_Requested_State"),
        8.0
    );
}
