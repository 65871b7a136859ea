//! Behaviour of the reference-model controller: equilibrium,
//! signs, limits, malformed input, stop ramp, emergency stop, fading.

use phonotaxis::controller::limits;
use phonotaxis::controller::model::{self, ModelState};
use phonotaxis::controller::{
    Controller, ControllerConfig, ControllerMode, Fault, Inputs, IrMeasurement, MAX_IR_SENSORS,
    Output, RobotConfig, SoundInput,
};

const DT: f64 = 0.005;

fn armed(cfg: ControllerConfig) -> Controller {
    let mut c = Controller::new(&RobotConfig::default(), &cfg).expect("valid config");
    c.arm();
    c
}

fn sound(bearing: f64, distance: f64) -> Inputs {
    Inputs {
        sound: SoundInput::fresh(bearing, Some(distance)),
        ..Inputs::clear()
    }
}

fn run(c: &mut Controller, i: &Inputs, seconds: f64) -> Output {
    let mut o = c.step(i, DT);
    for _ in 1..(seconds / DT).round() as usize {
        o = c.step(i, DT);
    }
    o
}

/// Sensor indices of the default robot: 0, 1 left; 2, 3 right.
const RIGHT_FRONT: usize = 2;
const LEFT_FRONT: usize = 0;

#[test]
fn equilibrium_decays_to_rest_at_the_models_time_constant() {
    let mut c = armed(ControllerConfig::default());
    run(&mut c, &sound(0.3, 1.5), 3.0);
    let s = c.state();
    assert!(s.v_mps > 0.1 && s.yaw_rate_radps > 0.05, "{s:?}");
    // ψ = 0, r_d = r_s, no obstacle: eqs. 9–10 reduce to pure damping.
    let rest = sound(0.0, 0.5);
    run(&mut c, &rest, 2.0);
    let v1 = c.state().v_mps;
    run(&mut c, &rest, 1.0);
    let v2 = c.state().v_mps;
    // v decays as e^{−C_v t / M} once the limits no longer act.
    let expect = (-5.0f64 / 9.6).exp();
    assert!((v2 / v1 - expect).abs() < 1e-3, "{} vs {expect}", v2 / v1);
    let o = run(&mut c, &rest, 20.0);
    assert!(
        o.v_mps.abs() < 1e-4 && o.yaw_rate_radps.abs() < 1e-4,
        "{o:?}"
    );
    assert!(o.wheel_left_radps.abs() < 1e-2 && o.wheel_right_radps.abs() < 1e-2);
}

#[test]
fn source_on_the_left_turns_left_on_the_right_turns_right() {
    for (bearing, sign) in [(0.4, 1.0), (-0.4, -1.0), (1.4, 1.0), (-2.5, -1.0)] {
        let mut c = armed(ControllerConfig::default());
        let o = run(&mut c, &sound(bearing, 2.0), 1.0);
        assert!(o.yaw_rate_radps * sign > 0.0, "{bearing}: {o:?}");
        assert!(
            (o.wheel_right_radps - o.wheel_left_radps) * sign > 0.0,
            "{bearing}"
        );
        assert!(o.drive.yaw_torque_nm * sign > 0.0);
    }
}

fn with_obstacle(mut i: Inputs, index: usize, d: f64) -> Inputs {
    i.ir[index] = IrMeasurement::at(d);
    i
}

#[test]
fn obstacle_on_the_right_turns_left_and_brakes() {
    for (index, sign) in [(RIGHT_FRONT, 1.0), (3, 1.0), (LEFT_FRONT, -1.0), (1, -1.0)] {
        // Driving straight at a source ahead, then an obstacle appears.
        let mut free = armed(ControllerConfig::default());
        let mut blocked = free.clone();
        let ahead = sound(0.0, 1.5);
        run(&mut free, &ahead, 4.0);
        run(&mut blocked, &ahead, 4.0);
        let f = run(&mut free, &ahead, 0.5);
        let b = run(&mut blocked, &with_obstacle(ahead, index, 0.15), 0.5);
        assert!(b.yaw_rate_radps * sign > 0.01, "sensor {index}: {b:?}");
        assert!(
            b.v_mps < f.v_mps - 0.01,
            "sensor {index} brakes: {} vs {}",
            b.v_mps,
            f.v_mps
        );
        assert!(b.drive.force_n < f.drive.force_n);
    }
}

#[test]
fn readings_beyond_range_contribute_nothing_below_range_count_as_minimum() {
    let ahead = sound(0.0, 1.5);
    let mut a = armed(ControllerConfig::default());
    let mut b = a.clone();
    let oa = a.step(&ahead, DT);
    let ob = b.step(&with_obstacle(ahead, RIGHT_FRONT, 0.81), DT);
    assert_eq!(oa, ob, "beyond 80 cm: nothing seen");
    let mut c = armed(ControllerConfig::default());
    let mut d = c.clone();
    let oc = c.step(&with_obstacle(ahead, RIGHT_FRONT, 0.01), DT);
    let od = d.step(&with_obstacle(ahead, RIGHT_FRONT, 0.04), DT);
    assert_eq!(oc, od, "below 4 cm counts as 4 cm");
    let mut e = armed(ControllerConfig::default());
    let oe = e.step(&with_obstacle(ahead, RIGHT_FRONT, 0.3), DT);
    assert!(od.drive.yaw_torque_nm > oe.drive.yaw_torque_nm);
}

#[test]
fn speed_limit_keeps_the_curvature_of_each_step() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    let params = *c.params();
    let far_left = sound(0.6, 30.0);
    let mut saturated_steps = 0;
    let mut prev = c.state();
    for _ in 0..4000 {
        let o = c.step(&far_left, DT);
        assert!(o.wheel_left_radps.abs() <= cfg.wheel_speed_max_radps + 1e-9);
        assert!(o.wheel_right_radps.abs() <= cfg.wheel_speed_max_radps + 1e-9);
        // What the model asked for this step, before the limits.
        let target = model::integrate(&params, prev, o.drive, DT);
        let (tl, tr) = model::wheels_from_body(&params, target);
        let at_max = tl.abs().max(tr.abs()) > cfg.wheel_speed_max_radps;
        let (pl, pr) = model::wheels_from_body(&params, prev);
        let step_change = (o.wheel_left_radps - pl)
            .abs()
            .max((o.wheel_right_radps - pr).abs());
        if at_max && step_change < cfg.wheel_accel_max_radps2 * DT * 0.999 {
            saturated_steps += 1;
            // Same wheel ratio, hence the same curvature φ̇/v.
            let k_out = o.yaw_rate_radps / o.v_mps;
            let k_target = target.yaw_rate_radps / target.v_mps;
            assert!(
                (k_out - k_target).abs() < 1e-9 * k_target.abs().max(1.0),
                "{k_out} {k_target}"
            );
            assert!(o.limited);
        }
        prev = ModelState {
            v_mps: o.v_mps,
            yaw_rate_radps: o.yaw_rate_radps,
        };
    }
    assert!(
        saturated_steps > 1000,
        "the speed limit must be exercised: {saturated_steps}"
    );
}

#[test]
fn acceleration_limit_bounds_every_step_and_keeps_the_ratio_of_the_change() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    let params = *c.params();
    let mut prev = ModelState::default();
    let mut limited = 0;
    for k in 0..2000 {
        // Abrupt input changes.
        let i = if (k / 300) % 2 == 0 {
            sound(1.2, 8.0)
        } else {
            sound(-1.2, 0.1)
        };
        let o = c.step(&i, DT);
        let (pl, pr) = model::wheels_from_body(&params, prev);
        let (dl, dr) = (o.wheel_left_radps - pl, o.wheel_right_radps - pr);
        let max_step = cfg.wheel_accel_max_radps2 * DT;
        assert!(
            dl.abs() <= max_step + 1e-9 && dr.abs() <= max_step + 1e-9,
            "{k}: {dl} {dr}"
        );
        // What the model (after the reverse and speed limits) asked for.
        let mut target = model::integrate(&params, prev, o.drive, DT);
        target.v_mps = target.v_mps.max(-params.ctl.reverse_speed_max_mps);
        let (tl, tr) = model::wheels_from_body(&params, target);
        let (t, _) = limits::limit_speed(
            limits::Wheels {
                left_radps: tl,
                right_radps: tr,
            },
            cfg.wheel_speed_max_radps,
        );
        let (wl, wr) = (t.left_radps - pl, t.right_radps - pr);
        if dl.abs().max(dr.abs()) > max_step - 1e-9 {
            limited += 1;
            // The change is the wanted change scaled: dl : dr = wl : wr.
            assert!(
                (dl * wr - dr * wl).abs() < 1e-9 * (wl.abs() + wr.abs()),
                "{k}"
            );
            assert!(dl * wl >= 0.0 && dr * wr >= 0.0);
        }
        prev = ModelState {
            v_mps: o.v_mps,
            yaw_rate_radps: o.yaw_rate_radps,
        };
    }
    assert!(
        limited > 50,
        "the acceleration limit must be exercised: {limited}"
    );
}

#[test]
fn reverse_speed_is_limited() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    // Much closer than r_s: eq. 10 asks to back off.
    let o = run(&mut c, &sound(0.0, 0.0), 10.0);
    assert!(o.v_mps < 0.0);
    assert!(o.v_mps >= -cfg.reverse_speed_max_mps - 1e-12, "{}", o.v_mps);
}

#[test]
fn malformed_input_gives_zero_output_and_a_fault() {
    let base = with_obstacle(sound(0.3, 2.0), 1, 0.3);
    let mut cases: Vec<(Inputs, f64, Fault)> = Vec::new();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut i = base;
        i.sound.bearing_rad = bad;
        cases.push((i, DT, Fault::SoundMalformed));
        let mut i = base;
        i.sound.distance_m = Some(bad);
        cases.push((i, DT, Fault::SoundMalformed));
        let mut i = base;
        i.sound.age_s = bad;
        cases.push((i, DT, Fault::SoundMalformed));
        let mut i = base;
        i.ir[3] = IrMeasurement::at(bad);
        cases.push((i, DT, Fault::IrMalformed { index: 3 }));
        cases.push((base, bad, Fault::BadDt));
    }
    let mut i = base;
    i.sound.distance_m = Some(-0.5);
    cases.push((i, DT, Fault::SoundMalformed));
    let mut i = base;
    i.ir[0] = IrMeasurement::at(-0.1);
    cases.push((i, DT, Fault::IrMalformed { index: 0 }));
    for (k, (inputs, dt, fault)) in cases.into_iter().enumerate() {
        let mut c = armed(ControllerConfig::default());
        run(&mut c, &base, 2.0);
        assert!(c.state().v_mps > 0.05);
        let o = c.step(&inputs, dt);
        assert_eq!(o.fault, Some(fault), "case {k}");
        assert_eq!(
            (o.wheel_left_radps, o.wheel_right_radps),
            (0.0, 0.0),
            "case {k}"
        );
        assert_eq!((o.v_mps, o.yaw_rate_radps), (0.0, 0.0), "case {k}");
        assert_eq!(o.mode, ControllerMode::Faulted);
        // Latched: good input does not move the robot until re-armed.
        assert_eq!(c.step(&base, DT).wheel_left_radps, 0.0);
    }
}

#[test]
fn fields_of_invalid_inputs_are_not_read() {
    let mut i = sound(0.0, 2.0);
    i.sound.valid = false;
    i.sound.bearing_rad = f64::NAN;
    i.sound.distance_m = Some(f64::NAN);
    i.ir[1] = IrMeasurement {
        distance_m: f64::NAN,
        valid: false,
    };
    i.ir[MAX_IR_SENSORS - 1] = IrMeasurement::at(f64::NAN); // not a configured sensor
    let mut c = armed(ControllerConfig::default());
    let o = c.step(&i, DT);
    assert_eq!(o.fault, None);
    assert_eq!(o.ir_invalid_mask, 0b10);
}

#[test]
fn commanded_stop_ramps_down_within_the_acceleration_limit_along_the_arc() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    let i = sound(0.5, 5.0);
    let mut o = run(&mut c, &i, 5.0);
    let ratio = o.wheel_left_radps / o.wheel_right_radps;
    let start = o.wheel_left_radps.abs().max(o.wheel_right_radps.abs());
    assert!(start > 5.0);
    c.command_stop();
    let mut steps = 0;
    loop {
        let n = c.step(&i, DT);
        let dl = (n.wheel_left_radps - o.wheel_left_radps).abs();
        let dr = (n.wheel_right_radps - o.wheel_right_radps).abs();
        assert!(dl.max(dr) <= cfg.stop_decel_radps2 * DT + 1e-9);
        assert!(dl.max(dr) <= cfg.wheel_accel_max_radps2 * DT + 1e-9);
        if n.wheel_right_radps != 0.0 {
            assert!(
                (n.wheel_left_radps / n.wheel_right_radps - ratio).abs() < 1e-9,
                "same arc"
            );
            assert_eq!(n.mode, ControllerMode::Stopping);
        }
        o = n;
        steps += 1;
        if o.mode == ControllerMode::Disarmed {
            break;
        }
        assert!(steps < 10_000);
    }
    assert_eq!((o.wheel_left_radps, o.wheel_right_radps), (0.0, 0.0));
    let expect = (start / cfg.stop_decel_radps2 / DT).ceil() as i64;
    assert!(
        (i64::from(steps) - expect).abs() <= 1,
        "{steps} vs {expect}"
    );
    // Stays stopped.
    assert_eq!(c.step(&i, DT).wheel_left_radps, 0.0);
}

#[test]
fn arming_during_the_stop_ramp_resumes_without_a_jump() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    let i = sound(0.2, 5.0);
    let o = run(&mut c, &i, 5.0);
    c.command_stop();
    let s = run(&mut c, &i, 0.2);
    c.arm();
    let r = c.step(&i, DT);
    assert_eq!(r.mode, ControllerMode::Running);
    assert!(
        (r.wheel_left_radps - s.wheel_left_radps).abs() <= cfg.wheel_accel_max_radps2 * DT + 1e-9
    );
    assert!(s.wheel_left_radps < o.wheel_left_radps);
}

#[test]
fn emergency_stop_is_immediate() {
    let mut c = armed(ControllerConfig::default());
    let i = sound(0.5, 5.0);
    let o = run(&mut c, &i, 5.0);
    assert!(o.wheel_left_radps.abs() > 5.0);
    c.estop();
    assert_eq!(c.mode(), ControllerMode::Disarmed);
    assert_eq!(c.state(), ModelState::default());
    let o = c.step(&i, DT);
    assert_eq!(
        (o.wheel_left_radps, o.wheel_right_radps, o.fault),
        (0.0, 0.0, None)
    );
    // Re-arming starts from rest.
    c.arm();
    let o = c.step(&i, DT);
    assert!(o.wheel_left_radps.abs() <= 15.0 * DT + 1e-12);
}

#[test]
fn lost_or_stale_sound_fades_out_and_the_robot_comes_to_rest_with_avoidance_active() {
    for lost in [
        SoundInput::none(),
        SoundInput {
            age_s: 0.8, // older than sound_max_age_s = 0.5
            ..SoundInput::fresh(0.3, Some(3.0))
        },
    ] {
        let mut c = armed(ControllerConfig::default());
        run(&mut c, &sound(0.3, 3.0), 4.0);
        let mut i = Inputs {
            sound: lost,
            ..Inputs::clear()
        };
        let mut prev_w = 1.0;
        for k in 1..=200 {
            let o = c.step(&i, DT);
            // Linear fade over sound_fade_s = 1 s.
            assert!(
                (o.bearing_weight - (1.0 - f64::from(k) * DT)).abs() < 1e-9,
                "{k}"
            );
            assert!(o.bearing_weight < prev_w);
            prev_w = o.bearing_weight;
        }
        run(&mut c, &i, 1.0);
        // Weights at 0: an obstacle still steers.
        i.ir[RIGHT_FRONT] = IrMeasurement::at(0.2);
        let o = c.step(&i, DT);
        assert_eq!((o.bearing_weight, o.range_weight), (0.0, 0.0));
        assert!(o.drive.yaw_torque_nm > 0.0 && o.drive.force_n < 0.0);
        // Without the obstacle the robot comes to rest.
        i.ir[RIGHT_FRONT] = IrMeasurement::clear();
        let o = run(&mut c, &i, 30.0);
        assert!(
            o.v_mps.abs() < 1e-3 && o.yaw_rate_radps.abs() < 1e-3,
            "{o:?}"
        );
    }
}

#[test]
fn no_jump_when_the_sound_returns() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    run(&mut c, &sound(0.0, 3.0), 3.0);
    run(&mut c, &Inputs::clear(), 3.0); // sound lost, faded out
    // It returns from a very different direction.
    let back = sound(1.2, 3.0);
    let mut prev = c.step(&Inputs::clear(), DT);
    let mut max_dtau = 0.0f64;
    for _ in 0..400 {
        let o = c.step(&back, DT);
        max_dtau = max_dtau.max((o.drive.yaw_torque_nm - prev.drive.yaw_torque_nm).abs());
        assert!(
            (o.wheel_left_radps - prev.wheel_left_radps).abs()
                <= cfg.wheel_accel_max_radps2 * DT + 1e-9
        );
        prev = o;
    }
    // The turning term enters at the fade rate: k_φ ψ per fade time.
    let ramp = cfg.k_phi * 1.2 * DT / cfg.sound_fade_s;
    assert!(max_dtau <= ramp * 1.0001, "{max_dtau} vs {ramp}");
    assert!(prev.bearing_weight == 1.0 && prev.yaw_rate_radps > 0.0);
}

#[test]
fn invalid_infrared_is_held_briefly_then_ignored() {
    let mut c = armed(ControllerConfig::default());
    let base = sound(0.0, 2.0);
    run(&mut c, &base, 2.0);
    let seen = c.step(&with_obstacle(base, RIGHT_FRONT, 0.2), DT);
    let mut i = base;
    i.ir[RIGHT_FRONT] = IrMeasurement::missing();
    let held = c.step(&i, DT);
    assert_eq!(held.ir_invalid_mask, 1 << RIGHT_FRONT);
    assert!((held.drive.yaw_torque_nm - seen.drive.yaw_torque_nm).abs() < 1e-12);
    let after = run(&mut c, &i, 0.2); // > ir_hold_s = 0.1
    assert!(after.drive.yaw_torque_nm.abs() < 1e-9);
}

#[test]
fn lowering_the_speed_limit_at_runtime_decelerates_within_the_acceleration_limit() {
    let cfg = ControllerConfig::default();
    let mut c = armed(cfg);
    let i = sound(0.0, 10.0);
    let mut o = run(&mut c, &i, 6.0);
    assert!((o.wheel_left_radps - 15.0).abs() < 1e-6);
    let slow = ControllerConfig {
        wheel_speed_max_radps: 5.0,
        ..cfg
    };
    c.reconfigure(&RobotConfig::default(), &slow).unwrap();
    for _ in 0..400 {
        let n = c.step(&i, DT);
        assert!(n.wheel_left_radps <= o.wheel_left_radps + 1e-12);
        assert!(o.wheel_left_radps - n.wheel_left_radps <= cfg.wheel_accel_max_radps2 * DT + 1e-9);
        o = n;
    }
    assert!((o.wheel_left_radps - 5.0).abs() < 1e-9);
}
