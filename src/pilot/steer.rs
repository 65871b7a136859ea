//! Gap steering on the obstacle memory: which way to go when the sound's
//! direction is blocked, and how fast.
//!
//! Purpose: with Table I's gains the approach force `k_v (r_d − r_s)`
//! (≈ 10 N two metres out) dwarfs the infrared braking `Σ β e^{−n d}` (a few
//! newtons even at contact), so the paper's controller drives into an
//! obstacle that lies across the way (docs/analysis.md finds β × 8 needed
//! at r_c = 1 m). Instead of retuning the paper's gains, the pilot hands the
//! reference model a bearing that is free and an approach error that the
//! free distance can absorb — the vector-field-histogram idea (Borenstein
//! and Koren, the paper's ref. 13) on the remembered infrared hits.
//!
//! The points: the obstacle memory's and, when the governor cut the speed
//! at the last tick, every point it limited by that the memory does not
//! hold (the beams' hits, the extended faces, the occupancy grid's cells),
//! all in the robot frame; the caller fills them only when a plan is due.
//! Planning round what binds the governor is what keeps the two from
//! deadlocking: the steering would otherwise keep choosing a way that the
//! governor keeps blocking (a grid cell or a face the memory lacks, a few
//! centimetres inside the keep radius), and the robot would stand there.
//!
//! Algorithm (robot frame, every `period_s`):
//! 1. free distance per direction: for candidate directions every
//!    `sector_deg` (plus the goal's own), the distance the body circle,
//!    inflated to `radius_m`, can travel straight before it meets a
//!    remembered point, up to `lookahead_m`. A point at range ρ, angle β
//!    blocks the directions within `asin(R/ρ)` of β, at
//!    `ρ cos(φ − β) − sqrt(R² − ρ² sin²(φ − β))`; a point inside the
//!    inflated body blocks the whole half-plane towards it;
//!    Also the side gap: how close (beyond the body) the points beside the
//!    swept corridor come, up to `gap_pref_m`. Only points up to the travel
//!    wanted, `r_d − r_s` (capped at `lookahead_m`), plus the body radius
//!    count: the speaker's own body lies beyond the body's front on arrival
//!    (by `r_s − body − speaker radius`, 8 cm with our defaults);
//! 2. the need is `min(lookahead_m, goal_fraction · (r_d − r_s))` (near the
//!    goal less room is needed: the speaker's own body is in the way
//!    there). The goal's direction is taken as it is when its free distance
//!    meets the need with the full side gap;
//! 3. otherwise the chosen direction minimizes
//!    `|φ − goal| + heading_weight·|φ| + free_weight·(1 − free/need)⁺ +
//!    gap_weight·(1 − gap/gap_pref_m)⁺` over the directions with at least
//!    `min(need, open_min_m)` free, plus `side_weight` for passing the
//!    obstacle on the other side than decided while the goal stays blocked
//!    (commitment, so the robot does not dither in front of an obstacle);
//!    with no such direction, the freest one;
//! 4. the controller gets the chosen bearing and the approach error
//!    `min(r_d − r_s, slow_gain·(free − stop_m), max_err_m)·max(cos φ, 0)`
//!    (negative down to −r_s: the model brakes), so it slows where the way
//!    is short and turns before it drives when the way is to the side. The
//!    cap `max_err_m` bounds the speed (with Table I's k_v = C_v the model's
//!    steady speed in m/s is the approach error in m): a perpendicular face
//!    enters the inflated body's corridor only ~0.35 m before contact with
//!    sensors 30° off the heading, and the model can brake at ~0.5 m/s².
//!    The error is also bounded by `slow_gain·(free ahead − stop_m)`, the
//!    free distance along the current heading, where the robot is actually
//!    going while it turns: below `stop_m` it is negative and the model
//!    brakes instead of coasting into an obstacle it is turning away from.
//!
//! Parameters: [`SteerParams`] is [`SteerConfig`] in run-time form plus
//! what is derived from it and the robot (the inflated radius, the sector
//! count). The fields it copies unchanged are documented once, on the
//! configuration, which the operator reads; the run-time struct stays a
//! flat `Copy` value, so the planner reads `p.lookahead_m` and not a nested
//! configuration.
//!
//! Invariants: no allocation (fixed sector array); outputs finite.

use super::SteerConfig;
use super::odometry::OdomPose;
use crate::controller::RobotConfig;
use std::f64::consts::{PI, TAU};

/// Most candidate directions.
pub(crate) const MAX_SECTORS: usize = 144;

/// Run-time parameters: `[pilot.steer]` with the robot's body. The fields
/// copied unchanged from [`SteerConfig`] are documented there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerParams {
    /// The body's radius (`[robot] body_radius_m`), m.
    pub body_radius_m: f64,
    /// Body radius plus [`SteerConfig::margin_m`]: the hard clearance, m.
    pub radius_m: f64,
    /// [`SteerConfig::lookahead_m`], m.
    pub lookahead_m: f64,
    /// [`SteerConfig::open_min_m`], m.
    pub open_min_m: f64,
    /// [`SteerConfig::gap_pref_m`], m.
    pub gap_pref_m: f64,
    /// Candidate directions: a full turn in steps of
    /// [`SteerConfig::sector_deg`], at most [`MAX_SECTORS`].
    pub sectors: usize,
    /// [`SteerConfig::heading_weight`].
    pub heading_weight: f64,
    /// [`SteerConfig::free_weight`], rad.
    pub free_weight: f64,
    /// [`SteerConfig::gap_weight`], rad.
    pub gap_weight: f64,
    /// [`SteerConfig::side_weight`], rad.
    pub side_weight: f64,
    /// [`SteerConfig::goal_fraction`].
    pub goal_fraction: f64,
    /// [`SteerConfig::slow_gain`].
    pub slow_gain: f64,
    /// [`SteerConfig::stop_m`], m.
    pub stop_m: f64,
    /// [`SteerConfig::max_err_m`], m.
    pub max_err_m: f64,
    /// [`SteerConfig::period_s`], s.
    pub period_s: f64,
    /// [`SteerConfig::final_approach_m`], m.
    pub final_approach_m: f64,
}

impl SteerParams {
    /// The run-time form of `[pilot.steer]` (validated) for the body of
    /// `robot`.
    pub(crate) fn new(st: &SteerConfig, robot: &RobotConfig) -> SteerParams {
        SteerParams {
            body_radius_m: robot.body_radius_m,
            radius_m: robot.body_radius_m + st.margin_m,
            lookahead_m: st.lookahead_m,
            open_min_m: st.open_min_m,
            gap_pref_m: st.gap_pref_m,
            free_weight: st.free_weight,
            gap_weight: st.gap_weight,
            sectors: ((360.0 / st.sector_deg).round() as usize).min(MAX_SECTORS),
            heading_weight: st.heading_weight,
            side_weight: st.side_weight,
            goal_fraction: st.goal_fraction,
            slow_gain: st.slow_gain,
            stop_m: st.stop_m,
            max_err_m: st.max_err_m,
            period_s: st.period_s,
            final_approach_m: st.final_approach_m,
        }
    }
}

/// The steering state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Steer {
    since_s: f64,
    /// Chosen direction in the odometry frame (held between plans).
    chosen_odom: Option<f64>,
    free_m: f64,
    /// Free distance straight ahead (the way the robot is moving).
    ahead_m: f64,
    side: f64,
    goal_blocked: bool,
    /// The last plan searched the costs (the goal's way was not clear
    /// with room to spare): the approach is then scaled by the heading
    /// error to the chosen way, weave included.
    steered: bool,
    free: [f64; MAX_SECTORS],
    gap: [f64; MAX_SECTORS],
}

impl Default for Steer {
    fn default() -> Self {
        Steer {
            since_s: f64::INFINITY,
            chosen_odom: None,
            free_m: 0.0,
            ahead_m: 0.0,
            side: 0.0,
            goal_blocked: false,
            steered: false,
            free: [0.0; MAX_SECTORS],
            gap: [0.0; MAX_SECTORS],
        }
    }
}

fn wrap(a: f64) -> f64 {
    crate::controller::fade::wrap_angle(a)
}

/// How a point at range `rho` and angle `d` off a direction limits motion
/// along it: `(free distance, side gap)` bounds, each `INFINITY` if none.
/// Points beyond `horizon_m` (the travel wanted) plus the body radius (the
/// body's front on arrival) are not in the way.
#[inline]
fn effect(rho: f64, d: f64, horizon_m: f64, p: &SteerParams) -> (f64, f64) {
    let (sd, cd) = d.sin_cos();
    let along = rho * cd;
    if along <= 0.0 || along > horizon_m + p.body_radius_m {
        return (f64::INFINITY, f64::INFINITY);
    }
    let lat = (rho * sd).abs();
    let r = p.radius_m;
    let free = if rho <= r {
        0.0
    } else if lat < r {
        (along - (r * r - lat * lat).sqrt()).max(0.0)
    } else {
        f64::INFINITY
    };
    let gap = if lat < p.body_radius_m + p.gap_pref_m {
        (lat - p.body_radius_m).max(0.0)
    } else {
        f64::INFINITY
    };
    (free, gap)
}

impl Steer {
    /// Forgets the plan.
    pub(crate) fn clear(&mut self) {
        *self = Steer::default();
    }

    /// Whether the goal's direction was blocked at the last plan.
    pub(crate) fn goal_blocked(&self) -> bool {
        self.goal_blocked
    }

    /// Free distance and side gap along robot-frame direction `phi`.
    fn along(points: &[(f64, f64)], phi: f64, horizon_m: f64, p: &SteerParams) -> (f64, f64) {
        let (mut f, mut g) = (p.lookahead_m, p.gap_pref_m);
        for &(rx, ry) in points {
            let (pf, pg) = effect(rx.hypot(ry), wrap(phi - ry.atan2(rx)), horizon_m, p);
            f = f.min(pf);
            g = g.min(pg);
        }
        (f, g)
    }

    /// Fills the sector arrays with free distances and side gaps.
    fn histogram(&mut self, points: &[(f64, f64)], horizon_m: f64, p: &SteerParams) {
        let n = p.sectors.clamp(8, MAX_SECTORS);
        let w = TAU / n as f64;
        self.free[..n].fill(p.lookahead_m);
        self.gap[..n].fill(p.gap_pref_m);
        let wide = p.body_radius_m + p.gap_pref_m;
        let reach = p.lookahead_m + p.radius_m.max(wide);
        for &(rx, ry) in points {
            let rho = rx.hypot(ry);
            if rho >= reach {
                continue;
            }
            let beta = ry.atan2(rx);
            // Directions within `h` of the point can be affected by it.
            let h = if rho <= wide {
                PI / 2.0
            } else {
                (wide / rho).asin()
            };
            let lo = ((beta - h + PI) / w).ceil() as i64;
            let hi = ((beta + h + PI) / w).floor() as i64;
            for kk in lo..=hi {
                let k = kk.rem_euclid(n as i64) as usize;
                let phi = -PI + k as f64 * w;
                let (f, g) = effect(rho, wrap(phi - beta), horizon_m, p);
                self.free[k] = self.free[k].min(f);
                self.gap[k] = self.gap[k].min(g);
            }
        }
    }

    /// Plans (when due) and returns the bearing and approach error to hand
    /// on for a goal at robot-frame bearing `goal_rad` whose approach error
    /// is `err_m = r_d − r_s` (`None`: no distance known). `weave_rad` is
    /// the part of `goal_rad` that is the weave's offset: it does not slow
    /// the approach. `points` gives the obstacle points in the robot frame
    /// at `pose`; it is called only when a plan is due.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update<'a>(
        &mut self,
        points: impl FnOnce() -> &'a [(f64, f64)],
        pose: &OdomPose,
        goal_rad: f64,
        weave_rad: f64,
        err_m: Option<f64>,
        r_s_m: f64,
        dt_s: f64,
        p: &SteerParams,
    ) -> (f64, Option<f64>) {
        if err_m.is_some_and(|e| e < p.final_approach_m) {
            self.chosen_odom = None;
            self.goal_blocked = false;
            return (goal_rad, err_m);
        }
        self.since_s += dt_s;
        if self.since_s >= p.period_s || self.chosen_odom.is_none() {
            self.since_s = 0.0;
            self.plan(points(), pose, goal_rad, err_m, p);
        }
        let chosen = match self.chosen_odom {
            Some(a) => wrap(a - pose.heading_rad),
            None => goal_rad,
        };
        let err = err_m.map(|e| {
            let room = p.slow_gain * (self.free_m - p.stop_m);
            // How far the way to go is from the heading: the goal's
            // without its weave, a way of the steering's own as it is.
            let turn = if self.steered {
                chosen
            } else {
                wrap(chosen - weave_rad)
            };
            let wanted = e.min(room).min(p.max_err_m) * turn.cos().max(0.0);
            // Whatever the chosen way, do not drive into what is ahead:
            // short of `stop_m` the error turns negative and the model brakes.
            let ahead = p.slow_gain * (self.ahead_m - p.stop_m);
            wanted.min(ahead).max(-r_s_m)
        });
        (chosen, err)
    }

    fn cost(&self, phi: f64, goal: f64, f: f64, g: f64, need: f64, p: &SteerParams) -> f64 {
        let off = wrap(phi - goal);
        let mut c = off.abs()
            + p.heading_weight * phi.abs()
            + p.free_weight * (1.0 - f / need.max(1e-9)).max(0.0)
            + p.gap_weight * (1.0 - g / p.gap_pref_m.max(1e-9)).max(0.0);
        if self.goal_blocked && self.side != 0.0 && off != 0.0 && off.signum() != self.side {
            c += p.side_weight;
        }
        c
    }

    fn plan(
        &mut self,
        points: &[(f64, f64)],
        pose: &OdomPose,
        goal: f64,
        err_m: Option<f64>,
        p: &SteerParams,
    ) {
        let need = err_m.map_or(p.lookahead_m, |e| {
            (p.goal_fraction * e).clamp(0.0, p.lookahead_m)
        });
        let open = need.min(p.open_min_m);
        // Only what lies before the keep distance is in the way (the
        // speaker's own body lies beyond it).
        let horizon = err_m.map_or(p.lookahead_m, |e| e.clamp(0.0, p.lookahead_m));
        let (gf, gg) = Self::along(points, goal, horizon, p);
        self.ahead_m = Self::along(points, 0.0, horizon, p).0;
        if gf >= need && gg >= p.gap_pref_m {
            // The way to the goal is clear with room to spare.
            self.goal_blocked = false;
            self.side = 0.0;
            self.free_m = gf;
            self.chosen_odom = Some(pose.heading_rad + goal);
            self.steered = false;
            return;
        }
        let was_blocked = self.goal_blocked;
        self.goal_blocked = gf < need;
        if !self.goal_blocked || !was_blocked {
            self.side = 0.0;
        }
        self.histogram(points, horizon, p);
        let n = p.sectors.clamp(8, MAX_SECTORS);
        let w = TAU / n as f64;
        let mut best: Option<(f64, f64, f64)> = None; // (cost, phi, free)
        if gf >= open {
            best = Some((self.cost(goal, goal, gf, gg, need, p), goal, gf));
        }
        let mut freest = (gf, goal);
        for k in 0..n {
            let phi = -PI + k as f64 * w;
            let f = self.free[k];
            if f > freest.0 {
                freest = (f, phi);
            }
            if f < open {
                continue;
            }
            let cost = self.cost(phi, goal, f, self.gap[k], need, p);
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, phi, f));
            }
        }
        let (phi, f) = match best {
            Some((_, phi, f)) => (phi, f),
            None => (freest.1, freest.0),
        };
        let off = wrap(phi - goal);
        if self.goal_blocked && self.side == 0.0 && off != 0.0 {
            self.side = off.signum();
        }
        self.free_m = f;
        self.chosen_odom = Some(pose.heading_rad + phi);
        // Also when the goal's own direction wins the costs: near an
        // obstacle the approach keeps the weave's slowing. Dropping it there
        // (steered only for `off != 0`) settles more runs but collides in
        // clutter (BENCHMARKS.md, "The steering's approach scaling").
        self.steered = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::SensorPose;
    use crate::pilot::memory::{MemoryParams, ObstacleMemory};

    /// One update of a robot at the origin (no weave, r_s = 0.5 m) among
    /// the memory's points, for a goal at `goal` with approach error `err`.
    fn step(s: &mut Steer, m: &ObstacleMemory, goal: f64, err: f64) -> (f64, Option<f64>) {
        let o = OdomPose::default();
        let pts: Vec<_> = m.points().map(|(x, y)| o.to_robot(x, y)).collect();
        s.update(|| &pts, &o, goal, 0.0, Some(err), 0.5, 0.01, &params())
    }

    fn params() -> SteerParams {
        SteerParams {
            body_radius_m: 0.32,
            radius_m: 0.38,
            lookahead_m: 1.0,
            open_min_m: 0.3,
            gap_pref_m: 0.15,
            sectors: 72,
            heading_weight: 0.2,
            free_weight: 1.0,
            gap_weight: 1.0,
            side_weight: 0.8,
            goal_fraction: 0.6,
            slow_gain: 1.0,
            stop_m: 0.1,
            max_err_m: 10.0,
            period_s: 0.0,
            final_approach_m: 0.2,
        }
    }

    fn mem_params() -> MemoryParams {
        MemoryParams {
            duration_s: 100.0,
            min_spacing_m: 0.001,
            forget_distance_m: 100.0,
            record_max_m: 10.0,
            cone_tan: 0.2,
            min_range_m: 0.0,
            max_range_m: 10.0,
        }
    }

    /// A memory holding a wall segment from `a` to `b` (robot at the origin
    /// facing +x), one point per 2 cm.
    fn wall(a: (f64, f64), b: (f64, f64)) -> ObstacleMemory {
        let mut m = ObstacleMemory::default();
        let mp = mem_params();
        let o = OdomPose::default();
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 0.02).ceil() as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            // Record as a sensor at the origin looking at the point.
            let s = SensorPose {
                x_m: 0.0,
                y_m: 0.0,
                beam_rad: y.atan2(x),
            };
            m.record(k % 16, &s, x.hypot(y), &o, &mp);
        }
        m
    }

    #[test]
    fn a_free_way_to_the_goal_is_taken_as_it_is() {
        let mut s = Steer::default();
        let m = ObstacleMemory::default();
        let (b, e) = step(&mut s, &m, 0.4, 2.0);
        assert!((b - 0.4).abs() < 1e-12);
        // Nothing in the way: the error is the goal's, scaled by cos φ.
        assert!((e.unwrap() - 0.9 * 0.4f64.cos()).abs() < 1e-9, "{e:?}");
        assert!(!s.goal_blocked());
    }

    #[test]
    fn a_wall_across_the_way_is_passed_at_its_nearer_end_and_the_approach_slows() {
        let p = params();
        // Wall 0.7 m ahead from y = −1.0 to y = +0.4: the left end is nearer.
        let m = wall((0.7, -1.0), (0.7, 0.4));
        let mut s = Steer::default();
        let (b, e) = step(&mut s, &m, 0.0, 2.0);
        assert!(s.goal_blocked());
        assert!(b > 0.3 && b < 1.3, "passes left: {b}");
        // The chosen way clears the wall's end by the inflated radius.
        let end = (0.7f64, 0.4f64);
        let lat = (end.1 * b.cos() - end.0 * b.sin()).abs();
        assert!(lat >= p.radius_m - 0.03, "{lat}");
        let e = e.unwrap();
        assert!(
            e <= 0.9 * b.cos() + 1e-12 && e < 0.5,
            "turns before it drives: {e}"
        );
        // Mirror image: passes right.
        let m = wall((0.7, 1.0), (0.7, -0.4));
        let mut s = Steer::default();
        let (b, _) = step(&mut s, &m, 0.0, 2.0);
        assert!(b < -0.3, "passes right: {b}");
    }

    #[test]
    fn a_way_of_its_own_is_slowed_by_its_own_turn_not_by_the_weave() {
        // The sound straight ahead, the weave's offset `w` turning the goal
        // left into a wall that leaves the way ahead open: the steering
        // takes a way of its own near the heading. That way has no weave in
        // it, so the approach it allows is scaled by its own angle off the
        // heading, the same for every `w`.
        let m = wall((0.6, 0.45), (0.6, 1.5));
        let o = OdomPose::default();
        let pts: Vec<_> = m.points().map(|(x, y)| o.to_robot(x, y)).collect();
        for w in [0.3, 0.4, 0.5] {
            let mut s = Steer::default();
            let (b, e) = s.update(|| &pts, &o, w, w, Some(2.0), 0.5, 0.01, &params());
            assert!(s.goal_blocked(), "{w}");
            let e = e.unwrap();
            assert!(b.abs() < 0.3, "{w}: the way ahead, {b}");
            let room = s.free_m - params().stop_m;
            assert!((e - room.min(2.0) * b.cos()).abs() < 1e-12, "{w}: {b} {e}");
        }
    }

    #[test]
    fn the_side_is_kept_while_the_goal_stays_blocked() {
        // A symmetric wall: either side would do; once one is chosen, a
        // slightly cheaper other side must not win.
        let m = wall((0.7, -0.6), (0.7, 0.6));
        let mut s = Steer::default();
        let (b1, _) = step(&mut s, &m, 0.0, 2.0);
        let (b2, _) = step(&mut s, &m, -0.05 * b1.signum(), 2.0);
        assert_eq!(b1.signum(), b2.signum(), "{b1} {b2}");
    }

    #[test]
    fn boxed_in_it_turns_to_the_freest_direction_and_brakes() {
        let o = OdomPose::default();
        let mut m = wall((0.5, -0.5), (0.5, 0.5));
        let mp = mem_params();
        for (a, b) in [((0.5, 0.5), (-0.5, 0.5)), ((0.5, -0.5), (-0.5, -0.5))] {
            let side = wall(a, b);
            for (x, y) in side.points() {
                let s = SensorPose {
                    x_m: 0.0,
                    y_m: 0.0,
                    beam_rad: y.atan2(x),
                };
                m.record(3, &s, x.hypot(y), &o, &mp);
            }
        }
        let mut s = Steer::default();
        let (b, e) = step(&mut s, &m, 0.0, 2.0);
        assert!(b.abs() > 2.5, "turns to the open back: {b}");
        assert!(e.unwrap() <= 0.0, "no approach: {e:?}");
    }

    #[test]
    fn near_the_goal_the_steering_stands_aside() {
        let m = wall((0.5, -0.3), (0.5, 0.3));
        let mut s = Steer::default();
        let (b, e) = step(&mut s, &m, 0.1, 0.1);
        assert_eq!((b, e), (0.1, Some(0.1)));
    }
}
