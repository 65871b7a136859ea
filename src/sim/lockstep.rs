//! The lockstep closed loop: the simulated world ([`super::hardware`])
//! driving the robot's real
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
//!    the onboard computer ([`super::onboard`]) runs the daemon's control
//!    tick (`daemon::logic::control::ControlCore`: state machine, staleness checks,
//!    pilot, safety governor) on the held infrared reports with their read
//!    times, the encoder counts and the newest sound estimate; its wheel
//!    setpoints are held until the next tick;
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

use super::SimError;
use super::hardware::{Hardware, WorldEnd};
use super::mics::{BurstSpec, MicParams};
use super::onboard::{Measurements, Onboard, OnboardError, node_report};
use super::plant::Pose;
use super::record::{Trace, TraceSample};
use super::scenario::Scenario;
use super::world::World;
use crate::clock::Time;
use crate::config::{Config, SampleFormat};
use crate::daemon::logic::sensors::Stamped;
use crate::daemon::logic::state::RunState;
use crate::localize::LocalizerConfig;
use crate::record::sim::{OnboardParams, SimRecording, Truth};
use crate::wav::pcm;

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
    /// Settled (see [`super::scenario::SuccessCriteria`]) and no contact
    /// until the run ended.
    Success,
    /// The body touched a wall, an obstacle or the speaker before the run
    /// ended (whatever else happened).
    Collision,
    /// Not settled within the time limit, without contact.
    Timeout,
}

impl Outcome {
    /// "success" (settled), "collision" or "timeout".
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
        }
    }
}

/// The result of a run: how the world saw it end, and what the robot side
/// counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// The world's verdict and measures at the end.
    pub world: WorldEnd,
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
    fs: u64,
}

impl Capture {
    /// Quantizes `frames` interleaved frames of `src` into periods and
    /// hands each full one to `onboard`.
    fn take(
        &mut self,
        src: &[f32],
        frames: usize,
        onboard: &mut Onboard,
        rec: &mut Option<SimRecording>,
    ) {
        let mut i = 0;
        while i < frames {
            let take = (self.period - self.len).min(frames - i);
            let part = &src[2 * i..2 * (i + take)];
            let at = 2 * self.len..2 * (self.len + take);
            match self.format {
                SampleFormat::S16LE => {
                    for (d, &x) in self.s16[at].iter_mut().zip(part) {
                        let (v, clipped) = pcm::quantize(x, 16);
                        self.clipped += u64::from(clipped);
                        *d = v as i16;
                    }
                }
                SampleFormat::S32LE => {
                    for (d, &x) in self.s32[at].iter_mut().zip(part) {
                        let (v, clipped) = pcm::quantize(x, 32);
                        self.clipped += u64::from(clipped);
                        *d = v;
                    }
                }
            }
            self.len += take;
            i += take;
            if self.len == self.period {
                let ns = u128::from(self.first_frame) * 1_000_000_000 / u128::from(self.fs);
                let t_first = Time::from_nanos(ns as u64);
                match (self.format, rec.as_mut()) {
                    (SampleFormat::S16LE, Some(r)) => r.audio_i16(&self.s16, t_first),
                    (SampleFormat::S32LE, Some(r)) => r.audio_i32(&self.s32, t_first),
                    (_, None) => {}
                }
                match self.format {
                    SampleFormat::S16LE => onboard.hear_i16(&self.s16, t_first),
                    SampleFormat::S32LE => onboard.hear_i32(&self.s32, t_first),
                }
                self.first_frame += self.period as u64;
                self.len = 0;
            }
        }
    }
}

/// One run in progress. See the module documentation.
#[derive(Debug)]
pub struct Lockstep {
    hw: Hardware,
    onboard: Onboard,
    r_s_m: f64,
    ctl_period_ns: u64,
    next_ctl_ns: u64,
    measurements: Measurements,
    capture: Capture,
    wheels_radps: [f64; 2],
    faulted_steps: u64,
    trace: Option<Trace>,
    done: Option<RunSummary>,
    onboard_params: OnboardParams,
    rec: Option<SimRecording>,
    /// Where the run starts (the odometry frame's origin), world frame.
    start: Pose,
}

/// The robot's occupied map cells in the world frame (the odometry frame
/// starts at `start`); empty with the map off.
fn map_cells(onboard: &Onboard, start: Pose) -> Vec<(f64, f64)> {
    let pilot = onboard.pilot();
    if pilot.params().map.is_none() {
        return Vec::new();
    }
    let (sn, cs) = start.heading_rad.sin_cos();
    let g = pilot.map().grid();
    g.occupied_cells()
        .map(|c| {
            let (x, y) = g.centre(c);
            (start.x_m + cs * x - sn * y, start.y_m + sn * x + cs * y)
        })
        .collect()
}

fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

impl Lockstep {
    /// Sets up a run of `scenario` for the robot and pilot of `cfg`.
    /// Allocates everything the run needs.
    pub fn new(cfg: &Config, scenario: &Scenario, lp: &LoopParams) -> Result<Lockstep, LoopError> {
        let hw = Hardware::new(cfg, scenario, lp)?;
        let fs = cfg.audio.rate_hz;
        let localizer = hw.calibrated(&cfg.localizer, lp);
        let counts = hw.encoder_params().counts_per_wheel_rev();
        let onboard = Onboard::new(cfg, &localizer, fs, counts)?;
        let onboard_params = OnboardParams {
            localizer,
            rate_hz: fs,
            counts_per_wheel_rev: counts,
        };
        let rate = cfg.control.rate_hz;
        let period = cfg.audio.period_frames as usize;
        let trace = lp
            .trace
            .then(|| Trace::with_capacity((scenario.timeout_s * rate).ceil() as usize + 16));
        Ok(Lockstep {
            start: scenario.start_pose(),
            hw,
            onboard,
            r_s_m: cfg.controller.r_s_m,
            ctl_period_ns: ns(1.0 / rate).max(1),
            next_ctl_ns: 0,
            measurements: Measurements::default(),
            capture: Capture {
                format: cfg.audio.format,
                period,
                s16: vec![0; 2 * period],
                s32: vec![0; 2 * period],
                len: 0,
                first_frame: 0,
                clipped: 0,
                fs: u64::from(fs),
            },
            wheels_radps: [0.0; 2],
            faulted_steps: 0,
            trace,
            done: None,
            onboard_params,
            rec: None,
        })
    }

    /// What the onboard computer was built with (for recordings).
    pub(crate) fn onboard_params(&self) -> &OnboardParams {
        &self.onboard_params
    }

    /// Records the rest of the run into `rec`.
    pub(crate) fn record_to(&mut self, rec: SimRecording) {
        self.rec = Some(rec);
    }

    /// The recording, to finish it.
    pub(crate) fn take_recording(&mut self) -> Option<SimRecording> {
        self.rec.take()
    }

    /// The world.
    pub(crate) fn world(&self) -> &World {
        self.hw.world()
    }

    /// The trace, when kept.
    pub fn trace(&self) -> Option<&Trace> {
        self.trace.as_ref()
    }

    /// Takes the trace out.
    /// With the trace, the robot's occupied map cells at this moment, in
    /// the world frame: the odometry frame starts at the start pose.
    pub(crate) fn take_trace(&mut self) -> Option<Trace> {
        let mut t = self.trace.take()?;
        t.set_map_cells(map_cells(&self.onboard, self.start));
        Some(t)
    }

    /// Runs to the end.
    pub fn run(&mut self) -> RunSummary {
        loop {
            if let Some(s) = self.step() {
                return s;
            }
        }
    }

    /// One plant step; `Some` once the run has ended (and from then on).
    pub fn step(&mut self) -> Option<RunSummary> {
        if self.done.is_some() {
            return self.done;
        }
        let now = self.hw.now();
        let t_ns = now.as_nanos();
        if self.hw.sense_ir() {
            for (slot, r) in self.measurements.ir.iter_mut().zip(self.hw.ir_readings()) {
                *slot = Some(Stamped {
                    value: node_report(r),
                    t: now,
                });
            }
        }
        if t_ns >= self.next_ctl_ns {
            self.next_ctl_ns += self.ctl_period_ns;
            self.measurements.encoder_counts = self.hw.read_encoders();
            // A copy: the recorder below also reads the onboard pilot.
            let st = *self.onboard.tick(now, &self.measurements);
            self.wheels_radps = st.desired_radps;
            if let Some(r) = self.rec.as_mut() {
                let pose = self.hw.plant().state().pose;
                let (distance_m, bearing_rad) = self.hw.to_speaker();
                let truth = Truth {
                    x_m: pose.x_m,
                    y_m: pose.y_m,
                    heading_rad: pose.heading_rad,
                    bearing_rad,
                    distance_m,
                };
                let (onboard, start) = (&self.onboard, self.start);
                r.tick(now, &self.measurements, &st, &truth, || {
                    map_cells(onboard, start)
                });
            }
            if !st.active.is_empty() || st.state == RunState::Fault {
                self.faulted_steps += 1;
            }
            if self.trace.is_some() {
                let sample = self.sample(now);
                if let Some(t) = &mut self.trace {
                    t.push(sample);
                }
            }
        }
        let wheels = self.wheels_radps;
        let (capture, onboard, rec) = (&mut self.capture, &mut self.onboard, &mut self.rec);
        let end = self.hw.advance(wheels, |block, frames| {
            capture.take(block, frames, onboard, rec)
        })?;
        self.done = Some(RunSummary {
            world: end,
            estimates: self.onboard.estimate_counts(),
            faulted_steps: self.faulted_steps,
            clipped_samples: self.capture.clipped,
        });
        self.done
    }

    /// A trace sample for the tick at `now` (world side: may use the truth).
    fn sample(&self, now: Time) -> TraceSample {
        let st = self.hw.plant().state();
        let pose = st.pose;
        let (true_distance_m, true_bearing_rad) = self.hw.to_speaker();
        let est = self.onboard.estimate();
        let status = self.onboard.pilot().status();
        let ctl = self.onboard.status();
        let nan = f64::NAN;
        let distance_m = est.and_then(|e| e.distance_m).unwrap_or(nan);
        TraceSample {
            t_s: now.as_secs_f64(),
            x_m: pose.x_m,
            y_m: pose.y_m,
            heading_rad: pose.heading_rad,
            true_distance_m,
            true_bearing_rad,
            clearance_m: self.hw.clearance().0,
            desired_radps: self.wheels_radps,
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
            v_mps: ctl.v_mps,
            yaw_rate_radps: ctl.yaw_rate_radps,
            track_range_m: status.source.map_or(nan, |v| v.range_m),
            track_range_sigma_m: status.source.map_or(nan, |v| v.range_sigma_m),
            track_bearing_rad: status.source.map_or(nan, |v| v.bearing_rad),
            belief: status.belief,
            search: status.search,
            memory_points: status.memory_points,
        }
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
