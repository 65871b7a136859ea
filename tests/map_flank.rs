//! Issue 11/12: the three random layouts whose box corner, lying between the
//! infrared beams (30°–70° off the heading) while the robot turned, met the
//! body's flank when the governor read the obstacle memory (main at
//! 0adcabf: 3 collisions). With the governor reading the occupancy grid
//! (`[map] enabled = true`, unknown-space guard off or on) none of them
//! collides.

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
    (summary.outcome, summary.min_clearance_m)
}

#[test]
fn issue_11_flank_corners_between_the_beams_are_not_hit() {
    // The map is off in the shipped config for now (docs/navigation.md,
    // "Status"); this is the test of what turning it on buys.
    let mut cfg = Config::shipped();
    cfg.map.enabled = true;
    for index in [382, 439, 510] {
        let name = format!("random-1-{index}");
        let (o, clearance) = outcome(&cfg, index);
        assert_ne!(o, Outcome::Collision, "{name}: clearance {clearance}");
        assert!(clearance > 0.0, "{name}: clearance {clearance}");
    }
}
