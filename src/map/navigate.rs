//! Navigation over the obstacle map (opt-in: `[map] navigate`):
//! which way to drive so the robot goes round what it has mapped instead of
//! pressing into it — a concave trap's base, a long wall.
//!
//! Algorithm ([`Navigator::bearing`]):
//! 1. the goal: the sound source's estimated position in the odometry frame,
//!    `pose + d·(cos(φ + b), sin(φ + b))` from the heard bearing `b` and
//!    distance `d`;
//! 2. every `replan_s`, a wavefront over the grid's window: every
//!    occupied cell blocks the cells within `inflate_m` of it (a disc), the
//!    cells within `goal_free_m` of the goal are never blocked (the source
//!    itself is often mapped), unknown space counts as free; then a
//!    breadth-first search from the goal over the unblocked cells, 8-connected,
//!    gives each cell its step count to the goal;
//! 3. from the robot's cell (or the best unblocked cell next to it), follow
//!    the steepest descent for `lookahead_m`: that waypoint's direction is
//!    the path's bearing. It replaces the heard bearing only when the two
//!    differ by more than `min_deviation_rad` (the straight line is blocked)
//!    and a path exists; otherwise the heard bearing stands.
//!
//! Invariants: pure, no clock, no I/O; allocated at construction (three
//! buffers of one entry per grid cell: `u16` distances, `bool` blocked
//! flags and a `u16` queue, 5 bytes per cell), nothing per call; a replan
//! costs one pass over the window (its figure: BENCHMARKS.md, "obstacle map and class
//! benchmark").

use super::grid::{GRID_CELLS, OccupancyGrid};
use crate::controller::fade::wrap_angle;
use crate::pilot::odometry::OdomPose;

const N: usize = GRID_CELLS;
/// No path from this cell.
const FAR: u16 = u16::MAX;

/// Run-time parameters of the navigation layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavParams {
    /// Cells within this of an occupied cell are blocked, m (body radius
    /// plus a clearance).
    pub inflate_m: f64,
    /// Cells within this of the goal are never blocked, m.
    pub goal_free_m: f64,
    /// How far along the path the waypoint lies, m.
    pub lookahead_m: f64,
    /// Time between two replans, s.
    pub replan_s: f64,
    /// The path's bearing is used only beyond this difference, rad.
    pub min_deviation_rad: f64,
}

/// The wavefront and its scratch space. See the module documentation.
#[derive(Debug, Clone)]
pub struct Navigator {
    /// Steps to the goal per window cell (`dx * N + dy`), [`FAR`]: none.
    dist: Box<[u16]>,
    blocked: Box<[bool]>,
    queue: Box<[u16]>,
    /// The window's origin when `dist` was computed.
    origin: (i64, i64),
    /// Time to the next replan, s.
    countdown_s: f64,
    planned: bool,
}

impl Default for Navigator {
    fn default() -> Self {
        Navigator {
            dist: vec![FAR; N * N].into_boxed_slice(),
            blocked: vec![false; N * N].into_boxed_slice(),
            queue: vec![0; N * N].into_boxed_slice(),
            origin: (0, 0),
            countdown_s: 0.0,
            planned: false,
        }
    }
}

impl Navigator {
    /// Forgets the plan.
    pub fn clear(&mut self) {
        self.planned = false;
        self.countdown_s = 0.0;
    }

    /// The bearing to drive at (robot frame, rad), or `None` to keep the
    /// heard `bearing_rad`; `distance_m` is the heard distance, `dt_s` the
    /// time since the last call.
    pub fn bearing(
        &mut self,
        g: &OccupancyGrid,
        pose: &OdomPose,
        (bearing_rad, distance_m): (f64, f64),
        dt_s: f64,
        p: &NavParams,
    ) -> Option<f64> {
        if !(bearing_rad.is_finite() && distance_m.is_finite() && distance_m > 0.0) {
            return None;
        }
        self.countdown_s -= if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        if self.countdown_s <= 0.0 || !self.planned {
            let a = pose.heading_rad + bearing_rad;
            let goal = (
                pose.x_m + distance_m * a.cos(),
                pose.y_m + distance_m * a.sin(),
            );
            self.plan(g, g.cell_of(goal.0, goal.1), p);
            self.countdown_s = p.replan_s;
        }
        let (wx, wy) = self.waypoint(g, pose, p)?;
        let (dx, dy) = (wx - pose.x_m, wy - pose.y_m);
        let path = wrap_angle(dy.atan2(dx) - pose.heading_rad);
        (wrap_angle(path - bearing_rad).abs() > p.min_deviation_rad).then_some(path)
    }

    fn window(&self, c: (i64, i64)) -> Option<usize> {
        let (dx, dy) = (c.0 - self.origin.0, c.1 - self.origin.1);
        let n = N as i64;
        ((0..n).contains(&dx) && (0..n).contains(&dy)).then(|| dx as usize * N + dy as usize)
    }

    fn plan(&mut self, g: &OccupancyGrid, goal: (i64, i64), p: &NavParams) {
        self.origin = g.origin();
        self.planned = true;
        self.dist.fill(FAR);
        self.blocked.fill(false);
        let cell = g.cell_m();
        let k = (p.inflate_m / cell).ceil() as i64;
        let k2 = (p.inflate_m / cell).powi(2);
        for (x, y) in g.occupied_cells() {
            for i in -k..=k {
                for j in -k..=k {
                    if (i * i + j * j) as f64 <= k2 {
                        if let Some(w) = self.window((x + i, y + j)) {
                            self.blocked[w] = true;
                        }
                    }
                }
            }
        }
        let f = (p.goal_free_m / cell).ceil() as i64;
        for i in -f..=f {
            for j in -f..=f {
                if let Some(w) = self.window((goal.0 + i, goal.1 + j)) {
                    self.blocked[w] = false;
                }
            }
        }
        let Some(start) = self.window(goal) else {
            // The goal lies outside the window: no plan.
            return;
        };
        self.dist[start] = 0;
        self.queue[0] = start as u16;
        let (mut head, mut tail) = (0usize, 1usize);
        while head < tail {
            let w = usize::from(self.queue[head]);
            head += 1;
            let d = self.dist[w];
            let (x, y) = ((w / N) as i64, (w % N) as i64);
            for (i, j) in NEIGHBOURS {
                let (nx, ny) = (x + i, y + j);
                if !(0..N as i64).contains(&nx) || !(0..N as i64).contains(&ny) {
                    continue;
                }
                let nw = nx as usize * N + ny as usize;
                if self.blocked[nw] || self.dist[nw] != FAR {
                    continue;
                }
                self.dist[nw] = d + 1;
                self.queue[tail] = nw as u16;
                tail += 1;
            }
        }
    }

    /// The lookahead waypoint (odometry frame), if a path exists.
    fn waypoint(&self, g: &OccupancyGrid, pose: &OdomPose, p: &NavParams) -> Option<(f64, f64)> {
        let here = g.cell_of(pose.x_m, pose.y_m);
        // The robot's own cell may be blocked (it is near a wall): start
        // from the best cell round it.
        let mut at = self.window(here)?;
        if self.dist[at] == FAR {
            at = NEIGHBOURS
                .iter()
                .filter_map(|&(i, j)| self.window((here.0 + i, here.1 + j)))
                .min_by_key(|&w| self.dist[w])?;
            if self.dist[at] == FAR {
                return None;
            }
        }
        let steps = (p.lookahead_m / g.cell_m()).round().max(1.0) as usize;
        for _ in 0..steps {
            let (x, y) = ((at / N) as i64, (at % N) as i64);
            let next = NEIGHBOURS
                .iter()
                .filter_map(|&(i, j)| {
                    let (nx, ny) = (x + i, y + j);
                    ((0..N as i64).contains(&nx) && (0..N as i64).contains(&ny))
                        .then(|| nx as usize * N + ny as usize)
                })
                .min_by_key(|&w| self.dist[w])?;
            if self.dist[next] >= self.dist[at] {
                break;
            }
            at = next;
        }
        let c = (
            self.origin.0 + (at / N) as i64,
            self.origin.1 + (at % N) as i64,
        );
        Some(g.centre(c))
    }
}

/// The 8-connected grid neighbours (also the simulator's shortest path).
pub(crate) const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> NavParams {
        NavParams {
            inflate_m: 0.35,
            goal_free_m: 0.3,
            lookahead_m: 0.6,
            replan_s: 0.2,
            min_deviation_rad: 20f64.to_radians(),
        }
    }

    /// A U opening towards the robot at the origin, the goal behind its
    /// base: the path leaves the U round one of its arms, and an open floor
    /// leaves the heard bearing alone.
    #[test]
    fn the_path_leaves_a_u_round_its_arms_and_open_floor_keeps_the_bearing() {
        let mut g = OccupancyGrid::new(0.04);
        let mut nav = Navigator::default();
        let pose = OdomPose {
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
        };
        assert_eq!(nav.bearing(&g, &pose, (0.0, 2.5), 0.005, &params()), None);
        // Base at x = 0.8 m from y = -0.8 to 0.8; arms back to x = -0.2.
        let c = |m: f64| (m / 0.04).floor() as i64;
        for iy in c(-0.8)..=c(0.8) {
            g.add((c(0.8), iy), 1.0);
        }
        for ix in c(-0.2)..=c(0.8) {
            g.add((ix, c(-0.8)), 1.0);
            g.add((ix, c(0.8)), 1.0);
        }
        nav.clear();
        let b = nav
            .bearing(&g, &pose, (0.0, 2.5), 0.005, &params())
            .expect("a detour");
        assert!(
            b.abs() > 60f64.to_radians(),
            "round an arm: {}",
            b.to_degrees()
        );
        // Walled in on every side: no path, keep the heard bearing.
        for iy in c(-0.8)..=c(0.8) {
            g.add((c(-0.2), iy), 1.0);
        }
        nav.clear();
        assert_eq!(nav.bearing(&g, &pose, (0.0, 2.5), 0.005, &params()), None);
        // Bad input never plans.
        assert_eq!(
            nav.bearing(&g, &pose, (f64::NAN, 2.5), 0.005, &params()),
            None
        );
        assert_eq!(
            nav.bearing(&g, &pose, (0.0, f64::INFINITY), 0.005, &params()),
            None
        );
    }
}
