use super::*;

fn plant() -> Plant {
    Plant::new(PlantParams::default(), Pose::default()).unwrap()
}

fn run(p: &mut Plant, cmd: [f64; 2], seconds: f64) {
    let n = (seconds / p.step_s()).round() as usize;
    for _ in 0..n {
        p.step(cmd);
    }
}

#[test]
fn equal_wheel_speeds_drive_straight() {
    let mut p = plant();
    run(&mut p, [5.0, 5.0], 3.0);
    let s = p.state();
    assert!(s.pose.y_m.abs() < 1e-12, "{}", s.pose.y_m);
    assert!(s.pose.heading_rad.abs() < 1e-12);
    // 5 rad/s · 0.03 m = 0.15 m/s once settled.
    assert!((s.v_mps - 0.15).abs() < 1e-4, "{}", s.v_mps);
    assert!(s.pose.x_m > 0.4 && s.pose.x_m < 0.45, "{}", s.pose.x_m);
    // The wheels turned by the distance over the radius.
    for a in s.wheel_angle_rad {
        assert!((a - s.pose.x_m / 0.03).abs() < 1e-9);
    }
    // Backwards too.
    let mut p = plant();
    run(&mut p, [-5.0, -5.0], 1.0);
    assert!(p.state().pose.x_m < 0.0);
    assert!(p.state().pose.y_m.abs() < 1e-12);
}

#[test]
fn turning_directions_follow_rep103() {
    // Right wheel faster: turn left, heading grows, y grows.
    let mut p = plant();
    run(&mut p, [4.0, 6.0], 2.0);
    let s = p.state();
    assert!(s.yaw_rate_radps > 0.0);
    assert!(s.pose.heading_rad > 0.0);
    assert!(s.pose.y_m > 0.0);
    // Expected yaw rate R(θ̇r − θ̇l)/(2L) = 0.03·2/0.5 = 0.12 rad/s.
    assert!(
        (s.yaw_rate_radps - 0.12).abs() < 1e-3,
        "{}",
        s.yaw_rate_radps
    );
    // Left faster: turn right.
    let mut p = plant();
    run(&mut p, [6.0, 4.0], 2.0);
    let s = p.state();
    assert!(s.yaw_rate_radps < 0.0 && s.pose.heading_rad < 0.0 && s.pose.y_m < 0.0);
    // Spin on the spot: the axle midpoint stays put.
    let mut p = plant();
    run(&mut p, [-3.0, 3.0], 2.0);
    let s = p.state();
    assert!(s.pose.x_m.abs() < 1e-12 && s.pose.y_m.abs() < 1e-12);
    assert!(
        (s.yaw_rate_radps - 0.36).abs() < 2e-3,
        "{}",
        s.yaw_rate_radps
    );
}

/// The documented step response (see `PiGains::default`): a step from
/// rest comes within 5 % in under 0.1 s, overshoots under 10 %, stays within
/// 2 % from 0.25 s on, and is within 0.5 % at 1 s; for straight, one-wheel,
/// spinning and fast steps.
#[test]
fn pi_tracks_a_step_within_documented_time() {
    for (cmd, wheel) in [
        ([5.0, 5.0], 0),
        ([0.0, 10.0], 1),
        ([-8.0, 8.0], 0),
        ([15.0, 15.0], 1),
    ] {
        let mut p = plant();
        let target: f64 = cmd[wheel];
        let mut t_in = None;
        let mut peak: f64 = 0.0;
        for k in 1..=1000 {
            p.step(cmd);
            let w = p.state().wheel_speed_radps[wheel];
            let e = ((w - target) / target).abs();
            peak = peak.max(w / target);
            if t_in.is_none() && e < 0.05 {
                t_in = Some(f64::from(k) * 1e-3);
            }
            if k >= 250 {
                assert!(e < 0.02, "{cmd:?}: {e} at {k} ms");
            }
        }
        let t_in = t_in.expect("reached 5 %");
        assert!(t_in < 0.1, "{cmd:?}: {t_in} s");
        assert!(peak < 1.10, "{cmd:?}: overshoot {peak}");
        let w = p.state().wheel_speed_radps[wheel];
        assert!(((w - target) / target).abs() < 0.005, "{cmd:?}: {w}");
    }
}

#[test]
fn nonholonomic_no_lateral_velocity() {
    let mut p = plant();
    let mut prev = p.state();
    for k in 0..3000 {
        // A wandering command.
        let t = f64::from(k) * 1e-3;
        p.step([4.0 + 3.0 * (2.0 * t).sin(), 4.0 - 3.0 * (1.3 * t).cos()]);
        let s = p.state();
        let dx = s.pose.x_m - prev.pose.x_m;
        let dy = s.pose.y_m - prev.pose.y_m;
        let mid = 0.5 * (s.heading_unwrapped_rad + prev.heading_unwrapped_rad);
        let lateral = (-dx * mid.sin() + dy * mid.cos()) / 1e-3;
        assert!(lateral.abs() < 1e-6, "step {k}: {lateral}");
        prev = s;
    }
    assert!(prev.pose.position().norm() > 0.1);
}

#[test]
fn current_limit_holds_and_acceleration_is_bounded() {
    let mut p = plant();
    for _ in 0..200 {
        p.step([20.0, 20.0]);
        let s = p.state();
        for i in s.motor_current_a {
            assert!(i.abs() <= 2.0 + 1e-12);
        }
        for v in s.motor_voltage_v {
            assert!(v.abs() <= 24.0 + 1e-9);
        }
    }
    // At the 2 A limit: a ≤ 2·(2·0.758/0.03)/M_eff, well under 10 m/s².
    let s = p.state();
    assert!(s.v_mps < 0.2 * 10.0);
    // Huge commands are clamped to the maximum wheel speed.
    run(&mut p, [1e9, 1e9], 3.0);
    let s = p.state();
    assert_eq!(s.wheel_command_radps, [20.0, 20.0]);
    assert!(
        (s.wheel_speed_radps[0] - 20.0).abs() < 0.2,
        "{:?}",
        s.wheel_speed_radps
    );
}

#[test]
fn velocity_controller_rejects_a_disturbance_force() {
    let mut p = plant();
    // 10 N pushing against the direction of travel (the robot heads +x).
    p.set_disturbance(Disturbance {
        force_n: [-10.0, 0.0],
        torque_nm: 0.0,
    });
    run(&mut p, [5.0, 5.0], 2.0);
    let s = p.state();
    assert!((s.v_mps - 0.15).abs() < 1e-3, "{}", s.v_mps);
    // It costs current: 10 N / 2 wheels · 0.03 m / 0.758 N m/A ≈ 0.2 A more.
    let mut q = plant();
    run(&mut q, [5.0, 5.0], 2.0);
    let extra = s.motor_current_a[0] - q.state().motor_current_a[0];
    assert!((extra - 0.198).abs() < 0.02, "{extra}");
    // A yaw torque is rejected too: heading stays near zero.
    let mut p = plant();
    p.set_disturbance(Disturbance {
        force_n: [0.0, 0.0],
        torque_nm: 2.0,
    });
    run(&mut p, [5.0, 5.0], 2.0);
    assert!(p.state().pose.heading_rad.abs() < 0.02);
    // A lateral force does nothing: the wheels take it.
    let mut p = plant();
    p.set_disturbance(Disturbance {
        force_n: [0.0, 50.0],
        torque_nm: 0.0,
    });
    run(&mut p, [5.0, 5.0], 1.0);
    assert!(p.state().pose.y_m.abs() < 1e-12);
}

#[test]
fn wheel_radius_error_curves_equal_commands() {
    // Left wheel 2 % larger: it covers more ground, so the robot turns right.
    let params = PlantParams {
        model_error: ModelError {
            wheel_radius_scale: [1.02, 1.0],
            ..ModelError::default()
        },
        ..PlantParams::default()
    };
    let mut p = Plant::new(params, Pose::default()).unwrap();
    run(&mut p, [5.0, 5.0], 3.0);
    let s = p.state();
    assert!(s.pose.heading_rad < 0.0 && s.pose.y_m < 0.0);
    // Yaw rate (R_r − R_l)·θ̇ / (2L) = −0.0006·5/0.5 = −0.006 rad/s.
    assert!(
        (s.yaw_rate_radps + 0.006).abs() < 1e-4,
        "{}",
        s.yaw_rate_radps
    );
}

#[test]
fn heavier_robot_is_slower_to_accelerate_but_tracks() {
    let heavy = PlantParams {
        model_error: ModelError {
            mass_scale: 1.5,
            inertia_scale: 1.5,
            ..ModelError::default()
        },
        ..PlantParams::default()
    };
    let mut a = plant();
    let mut b = Plant::new(heavy, Pose::default()).unwrap();
    run(&mut a, [5.0, 5.0], 0.02);
    run(&mut b, [5.0, 5.0], 0.02);
    assert!(b.state().v_mps < a.state().v_mps);
    run(&mut a, [5.0, 5.0], 1.0);
    run(&mut b, [5.0, 5.0], 1.0);
    assert!((b.state().v_mps - a.state().v_mps).abs() < 1e-3);
    assert!((b.true_mass_kg() - 14.4).abs() < 1e-12);
}

#[test]
fn nan_command_stops_and_is_counted() {
    let mut p = plant();
    run(&mut p, [5.0, 5.0], 1.0);
    run(&mut p, [f64::NAN, f64::INFINITY], 1.0);
    let s = p.state();
    assert!(s.v_mps.abs() < 1e-3, "{}", s.v_mps);
    assert_eq!(s.wheel_command_radps, [0.0, 0.0]);
    assert_eq!(p.rejected_inputs(), 2000);
    p.set_disturbance(Disturbance {
        force_n: [f64::NAN, 0.0],
        torque_nm: 0.0,
    });
    assert_eq!(p.rejected_inputs(), 2001);
    assert!(p.state().pose.is_finite());
}

#[test]
fn invalid_params_are_rejected() {
    let bad = PlantParams {
        mass_kg: f64::NAN,
        ..PlantParams::default()
    };
    let e = Plant::new(bad, Pose::default()).unwrap_err();
    assert!(e.to_string().contains("mass_kg"), "{e}");
    let e = Plant::new(PlantParams::default(), Pose::new(f64::NAN, 0.0, 0.0)).unwrap_err();
    assert!(e.to_string().contains("start"));
}

#[test]
fn same_inputs_bit_identical() {
    let mut a = plant();
    let mut b = plant();
    for k in 0..2000 {
        let c = [(f64::from(k) * 0.01).sin() * 8.0, 3.0];
        a.step(c);
        b.step(c);
    }
    assert_eq!(a.state(), b.state());
}
