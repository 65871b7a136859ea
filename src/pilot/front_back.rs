//! Front/back disambiguation of the two-microphone bearing by the robot's
//! own motion.
//!
//! Purpose: the ITD gives `sin ψ` only (eq. 5): a source at true bearing θ
//! behind the robot sounds like its mirror image `π − θ` in front. The
//! paper's σ = 90° failures come from this: the robot turns the wrong way or
//! drives away from a source straight behind it, where the bearing reads 0.
//!
//! Algorithm: for a static source at true bearing θ and distance r, while
//! the robot drives at `v` and turns at `ω`, `θ̇ = −ω + v·sin θ / r`, so the
//! measured `x = sin ψ = sin θ` changes at `ẋ = cos θ·θ̇`. In front
//! `cos θ = +cos ψ`, behind `cos θ = −cos ψ`: with the prediction
//! `u = cos ψ·(−ω + v·x/r̂)` (ω, v from odometry; r̂ from the level, or a
//! default) the measured change is `+u` for a source in front and `−u` for
//! one behind. The slope of the regression of the measured `Δx` on
//! `u·Δt`, with exponential forgetting over `window_s`, is ≈ +1 or ≈ −1;
//! it decides once the evidence `Σ|u·Δt|` (the change of `sin ψ` the motion
//! should have caused) reaches `min_excitation`. The motion is delayed by
//! `lag_s` (a first-order lag) to match the localizer's averaging. Because a
//! held estimate (the localizer's hop is longer than the control step) adds
//! `Δx = 0` steps and one jump, the slope is unbiased without knowing when
//! estimates arrive.
//!
//! Use of the belief: behind, the bearing handed on is the true one,
//! `sign(ψ)·π − ψ`, so the controller turns towards the source the short way
//! round; with `turn_before_approach` the approach term is held at zero
//! (distance = r_s) until the source is in front again, so the robot turns
//! on the spot instead of driving away. A raw bearing beyond
//! `crossover_deg` while "behind" means the turn has brought the source to
//! the side: from there it is in front. Until a belief is confirmed (at the
//! start, after the sound was lost) and while the robot hardly turns, a
//! small probing offset `probe_deg` is added to the bearing so the robot's
//! own turning produces the evidence.
//!
//! Invariants: no allocation; every output bearing is finite for a finite
//! input and within (−π, π].

use super::FrontBackConfig;
use crate::controller::SoundInput;

/// Where the source is believed to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Belief {
    /// In front (the paper's implicit assumption).
    #[default]
    Front,
    /// Behind: the measured bearing is the mirror image.
    Back,
}

/// Run-time parameters (angles in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontBackParams {
    /// Forgetting time constant of the evidence, s.
    pub window_s: f64,
    /// Lag of the motion prediction, s.
    pub lag_s: f64,
    /// |slope| needed to decide.
    pub decide_slope: f64,
    /// Evidence needed to decide.
    pub min_excitation: f64,
    /// Raw |ψ| beyond which "behind" becomes "front", rad.
    pub crossover_rad: f64,
    /// r̂ without a level distance, m.
    pub default_range_m: f64,
    /// Probing offset, rad.
    pub probe_rad: f64,
    /// Hold the approach while behind.
    pub turn_before_approach: bool,
    /// The controller's freshness limit, s.
    pub max_age_s: f64,
}

impl FrontBackParams {
    /// The run-time form of `[pilot.front_back]` (validated), with the
    /// controller's freshness limit `max_age_s`.
    pub(crate) fn new(fb: &FrontBackConfig, max_age_s: f64) -> FrontBackParams {
        FrontBackParams {
            window_s: fb.window_s,
            lag_s: fb.lag_s,
            decide_slope: fb.decide_slope,
            min_excitation: fb.min_excitation,
            crossover_rad: fb.crossover_deg.to_radians(),
            default_range_m: fb.default_range_m,
            probe_rad: fb.probe_deg.to_radians(),
            turn_before_approach: fb.turn_before_approach,
            max_age_s,
        }
    }
}

/// The disambiguation state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct FrontBack {
    belief: Belief,
    confirmed: bool,
    last_x: Option<f64>,
    lagged_u: f64,
    s_xu: f64,
    s_uu: f64,
    excitation: f64,
    last_sign: f64,
}

impl FrontBack {
    /// The belief.
    pub(crate) fn belief(&self) -> Belief {
        self.belief
    }

    /// Whether the belief was decided on evidence (not just assumed).
    pub(crate) fn confirmed(&self) -> bool {
        self.confirmed
    }

    /// The regression slope (+1 front, −1 behind; 0 without evidence).
    pub(crate) fn slope(&self) -> f64 {
        if self.s_uu > 0.0 {
            self.s_xu / self.s_uu
        } else {
            0.0
        }
    }

    /// Back to "front, unconfirmed, no evidence".
    pub(crate) fn clear(&mut self) {
        *self = FrontBack::default();
    }

    /// Forgets the confirmation (the sound was lost: the source may be
    /// anywhere when it returns).
    pub(crate) fn unconfirm(&mut self) {
        self.confirmed = false;
        self.last_x = None;
    }

    fn reset_evidence(&mut self) {
        self.s_xu = 0.0;
        self.s_uu = 0.0;
        self.excitation = 0.0;
    }

    /// One step: `sound` as received, the robot's motion from odometry.
    pub(crate) fn update(
        &mut self,
        sound: &SoundInput,
        v_mps: f64,
        yaw_rate_radps: f64,
        dt_s: f64,
        p: &FrontBackParams,
    ) {
        let fresh = sound.is_fresh(p.max_age_s);
        let usable = fresh
            && sound.bearing_rad.is_finite()
            && v_mps.is_finite()
            && yaw_rate_radps.is_finite();
        if !usable {
            self.last_x = None;
            return;
        }
        let x = sound.bearing_rad.sin();
        if x != 0.0 {
            self.last_sign = x.signum();
        }
        let cos_psi = (1.0 - x * x).max(0.0).sqrt();
        let r = sound
            .distance_m
            .filter(|d| d.is_finite())
            .unwrap_or(p.default_range_m)
            .max(0.3);
        let u = cos_psi * (-yaw_rate_radps + v_mps * x / r);
        let k = if p.lag_s > 0.0 {
            -(-dt_s / p.lag_s).exp_m1()
        } else {
            1.0
        };
        self.lagged_u += (u - self.lagged_u) * k;
        if let Some(x0) = self.last_x {
            let f = (-dt_s / p.window_s).exp();
            let du = self.lagged_u * dt_s;
            self.s_xu = f * self.s_xu + (x - x0) * du;
            self.s_uu = f * self.s_uu + du * du;
            self.excitation = f * self.excitation + du.abs();
        }
        self.last_x = Some(x);
        if self.excitation >= p.min_excitation && self.s_uu > 0.0 {
            let slope = self.s_xu / self.s_uu;
            if slope <= -p.decide_slope {
                self.belief = Belief::Back;
                self.confirmed = true;
            } else if slope >= p.decide_slope {
                self.belief = Belief::Front;
                self.confirmed = true;
            }
        }
        if self.belief == Belief::Back && sound.bearing_rad.abs() >= p.crossover_rad {
            self.belief = Belief::Front;
            self.reset_evidence();
        }
    }

    /// The crossover judged by odometry: `bearing_rad` is a hop heard while
    /// "behind", resolved then and carried to the pose of now
    /// (`carry.rs`). Once the robot's turn has brought it within
    /// `π − crossover` of the heading (beside or ahead, as the raw
    /// crossover judges), the source is in front from here on. A held hop
    /// never changes, so the raw crossover cannot see the turn.
    pub(crate) fn turned_round(&mut self, bearing_rad: f64, p: &FrontBackParams) {
        if self.belief == Belief::Back
            && bearing_rad.abs() <= std::f64::consts::PI - p.crossover_rad
        {
            self.belief = Belief::Front;
            self.reset_evidence();
        }
    }

    /// The sound input with the belief applied (see the module docs).
    pub(crate) fn apply(&self, sound: SoundInput, r_s_m: f64, p: &FrontBackParams) -> SoundInput {
        let fresh = sound.is_fresh(p.max_age_s);
        if !fresh || !sound.bearing_rad.is_finite() {
            return sound;
        }
        let psi = sound.bearing_rad;
        let sign = if psi != 0.0 {
            psi.signum()
        } else if self.last_sign != 0.0 {
            self.last_sign
        } else {
            1.0
        };
        let mut out = sound;
        match self.belief {
            Belief::Back => {
                out.bearing_rad = sign * std::f64::consts::PI - psi;
                if p.turn_before_approach {
                    out.distance_m = Some(r_s_m);
                }
            }
            Belief::Front => {
                if !self.confirmed && p.probe_rad > 0.0 && psi.abs() < 2.0 * p.probe_rad {
                    out.bearing_rad = psi + sign * p.probe_rad;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn params() -> FrontBackParams {
        FrontBackParams {
            window_s: 1.5,
            lag_s: 0.0,
            decide_slope: 0.4,
            min_excitation: 0.15,
            crossover_rad: 75f64.to_radians(),
            default_range_m: 2.0,
            probe_rad: 20f64.to_radians(),
            turn_before_approach: true,
            max_age_s: 0.5,
        }
    }

    /// What two microphones report for a true bearing θ: asin(sin θ).
    fn measured(theta: f64) -> SoundInput {
        SoundInput::fresh(theta.sin().asin(), Some(2.0))
    }

    /// Turns on the spot at `w` rad/s from true bearing `theta0`; returns
    /// the estimator.
    fn turn(theta0: f64, w: f64, secs: f64) -> (FrontBack, f64) {
        let p = params();
        let mut f = FrontBack::default();
        let dt = 0.005;
        let mut theta = theta0;
        for _ in 0..(secs / dt) as usize {
            f.update(&measured(theta), 0.0, w, dt, &p);
            theta -= w * dt;
        }
        (f, theta)
    }

    #[test]
    fn turning_reveals_a_source_behind_and_one_in_front() {
        // Grid over true bearings and turn directions (no crossover reached
        // within 0.3 s at 1 rad/s from these bearings).
        for deg in [-150.0, -140.0, 140.0, 150.0, 170.0] {
            for w in [-1.0, 1.0] {
                let (f, _) = turn(f64::to_radians(deg), w, 0.3);
                assert_eq!(f.belief(), Belief::Back, "{deg} {w}");
                assert!(f.slope() < -0.9, "{deg} {w}: {}", f.slope());
            }
        }
        for deg in [-45.0, -20.0, 0.0, 30.0, 45.0] {
            for w in [-1.0, 1.0] {
                let (f, _) = turn(f64::to_radians(deg), w, 0.3);
                assert_eq!(f.belief(), Belief::Front, "{deg} {w}");
                assert!(f.confirmed() && f.slope() > 0.9, "{deg} {w}");
            }
        }
    }

    #[test]
    fn driving_straight_away_from_a_source_behind_is_detected_by_parallax() {
        // Source 150° to the left, 0.6 m away; the robot drives forward at
        // 0.45 m/s without turning: the bearing drifts backwards. Parallax
        // is weaker evidence than turning (the expected change of sin ψ
        // peaks near 0.15 here), so the threshold is lowered.
        let p = FrontBackParams {
            min_excitation: 0.1,
            ..params()
        };
        let mut f = FrontBack::default();
        let b = 150f64.to_radians();
        let (mut sx, sy) = (0.6 * b.cos(), 0.6 * b.sin());
        let dt = 0.005;
        for _ in 0..400 {
            let r = sx.hypot(sy);
            let s = SoundInput::fresh(sy.atan2(sx).sin().asin(), Some(r));
            f.update(&s, 0.45, 0.0, dt, &p);
            sx -= 0.45 * dt;
            assert_ne!((f.belief(), f.confirmed()), (Belief::Front, true));
        }
        assert_eq!(f.belief(), Belief::Back, "slope {}", f.slope());
    }

    #[test]
    fn behind_the_bearing_is_mirrored_and_the_approach_held() {
        let p = params();
        let f = FrontBack {
            belief: Belief::Back,
            ..FrontBack::default()
        };
        let s = f.apply(SoundInput::fresh(0.3, Some(2.0)), 0.5, &p);
        assert!((s.bearing_rad - (PI - 0.3)).abs() < 1e-12);
        assert_eq!(s.distance_m, Some(0.5));
        let s = f.apply(SoundInput::fresh(-0.3, Some(2.0)), 0.5, &p);
        assert!((s.bearing_rad + (PI - 0.3)).abs() < 1e-12);
        // Invalid input passes through untouched.
        let none = SoundInput::none();
        assert_eq!(f.apply(none, 0.5, &p), none);
    }

    #[test]
    fn a_turn_towards_a_source_behind_crosses_over_to_front() {
        // From 150° turning left at 1 rad/s: "behind" within a fraction of
        // a second, then the source comes round past 90° and is in front.
        let p = params();
        let mut f = FrontBack::default();
        let dt = 0.005;
        let mut theta = 150f64.to_radians();
        let mut was_back = false;
        for _ in 0..400 {
            f.update(&measured(theta), 0.0, 1.0, dt, &p);
            was_back |= f.belief() == Belief::Back;
            theta -= dt;
        }
        assert!(was_back);
        assert!(theta < 40f64.to_radians());
        assert_eq!(f.belief(), Belief::Front);
        // And the handed-on bearing is the true one all along.
        let s = f.apply(measured(theta), 0.5, &p);
        assert!((s.bearing_rad - theta).abs() < 1e-9);
    }

    #[test]
    fn probing_only_while_unconfirmed_and_nearly_ahead() {
        let p = params();
        let f = FrontBack::default();
        let s = f.apply(SoundInput::fresh(0.05, Some(2.0)), 0.5, &p);
        assert!((s.bearing_rad - (0.05 + p.probe_rad)).abs() < 1e-12);
        let s = f.apply(SoundInput::fresh(1.0, Some(2.0)), 0.5, &p);
        assert_eq!(s.bearing_rad, 1.0);
        let (confirmed, _) = turn(0.2, 1.0, 0.3);
        let s = confirmed.apply(SoundInput::fresh(0.05, Some(2.0)), 0.5, &p);
        assert_eq!(s.bearing_rad, 0.05);
    }

    #[test]
    fn noise_without_motion_decides_nothing() {
        let p = params();
        let mut f = FrontBack::default();
        let mut z = 0.1f64;
        for k in 0..2000 {
            z = (z * 3.7 + 0.13).fract();
            let s = SoundInput::fresh(0.3 + 0.05 * (z - 0.5), Some(2.0));
            f.update(&s, 0.0, 0.0, 0.005, &p);
            assert!(!f.confirmed(), "{k}");
        }
    }

    #[test]
    fn turned_round_ends_behind_once_the_carried_hop_is_beside_or_ahead() {
        let p = params();
        let mut f = FrontBack {
            belief: Belief::Back,
            confirmed: true,
            ..FrontBack::default()
        };
        // Still behind the robot's side (beyond π − crossover = 105°).
        f.turned_round(120f64.to_radians(), &p);
        f.turned_round((-110f64).to_radians(), &p);
        assert_eq!(f.belief(), Belief::Back);
        f.turned_round((-100f64).to_radians(), &p);
        assert_eq!(f.belief(), Belief::Front);
        // Front stays front, whatever the bearing.
        f.turned_round(PI, &p);
        assert_eq!(f.belief(), Belief::Front);
    }
}
