//! Whatever the input, a step never returns a non-finite number, never
//! exceeds the limits, and faults exactly on malformed input.

use phonotaxis::controller::{
    Controller, ControllerConfig, Inputs, IrMeasurement, MAX_IR_SENSORS, RobotConfig, SoundInput,
};
use proptest::prelude::*;

fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0..5.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => Just(0.0),
        1 => -1e6..1e6f64,
    ]
}

fn reading() -> impl Strategy<Value = IrMeasurement> {
    (any_number(), any::<bool>())
        .prop_map(|(distance_m, valid)| IrMeasurement { distance_m, valid })
}

fn inputs() -> impl Strategy<Value = Inputs> {
    (
        any_number(),
        proptest::option::of(any_number()),
        any::<bool>(),
        any_number(),
        proptest::array::uniform4(reading()),
    )
        .prop_map(|(bearing_rad, distance_m, valid, age_s, ir4)| {
            let mut ir = [IrMeasurement::clear(); MAX_IR_SENSORS];
            ir[..4].copy_from_slice(&ir4);
            Inputs {
                sound: SoundInput {
                    bearing_rad,
                    distance_m,
                    valid,
                    age_s,
                },
                ir,
            }
        })
}

fn malformed(i: &Inputs, dt: f64) -> bool {
    let bad = |x: f64| !x.is_finite();
    let s = &i.sound;
    !(dt.is_finite() && dt > 0.0 && dt <= 0.25)
        || bad(s.age_s)
        || (s.valid && (bad(s.bearing_rad) || s.distance_m.is_some_and(|d| bad(d) || d < 0.0)))
        || i.ir[..4]
            .iter()
            .any(|r| r.valid && (bad(r.distance_m) || r.distance_m < 0.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn outputs_are_finite_limited_and_fault_exactly_on_bad_input(
        seq in proptest::collection::vec((inputs(), prop_oneof![8 => 0.001..0.05f64, 1 => any_number()]), 1..60)
    ) {
        let cfg = ControllerConfig::default();
        let mut c = Controller::new(&RobotConfig::default(), &cfg).unwrap();
        c.arm();
        let mut prev = (0.0, 0.0);
        for (i, dt) in &seq {
            let o = c.step(i, *dt);
            for x in [o.wheel_left_radps, o.wheel_right_radps, o.v_mps, o.yaw_rate_radps,
                      o.drive.yaw_torque_nm, o.drive.force_n] {
                prop_assert!(x.is_finite(), "{o:?}");
            }
            prop_assert!(o.wheel_left_radps.abs() <= cfg.wheel_speed_max_radps + 1e-9);
            prop_assert!(o.wheel_right_radps.abs() <= cfg.wheel_speed_max_radps + 1e-9);
            if malformed(i, *dt) {
                prop_assert!(o.fault.is_some());
                prop_assert_eq!((o.wheel_left_radps, o.wheel_right_radps), (0.0, 0.0));
                c.arm();
                prev = (0.0, 0.0);
            } else {
                prop_assert!(o.fault.is_none(), "{o:?} for {i:?}");
                let step = cfg.wheel_accel_max_radps2 * dt + 1e-9;
                prop_assert!((o.wheel_left_radps - prev.0).abs() <= step);
                prop_assert!((o.wheel_right_radps - prev.1).abs() <= step);
                prev = (o.wheel_left_radps, o.wheel_right_radps);
            }
        }
    }
}

#[test]
fn extreme_finite_inputs_held_for_long_stay_finite_and_limited() {
    for (bearing, distance) in [(f64::MAX, f64::MAX), (-f64::MAX, 1e300), (1e17, 0.0)] {
        let mut c = Controller::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap();
        c.arm();
        let mut i = Inputs {
            sound: SoundInput::fresh(bearing, Some(distance)),
            ..Inputs::clear()
        };
        i.ir[2] = IrMeasurement::at(f64::MAX);
        for _ in 0..2000 {
            let o = c.step(&i, 0.01);
            assert_eq!(o.fault, None, "{o:?}");
            assert!(o.drive.force_n.is_finite() && o.drive.yaw_torque_nm.is_finite());
            assert!(o.wheel_left_radps.abs() <= 15.0 + 1e-9);
            assert!(o.wheel_right_radps.abs() <= 15.0 + 1e-9);
        }
    }
}
