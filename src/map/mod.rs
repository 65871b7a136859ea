//! The robot's obstacle map: a bounded, scrolled log-odds
//! occupancy grid in the odometry frame, updated from every infrared ray,
//! that the safety governor reads its obstacles from.
//!
//! Purpose: one record of what the robot has seen. The infrared sensors see
//! only along a few fixed beams; the grid remembers every beam's hit AND
//! the free space it crossed, so the governor can tell space seen free from
//! space never seen. A box corner lying between two beams while the robot
//! turns is never hit by a beam, but it is next to the face the beams did
//! hit and it was never seen free: the unknown-space guard counts such
//! cells near the body as obstacles (the flank collisions of the first
//! safe pilot).
//!
//! Algorithm, per control tick ([`ObstacleMap::update`]):
//! 1. scroll the window with the robot ([`grid::OccupancyGrid::follow`]) and
//!    decay one row towards unknown;
//! 2. for each real sensor with a NEW reading (its sample time, now − age,
//!    moved on), the inverse sensor model along the beam from the sensor:
//!    - `d < min_range` (the fold-back region below 4 cm, where the sensor
//!      reads nonsense): the cell at `min_range` gets a hit, nothing is
//!      freed (the reading says only "something very close");
//!    - `min_range ≤ d ≤ max_range`: the cells up to one cell short of `d`
//!      are freed, the cell at `d` gets a hit;
//!    - `d > max_range` (nothing seen): the cells up to one cell short of
//!      `max_range` are freed;
//!    - an invalid reading (dropout, fault) changes nothing.
//!
//!    CAN readings come in whole millimetres; the ±0.5 mm this rounds by is
//!    far below a cell, so they go in as they are;
//! 3. [`ObstacleMap::obstacles`] hands the governor, nearest first
//!    (Chebyshev rings round the robot), every occupied cell within `reach`
//!    and — with the guard on — every unknown cell in the band just beyond
//!    the keep radius, off the strip ahead, that lies within `guard_near`
//!    of an occupied cell. An occupied cell's point is the nearest point
//!    of its hit box (the bounding box of the hits that fell in it,
//!    [`grid::OccupancyGrid::nearest_seen_at`]), so no hit in the cell is
//!    nearer; a guarded unknown cell's, and an occupied one's without a
//!    box, is its centre moved half a cell diagonal towards the robot, so
//!    no part of the cell is nearer.
//!
//! The query reads the occupied bits the grid keeps ([`bits`], in
//! [`rings`]), not every cell: its cost grows with the occupied cells in
//! reach, not with the area. The map keeps the last walk's cells, each as
//! its centre, corner and storage index ([`ring_cache`]), and reuses them
//! while the robot stays in its cell and the grid's epoch (bumped by every
//! change of a bit and every scroll) is the same: most ticks then skip the
//! gather and the walk, and turn each stored cell into its point with no
//! index or coordinate arithmetic ([`Emit`], inlined into every walk).
//!
//! Invariants: the grid and the memo are allocated at construction
//! (218 880 B: [`grid::GRID_CELLS`]²·4 bytes of log-odds and as many of
//! hit boxes, a row clock and the occupied bits in both axis orders;
//! 40 960 B of memo); nothing here allocates afterwards
//! (tests/it/map_alloc.rs); pure, no clock, no I/O (the memo is interior
//! mutability behind `&self`, and changes no answer).

mod bits;
mod config;
pub(crate) mod grid;
pub mod navigate;
mod ring_cache;
mod rings;

pub(crate) use config::MapConfig;
use grid::CellSite;
pub(crate) use grid::{Cell, OccupancyGrid};

use crate::controller::{IrMeasurement, MAX_IR_SENSORS, RobotConfig, SensorPose};
use crate::pilot::odometry::OdomPose;
use ring_cache::RingCache;
use std::cell::RefCell;

/// `[map]` in run-time form, with the sensors' range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapParams {
    /// Edge of a cell, m.
    pub cell_m: f64,
    /// Log-odds of a hit.
    pub hit_logodds: f32,
    /// Log-odds of a pass.
    pub free_logodds: f32,
    /// Decay time constant, s.
    pub decay_time_s: f64,
    /// Reach of the governor's query, m.
    pub reach_m: f64,
    /// The unknown-space guard, when on: (band beyond the keep radius, m;
    /// distance to an occupied cell, m).
    pub guard: Option<(f64, f64)>,
    /// Cells within this bearing of the heading are left to the governor's
    /// faces (the strip ahead between the front beams), rad: the smallest
    /// beam bearing of the real sensors.
    pub guard_min_bearing_rad: f64,
    /// Sensor range, m.
    pub min_range_m: f64,
    /// Sensor range, m.
    pub max_range_m: f64,
    /// The navigation layer, when on.
    pub navigate: Option<navigate::NavParams>,
    /// Radius round the robot's centre within which every cell lies wholly
    /// inside the body: the body radius less half a cell's diagonal, m.
    pub footprint_m: f64,
}

impl MapParams {
    /// Run-time parameters from a validated `[map]` and the robot; `None`
    /// when the map is off.
    pub fn new(robot: &RobotConfig, c: &MapConfig) -> Option<MapParams> {
        let min_bearing = (0..robot.ir_sensors.len())
            .filter_map(|i| robot.sensor_pose(i))
            .map(|p| p.beam_rad.abs())
            .fold(std::f64::consts::PI, f64::min);
        c.enabled.then_some(MapParams {
            cell_m: c.cell_m,
            hit_logodds: c.hit_logodds as f32,
            free_logodds: c.free_logodds as f32,
            decay_time_s: c.decay_time_s,
            reach_m: c.reach_m,
            guard: c.guard_unknown.then_some((c.guard_band_m, c.guard_near_m)),
            guard_min_bearing_rad: min_bearing,
            min_range_m: robot.ir_min_range_m,
            max_range_m: robot.ir_max_range_m,
            navigate: c.navigate.then(|| {
                let inflate_m = robot.body_radius_m + c.nav_clearance_m;
                navigate::NavParams {
                    inflate_m,
                    // The source's own body (up to 0.1 m) may be mapped.
                    goal_free_m: inflate_m + 0.1,
                    lookahead_m: c.nav_lookahead_m,
                    replan_s: c.nav_replan_s,
                    min_deviation_rad: c.nav_min_deviation_deg.to_radians(),
                }
            }),
            footprint_m: (robot.body_radius_m - c.cell_m * std::f64::consts::FRAC_1_SQRT_2)
                .max(0.0),
        })
    }
}

/// How often the body's footprint is marked free while the robot stays in
/// one cell, s: far inside the time a free cell takes to decay back to
/// unknown (`τ·ln(LOGODDS_LIMIT / −FREE_LOGODDS)`, 86 s at the shipped 30 s).
const FOOTPRINT_REFRESH_S: f64 = 1.0;

/// The map: the grid, each sensor's last sample time and where the body's
/// footprint was last marked.
#[derive(Debug, Clone)]
pub struct ObstacleMap {
    grid: OccupancyGrid,
    last_sample_s: [f64; MAX_IR_SENSORS],
    /// The robot's cell and the grid time at the last footprint marking.
    footprint_at: Option<((i64, i64), f64)>,
    /// The last ring walk of the governor's query (a memo: interior
    /// mutability, because the query reads the map).
    rings_memo: RefCell<RingCache>,
}

impl Default for ObstacleMap {
    fn default() -> Self {
        ObstacleMap::new(MapConfig::default().cell_m)
    }
}

impl ObstacleMap {
    /// An empty map of `cell_m` cells (allocates the grid).
    pub fn new(cell_m: f64) -> ObstacleMap {
        ObstacleMap {
            grid: OccupancyGrid::new(cell_m),
            last_sample_s: [f64::NEG_INFINITY; MAX_IR_SENSORS],
            footprint_at: None,
            rings_memo: RefCell::new(RingCache::default()),
        }
    }

    /// The grid (for plots and tests).
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// Forgets everything (no allocation); `cell_m` may change.
    pub(crate) fn clear(&mut self, cell_m: f64) {
        self.grid.clear(cell_m);
        self.last_sample_s = [f64::NEG_INFINITY; MAX_IR_SENSORS];
        self.footprint_at = None;
    }

    /// One tick: scroll, decay, and integrate the new readings of the real
    /// sensors (`ir[i]`, `age_s[i]`, robot-frame `poses[i]`) at `pose`.
    pub fn update(
        &mut self,
        p: &MapParams,
        pose: &OdomPose,
        ir: &[IrMeasurement],
        age_s: &[f64],
        poses: &[SensorPose],
        dt_s: f64,
    ) {
        if p.cell_m != self.grid.cell_m() {
            self.clear(p.cell_m);
        }
        self.grid.follow(pose.x_m, pose.y_m);
        self.grid.decay_step(dt_s, p.decay_time_s);
        let now = self.grid.now_s();
        self.mark_footprint(p, pose, now);
        for (i, ((r, age), sp)) in ir.iter().zip(age_s).zip(poses).enumerate() {
            let Some(last) = self.last_sample_s.get_mut(i) else {
                break;
            };
            let stamp = now - age.max(0.0);
            if !(r.valid && r.distance_m.is_finite() && r.distance_m >= 0.0)
                || stamp <= *last + 1e-9
            {
                continue;
            }
            *last = stamp;
            self.integrate(p, pose, sp, r.distance_m);
        }
    }

    /// Marks the cells wholly inside the body free: the robot is there, so
    /// nothing else is. Done when the robot enters a new cell, and every
    /// [`FOOTPRINT_REFRESH_S`] against the decay. Occupied cells are kept
    /// (only a reading can clear what a reading saw).
    fn mark_footprint(&mut self, p: &MapParams, pose: &OdomPose, now: f64) {
        let at = self.grid.cell_of(pose.x_m, pose.y_m);
        if let Some((c, t)) = self.footprint_at {
            if c == at && now - t < FOOTPRINT_REFRESH_S {
                return;
            }
        }
        self.footprint_at = Some((at, now));
        let cell = self.grid.cell_m();
        let k = (p.footprint_m / cell).ceil() as i64;
        let r2 = p.footprint_m * p.footprint_m;
        for i in -k..=k {
            for j in -k..=k {
                let c = (at.0 + i, at.1 + j);
                let (cx, cy) = self.grid.centre(c);
                let (dx, dy) = (cx - pose.x_m, cy - pose.y_m);
                if dx * dx + dy * dy <= r2 {
                    self.grid.mark_free(c);
                }
            }
        }
    }

    /// Calls `f(x, y)` with the robot-frame points of the unknown cells
    /// behind the robot (centre behind the axle line) within `reach_m`,
    /// nearest rings first, until `f` returns `false`: what a robot that
    /// cannot see behind itself must treat as blocked when it backs up.
    /// Each is the cell's centre moved half a cell diagonal towards the
    /// robot, as in [`Self::obstacles`]. `(sn, cs)`: the `sin_cos` of
    /// `pose`'s heading.
    pub(crate) fn unknown_behind(
        &self,
        pose: &OdomPose,
        (sn, cs): (f64, f64),
        reach_m: f64,
        mut f: impl FnMut(f64, f64) -> bool,
    ) {
        let g = &self.grid;
        let Around {
            centre,
            rings,
            reach2,
            shift,
        } = Around::new(g, pose, reach_m);
        let mut visit = |c: (i64, i64)| -> bool {
            if g.state(c) != Cell::Unknown {
                return true;
            }
            let (cx, cy) = g.centre(c);
            let (dx, dy) = (cx - pose.x_m, cy - pose.y_m);
            let d2 = dx * dx + dy * dy;
            let (x, y) = pose.to_robot_by((sn, cs), cx, cy);
            if d2 > reach2 || x >= 0.0 {
                return true;
            }
            let d = d2.sqrt().max(1e-9);
            let k = (d - shift).max(0.0) / d;
            f(x * k, y * k)
        };
        walk_rings(centre, rings, &mut visit);
    }

    /// The inverse sensor model for one reading `d` of the sensor at `sp`.
    fn integrate(&mut self, p: &MapParams, pose: &OdomPose, sp: &SensorPose, d: f64) {
        let origin = pose.to_odom(sp.x_m, sp.y_m);
        let beam = pose.heading_rad + sp.beam_rad;
        let dir = (beam.cos(), beam.sin());
        let cell = self.grid.cell_m();
        let (free_to, hit) = if d < p.min_range_m {
            (0.0, Some(p.min_range_m))
        } else if d <= p.max_range_m {
            (d - cell, Some(d))
        } else {
            (p.max_range_m - cell, None)
        };
        let hit_at = hit.map(|h| (origin.0 + h * dir.0, origin.1 + h * dir.1));
        let hit_cell = hit_at.map(|(x, y)| self.grid.cell_of(x, y));
        let free = p.free_logodds;
        let grid = &mut self.grid;
        // Half-cell steps along the beam, each cell once, the hit cell never
        // freed.
        let step = cell * 0.5;
        let mut last = None;
        let mut s = 0.0;
        while s < free_to {
            let c = grid.cell_of(origin.0 + s * dir.0, origin.1 + s * dir.1);
            if last != Some(c) && Some(c) != hit_cell {
                grid.add(c, -free);
                last = Some(c);
            }
            s += step;
        }
        if let (Some(c), Some(at)) = (hit_cell, hit_at) {
            // A fold-back reading says only "something very close": the
            // whole cell at `min_range` counts.
            let seen = (d >= p.min_range_m).then_some(at);
            grid.add_hit(c, p.hit_logodds, seen);
        }
    }

    /// Calls `f(x, y)` with the robot-frame obstacle points for the
    /// governor (see the module documentation), nearest rings first, until
    /// `f` returns `false`. `keep_radius_m` is the governor's.
    pub fn obstacles(
        &self,
        p: &MapParams,
        pose: &OdomPose,
        keep_radius_m: f64,
        f: impl FnMut(f64, f64) -> bool,
    ) {
        let rotation = pose.heading_rad.sin_cos();
        self.obstacles_rotated(p, pose, rotation, keep_radius_m, f);
    }

    /// [`Self::obstacles`] for a caller that has the heading's `sin_cos`
    /// (`rotation`) already.
    pub(crate) fn obstacles_rotated(
        &self,
        p: &MapParams,
        pose: &OdomPose,
        rotation: (f64, f64),
        keep_radius_m: f64,
        f: impl FnMut(f64, f64) -> bool,
    ) {
        let walk = if p.guard.is_none() {
            Walk::Bits { memo: true }
        } else {
            Walk::Cells
        };
        self.scan(p, (pose, rotation), keep_radius_m, walk, f);
    }

    /// [`Self::obstacles`] at `at` (the pose and its heading's `sin_cos`),
    /// walking the rings as `walk` says. Every walk gives the same points
    /// in the same order; only [`Walk::Cells`] is sound when unknown cells
    /// count (the guard).
    fn scan(
        &self,
        p: &MapParams,
        at: (&OdomPose, (f64, f64)),
        keep_radius_m: f64,
        walk: Walk,
        f: impl FnMut(f64, f64) -> bool,
    ) {
        let (pose, (sn, cs)) = at;
        let g = &self.grid;
        let cell = g.cell_m();
        let Around {
            centre: (rx, ry),
            rings,
            reach2,
            shift,
        } = Around::new(g, pose, p.reach_m);
        let near = p.guard.map_or(0, |(_, n)| (n / cell).ceil() as i64);
        let band = p
            .guard
            .map(|(b, _)| (keep_radius_m - cell, keep_radius_m + b));
        let mut emit = Emit {
            g,
            pose,
            rotation: (sn, cs),
            reach2,
            shift,
            f,
        };
        let mut visit = |c: (i64, i64)| -> bool {
            let state = g.state(c);
            let counts = match state {
                Cell::Occupied => true,
                Cell::Free => false,
                Cell::Unknown => band.is_some_and(|(lo, hi)| {
                    let (cx, cy) = g.centre(c);
                    let (dx, dy) = (cx - pose.x_m, cy - pose.y_m);
                    let d2 = dx * dx + dy * dy;
                    let d = d2.sqrt();
                    let (x, y) = pose.to_robot_by((sn, cs), cx, cy);
                    d2 <= reach2
                        && d >= lo
                        && d <= hi
                        && y.atan2(x).abs() >= p.guard_min_bearing_rad
                        && near_occupied(g, c, near)
                }),
            };
            !counts || emit.point(&g.site(c), state == Cell::Occupied)
        };
        if !visit((rx, ry)) {
            return;
        }
        let use_memo = match walk {
            Walk::Cells => return walk_rings((rx, ry), rings, &mut visit),
            Walk::Bits { memo } => memo,
        };
        // Only occupied cells count: the bits name them (a cell's bit is set
        // exactly when it is occupied), in the order of the walk cell by
        // cell; the memo holds the last such walk's cells.
        let mut memo = use_memo
            .then(|| self.rings_memo.try_borrow_mut().ok())
            .flatten();
        if let Some(sites) = memo.as_mut().and_then(|m| m.walk(g, (rx, ry), rings)) {
            for site in sites {
                if !emit.point(site, true) {
                    return;
                }
            }
            return;
        }
        rings::occupied_rings(g, (rx, ry), rings, &mut |c| emit.point(&g.site(c), true));
    }
}

/// The rings a query of reach `reach_m` round the robot walks.
struct Around {
    /// The robot's cell.
    centre: (i64, i64),
    /// Chebyshev rings round it, enough for every cell whose centre is in
    /// reach.
    rings: i64,
    /// The reach squared, m².
    reach2: f64,
    /// Half a cell's diagonal, m.
    shift: f64,
}

impl Around {
    fn new(g: &OccupancyGrid, pose: &OdomPose, reach_m: f64) -> Around {
        let cell = g.cell_m();
        Around {
            centre: g.cell_of(pose.x_m, pose.y_m),
            rings: (reach_m / cell).ceil() as i64 + 1,
            reach2: reach_m * reach_m,
            shift: cell * std::f64::consts::FRAC_1_SQRT_2,
        }
    }
}

/// [`ObstacleMap::scan`]'s hand-over of a cell that counts: its point, in
/// the robot frame, to the caller's `f` (inlined into every walk: it runs
/// once per occupied cell in reach at every tick).
struct Emit<'a, F> {
    g: &'a OccupancyGrid,
    /// The robot's pose.
    pose: &'a OdomPose,
    /// `sin_cos` of the robot's heading.
    rotation: (f64, f64),
    reach2: f64,
    /// Half a cell's diagonal, m.
    shift: f64,
    f: F,
}

impl<F: FnMut(f64, f64) -> bool> Emit<'_, F> {
    /// Hands over the cell at `site` (`seen`: an occupied one, whose hit
    /// box gives its point) if its centre is in reach; `true`: go on.
    #[inline(always)]
    fn point(&mut self, site: &CellSite, seen: bool) -> bool {
        let here = (self.pose.x_m, self.pose.y_m);
        let (px, py) = here;
        let (cx, cy) = site.centre;
        let (dx, dy) = (cx - px, cy - py);
        let d2 = dx * dx + dy * dy;
        if d2 > self.reach2 {
            return true;
        }
        let (ox, oy) = match seen.then(|| self.g.nearest_seen_at(site, here)).flatten() {
            Some(at) => at,
            None => {
                let d = d2.sqrt().max(1e-9);
                let k = (d - self.shift).max(0.0) / d;
                (px + dx * k, py + dy * k)
            }
        };
        let (x, y) = self.pose.to_robot_by(self.rotation, ox, oy);
        (self.f)(x, y)
    }
}

/// How [`ObstacleMap::scan`] walks the rings round the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Walk {
    /// Cell by cell, reading each cell's state.
    Cells,
    /// The occupied bits, row words at a time ([`rings`]); `memo`: through
    /// the memo of the last walk ([`ring_cache`]; the bits when it
    /// overflows or is in use).
    Bits { memo: bool },
}

/// Visits the cells of the Chebyshev rings `1..=rings` round `c` cell by
/// cell, nearest ring first (each ring's two rows interleaved by x, then its
/// two columns interleaved by y: the order [`rings::occupied_rings`]
/// keeps), until `visit` returns `false`. The centre itself is the caller's.
fn walk_rings(c: (i64, i64), rings: i64, visit: &mut impl FnMut((i64, i64)) -> bool) {
    let (rx, ry) = c;
    for k in 1..=rings {
        for i in -k..=k {
            for c in [(rx + i, ry - k), (rx + i, ry + k)] {
                if !visit(c) {
                    return;
                }
            }
        }
        for j in (-k + 1)..k {
            for c in [(rx - k, ry + j), (rx + k, ry + j)] {
                if !visit(c) {
                    return;
                }
            }
        }
    }
}

/// Whether an occupied cell lies within `k` cells (Chebyshev) of `c`.
fn near_occupied(g: &OccupancyGrid, c: (i64, i64), k: i64) -> bool {
    for i in -k..=k {
        for j in -k..=k {
            if g.state((c.0 + i, c.1 + j)) == Cell::Occupied {
                return true;
            }
        }
    }
    false
}

#[cfg(test)]
mod tests;
