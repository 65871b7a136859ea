//! The lockstep closed loop: the simulated world driving the robot's real
//! localization and pilot on a virtual clock.
//!
//! Purpose: run one scenario from its start until success, collision or
//! timeout, deterministically and far faster than real time, with the same
//! code the daemon runs on the robot.
//!
//! Algorithm: a virtual clock in whole nanoseconds ([`Time`]) advances by
//! the plant's step (1 ms). At step `k` (time `t_k`):
//! 1. infrared, when due at `ir_rate_hz`: each sensor's beam is cast from
//!    the true pose; the reports are held until the next read;
//! 2. control, when due at `[control] rate_hz`: the encoders are read, and
//!    the onboard computer ([`super::onboard`]) steps the pilot on the held
//!    infrared reports, the encoder counts and the newest sound estimate
//!    (aged on `t_k`); its wheel setpoints are held until the next tick;
//! 3. the plant (motor drivers' PI, motors, body) steps to `t_{k+1}`;
//! 4. audio: the sound paths to both microphones (at ±d_m/2 on the robot's
//!    y axis, channel 0 = LEFT at +y) are computed at the new pose and the
//!    frames with capture times in `[t_k, t_{k+1})` are synthesized,
//!    crossfading from the previous step's taps ([`super::mics`]); they are
//!    quantized to the capture format (`[audio] format`) and collected into
//!    ALSA-sized periods (`[audio] period_frames`), each handed to the
//!    localizer with the capture time of its first frame;
//! 5. the body circle's clearance from walls and obstacles, the success
//!    criteria and the timeout end the run.
//!
//! Mapping of the robot's configuration onto the simulator: `[robot]`'s
//! mass, inertia, half-track and wheel radius are the plant's nominal
//! values (the scenario's `[plant]` model error applies on top); its body
//! radius is the collision circle; each infrared sensor's pose comes from
//! `RobotConfig::sensor_pose` with the configured range; the microphone
//! spacing is `[localizer] mic_spacing_m`.
//!
//! Calibration: eq. 8 needs the level at a known distance. When
//! `[localizer] reference_level_db` is unset, [`LoopParams::auto_calibrate`]
//! sets it to what a free-field calibration at `reference_distance_m` would
//! measure for this speaker and microphone sensitivity (a fixed property
//! of the set-up, not a state of the run: the room's reflections and
//! shadows still bias the estimates as they would on a real robot).
//!
//! Invariants: a step never allocates (tested with the counting
//! allocator); the same configuration, scenario and seed give a
//! bit-identical run; the pilot sees nothing but [`Measurements`] and audio.

use super::geometry::Vec2;
use super::mics::{BurstSpec, MAX_BLOCK_FRAMES, MicParams, MicSynth};
use super::onboard::{Measurements, Onboard, OnboardError};
use super::paths::{SoundPaths, TapList};
use super::plant::{Plant, PlantParams, Pose};
use super::record::{Trace, TraceSample};
use super::scenario::{Scenario, SuccessCriteria};
use super::sensors::{EncoderParams, Encoders, IrArray, IrReading, IrSensorPose};
use super::world::{Target, World};
use super::{SimError, geometry::wrap_angle};
use crate::clock::Time;
use crate::config::{Config, SampleFormat};
use crate::controller::{MAX_IR_SENSORS, Output};
use crate::localize::LocalizerConfig;

/// Why a run could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The scenario's world, the plant or a sensor.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The pilot or the localizer.
    #[error(transparent)]
    Onboard(#[from] OnboardError),
}

/// Simulator settings that are not part of the scenario or the robot's
/// configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopParams {
    /// Microphone sensitivity: the level of 94 dB SPL, dBFS.
    pub sensitivity_dbfs: f64,
    /// Half-length of the fractional-delay kernel, taps.
    pub kernel_half: usize,
    /// Length of the speaker's noise loop, s.
    pub source_loop_s: f64,
    /// The speaker's band `[low, high]`, Hz.
    pub source_band_hz: [f64; 2],
    /// Optional bursts of the speaker's noise.
    pub bursts: Option<BurstSpec>,
    /// Infrared read rate, Hz (the sensor node's `[can] ir_rate_hz`).
    pub ir_rate_hz: f64,
    /// Calibrate eq. 8 for the speaker when `[localizer]` gives no
    /// reference level (see the module documentation).
    pub auto_calibrate: bool,
    /// Keep a [`Trace`] of every control tick.
    pub trace: bool,
}

impl Default for LoopParams {
    fn default() -> Self {
        let m = MicParams::default();
        LoopParams {
            sensitivity_dbfs: m.sensitivity_dbfs,
            kernel_half: m.kernel_half,
            source_loop_s: m.source_loop_s,
            source_band_hz: [m.source_low_hz, m.source_high_hz],
            bursts: None,
            ir_rate_hz: 50.0,
            auto_calibrate: true,
            trace: false,
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The success criteria were met.
    Success,
    /// The body touched a wall or an obstacle.
    Collision,
    /// Neither within the time limit.
    Timeout,
}

impl Outcome {
    /// "success", "collision" or "timeout".
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
        }
    }
}

/// The result of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// How it ended.
    pub outcome: Outcome,
    /// Simulated time at the end, s.
    pub time_s: f64,
    /// Smallest clearance of the body over the run, m (negative: overlap).
    pub min_clearance_m: f64,
    /// What the body hit, for a collision.
    pub collided_with: Option<Target>,
    /// Distance from the robot's centre to the speaker at the end, m.
    pub final_distance_m: f64,
    /// Bearing of the speaker from the heading at the end, deg.
    pub final_bearing_deg: f64,
    /// Distance driven, m.
    pub path_length_m: f64,
    /// Estimates the localizer produced, and how many were valid.
    pub estimates: (u64, u64),
    /// Control steps whose output carried a fault.
    pub faulted_steps: u64,
    /// Audio samples clipped by the quantization.
    pub clipped_samples: u64,
}

/// The capture side: quantized samples collected into periods.
#[derive(Debug)]
struct Capture {
    format: SampleFormat,
    period: usize,
    s16: Vec<i16>,
    s32: Vec<i32>,
    /// Frames in the buffer.
    len: usize,
    /// Index of the buffer's first frame.
    first_frame: u64,
    clipped: u64,
}

/// One run in progress. See the module documentation.
#[derive(Debug)]
pub struct Lockstep {
    world: World,
    paths: SoundPaths,
    plant: Plant,
    ir: IrArray,
    encoders: Encoders,
    mics: MicSynth,
    onboard: Onboard,
    criteria: SuccessCriteria,
    speaker: Vec2,
    r_s_m: f64,
    body_radius_m: f64,
    mic_half_m: f64,
    fs: u64,
    step_ns: u64,
    steps: u64,
    timeout_ns: u64,
    ir_period_ns: u64,
    next_ir_ns: u64,
    ctl_period_ns: u64,
    next_ctl_ns: u64,
    last_ctl_ns: Option<u64>,
    n_ir: usize,
    ir_readings: Vec<IrReading>,
    measurements: Measurements,
    taps: [TapList; 2],
    block: Vec<f32>,
    capture: Capture,
    output: Output,
    min_clearance: (f64, Target),
    path_length_m: f64,
    faulted_steps: u64,
    trace: Option<Trace>,
    done: Option<RunSummary>,
}

fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

impl Lockstep {
    /// Sets up a run of `scenario` for the robot and pilot of `cfg`.
    /// Allocates everything the run needs.
    pub fn new(cfg: &Config, scenario: &Scenario, lp: &LoopParams) -> Result<Lockstep, LoopError> {
        let world = scenario.world()?;
        let robot = &cfg.robot;
        let body_radius_m = robot.body_radius_m;
        scenario.check_start(&world, body_radius_m)?;
        let base = PlantParams {
            mass_kg: robot.mass_kg,
            inertia_kgm2: robot.inertia_kgm2,
            half_track_m: robot.half_track_m,
            wheel_radius_m: robot.wheel_radius_m,
            ..PlantParams::default()
        };
        let plant_params = scenario.apply_to_plant(base);
        let plant = Plant::new(plant_params, scenario.start_pose())?;
        let n_ir = robot.ir_sensors.len().min(MAX_IR_SENSORS);
        let poses: Vec<IrSensorPose> = (0..n_ir)
            .filter_map(|i| robot.sensor_pose(i))
            .map(|p| IrSensorPose {
                position_m: [p.x_m, p.y_m],
                direction_rad: p.beam_rad,
                min_range_m: robot.ir_min_range_m,
                max_range_m: robot.ir_max_range_m,
            })
            .collect();
        let seed = scenario.seed;
        let ir = IrArray::new(&poses, scenario.ir_params(), seed)?;
        let enc_params: EncoderParams = scenario.encoder_params(plant_params.motor.gear_ratio);
        let encoders = Encoders::new(enc_params, seed)?;
        let paths = SoundPaths::new(&world, scenario.path_params())?;
        let fs = cfg.audio.rate_hz;
        let perimeter: f64 = world.room().edges().map(|e| e.length()).sum();
        let mic_params = MicParams {
            sample_rate_hz: fs,
            speed_of_sound_mps: scenario.acoustics.speed_of_sound_mps,
            sensitivity_dbfs: lp.sensitivity_dbfs,
            self_noise: scenario.acoustics.mic_self_noise,
            self_noise_db_spl: scenario.acoustics.mic_self_noise_db,
            kernel_half: lp.kernel_half,
            source_loop_s: lp.source_loop_s,
            source_low_hz: lp.source_band_hz[0],
            source_high_hz: lp.source_band_hz[1],
            bursts: lp.bursts,
            // A shortest path inside a simple polygon is at most half its
            // perimeter, a first-order reflection at most the perimeter.
            max_path_m: perimeter + 1.0,
        };
        let speaker = world.speaker();
        let mics = MicSynth::new(mic_params, speaker.level_db, seed)?;
        let localizer = calibrated(&cfg.localizer, &mic_params, speaker.level_db, lp);
        let onboard = Onboard::new(cfg, &localizer, fs, enc_params.counts_per_wheel_rev())?;
        let step_ns = ns(plant.step_s());
        let rate = cfg.control.rate_hz;
        let period = cfg.audio.period_frames as usize;
        let timeout_ns = ns(scenario.timeout_s);
        let trace = lp
            .trace
            .then(|| Trace::with_capacity((scenario.timeout_s * rate).ceil() as usize + 16));
        if !(lp.ir_rate_hz.is_finite() && lp.ir_rate_hz > 0.0 && lp.ir_rate_hz <= 10_000.0) {
            return Err(SimError::Parameter {
                name: "ir_rate_hz",
                message: format!("must be in (0, 10000], got {}", lp.ir_rate_hz),
            }
            .into());
        }
        let start = scenario.start_pose();
        let (c0, t0) = world.clearance(start.position(), body_radius_m);
        Ok(Lockstep {
            paths,
            plant,
            ir,
            encoders,
            mics,
            onboard,
            criteria: scenario.success,
            speaker: speaker.position,
            r_s_m: cfg.controller.r_s_m,
            body_radius_m,
            mic_half_m: cfg.localizer.mic_spacing_m / 2.0,
            fs: u64::from(fs),
            step_ns,
            steps: 0,
            timeout_ns,
            ir_period_ns: ns(1.0 / lp.ir_rate_hz).max(1),
            next_ir_ns: 0,
            ctl_period_ns: ns(1.0 / rate).max(1),
            next_ctl_ns: 0,
            last_ctl_ns: None,
            n_ir,
            ir_readings: vec![IrReading::default(); poses.len()],
            measurements: Measurements::default(),
            taps: [TapList::new(), TapList::new()],
            block: vec![0.0; 2 * MAX_BLOCK_FRAMES],
            capture: Capture {
                format: cfg.audio.format,
                period,
                s16: vec![0; 2 * period],
                s32: vec![0; 2 * period],
                len: 0,
                first_frame: 0,
                clipped: 0,
            },
            output: Output {
                wheel_left_radps: 0.0,
                wheel_right_radps: 0.0,
                v_mps: 0.0,
                yaw_rate_radps: 0.0,
                fault: None,
                mode: crate::controller::Mode::Running,
                drive: Default::default(),
                bearing_weight: 0.0,
                range_weight: 0.0,
                limited: false,
                ir_invalid_mask: 0,
            },
            min_clearance: (c0, t0),
            path_length_m: 0.0,
            faulted_steps: 0,
            trace,
            world,
            done: None,
        })
    }

    /// Simulated time now.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.steps * self.step_ns)
    }

    /// The plant (true state).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The sound paths (for plots).
    pub fn paths(&self) -> &SoundPaths {
        &self.paths
    }

    /// The onboard computer (localizer and pilot).
    pub fn onboard(&self) -> &Onboard {
        &self.onboard
    }

    /// The trace, when kept.
    pub fn trace(&self) -> Option<&Trace> {
        self.trace.as_ref()
    }

    /// Takes the trace out.
    pub fn take_trace(&mut self) -> Option<Trace> {
        self.trace.take()
    }

    /// The result, once the run has ended.
    pub fn summary(&self) -> Option<RunSummary> {
        self.done
    }

    /// Runs to the end.
    pub fn run(&mut self) -> RunSummary {
        loop {
            if let Some(s) = self.step() {
                return s;
            }
        }
    }

    /// Frames whose capture time is before `t_ns`: `ceil(t·f_s)`.
    fn frames_before(&self, t_ns: u64) -> u64 {
        let num = u128::from(t_ns) * u128::from(self.fs);
        num.div_ceil(1_000_000_000) as u64
    }

    /// One plant step; `Some` once the run has ended (and from then on).
    pub fn step(&mut self) -> Option<RunSummary> {
        if self.done.is_some() {
            return self.done;
        }
        let t_ns = self.steps * self.step_ns;
        let now = Time::from_nanos(t_ns);
        let state = self.plant.state();
        let pose = state.pose;
        if t_ns >= self.next_ir_ns {
            self.next_ir_ns += self.ir_period_ns;
            // The buffer was sized for the sensors; read cannot fail.
            if self
                .ir
                .read(&self.world, &pose, &mut self.ir_readings)
                .is_ok()
            {
                for (m, r) in self.measurements.ir_m.iter_mut().zip(&self.ir_readings) {
                    *m = r.distance_m;
                }
            }
        }
        if t_ns >= self.next_ctl_ns {
            self.next_ctl_ns += self.ctl_period_ns;
            let dt_s = match self.last_ctl_ns {
                Some(last) => (t_ns - last) as f64 * 1e-9,
                None => self.ctl_period_ns as f64 * 1e-9,
            };
            self.last_ctl_ns = Some(t_ns);
            self.measurements.encoder_counts = self.encoders.read(state.wheel_angle_rad);
            self.output = self.onboard.tick(now, &self.measurements, dt_s);
            if self.output.fault.is_some() {
                self.faulted_steps += 1;
            }
            if self.trace.is_some() {
                let sample = self.sample(now, &pose);
                if let Some(t) = &mut self.trace {
                    t.push(sample);
                }
            }
        }
        self.plant
            .step([self.output.wheel_left_radps, self.output.wheel_right_radps]);
        self.steps += 1;
        let t1_ns = self.steps * self.step_ns;
        let new_pose = self.plant.state().pose;
        self.path_length_m += new_pose.position().dist(pose.position());
        self.hear(t_ns, t1_ns, &new_pose);
        self.check_end(t1_ns, &new_pose)
    }

    /// Step 4: synthesize the frames of `[t0, t1)` and capture them.
    fn hear(&mut self, t0_ns: u64, t1_ns: u64, pose: &Pose) {
        let mics = [
            pose.to_world(Vec2::new(0.0, self.mic_half_m)),
            pose.to_world(Vec2::new(0.0, -self.mic_half_m)),
        ];
        self.paths.compute_pair(mics, &mut self.taps);
        let first = self.frames_before(t0_ns);
        let mut remaining = (self.frames_before(t1_ns) - first) as usize;
        while remaining > 0 {
            let n = remaining.min(MAX_BLOCK_FRAMES);
            if self.mics.render(&self.taps, n, &mut self.block).is_err() {
                break;
            }
            self.capture_block(n);
            remaining -= n;
        }
    }

    fn capture_block(&mut self, frames: usize) {
        let mut i = 0;
        while i < frames {
            let c = &mut self.capture;
            let take = (c.period - c.len).min(frames - i);
            let src = &self.block[2 * i..2 * (i + take)];
            match c.format {
                SampleFormat::S16LE => {
                    for (d, &x) in c.s16[2 * c.len..2 * (c.len + take)].iter_mut().zip(src) {
                        let v = (f64::from(x) * 32_768.0).round();
                        if v.abs() > 32_767.0 {
                            c.clipped += 1;
                        }
                        *d = v.clamp(-32_768.0, 32_767.0) as i16;
                    }
                }
                SampleFormat::S32LE => {
                    for (d, &x) in c.s32[2 * c.len..2 * (c.len + take)].iter_mut().zip(src) {
                        let v = (f64::from(x) * 2_147_483_648.0).round();
                        if v.abs() > 2_147_483_647.0 {
                            c.clipped += 1;
                        }
                        *d = v.clamp(-2_147_483_648.0, 2_147_483_647.0) as i32;
                    }
                }
            }
            c.len += take;
            i += take;
            if c.len == c.period {
                let ns = u128::from(c.first_frame) * 1_000_000_000 / u128::from(self.fs);
                let t_first = Time::from_nanos(ns as u64);
                match c.format {
                    SampleFormat::S16LE => self.onboard.hear_i16(&c.s16, t_first),
                    SampleFormat::S32LE => self.onboard.hear_i32(&c.s32, t_first),
                }
                c.first_frame += c.period as u64;
                c.len = 0;
            }
        }
    }

    /// Step 5: collision, success, timeout.
    fn check_end(&mut self, t_ns: u64, pose: &Pose) -> Option<RunSummary> {
        let (c, target) = self.world.clearance(pose.position(), self.body_radius_m);
        if c < self.min_clearance.0 {
            self.min_clearance = (c, target);
        }
        let outcome = if c < 0.0 {
            Some(Outcome::Collision)
        } else if self.criteria.reached(pose, self.speaker, self.r_s_m) {
            Some(Outcome::Success)
        } else if t_ns >= self.timeout_ns {
            Some(Outcome::Timeout)
        } else {
            None
        };
        let outcome = outcome?;
        let to = self.speaker - pose.position();
        let summary = RunSummary {
            outcome,
            time_s: t_ns as f64 * 1e-9,
            min_clearance_m: self.min_clearance.0,
            collided_with: (outcome == Outcome::Collision).then_some(target),
            final_distance_m: to.norm(),
            final_bearing_deg: wrap_angle(to.angle() - pose.heading_rad).to_degrees(),
            path_length_m: self.path_length_m,
            estimates: self.onboard.estimate_counts(),
            faulted_steps: self.faulted_steps,
            clipped_samples: self.capture.clipped,
        };
        self.done = Some(summary);
        self.done
    }

    /// A trace sample for the tick at `now` (world side: may use the truth).
    fn sample(&self, now: Time, pose: &Pose) -> TraceSample {
        let st = self.plant.state();
        let to = self.speaker - pose.position();
        let est = self.onboard.estimate();
        let status = self.onboard.pilot().status();
        let nan = f64::NAN;
        let distance_m = est.and_then(|e| e.distance_m).unwrap_or(nan);
        TraceSample {
            t_s: now.as_secs_f64(),
            x_m: pose.x_m,
            y_m: pose.y_m,
            heading_rad: pose.heading_rad,
            true_distance_m: to.norm(),
            true_bearing_rad: wrap_angle(to.angle() - pose.heading_rad),
            clearance_m: self.world.clearance(pose.position(), self.body_radius_m).0,
            desired_radps: [self.output.wheel_left_radps, self.output.wheel_right_radps],
            actual_radps: st.wheel_speed_radps,
            voltage_v: st.motor_voltage_v,
            itd_s: est.map_or(nan, |e| e.itd_s),
            bearing_rad: est.map_or(nan, |e| e.bearing_rad),
            level_db: est.map_or(nan, |e| e.level_db),
            distance_m,
            level_difference_db: 20.0 * (distance_m / self.r_s_m).log10(),
            estimate_valid: est.is_some_and(|e| e.valid),
            bearing_used_rad: if status.sound_used.valid {
                status.sound_used.bearing_rad
            } else {
                nan
            },
            v_mps: self.output.v_mps,
            yaw_rate_radps: self.output.yaw_rate_radps,
            belief: status.belief,
            search: status.search,
            memory_points: status.memory_points,
        }
    }

    /// Number of real infrared sensors.
    pub fn ir_count(&self) -> usize {
        self.n_ir
    }
}

/// `[localizer]` with the free-field calibration for this speaker when it
/// has none and `lp.auto_calibrate` is on.
pub fn calibrated(
    cfg: &LocalizerConfig,
    mics: &MicParams,
    speaker_level_db: f64,
    lp: &LoopParams,
) -> LocalizerConfig {
    let mut c = cfg.clone();
    if c.reference_level_db.is_none() && lp.auto_calibrate {
        let spl = speaker_level_db - 20.0 * c.reference_distance_m.log10();
        c.reference_level_db = Some(mics.dbfs_of_spl(spl));
    }
    c
}
