//! The pilot: the robot's "brain" that the simulator and the daemon both
//! call — the paper's reference-model [`Controller`] plus the improvements
//! on it, each behind a `[pilot]` switch.
//!
//! Purpose: the paper's failures (Table II) have two causes it names itself:
//! an obstacle corner in the infrared blind spot (p3, low obstacle) and a
//! sound that is lost or heard mirrored when the robot faces away from it
//! (σ = 90°). The pilot removes both without touching the reference model:
//! every improvement only rewrites the controller's INPUTS, so the motion is
//! always the reference model's (eqs. 9–10), with its nonholonomic
//! consistency, its limits and its obstacle terms.
//!
//! Algorithm, per step of caller-given `dt_s`:
//! 1. malformed inputs (NaN, a bad dt) are handed to the controller as they
//!    are: it faults (zero output) exactly as the bare controller does, and
//!    the pilot's own state does not change;
//! 2. odometry from the wheel angles ([`odometry`]), and the source
//!    estimator ([`source_track`], `[pilot.source_track]`), which takes a
//!    hop heard for the first time at the pose it was heard at: an
//!    observer, whose estimate only the status reports;
//! 3. obstacle memory ([`memory`], `[pilot.memory]`): record the real
//!    sensors' hits, replay them to virtual sensors appended after the real
//!    ones (and, optionally, into the real sensors' slots);
//! 4. front/back disambiguation ([`front_back`], `[pilot.front_back]`):
//!    compare how the bearing moves with how the robot moves; hand on the
//!    true bearing when the source is behind; with [`carry`]
//!    (`[pilot.carry]`), a held hop is first counted as fresh (up to
//!    `max_age_s`) and, once front/back is applied, moved by odometry from
//!    the pose it was heard at to the pose of now;
//! 5. search ([`search`], `[pilot.search]`): while no usable sound arrives,
//!    hand the controller a synthetic estimate that turns it on the spot,
//!    then wanders;
//! 6. weave ([`scan`], `[pilot.scan]`): a small sinusoidal bearing offset
//!    that swings the front beams over the blind strip ahead;
//! 7. gap steering ([`steer`], `[pilot.steer]`): when the memory (and,
//!    while the governor is cutting the speed, what it cuts by) says the
//!    sound's direction is blocked, hand on the nearest free direction
//!    instead, and bound the approach error by the free distance;
//! 8. [`Controller::step`].
//!
//! With every switch off the pilot is the bare controller, bit for bit (no
//! virtual sensors, inputs passed through; tested); the source estimator
//! changes no output either way (tested).
//!
//! Parameters: each improvement owns its configuration. Its sub-table
//! (config.rs) validates itself, and its run-time form is built by a
//! constructor beside the algorithm that reads it ([`MemoryParams::new`],
//! [`FrontBackParams::new`], [`SearchParams::new`], [`SteerParams::new`],
//! [`ScanParams::new`], [`ApproachConfig::lead_s`]; `[pilot.carry]` is
//! one number), each taking exactly
//! the other sections' values it needs; [`PilotParams::new`] validates,
//! then only calls them.
//!
//! Invariants: pure (no I/O, no clock); [`Pilot::step`] does not allocate;
//! parameters are a `Copy` value ([`PilotParams`]) built off the real-time
//! path and applied at a step boundary ([`Pilot::set_params`]).

mod carry;
mod config;
pub(crate) mod front_back;
pub mod memory;
pub mod odometry;
pub(crate) mod scan;
pub(crate) mod search;
pub mod source_track;
mod stages;
pub(crate) mod steer;

pub use config::{
    ApproachConfig, CarryConfig, FrontBackConfig, MAX_CARRY_AGE_S, MemoryConfig, PilotConfig,
    ScanConfig, SearchConfig, SteerConfig,
};
pub(crate) use front_back::Belief;
pub(crate) use search::Phase;

use crate::config::{FieldError, Validate, Validator};
use crate::controller::{
    self, Controller, ControllerConfig, ControllerError, ControllerMode, Inputs, IrMeasurement,
    MAX_IR_SENSORS, Output, Params, RobotConfig, SensorPose, SoundInput,
};
use crate::map::navigate::Navigator;
use crate::map::{MapConfig, MapParams, ObstacleMap};
use crate::safety::{Governor, SafetyConfig, SafetyParams, SafetyStatus, Scene};
use front_back::{FrontBack, FrontBackParams};
use memory::{MemoryParams, ObstacleMemory};
use odometry::{OdomPose, Odometry};
use scan::{Scan, ScanParams};
use search::{Search, SearchParams};
use source_track::{SourceTrack, SourceTrackConfig, SourceView};
use steer::{Steer, SteerParams};

/// Why a pilot could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PilotError {
    /// `[robot]` or `[controller]` (with the virtual sensors) is invalid.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// `[pilot]` is invalid.
    #[error("invalid [pilot] configuration: {}", crate::config::join_field_errors(.0))]
    Config(Vec<FieldError>),
    /// `[safety]` is invalid.
    #[error(transparent)]
    Safety(#[from] crate::safety::SafetyError),
    /// `[map]` is invalid.
    #[error("invalid [map] configuration: {}", crate::config::join_field_errors(.0))]
    Map(Vec<FieldError>),
}

/// Everything the pilot reads in one step. `Copy` and heap-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotInputs {
    /// The sound estimate, as for the controller.
    pub sound: SoundInput,
    /// The real infrared readings, indexed like `robot.ir_sensors`.
    pub ir: [IrMeasurement; MAX_IR_SENSORS],
    /// Wheel angles `[θ_l, θ_r]` from the encoders, rad, if read this step
    /// (absolute: they keep counting while a read is lost).
    pub wheel_angles_rad: Option<[f64; 2]>,
    /// Age of each infrared reading at this step, s (the safety governor
    /// adds it to its stopping delay).
    pub ir_age_s: [f64; MAX_IR_SENSORS],
    /// The interaural coherence of `sound`'s hop when `sound` is a valid
    /// hop that no earlier step was given (`None` otherwise: no sound, a
    /// gated hop, or a held one again). The source estimator takes each
    /// hop once, at the pose it was heard at (`sound.age_s` back).
    pub new_hop_coherence: Option<f64>,
}

impl Default for PilotInputs {
    fn default() -> Self {
        PilotInputs {
            sound: SoundInput::none(),
            ir: [IrMeasurement::clear(); MAX_IR_SENSORS],
            wheel_angles_rad: None,
            ir_age_s: [0.0; MAX_IR_SENSORS],
            new_hop_coherence: None,
        }
    }
}

/// The validated, `Copy` form of `[robot]`, `[controller]` and `[pilot]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotParams {
    /// The controller's parameters: the real sensors, then the virtual ones.
    pub controller: Params,
    /// Number of real infrared sensors (the first entries).
    pub real_ir: usize,
    /// Robot-frame pose of every sensor, real and virtual.
    pub sensor_poses: [SensorPose; MAX_IR_SENSORS],
    /// Obstacle memory, when on.
    pub memory: Option<MemoryParams>,
    /// Also replay the memory into the real sensors' slots.
    pub memory_to_real: bool,
    /// Front/back disambiguation, when on.
    pub front_back: Option<FrontBackParams>,
    /// Search, when on.
    pub search: Option<SearchParams>,
    /// Gap steering, when on.
    pub steer: Option<SteerParams>,
    /// The weave, when on.
    pub scan: Option<ScanParams>,
    /// Lead of the damped approach, s (`[pilot.approach]`), when on.
    pub approach_lead_s: Option<f64>,
    /// How old a held sound may be to be carried, s (`[pilot.carry]`),
    /// when on.
    pub carry_max_age_s: Option<f64>,
    /// The safety governor after the controller, when on (`[safety]`).
    pub safety: Option<SafetyParams>,
    /// The memory's parameters whenever something records into it: the
    /// memory improvement, or the governor with `safety.use_memory`.
    pub memory_record: Option<MemoryParams>,
    /// `[pilot.memory]`'s values, whether or not it is enabled.
    pub memory_configured: MemoryParams,
    /// The occupancy grid (`[map]`), when on: updated every step, read by
    /// the governor instead of the memory.
    pub map: Option<MapParams>,
    /// The source estimator (`[pilot.source_track]`), when on.
    pub source_track: Option<SourceTrackConfig>,
}

impl PilotParams {
    /// Validates the three sections and builds the run-time parameters.
    pub(crate) fn new(
        robot: &RobotConfig,
        ctl: &ControllerConfig,
        pilot: &PilotConfig,
    ) -> Result<PilotParams, PilotError> {
        let mut v = Validator::default();
        let m = &pilot.memory;
        v.section("pilot", |v| {
            pilot.validate(v);
            m.validate_fit(robot, v);
            pilot.carry.validate_against(ctl, v);
        });
        let errors = v.into_errors();
        if !errors.is_empty() {
            return Err(PilotError::Config(errors));
        }
        let extended = m.with_virtual_sensors(robot);
        let controller = Params::new(&extended, ctl)?;
        let mut sensor_poses = [SensorPose {
            x_m: 0.0,
            y_m: 0.0,
            beam_rad: 0.0,
        }; MAX_IR_SENSORS];
        for (i, slot) in sensor_poses.iter_mut().enumerate() {
            if let Some(p) = extended.sensor_pose(i) {
                *slot = p;
            }
        }
        let memory = MemoryParams::new(m, robot);
        let max_age_s = ctl.sound_max_age_s;
        let fb = &pilot.front_back;
        let s = &pilot.search;
        let st = &pilot.steer;
        let sc = &pilot.scan;
        let ap = &pilot.approach;
        Ok(PilotParams {
            controller,
            real_ir: robot.ir_sensors.len(),
            sensor_poses,
            memory: m.enabled.then_some(memory),
            memory_record: m.enabled.then_some(memory),
            memory_configured: memory,
            memory_to_real: m.apply_to_real,
            front_back: fb.enabled.then(|| FrontBackParams::new(fb, max_age_s)),
            search: s.enabled.then(|| SearchParams::new(s, max_age_s)),
            steer: (st.enabled && m.enabled).then(|| SteerParams::new(st, robot)),
            scan: sc.enabled.then(|| ScanParams::new(sc)),
            approach_lead_s: ap.enabled.then(|| ap.lead_s(robot, ctl)),
            carry_max_age_s: pilot.carry.enabled.then_some(pilot.carry.max_age_s),
            source_track: pilot.source_track.enabled.then_some(pilot.source_track),
            safety: None,
            map: None,
        })
    }

    /// From a whole configuration file, with the governor of `[safety]`.
    pub fn from_config(c: &crate::config::Config) -> Result<PilotParams, PilotError> {
        PilotParams::new(&c.robot, &c.controller, &c.pilot)?
            .with_safety(&c.robot, &c.safety)?
            .with_map(&c.robot, &c.map)
    }

    /// These parameters with the occupancy grid of `map` (validated here).
    pub(crate) fn with_map(
        mut self,
        robot: &RobotConfig,
        map: &MapConfig,
    ) -> Result<PilotParams, PilotError> {
        let mut v = Validator::default();
        v.section("map", |v| map.validate(v));
        let e = v.into_errors();
        if !e.is_empty() {
            return Err(PilotError::Map(e));
        }
        self.map = MapParams::new(robot, map);
        Ok(self)
    }

    /// These parameters with the governor of `safety` (validated here).
    pub(crate) fn with_safety(
        mut self,
        robot: &RobotConfig,
        safety: &SafetyConfig,
    ) -> Result<PilotParams, PilotError> {
        self.safety = SafetyParams::new(robot, safety)?;
        if self.safety.is_some_and(|s| s.use_memory) {
            // The governor records even when the memory improvement is off
            // (nothing is replayed then).
            self.memory_record = Some(self.memory_configured);
        }
        Ok(self)
    }
}

/// What the pilot's improvements are doing, for telemetry and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PilotStatus {
    /// Dead-reckoned pose in the odometry frame.
    pub odom: OdomPose,
    /// Remembered obstacle points.
    pub memory_points: usize,
    /// Nearest virtual reading this step, m (`None`: nothing remembered in
    /// any virtual cone, or no memory).
    pub nearest_virtual_m: Option<f64>,
    /// Front/back belief.
    pub belief: Belief,
    /// Whether the belief rests on evidence.
    pub belief_confirmed: bool,
    /// Front/back regression slope.
    pub front_back_slope: f64,
    /// Search phase.
    pub search: Phase,
    /// Whether the gap steering found the sound's direction blocked.
    pub steer_blocked: bool,
    /// The sound input the controller was given this step.
    pub sound_used: SoundInput,
    /// The safety governor.
    pub safety: SafetyStatus,
    /// The source estimator's estimate from this step's pose (`None`: off,
    /// or not yet initialised).
    pub source: Option<SourceView>,
}

/// The pilot. See the module documentation.
#[derive(Debug, Clone)]
pub(crate) struct Pilot {
    params: PilotParams,
    controller: Controller,
    odometry: Odometry,
    memory: ObstacleMemory,
    map: ObstacleMap,
    /// The navigation layer over the map (allocated always, so tuning can
    /// switch it on without allocating).
    navigator: Navigator,
    front_back: FrontBack,
    search: Search,
    steer: Steer,
    scan: Scan,
    governor: Governor,
    /// The steering's obstacle points (robot frame), filled per plan;
    /// allocated once, at construction.
    steer_points: Box<[(f64, f64)]>,
    last_real_bearing: f64,
    /// The odometry poses of the last steps, to carry a held sound.
    poses: carry::PoseHistory,
    /// The hop being carried (`[pilot.carry]`).
    held: Option<carry::Held>,
    /// The source estimator (`[pilot.source_track]`); its storage is
    /// allocated for [`source_track::MAX_PARTICLES`], so tuning never
    /// allocates.
    track: SourceTrack,
    status: PilotStatus,
}

/// The source estimator's seed: a fixed value, so runs are reproducible.
const TRACK_SEED: u64 = 0x5EED_50CE;

/// Most of the governor's points the steering plans around besides the
/// memory's (beams and faces first, then the grid's cells nearest first).
pub(crate) const STEER_SENSED_POINTS: usize = 256;

/// Fills `buf` with the obstacle points the steering plans around, in the
/// robot frame at `pose`: the memory's points and, if the governor cut the
/// speed at the last tick, the points it limited by that the memory does
/// not hold (its beams, faces and, with the map on, the grid's cells),
/// carried to `pose` by odometry — so the steering does not keep choosing
/// a way the governor keeps blocking. (Always adding them was measured
/// worse: the faces' extensions, hypotheses, then block gaps the robot
/// can pass; BENCHMARKS.md, "never touch what the sensors
/// can see".)
fn steer_points<'a>(
    buf: &'a mut [(f64, f64)],
    memory: &ObstacleMemory,
    governor: &Governor,
    pose: &OdomPose,
) -> &'a [(f64, f64)] {
    let (at, binding) = governor.binding_points();
    let remembered = memory.points().map(|(x, y)| pose.to_robot(x, y));
    let sensed = binding.iter().take(STEER_SENSED_POINTS).map(|q| {
        let (x, y) = at.to_odom(q.x_m, q.y_m);
        pose.to_robot(x, y)
    });
    let mut n = 0;
    for (slot, q) in buf.iter_mut().zip(remembered.chain(sensed)) {
        *slot = q;
        n += 1;
    }
    &buf[..n]
}

impl Pilot {
    #[cfg(test)]
    /// Validates `[robot]`, `[controller]` and `[pilot]` of `cfg` and builds
    /// a disarmed pilot.
    pub(crate) fn new(cfg: &crate::config::Config) -> Result<Pilot, PilotError> {
        Ok(Pilot::from_params(PilotParams::from_config(cfg)?))
    }

    /// A disarmed pilot on already validated parameters.
    pub(crate) fn from_params(params: PilotParams) -> Pilot {
        Pilot {
            params,
            controller: Controller::from_params(params.controller),
            odometry: Odometry::default(),
            memory: ObstacleMemory::default(),
            map: ObstacleMap::new(params.map.map_or(MapConfig::default().cell_m, |m| m.cell_m)),
            navigator: Navigator::default(),
            front_back: FrontBack::default(),
            search: Search::default(),
            steer: Steer::default(),
            scan: Scan::default(),
            governor: Governor::default(),
            steer_points: vec![(0.0, 0.0); memory::MAX_POINTS + STEER_SENSED_POINTS]
                .into_boxed_slice(),
            last_real_bearing: 0.0,
            poses: carry::PoseHistory::default(),
            held: None,
            track: Pilot::new_track(params.source_track.as_ref()),
            status: PilotStatus::default(),
        }
    }

    /// A source estimator with storage for the most particles, on `cfg`
    /// (validated with the parameters) or the defaults.
    fn new_track(cfg: Option<&SourceTrackConfig>) -> SourceTrack {
        let mut t = SourceTrack::with_capacity(source_track::MAX_PARTICLES, TRACK_SEED);
        if let Some(c) = cfg {
            // `PilotParams::new` validated it, so this cannot be refused;
            // if it were, the defaults would stand.
            let _ = t.reconfigure(c);
        }
        t
    }

    /// The parameters in use.
    pub(crate) fn params(&self) -> &PilotParams {
        &self.params
    }

    /// Replaces the parameters at a step boundary (runtime tuning; does not
    /// allocate). The motion and the mode carry over; an improvement that is
    /// switched off forgets its state.
    pub(crate) fn set_params(&mut self, params: PilotParams) {
        if params.memory_record.is_none() || params.real_ir != self.params.real_ir {
            self.memory.clear();
        }
        if params.map.is_none() || params.real_ir != self.params.real_ir {
            self.map.clear(self.map.grid().cell_m());
        }
        if params.map.and_then(|m| m.navigate).is_none() {
            self.navigator.clear();
        }
        if params.front_back.is_none() {
            self.front_back.clear();
        }
        if params.search.is_none() {
            self.search.clear();
        }
        if params.steer.is_none() {
            self.steer.clear();
        }
        if params.scan.is_none() {
            self.scan.clear();
        }
        if params.carry_max_age_s.is_none() {
            self.held = None;
        }
        if params.source_track != self.params.source_track {
            if let Some(c) = &params.source_track {
                // Validated with the parameters; refused, the old ones stand.
                let _ = self.track.reconfigure(c);
            }
            // The source is forgotten either way.
            self.track.reset();
        }
        self.controller.set_params(params.controller);
        self.params = params;
    }

    /// The controller's mode.
    pub(crate) fn mode(&self) -> ControllerMode {
        self.controller.mode()
    }

    #[cfg(test)]
    /// The wrapped controller (its state and parameters).
    pub(crate) fn controller(&self) -> &Controller {
        &self.controller
    }

    /// What the improvements are doing.
    pub(crate) fn status(&self) -> PilotStatus {
        self.status
    }

    #[cfg(test)]
    /// The obstacle memory (for plots and tests).
    pub(crate) fn memory(&self) -> &ObstacleMemory {
        &self.memory
    }

    /// Starts (or resumes) following the sound; see [`Controller::arm`].
    /// From `Disarmed`/`Faulted` the front/back belief and the search start
    /// afresh (the robot may have been carried anywhere).
    pub(crate) fn arm(&mut self) {
        if matches!(
            self.controller.mode(),
            ControllerMode::Disarmed | ControllerMode::Faulted
        ) {
            self.governor.clear_faces();
            self.front_back.clear();
            self.held = None;
            self.track.reset();
            self.search.clear();
            self.scan.clear();
        }
        self.controller.arm();
    }

    /// Decelerates to zero, then disarms; see [`Controller::command_stop`].
    pub(crate) fn command_stop(&mut self) {
        self.controller.command_stop();
    }

    /// Emergency stop; see [`Controller::estop`].
    pub(crate) fn estop(&mut self) {
        self.controller.estop();
    }

    /// The occupancy grid (for plots and tests).
    pub(crate) fn map(&self) -> &ObstacleMap {
        &self.map
    }

    /// One step of `dt_s` seconds. Never allocates, never panics, never
    /// returns a non-finite number.
    pub(crate) fn step(&mut self, inputs: &PilotInputs, dt_s: f64) -> Output {
        let p = self.params;
        let n = p.controller.ir_count;
        let mut ci = Inputs {
            sound: inputs.sound,
            ir: inputs.ir,
        };
        // Slots past the real sensors belong to the virtual ones.
        for r in &mut ci.ir[p.real_ir..n] {
            *r = IrMeasurement::clear();
        }
        let malformed = !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= p.controller.ctl.max_dt_s)
            || inputs.sound.is_malformed()
            || controller::sensors::first_malformed(&p.controller, &ci.ir).is_some();
        if malformed {
            // The controller faults on exactly these; nothing else changes.
            let out = self.controller.step(&ci, dt_s);
            self.status.sound_used = ci.sound;
            return out;
        }
        let pose = self.sense(&p, inputs, &mut ci, dt_s);
        self.poses.push(pose, dt_s);
        self.observe_source(&p, inputs);
        self.hear(&p, &mut ci.sound, dt_s);
        let (weave, looking) = self.look_and_weave(&p, &mut ci.sound, dt_s);
        // The range and bearing shapers below act only on a fresh sound
        // that is neither a look round nor a search turn.
        if self.may_shape(&p, &ci.sound, looking) {
            self.approach(&p, &mut ci.sound);
        }
        if self.may_shape(&p, &ci.sound, looking) {
            self.navigate(&p, &mut ci.sound, &pose, dt_s);
        }
        let steer = self.may_shape(&p, &ci.sound, looking);
        self.steer(&p, &mut ci.sound, steer, &pose, weave, dt_s);
        let mut out = self.controller.step(&ci, dt_s);
        self.govern(&mut out, inputs, &pose, dt_s);
        self.publish_status(&pose, &ci.sound);
        out
    }

    /// Step 9: the safety governor on the controller's setpoint; a lowered
    /// setpoint is written back into the reference model.
    fn govern(&mut self, out: &mut Output, inputs: &PilotInputs, pose: &OdomPose, dt_s: f64) {
        let p = self.params;
        let Some(sp) = &p.safety else {
            self.governor.idle(false);
            self.status.safety = self.governor.status();
            return;
        };
        if out.fault.is_some()
            || !matches!(out.mode, ControllerMode::Running | ControllerMode::Stopping)
        {
            self.governor.idle(true);
        } else {
            let n = p.real_ir;
            let scene = Scene {
                ir: &inputs.ir[..n],
                ir_age_s: &inputs.ir_age_s[..n],
                poses: &p.sensor_poses[..n],
                pose: *pose,
                memory: p.memory_record.is_some().then_some(&self.memory),
                map: p.map.as_ref().map(|m| (&self.map, m)),
            };
            let asked = [out.wheel_left_radps, out.wheel_right_radps];
            let w = self.governor.limit(sp, asked, dt_s, &scene);
            if w != asked {
                self.controller.override_wheels(w);
                let s = self.controller.state();
                out.wheel_left_radps = w[0];
                out.wheel_right_radps = w[1];
                out.v_mps = s.v_mps;
                out.yaw_rate_radps = s.yaw_rate_radps;
                out.limited = true;
            }
        }
        self.status.safety = self.governor.status();
    }

    /// Step 3 when only the governor uses the memory: age and record.
    fn record(&mut self, ci: &Inputs, pose: &OdomPose, mp: &MemoryParams, dt_s: f64) {
        let p = &self.params;
        self.memory.age(dt_s, pose, mp);
        for i in 0..p.real_ir {
            let r = ci.ir[i];
            if r.valid {
                self.memory
                    .record(i, &p.sensor_poses[i], r.distance_m, pose, mp);
            }
        }
    }

    /// Step 3: record the real hits, replay the memory into the slots.
    fn remember(&mut self, ci: &mut Inputs, pose: &OdomPose, mp: &MemoryParams, dt_s: f64) {
        self.record(ci, pose, mp, dt_s);
        let p = &self.params;
        let mut nearest: Option<f64> = None;
        for i in 0..p.controller.ir_count {
            let is_real = i < p.real_ir;
            if is_real && !p.memory_to_real {
                continue;
            }
            let Some(d) = self.memory.replay(&p.sensor_poses[i], pose, mp) else {
                continue;
            };
            if !is_real {
                nearest = Some(nearest.map_or(d, |n| n.min(d)));
            }
            let slot = &mut ci.ir[i];
            if !slot.valid || d < slot.distance_m {
                *slot = IrMeasurement::at(d);
            }
        }
        self.status.nearest_virtual_m = nearest;
    }
}

#[cfg(test)]
mod tests;
