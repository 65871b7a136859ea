//! The positional analysis (eqs. 29–31) and the paper's claims about it.

use nalgebra::Vector6;
use phonotaxis::analysis::closed_loop::Section33;
use phonotaxis::analysis::{ClearanceSpec, clearance};
use phonotaxis::controller::{ControllerConfig, Params, RobotConfig};

#[test]
fn eq_30_is_the_derivative_of_eq_29() {
    let r = clearance(
        &RobotConfig::default(),
        &ControllerConfig::default(),
        &ClearanceSpec::default(),
    )
    .unwrap();
    for row in &r.rows {
        let tol = 1e-6 * row.dys_dk_eq30.abs().max(1e-3);
        assert!(
            (row.dys_dk_eq30 - row.dys_dk_numeric).abs() < tol,
            "{row:?}"
        );
    }
}

#[test]
fn claims_hold_at_the_default_operating_point() {
    let r = clearance(
        &RobotConfig::default(),
        &ControllerConfig::default(),
        &ClearanceSpec::default(),
    )
    .unwrap();
    let c = &r.claims;
    assert!(c.y_s_positive_at_table_one);
    assert!(c.y_s_grows_with_beta_linear);
    assert!(c.y_s_grows_with_beta_nonlinear);
    assert!(c.min_scale_clear_linear.is_some());
    assert!(c.min_scale_clear_nonlinear.is_some());
    assert!(c.phi_s_below_c_at_table_one);
}

#[test]
fn a_far_source_needs_more_brake_the_papers_y_s_gt_0_is_conditional() {
    let spec = ClearanceSpec {
        r_c_m: 1.0,
        ..ClearanceSpec::default()
    };
    let r = clearance(&RobotConfig::default(), &ControllerConfig::default(), &spec).unwrap();
    assert!(!r.claims.y_s_positive_at_table_one);
    // Still monotone, and a larger β reaches y_s > L.
    assert!(r.claims.y_s_grows_with_beta_linear && r.claims.y_s_grows_with_beta_nonlinear);
    assert!(r.claims.min_scale_clear_linear.is_some_and(|k| k > 1.0));
}

#[test]
fn nonlinear_offset_is_where_the_implemented_model_balances() {
    let robot = RobotConfig::default();
    let ctl = ControllerConfig::default();
    let spec = ClearanceSpec::default();
    let r = clearance(&robot, &ctl, &spec).unwrap();
    let params = Params::new(&robot, &ctl).unwrap();
    let poses = (0..4).map(|i| robot.sensor_pose(i).unwrap()).collect();
    let phi = spec.phi_d_deg.to_radians();
    let row = r.rows.iter().find(|x| x.beta_scale == 1.0).unwrap();
    let y = row.y_s_nonlinear_m.unwrap();
    let sys = Section33 {
        params,
        poses,
        phi_d_rad: phi,
        v_d_mps: spec.v_d_mps,
        bearing_offset_rad: 0.0,
        r_c_m: spec.r_c_m,
    };
    let along = |y: f64| {
        let d = sys.rhs(&Vector6::new(0.0, 0.0, y, 0.0, 0.0, 0.0)).unwrap();
        d[4] * phi.cos() + d[5] * phi.sin()
    };
    assert!(along(y).abs() < 1e-9);
    assert!(along(y - 0.01) < 0.0 && along(y + 0.01) > 0.0);
}
