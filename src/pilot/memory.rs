//! Short-term obstacle memory: infrared hits kept in the odometry frame and
//! replayed as sensor readings.
//!
//! Purpose: the paper's p3/low failure — a corner in the infrared blind
//! spot. Sensors at fixed angles see an obstacle only while it is in their
//! beam; a corner the robot drives past slips between the beams. Every hit
//! a sensor reports is a point of some obstacle; remembered in the odometry
//! frame, it stays where it is while the robot moves, and cones around the
//! virtual (and optionally the real) sensors' beams see it again when it is
//! between the beams.
//!
//! Algorithm:
//! - record: a valid reading `d ∈ [ir_min, record_max_m)` of sensor `i` at
//!   robot-frame pose `(p_i, b_i)` is the point `p_i + d·b_i`, moved into
//!   the odometry frame. If it is within `min_spacing_m` of the point that
//!   sensor recorded last, that point is only re-stamped, so a robot
//!   standing still does not flood the memory while a hit that slides along
//!   a face leaves a point every `min_spacing_m`. Points
//!   live in a fixed ring of [`MAX_POINTS`]; the oldest is overwritten.
//! - forget: points older than `duration_s` (odometry drifts) or farther than
//!   `forget_distance_m` from the robot.
//! - replay: a sensor at `p` looking along `b` sees a remembered point `q`
//!   when `q − p` lies within `cone_half_width_deg` of `b` and within the
//!   sensor's maximum range; its reading is the distance to the nearest such
//!   point, or "nothing seen".
//!
//! Invariants: no allocation; at most [`MAX_POINTS`] points; every replayed
//! distance is finite and within the sensor's range.

use super::MemoryConfig;
use super::odometry::OdomPose;
use crate::controller::{MAX_IR_SENSORS, RobotConfig, SensorPose};

/// Points the memory holds at most.
pub const MAX_POINTS: usize = 256;

/// Memory parameters in run-time form (angles in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryParams {
    /// Points older than this are forgotten, s.
    pub duration_s: f64,
    /// Refresh instead of adding within this distance, m.
    pub min_spacing_m: f64,
    /// Points farther than this from the robot are forgotten, m.
    pub forget_distance_m: f64,
    /// Readings at or beyond this are not recorded, m.
    pub record_max_m: f64,
    /// `tan` of the replay cone's half-width.
    pub cone_tan: f64,
    /// Sensor range, m.
    pub min_range_m: f64,
    /// Sensor range, m.
    pub max_range_m: f64,
}

impl MemoryParams {
    /// The run-time form of `[pilot.memory]` (validated) for the sensors of
    /// `robot`.
    pub(crate) fn new(m: &MemoryConfig, robot: &RobotConfig) -> MemoryParams {
        MemoryParams {
            duration_s: m.duration_s,
            min_spacing_m: m.min_spacing_m,
            forget_distance_m: m.forget_distance_m,
            record_max_m: m.record_max_m,
            cone_tan: m.cone_half_width_deg.to_radians().tan(),
            min_range_m: robot.ir_min_range_m,
            max_range_m: robot.ir_max_range_m,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Point {
    x: f64,
    y: f64,
    t_s: f64,
    live: bool,
}

/// The memory. See the module documentation.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleMemory {
    pts: [Point; MAX_POINTS],
    next: usize,
    last_of_sensor: [Option<usize>; MAX_IR_SENSORS],
    now_s: f64,
}

impl Default for ObstacleMemory {
    fn default() -> Self {
        ObstacleMemory {
            pts: [Point::default(); MAX_POINTS],
            next: 0,
            last_of_sensor: [None; MAX_IR_SENSORS],
            now_s: 0.0,
        }
    }
}

impl ObstacleMemory {
    /// Number of remembered points.
    pub(crate) fn len(&self) -> usize {
        self.pts.iter().filter(|p| p.live).count()
    }

    #[cfg(test)]
    /// Whether nothing is remembered.
    pub(crate) fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forgets everything.
    pub(crate) fn clear(&mut self) {
        *self = ObstacleMemory::default();
    }

    /// The remembered points, odometry frame (for plots and tests).
    pub(crate) fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.pts.iter().filter(|p| p.live).map(|p| (p.x, p.y))
    }

    /// Advances the memory's clock by `dt_s` and forgets old and far points.
    pub(crate) fn age(&mut self, dt_s: f64, pose: &OdomPose, p: &MemoryParams) {
        self.now_s += dt_s;
        let far2 = p.forget_distance_m * p.forget_distance_m;
        for q in self.pts.iter_mut().filter(|q| q.live) {
            let (dx, dy) = (q.x - pose.x_m, q.y - pose.y_m);
            if self.now_s - q.t_s > p.duration_s || dx * dx + dy * dy > far2 {
                q.live = false;
            }
        }
    }

    /// Records sensor `index`'s valid reading `distance_m` taken at robot
    /// pose `pose` (odometry frame).
    pub fn record(
        &mut self,
        index: usize,
        sensor: &SensorPose,
        distance_m: f64,
        pose: &OdomPose,
        p: &MemoryParams,
    ) {
        if index >= MAX_IR_SENSORS
            || !distance_m.is_finite()
            || distance_m < p.min_range_m
            || distance_m >= p.record_max_m
        {
            return;
        }
        let (s, c) = sensor.beam_rad.sin_cos();
        let (x, y) = pose.to_odom(sensor.x_m + distance_m * c, sensor.y_m + distance_m * s);
        let point = Point {
            x,
            y,
            t_s: self.now_s,
            live: true,
        };
        if let Some(k) = self.last_of_sensor[index] {
            let q = self.pts[k];
            let (dx, dy) = (q.x - x, q.y - y);
            if q.live && dx * dx + dy * dy < p.min_spacing_m * p.min_spacing_m {
                // Seen again: re-stamp it where it is (a hit sliding along a
                // face adds a point every `min_spacing_m`).
                self.pts[k].t_s = self.now_s;
                return;
            }
        }
        let k = self.next;
        self.pts[k] = point;
        self.next = (k + 1) % MAX_POINTS;
        // A sensor whose last point was just overwritten starts afresh.
        for l in self.last_of_sensor.iter_mut() {
            if *l == Some(k) {
                *l = None;
            }
        }
        self.last_of_sensor[index] = Some(k);
    }

    /// The distance a sensor at `sensor` (robot frame) would read from the
    /// remembered points with the robot at `pose`: the nearest point within
    /// the cone and the range, `None` for nothing seen.
    pub(crate) fn replay(
        &self,
        sensor: &SensorPose,
        pose: &OdomPose,
        p: &MemoryParams,
    ) -> Option<f64> {
        let (bs, bc) = sensor.beam_rad.sin_cos();
        let (ps, pc) = pose.heading_rad.sin_cos();
        // Sensor origin and beam in the odometry frame.
        let ox = pose.x_m + pc * sensor.x_m - ps * sensor.y_m;
        let oy = pose.y_m + ps * sensor.x_m + pc * sensor.y_m;
        let (dx, dy) = (pc * bc - ps * bs, ps * bc + pc * bs);
        let max2 = p.max_range_m * p.max_range_m;
        let mut best = f64::INFINITY;
        for q in self.pts.iter().filter(|q| q.live) {
            let (rx, ry) = (q.x - ox, q.y - oy);
            let along = rx * dx + ry * dy;
            if along <= 0.0 {
                continue;
            }
            let lateral = (rx * dy - ry * dx).abs();
            let d2 = rx * rx + ry * ry;
            if lateral <= along * p.cone_tan && d2 <= max2 && d2 < best * best {
                best = d2.sqrt();
            }
        }
        best.is_finite().then(|| best.max(p.min_range_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> MemoryParams {
        MemoryParams {
            duration_s: 5.0,
            min_spacing_m: 0.04,
            forget_distance_m: 2.0,
            record_max_m: 0.7,
            cone_tan: 12f64.to_radians().tan(),
            min_range_m: 0.04,
            max_range_m: 0.8,
        }
    }

    fn sensor(angle_deg: f64) -> SensorPose {
        let a = angle_deg.to_radians();
        SensorPose {
            x_m: 0.25 * a.cos(),
            y_m: 0.25 * a.sin(),
            beam_rad: a,
        }
    }

    #[test]
    fn a_point_seen_by_one_sensor_is_replayed_to_another_after_the_robot_turns() {
        let p = params();
        let mut m = ObstacleMemory::default();
        let start = OdomPose::default();
        // The sensor at −30° sees something 0.3 m away.
        m.record(2, &sensor(-30.0), 0.3, &start, &p);
        assert_eq!(m.len(), 1);
        // Straight ahead nothing is seen from the start pose...
        assert_eq!(m.replay(&sensor(0.0), &start, &p), None);
        // ...but after a 30° right turn the point is dead ahead, 0.3 m from
        // the sensor on the same ray.
        let turned = OdomPose {
            heading_rad: -30f64.to_radians(),
            ..start
        };
        let d = m.replay(&sensor(0.0), &turned, &p).unwrap();
        assert!((d - 0.3).abs() < 1e-9, "{d}");
        // Driving 0.1 m towards it shortens the reading.
        let (x, y) = turned.to_odom(0.1, 0.0);
        let closer = OdomPose {
            x_m: x,
            y_m: y,
            ..turned
        };
        let d = m.replay(&sensor(0.0), &closer, &p).unwrap();
        assert!((d - 0.2).abs() < 1e-9, "{d}");
        // Behind the sensor it is not seen.
        assert_eq!(m.replay(&sensor(180.0), &turned, &p), None);
    }

    #[test]
    fn the_cone_limits_what_a_sensor_sees() {
        let p = params();
        let mut m = ObstacleMemory::default();
        let o = OdomPose::default();
        m.record(0, &sensor(0.0), 0.5, &o, &p);
        for (deg, seen) in [(0.0, true), (10.0, true), (-10.0, true), (20.0, false)] {
            let s = SensorPose {
                beam_rad: f64::to_radians(deg),
                ..sensor(0.0)
            };
            assert_eq!(m.replay(&s, &o, &p).is_some(), seen, "{deg}");
        }
    }

    #[test]
    fn far_readings_are_not_recorded_and_close_ones_refresh() {
        let p = params();
        let mut m = ObstacleMemory::default();
        let o = OdomPose::default();
        m.record(0, &sensor(0.0), 0.75, &o, &p);
        m.record(0, &sensor(0.0), f64::NAN, &o, &p);
        m.record(0, &sensor(0.0), 0.01, &o, &p);
        assert!(m.is_empty());
        for k in 0..50 {
            m.record(0, &sensor(0.0), 0.4 + 0.0001 * f64::from(k), &o, &p);
        }
        assert_eq!(m.len(), 1, "a standing robot refreshes one point");
        // A hit sliding 1 mm per reading adds a point every 4 cm.
        let mut n = MemoryParams { ..p };
        n.duration_s = 100.0;
        let mut slide = ObstacleMemory::default();
        for k in 0..200 {
            let pose = OdomPose {
                y_m: 0.001 * f64::from(k),
                ..o
            };
            slide.record(0, &sensor(0.0), 0.4, &pose, &n);
        }
        assert_eq!(slide.len(), 5, "0.2 m of face, a point every 4 cm");
        m.record(0, &sensor(0.0), 0.5, &o, &p);
        m.record(1, &sensor(0.0), 0.5, &o, &p);
        assert_eq!(m.len(), 3);
    }

    #[test]
    fn old_and_far_points_are_forgotten_and_the_ring_is_bounded() {
        let p = params();
        let mut m = ObstacleMemory::default();
        let o = OdomPose::default();
        m.record(0, &sensor(0.0), 0.4, &o, &p);
        m.age(4.0, &o, &p);
        assert_eq!(m.len(), 1);
        m.age(1.5, &o, &p);
        assert!(m.is_empty());
        m.record(0, &sensor(0.0), 0.4, &o, &p);
        let away = OdomPose { x_m: -2.0, ..o };
        m.age(0.01, &away, &p);
        assert!(m.is_empty());
        for k in 0..(3 * MAX_POINTS) {
            let pose = OdomPose {
                y_m: 0.001 * k as f64,
                ..o
            };
            m.record(k % 4, &sensor(0.0), 0.3 + 0.1 * (k % 3) as f64, &pose, &p);
        }
        assert!(m.len() <= MAX_POINTS);
    }
}
