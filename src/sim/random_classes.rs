//! Layout classes of the richer random benchmark:
//! `simulate --random N --class C`.
//!
//! Purpose: rooms of the kinds real rooms have, beside the project's own
//! generator (`mixed`, [`super::random`]): each class stresses one way a
//! reactive controller fails.
//!
//! Classes (all sizes uniform in the ranges given; every bar is a rotated
//! rectangle 0.1–0.2 m thick, high — it shadows the sound — with
//! probability 1/2):
//! - `concave`: a U (base and two arms) or an L (base and one arm) whose
//!   opening of 1.0–1.7 m and arms of 0.8–1.4 m face the robot; the speaker
//!   0.7–1.2 m behind the base; the start in front of the mouth, up to the
//!   arms' depth inside it;
//! - `corridor`: two parallel bars 2.5–4 m long, 0.9–1.4 m apart; the start
//!   inside one end, the speaker 0.6–1.2 m beyond the other;
//! - `wall-gap`: a wall across the whole room with one gap of 0.8–1.2 m;
//!   the start on one side, the speaker on the other;
//! - `clutter`: 4–7 boxes of 0.3–0.9 m × 0.1–0.5 m with passages of 0.8 m;
//! - `model-error`: the mixed generator's layout with the true plant off the
//!   nominal one: mass and inertia × 0.7–1.3, each wheel radius × 0.97–1.03,
//!   a constant force of up to 2 N and torque of up to 0.3 N·m, infrared
//!   dropout up to 10 %.
//! - `reverberant`: the mixed generator's layout in a
//!   reverberant room: RT60 0.2–0.8 s, height 2.4–3.0 m, first-order
//!   image sources and the diffuse tail beyond them ([`super::reverb`]).
//!
//! Solvability: every layout is checked by [`super::shortest`] on the true
//! map: a path must exist for a circle of body radius + 0.05 m from the
//! start to within r_s of the speaker, and the start must be clear by
//! 0.15 m. A draw that fails is redrawn (a fresh sub-stream), at most
//! [`ATTEMPTS`] times; then the class reports that its constraints cannot
//! be met ([`ClassError::Unsolvable`]).
//!
//! Invariants: the same `(class, seed, index, params)` gives the same
//! scenario; every scenario returned validates and is solvable.

use super::geometry::{Polygon, Vec2};
use super::random::{RandomParams, random_scenario};
use super::rng::Stream;
use super::scenario::{ObstacleSpec, RectSpec, Scenario};
use super::world::ObstacleKind;

/// Redraws of one layout at most.
pub(crate) const ATTEMPTS: u64 = 64;
/// Margin of the solvability check beyond the body, m.
pub(crate) const SOLVABLE_MARGIN_M: f64 = 0.05;
/// Cell of the solvability and shortest-path grid, m.
pub(crate) const PATH_CELL_M: f64 = 0.025;

/// A layout class of `--class`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum RandomClass {
    /// The project's own generator (0–3 convex boxes).
    Mixed,
    /// U and L shapes opening towards the robot.
    Concave,
    /// A corridor.
    Corridor,
    /// A wall with one gap.
    WallGap,
    /// 4–7 boxes.
    Clutter,
    /// The mixed layouts with plant errors and infrared dropout.
    ModelError,
    /// The mixed layouts in reverberant rooms.
    Reverberant,
}

/// Why a class could not give a scenario.
#[derive(Debug, thiserror::Error, PartialEq)]
pub(crate) enum ClassError {
    /// Not a class name.
    #[error(
        "unknown --class `{0}`: expected one of mixed, concave, corridor, wall-gap, clutter, model-error, reverberant"
    )]
    Unknown(String),
    /// No solvable layout within the attempts.
    #[error(
        "class `{class}`: no solvable layout for seed {seed} index {index} in {ATTEMPTS} attempts (its constraints cannot be met)"
    )]
    Unsolvable {
        /// The class.
        class: &'static str,
        /// The seed.
        seed: u64,
        /// The index.
        index: u64,
    },
}

impl RandomClass {
    /// Every class, in report order.
    pub(crate) const ALL: [RandomClass; 7] = [
        RandomClass::Mixed,
        RandomClass::Concave,
        RandomClass::Corridor,
        RandomClass::WallGap,
        RandomClass::Clutter,
        RandomClass::ModelError,
        RandomClass::Reverberant,
    ];

    /// The class's name on the command line.
    pub(crate) fn label(self) -> &'static str {
        match self {
            RandomClass::Mixed => "mixed",
            RandomClass::Concave => "concave",
            RandomClass::Corridor => "corridor",
            RandomClass::WallGap => "wall-gap",
            RandomClass::Clutter => "clutter",
            RandomClass::ModelError => "model-error",
            RandomClass::Reverberant => "reverberant",
        }
    }
}

impl std::str::FromStr for RandomClass {
    type Err = ClassError;
    fn from_str(s: &str) -> Result<RandomClass, ClassError> {
        RandomClass::ALL
            .into_iter()
            .find(|c| c.label() == s)
            .ok_or_else(|| ClassError::Unknown(s.to_string()))
    }
}

/// Stream numbers of the class generators (clear of the mixed generator's).
const CLASS_STREAM_BASE: u64 = 3 << 40;

/// Scenario `index` of `seed` in `class`, named `<class>-<seed>-<index>`;
/// `r_s_m` is the target distance the solvability check uses.
pub(crate) fn class_scenario(
    class: RandomClass,
    seed: u64,
    index: u64,
    p: &RandomParams,
    r_s_m: f64,
) -> Result<Scenario, ClassError> {
    for attempt in 0..ATTEMPTS {
        let stream = CLASS_STREAM_BASE
            .wrapping_add((class as u64) << 32)
            .wrapping_add(index.wrapping_mul(ATTEMPTS))
            .wrapping_add(attempt);
        let mut rng = Stream::new(seed, stream);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        let s = match class {
            RandomClass::Mixed => Some(random_scenario(seed, index, p)),
            RandomClass::ModelError => Some(model_error(random_scenario(seed, index, p), &mut u)),
            RandomClass::Concave => concave(&mut u, p),
            RandomClass::Corridor => corridor(&mut u, p),
            RandomClass::WallGap => wall_gap(&mut u, p),
            RandomClass::Clutter => clutter(seed, index, attempt, p),
            RandomClass::Reverberant => Some(reverberant(random_scenario(seed, index, p), &mut u)),
        };
        let Some(mut s) = s else { continue };
        s.name = format!("{}-{seed}-{index}", class.label());
        s.description = format!("{} layout {index} of seed {seed}", class.label());
        s.seed = (seed ^ index) & (i64::MAX as u64);
        if solvable(&s, p, r_s_m) {
            return Ok(s);
        }
        if matches!(
            class,
            RandomClass::Mixed | RandomClass::ModelError | RandomClass::Reverberant
        ) {
            // The mixed generator is fixed per (seed, index).
            break;
        }
    }
    Err(ClassError::Unsolvable {
        class: class.label(),
        seed,
        index,
    })
}

/// Whether `s` validates, its start is clear and a path exists for the body
/// with [`SOLVABLE_MARGIN_M`] to within `r_s_m` of the speaker.
pub(crate) fn solvable(s: &Scenario, p: &RandomParams, r_s_m: f64) -> bool {
    let mut v = crate::config::Validator::default();
    crate::config::Validate::validate(s, &mut v);
    if !v.into_errors().is_empty() {
        return false;
    }
    let Ok(w) = s.world() else { return false };
    if !s
        .check_start(&w, p.body_radius_m)
        .is_ok_and(|c| c >= p.start_clearance_m)
    {
        return false;
    }
    let start = Vec2::from_array(s.robot.position_m);
    let goal = Vec2::from_array(s.speaker.position_m);
    super::shortest::shortest_path(
        &w,
        start,
        goal,
        r_s_m,
        p.body_radius_m + SOLVABLE_MARGIN_M,
        PATH_CELL_M,
    )
    .is_some()
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// A bar from `a` to `b` (its centre line) of `thick_m`.
fn bar(name: String, a: Vec2, b: Vec2, thick_m: f64, high: bool) -> ObstacleSpec {
    let c = Vec2::new((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
    let angle = (b.y - a.y).atan2(b.x - a.x).to_degrees().rem_euclid(180.0);
    ObstacleSpec {
        name,
        kind: if high {
            ObstacleKind::High
        } else {
            ObstacleKind::Low
        },
        vertices_m: Vec::new(),
        rect: Some(RectSpec {
            center_m: [r3(c.x), r3(c.y)],
            size_m: [r3(a.dist(b) + thick_m), r3(thick_m)],
            angle_deg: r3(angle),
        }),
    }
}

fn room(u: &mut impl FnMut(f64, f64) -> f64, lo: f64, hi: f64) -> (f64, f64, Scenario) {
    let (w, h) = (u(lo, hi), u(lo, hi));
    let mut s = Scenario::default();
    s.room.walls_m = vec![[0.0, 0.0], [r3(w), 0.0], [r3(w), r3(h)], [0.0, r3(h)]];
    (r3(w), r3(h), s)
}

fn place(s: &mut Scenario, start: Vec2, heading_deg: f64, speaker: Vec2, p: &RandomParams) {
    s.robot.position_m = [r3(start.x), r3(start.y)];
    s.robot.heading_deg = r3(heading_deg);
    s.speaker.position_m = [r3(speaker.x), r3(speaker.y)];
    s.speaker.body_radius_m = p.speaker_body_radius_m;
}

/// Every obstacle keeps `gap_m` from the room's walls.
fn inside(s: &Scenario, gap_m: f64) -> bool {
    let Ok(room) = Polygon::new(
        s.room
            .walls_m
            .iter()
            .map(|&v| Vec2::from_array(v))
            .collect(),
    ) else {
        return false;
    };
    s.obstacles.iter().all(|o| {
        o.polygon().is_ok_and(|poly| {
            poly.vertices()
                .iter()
                .all(|&v| -room.signed_distance(v) >= gap_m)
        })
    })
}

fn concave(u: &mut impl FnMut(f64, f64) -> f64, p: &RandomParams) -> Option<Scenario> {
    let (w, h, mut s) = room(u, 5.0, 7.0);
    let c = Vec2::new(u(1.5, w - 1.5), u(1.5, h - 1.5));
    let axis = u(-180.0, 180.0).to_radians();
    let (ax, ay) = (axis.cos(), axis.sin());
    let (nx, ny) = (-ay, ax);
    let opening = u(1.0, 1.7);
    let depth = u(0.8, 1.4);
    let thick = u(0.1, 0.2);
    let high = u(0.0, 1.0) < 0.5;
    let half = (opening + thick) / 2.0;
    let at = |along: f64, side: f64| {
        Vec2::new(c.x + ax * along + nx * side, c.y + ay * along + ny * side)
    };
    // The base at `c`, the arms towards −axis (the mouth faces the robot).
    s.obstacles.push(bar(
        "base".into(),
        at(0.0, -half),
        at(0.0, half),
        thick,
        high,
    ));
    let l_shape = u(0.0, 1.0) < 0.3;
    s.obstacles.push(bar(
        "arm1".into(),
        at(0.0, half),
        at(-depth, half),
        thick,
        high,
    ));
    if !l_shape {
        s.obstacles.push(bar(
            "arm2".into(),
            at(0.0, -half),
            at(-depth, -half),
            thick,
            high,
        ));
    }
    let speaker = at(u(0.7, 1.2), u(-0.4, 0.4));
    let start = at(-u(0.2 * depth, depth + 1.0), u(-0.3, 0.3) * opening);
    place(&mut s, start, u(-180.0, 180.0), speaker, p);
    inside(&s, p.passage_m).then_some(s)
}

fn corridor(u: &mut impl FnMut(f64, f64) -> f64, p: &RandomParams) -> Option<Scenario> {
    let (w, h, mut s) = room(u, 5.0, 7.0);
    let len = u(2.5, 4.0);
    let width = u(0.9, 1.4);
    let thick = u(0.1, 0.2);
    let high = u(0.0, 1.0) < 0.5;
    let axis = u(-180.0, 180.0).to_radians();
    let (ax, ay) = (axis.cos(), axis.sin());
    let (nx, ny) = (-ay, ax);
    let c = Vec2::new(u(1.0, w - 1.0), u(1.0, h - 1.0));
    let at = |along: f64, side: f64| {
        Vec2::new(c.x + ax * along + nx * side, c.y + ay * along + ny * side)
    };
    let half = (width + thick) / 2.0;
    s.obstacles.push(bar(
        "side1".into(),
        at(-len / 2.0, half),
        at(len / 2.0, half),
        thick,
        high,
    ));
    s.obstacles.push(bar(
        "side2".into(),
        at(-len / 2.0, -half),
        at(len / 2.0, -half),
        thick,
        high,
    ));
    let start = at(-len / 2.0 + u(0.3, 0.8), u(-0.1, 0.1) * width);
    let speaker = at(len / 2.0 + u(0.6, 1.2), u(-0.5, 0.5));
    place(&mut s, start, u(-180.0, 180.0), speaker, p);
    inside(&s, 0.3).then_some(s)
}

fn wall_gap(u: &mut impl FnMut(f64, f64) -> f64, p: &RandomParams) -> Option<Scenario> {
    let (w, h, mut s) = room(u, 4.0, 6.0);
    let across_x = u(0.0, 1.0) < 0.5;
    // Work in (a, b): the wall runs along b at a = a0, across the room.
    let (la, lb) = if across_x { (w, h) } else { (h, w) };
    let a0 = u(0.4 * la, 0.6 * la);
    let gap = u(0.8, 1.2);
    let g0 = u(0.3, lb - 0.3 - gap);
    let thick = u(0.1, 0.2);
    let high = u(0.0, 1.0) < 0.5;
    let pt = |a: f64, b: f64| {
        if across_x {
            Vec2::new(a, b)
        } else {
            Vec2::new(b, a)
        }
    };
    // Bars end 1 mm inside the walls: no passage at the ends.
    let e = thick / 2.0 + 0.001;
    s.obstacles
        .push(bar("wall1".into(), pt(a0, e), pt(a0, g0 - e), thick, high));
    s.obstacles.push(bar(
        "wall2".into(),
        pt(a0, g0 + gap + e),
        pt(a0, lb - e),
        thick,
        high,
    ));
    let start = pt(u(0.5, a0 - 0.9), u(0.5, lb - 0.5));
    let speaker = pt(u(a0 + 0.8, la - 0.6), u(0.6, lb - 0.6));
    place(&mut s, start, u(-180.0, 180.0), speaker, p);
    Some(s)
}

fn clutter(seed: u64, index: u64, attempt: u64, p: &RandomParams) -> Option<Scenario> {
    let q = RandomParams {
        room_size_m: [5.0, 7.0],
        min_obstacles: 4,
        max_obstacles: 7,
        obstacle_length_m: [0.3, 0.9],
        ..*p
    };
    // A fresh draw of the mixed generator per attempt.
    let s = random_scenario(seed ^ (attempt << 48) ^ (0xc1u64 << 56), index, &q);
    (s.obstacles.len() >= 4).then_some(s)
}

fn model_error(mut s: Scenario, u: &mut impl FnMut(f64, f64) -> f64) -> Scenario {
    s.plant.mass_scale = r3(u(0.7, 1.3));
    s.plant.inertia_scale = r3(u(0.7, 1.3));
    s.plant.wheel_radius_scale = [r3(u(0.97, 1.03)), r3(u(0.97, 1.03))];
    let (f, a) = (u(0.0, 2.0), u(-180.0, 180.0).to_radians());
    s.plant.disturbance_force_n = [r3(f * a.cos()), r3(f * a.sin())];
    s.plant.disturbance_torque_nm = r3(u(-0.3, 0.3));
    s.sensors.ir_dropout_prob = r3(u(0.0, 0.1));
    s
}

fn reverberant(mut s: Scenario, u: &mut impl FnMut(f64, f64) -> f64) -> Scenario {
    s.acoustics.rt60_s = Some(r3(u(0.2, 0.8)));
    s.acoustics.room_height_m = r3(u(2.4, 3.0));
    s
}

#[cfg(test)]
mod tests;
