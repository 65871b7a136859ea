//! Scenario files: the room, obstacles, speaker, robot start, success
//! criteria and noise switches of one simulated run.
//!
//! Purpose: scenarios are TOML files in the repository (`config/scenarios/`)
//! so users, tests and benchmarks share them. This module is their schema,
//! their loader and their translation into the simulator's types.
//!
//! Format (every key optional, defaults in brackets; SI units, angles in
//! degrees CCW from +x in the world frame):
//! ```toml
//! name = "example"          # [""]
//! description = "…"         # [""]
//! seed = 1                  # noise and dropout streams [1]
//! timeout_s = 60.0          # [60]
//! [room]
//! walls_m = [[0,0],[4,0],[4,4],[0,4]]   # polygon, either winding [4 m square]
//! [[obstacles]]             # any number
//! name = "box"
//! kind = "low"              # "low": blocks motion + IR; "high": also sound
//! rect = { center_m = [2,2], size_m = [1.0,0.3], angle_deg = 0 }
//! # or: vertices_m = [[x,y], …]   (exactly one of the two)
//! [speaker]
//! position_m = [1,1]        # [[1, 1]]
//! level_db = 80.0           # dB SPL at 1 m [80]
//! body_radius_m = 0.0       # solid body (blocks motion + IR) [0]
//! [robot]
//! position_m = [3,3]        # axle midpoint [[3, 3]]
//! heading_deg = 225.0       # [225]
//! [success]                 # settled; see `SuccessCriteria`
//! target_distance_m = 0.5   # r_s; omit to use the controller's
//! distance_tolerance_m = 0.10  heading_tolerance_deg = 10.0
//! settle_speed_mps = 0.02  hold_s = 2.0  observe_s = 3.0
//! entry_tolerance_m = 0.15  entry_heading_tolerance_deg = 15.0  # first entry
//! [sensors]
//! ir_noise = true  ir_noise_std_at_max_m = 0.02  ir_dropout_prob = 0.0
//! ir_beam_half_angle_deg = 0.0  encoder_dropout_prob = 0.0
//! [acoustics]
//! reflections = false  wall_reflection_coefficient = 0.7
//! diffraction_freq_hz = 1000.0  speed_of_sound_mps = 343.0
//! mic_self_noise = true  mic_self_noise_db = 30.0
//! rt60_s = 0.6              # reverberation: images + diffuse tail [off]
//! wall_absorption = [0.2, 0.2, 0.3, 0.2]  # α per wall of walls_m [off]
//! max_order = 1  room_height_m = 2.5    # image order; height for V and S
//! # With rt60_s or wall_absorption set, reflections are on and their
//! # coefficients come from the absorption (src/sim/reverb.rs), replacing
//! # `reflections`; `wall_reflection_coefficient` is then refused.
//! [plant]                   # model error and disturbance
//! mass_scale = 1.0  inertia_scale = 1.0  wheel_radius_scale = [1.0, 1.0]
//! half_track_scale = 1.0  rolling_resistance = 0.015
//! disturbance_force_n = [0.0, 0.0]  disturbance_torque_nm = 0.0
//! ```
//!
//! Errors name the key and the line (the configuration loader's
//! [`crate::config::ConfigError`]); geometry errors (a self-intersecting
//! polygon, an obstacle outside the room, the speaker inside an obstacle,
//! the start inside an obstacle) name the offending key too.
//!
//! Invariants: a [`Scenario`] returned by the loaders has passed validation,
//! so [`Scenario::world`] succeeds on it.

use super::SimError;
use super::geometry::{Polygon, Vec2};
use super::paths::{PathParams, SoundPaths};
use super::plant::{Disturbance, ModelError, PlantParams, Pose};
use super::reverb::RoomAcoustics;
use super::sensors::{EncoderParams, IrParams};
use super::world::{Obstacle, ObstacleKind, Speaker, World};
use crate::config::ConfigError;
use crate::controller::fade::wrap_angle;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable file, bad TOML, unknown key or invalid value (names the
    /// file, the key and the line).
    #[error(transparent)]
    Load(#[from] ConfigError),
    /// No built-in scenario has this name.
    #[error("no built-in scenario named {name:?}; built-in: {known}")]
    Unknown {
        /// The name asked for.
        name: String,
        /// The built-in names, comma-separated.
        known: String,
    },
}

/// One simulated run's world and settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What the scenario is for.
    pub description: String,
    /// Seed of the noise and dropout streams.
    pub seed: u64,
    /// Simulated time limit, s.
    pub timeout_s: f64,
    /// The room.
    pub room: RoomSpec,
    /// Obstacles.
    pub obstacles: Vec<ObstacleSpec>,
    /// The sound source.
    pub speaker: SpeakerSpec,
    /// The robot's start.
    pub robot: RobotStart,
    /// When the run counts as a success.
    pub success: SuccessCriteria,
    /// Sensor noise and dropout switches.
    pub sensors: SensorSwitches,
    /// Sound propagation switches.
    pub acoustics: AcousticsSpec,
    /// Model error and disturbance of the plant.
    pub plant: PlantSpec,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: String::new(),
            description: String::new(),
            seed: 1,
            timeout_s: 60.0,
            room: RoomSpec::default(),
            obstacles: Vec::new(),
            speaker: SpeakerSpec::default(),
            robot: RobotStart::default(),
            success: SuccessCriteria::default(),
            sensors: SensorSwitches::default(),
            acoustics: AcousticsSpec::default(),
            plant: PlantSpec::default(),
        }
    }
}

/// `[room]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoomSpec {
    /// The walls as a polygon, m.
    pub walls_m: Vec<[f64; 2]>,
}

impl Default for RoomSpec {
    fn default() -> Self {
        RoomSpec {
            walls_m: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]],
        }
    }
}

/// A rotated rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectSpec {
    /// Centre, m.
    pub center_m: [f64; 2],
    /// Length along its own x and depth along its own y, m.
    pub size_m: [f64; 2],
    /// Rotation of its own x from the world's +x, degrees CCW.
    #[serde(default)]
    pub angle_deg: f64,
}

/// `[[obstacles]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleSpec {
    /// Label for plots and messages.
    pub name: String,
    /// Low or high.
    pub kind: ObstacleKind,
    /// The footprint as a polygon, m (or give `rect`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub vertices_m: Vec<[f64; 2]>,
    /// The footprint as a rectangle (or give `vertices_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rect: Option<RectSpec>,
}

impl Default for ObstacleSpec {
    fn default() -> Self {
        ObstacleSpec {
            name: String::new(),
            kind: ObstacleKind::Low,
            vertices_m: Vec::new(),
            rect: None,
        }
    }
}

impl ObstacleSpec {
    /// The footprint polygon.
    pub(crate) fn polygon(&self) -> Result<Polygon, SimError> {
        match (&self.rect, self.vertices_m.is_empty()) {
            (Some(r), true) => Polygon::oriented_rect(
                Vec2::from_array(r.center_m),
                r.size_m,
                r.angle_deg.to_radians(),
            ),
            (None, false) => Polygon::new(
                self.vertices_m
                    .iter()
                    .map(|&v| Vec2::from_array(v))
                    .collect(),
            ),
            _ => Err(SimError::Geometry(
                "give exactly one of `vertices_m` and `rect`".into(),
            )),
        }
    }

    fn key(&self) -> &'static str {
        if self.rect.is_some() {
            "rect"
        } else {
            "vertices_m"
        }
    }
}

/// `[speaker]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeakerSpec {
    /// Position, m.
    pub position_m: [f64; 2],
    /// Level at 1 m, dB SPL.
    pub level_db: f64,
    /// Radius of its solid body, m (0: a point).
    pub body_radius_m: f64,
}

impl Default for SpeakerSpec {
    fn default() -> Self {
        SpeakerSpec {
            position_m: [1.0, 1.0],
            level_db: 80.0,
            body_radius_m: 0.0,
        }
    }
}

/// `[robot]`: where the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotStart {
    /// Axle midpoint, m.
    pub position_m: [f64; 2],
    /// Heading, degrees CCW from +x.
    pub heading_deg: f64,
}

impl Default for RobotStart {
    fn default() -> Self {
        RobotStart {
            position_m: [3.0, 3.0],
            heading_deg: 225.0,
        }
    }
}

/// `[success]`: the run succeeds when the robot has *settled* — its centre
/// within `target ± distance_tolerance_m` of the speaker, its heading within
/// `heading_tolerance_deg` of the bearing to the speaker and its faster
/// wheel's ground speed below `settle_speed_mps`, all held for `hold_s`
/// without a break — before the timeout, and then nothing touches the body
/// for `observe_s` more (the run goes on that long after it settles, so a
/// robot that settles and then creeps into the speaker collides). Any
/// contact before the run ends is a collision.
///
/// The *first entry* is the earlier, looser criterion, kept as its own
/// column: the first instant within `target ± entry_tolerance_m` and
/// `entry_heading_tolerance_deg` (the paper's "reached", which says nothing
/// about stopping there).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuccessCriteria {
    /// Target distance r_s, m; `None`: the controller's r_s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_distance_m: Option<f64>,
    /// Allowed distance error when settled, m.
    pub distance_tolerance_m: f64,
    /// Allowed heading error when settled, degrees.
    pub heading_tolerance_deg: f64,
    /// Settled means slower than this (either wheel over the floor), m/s.
    pub settle_speed_mps: f64,
    /// How long the settled conditions must hold, s.
    pub hold_s: f64,
    /// How long the run goes on after settling, s.
    pub observe_s: f64,
    /// Distance band of the first entry, m.
    pub entry_tolerance_m: f64,
    /// Heading band of the first entry, degrees.
    pub entry_heading_tolerance_deg: f64,
}

impl Default for SuccessCriteria {
    fn default() -> Self {
        SuccessCriteria {
            target_distance_m: None,
            distance_tolerance_m: 0.10,
            heading_tolerance_deg: 10.0,
            settle_speed_mps: 0.02,
            hold_s: 2.0,
            observe_s: 3.0,
            entry_tolerance_m: 0.15,
            entry_heading_tolerance_deg: 15.0,
        }
    }
}

impl SuccessCriteria {
    /// The target distance: the scenario's, else `default_r_s_m`.
    pub(crate) fn r_s_m(&self, default_r_s_m: f64) -> f64 {
        self.target_distance_m.unwrap_or(default_r_s_m)
    }

    /// Whether `pose` is within the settled band (distance and heading; the
    /// speed and the hold are the caller's) for a speaker at `speaker`.
    pub(crate) fn in_band(&self, pose: &Pose, speaker: Vec2, default_r_s_m: f64) -> bool {
        within(
            pose,
            speaker,
            self.r_s_m(default_r_s_m),
            self.distance_tolerance_m,
            self.heading_tolerance_deg,
        )
    }

    /// Whether `pose` is within the first-entry band.
    pub(crate) fn entered(&self, pose: &Pose, speaker: Vec2, default_r_s_m: f64) -> bool {
        within(
            pose,
            speaker,
            self.r_s_m(default_r_s_m),
            self.entry_tolerance_m,
            self.entry_heading_tolerance_deg,
        )
    }
}

fn within(pose: &Pose, speaker: Vec2, r_s: f64, tol_m: f64, tol_deg: f64) -> bool {
    let to = speaker - pose.position();
    let dist_ok = (to.norm() - r_s).abs() <= tol_m;
    let bearing = wrap_angle(to.angle() - pose.heading_rad);
    dist_ok && bearing.abs() <= tol_deg.to_radians()
}

/// `[sensors]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSwitches {
    /// Infrared measurement noise on.
    pub ir_noise: bool,
    /// Its deviation at maximum range, m.
    pub ir_noise_std_at_max_m: f64,
    /// Probability that an infrared reading is lost.
    pub ir_dropout_prob: f64,
    /// Half-width of the infrared beam, degrees (0: one ray).
    pub ir_beam_half_angle_deg: f64,
    /// Probability that an encoder read is lost.
    pub encoder_dropout_prob: f64,
}

impl Default for SensorSwitches {
    fn default() -> Self {
        SensorSwitches {
            ir_noise: true,
            ir_noise_std_at_max_m: 0.02,
            ir_dropout_prob: 0.0,
            ir_beam_half_angle_deg: 0.0,
            encoder_dropout_prob: 0.0,
        }
    }
}

/// `[acoustics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AcousticsSpec {
    /// First-order wall reflections on.
    pub reflections: bool,
    /// The walls' pressure reflection coefficient.
    pub wall_reflection_coefficient: f64,
    /// Frequency of Maekawa's diffraction loss, Hz.
    pub diffraction_freq_hz: f64,
    /// Speed of sound, m/s.
    pub speed_of_sound_mps: f64,
    /// Microphone self-noise on (applied by the acoustics synthesis).
    pub mic_self_noise: bool,
    /// Its equivalent level, dB SPL.
    pub mic_self_noise_db: f64,
    /// Reverberation time, s: turns on the image sources up to
    /// `max_order` and the diffuse tail (src/sim/reverb.rs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rt60_s: Option<f64>,
    /// Energy absorption per wall of `room.walls_m`, in its order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_absorption: Option<Vec<f64>>,
    /// Highest image order rendered as taps.
    pub max_order: usize,
    /// Room height for its volume and surface, m.
    pub room_height_m: f64,
}

impl Default for AcousticsSpec {
    fn default() -> Self {
        let p = PathParams::default();
        AcousticsSpec {
            reflections: p.reflections,
            wall_reflection_coefficient: p.wall_reflection_coefficient,
            diffraction_freq_hz: p.diffraction_freq_hz,
            speed_of_sound_mps: p.speed_of_sound_mps,
            mic_self_noise: true,
            mic_self_noise_db: 30.0,
            rt60_s: None,
            wall_absorption: None,
            max_order: p.max_order,
            room_height_m: 2.5,
        }
    }
}

/// `[plant]`: true plant versus nominal, and a constant disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// True mass / nominal.
    pub mass_scale: f64,
    /// True yaw inertia / nominal.
    pub inertia_scale: f64,
    /// True wheel radius / nominal, [left, right].
    pub wheel_radius_scale: [f64; 2],
    /// True half-track / nominal.
    pub half_track_scale: f64,
    /// Rolling-resistance coefficient.
    pub rolling_resistance: f64,
    /// Constant force, world frame, N.
    pub disturbance_force_n: [f64; 2],
    /// Constant yaw torque, N m.
    pub disturbance_torque_nm: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        let e = ModelError::default();
        PlantSpec {
            mass_scale: e.mass_scale,
            inertia_scale: e.inertia_scale,
            wheel_radius_scale: e.wheel_radius_scale,
            half_track_scale: e.half_track_scale,
            rolling_resistance: PlantParams::default().rolling_resistance,
            disturbance_force_n: [0.0, 0.0],
            disturbance_torque_nm: 0.0,
        }
    }
}

/// The scenario files shipped in `config/scenarios/`, embedded.
const BUILTIN: &[(&str, &str)] = &[
    (
        "empty-room",
        include_str!("../../config/scenarios/empty-room.toml"),
    ),
    (
        "fig4-wall",
        include_str!("../../config/scenarios/fig4-wall.toml"),
    ),
    ("table2", include_str!("../../config/scenarios/table2.toml")),
];

impl Scenario {
    /// Parses and validates a scenario; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Ok(crate::config::parse_as(text, origin)?)
    }

    /// Reads, parses and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        Ok(crate::config::read_as(path)?)
    }

    /// A built-in scenario: a shipped file (`empty-room`, `fig4-wall`,
    /// `table2`) or a Table II case (`table2-low-p3-s45`, see
    /// [`super::table2::case_name`]).
    pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) {
            return Scenario::from_toml(text, &format!("config/scenarios/{name}.toml"));
        }
        if let Some(case) = super::table2::table2_cases()
            .into_iter()
            .find(|c| c.scenario.name == name)
        {
            return Ok(case.scenario);
        }
        Err(ScenarioError::Unknown {
            name: name.to_owned(),
            known: Scenario::builtin_names().join(", "),
        })
    }

    /// Names [`Scenario::builtin`] accepts.
    pub(crate) fn builtin_names() -> Vec<String> {
        let mut v: Vec<String> = BUILTIN.iter().map(|(n, _)| (*n).to_owned()).collect();
        v.extend(
            super::table2::table2_cases()
                .into_iter()
                .map(|c| c.scenario.name),
        );
        v
    }

    #[cfg(test)]
    /// The scenario as TOML (loads back to an equal scenario).
    pub(crate) fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// The room's walls as a polygon.
    pub(crate) fn room_polygon(&self) -> Result<Polygon, SimError> {
        Polygon::new(
            self.room
                .walls_m
                .iter()
                .map(|&v| Vec2::from_array(v))
                .collect(),
        )
    }

    /// The world it describes.
    pub fn world(&self) -> Result<World, SimError> {
        let room = self.room_polygon()?;
        let obstacles = self
            .obstacles
            .iter()
            .map(|o| {
                Ok(Obstacle {
                    kind: o.kind,
                    polygon: o.polygon()?,
                })
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        World::new(room, obstacles, self.speaker())
    }

    /// The speaker.
    pub(crate) fn speaker(&self) -> Speaker {
        Speaker {
            position: Vec2::from_array(self.speaker.position_m),
            level_db: self.speaker.level_db,
            body_radius_m: self.speaker.body_radius_m,
        }
    }

    /// The start pose.
    pub fn start_pose(&self) -> Pose {
        Pose::new(
            self.robot.position_m[0],
            self.robot.position_m[1],
            wrap_angle(self.robot.heading_deg.to_radians()),
        )
    }

    /// Whether a body of `body_radius_m` at the start is clear of
    /// everything; the clearance, m, or an error when it overlaps.
    pub(crate) fn check_start(&self, world: &World, body_radius_m: f64) -> Result<f64, SimError> {
        let (c, _) = world.clearance(self.start_pose().position(), body_radius_m);
        if c < 0.0 {
            Err(SimError::Geometry(format!(
                "the robot body (radius {body_radius_m} m) at the start overlaps something by {:.3} m",
                -c
            )))
        } else {
            Ok(c)
        }
    }

    /// Propagation parameters from `[acoustics]` (with reverberation,
    /// reflections are on up to its order; the walls' coefficients are in
    /// [`Scenario::room_acoustics`]).
    pub fn path_params(&self) -> PathParams {
        self.path_params_for(self.room_acoustics().ok().flatten().as_ref())
    }

    /// [`Scenario::path_params`] for this scenario's already derived
    /// `reverb` (its [`Scenario::room_acoustics`]).
    pub(crate) fn path_params_for(&self, reverb: Option<&RoomAcoustics>) -> PathParams {
        PathParams {
            speed_of_sound_mps: self.acoustics.speed_of_sound_mps,
            diffraction_freq_hz: self.acoustics.diffraction_freq_hz,
            reflections: self.acoustics.reflections || reverb.is_some(),
            max_order: reverb.map_or(1, |r| r.max_order),
            wall_reflection_coefficient: self.acoustics.wall_reflection_coefficient,
            ..PathParams::default()
        }
    }

    /// The sound paths of `world` (this scenario's) with its already derived
    /// `reverb`: each wall's own reflection coefficient when reverberant.
    pub fn sound_paths(
        &self,
        world: &World,
        reverb: Option<&RoomAcoustics>,
    ) -> Result<SoundPaths, SimError> {
        SoundPaths::with_walls(
            world,
            self.path_params_for(reverb),
            reverb.map(|r| r.wall_betas.as_slice()),
        )
    }

    /// The room's reverberation, `None` without `rt60_s` and
    /// `wall_absorption`; an error names the key.
    pub fn room_acoustics(&self) -> Result<Option<RoomAcoustics>, SimError> {
        let room = self.room_polygon()?;
        RoomAcoustics::from_spec(&self.acoustics, &self.room.walls_m, &room)
            .map_err(|(name, message)| SimError::Parameter { name, message })
    }

    /// Infrared noise parameters from `[sensors]`.
    pub fn ir_params(&self) -> IrParams {
        IrParams {
            noise: self.sensors.ir_noise,
            noise_std_at_max_m: self.sensors.ir_noise_std_at_max_m,
            dropout_prob: self.sensors.ir_dropout_prob,
            beam_half_angle_rad: self.sensors.ir_beam_half_angle_deg.to_radians(),
            ..IrParams::default()
        }
    }

    /// Encoder parameters from `[sensors]` for a plant with `gear_ratio`.
    pub fn encoder_params(&self, gear_ratio: f64) -> EncoderParams {
        EncoderParams {
            gear_ratio,
            dropout_prob: self.sensors.encoder_dropout_prob,
            ..EncoderParams::default()
        }
    }

    /// `base` (the nominal robot) with this scenario's model error,
    /// rolling resistance and disturbance.
    pub fn apply_to_plant(&self, base: PlantParams) -> PlantParams {
        let p = &self.plant;
        PlantParams {
            rolling_resistance: p.rolling_resistance,
            model_error: ModelError {
                mass_scale: p.mass_scale,
                inertia_scale: p.inertia_scale,
                wheel_radius_scale: p.wheel_radius_scale,
                half_track_scale: p.half_track_scale,
            },
            disturbance: Disturbance {
                force_n: p.disturbance_force_n,
                torque_nm: p.disturbance_torque_nm,
            },
            ..base
        }
    }
}

#[cfg(test)]
mod tests;
mod validate;
