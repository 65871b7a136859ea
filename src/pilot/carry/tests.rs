use super::*;
use crate::pilot::MAX_CARRY_AGE_S;
use std::f64::consts::PI;

fn pose(x_m: f64, y_m: f64, heading_rad: f64) -> OdomPose {
    OdomPose {
        x_m,
        y_m,
        heading_rad,
    }
}

/// A history of `n` steps of `dt_s`, each pose's x holding its step clock.
fn clocked(n: usize, dt_s: f64) -> PoseHistory {
    let mut h = PoseHistory::default();
    for k in 1..=n {
        h.push(pose(k as f64 * dt_s, 0.0, 0.0), dt_s);
    }
    h
}

#[test]
fn the_history_gives_the_pose_nearest_the_age() {
    let h = clocked(100, 0.005);
    let now = 100.0 * 0.005;
    assert_eq!(h.at_age(0.0).unwrap().x_m, now);
    // 12 ms back: the step 10 ms back is nearer than the one 15 ms back.
    assert!((h.at_age(0.012).unwrap().x_m - (now - 0.010)).abs() < 1e-12);
    assert!((h.at_age(0.014).unwrap().x_m - (now - 0.015)).abs() < 1e-12);
    // The oldest pose, and nothing before it.
    assert!((h.at_age(now - 0.005).unwrap().x_m - 0.005).abs() < 1e-12);
    assert_eq!(h.at_age(now), None);
    for bad in [f64::NAN, f64::INFINITY, -0.001] {
        assert_eq!(h.at_age(bad), None, "{bad}");
    }
    assert_eq!(PoseHistory::default().at_age(0.0), None);
}

#[test]
fn the_history_spans_two_seconds_at_any_control_rate() {
    for (rate_hz, steps) in [(50.0, 500), (200.0, 1000), (1000.0, 5000), (4000.0, 20000)] {
        let dt = 1.0 / rate_hz;
        let h = clocked(steps, dt);
        let now = steps as f64 * dt;
        for age in [0.0, 0.3, 1.0, 1.7, MAX_CARRY_AGE_S] {
            let got = h
                .at_age(age)
                .unwrap_or_else(|| panic!("{rate_hz} Hz, {age} s"));
            // Within one slot's spacing (or one step, when longer).
            let tol = SPACING_S.max(dt) + 1e-9;
            assert!(
                (got.x_m - (now - age)).abs() <= tol,
                "{rate_hz} Hz, age {age}: pose of {} s, wanted {} s",
                got.x_m,
                now - age
            );
        }
    }
}

#[test]
fn a_static_source_is_carried_to_the_pose_of_now() {
    let source = (3.0, 1.2);
    let seen = |p: OdomPose| {
        let (x, y) = p.to_robot(source.0, source.1);
        (y.atan2(x), x.hypot(y))
    };
    let then = pose(0.4, -0.3, 0.5);
    for now in [
        pose(0.4, -0.3, 2.9),
        pose(0.9, 0.1, -1.0),
        pose(2.5, 1.0, 0.2),
        pose(-1.0, 2.0, 7.0),
    ] {
        let (psi, d) = seen(then);
        let heard = SoundInput {
            age_s: 0.3,
            ..SoundInput::fresh(psi, Some(d))
        };
        let got = carry(heard, then, now);
        let (want_psi, want_d) = seen(now);
        assert!((got.bearing_rad - want_psi).abs() < 1e-12, "{now:?}");
        assert!((got.distance_m.unwrap() - want_d).abs() < 1e-12, "{now:?}");
        assert_eq!((got.valid, got.age_s), (true, 0.3));
    }
}

#[test]
fn without_a_distance_only_the_turn_is_undone() {
    let then = pose(0.0, 0.0, 0.0);
    let cases: [(f64, f64, f64); 4] = [
        (10.0, 30.0, -20.0),
        (170.0, -30.0, -160.0),
        (-170.0, 30.0, 160.0),
        (45.0, 0.0, 45.0),
    ];
    for (psi_deg, turn_deg, want_deg) in cases {
        let now = pose(0.5, 0.2, f64::to_radians(turn_deg));
        let got = carry(SoundInput::fresh(psi_deg.to_radians(), None), then, now);
        assert!(
            (got.bearing_rad.to_degrees() - want_deg).abs() < 1e-9,
            "{psi_deg}° after turning {turn_deg}°: {}",
            got.bearing_rad.to_degrees()
        );
        assert_eq!(got.distance_m, None);
    }
}

#[test]
fn what_is_not_finite_is_handed_on_unchanged() {
    let ok = pose(0.0, 0.0, 0.0);
    let turned = pose(0.1, 0.0, 1.0);
    let nan_bearing = SoundInput::fresh(f64::NAN, Some(1.0));
    let got = carry(nan_bearing, ok, turned);
    assert!(got.bearing_rad.is_nan() && got.distance_m == Some(1.0));
    for d in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        let s = SoundInput::fresh(0.2, Some(d));
        let got = carry(s, ok, turned);
        assert_eq!(got.bearing_rad, 0.2, "{d}");
        assert!(got.distance_m.unwrap().to_bits() == d.to_bits(), "{d}");
    }
    let s = SoundInput::fresh(0.2, Some(1.0));
    for bad in [pose(f64::NAN, 0.0, 0.0), pose(0.0, 0.0, f64::INFINITY)] {
        assert_eq!(carry(s, ok, bad), s);
        assert_eq!(carry(s, bad, ok), s);
    }
}

#[test]
fn a_held_hop_is_known_again_and_carried_as_resolved() {
    let raw = SoundInput {
        age_s: 0.02,
        ..SoundInput::fresh(0.4, Some(2.0))
    };
    // Resolved as behind when first heard: the mirror image.
    let resolved = SoundInput {
        bearing_rad: PI - 0.4,
        ..raw
    };
    let then = pose(0.0, 0.0, 0.0);
    let mut h = Held::new(&raw, resolved, then, true);
    let older = SoundInput { age_s: 0.7, ..raw };
    assert!(h.is(&raw) && h.is(&older));
    // A younger sound, or other values, is another hop.
    assert!(!h.is(&SoundInput { age_s: 0.01, ..raw }));
    assert!(!h.is(&SoundInput {
        bearing_rad: 0.41,
        ..older
    }));
    assert!(!h.is(&SoundInput {
        distance_m: None,
        ..older
    }));
    // Carried from the resolved sound, not from the raw one; the age capped.
    let now = pose(0.0, 0.0, PI - 0.4);
    let got = h.carried(0.7, 0.5, now);
    assert!(got.bearing_rad.abs() < 1e-12, "{}", got.bearing_rad);
    assert!((got.distance_m.unwrap() - 2.0).abs() < 1e-12);
    assert_eq!(got.age_s, 0.5);
    // The age it was last seen at is remembered: younger is a new hop now.
    assert!(!h.is(&SoundInput { age_s: 0.5, ..raw }));
}
