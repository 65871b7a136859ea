//! The stopping-distance governor: limits a wheel-speed pair so that the
//! body can always stop before it reaches any known obstacle point.
//!
//! Model. The body is a circle of `body_radius_m`; keeping `margin_m` means
//! keeping a circle of `R = body_radius_m + margin_m` off every point. A
//! setpoint `(v, φ̇)` drives the centre along an arc of curvature `κ = φ̇/v`
//! (a straight line for κ ≈ 0). For every obstacle point `p` (robot frame)
//! [`Sweep::free_travel`] gives the arc length `s` the centre may travel
//! before the R-circle touches `p` — the exact first contact of a circle sweeping an
//! arc, so a body edge that swings sideways into a point beside the robot
//! while it turns is covered as well as a point straight ahead.
//!
//! A point measured `t_age` ago, acted upon one control period later and
//! followed by the drives after their latency, is reached after the robot
//! has travelled `v·t` (`t = t_age + sensor_delay + period + latency`) at
//! its present speed and then `v²/(2a)` braking at the configured
//! deceleration `a`. The largest safe speed therefore solves
//! `v·t + v²/(2a) = s`:  `v_max = a·(√(t² + 2s/a) − t)`.
//!
//! When `|v| > v_max` the forward speed is cut to `v_max` and the yaw rate
//! is kept: a circle turning on the spot sweeps nothing, so the pilot can
//! always turn away from what blocks it. Cutting `v` with `φ̇` kept tightens
//! the arc; the check is repeated on the new arc (at most [`PASSES`]).
//!
//! Points already inside the R-circle stop only motion towards them
//! (`p·ṫ > 0` at the start of the arc), so a robot that ends up nearer than
//! the margin can still back or turn away.
//!
//! Reversing blind: on a robot none of whose beams looks backwards the
//! points behind it are only what was seen before, so nothing it never saw
//! (a wall it has not yet faced) would limit a backward arc. The caller
//! ([`super::Governor::limit`]) then adds the map's unknown cells behind the
//! robot as points, or, with no map, passes `reverse_max_mps` 0, and a
//! backward speed is cut to zero before the points are looked at. Turning
//! on the spot is still free.
//!
//! Cost: a point whose straight-line distance already allows the present
//! speed (`|p| − R` is a lower bound of every arc length, and
//! `safe_speed(s) ≥ u ⟺ s ≥ u·t + u²/(2a)`) is skipped with one squared
//! comparison, no root and no trigonometry; only the points near enough to
//! matter pay for an `atan2` and an `acos`. A later pass looks only at the
//! points the pass before did not skip: its speed is lower and the bound
//! grows with the speed, so it would skip them too (the same verdict, bit
//! for bit). The arc's radius and `u²/(2a)` are computed once per pass and
//! per change of `u`, not per point.
//!
//! Invariants: pure, no allocation; the output speed magnitude never
//! exceeds the input's forward speed, and the yaw rate is the input's;
//! finite inputs give finite outputs.

/// Refinement passes after cutting the speed (the arc tightens).
pub(crate) const PASSES: usize = 3;

/// Points a pass hands on to the next at most (the length of the scratch
/// the caller keeps for [`govern`]); beyond that the next pass looks at
/// every point again (same result, more work).
pub(crate) const CANDIDATES: usize = 256;

/// The governor's run-time parameters (validated `[safety]` plus the robot's
/// geometry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GovernorParams {
    /// Body radius plus the margin, m.
    pub keep_radius_m: f64,
    /// Braking deceleration, m/s².
    pub decel_mps2: f64,
    /// Delay added to every point: sensor delay is added per reading by the
    /// caller; this is the control period is added per call, plus the
    /// driver latency, s.
    pub driver_latency_s: f64,
    /// The sensor's own conversion delay, s.
    pub sensor_delay_s: f64,
    /// Wheel radius, m.
    pub wheel_radius_m: f64,
    /// Half the track, m.
    pub half_track_m: f64,
    /// Largest backward speed of the body's centre, m/s: `f64::INFINITY`
    /// (reversing is governed by the points like driving forward; what
    /// [`super::SafetyParams::new`] builds), or 0 for one tick of a robot
    /// that cannot see behind itself and has no map
    /// ([`super::Governor::limit`]).
    pub reverse_max_mps: f64,
}

/// An obstacle point in the robot frame, with the age of its measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Point {
    /// x forward, m.
    pub x_m: f64,
    /// y left, m.
    pub y_m: f64,
    /// Time since it was measured (0 for a point carried by odometry), s.
    pub age_s: f64,
}

/// What the governor did to one setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Verdict {
    /// Wheel speeds `[left, right]` after the governor, rad/s.
    pub wheels_radps: [f64; 2],
    /// Whether the forward speed was cut.
    pub limited: bool,
    /// The largest safe forward speed on the final arc, m/s (∞: nothing in
    /// reach).
    pub v_max_mps: f64,
}

/// Arc length the centre may travel along curvature `kappa` (forward) before
/// a circle of `r` touches `(x, y)`; `f64::INFINITY` when it never does.
#[cfg(test)]
pub(crate) fn free_travel(x: f64, y: f64, kappa: f64, r: f64) -> f64 {
    Sweep::new(kappa, r).free_travel(x, y)
}

/// A circle of radius `r` swept along an arc of curvature `kappa`, with
/// what every point's [`Sweep::free_travel`] needs computed once.
#[derive(Debug, Clone, Copy)]
struct Sweep {
    r: f64,
    r2: f64,
    /// |κ| < 1e-6: a straight line.
    straight: bool,
    /// Signed radius `1/κ`, its magnitude and sign.
    rho: f64,
    ra: f64,
    sign: f64,
}

impl Sweep {
    fn new(kappa: f64, r: f64) -> Sweep {
        let rho = 1.0 / kappa;
        Sweep {
            r,
            r2: r * r,
            straight: kappa.abs() < 1e-6,
            rho,
            ra: rho.abs(),
            sign: rho.signum(),
        }
    }

    /// Arc length the centre may travel before the circle touches
    /// `(x, y)`; `f64::INFINITY` when it never does.
    fn free_travel(&self, x: f64, y: f64) -> f64 {
        let (r, ra) = (self.r, self.ra);
        let d2 = x * x + y * y;
        if d2 < self.r2 {
            // Already within the circle: block only motion towards the point.
            return if x > 0.0 { 0.0 } else { f64::INFINITY };
        }
        if self.straight {
            if y.abs() >= r || x <= 0.0 {
                return f64::INFINITY;
            }
            return (x - (self.r2 - y * y).sqrt()).max(0.0);
        }
        let (bx, by) = (x, y - self.rho);
        let q = (bx * bx + by * by).sqrt();
        if (q - ra).abs() >= r {
            return f64::INFINITY;
        }
        // Travel angle round the arc's centre to the point's angular position.
        let mut phi = x.atan2(ra - y * self.sign);
        if phi < 0.0 {
            phi += std::f64::consts::TAU;
        }
        let c = ((ra * ra + q * q - self.r2) / (2.0 * ra * q)).clamp(-1.0, 1.0);
        ((phi - c.acos()).max(0.0)) * ra
    }
}

/// Largest speed from which the robot stops within `s` after a delay `t`.
pub(crate) fn safe_speed(s: f64, t: f64, decel: f64) -> f64 {
    if s <= 0.0 {
        return 0.0;
    }
    if s == f64::INFINITY {
        return f64::INFINITY;
    }
    decel * ((t * t + 2.0 * s / decel).sqrt() - t)
}

/// One pass of [`govern`] at `speed` along `sweep`: the smallest safe
/// speed over the points that could limit it (`f64::INFINITY`, or at least
/// `speed`, when none does), and how many indices of the points it did not
/// skip it left at the front of `kept_at` (`None`: more than fit). It looks
/// at the points `kept_at[..k]` when `listed` is `Some(k)`, else at all.
/// `mirror`: (−1 when reversing else 1, the delay before braking of a
/// fresh point).
fn pass(
    p: &GovernorParams,
    sweep: &Sweep,
    speed: f64,
    mirror: (f64, f64),
    points: &[Point],
    kept_at: &mut [u32],
    listed: Option<usize>,
) -> (f64, Option<usize>) {
    // |p| − R bounds every arc length from below, so a point with
    // safe_speed(|p| − R) ≥ u cannot limit u; that is
    // |p| ≥ R + u·t + u²/(2a), compared squared (no root).
    let mut at = Bound::new(p, speed, mirror);
    let (mut kept, mut spilled) = (0, false);
    match listed {
        None => {
            for (i, pt) in points.iter().enumerate() {
                if at.consider(p, sweep, pt) {
                    match kept_at.get_mut(kept) {
                        Some(slot) => {
                            *slot = i as u32;
                            kept += 1;
                        }
                        None => spilled = true,
                    }
                }
            }
        }
        Some(k) => {
            // In place: `kept ≤ j`, so what is still to be read is intact.
            for j in 0..k {
                let i = kept_at[j] as usize;
                if at.consider(p, sweep, &points[i]) {
                    kept_at[kept] = i as u32;
                    kept += 1;
                }
            }
        }
    }
    (at.v_max, (!spilled).then_some(kept))
}

/// A pass's running bound: the smallest safe speed so far, and the skip
/// test's `u = min(speed, v_max)` and `u²/(2a)` (recomputed only when
/// `v_max` falls).
struct Bound {
    speed: f64,
    sx: f64,
    base_t: f64,
    v_max: f64,
    u: f64,
    brake: f64,
}

impl Bound {
    fn new(p: &GovernorParams, speed: f64, (sx, base_t): (f64, f64)) -> Bound {
        Bound {
            speed,
            sx,
            base_t,
            v_max: f64::INFINITY,
            u: speed,
            brake: speed * speed / (2.0 * p.decel_mps2),
        }
    }

    /// Whether `pt` was looked at (not skipped); lowers `v_max` by it.
    #[inline(always)]
    fn consider(&mut self, p: &GovernorParams, sweep: &Sweep, pt: &Point) -> bool {
        let t = self.base_t + pt.age_s.max(0.0);
        let (x, y) = (self.sx * pt.x_m, pt.y_m);
        let need = p.keep_radius_m + self.u * t + self.brake;
        if x * x + y * y >= need * need {
            return false;
        }
        let limit = safe_speed(sweep.free_travel(x, y), t, p.decel_mps2);
        if limit < self.v_max {
            self.v_max = limit;
            self.u = self.speed.min(self.v_max);
            self.brake = self.u * self.u / (2.0 * p.decel_mps2);
        }
        true
    }
}

/// Limits `wheels_radps` (`[left, right]`) so that the body stops before
/// every point of `points`; `period_s` is the control period; `kept_at`:
/// scratch for the points a pass hands on (any length, [`CANDIDATES`]
/// in [`super::Governor`]).
pub(crate) fn govern(
    p: &GovernorParams,
    wheels_radps: [f64; 2],
    period_s: f64,
    points: &[Point],
    kept_at: &mut [u32],
) -> Verdict {
    let (rw, b) = (p.wheel_radius_m, p.half_track_m);
    let [l, r] = wheels_radps;
    let v = rw * (l + r) / 2.0;
    let w = rw * (r - l) / (2.0 * b);
    let unchanged = Verdict {
        wheels_radps,
        limited: false,
        v_max_mps: f64::INFINITY,
    };
    if !(v.is_finite() && w.is_finite()) || v.abs() < 1e-6 {
        return unchanged;
    }
    if v < 0.0 && -v > p.reverse_max_mps {
        let v_new = -p.reverse_max_mps;
        return Verdict {
            wheels_radps: [(v_new - w * b) / rw, (v_new + w * b) / rw],
            limited: true,
            v_max_mps: p.reverse_max_mps,
        };
    }
    if points.is_empty() {
        return unchanged;
    }
    let base_t = p.sensor_delay_s + period_s.max(0.0) + p.driver_latency_s;
    let (speed, limited, v_max) = passes(p, (v, w), base_t, points, kept_at);
    if !limited {
        return Verdict {
            v_max_mps: v_max,
            ..unchanged
        };
    }
    let v_new = v.signum() * speed;
    Verdict {
        wheels_radps: [(v_new - w * b) / rw, (v_new + w * b) / rw],
        limited: true,
        v_max_mps: v_max,
    }
}

/// [`govern`]'s passes for the body speeds `(v, w)` (`v` not 0): the
/// speed magnitude to keep, whether it was cut, and the last pass's
/// smallest safe speed; `base_t`: the delay before braking of a fresh
/// point.
fn passes(
    p: &GovernorParams,
    (v, w): (f64, f64),
    base_t: f64,
    points: &[Point],
    kept_at: &mut [u32],
) -> (f64, bool, f64) {
    // Reverse: mirror x and the turn, and look forward.
    let (sx, sw) = if v < 0.0 { (-1.0, -1.0) } else { (1.0, 1.0) };
    // The points a pass did not skip (indices into `points`, in
    // `kept_at`); a later pass looks only at them (`listed`), because it
    // skips every point an earlier one skipped: its speed is lower, and the
    // bound below grows with the speed.
    let mut listed: Option<usize> = None;
    refine(v.abs(), |speed| {
        let sweep = Sweep::new(sw * w / speed.max(1e-9), p.keep_radius_m);
        let (v_max, kept) = pass(p, &sweep, speed, (sx, base_t), points, kept_at, listed);
        listed = kept;
        v_max
    })
}

/// Up to [`PASSES`] passes from `speed`: `pass(u)` gives the smallest
/// safe speed on the arc driven at `u`; a speed above it is cut to it and
/// the (tighter) arc looked at again. Returns what [`passes`] does.
fn refine(speed: f64, mut pass: impl FnMut(f64) -> f64) -> (f64, bool, f64) {
    let mut speed = speed;
    let mut limited = false;
    let mut v_max = f64::INFINITY;
    for _ in 0..PASSES {
        v_max = pass(speed);
        if speed <= v_max {
            break;
        }
        speed = v_max;
        limited = true;
        if speed < 1e-6 {
            speed = 0.0;
            break;
        }
    }
    (speed, limited, v_max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> GovernorParams {
        GovernorParams {
            keep_radius_m: 0.37,
            decel_mps2: 0.3,
            driver_latency_s: 0.02,
            sensor_delay_s: 0.01,
            wheel_radius_m: 0.03,
            half_track_m: 0.25,
            reverse_max_mps: f64::INFINITY,
        }
    }

    /// [`govern`] with a scratch of its own.
    fn gov(p: &GovernorParams, wh: [f64; 2], dt: f64, points: &[Point]) -> Verdict {
        govern(p, wh, dt, points, &mut [0; CANDIDATES])
    }

    fn wheels(v: f64, w: f64) -> [f64; 2] {
        let p = params();
        [
            (v - w * p.half_track_m) / p.wheel_radius_m,
            (v + w * p.half_track_m) / p.wheel_radius_m,
        ]
    }

    fn body(p: &GovernorParams, wh: [f64; 2]) -> (f64, f64) {
        let v = p.wheel_radius_m * (wh[0] + wh[1]) / 2.0;
        let w = p.wheel_radius_m * (wh[1] - wh[0]) / (2.0 * p.half_track_m);
        (v, w)
    }

    #[test]
    fn straight_free_travel_is_the_gap_to_the_circle() {
        assert!((free_travel(1.0, 0.0, 0.0, 0.37) - 0.63).abs() < 1e-12);
        let s = free_travel(1.0, 0.2, 0.0, 0.37);
        assert!((s - (1.0 - (0.37f64.powi(2) - 0.04).sqrt())).abs() < 1e-12);
        assert_eq!(free_travel(1.0, 0.5, 0.0, 0.37), f64::INFINITY);
        assert_eq!(free_travel(-1.0, 0.0, 0.0, 0.37), f64::INFINITY);
    }

    #[test]
    fn arc_free_travel_matches_a_marched_sweep() {
        // March the centre along the arc and find first contact numerically.
        for &(x, y, kappa) in &[
            (0.6, 0.5, 1.5),
            (0.2, 0.55, 2.0),
            (0.9, -0.3, -0.8),
            (0.1, -0.6, -3.0),
            (0.7, 0.0, 0.5),
        ] {
            let r = 0.37;
            let exact = free_travel(x, y, kappa, r);
            let mut marched = f64::INFINITY;
            let ds = 1e-5;
            for k in 0..700_000 {
                let s = f64::from(k) * ds;
                let a = s * kappa;
                let (cx, cy) = (a.sin() / kappa, (1.0 - a.cos()) / kappa);
                if (cx - x).hypot(cy - y) <= r {
                    marched = s;
                    break;
                }
            }
            assert!(
                (exact - marched).abs() < 1e-3 || (exact.is_infinite() && marched.is_infinite()),
                "({x},{y},κ={kappa}): exact {exact} marched {marched}"
            );
        }
    }

    #[test]
    fn a_point_beside_the_robot_blocks_a_turn_towards_it_only() {
        // A point at the left, just outside the circle: a left arc swings the
        // body into it, a right arc or straight line does not.
        let (x, y) = (0.2, 0.40);
        assert!(free_travel(x, y, 2.0, 0.37) < 0.2);
        assert_eq!(free_travel(x, y, 0.0, 0.37), f64::INFINITY);
        assert_eq!(free_travel(x, y, -2.0, 0.37), f64::INFINITY);
    }

    #[test]
    fn stopping_distance_at_the_safe_speed_is_the_free_travel() {
        let (s, t, a) = (0.4, 0.05, 0.3);
        let v = safe_speed(s, t, a);
        assert!((v * t + v * v / (2.0 * a) - s).abs() < 1e-12);
        assert_eq!(safe_speed(0.0, t, a), 0.0);
        assert_eq!(safe_speed(f64::INFINITY, t, a), f64::INFINITY);
    }

    #[test]
    fn cuts_speed_before_a_wall_and_keeps_the_yaw_rate() {
        let p = params();
        let pts = [Point {
            x_m: 0.6,
            y_m: 0.0,
            age_s: 0.02,
        }];
        let out = gov(&p, wheels(0.4, 0.2), 0.005, &pts);
        assert!(out.limited);
        let (v, w) = body(&p, out.wheels_radps);
        assert!((0.0..0.4).contains(&v), "{v}");
        assert!((w - 0.2).abs() < 1e-9, "{w}");
        // Far away: untouched.
        let far = [Point { x_m: 3.0, ..pts[0] }];
        let out = gov(&p, wheels(0.4, 0.2), 0.005, &far);
        assert!(!out.limited);
        assert_eq!(out.wheels_radps, wheels(0.4, 0.2));
    }

    #[test]
    fn a_closed_loop_approach_stops_short_of_the_point() {
        // Drive straight at a point at the governor's speeds, braking no
        // harder than the model assumes, with the modelled delays: it never
        // comes inside the keep radius.
        let p = params();
        let pts = [Point {
            x_m: 1.2,
            y_m: 0.05,
            age_s: 0.0,
        }];
        let dt = 0.005;
        let delay = ((p.sensor_delay_s + dt + p.driver_latency_s) / dt).round() as usize;
        let mut queue = vec![0.45; delay];
        let (mut x, mut v) = (0.0, 0.45);
        for _ in 0..4000 {
            let rel = [Point {
                x_m: pts[0].x_m - x,
                ..pts[0]
            }];
            let out = gov(&p, wheels(0.45, 0.0), dt, &rel);
            queue.push(body(&p, out.wheels_radps).0);
            let target = queue.remove(0);
            v = if target < v {
                (v - p.decel_mps2 * dt).max(target)
            } else {
                target
            };
            x += v * dt;
        }
        let gap = (pts[0].x_m - x).hypot(pts[0].y_m);
        // Within the discretisation of the 5 ms loop.
        assert!(gap >= p.keep_radius_m - 3e-3, "gap {gap}");
        assert!(gap < p.keep_radius_m + 0.05, "stopped early: {gap}");
    }

    #[test]
    fn inside_the_margin_it_may_back_away_but_not_advance() {
        let p = params();
        let pts = [Point {
            x_m: 0.35,
            y_m: 0.0,
            age_s: 0.0,
        }];
        let fwd = gov(&p, wheels(0.2, 0.0), 0.005, &pts);
        assert!(body(&p, fwd.wheels_radps).0.abs() < 1e-12);
        let back = gov(&p, wheels(-0.05, 0.0), 0.005, &pts);
        assert!(!back.limited);
        // Turning on the spot is never limited.
        let spin = gov(&p, wheels(0.0, 1.0), 0.005, &pts);
        assert!(!spin.limited);
    }

    #[test]
    fn a_robot_blind_behind_does_not_back_up_but_still_turns() {
        let p = GovernorParams {
            reverse_max_mps: 0.0,
            ..params()
        };
        // No point anywhere: backing up is still cut, the yaw rate kept.
        let out = gov(&p, wheels(-0.1, 0.5), 0.005, &[]);
        assert!(out.limited);
        let (v, w) = body(&p, out.wheels_radps);
        assert!(v.abs() < 1e-12, "{v}");
        assert!((w - 0.5).abs() < 1e-9, "{w}");
        // Forward and on-the-spot turns are untouched.
        assert!(!gov(&p, wheels(0.1, 0.5), 0.005, &[]).limited);
        assert!(!gov(&p, wheels(0.0, 1.0), 0.005, &[]).limited);
        // With a sensor behind (∞) the same reverse passes.
        assert!(!gov(&params(), wheels(-0.1, 0.5), 0.005, &[]).limited);
    }

    // The governor's passes as they were before a pass handed its
    // candidates on and the sweep was computed once per pass: the fast
    // ones must agree with them bit for bit.
    fn free_travel_reference(x: f64, y: f64, kappa: f64, r: f64) -> f64 {
        let d2 = x * x + y * y;
        if d2 < r * r {
            // Already within the circle: block only motion towards the point.
            return if x > 0.0 { 0.0 } else { f64::INFINITY };
        }
        if kappa.abs() < 1e-6 {
            if y.abs() >= r || x <= 0.0 {
                return f64::INFINITY;
            }
            return (x - (r * r - y * y).sqrt()).max(0.0);
        }
        let rho = 1.0 / kappa;
        let ra = rho.abs();
        let (bx, by) = (x, y - rho);
        let q = (bx * bx + by * by).sqrt();
        if (q - ra).abs() >= r {
            return f64::INFINITY;
        }
        // Travel angle round the arc's centre to the point's angular position.
        let mut phi = x.atan2(ra - y * rho.signum());
        if phi < 0.0 {
            phi += std::f64::consts::TAU;
        }
        let c = ((ra * ra + q * q - r * r) / (2.0 * ra * q)).clamp(-1.0, 1.0);
        ((phi - c.acos()).max(0.0)) * ra
    }

    fn passes_reference(
        p: &GovernorParams,
        v: f64,
        w: f64,
        base_t: f64,
        points: &[Point],
    ) -> (f64, bool, f64) {
        let (sx, sw) = if v < 0.0 { (-1.0, -1.0) } else { (1.0, 1.0) };
        refine(v.abs(), |speed| {
            let kappa = sw * w / speed.max(1e-9);
            let mut v_max = f64::INFINITY;
            for pt in points {
                let t = base_t + pt.age_s.max(0.0);
                let (x, y) = (sx * pt.x_m, pt.y_m);
                let u = speed.min(v_max);
                let need = p.keep_radius_m + u * t + u * u / (2.0 * p.decel_mps2);
                if x * x + y * y >= need * need {
                    continue;
                }
                let s = free_travel_reference(x, y, kappa, p.keep_radius_m);
                v_max = v_max.min(safe_speed(s, t, p.decel_mps2));
            }
            v_max
        })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]
        #[test]
        fn the_fast_passes_are_the_plain_ones_bit_for_bit(
            // Outside the keep radius (0.37 m), where the arc decides; up
            // to 700, more than a pass hands on.
            pts in proptest::collection::vec((0.38f64..1.1, -3.2f64..3.2, 0.0f64..0.2), 0..700),
            v in -0.5f64..0.5,
            w in -2.0f64..2.0,
            straight in proptest::bool::ANY,
        ) {
            let p = params();
            let w = if straight { 0.0 } else { w };
            let points: Vec<Point> = pts
                .iter()
                .map(|&(r, a, age_s)| Point { x_m: r * a.cos(), y_m: r * a.sin(), age_s })
                .collect();
            let v = if v.abs() < 1e-6 { 0.1 } else { v };
            let fast = passes(&p, (v, w), 0.035, &points, &mut [0; CANDIDATES]);
            let plain = passes_reference(&p, v, w, 0.035, &points);
            proptest::prop_assert_eq!(fast.0.to_bits(), plain.0.to_bits());
            proptest::prop_assert_eq!(fast.1, plain.1);
            proptest::prop_assert_eq!(fast.2.to_bits(), plain.2.to_bits());
        }
    }
}
