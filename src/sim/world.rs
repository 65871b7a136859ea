//! The simulated world: a room, its obstacles and the speaker.
//!
//! Purpose: answer the geometric questions the simulator asks every step —
//! where does an infrared ray hit, how close is the robot body to anything
//! solid, does a straight line between two points carry sound.
//!
//! Model (the paper's section 4, Fig. 6):
//! - The room is a simple polygon; its walls block motion, infrared and sound.
//! - Each obstacle is a simple polygon of kind [`ObstacleKind::Low`] (blocks
//!   motion and infrared, not sound: the paper's (a2)) or
//!   [`ObstacleKind::High`] (blocks motion, infrared and sound: (a3)).
//! - The speaker is a point source with a level in dB SPL at 1 m. It may have
//!   a solid body (a regular 12-gon of `body_radius_m`), which then acts as a
//!   low obstacle: it blocks motion and infrared but not its own sound.
//!
//! Algorithm: everything is a linear scan over a handful of polygons, each
//! with a bounding-circle early-out; ray casts take the nearest edge hit.
//!
//! Invariants: a [`World`] returned by [`World::new`] has every obstacle
//! inside the room, the speaker strictly inside the room and outside every
//! obstacle. Queries never allocate.

use super::SimError;
use super::geometry::{Polygon, Vec2};
use serde::{Deserialize, Serialize};

/// What an obstacle blocks besides motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    /// Blocks motion and infrared, not sound (the paper's (a2)).
    Low,
    /// Blocks motion, infrared and sound (the paper's (a3)).
    High,
}

/// What a query is about: each thing in the world blocks some of these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Medium {
    /// The robot body: walls and all obstacles.
    Motion,
    /// Infrared rays: walls and all obstacles.
    Infrared,
    /// Sound: walls and high obstacles.
    Sound,
}

impl ObstacleKind {
    /// Whether this kind of obstacle blocks `medium`.
    pub(crate) fn blocks(self, medium: Medium) -> bool {
        match medium {
            Medium::Motion | Medium::Infrared => true,
            Medium::Sound => self == ObstacleKind::High,
        }
    }
}

/// A polygonal obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Low or high.
    pub kind: ObstacleKind,
    /// Its footprint.
    pub polygon: Polygon,
}

/// The sound source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speaker {
    /// Position in the world frame, m.
    pub position: Vec2,
    /// Sound pressure level at 1 m, dB re 20 µPa (the paper: 80 dB noise).
    pub level_db: f64,
    /// Radius of the speaker's solid body, m; 0 for a point that nothing
    /// collides with.
    pub body_radius_m: f64,
}

impl Speaker {
    #[cfg(test)]
    /// RMS sound pressure at 1 m, Pa: `20 µPa · 10^(level/20)`.
    pub(crate) fn pressure_at_1m_pa(&self) -> f64 {
        20e-6 * 10f64.powf(self.level_db / 20.0)
    }
}

/// What a ray or a clearance query found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// A wall of the room.
    Wall,
    /// Obstacle number `i` of the scenario's obstacles
    /// ([`World::user_obstacles`]).
    Obstacle(usize),
    /// The speaker's solid body (stored as the last of
    /// [`World::obstacles`]).
    Speaker,
}

impl Target {
    /// "wall", "speaker" or "obstacle N" (N counted from 0 in the
    /// scenario's `[[obstacles]]`).
    pub(crate) fn label(self) -> String {
        match self {
            Target::Wall => "wall".into(),
            Target::Speaker => "speaker".into(),
            Target::Obstacle(i) => format!("obstacle {i}"),
        }
    }
}

/// The nearest hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance from the ray's origin, m.
    pub distance_m: f64,
    /// What was hit.
    pub target: Target,
}

/// The room, its obstacles and the speaker.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    room: Polygon,
    obstacles: Vec<Obstacle>,
    speaker: Speaker,
    /// Obstacles given by the scenario (the speaker body, if any, follows).
    user_obstacles: usize,
}

/// Vertices of the speaker body polygon.
const SPEAKER_BODY_SIDES: usize = 12;

impl World {
    /// Builds and checks a world.
    pub(crate) fn new(
        room: Polygon,
        obstacles: Vec<Obstacle>,
        speaker: Speaker,
    ) -> Result<World, SimError> {
        let finite = speaker.position.is_finite()
            && speaker.level_db.is_finite()
            && speaker.body_radius_m.is_finite()
            && speaker.body_radius_m >= 0.0;
        if !finite {
            return Err(SimError::Geometry("speaker values must be finite".into()));
        }
        if !room.contains(speaker.position)
            || room.boundary_distance(speaker.position) <= speaker.body_radius_m
        {
            return Err(SimError::Geometry(
                "the speaker (with its body) must be strictly inside the room".into(),
            ));
        }
        for (i, o) in obstacles.iter().enumerate() {
            if o.polygon.vertices().iter().any(|&v| !room.contains(v))
                || o.polygon
                    .edges()
                    .any(|e| room.segment_enters(e.a, e.b, false))
            {
                return Err(SimError::Geometry(format!(
                    "obstacle {i} is not inside the room"
                )));
            }
            if o.polygon.signed_distance(speaker.position) <= speaker.body_radius_m {
                return Err(SimError::Geometry(format!(
                    "the speaker is inside or touching obstacle {i}"
                )));
            }
        }
        let user_obstacles = obstacles.len();
        let mut obstacles = obstacles;
        if speaker.body_radius_m > 0.0 {
            let verts = (0..SPEAKER_BODY_SIDES)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / SPEAKER_BODY_SIDES as f64;
                    speaker.position + Vec2::from_angle(a) * speaker.body_radius_m
                })
                .collect();
            obstacles.push(Obstacle {
                kind: ObstacleKind::Low,
                polygon: Polygon::new(verts)?,
            });
        }
        Ok(World {
            room,
            obstacles,
            speaker,
            user_obstacles,
        })
    }

    /// The room polygon (its edges are the walls).
    pub fn room(&self) -> &Polygon {
        &self.room
    }

    /// All obstacles, the speaker's body (if any) last.
    pub(crate) fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The obstacles the scenario gave, without the speaker's body.
    pub fn user_obstacles(&self) -> &[Obstacle] {
        &self.obstacles[..self.user_obstacles]
    }

    /// The speaker.
    pub fn speaker(&self) -> &Speaker {
        &self.speaker
    }

    /// What obstacle index `i` of [`World::obstacles`] is.
    fn target_of(&self, i: usize) -> Target {
        if i < self.user_obstacles {
            Target::Obstacle(i)
        } else {
            Target::Speaker
        }
    }

    /// Nearest hit along the ray `origin + t·dir_unit`, `t ∈ [0, max_m]`,
    /// against the walls and every obstacle that blocks `medium`.
    pub(crate) fn ray_cast(
        &self,
        origin: Vec2,
        dir_unit: Vec2,
        max_m: f64,
        medium: Medium,
    ) -> Option<RayHit> {
        let mut best = self.room.ray_cast(origin, dir_unit, max_m).map(|d| RayHit {
            distance_m: d,
            target: Target::Wall,
        });
        for (i, o) in self.obstacles.iter().enumerate() {
            if !o.kind.blocks(medium) {
                continue;
            }
            let limit = best.map_or(max_m, |b| b.distance_m);
            // Bounding-circle early-out: the circle is behind, or beyond the
            // current best, or off the ray's line.
            let c = o.polygon.bound_center() - origin;
            let along = c.dot(dir_unit);
            let r = o.polygon.bound_radius();
            if along + r < 0.0 || along - r > limit || c.cross(dir_unit).abs() > r {
                continue;
            }
            if let Some(d) = o.polygon.ray_cast(origin, dir_unit, limit) {
                best = Some(RayHit {
                    distance_m: d,
                    target: self.target_of(i),
                });
            }
        }
        best
    }

    /// Clearance of a circle of `radius_m` at `center` from everything that
    /// blocks motion: the smallest gap to a wall or obstacle boundary, m.
    /// Negative when the circle overlaps something (its centre inside an
    /// obstacle or outside the room gives minus the depth plus the radius).
    pub fn clearance(&self, center: Vec2, radius_m: f64) -> (f64, Target) {
        let wall = -self.room.signed_distance(center) - radius_m;
        let mut best = (wall, Target::Wall);
        for (i, o) in self.obstacles.iter().enumerate() {
            let bound = center.dist(o.polygon.bound_center()) - o.polygon.bound_radius() - radius_m;
            if bound >= best.0 {
                continue;
            }
            let gap = o.polygon.signed_distance(center) - radius_m;
            if gap < best.0 {
                best = (gap, self.target_of(i));
            }
        }
        best
    }

    #[cfg(test)]
    /// Whether a body circle at `center` overlaps a wall or obstacle
    /// (touching, zero clearance, is not a collision).
    pub(crate) fn collides(&self, center: Vec2, radius_m: f64) -> bool {
        self.clearance(center, radius_m).0 < 0.0
    }

    /// Whether the straight segment `a → b` is free of everything that
    /// blocks `medium`: it neither leaves the room nor runs through the
    /// inside of a blocking obstacle (touching a corner is allowed).
    pub(crate) fn line_of_sight(&self, a: Vec2, b: Vec2, medium: Medium) -> bool {
        if self.room.segment_enters(a, b, false) {
            return false;
        }
        !self
            .obstacles
            .iter()
            .filter(|o| o.kind.blocks(medium))
            .any(|o| segment_near_bound(a, b, &o.polygon) && o.polygon.segment_enters(a, b, true))
    }
}

/// Whether the segment comes within the polygon's bounding circle.
pub(crate) fn segment_near_bound(a: Vec2, b: Vec2, p: &Polygon) -> bool {
    super::geometry::Segment::new(a, b).distance_to(p.bound_center()) <= p.bound_radius() + 1e-9
}

/// The tests' standard world: a 4 × 3 room, a 1 × 1 box of `kind` at
/// [2, 3] × [1, 2], a point speaker at (0.5, 0.5).
#[cfg(test)]
pub(crate) fn test_box_room(kind: ObstacleKind) -> World {
    World::new(
        Polygon::rect(0.0, 0.0, 4.0, 3.0).expect("valid"),
        vec![Obstacle {
            kind,
            polygon: Polygon::rect(2.0, 1.0, 3.0, 2.0).expect("valid"),
        }],
        Speaker {
            position: Vec2::new(0.5, 0.5),
            level_db: 80.0,
            body_radius_m: 0.0,
        },
    )
    .expect("valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(kind: ObstacleKind) -> World {
        test_box_room(kind)
    }

    #[test]
    fn ray_hits_obstacle_before_wall_for_infrared() {
        let w = world(ObstacleKind::Low);
        let h = w
            .ray_cast(
                Vec2::new(1.0, 1.5),
                Vec2::new(1.0, 0.0),
                10.0,
                Medium::Infrared,
            )
            .unwrap();
        assert!((h.distance_m - 1.0).abs() < 1e-12);
        assert_eq!(h.target, Target::Obstacle(0));
        // Above the box: the far wall at x = 4.
        let h = w
            .ray_cast(
                Vec2::new(1.0, 2.5),
                Vec2::new(1.0, 0.0),
                10.0,
                Medium::Infrared,
            )
            .unwrap();
        assert!((h.distance_m - 3.0).abs() < 1e-12);
        assert_eq!(h.target, Target::Wall);
        // Range-limited.
        assert!(
            w.ray_cast(
                Vec2::new(1.0, 2.5),
                Vec2::new(1.0, 0.0),
                2.0,
                Medium::Infrared
            )
            .is_none()
        );
        // Sound passes a low obstacle and stops at the wall.
        let h = w
            .ray_cast(
                Vec2::new(1.0, 1.5),
                Vec2::new(1.0, 0.0),
                10.0,
                Medium::Sound,
            )
            .unwrap();
        assert_eq!(h.target, Target::Wall);
        assert!((h.distance_m - 3.0).abs() < 1e-12);
        // A diagonal ray: from (1, 0.5) at 45° hits the box's bottom-left
        // corner region: y = 1 at x = 1.5 is left of the box, then x = 2 at
        // y = 1.5, the left face, at t = √2.
        let d = Vec2::new(1.0, 1.0) * (1.0 / 2f64.sqrt());
        let h = w
            .ray_cast(Vec2::new(1.0, 0.5), d, 10.0, Medium::Infrared)
            .unwrap();
        assert!((h.distance_m - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn clearance_and_collision() {
        let w = world(ObstacleKind::High);
        let r = 0.3;
        // 0.5 m left of the box face: clearance 0.2.
        let (c, t) = w.clearance(Vec2::new(1.5, 1.5), r);
        assert!((c - 0.2).abs() < 1e-12, "{c}");
        assert_eq!(t, Target::Obstacle(0));
        // Near the bottom wall: 0.4 from it, clearance 0.1.
        let (c, t) = w.clearance(Vec2::new(1.0, 0.4), r);
        assert!((c - 0.1).abs() < 1e-12);
        assert_eq!(t, Target::Wall);
        // Diagonal to the corner (2, 1) from (1.7, 0.6): distance 0.5.
        let (c, _) = w.clearance(Vec2::new(1.7, 0.6), r);
        assert!((c - 0.2).abs() < 1e-12);
        assert!(!w.collides(Vec2::new(1.7, 0.6), r));
        // Overlapping the face by 0.1.
        let (c, _) = w.clearance(Vec2::new(1.8, 1.5), r);
        assert!((c + 0.1).abs() < 1e-12);
        assert!(w.collides(Vec2::new(1.8, 1.5), r));
        // Centre inside the box: depth 0.5 plus the radius.
        let (c, _) = w.clearance(Vec2::new(2.5, 1.5), r);
        assert!((c + 0.8).abs() < 1e-12);
        // Outside the room.
        assert!(w.collides(Vec2::new(-0.1, 1.5), r));
        // Exactly touching is not a collision.
        assert!(!w.collides(Vec2::new(1.7, 1.5), r));
    }

    #[test]
    fn line_of_sight_depends_on_medium_and_kind() {
        let low = world(ObstacleKind::Low);
        let high = world(ObstacleKind::High);
        let (a, b) = (Vec2::new(0.5, 1.5), Vec2::new(3.5, 1.5));
        assert!(low.line_of_sight(a, b, Medium::Sound));
        assert!(!low.line_of_sight(a, b, Medium::Infrared));
        assert!(!high.line_of_sight(a, b, Medium::Sound));
        // Passing above the box.
        assert!(high.line_of_sight(Vec2::new(0.5, 2.5), Vec2::new(3.5, 2.5), Medium::Sound));
        // Grazing its corner (2, 2).
        assert!(high.line_of_sight(
            Vec2::new(1.0, 3.0 - 1e-3),
            Vec2::new(2.0, 2.0),
            Medium::Sound
        ));
    }

    #[test]
    fn invalid_worlds_are_rejected() {
        let room = Polygon::rect(0.0, 0.0, 4.0, 3.0).unwrap();
        let spk = |x, y| Speaker {
            position: Vec2::new(x, y),
            level_db: 80.0,
            body_radius_m: 0.1,
        };
        assert!(World::new(room.clone(), vec![], spk(5.0, 1.0)).is_err());
        assert!(World::new(room.clone(), vec![], spk(0.05, 1.0)).is_err());
        let outside = Obstacle {
            kind: ObstacleKind::Low,
            polygon: Polygon::rect(3.5, 1.0, 4.5, 2.0).unwrap(),
        };
        assert!(World::new(room.clone(), vec![outside], spk(1.0, 1.0)).is_err());
        let around = Obstacle {
            kind: ObstacleKind::High,
            polygon: Polygon::rect(0.5, 0.5, 1.5, 1.5).unwrap(),
        };
        let e = World::new(room.clone(), vec![around], spk(1.0, 1.0)).unwrap_err();
        assert!(e.to_string().contains("obstacle 0"), "{e}");
        let mut s = spk(1.0, 1.0);
        s.level_db = f64::NAN;
        assert!(World::new(room, vec![], s).is_err());
    }

    #[test]
    fn speaker_body_blocks_motion_and_infrared_not_sound() {
        let w = World::new(
            Polygon::rect(0.0, 0.0, 4.0, 3.0).unwrap(),
            vec![],
            Speaker {
                position: Vec2::new(2.0, 1.5),
                level_db: 80.0,
                body_radius_m: 0.2,
            },
        )
        .unwrap();
        assert_eq!(w.obstacles().len(), 1);
        assert!(w.user_obstacles().is_empty());
        let h = w
            .ray_cast(
                Vec2::new(0.5, 1.5),
                Vec2::new(1.0, 0.0),
                5.0,
                Medium::Infrared,
            )
            .unwrap();
        // The 12-gon has a vertex on the +x/−x axis: hit at 1.5 − 0.2.
        assert!((h.distance_m - 1.3).abs() < 1e-9, "{}", h.distance_m);
        assert_eq!(h.target, Target::Speaker);
        assert!(w.collides(Vec2::new(2.4, 1.5), 0.25));
        assert_eq!(w.clearance(Vec2::new(2.4, 1.5), 0.25).1, Target::Speaker);
        assert_eq!(Target::Speaker.label(), "speaker");
        assert!(w.line_of_sight(Vec2::new(0.5, 1.5), Vec2::new(2.0, 1.5), Medium::Sound));
        assert!((w.speaker().pressure_at_1m_pa() - 0.2).abs() < 1e-12);
    }
}
