//! A scenario's validation: each section checks its own keys (under its
//! section's prefix), and the scenario checks what spans sections: the
//! obstacles, the speaker and the start must lie inside the room and
//! clear of each other, and the room's acoustics must fit its walls.
//!
//! Invariants: every invalid value is reported, with its full key, in the
//! order of the scenario file's sections; nothing here changes the
//! scenario.

use super::{
    AcousticsSpec, PlantSpec, RobotStart, Scenario, SensorSwitches, SpeakerSpec, SuccessCriteria,
};
use crate::config::{Validate, Validator};
use crate::sim::geometry::{Polygon, Vec2};
use crate::sim::reverb::RoomAcoustics;

impl Validate for Scenario {
    fn validate(&self, v: &mut Validator) {
        v.range("timeout_s", self.timeout_s, 0.001, 1e6);
        let room = self.room_polygon();
        if let Err(e) = &room {
            v.error("room.walls_m", e.to_string());
        }
        let room = room.ok();
        let mut polys = Vec::new();
        for (i, o) in self.obstacles.iter().enumerate() {
            let key = format!("obstacles[{i}].{}", o.key());
            match o.polygon() {
                Ok(p) => {
                    if let Some(room) = &room {
                        if p.vertices().iter().any(|&q| !room.contains(q))
                            || p.edges().any(|e| room.segment_enters(e.a, e.b, false))
                        {
                            v.error(&key, "the obstacle is not inside the room");
                        }
                    }
                    polys.push((key, p));
                }
                Err(e) => v.error(&key, e.to_string()),
            }
        }
        v.section("speaker", |v| {
            self.speaker.validate(v);
            self.speaker.validate_place(v, room.as_ref(), &polys);
        });
        v.section("robot", |v| {
            self.robot.validate(v);
            self.robot.validate_place(v, room.as_ref(), &polys);
        });
        v.section("success", |v| self.success.validate(v));
        v.section("sensors", |v| self.sensors.validate(v));
        v.section("acoustics", |v| {
            self.acoustics.validate(v);
            if let Some(room) = &room {
                self.acoustics.validate_room(v, &self.room.walls_m, room);
            }
        });
        v.section("plant", |v| self.plant.validate(v));
    }
}

impl Validate for SpeakerSpec {
    fn validate(&self, v: &mut Validator) {
        v.range("level_db", self.level_db, 0.0, 140.0);
        v.range("body_radius_m", self.body_radius_m, 0.0, 1.0);
    }
}

impl SpeakerSpec {
    /// The speaker's body must be inside the room and outside every
    /// obstacle.
    fn validate_place(
        &self,
        v: &mut Validator,
        room: Option<&Polygon>,
        polys: &[(String, Polygon)],
    ) {
        let sp = Vec2::from_array(self.position_m);
        if !sp.is_finite() {
            v.error("position_m", "must be finite");
            return;
        }
        let body = self.body_radius_m.max(0.0);
        if let Some(room) = room {
            if !room.contains(sp) || room.boundary_distance(sp) <= body {
                v.error("position_m", "the speaker must be inside the room");
            }
        }
        for (key, p) in polys {
            if p.signed_distance(sp) <= body {
                v.error("position_m", format!("the speaker is inside {key}"));
            }
        }
    }
}

impl Validate for RobotStart {
    fn validate(&self, v: &mut Validator) {
        v.range("heading_deg", self.heading_deg, -3600.0, 3600.0);
    }
}

impl RobotStart {
    /// The start must be inside the room and outside every obstacle.
    fn validate_place(
        &self,
        v: &mut Validator,
        room: Option<&Polygon>,
        polys: &[(String, Polygon)],
    ) {
        let rp = Vec2::from_array(self.position_m);
        if !rp.is_finite() {
            v.error("position_m", "must be finite");
            return;
        }
        if let Some(room) = room {
            if !room.contains(rp) {
                v.error("position_m", "the start must be inside the room");
            }
        }
        for (key, p) in polys {
            if p.contains(rp) {
                v.error("position_m", format!("the start is inside {key}"));
            }
        }
    }
}

impl Validate for SuccessCriteria {
    fn validate(&self, v: &mut Validator) {
        if let Some(d) = self.target_distance_m {
            v.range("target_distance_m", d, 0.0, 100.0);
        }
        v.range(
            "distance_tolerance_m",
            self.distance_tolerance_m,
            0.0,
            100.0,
        );
        v.range(
            "heading_tolerance_deg",
            self.heading_tolerance_deg,
            0.0,
            180.0,
        );
        v.range("settle_speed_mps", self.settle_speed_mps, 0.0, 10.0);
        v.range("hold_s", self.hold_s, 0.0, 1e4);
        v.range("observe_s", self.observe_s, 0.0, 1e4);
        v.range("entry_tolerance_m", self.entry_tolerance_m, 0.0, 100.0);
        let h = self.entry_heading_tolerance_deg;
        v.range("entry_heading_tolerance_deg", h, 0.0, 180.0);
    }
}

impl Validate for SensorSwitches {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "ir_noise_std_at_max_m",
            self.ir_noise_std_at_max_m,
            0.0,
            1.0,
        );
        v.range("ir_dropout_prob", self.ir_dropout_prob, 0.0, 1.0);
        v.range(
            "ir_beam_half_angle_deg",
            self.ir_beam_half_angle_deg,
            0.0,
            25.0,
        );
        v.range("encoder_dropout_prob", self.encoder_dropout_prob, 0.0, 1.0);
    }
}

impl Validate for AcousticsSpec {
    fn validate(&self, v: &mut Validator) {
        let r = self.wall_reflection_coefficient;
        v.range("wall_reflection_coefficient", r, 0.0, 1.0);
        v.range(
            "diffraction_freq_hz",
            self.diffraction_freq_hz,
            1.0,
            100_000.0,
        );
        v.range("speed_of_sound_mps", self.speed_of_sound_mps, 100.0, 2000.0);
        v.range("mic_self_noise_db", self.mic_self_noise_db, -50.0, 140.0);
    }
}

impl AcousticsSpec {
    /// The reflections must fit the image budget of the room's walls, and
    /// the reverberation keys must fit the room.
    fn validate_room(&self, v: &mut Validator, walls_m: &[[f64; 2]], room: &Polygon) {
        if self.reflections {
            if let Err(m) = crate::sim::paths::image_budget(room.len(), 1) {
                v.error("reflections", m);
            }
        }
        if let Err((key, message)) = RoomAcoustics::from_spec(self, walls_m, room) {
            // Its keys are full ones (`acoustics.…`).
            v.error(key.strip_prefix("acoustics.").unwrap_or(key), message);
        }
    }
}

impl Validate for PlantSpec {
    fn validate(&self, v: &mut Validator) {
        v.range("mass_scale", self.mass_scale, 0.1, 10.0);
        v.range("inertia_scale", self.inertia_scale, 0.1, 10.0);
        for (i, s) in self.wheel_radius_scale.iter().enumerate() {
            v.range(&format!("wheel_radius_scale[{i}]"), *s, 0.5, 2.0);
        }
        v.range("half_track_scale", self.half_track_scale, 0.5, 2.0);
        v.range("rolling_resistance", self.rolling_resistance, 0.0, 1.0);
        for (i, f) in self.disturbance_force_n.iter().enumerate() {
            v.range(&format!("disturbance_force_n[{i}]"), *f, -1e4, 1e4);
        }
        let t = self.disturbance_torque_nm;
        v.range("disturbance_torque_nm", t, -1e4, 1e4);
    }
}
