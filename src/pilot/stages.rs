//! The stages of [`Pilot::step`], in the order it runs them: sense (the
//! odometry, the obstacle memory and the map), hear (front/back, the carry
//! of a held sound and the search), look and weave (the scan), then the
//! range and bearing shapers (the damped approach, the map's navigation,
//! the steering), and last the status.
//!
//! Invariants: each stage runs only if its improvement is configured, and
//! leaves the sound untouched otherwise; the shapers act on the sound as
//! the stages before them left it, so their order is part of the
//! behaviour (a change of it changes Table II and the random benchmark);
//! nothing here allocates.

use super::carry::Held;
use super::source_track::Observation;
use super::{Belief, Phase, Pilot, PilotInputs, PilotParams, steer_points};
use crate::controller::{ControllerMode, Inputs, SoundInput};
use crate::pilot::odometry::OdomPose;

impl Pilot {
    /// Integrates the odometry and updates the obstacle memory (or its
    /// record-only twin) and the map from this step's infrared; returns the
    /// pose.
    pub(super) fn sense(
        &mut self,
        p: &PilotParams,
        inputs: &PilotInputs,
        ci: &mut Inputs,
        dt_s: f64,
    ) -> OdomPose {
        let state = self.controller.state();
        self.odometry.update(
            inputs.wheel_angles_rad,
            (state.v_mps, state.yaw_rate_radps),
            dt_s,
            p.controller.wheel_radius_m,
            p.controller.half_track_m,
        );
        let pose = self.odometry.pose();
        self.status.nearest_virtual_m = None;
        if let Some(mp) = &p.memory {
            self.remember(ci, &pose, mp, dt_s);
        } else if let Some(mp) = &p.memory_record {
            self.record(ci, &pose, mp, dt_s);
        }
        if let Some(mp) = &p.map {
            let n = p.real_ir;
            self.map.update(
                mp,
                &pose,
                &inputs.ir[..n],
                &inputs.ir_age_s[..n],
                &p.sensor_poses[..n],
                dt_s,
            );
        }
        pose
    }

    /// Resolves front/back, carries a held sound to the pose of now,
    /// remembers the last real bearing, and lets the search replace a lost
    /// sound with its synthetic one.
    pub(super) fn hear(&mut self, p: &PilotParams, sound: &mut SoundInput, dt_s: f64) {
        let r_s = p.controller.ctl.r_s_m;
        if let Some(fp) = &p.front_back {
            // The evidence from the sound as it came.
            self.front_back.update(
                sound,
                self.odometry.v_mps(),
                self.odometry.yaw_rate_radps(),
                dt_s,
                fp,
            );
        }
        let carried = p
            .carry_max_age_s
            .and_then(|max_age_s| self.carry(p, sound, max_age_s));
        if let Some(s) = carried {
            *sound = s;
        } else if let Some(fp) = &p.front_back {
            *sound = self.front_back.apply(*sound, r_s, fp);
        }
        if sound.is_fresh(p.controller.ctl.sound_max_age_s) {
            self.last_real_bearing = sound.bearing_rad;
        }
        if let Some(sp) = &p.search {
            let was = self.search.phase();
            self.search.update(
                sound,
                self.last_real_bearing,
                self.odometry.yaw_rate_radps(),
                dt_s,
                sp,
            );
            if was == Phase::Idle && self.search.phase() != Phase::Idle {
                // The source may be anywhere when it is heard again.
                self.front_back.unconfirm();
            }
            if let Some(s) = self.search.synthetic(r_s, sp) {
                *sound = s;
            }
        }
    }

    /// A valid sound up to `max_age_s` old, resolved for front/back when
    /// first heard and carried from there to the pose of now, its age
    /// capped at the controller's freshness (`carry.rs`); `None` (and
    /// nothing held) for any other sound, or one older than the history.
    fn carry(&mut self, p: &PilotParams, sound: &SoundInput, max_age_s: f64) -> Option<SoundInput> {
        let fresh_s = p.controller.ctl.sound_max_age_s;
        if !(sound.valid && sound.age_s <= max_age_s) {
            self.held = None;
            return None;
        }
        let known = self.held.as_ref().is_some_and(|h| h.is(sound));
        if !known {
            let Some(then) = self.poses.at_age(sound.age_s) else {
                self.held = None;
                return None;
            };
            let fresh = SoundInput {
                age_s: sound.age_s.min(fresh_s),
                ..*sound
            };
            let (resolved, behind) = match &p.front_back {
                Some(fp) => (
                    self.front_back.apply(fresh, p.controller.ctl.r_s_m, fp),
                    self.front_back.belief() == Belief::Back,
                ),
                None => (fresh, false),
            };
            self.held = Some(Held::new(sound, resolved, then, behind));
        }
        let held = self.held.as_mut()?;
        let out = held.carried(sound.age_s, fresh_s, self.odometry.pose());
        if held.behind {
            if let Some(fp) = &p.front_back {
                self.front_back.turned_round(out.bearing_rad, fp);
            }
        }
        Some(out)
    }

    /// The scan: a look round on the spot before driving off (which
    /// replaces the sound), then the weave's bearing offset. Returns the
    /// offset applied and whether the robot is looking round.
    pub(super) fn look_and_weave(
        &mut self,
        p: &PilotParams,
        s: &mut SoundInput,
        dt_s: f64,
    ) -> (f64, bool) {
        let Some(scp) = &p.scan else {
            return (0.0, false);
        };
        let r_s = p.controller.ctl.r_s_m;
        let mut looking = false;
        if self.controller.mode() == ControllerMode::Running {
            if let Some(offset) = self.scan.look(dt_s, scp) {
                *s = SoundInput::fresh(offset, Some(r_s));
                looking = true;
            }
        }
        let fresh = s.is_fresh(p.controller.ctl.sound_max_age_s);
        let err = s.distance_m.map(|d| d - r_s);
        let offset = self.scan.offset(err, dt_s, scp);
        if !looking && fresh && self.search.phase() != Phase::Turning {
            s.bearing_rad += offset;
            return (offset, false);
        }
        (0.0, looking)
    }

    /// Whether the shapers may act on `s`: fresh, not a look round, not a
    /// search turn.
    pub(super) fn may_shape(&self, p: &PilotParams, s: &SoundInput, looking: bool) -> bool {
        s.is_fresh(p.controller.ctl.sound_max_age_s)
            && !looking
            && self.search.phase() != Phase::Turning
    }

    /// Velocity feedback on the range error (before the steering's bound,
    /// so cruising is unchanged): a damped final approach.
    pub(super) fn approach(&self, p: &PilotParams, s: &mut SoundInput) {
        if let Some(lead_s) = p.approach_lead_s {
            let v = self.controller.state().v_mps;
            s.distance_m = s.distance_m.map(|d| (d - lead_s * v).max(0.0));
        }
    }

    /// Rounds what the map holds when the straight line is blocked.
    pub(super) fn navigate(
        &mut self,
        p: &PilotParams,
        s: &mut SoundInput,
        pose: &OdomPose,
        dt_s: f64,
    ) {
        let Some(np) = p.map.and_then(|m| m.navigate) else {
            return;
        };
        let d = s
            .distance_m
            .map(|d| d.min(p.controller.ctl.sound_range_max_m));
        if let Some(d) = d {
            let g = self.map.grid();
            let nav = self
                .navigator
                .bearing(g, pose, (s.bearing_rad, d), dt_s, &np);
            if let Some(b) = nav {
                s.bearing_rad = b;
            }
        }
    }

    /// The steering round remembered obstacles; cleared when it may not
    /// act (`active` false).
    pub(super) fn steer(
        &mut self,
        p: &PilotParams,
        s: &mut SoundInput,
        active: bool,
        pose: &OdomPose,
        weave: f64,
        dt_s: f64,
    ) {
        let Some(stp) = &p.steer else {
            return;
        };
        if !active {
            self.steer.clear();
            return;
        }
        let r_s = p.controller.ctl.r_s_m;
        let err = s
            .distance_m
            .map(|d| d.min(p.controller.ctl.sound_range_max_m) - r_s);
        let (memory, governor) = (&self.memory, &self.governor);
        let buf = &mut self.steer_points;
        let (b, e) = self.steer.update(
            || steer_points(buf, memory, governor, pose),
            pose,
            s.bearing_rad,
            weave,
            err,
            r_s,
            dt_s,
            stp,
        );
        s.bearing_rad = b;
        s.distance_m = e.map(|e| (r_s + e).max(0.0));
    }

    /// What the step shows about itself.
    /// Step 2b: the source estimator takes a hop heard for the first time,
    /// at the pose it was heard at (the one `sound.age_s` back, or this
    /// step's when the history does not reach that far). An observer: it
    /// changes nothing the controller is given.
    pub(super) fn observe_source(&mut self, p: &PilotParams, inputs: &PilotInputs) {
        let (Some(_), Some(coherence)) = (p.source_track, inputs.new_hop_coherence) else {
            return;
        };
        let s = &inputs.sound;
        if !s.valid {
            return;
        }
        let pose = self
            .poses
            .at_age(s.age_s)
            .unwrap_or_else(|| self.odometry.pose());
        self.track.update(&Observation {
            pose,
            bearing_rad: s.bearing_rad,
            coherence,
            level_range_m: s.distance_m,
        });
    }

    pub(super) fn publish_status(&mut self, pose: &OdomPose, sound_used: &SoundInput) {
        self.status.odom = *pose;
        self.status.source = self.params.source_track.and_then(|_| self.track.view(pose));
        self.status.memory_points = self.memory.len();
        self.status.belief = self.front_back.belief();
        self.status.belief_confirmed = self.front_back.confirmed();
        self.status.front_back_slope = self.front_back.slope();
        self.status.search = self.search.phase();
        self.status.steer_blocked = self.steer.goal_blocked();
        self.status.sound_used = *sound_used;
    }
}
