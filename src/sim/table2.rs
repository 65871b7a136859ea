//! The paper's Table II experiment: 3 obstacle conditions × 3 start
//! positions × 3 start orientations, in our reconstruction of Fig. 5's room.
//!
//! Purpose: the 27 cases as ready-to-run [`Scenario`]s, each with the
//! paper's outcome (○ succeeded / × failed) beside it, so the simulator can
//! print its own outcomes and the agreement count.
//!
//! Reconstruction (reasoning and drawing in `docs/table2-room.md`): the
//! speaker at the origin of the paper's coordinates, the start positions
//! `p1 = [1.8, 1.8]`, `p2 = [1.8, 1.2]`, `p3 = [1.8, 0.6]` m, a 1.02 × 0.30 m
//! box across the way (removed for "none", `low` or `high` otherwise). The
//! start orientation σ is measured clockwise from the −x axis: heading
//! `= 180° − σ` (REP-103, CCW from +x). So at σ = 0 the speaker is ahead-left
//! (45° at p1: the start ITD of the paper's Fig. 8 is non-zero), and at
//! σ = 90° it is behind-left, where a right turn loses it (the paper's
//! explanation of the σ = 90° failures).
//!
//! Invariants: [`table2_cases`] returns the cases in the paper's order (rows
//! 1–9, then σ = 0, 45, 90) and every scenario validates.

use super::scenario::Scenario;
use super::world::ObstacleKind;
use serde::{Deserialize, Serialize};

/// The obstacle condition of a row of Table II.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleCondition {
    /// (a1) no obstacle.
    None,
    /// (a2) an obstacle that blocks motion (and infrared), not sound.
    Low,
    /// (a3) an obstacle that blocks motion, infrared and sound.
    High,
}

impl ObstacleCondition {
    /// The label used in case names and JSON: "none", "low", "high".
    pub fn label(self) -> &'static str {
        match self {
            ObstacleCondition::None => "none",
            ObstacleCondition::Low => "low",
            ObstacleCondition::High => "high",
        }
    }
}

/// The start positions p1, p2, p3, m.
pub const POSITIONS_M: [[f64; 2]; 3] = [[1.8, 1.8], [1.8, 1.2], [1.8, 0.6]];

/// The start orientations σ, degrees.
pub const SIGMAS_DEG: [f64; 3] = [0.0, 45.0, 90.0];

/// The obstacle conditions in the table's order.
pub(crate) const CONDITIONS: [ObstacleCondition; 3] = [
    ObstacleCondition::None,
    ObstacleCondition::Low,
    ObstacleCondition::High,
];

/// Table II as printed: `PAPER[row][sigma]`, rows 1–9 (none p1–p3, low
/// p1–p3, high p1–p3), σ = 0, 45, 90; true = ○ (succeeded).
pub(crate) const PAPER: [[bool; 3]; 9] = [
    [true, true, true],
    [true, true, true],
    [true, true, true],
    [true, true, true],
    [true, true, true],
    [false, false, false],
    [true, true, false],
    [true, true, false],
    [true, false, false],
];

/// One case of Table II.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2Case {
    /// Row number 1–9.
    pub row: usize,
    /// Obstacle condition.
    pub obstacle: ObstacleCondition,
    /// Start position index 1–3 (p1, p2, p3).
    pub position: usize,
    /// Start position, m.
    pub start_m: [f64; 2],
    /// Start orientation σ, degrees.
    pub sigma_deg: f64,
    /// The paper's outcome: true = ○.
    pub paper_success: bool,
    /// The runnable scenario (named [`case_name`]).
    pub scenario: Scenario,
}

/// The base scenario of all cases (`config/scenarios/table2.toml`).
pub(crate) fn table2_base() -> Scenario {
    Scenario::from_toml(
        include_str!("../../config/scenarios/table2.toml"),
        "config/scenarios/table2.toml",
    )
    .expect("the embedded table2 scenario is valid (checked by the tests)")
}

/// Heading for a start orientation σ: `180° − σ`, radians in (−π, π].
pub fn heading_for_sigma_rad(sigma_deg: f64) -> f64 {
    crate::controller::fade::wrap_angle((180.0 - sigma_deg).to_radians())
}

/// The name of a case: `table2-<none|low|high>-p<1..3>-s<σ>`.
pub(crate) fn case_name(obstacle: ObstacleCondition, position: usize, sigma_deg: f64) -> String {
    format!("table2-{}-p{position}-s{sigma_deg:.0}", obstacle.label())
}

/// The 27 cases, rows 1–9 then σ = 0, 45, 90.
pub fn table2_cases() -> [Table2Case; 27] {
    let base = table2_base();
    std::array::from_fn(|k| {
        let (row, col) = (k / 3, k % 3);
        let obstacle = CONDITIONS[row / 3];
        let position = row % 3 + 1;
        let start_m = POSITIONS_M[row % 3];
        let sigma_deg = SIGMAS_DEG[col];
        let mut s = base.clone();
        s.name = case_name(obstacle, position, sigma_deg);
        s.description = format!(
            "Table II row {}: obstacle {}, p{position} = [{}, {}] m, sigma = {sigma_deg} deg",
            row + 1,
            obstacle.label(),
            start_m[0],
            start_m[1]
        );
        s.robot.position_m = start_m;
        s.robot.heading_deg = 180.0 - sigma_deg;
        match obstacle {
            ObstacleCondition::None => s.obstacles.clear(),
            ObstacleCondition::Low => s
                .obstacles
                .iter_mut()
                .for_each(|o| o.kind = ObstacleKind::Low),
            ObstacleCondition::High => {
                s.obstacles
                    .iter_mut()
                    .for_each(|o| o.kind = ObstacleKind::High);
            }
        }
        Table2Case {
            row: row + 1,
            obstacle,
            position,
            start_m,
            sigma_deg,
            paper_success: PAPER[row][col],
            scenario: s,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Validate;
    use crate::sim::paths::{SoundPaths, TapKind, TapList};
    use crate::sim::world::Medium;

    #[test]
    fn twenty_seven_valid_cases_in_paper_order() {
        let cases = table2_cases();
        assert_eq!(cases.iter().filter(|c| c.paper_success).count(), 20);
        for c in &cases {
            let mut v = crate::config::Validator::default();
            c.scenario.validate(&mut v);
            assert!(v.into_errors().is_empty(), "{}", c.scenario.name);
            let w = c.scenario.world().unwrap();
            // A 0.3 m body fits at every start.
            c.scenario.check_start(&w, 0.3).unwrap();
            let want_obstacles = usize::from(c.obstacle != ObstacleCondition::None);
            assert_eq!(w.user_obstacles().len(), want_obstacles);
        }
        assert_eq!(cases[0].scenario.name, "table2-none-p1-s0");
        assert_eq!(cases[17].scenario.name, "table2-low-p3-s90");
        assert!(!cases[17].paper_success);
        assert_eq!(cases[23].scenario.name, "table2-high-p2-s90");
        assert_eq!(cases[25].scenario.name, "table2-high-p3-s45");
        assert!(!cases[25].paper_success && cases[24].paper_success);
        // Names are unique.
        let mut names: Vec<_> = cases.iter().map(|c| c.scenario.name.clone()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 27);
    }

    #[test]
    fn headings_follow_sigma() {
        assert!((heading_for_sigma_rad(0.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!((heading_for_sigma_rad(90.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let c = &table2_cases()[1];
        assert!((c.scenario.start_pose().heading_rad - 135f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn reconstruction_has_the_properties_the_paper_implies() {
        let cases = table2_cases();
        let high = cases[18].scenario.world().unwrap();
        let low = cases[9].scenario.world().unwrap();
        let speaker = high.speaker().position;
        for (i, p) in POSITIONS_M.iter().enumerate() {
            let p = crate::sim::Vec2::from_array(*p);
            // The high box shadows the speaker from every start; the low
            // one does not; the box blocks the straight drive in both.
            assert!(!high.line_of_sight(p, speaker, Medium::Sound), "p{}", i + 1);
            assert!(low.line_of_sight(p, speaker, Medium::Sound));
            assert!(!low.line_of_sight(p, speaker, Medium::Motion));
        }
        // From p1 the shorter way round is the upper-left end: the sound
        // comes from the right of the line to the speaker (a right turn).
        // It bends round both corners of that end: the back one (0.476,
        // 0.900) and the front one (0.688, 1.112).
        let paths = SoundPaths::new(&high, cases[18].scenario.path_params()).unwrap();
        let mut taps = TapList::new();
        let p1 = crate::sim::Vec2::new(1.8, 1.8);
        paths.compute(p1, &mut taps);
        let first = taps.as_slice()[0];
        assert_eq!(first.kind, TapKind::Diffracted);
        let back = crate::sim::Vec2::new(0.4757, 0.9000);
        let front = crate::sim::Vec2::new(0.6879, 1.1121);
        let via = speaker.dist(back) + back.dist(front) + front.dist(p1);
        assert!(
            (first.length_m - via).abs() < 1e-3,
            "{} vs {via}",
            first.length_m
        );
        let to_speaker = speaker - p1;
        let to_corner = front - p1;
        assert!(
            to_speaker.cross(to_corner) < 0.0,
            "the corner is right of the speaker"
        );
        // Behind the high box at p1, the reflections from the left wall
        // (image (−1.4, 0), behind-left for σ = 90°) and from the top wall
        // (image (0, 5.4), ahead-left for σ = 90°) are both louder than the
        // sound bent round the box.
        let gain_of = |wall| {
            taps.as_slice()
                .iter()
                .find(|t| t.kind == TapKind::Reflected { wall, order: 1 })
                .map_or(0.0, |t| t.gain)
        };
        let bent = taps
            .as_slice()
            .iter()
            .filter(|t| t.kind == TapKind::Diffracted)
            .map(|t| t.gain)
            .fold(0.0, f64::max);
        assert!(
            gain_of(3) > gain_of(2) && gain_of(2) > bent,
            "{:?}",
            taps.as_slice()
        );
        // From p3 the straight line to the speaker passes 7.5 cm from the
        // box's lower-right corner, inside the box: the corner is in the
        // robot's way, dead ahead.
        let corner = crate::sim::Vec2::new(1.4091, 0.3909);
        let p3 = crate::sim::Vec2::new(1.8, 0.6);
        let seg = crate::sim::Segment::new(p3, speaker);
        let off = seg.distance_to(corner);
        assert!((off - 0.075).abs() < 0.002, "{off}");
    }
}
