//! The safety governor after the pilot: whatever the pilot asks
//! for, the wheels never get a setpoint from which the body could not stop
//! before something the infrared sensors report or the obstacle memory
//! holds.
//!
//! Purpose: the paper's controller (and any pilot) steers with soft
//! obstacle terms that cannot guarantee a stop — they decay over ~10 cm,
//! are capped by the sensors' 7 cm inset, and see nothing in the ±30° strip
//! ahead. The governor is the hard bound behind them: a physical
//! stopping-distance argument ([`governor`]), not a tuned heuristic.
//!
//! Algorithm, per control tick ([`Governor::limit`]):
//! 1. collect the obstacle points in the robot frame: each valid infrared
//!    reading `d` of sensor `i` is the point `p_i + d·b_i`, with the age of
//!    its measurement; then, with `[map]` on, the occupancy grid's occupied
//!    cells and guarded unknown cells near the body ([`crate::map`]), else
//!    each remembered point of the obstacle memory (what was seen
//!    and has left the beams, carried by odometry), with age 0;
//! 2. faces: a sensor whose hit slides along a surface as the robot moves
//!    has seen a face; the face is extended [`FACE_EXTENSION_M`] beyond the
//!    newest hit, the way it runs, so a wall met head-on — whose nearest
//!    part lies in the blind strip between the beams — is in the sweep long
//!    before the beams' own hits are (a face seen running alongside the
//!    robot extends alongside it and blocks nothing);
//! 3. reversing blind: on a robot none of whose beams looks backwards
//!    ([`sees_behind`]; unless `[safety] blind_reverse`), a backward
//!    setpoint also counts the map's UNKNOWN cells behind the axle within
//!    its stopping reach as obstacles ([`ObstacleMap::unknown_behind`]):
//!    the robot backs up only into space a beam has seen free or its own
//!    body has covered (the map marks the footprint free). Without the map
//!    it does not back up at all (`reverse_max_mps` 0). Turning on the spot
//!    stays free;
//! 4. [`governor::govern`] cuts the speed to the largest one from
//!    which the body stops within the free arc length ahead, keeping the yaw
//!    rate;
//! 5. count the ticks it intervened.
//!
//! The caller writes the governed setpoint back into the reference model
//! (anti-windup, as the wheel limits do), so the model never runs ahead of
//! what the wheels were told.
//!
//! Invariants: pure, no clock, no I/O; [`Governor::limit`] does not
//! allocate (a fixed scratch array); the governor only ever lowers the
//! forward speed.

mod config;
pub(crate) mod governor;

pub(crate) use config::SafetyConfig;
pub(crate) use governor::{GovernorParams, Point};

use crate::config::{FieldError, Validate, Validator};
use crate::controller::{IrMeasurement, MAX_IR_SENSORS, RobotConfig, SensorPose};
use crate::map::{MapParams, ObstacleMap};
use crate::pilot::memory::{MAX_POINTS, ObstacleMemory};
use crate::pilot::odometry::OdomPose;

/// Why the governor could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SafetyError {
    /// `[safety]` is invalid.
    #[error("invalid [safety] configuration: {}", crate::config::join_field_errors(.0))]
    Config(Vec<FieldError>),
}

/// Validated `[safety]` in run-time form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyParams {
    /// The stopping model.
    pub governor: GovernorParams,
    /// Hold the obstacle memory's points too.
    pub use_memory: bool,
    /// The robot cannot see behind itself (and `[safety] blind_reverse` is
    /// off): it backs up only into space the map holds as free.
    pub guard_reverse: bool,
}

impl SafetyParams {
    /// `None` when the governor is off.
    pub(crate) fn new(
        robot: &RobotConfig,
        c: &SafetyConfig,
    ) -> Result<Option<SafetyParams>, SafetyError> {
        let mut v = Validator::default();
        v.section("safety", |v| c.validate(v));
        let e = v.into_errors();
        if !e.is_empty() {
            return Err(SafetyError::Config(e));
        }
        Ok(c.enabled.then_some(SafetyParams {
            governor: GovernorParams {
                keep_radius_m: robot.body_radius_m + c.margin_m,
                decel_mps2: c.decel_mps2,
                driver_latency_s: c.driver_latency_s,
                sensor_delay_s: c.sensor_delay_s,
                wheel_radius_m: robot.wheel_radius_m,
                half_track_m: robot.half_track_m,
                reverse_max_mps: f64::INFINITY,
            },
            use_memory: c.use_memory,
            guard_reverse: !(c.blind_reverse || sees_behind(robot)),
        }))
    }
}

/// Whether some infrared beam of the robot points backwards (more than 90°
/// off the heading).
pub(crate) fn sees_behind(robot: &RobotConfig) -> bool {
    robot.ir_sensors.iter().any(|s| s.beam_rad().cos() < -1e-9)
}

/// What the governor has done, for status and telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyStatus {
    /// Whether the governor is on.
    pub enabled: bool,
    /// Whether it cut the forward speed at the last tick.
    pub limited: bool,
    /// Ticks at which it cut the forward speed, since construction.
    pub interventions: u64,
    /// Largest safe forward speed at the last tick, m/s (`None`: nothing
    /// in reach or off).
    pub v_max_mps: Option<f64>,
}

/// What the governor sees at one tick.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// Real infrared readings (first `n` sensors).
    pub ir: &'a [IrMeasurement],
    /// Age of each reading, s.
    pub ir_age_s: &'a [f64],
    /// Sensor poses, robot frame.
    pub poses: &'a [SensorPose],
    /// The robot's pose in the odometry frame.
    pub pose: OdomPose,
    /// The obstacle memory (odometry frame), when it is recorded.
    pub memory: Option<&'a ObstacleMemory>,
    /// The occupancy grid, when it is on: read INSTEAD of the memory.
    pub map: Option<(&'a ObstacleMap, &'a MapParams)>,
}

/// Faces: a sensor's hit moving by at least this since its last sample
/// gives a new sample of the face, m.
pub(crate) const FACE_STEP_M: f64 = 0.02;
/// A hit jumping farther than this is a different surface, m.
pub(crate) const FACE_JUMP_M: f64 = 0.25;
/// How far a seen face is extended beyond its newest hit, m: the half-width
/// of the blind strip between the front beams where the robot could meet it
/// (the ±30° beams from sensors 0.125 m off the centre line are 0.3 m off it
/// 0.3 m ahead of the body).
pub(crate) const FACE_EXTENSION_M: f64 = 0.3;
/// Points placed along an extended face.
pub(crate) const FACE_POINTS: usize = 6;

/// Per sensor: its two newest distinct hits, odometry frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Face {
    last: Option<(f64, f64)>,
    prev: Option<(f64, f64)>,
}

/// Points the governor takes from the occupancy grid at most (nearest
/// rings first).
pub(crate) const MAX_MAP_POINTS: usize = 768;

/// Unknown cells behind the robot the governor takes at most when it backs
/// up blind (nearest rings first): the half annulus between the footprint
/// and the keep radius plus a 0.3 m/s stop is about 200 cells of 4 cm.
pub(crate) const MAX_REAR_POINTS: usize = 256;

const SCRATCH: usize =
    MAX_MAP_POINTS + MAX_POINTS + MAX_REAR_POINTS + MAX_IR_SENSORS * (1 + FACE_POINTS);

/// Appends fresh (age 0) points from a map query to the scratch array,
/// at most `budget` of them and never past its end.
struct Filler<'a> {
    points: &'a mut [Point],
    n: &'a mut usize,
    end: usize,
}

impl<'a> Filler<'a> {
    fn new(points: &'a mut [Point], n: &'a mut usize, budget: usize) -> Filler<'a> {
        let end = (*n + budget).min(points.len());
        Filler { points, n, end }
    }

    /// Adds `(x_m, y_m)`; whether there is room for another.
    fn push(&mut self, x_m: f64, y_m: f64) -> bool {
        if *self.n >= self.end {
            return false;
        }
        self.points[*self.n] = Point {
            x_m,
            y_m,
            age_s: 0.0,
        };
        *self.n += 1;
        *self.n < self.end
    }
}

/// The governor: scratch space, faces and counters. See the module
/// documentation.
#[derive(Debug, Clone)]
pub struct Governor {
    points: Box<[Point]>,
    /// [`governor::govern`]'s scratch.
    kept_at: [u32; governor::CANDIDATES],
    /// How many of `points` came from the beams, the faces and the grid at
    /// the last tick (the memory's copies follow them).
    sensed: usize,
    /// The pose `points` are relative to.
    at: OdomPose,
    faces: [Face; MAX_IR_SENSORS],
    /// Per sensor, the beam angle last seen and its `sin_cos` (the same
    /// value for the same angle, computed once).
    beam_trig: [(f64, (f64, f64)); MAX_IR_SENSORS],
    status: SafetyStatus,
}

impl Default for Governor {
    fn default() -> Self {
        Governor {
            // On the heap, once, at construction (SCRATCH points).
            points: vec![Point::default(); SCRATCH].into_boxed_slice(),
            kept_at: [0; governor::CANDIDATES],
            sensed: 0,
            at: OdomPose::default(),
            faces: [Face::default(); MAX_IR_SENSORS],
            beam_trig: [(0.0, 0.0f64.sin_cos()); MAX_IR_SENSORS],
            status: SafetyStatus::default(),
        }
    }
}

impl Governor {
    /// The status after the last tick.
    pub(crate) fn status(&self) -> SafetyStatus {
        self.status
    }

    /// Marks the governor as idle (no intervention this tick); `enabled`:
    /// whether it is on at all.
    pub(crate) fn idle(&mut self, enabled: bool) {
        self.status.enabled = enabled;
        self.status.limited = false;
        self.status.v_max_mps = None;
    }

    /// If the last tick cut the speed, the points it limited by that the
    /// obstacle memory does not hold — the beams' hits, the extended faces
    /// and, with the map on, the grid's cells — in the robot frame at the
    /// returned pose; otherwise none. The unknown cells behind a robot
    /// backing up blind are never among them (the steering plans forwards).
    pub(crate) fn binding_points(&self) -> (OdomPose, &[Point]) {
        let n = if self.status.limited { self.sensed } else { 0 };
        (self.at, &self.points[..n])
    }

    /// Forgets the faces (the robot may have been moved).
    pub(crate) fn clear_faces(&mut self) {
        self.faces = [Face::default(); MAX_IR_SENSORS];
    }

    /// Step 1 and 2 of the module documentation: each valid reading's hit
    /// and its face's extension into `points` (from 0), with the reading's
    /// age; `(sn, cs)`: the `sin_cos` of `scene.pose`'s heading;
    /// `to_robot`: odometry frame to robot frame at `scene.pose`. Returns
    /// how many points it wrote.
    fn beams(
        &mut self,
        scene: &Scene<'_>,
        (sn, cs): (f64, f64),
        to_robot: &impl Fn(f64, f64) -> (f64, f64),
    ) -> usize {
        let pose = scene.pose;
        let mut n = 0;
        let sensors = scene.ir.iter().zip(scene.ir_age_s).zip(scene.poses);
        for (i, ((r, age), sp)) in sensors.enumerate() {
            let slot = i.min(MAX_IR_SENSORS - 1);
            let face = &mut self.faces[slot];
            if !(r.valid && r.distance_m.is_finite()) {
                *face = Face::default();
                continue;
            }
            let trig = &mut self.beam_trig[slot];
            if trig.0.to_bits() != sp.beam_rad.to_bits() {
                *trig = (sp.beam_rad, sp.beam_rad.sin_cos());
            }
            let (s, c) = trig.1;
            let (x, y) = (sp.x_m + r.distance_m * c, sp.y_m + r.distance_m * s);
            self.points[n] = Point {
                x_m: x,
                y_m: y,
                age_s: *age,
            };
            n += 1;
            // The face the hit slides along, in the odometry frame.
            let odom = pose.to_odom_by((sn, cs), x, y);
            match face.last {
                Some(l) => {
                    let d = (odom.0 - l.0).hypot(odom.1 - l.1);
                    if d > FACE_JUMP_M {
                        *face = Face {
                            last: Some(odom),
                            prev: None,
                        };
                    } else if d >= FACE_STEP_M {
                        face.prev = Some(l);
                        face.last = Some(odom);
                    }
                }
                None => face.last = Some(odom),
            }
            if let (Some(l), Some(q)) = (face.last, face.prev) {
                // Extend the face beyond the newest hit, the way it runs.
                let (dx, dy) = (l.0 - q.0, l.1 - q.1);
                let len = dx.hypot(dy);
                if len > 0.0 {
                    let step = FACE_EXTENSION_M / FACE_POINTS as f64 / len;
                    for k in 1..=FACE_POINTS {
                        let f = step * k as f64;
                        let (ex, ey) = to_robot(l.0 + dx * f, l.1 + dy * f);
                        self.points[n] = Point {
                            x_m: ex,
                            y_m: ey,
                            age_s: *age,
                        };
                        n += 1;
                    }
                }
            }
        }
        n
    }

    /// Limits `wheels_radps` for the scene; `period_s` is the control
    /// period. Returns the governed wheels.
    pub fn limit(
        &mut self,
        p: &SafetyParams,
        wheels_radps: [f64; 2],
        period_s: f64,
        scene: &Scene<'_>,
    ) -> [f64; 2] {
        let pose = scene.pose;
        let (sn, cs) = pose.heading_rad.sin_cos();
        // Odometry frame → robot frame, the rotation computed once.
        let to_robot = |x: f64, y: f64| pose.to_robot_by((sn, cs), x, y);
        let mut n = self.beams(scene, (sn, cs), &to_robot);
        if let Some((map, mp)) = scene.map {
            let mut push = Filler::new(&mut self.points, &mut n, MAX_MAP_POINTS);
            let keep = p.governor.keep_radius_m;
            map.obstacles_rotated(mp, &pose, (sn, cs), keep, |x, y| push.push(x, y));
        }
        // The memory's copies follow what the beams, faces and grid gave.
        self.sensed = n;
        if let (None, true, Some(mem)) = (scene.map, p.use_memory, scene.memory) {
            for (x, y) in mem.points() {
                if n >= self.points.len() {
                    break;
                }
                let (x_m, y_m) = to_robot(x, y);
                self.points[n] = Point {
                    x_m,
                    y_m,
                    age_s: 0.0,
                };
                n += 1;
            }
        }
        let mut gp = p.governor;
        let backward = p.governor.wheel_radius_m * (wheels_radps[0] + wheels_radps[1]) / 2.0;
        if p.guard_reverse && backward < 0.0 {
            match scene.map {
                Some((map, _)) => {
                    // The stopping reach at this speed, with a fresh point.
                    let u = -backward;
                    let t = gp.sensor_delay_s + period_s.max(0.0) + gp.driver_latency_s;
                    let reach = gp.keep_radius_m + u * t + u * u / (2.0 * gp.decel_mps2);
                    let mut push = Filler::new(&mut self.points, &mut n, MAX_REAR_POINTS);
                    map.unknown_behind(&pose, (sn, cs), reach, |x, y| push.push(x, y));
                }
                None => gp.reverse_max_mps = 0.0,
            }
        }
        self.at = pose;
        let v = governor::govern(
            &gp,
            wheels_radps,
            period_s,
            &self.points[..n],
            &mut self.kept_at,
        );
        self.status.enabled = true;
        self.status.limited = v.limited;
        self.status.interventions += u64::from(v.limited);
        self.status.v_max_mps = v.v_max_mps.is_finite().then_some(v.v_max_mps);
        v.wheels_radps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::MapConfig;

    fn scene<'a>(
        ir: &'a [IrMeasurement],
        ages: &'a [f64],
        poses: &'a [SensorPose],
        pose: OdomPose,
        map: Option<(&'a ObstacleMap, &'a MapParams)>,
    ) -> Scene<'a> {
        Scene {
            ir,
            ir_age_s: ages,
            poses,
            pose,
            memory: None,
            map,
        }
    }

    /// The body's forward speed of a wheel pair, m/s.
    fn speed(robot: &RobotConfig, w: [f64; 2]) -> f64 {
        robot.wheel_radius_m * (w[0] + w[1]) / 2.0
    }

    #[test]
    fn a_robot_blind_behind_backs_up_only_where_it_has_been_or_seen() {
        let robot = RobotConfig::default();
        assert!(!sees_behind(&robot));
        let sp = SafetyParams::new(&robot, &SafetyConfig::default())
            .unwrap()
            .unwrap();
        assert!(sp.guard_reverse);
        let mp = MapParams::new(&robot, &MapConfig::default()).unwrap();
        let poses: Vec<SensorPose> = (0..4).filter_map(|i| robot.sensor_pose(i)).collect();
        let clear = [IrMeasurement::clear(); 4];
        let ages = [0.0; 4];
        let mut map = ObstacleMap::new(mp.cell_m);
        let at = |x_m| OdomPose {
            x_m,
            y_m: 0.0,
            heading_rad: 0.0,
        };
        map.update(&mp, &at(0.0), &clear, &ages, &poses, 0.02);
        let back = [-3.0, -3.0]; // −0.09 m/s, straight
        let spin = [-3.0, 3.0];
        let mut g = Governor::default();
        // Fresh: nothing behind was ever seen or driven over.
        let none = scene(&clear, &ages, &poses, at(0.0), Some((&map, &mp)));
        let w = g.limit(&sp, back, 0.005, &none);
        assert!(
            speed(&robot, w).abs() < 1e-9,
            "backed into the unknown: {w:?}"
        );
        assert_eq!(g.limit(&sp, spin, 0.005, &none), spin, "a turn on the spot");
        // Drive 0.4 m forward with the beams seeing nothing: the way back
        // is the body's own footprint and the side beams' free space.
        for k in 1..=20 {
            map.update(&mp, &at(0.02 * f64::from(k)), &clear, &ages, &poses, 0.02);
        }
        let driven = scene(&clear, &ages, &poses, at(0.4), Some((&map, &mp)));
        let w = g.limit(&sp, back, 0.005, &driven);
        assert_eq!(w, back, "retracing its own path");
        // Without the map nothing is known behind: no backing up at all.
        let blind = scene(&clear, &ages, &poses, at(0.4), None);
        let w = g.limit(&sp, back, 0.005, &blind);
        assert!(speed(&robot, w).abs() < 1e-9);
        assert_eq!(g.limit(&sp, [3.0, 3.0], 0.005, &blind), [3.0, 3.0]);
        // `blind_reverse` lets it, and so does a beam that looks backwards.
        let let_it = SafetyConfig {
            blind_reverse: true,
            ..SafetyConfig::default()
        };
        let sp2 = SafetyParams::new(&robot, &let_it).unwrap().unwrap();
        assert_eq!(g.limit(&sp2, back, 0.005, &blind), back);
        let mut rear = robot.clone();
        rear.ir_sensors[0].xi_deg = -60.0;
        assert!(sees_behind(&rear));
        let sp3 = SafetyParams::new(&rear, &SafetyConfig::default())
            .unwrap()
            .unwrap();
        assert!(!sp3.guard_reverse);
    }
}
