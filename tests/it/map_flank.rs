//! The three random layouts whose box corner, lying between the
//! infrared beams (30°–70° off the heading) while the robot turned, met the
//! body's flank when the governor read the obstacle memory (main at
//! 0adcabf: 3 collisions). With the governor reading the occupancy grid
//! (`[map] enabled = true`, the shipped default; unknown-space guard off)
//! none of them collides.
//!
//! And the deadlocks the grid-fed governor brought: with the steering
//! planning on the memory alone, it kept choosing a way the governor kept
//! blocking (a grid cell, or an extended face, a few centimetres inside the
//! keep radius) and the robot stood still until the timeout. The steering
//! now plans round what binds the governor (only that: see the second
//! test).

#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::sim::lockstep::{LoopParams, Outcome};
use phonotaxis::sim::random::{RandomParams, random_scenario};
use phonotaxis::sim::runner::run_scenario;

fn outcome(cfg: &Config, index: u64) -> (Outcome, f64) {
    let p = RandomParams {
        body_radius_m: cfg.robot.body_radius_m,
        ..RandomParams::default()
    };
    let s = random_scenario(1, index, &p);
    let (summary, _) = run_scenario(cfg, &s, &LoopParams::default()).unwrap();
    (summary.world.outcome, summary.world.min_clearance_m)
}

#[test]
fn flank_corners_between_the_beams_are_not_hit() {
    let cfg = Config::shipped();
    assert!(cfg.map.enabled, "the governor reads the grid by default");
    for index in [382, 439, 510] {
        let name = format!("random-1-{index}");
        let (o, clearance) = outcome(&cfg, index);
        assert_ne!(o, Outcome::Collision, "{name}: clearance {clearance}");
        assert!(clearance > 0.0, "{name}: clearance {clearance}");
    }
}

#[test]
fn the_steering_does_not_deadlock_against_the_governor() {
    // random-1-658: stood 55 s beside a box corner whose grid cell sat
    // inside the keep radius, ahead-right, while the steering (on the
    // memory alone) asked for the way right past it, and timed out.
    // random-1-104: with the steering planning round every governor point,
    // always, it stood 50 s facing open floor, blocked by a face extended
    // across its path; only the points that bind the governor count.
    let cfg = Config::shipped();
    for index in [658, 104] {
        let name = format!("random-1-{index}");
        let (o, clearance) = outcome(&cfg, index);
        assert_eq!(o, Outcome::Success, "{name}: clearance {clearance}");
    }
}
