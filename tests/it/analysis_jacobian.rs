//! The analysis describes the code that drives the robot: the numerical
//! Jacobian of the implemented nonlinear closed loop (the controller's own
//! reference model in the Fig. 4 world) equals the analytic A, and the
//! paper's eq. 28 (row 5's sign derived) is that A without the heading
//! sensitivity of the wall distances.

use phonotaxis::analysis::closed_loop::Section33;
use phonotaxis::analysis::linear::{Plant, a_matrix, a_matrix_as_printed};
use phonotaxis::analysis::modes::modes;
use phonotaxis::controller::{ControllerConfig, Params, RobotConfig, SensorSide};

fn system(phi_d_deg: f64, v_d: f64, y0: f64, k_v: f64, k_phi: f64) -> (Section33, RobotConfig) {
    let robot = RobotConfig::default();
    let ctl = ControllerConfig {
        k_v,
        k_phi,
        ..ControllerConfig::default()
    };
    let params = Params::new(&robot, &ctl).expect("valid gains");
    let poses = (0..robot.ir_sensors.len())
        .map(|i| robot.sensor_pose(i).expect("index in range"))
        .collect();
    let sys =
        Section33::balanced(params, poses, phi_d_deg.to_radians(), v_d, y0).expect("finite inputs");
    (sys, robot)
}

/// (φ_d deg, v_d, y0, k_v, k_φ): operating points where only the two left
/// sensors see the wall within range (the situation of eq. 28).
const LEFT_ONLY: [(f64, f64, f64, f64, f64); 5] = [
    (225.0, 0.10, 0.45, 5.0, 3.0),
    (205.0, 0.05, 0.40, 1.0, 21.0),
    (215.0, 0.20, 0.55, 11.0, 6.0),
    (235.0, 0.10, 0.60, 5.0, 3.0),
    (225.0, 0.15, 0.35, 21.0, 1.0),
];

/// Steep approaches where the right front sensor sees the wall too.
const BOTH_SIDES: [(f64, f64, f64, f64, f64); 3] = [
    (245.0, 0.15, 0.35, 21.0, 1.0),
    (255.0, 0.05, 0.30, 5.0, 1.0),
    (235.0, 0.10, 0.35, 5.0, 3.0),
];

fn all_points() -> impl Iterator<Item = (f64, f64, f64, f64, f64)> {
    LEFT_ONLY.into_iter().chain(BOTH_SIDES)
}

#[test]
fn operating_points_are_equilibria_with_the_expected_sensors_in_range() {
    for (phi, vd, y0, kv, kp) in all_points() {
        let (sys, _) = system(phi, vd, y0, kv, kp);
        let z0 = Section33::operating_state(y0);
        let f = sys.rhs(&z0).unwrap();
        assert!(f.abs().max() < 1e-12, "{phi}: {f}");
        let op = sys.operating_point(y0);
        let left = op
            .sensors
            .iter()
            .filter(|s| s.p > 0.0 && s.torque_sign < 0.0);
        let right = op
            .sensors
            .iter()
            .filter(|s| s.p > 0.0 && s.torque_sign > 0.0);
        let expect_right = usize::from(BOTH_SIDES.contains(&(phi, vd, y0, kv, kp)));
        assert_eq!(left.count(), 2, "{phi} {y0}: {:?}", op.sensors);
        assert_eq!(right.count(), expect_right, "{phi} {y0}: {:?}", op.sensors);
    }
}

#[test]
fn numerical_jacobian_of_the_implemented_loop_equals_the_analytic_a() {
    for (phi, vd, y0, kv, kp) in all_points() {
        let (sys, _) = system(phi, vd, y0, kv, kp);
        let z0 = Section33::operating_state(y0);
        let j = sys.numerical_jacobian(&z0, 1e-6).unwrap();
        let a = a_matrix(&Plant::from_params(&sys.params), &sys.operating_point(y0));
        let err = (j - a).abs().max();
        assert!(err < 1e-6, "{phi}: |J − A| = {err}\nJ = {j}\nA = {a}");
        // And the heading column really matters: A is not eq. 28 here.
        assert!((a[(3, 0)] + kp / 0.24).abs() > 1e-3);
    }
}

#[test]
fn eq_28_is_the_jacobian_without_the_heading_sensitivity() {
    for &(phi, vd, y0, kv, kp) in &LEFT_ONLY {
        let (sys, robot) = system(phi, vd, y0, kv, kp);
        let z0 = Section33::operating_state(y0);
        let j = sys.numerical_jacobian(&z0, 1e-6).unwrap();
        // a and b of eq. 28 from each left sensor's own slope p_i.
        let op = sys.operating_point(y0);
        let phi_d = phi.to_radians();
        let (mut a, mut b) = (0.0, 0.0);
        let left = robot
            .ir_sensors
            .iter()
            .filter(|s| s.side == SensorSide::Left);
        for (s, lin) in left.zip(op.sensors.iter().filter(|s| s.torque_sign < 0.0)) {
            let cos = (s.xi_deg.to_radians() - phi_d).cos();
            a += s.alpha * lin.p / cos;
            b += s.beta * lin.p / cos;
        }
        let printed = a_matrix_as_printed(&Plant::from_params(&sys.params), phi_d, vd, a, b, false);
        for r in 0..6 {
            for c in 1..6 {
                let d = (j[(r, c)] - printed[(r, c)]).abs();
                assert!(
                    d < 1e-6,
                    "{phi}: ({r},{c}) J {} eq28 {}",
                    j[(r, c)],
                    printed[(r, c)]
                );
            }
        }
        // The printed `+c²k_v/M` does not match the implemented loop.
        let typo = a_matrix_as_printed(&Plant::from_params(&sys.params), phi_d, vd, a, b, true);
        assert!((j[(4, 1)] - typo[(4, 1)]).abs() > 1e-3);
    }
}

#[test]
fn exactly_one_fixed_mode_at_zero_where_the_wall_is_seen() {
    for (phi, vd, y0, kv, kp) in all_points() {
        let (sys, _) = system(phi, vd, y0, kv, kp);
        let m = modes(&Plant::from_params(&sys.params), &sys.operating_point(y0));
        assert_eq!(m.uncontrolled.len(), 1, "{phi}");
        assert!(m.uncontrolled[0].norm() < 1e-9);
    }
}
