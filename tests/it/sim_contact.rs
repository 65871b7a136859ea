//! The world side of arriving: contact is physical and success means *settled*.
//!
//! These drive the world ([`phonotaxis::sim::Hardware`], the part that the
//! lockstep loop and the real-time simulated robot both step) with scripted
//! wheel setpoints, so they test the world's rules without depending on any
//! pilot: a body driven at the speaker or a wall stops at contact and the
//! run is a collision; settling needs the whole hold; a body that settles
//! and then creeps into the speaker collided.

#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::sim::lockstep::{LoopParams, Outcome};
use phonotaxis::sim::{Hardware, Plant, Scenario, Target, WorldEnd};

/// A 4 m × 4 m room, the speaker (a 0.1 m body) at (1, 2), the robot at
/// `x` on the same line facing it (west), so it is `x − 1` m away.
fn facing_speaker(x: f64, timeout_s: f64) -> Scenario {
    let mut s = Scenario {
        name: "contact-test".into(),
        timeout_s,
        ..Scenario::default()
    };
    s.speaker.position_m = [1.0, 2.0];
    s.speaker.body_radius_m = 0.1;
    s.robot.position_m = [x, 2.0];
    s.robot.heading_deg = 180.0;
    s.sensors.ir_noise = false;
    s
}

fn hardware(s: &Scenario) -> Hardware {
    Hardware::new(&Config::default(), s, &LoopParams::default()).unwrap()
}

/// Steps `secs` of plant time on constant `wheels`; the first verdict.
fn drive(hw: &mut Hardware, wheels: [f64; 2], secs: f64) -> Option<WorldEnd> {
    let mut first = None;
    for _ in 0..(secs * 1000.0).round() as u64 {
        let end = hw.advance(wheels, |_, _| {});
        first = first.or(end);
    }
    first
}

/// Forward wheel speed for `v` m/s with the default wheel radius.
fn wheels_for(v_mps: f64) -> [f64; 2] {
    let w = v_mps / Config::default().robot.wheel_radius_m;
    [w, w]
}

#[test]
fn body_driven_at_the_speaker_stops_at_contact() {
    let s = facing_speaker(2.2, 30.0);
    let mut hw = hardware(&s);
    // 0.3 m/s at the speaker, for long enough to drive 1.5 m: through the
    // speaker's body and out of its far side, were contact not physical.
    let mut worst = f64::INFINITY;
    let mut verdict = None;
    for _ in 0..5000 {
        let end = hw.advance(wheels_for(0.3), |_, _| {});
        verdict = verdict.or(end);
        worst = worst.min(hw.clearance().0);
    }
    let end = verdict.expect("the run ended");
    assert_eq!(end.outcome, Outcome::Collision, "{end:?}");
    assert_eq!(end.collided_with, Some(Target::Speaker));
    // The recorded minimum is the attempted overlap: negative.
    assert!(end.min_clearance_m < 0.0, "{end:?}");
    // The body itself never overlapped and stays touching, within one
    // step's travel (0.3 mm at 0.3 m/s), for all four seconds after.
    assert!(worst >= 0.0, "overlap {worst}");
    let (c, what) = hw.clearance();
    assert!(c < 1e-3, "{c}: it should still be at the speaker");
    assert_eq!(what, Target::Speaker);
    let body = Config::default().robot.body_radius_m;
    let (d, _) = hw.to_speaker();
    assert!(
        (d - (body + 0.1)).abs() < 2e-3,
        "centre {d} m from the speaker"
    );
    let log = hw.contact();
    assert_eq!(log.now, Some(Target::Speaker));
    assert_eq!(log.events, 1, "one contact, held");
    // It can back away: contact blocks motion into the body only.
    drive(&mut hw, wheels_for(-0.2), 1.0);
    let (d2, _) = hw.to_speaker();
    assert!(d2 > d + 0.1, "{d2}");
    assert_eq!(hw.contact().now, None);
}

#[test]
fn body_driven_at_a_wall_stops_there_and_can_turn() {
    // Facing the west wall 1 m away, the speaker behind.
    let mut s = facing_speaker(1.5, 30.0);
    s.speaker.position_m = [3.0, 2.0];
    let mut hw = hardware(&s);
    let end = drive(&mut hw, wheels_for(0.4), 5.0).expect("ended");
    assert_eq!(end.outcome, Outcome::Collision);
    assert_eq!(end.collided_with, Some(Target::Wall));
    let x = hw.plant().state().pose.x_m;
    let body = Config::default().robot.body_radius_m;
    assert!(x >= body && x < body + 1e-3, "x = {x}");
    // Turning in place while touching is allowed (a round body).
    let h0 = hw.plant().state().heading_unwrapped_rad;
    drive(&mut hw, [-6.0, 6.0], 1.0);
    let st = hw.plant().state();
    assert!(st.heading_unwrapped_rad - h0 > 0.4, "it turned");
    assert!((st.pose.x_m - x).abs() < 1e-3, "without moving");
}

#[test]
fn settled_needs_the_whole_hold_then_the_observation() {
    let r_s = Config::default().controller.r_s_m;
    let s = facing_speaker(1.0 + r_s, 20.0);
    // At rest at r_s, facing the speaker: settled from t = 0, a success
    // only after the 2 s hold and the 3 s observation.
    let mut hw = hardware(&s);
    let end = drive(&mut hw, [0.0; 2], 10.0).expect("ended");
    assert_eq!(end.outcome, Outcome::Success, "{end:?}");
    assert!((end.time_s - 5.001).abs() < 2e-3, "{}", end.time_s);
    assert!(end.settled_s.is_some_and(|t| t < 0.01));
    assert_eq!(end.first_entry_s, Some(0.001));
    assert_eq!(end.overshoot_m, 0.0);
    // 1.9 s at rest, then driving away: never settled, a timeout.
    let mut hw = hardware(&s);
    assert!(drive(&mut hw, [0.0; 2], 1.9).is_none());
    let end = drive(&mut hw, wheels_for(-0.1), 25.0).expect("ended");
    assert_eq!(end.outcome, Outcome::Timeout, "{end:?}");
    assert_eq!(end.settled_s, None);
    assert!(end.first_entry_s.is_some());
}

#[test]
fn settling_then_creeping_into_the_speaker_is_a_collision() {
    let r_s = Config::default().controller.r_s_m;
    let s = facing_speaker(1.0 + r_s, 20.0);
    let mut hw = hardware(&s);
    // Settled after the 2 s hold …
    assert!(drive(&mut hw, [0.0; 2], 2.2).is_none());
    assert!(hw.settled_s().is_some());
    // … then it creeps forward at 5 cm/s: the 8 cm gap closes within the
    // 3 s observation.
    let end = drive(&mut hw, wheels_for(0.05), 3.0).expect("ended");
    assert_eq!(end.outcome, Outcome::Collision, "{end:?}");
    assert_eq!(end.collided_with, Some(Target::Speaker));
    assert!(end.settled_s.is_some(), "it had settled");
    assert!(end.overshoot_m > 0.07, "{}", end.overshoot_m);
}

#[test]
fn runs_without_contact_step_exactly_as_the_bare_plant() {
    // The contact rule leaves a free step alone: the world's body and a
    // bare plant on the same setpoints agree bit for bit until the first
    // contact, and differ from then on.
    let s = facing_speaker(2.2, 30.0);
    let mut hw = hardware(&s);
    let mut bare = Plant::new(*hw.plant().params(), s.start_pose()).unwrap();
    let mut k = 0;
    loop {
        hw.advance(wheels_for(0.3), |_, _| {});
        bare.step(wheels_for(0.3));
        if hw.contact().first.is_some() {
            break;
        }
        assert_eq!(hw.plant().state(), bare.state(), "step {k}");
        k += 1;
        assert!(k < 10_000);
    }
    assert_ne!(hw.plant().state().pose, bare.state().pose);
    // 1.2 m − 0.42 m at 0.3 m/s after the drivers' rise: about 2.7 s.
    assert!((2000..4000).contains(&k), "{k}");
}
