//! The sound carried by odometry: an estimate heard some time ago, moved
//! into the robot frame of now.
//!
//! Purpose: an estimate describes the source as the robot stood when its
//! hop was heard. In a live room most hops can be gated
//! (`daemon::logic::sound_hold` then keeps the last valid one, with its
//! age), and the robot keeps turning while it waits: at the shipped wheel
//! limit it turns 1.8 rad/s on the spot, 30° in 0.3 s. Steering by the
//! held bearing as if it were new turns the robot past the source, the next
//! valid hop turns it back, and a run can swing ±90° round the source for a
//! minute (the simulator's reverberant-1-7, session s30). The robot knows
//! how it moved since the hop (its odometry), so the held estimate can be
//! carried to the pose of now, which is what a static source does.
//!
//! Algorithm: [`PoseHistory`] keeps odometry poses at least
//! [`SPACING_S`] apart, [`HISTORY`] of them (the newest slot is rewritten
//! until it is that far from the one before, so the history spans at least
//! `HISTORY × SPACING_S` = 2.05 s at any control rate, each step's pose at
//! 200 Hz and below). For a sound of age `a`, the pose `p_h` nearest the
//! step clock's `now − a` (binary search) stands for the pose at the hop;
//! there is none for an age older than the history. With a distance `d`,
//! the source `s = p_h ⊕ d·(cos ψ, sin ψ)` (odometry frame) is seen from
//! the pose of now `p`: bearing `atan2(y_r, x_r)` and distance `|s − p|` of
//! `(x_r, y_r) = p.to_robot(s)`. Without a distance only the turn is
//! undone: `ψ − (φ − φ_h)`, wrapped to (−π, π].
//!
//! The pilot carries a valid sound up to `[pilot.carry] max_age_s` old
//! ([`Held`]). It knows a hop again by its bearing and distance, which the
//! sound hold hands on unchanged while only the age grows. When it first
//! hears a hop, it resolves front/back once (the belief of that moment, the
//! age capped at the controller's `sound_max_age_s`), and from then on
//! carries that resolved sound: a belief that changes later is about later
//! hops, not about this one. A hop resolved as "behind" also judges the
//! crossover by odometry (`FrontBack::turned_round`): once the robot has
//! turned it within `π − crossover` of the heading, the source is in front,
//! which the raw crossover cannot see in a hop that never changes. The age
//! handed on is capped at `sound_max_age_s`, so the hop counts as fresh up
//! to `max_age_s`; older, it is handed on as it came, and fades.
//!
//! Invariants: no allocation (a fixed ring); a non-finite bearing, distance
//! or pose is handed on unchanged (the controller faults on what is
//! malformed, and carrying must not hide it); [`carry`] changes neither the
//! age nor the validity, and the pilot caps the age only up to `max_age_s`,
//! so a hold still ends.

use super::odometry::OdomPose;
use crate::controller::SoundInput;
use crate::controller::fade::wrap_angle;

/// Slots of history.
pub(crate) const HISTORY: usize = 512;

/// Least time between two slots, s (a little under the shipped 5 ms step,
/// so that each of its steps gets a slot despite rounding).
pub(crate) const SPACING_S: f64 = 0.004;

/// Odometry poses of the last seconds, newest last (the module docs).
#[derive(Debug, Clone)]
pub(crate) struct PoseHistory {
    poses: [OdomPose; HISTORY],
    /// The step clock at each pose, s; increasing in ring order.
    t_s: [f64; HISTORY],
    /// The slot of the newest pose.
    newest: usize,
    /// How many slots hold a pose.
    len: usize,
    /// Time summed over the steps, s.
    clock_s: f64,
}

impl Default for PoseHistory {
    fn default() -> PoseHistory {
        PoseHistory {
            poses: [OdomPose::default(); HISTORY],
            t_s: [0.0; HISTORY],
            newest: 0,
            len: 0,
            clock_s: 0.0,
        }
    }
}

impl PoseHistory {
    /// Records the pose at the end of a step of `dt_s` (finite, > 0: the
    /// pilot only calls this for well-formed steps).
    pub(crate) fn push(&mut self, pose: OdomPose, dt_s: f64) {
        self.clock_s += dt_s;
        let settled = self.len >= 2 && {
            let before = (self.newest + HISTORY - 1) % HISTORY;
            self.t_s[self.newest] - self.t_s[before] >= SPACING_S
        };
        if self.len < 2 || settled {
            if self.len > 0 {
                self.newest = (self.newest + 1) % HISTORY;
            }
            self.len = (self.len + 1).min(HISTORY);
        }
        self.poses[self.newest] = pose;
        self.t_s[self.newest] = self.clock_s;
    }

    /// The slot `k` places before the newest.
    fn slot(&self, k: usize) -> usize {
        (self.newest + HISTORY - k) % HISTORY
    }

    /// The pose nearest `age_s` before the newest, if the history reaches
    /// that far back.
    pub(crate) fn at_age(&self, age_s: f64) -> Option<OdomPose> {
        if self.len == 0 || !(age_s.is_finite() && age_s >= 0.0) {
            return None;
        }
        let target = self.clock_s - age_s;
        if target < self.t_s[self.slot(self.len - 1)] {
            return None;
        }
        // The fewest places back `k` whose slot is at or before `target`.
        let (mut lo, mut hi) = (0, self.len - 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.t_s[self.slot(mid)] <= target {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        let i = self.slot(lo);
        let pick = if lo > 0 {
            let later = self.slot(lo - 1);
            if self.t_s[later] - target < target - self.t_s[i] {
                later
            } else {
                i
            }
        } else {
            i
        };
        Some(self.poses[pick])
    }
}

/// The hop the pilot carries: its values as it came (to know it again on
/// the next step), the sound it was resolved to when first heard
/// (front/back applied then, and not again), and the pose it was heard at.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Held {
    bearing_bits: u64,
    distance_bits: Option<u64>,
    age_s: f64,
    resolved: SoundInput,
    then: OdomPose,
    /// Whether it was resolved as "behind".
    pub(crate) behind: bool,
}

impl Held {
    /// `raw` as it came, resolved to `resolved` at pose `then`.
    pub(crate) fn new(
        raw: &SoundInput,
        resolved: SoundInput,
        then: OdomPose,
        behind: bool,
    ) -> Held {
        Held {
            bearing_bits: raw.bearing_rad.to_bits(),
            distance_bits: raw.distance_m.map(f64::to_bits),
            age_s: raw.age_s,
            resolved,
            then,
            behind,
        }
    }

    /// Whether `raw` is this hop again: the same values, no younger. (The
    /// sound hold hands on one hop unchanged but for its age; two hops
    /// with bit-identical bearing and distance are the same sound.)
    pub(crate) fn is(&self, raw: &SoundInput) -> bool {
        raw.bearing_rad.to_bits() == self.bearing_bits
            && raw.distance_m.map(f64::to_bits) == self.distance_bits
            && raw.age_s >= self.age_s
    }

    /// The hop, `age_s` old now, carried to `now`, its age capped at
    /// `fresh_s`.
    pub(crate) fn carried(&mut self, age_s: f64, fresh_s: f64, now: OdomPose) -> SoundInput {
        self.age_s = age_s;
        let s = SoundInput {
            age_s: age_s.min(fresh_s),
            ..self.resolved
        };
        carry(s, self.then, now)
    }
}

/// `sound`, heard at pose `then`, as seen from `now` (the module docs).
pub(crate) fn carry(sound: SoundInput, then: OdomPose, now: OdomPose) -> SoundInput {
    let psi = sound.bearing_rad;
    let finite = psi.is_finite()
        && then.x_m.is_finite()
        && then.y_m.is_finite()
        && then.heading_rad.is_finite()
        && now.x_m.is_finite()
        && now.y_m.is_finite()
        && now.heading_rad.is_finite();
    if !finite {
        return sound;
    }
    match sound.distance_m {
        Some(d) if d.is_finite() && d > 0.0 => {
            let (s, c) = psi.sin_cos();
            let (x, y) = then.to_odom(d * c, d * s);
            let (xr, yr) = now.to_robot(x, y);
            let r = xr.hypot(yr);
            if r > 0.0 {
                SoundInput {
                    bearing_rad: yr.atan2(xr),
                    distance_m: Some(r),
                    ..sound
                }
            } else {
                sound
            }
        }
        Some(_) => sound,
        None => SoundInput {
            bearing_rad: wrap_angle(psi - (now.heading_rad - then.heading_rad)),
            ..sound
        },
    }
}

#[cfg(test)]
mod tests;
