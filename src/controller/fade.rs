//! The sound terms of eqs. 9–10 and how they fade when the sound is lost.
//!
//! Purpose: the turning term `k_φ ψ` (eq. 9) and the approach term
//! `k_v (r_d − r_s)` (eq. 10), each scaled by a validity weight in [0, 1].
//!
//! Algorithm: a sound estimate is *fresh* when it is valid and not older
//! than `sound_max_age_s`. The bearing weight moves linearly towards 1 while
//! the estimate is fresh and towards 0 while it is not, at `1/sound_fade_s`
//! per second; the range weight does the same but needs a fresh estimate
//! *with* a distance. While a weight fades out, the term keeps the last fresh
//! value (held), so losing the sound never makes the drive jump; when the
//! sound returns, the weight ramps up from where it is, so a new bearing
//! enters gradually. With both weights at 0 the sound terms vanish: the model
//! comes to rest through its damping, while the obstacle terms stay active.
//! A step uses the mean of the weights at its start and end (the exact
//! average of the linear ramp over the step), so the fading does not depend
//! on the control rate.
//!
//! The bearing is wrapped to (−π, π]; a distance beyond `sound_range_max_m`
//! counts as that (the approach force saturates; it keeps every term
//! bounded). A missing distance (`None`) means "the level gives no range":
//! the robot turns to the sound but does not approach.
//!
//! Invariants: weights stay in [0, 1]; no allocation.

use super::config::Params;
use super::model::ModelDrive;
use std::f64::consts::{PI, TAU};

/// The sound estimate handed to the controller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SoundInput {
    /// ψ: direction of the source, rad, CCW from straight ahead (left > 0).
    pub bearing_rad: f64,
    /// r_d: distance to the source from the level (eq. 8), m, if known.
    pub distance_m: Option<f64>,
    /// Whether the estimate is usable at all.
    pub valid: bool,
    /// Age of the estimate when the step runs, s.
    pub age_s: f64,
}

impl SoundInput {
    /// A fresh, valid estimate.
    pub fn fresh(bearing_rad: f64, distance_m: Option<f64>) -> SoundInput {
        SoundInput {
            bearing_rad,
            distance_m,
            valid: true,
            age_s: 0.0,
        }
    }

    /// Whether the estimate is valid and no older than `max_age_s`: the
    /// one freshness test of the controller and the pilot.
    pub(crate) fn is_fresh(&self, max_age_s: f64) -> bool {
        self.valid && self.age_s <= max_age_s
    }

    /// No sound.
    pub fn none() -> SoundInput {
        SoundInput::default()
    }

    /// Whether a field the controller reads is NaN, ±∞ or a negative
    /// distance. The bearing and distance of an invalid estimate are not read.
    pub(crate) fn is_malformed(&self) -> bool {
        if !self.age_s.is_finite() {
            return true;
        }
        self.valid
            && (!self.bearing_rad.is_finite()
                || self
                    .distance_m
                    .is_some_and(|d| !(d.is_finite() && d >= 0.0)))
    }
}

/// Wraps a finite angle to (−π, π]: the one angle wrap of the crate (the
/// controller, the pilot, the map and the simulator's world). Within an ulp
/// of π of the exact answer, even for huge angles: `rem_euclid` is an exact
/// remainder, and only the shift by π rounds.
pub(crate) fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    // w is in [−π, π); map −π to π.
    if w <= -PI { w + TAU } else { w }
}

/// Fading state of the sound terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct SoundFade {
    /// Current weight of the bearing term.
    pub bearing_weight: f64,
    /// Current weight of the range term.
    pub range_weight: f64,
    bearing_rad: f64,
    range_error_m: f64,
}

fn toward(w: f64, target: f64, step: f64) -> f64 {
    if target > w {
        (w + step).min(target)
    } else {
        (w - step).max(target)
    }
}

impl SoundFade {
    /// Advances the fade by `dt_s` and returns the sound part of the drive
    /// for this step. `s` must not be [`SoundInput::is_malformed`].
    pub(crate) fn update(&mut self, p: &Params, s: &SoundInput, dt_s: f64) -> ModelDrive {
        let fresh = s.is_fresh(p.ctl.sound_max_age_s);
        if fresh {
            self.bearing_rad = wrap_angle(s.bearing_rad);
        }
        let range_fresh = fresh && s.distance_m.is_some();
        if let (true, Some(d)) = (fresh, s.distance_m) {
            self.range_error_m = d.min(p.ctl.sound_range_max_m) - p.ctl.r_s_m;
        }
        let step = dt_s / p.ctl.sound_fade_s;
        let (b0, r0) = (self.bearing_weight, self.range_weight);
        self.bearing_weight = toward(b0, if fresh { 1.0 } else { 0.0 }, step);
        self.range_weight = toward(r0, if range_fresh { 1.0 } else { 0.0 }, step);
        let wb = 0.5 * (b0 + self.bearing_weight);
        let wr = 0.5 * (r0 + self.range_weight);
        ModelDrive {
            yaw_torque_nm: wb * p.ctl.k_phi * self.bearing_rad, // eq. 9: k_φ ψ
            force_n: wr * p.ctl.k_v * self.range_error_m,       // eq. 10: k_v (r_d − r_s)
        }
    }

    /// Drops the weights to 0 (the terms then fade in from nothing).
    pub(crate) fn clear(&mut self) {
        *self = SoundFade::default();
    }
}

/// The sound part of the drive with full weights: what eqs. 9–10 say for
/// an estimate taken at face value (used by the analysis).
pub(crate) fn instantaneous(p: &Params, s: &SoundInput) -> ModelDrive {
    let fresh = s.is_fresh(p.ctl.sound_max_age_s);
    if !fresh {
        return ModelDrive::default();
    }
    ModelDrive {
        yaw_torque_nm: p.ctl.k_phi * wrap_angle(s.bearing_rad),
        force_n: s.distance_m.map_or(0.0, |d| {
            p.ctl.k_v * (d.min(p.ctl.sound_range_max_m) - p.ctl.r_s_m)
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{ControllerConfig, RobotConfig};

    fn params() -> Params {
        Params::new(&RobotConfig::default(), &ControllerConfig::default()).unwrap()
    }

    #[test]
    fn wrap_angle_range() {
        for (a, w) in [
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI / 2.0, -PI / 2.0),
            (-7.0, -7.0 + TAU),
            (10.0 * TAU + 0.1, 0.1),
        ] {
            assert!((wrap_angle(a) - w).abs() < 1e-9, "{a} -> {}", wrap_angle(a));
        }
        for a in [f64::MAX, -f64::MAX, 1e17, -3e300] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
        }
    }

    #[test]
    fn weights_ramp_in_and_out_linearly_and_hold_the_last_value() {
        let p = params(); // fade 1 s, max age 0.5 s
        let mut f = SoundFade::default();
        let s = SoundInput::fresh(0.4, Some(1.5));
        for _ in 0..50 {
            f.update(&p, &s, 0.01);
        }
        assert!((f.bearing_weight - 0.5).abs() < 1e-9 && (f.range_weight - 0.5).abs() < 1e-9);
        for _ in 0..60 {
            f.update(&p, &s, 0.01);
        }
        assert_eq!((f.bearing_weight, f.range_weight), (1.0, 1.0));
        let d = f.update(&p, &s, 0.01);
        assert!((d.yaw_torque_nm - 3.0 * 0.4).abs() < 1e-12);
        assert!((d.force_n - 5.0 * 1.0).abs() < 1e-12);
        // Stale: fades out while holding ψ = 0.4.
        let stale = SoundInput {
            age_s: 0.6,
            ..SoundInput::fresh(-1.0, Some(9.0))
        };
        let d = f.update(&p, &stale, 0.1);
        assert!((d.yaw_torque_nm - 0.95 * 3.0 * 0.4).abs() < 1e-12);
        assert!((d.force_n - 0.95 * 5.0).abs() < 1e-12);
    }

    #[test]
    fn no_distance_fades_only_the_approach_term() {
        let p = params();
        let mut f = SoundFade {
            bearing_weight: 1.0,
            range_weight: 1.0,
            bearing_rad: 0.2,
            range_error_m: 1.0,
        };
        for _ in 0..200 {
            f.update(&p, &SoundInput::fresh(0.2, None), 0.01);
        }
        assert_eq!((f.bearing_weight, f.range_weight), (1.0, 0.0));
    }

    #[test]
    fn malformed_fields() {
        assert!(!SoundInput::none().is_malformed());
        assert!(SoundInput::fresh(f64::NAN, None).is_malformed());
        assert!(SoundInput::fresh(0.0, Some(f64::INFINITY)).is_malformed());
        assert!(SoundInput::fresh(0.0, Some(-1.0)).is_malformed());
        let mut s = SoundInput::none();
        s.bearing_rad = f64::NAN; // invalid: not read
        assert!(!s.is_malformed());
        s.age_s = f64::NAN;
        assert!(s.is_malformed());
    }

    #[test]
    fn instantaneous_terms() {
        let p = params();
        let d = instantaneous(&p, &SoundInput::fresh(0.1, Some(0.5)));
        assert!((d.yaw_torque_nm - 0.3).abs() < 1e-12 && d.force_n.abs() < 1e-12);
        assert_eq!(
            instantaneous(&p, &SoundInput::none()),
            ModelDrive::default()
        );
    }
}
