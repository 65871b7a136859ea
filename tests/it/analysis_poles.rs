//! The Fig. 7 sweep (the target: 0 unstable points of 1600).

use phonotaxis::analysis::linear::{Plant, a_matrix_as_printed, eq28_a_b};
use phonotaxis::analysis::sweep::wall_sensors;
use phonotaxis::analysis::{SweepModel, SweepSpec, sweep};
use phonotaxis::controller::{ControllerConfig, RobotConfig};

#[test]
fn fig7_grid_is_the_papers() {
    let s = SweepSpec::fig7();
    assert_eq!(s.len(), 1600);
    assert_eq!(s.phi_d_deg, [195.0, 215.0, 235.0, 255.0]);
    assert_eq!(s.v_d_mps, [0.05, 0.1, 0.15, 0.2]);
    assert_eq!(s.p, [0.2, 0.6, 1.0, 1.4]);
    assert_eq!(s.k_v, [1.0, 6.0, 11.0, 16.0, 21.0]);
    assert_eq!(s.k_phi, [1.0, 6.0, 11.0, 16.0, 21.0]);
}

#[test]
fn eq28_sweep_has_no_unstable_point_and_one_fixed_mode_per_point() {
    let r = sweep(
        &RobotConfig::default(),
        &ControllerConfig::default(),
        &SweepSpec::fig7(),
        SweepModel::Eq28,
    )
    .unwrap();
    assert_eq!(r.points, 1600);
    assert_eq!(r.unstable_points, 0);
    assert!(r.max_controlled_real_part < 0.0);
    assert_eq!(r.uncontrolled_modes, 1600);
    assert_eq!(r.uncontrolled_per_point, [1, 1]);
    assert!(r.max_uncontrolled_abs_real_part < 1e-9);
    for p in &r.per_point {
        assert_eq!(p.controlled.len() + p.uncontrolled.len(), 6);
        let u = p.uncontrolled[0];
        assert!(u[0].hypot(u[1]) < 1e-9, "the fixed mode sits at 0");
    }
    // The paper's "second uncontrolled mode" is a slow, controlled lateral
    // mode: negative, but close to the axis.
    let slow = r.slowest_controlled.unwrap();
    assert!(slow.pole[0] < 0.0 && slow.pole[0] > -0.01, "{slow:?}");
}

#[test]
fn the_printed_row_5_sign_would_make_points_unstable() {
    let robot = RobotConfig::default();
    let wall = wall_sensors(&robot);
    let spec = SweepSpec::fig7();
    let mut unstable = 0;
    for &phi in &spec.phi_d_deg {
        for &vd in &spec.v_d_mps {
            for &p in &spec.p {
                for &kv in &spec.k_v {
                    for &kp in &spec.k_phi {
                        let plant = Plant {
                            mass_kg: 9.6,
                            inertia_kgm2: 0.24,
                            c_v: 5.0,
                            c_phi: 1.25,
                            k_v: kv,
                            k_phi: kp,
                        };
                        let phi = f64::to_radians(phi);
                        let (a, b) = eq28_a_b(phi, p, &wall);
                        let m = a_matrix_as_printed(&plant, phi, vd, a, b, true);
                        if m.complex_eigenvalues().iter().any(|l| l.re > 1e-9) {
                            unstable += 1;
                        }
                    }
                }
            }
        }
    }
    // Without ℓA = 0 the constraint mode leaves 0 to the right everywhere.
    assert_eq!(unstable, spec.len());
}

#[test]
fn exact_jacobian_sweep_fails_only_at_the_weakest_turning_gain() {
    let robot = RobotConfig::default();
    let ctl = ControllerConfig::default();
    let r = sweep(&robot, &ctl, &SweepSpec::fig7(), SweepModel::Exact).unwrap();
    assert_eq!(r.points, 1600);
    assert_eq!(r.uncontrolled_per_point, [1, 1]);
    let bad: Vec<_> = r.per_point.iter().filter(|p| !p.stable).collect();
    assert!(
        !bad.is_empty(),
        "the heading sensitivity destabilizes some points"
    );
    assert!(
        bad.iter().all(|p| p.k_phi == 1.0 && p.phi_d_deg == 255.0),
        "{bad:?}"
    );
    // Table I's gains are stable over the whole operating range.
    let table1 = SweepSpec {
        k_v: vec![5.0],
        k_phi: vec![3.0],
        ..SweepSpec::fig7()
    };
    let r = sweep(&robot, &ctl, &table1, SweepModel::Exact).unwrap();
    assert_eq!((r.points, r.unstable_points), (64, 0));
}

#[test]
fn no_left_sensor_is_an_error() {
    let mut robot = RobotConfig::default();
    robot
        .ir_sensors
        .retain(|s| s.side == phonotaxis::controller::SensorSide::Right);
    let e = sweep(
        &robot,
        &ControllerConfig::default(),
        &SweepSpec::fig7(),
        SweepModel::Eq28,
    );
    assert!(e.is_err());
}
