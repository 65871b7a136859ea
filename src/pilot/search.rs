//! Search behaviour while the sound is lost.
//!
//! Purpose: the paper's controller fades its sound terms out when no usable
//! estimate arrives and then sits still (only the obstacle terms act). A
//! robot that has turned away from the source (σ = 90° with the high
//! obstacle) or stands in an acoustic shadow waits forever. Searching moves
//! it to where the sound can be heard again.
//!
//! Algorithm: a small state machine on "a fresh valid estimate arrived this
//! step":
//! - `Idle` → `Turning` after `lost_after_s` without one;
//! - `Turning`: the controller is handed a fresh synthetic estimate at
//!   `±turn_bearing_deg` (towards the side the sound was last heard on) at
//!   the keep distance r_s, so the reference model itself turns the robot on
//!   the spot — the nonholonomic constraint, the limits and the infrared
//!   terms all stay in force; after `turn_deg` of turning (odometry) →
//! - `Wandering`: straight ahead with a small approach push
//!   (`wander_push_m` beyond r_s) for `wander_s`, the infrared terms steering
//!   round obstacles, then `Turning` again;
//! - any fresh valid estimate → `Idle` at once (the real estimate is used
//!   from that step on).
//!
//! Invariants: no allocation; synthetic inputs are finite and valid.

use super::SearchConfig;
use crate::controller::SoundInput;

/// What the search is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// The sound is there (or not yet missed long enough).
    #[default]
    Idle,
    /// Turning on the spot.
    Turning,
    /// Driving ahead to hear from elsewhere.
    Wandering,
}

/// Run-time parameters (angles in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    /// Lost after this long, s.
    pub lost_after_s: f64,
    /// Synthetic bearing while turning, rad.
    pub turn_bearing_rad: f64,
    /// Turn this far before wandering, rad.
    pub turn_rad: f64,
    /// Wander this long, s.
    pub wander_s: f64,
    /// Approach push while wandering, m.
    pub wander_push_m: f64,
    /// The controller's freshness limit, s.
    pub max_age_s: f64,
}

impl SearchParams {
    /// The run-time form of `[pilot.search]` (validated), with the
    /// controller's freshness limit `max_age_s`.
    pub(crate) fn new(s: &SearchConfig, max_age_s: f64) -> SearchParams {
        SearchParams {
            lost_after_s: s.lost_after_s,
            turn_bearing_rad: s.turn_bearing_deg.to_radians(),
            turn_rad: s.turn_deg.to_radians(),
            wander_s: s.wander_s,
            wander_push_m: s.wander_push_m,
            max_age_s,
        }
    }
}

/// The search state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Search {
    phase: Phase,
    since_fresh_s: f64,
    turned_rad: f64,
    wander_left_s: f64,
    direction: f64,
}

impl Search {
    /// The phase.
    pub(crate) fn phase(&self) -> Phase {
        self.phase
    }

    /// Back to idle.
    pub(crate) fn clear(&mut self) {
        *self = Search::default();
    }

    /// One step. `used_bearing_rad` is the bearing the controller was last
    /// given from a real estimate (its sign picks the turn direction).
    pub(crate) fn update(
        &mut self,
        sound: &SoundInput,
        used_bearing_rad: f64,
        yaw_rate_radps: f64,
        dt_s: f64,
        p: &SearchParams,
    ) {
        let fresh = sound.is_fresh(p.max_age_s);
        if fresh {
            self.since_fresh_s = 0.0;
            self.phase = Phase::Idle;
            if used_bearing_rad.is_finite() && used_bearing_rad != 0.0 {
                self.direction = used_bearing_rad.signum();
            }
            return;
        }
        self.since_fresh_s += dt_s;
        match self.phase {
            Phase::Idle => {
                if self.since_fresh_s >= p.lost_after_s {
                    self.phase = Phase::Turning;
                    self.turned_rad = 0.0;
                }
            }
            Phase::Turning => {
                if yaw_rate_radps.is_finite() {
                    self.turned_rad += yaw_rate_radps.abs() * dt_s;
                }
                if self.turned_rad >= p.turn_rad && p.wander_s > 0.0 {
                    self.phase = Phase::Wandering;
                    self.wander_left_s = p.wander_s;
                }
            }
            Phase::Wandering => {
                self.wander_left_s -= dt_s;
                if self.wander_left_s <= 0.0 {
                    self.phase = Phase::Turning;
                    self.turned_rad = 0.0;
                }
            }
        }
    }

    /// The synthetic estimate to hand the controller, if searching.
    pub(crate) fn synthetic(&self, r_s_m: f64, p: &SearchParams) -> Option<SoundInput> {
        let dir = if self.direction == 0.0 {
            1.0
        } else {
            self.direction
        };
        match self.phase {
            Phase::Idle => None,
            Phase::Turning => Some(SoundInput::fresh(dir * p.turn_bearing_rad, Some(r_s_m))),
            Phase::Wandering => Some(SoundInput::fresh(0.0, Some(r_s_m + p.wander_push_m))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SearchParams {
        SearchParams {
            lost_after_s: 1.0,
            turn_bearing_rad: 1.0,
            turn_rad: 2.0,
            wander_s: 0.5,
            wander_push_m: 0.6,
            max_age_s: 0.5,
        }
    }

    #[test]
    fn lost_sound_turns_towards_the_last_side_then_wanders_then_turns() {
        let p = params();
        let mut s = Search::default();
        let dt = 0.01;
        s.update(&SoundInput::fresh(-0.4, Some(2.0)), -0.4, 0.0, dt, &p);
        assert_eq!(s.synthetic(0.5, &p), None);
        let lost = SoundInput::none();
        for _ in 0..99 {
            s.update(&lost, 0.0, 0.0, dt, &p);
        }
        assert_eq!(s.phase(), Phase::Idle);
        s.update(&lost, 0.0, 0.0, dt, &p);
        assert_eq!(s.phase(), Phase::Turning);
        let syn = s.synthetic(0.5, &p).unwrap();
        assert!(syn.valid && syn.bearing_rad == -1.0 && syn.distance_m == Some(0.5));
        // 2 rad at 1 rad/s.
        for _ in 0..201 {
            s.update(&lost, 0.0, -1.0, dt, &p);
        }
        assert_eq!(s.phase(), Phase::Wandering);
        let syn = s.synthetic(0.5, &p).unwrap();
        assert_eq!((syn.bearing_rad, syn.distance_m), (0.0, Some(1.1)));
        for _ in 0..51 {
            s.update(&lost, 0.0, 0.0, dt, &p);
        }
        assert_eq!(s.phase(), Phase::Turning);
        // A fresh estimate ends the search at once.
        s.update(&SoundInput::fresh(0.2, None), 0.2, 0.0, dt, &p);
        assert_eq!((s.phase(), s.synthetic(0.5, &p)), (Phase::Idle, None));
    }

    #[test]
    fn stale_estimates_count_as_lost() {
        let p = params();
        let mut s = Search::default();
        let stale = SoundInput {
            age_s: 0.6,
            ..SoundInput::fresh(0.1, Some(1.0))
        };
        for _ in 0..101 {
            s.update(&stale, 0.1, 0.0, 0.01, &p);
        }
        assert_eq!(s.phase(), Phase::Turning);
    }
}
