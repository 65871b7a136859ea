//! Seeded random scenarios for the randomized benchmark (≥ 200 runs).
//!
//! Purpose: rooms with random size, speaker position, obstacle layout and
//! robot start, all of them solvable in principle, so the benchmark's
//! failure rate measures the robot, not impossible layouts.
//!
//! Algorithm (rejection sampling, bounded attempts, one ChaCha8 stream per
//! `(seed, index)`):
//! 1. a rectangular room, width and depth uniform in `room_size_m`;
//! 2. the speaker uniform with `wall_margin_m` from the walls;
//! 3. up to `max_obstacles` rotated rectangles (length, depth, angle,
//!    centre uniform; `high` with probability `high_prob`), each kept only
//!    when it leaves a passage of at least `passage_m` to the walls and to
//!    every other obstacle, and stays `speaker_clearance_m` from the speaker;
//! 4. the start uniform in the room with `start_clearance_m` between the
//!    body and everything, at least `min_start_distance_m` from the speaker,
//!    heading uniform. If no start fits after the attempts, the last
//!    obstacle is dropped and the start drawn again.
//!
//! Layout classes ([`LayoutClass`], [`classify`]): the generator draws one
//! family of layouts, 0 to `max_obstacles` boxes each low or high; the
//! benchmark reports it split by what is in the way — `empty` (no box),
//! `low` (boxes that block motion and infrared, not sound) and `high` (at
//! least one box that also shadows the sound) — since each stresses a
//! different part of the robot. A benchmark of `n` layouts covers every
//! class (each occurs in roughly a quarter or more of the draws).
//!
//! Invariants: the same `(seed, index, params)` gives the same scenario;
//! every scenario returned validates and its start is clear for the given
//! body radius.

use super::geometry::{Polygon, Vec2};
use super::rng::Stream;
use super::scenario::{ObstacleSpec, RectSpec, Scenario};
use super::world::ObstacleKind;

/// Ranges of the random layouts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomParams {
    /// Room width and depth range, m.
    pub room_size_m: [f64; 2],
    /// Fewest obstacles per room the draw asks for (the generator may drop
    /// some that do not fit).
    pub min_obstacles: usize,
    /// Most obstacles per room.
    pub max_obstacles: usize,
    /// Probability that an obstacle is high (blocks sound).
    pub high_prob: f64,
    /// Obstacle length range, m.
    pub obstacle_length_m: [f64; 2],
    /// Obstacle depth range, m.
    pub obstacle_depth_m: [f64; 2],
    /// Free passage kept between obstacles and walls, m.
    pub passage_m: f64,
    /// Speaker to wall distance at least, m.
    pub wall_margin_m: f64,
    /// Obstacles keep this far from the speaker, m.
    pub speaker_clearance_m: f64,
    /// Robot body radius, m.
    pub body_radius_m: f64,
    /// Gap between the body and everything at the start, m.
    pub start_clearance_m: f64,
    /// Start to speaker distance at least, m.
    pub min_start_distance_m: f64,
    /// Speaker body radius, m.
    pub speaker_body_radius_m: f64,
}

impl Default for RandomParams {
    fn default() -> Self {
        RandomParams {
            room_size_m: [3.0, 6.0],
            min_obstacles: 0,
            max_obstacles: 3,
            high_prob: 0.5,
            obstacle_length_m: [0.3, 1.2],
            obstacle_depth_m: [0.1, 0.5],
            passage_m: 0.8,
            wall_margin_m: 0.6,
            speaker_clearance_m: 1.0,
            body_radius_m: 0.3,
            start_clearance_m: 0.15,
            min_start_distance_m: 1.5,
            speaker_body_radius_m: 0.1,
        }
    }
}

/// The class of a generated layout (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum LayoutClass {
    /// No obstacle.
    Empty,
    /// Only low obstacles (the sound passes them).
    Low,
    /// At least one high obstacle (it shadows the sound).
    High,
}

impl LayoutClass {
    /// Every class, in report order.
    pub(crate) const ALL: [LayoutClass; 3] =
        [LayoutClass::Empty, LayoutClass::Low, LayoutClass::High];

    /// "empty", "low" or "high".
    pub(crate) fn label(self) -> &'static str {
        match self {
            LayoutClass::Empty => "empty",
            LayoutClass::Low => "low",
            LayoutClass::High => "high",
        }
    }
}

/// The class of `s`'s layout.
pub(crate) fn classify(s: &Scenario) -> LayoutClass {
    if s.obstacles.is_empty() {
        LayoutClass::Empty
    } else if s.obstacles.iter().any(|o| o.kind == ObstacleKind::High) {
        LayoutClass::High
    } else {
        LayoutClass::Low
    }
}

/// Stream numbers of random scenarios start here (clear of the sensors').
const STREAM_BASE: u64 = 1 << 32;
const ATTEMPTS: usize = 200;

/// Random scenario number `index` of `seed`, named `random-<seed>-<index>`,
/// with noise seed `seed ^ index` and otherwise default settings.
pub fn random_scenario(seed: u64, index: u64, p: &RandomParams) -> Scenario {
    let mut rng = Stream::new(seed, STREAM_BASE.wrapping_add(index));
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let (w, h) = (
        u(p.room_size_m[0], p.room_size_m[1]),
        u(p.room_size_m[0], p.room_size_m[1]),
    );
    let room = Polygon::rect(0.0, 0.0, w, h).expect("a positive rectangle is a valid polygon");
    let m = p.wall_margin_m.min(w / 2.0 - 0.05).min(h / 2.0 - 0.05);
    let speaker = Vec2::new(u(m, w - m), u(m, h - m));
    let mut obstacles: Vec<(ObstacleSpec, Polygon)> = Vec::new();
    let lo = p.min_obstacles.min(p.max_obstacles) as f64;
    let want = (u(lo, p.max_obstacles as f64 + 1.0).floor() as usize).min(p.max_obstacles);
    for k in 0..want {
        for _ in 0..ATTEMPTS {
            let rect = RectSpec {
                center_m: [u(0.0, w), u(0.0, h)],
                size_m: [
                    u(p.obstacle_length_m[0], p.obstacle_length_m[1]),
                    u(p.obstacle_depth_m[0], p.obstacle_depth_m[1]),
                ],
                angle_deg: u(0.0, 180.0),
            };
            let kind = if u(0.0, 1.0) < p.high_prob {
                ObstacleKind::High
            } else {
                ObstacleKind::Low
            };
            let Ok(poly) = Polygon::oriented_rect(
                Vec2::from_array(rect.center_m),
                rect.size_m,
                rect.angle_deg.to_radians(),
            ) else {
                continue;
            };
            if fits(&poly, &room, &obstacles, speaker, p) {
                let spec = ObstacleSpec {
                    name: format!("box{}", k + 1),
                    kind,
                    vertices_m: Vec::new(),
                    rect: Some(round_rect(rect)),
                };
                // Keep the rounded geometry so validation sees what we saw.
                if let Ok(poly) = spec.polygon() {
                    if fits(&poly, &room, &obstacles, speaker, p) {
                        obstacles.push((spec, poly));
                        break;
                    }
                }
            }
        }
    }
    let start = loop {
        let mut found = None;
        for _ in 0..ATTEMPTS {
            let q = Vec2::new(u(0.0, w), u(0.0, h));
            let need = p.body_radius_m + p.start_clearance_m;
            let clear = -room.signed_distance(q) >= need
                && obstacles.iter().all(|(_, o)| o.signed_distance(q) >= need)
                && q.dist(speaker) >= p.min_start_distance_m
                && q.dist(speaker) >= p.speaker_body_radius_m + need;
            if clear {
                found = Some(q);
                break;
            }
        }
        match found {
            Some(q) => break q,
            None if !obstacles.is_empty() => {
                obstacles.pop();
            }
            // An empty room with no room for the start: put it as far
            // from the speaker as the margins allow (the room is at least
            // the minimum size, so this is clear).
            None => break Vec2::new(w - m, h - m),
        }
    };
    let heading_deg = u(-180.0, 180.0);
    let mut s = Scenario {
        name: format!("random-{seed}-{index}"),
        description: format!("random layout {index} of seed {seed}"),
        seed: (seed ^ index) & (i64::MAX as u64),
        ..Scenario::default()
    };
    s.room.walls_m = vec![[0.0, 0.0], [r3(w), 0.0], [r3(w), r3(h)], [0.0, r3(h)]];
    s.speaker.position_m = [r3(speaker.x), r3(speaker.y)];
    s.speaker.body_radius_m = p.speaker_body_radius_m;
    s.robot.position_m = [r3(start.x), r3(start.y)];
    s.robot.heading_deg = r3(heading_deg);
    s.obstacles = obstacles.into_iter().map(|(o, _)| o).collect();
    s
}

/// `n` random scenarios `0..n` of `seed`.
pub(crate) fn random_scenarios(seed: u64, n: u64, p: &RandomParams) -> Vec<Scenario> {
    (0..n).map(|i| random_scenario(seed, i, p)).collect()
}

fn fits(
    poly: &Polygon,
    room: &Polygon,
    others: &[(ObstacleSpec, Polygon)],
    speaker: Vec2,
    p: &RandomParams,
) -> bool {
    let inside = poly
        .vertices()
        .iter()
        .all(|&v| -room.signed_distance(v) >= p.passage_m);
    inside
        && poly.signed_distance(speaker) >= p.speaker_clearance_m
        && others
            .iter()
            .all(|(_, o)| polygon_gap(poly, o) >= p.passage_m)
}

/// Smallest distance between two disjoint polygons' boundaries (0 when they
/// touch or overlap).
fn polygon_gap(a: &Polygon, b: &Polygon) -> f64 {
    if a.vertices().iter().any(|&v| b.contains(v)) || b.vertices().iter().any(|&v| a.contains(v)) {
        return 0.0;
    }
    let mut d = f64::INFINITY;
    for e in a.edges() {
        for f in b.edges() {
            d = d.min(e.distance_to_segment(&f));
        }
    }
    d
}

/// Millimetre rounding keeps the generated TOML readable.
fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn round_rect(r: RectSpec) -> RectSpec {
    RectSpec {
        center_m: [r3(r.center_m[0]), r3(r.center_m[1])],
        size_m: [r3(r.size_m[0]), r3(r.size_m[1])],
        angle_deg: r3(r.angle_deg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Validate, Validator};

    #[test]
    fn scenarios_are_valid_clear_and_varied() {
        let p = RandomParams::default();
        let all = random_scenarios(42, 200, &p);
        let mut obstacle_counts = [0usize; 4];
        let mut high = 0;
        for s in &all {
            let mut v = Validator::default();
            s.validate(&mut v);
            assert!(v.into_errors().is_empty(), "{}", s.name);
            let w = s.world().unwrap();
            let c = s.check_start(&w, p.body_radius_m).unwrap();
            assert!(c >= p.start_clearance_m - 2e-3, "{}: {c}", s.name);
            let d = s.start_pose().position().dist(w.speaker().position);
            assert!(d >= p.min_start_distance_m - 2e-3);
            obstacle_counts[s.obstacles.len()] += 1;
            high += s
                .obstacles
                .iter()
                .filter(|o| o.kind == ObstacleKind::High)
                .count();
            // Round trip through TOML.
            let back = Scenario::from_toml(&s.to_toml(), &s.name).unwrap();
            assert_eq!(&back, s);
        }
        // Every obstacle count occurs, and both kinds.
        assert!(
            obstacle_counts.iter().all(|&n| n > 10),
            "{obstacle_counts:?}"
        );
        assert!(high > 50);
        // Every class occurs.
        for c in LayoutClass::ALL {
            let n = all.iter().filter(|s| classify(s) == c).count();
            assert!(n > 20, "{}: {n}", c.label());
        }
    }

    #[test]
    fn same_seed_same_scenarios() {
        let p = RandomParams::default();
        assert_eq!(random_scenarios(7, 20, &p), random_scenarios(7, 20, &p));
        assert_ne!(random_scenario(7, 0, &p), random_scenario(8, 0, &p));
        assert_ne!(random_scenario(7, 0, &p), random_scenario(7, 1, &p));
        assert_eq!(random_scenario(7, 5, &p), random_scenarios(7, 6, &p)[5]);
    }
}
