//! The world side of a simulated run: everything the robot's computer can
//! only measure — the room, the body and its motors, the infrared sensors,
//! the encoders and the sound at the two microphones.
//!
//! Purpose: one type that both closed loops drive. The lockstep loop
//! ([`super::lockstep`]) steps it on a virtual clock next to the onboard
//! computer; the daemon's simulated hardware (`run --sim`, `sim-node`)
//! steps it in real time behind the CAN codec and an audio link, so the
//! daemon's real threads meet the same world.
//!
//! Algorithm, per plant step (1 ms) from `t_k` to `t_{k+1}`, called by the
//! owner in this order:
//! 1. [`Hardware::sense_ir`]: when due at `ir_rate_hz`, each sensor's beam
//!    is cast from the true pose; the readings are held until the next due
//!    time;
//! 2. [`Hardware::read_encoders`] (whenever the owner's controller ticks):
//!    the quantized counters at `t_k`;
//! 3. [`Hardware::advance`]: the plant (motor drivers' PI, motors, body)
//!    steps to `t_{k+1}` on the owner's wheel setpoints; the sound paths to
//!    both microphones (at ±d_m/2 on the robot's y axis, channel 0 = LEFT
//!    at +y) are computed at the new pose and the frames with capture times
//!    in `[t_k, t_{k+1})` are synthesized into the owner's sink as
//!    interleaved f32 blocks (full scale ±1); the body circle's clearance,
//!    the success criteria and the timeout are checked.
//!
//! Contact is physical: when the stepped body would overlap a wall, an
//! obstacle or the speaker's body (clearance < 0), the step's translation
//! is undone ([`Plant::block_translation`]): the body stops where it was,
//! less than one step's travel (≤ 0.7 mm at full speed) from what it
//! touched, and can only turn or back away. That attempt is a *contact*:
//! before the verdict it ends the run as a collision (with the attempted,
//! negative clearance as the run's minimum, so a collision never shows a
//! clean clearance); after the verdict (the real-time simulators go on
//! stepping) it is still blocked and counted ([`Hardware::contact`]).
//!
//! Verdict ([`SuccessCriteria`]): *settled* once the body has stayed in the
//! settled band, slower than the settle speed, for the hold time; a
//! success once it has then gone `observe_s` without contact. A contact
//! first is a collision; no settling by the timeout is a timeout. The
//! first entry into the looser entry band, the smallest distance to the
//! speaker (overshoot past r_s) and the clearance are tracked alongside.
//! Steps without contact are exactly those of the plant alone, so a run
//! that never touches anything is bit-identical to one without contact
//! handling.
//!
//! Invariants: a step never allocates; the same configuration, scenario
//! and seed give bit-identical readings and audio; the owner gets nothing
//! but measurements, audio and — once the run has ended — the verdict.

use super::geometry::Vec2;
use super::mics::{MAX_BLOCK_FRAMES, MicParams, MicSynth};
use super::paths::{SoundPaths, TapList, max_path_m};
use super::plant::{Plant, PlantParams, Pose};
use super::scenario::{Scenario, SuccessCriteria};
use super::sensors::{EncoderParams, Encoders, IrArray, IrSensorPose, SimIrReading};
use super::world::{Target, World};
use super::{LoopParams, Outcome, SimError};
use crate::clock::Time;
use crate::config::Config;
use crate::controller::MAX_IR_SENSORS;
use crate::controller::fade::wrap_angle;

/// How the world saw the end of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldEnd {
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
    /// When the settled hold began (the body came to rest in the band), s;
    /// `None` if it never settled.
    pub settled_s: Option<f64>,
    /// First entry into the entry band, s.
    pub first_entry_s: Option<f64>,
    /// How far inside r_s the centre got, m (0 if it never got closer than
    /// r_s).
    pub overshoot_m: f64,
    /// Smallest distance from the centre to the speaker, m.
    pub min_distance_m: f64,
}

/// Contacts of the body over the whole stepping (also after the verdict).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactLog {
    /// What the body is pushing against: set by a blocked step, cleared
    /// once the body is 2 mm clear again.
    pub now: Option<Target>,
    /// The first contact: time, s, and what.
    pub first: Option<(f64, Target)>,
    /// Contacts begun (a run of touching steps counts once).
    pub events: u64,
}

/// A contact lasts until the body is this far from what it touched, m: a
/// body pushing on pulses between touching and a step's travel away (at
/// most 0.7 mm), which is one contact, not many.
const RELEASE_GAP_M: f64 = 2e-3;

fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

/// The simulated world and robot body. See the module documentation.
#[derive(Debug)]
pub struct Hardware {
    world: World,
    paths: SoundPaths,
    plant: Plant,
    ir: IrArray,
    encoders: Encoders,
    enc_params: EncoderParams,
    mics: MicSynth,
    mic_params: MicParams,
    speaker_level_db: f64,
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
    ir_readings: Vec<SimIrReading>,
    ir_m: [Option<f64>; MAX_IR_SENSORS],
    taps: [TapList; 2],
    block: Vec<f32>,
    min_clearance: (f64, Target),
    min_distance_m: f64,
    path_length_m: f64,
    first_entry_ns: Option<u64>,
    hold_since_ns: Option<u64>,
    /// `(hold start, hold complete)` once settled.
    settled_ns: Option<(u64, u64)>,
    hold_ns: u64,
    observe_ns: u64,
    contact: ContactLog,
    end: Option<WorldEnd>,
}

impl Hardware {
    /// The world of `scenario` around the robot of `cfg`. Allocates
    /// everything the run needs.
    pub fn new(cfg: &Config, scenario: &Scenario, lp: &LoopParams) -> Result<Hardware, SimError> {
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
        let reverb = scenario.room_acoustics()?;
        let paths = scenario.sound_paths(&world, reverb.as_ref())?;
        let fs = cfg.audio.rate_hz;
        let c = scenario.acoustics.speed_of_sound_mps;
        let mic_params = MicParams {
            sample_rate_hz: fs,
            speed_of_sound_mps: c,
            sensitivity_dbfs: lp.sensitivity_dbfs,
            self_noise: scenario.acoustics.mic_self_noise,
            self_noise_db_spl: scenario.acoustics.mic_self_noise_db,
            kernel_half: lp.kernel_half,
            source_loop_s: lp.source_loop_s,
            source_low_hz: lp.source_band_hz[0],
            source_high_hz: lp.source_band_hz[1],
            bursts: lp.bursts,
            max_path_m: max_path_m(world.room(), paths.params().max_order),
            tail: reverb
                .as_ref()
                .map(|r| r.tail_params(fs, cfg.localizer.mic_spacing_m, c, seed)),
        };
        let speaker = world.speaker();
        let mics = MicSynth::new(mic_params, speaker.level_db, seed)?;
        if !(lp.ir_rate_hz.is_finite() && lp.ir_rate_hz > 0.0 && lp.ir_rate_hz <= 10_000.0) {
            return Err(SimError::Parameter {
                name: "ir_rate_hz",
                message: format!("must be in (0, 10000], got {}", lp.ir_rate_hz),
            });
        }
        let step_ns = ns(plant.step_s());
        let start = scenario.start_pose();
        let (c0, t0) = world.clearance(start.position(), body_radius_m);
        let criteria = scenario.success;
        Ok(Hardware {
            paths,
            plant,
            ir,
            encoders,
            enc_params,
            mics,
            mic_params,
            speaker_level_db: speaker.level_db,
            criteria,
            speaker: speaker.position,
            r_s_m: criteria.r_s_m(cfg.controller.r_s_m),
            body_radius_m,
            mic_half_m: cfg.localizer.mic_spacing_m / 2.0,
            fs: u64::from(fs),
            step_ns,
            steps: 0,
            timeout_ns: ns(scenario.timeout_s),
            ir_period_ns: ns(1.0 / lp.ir_rate_hz).max(1),
            next_ir_ns: 0,
            ir_readings: vec![SimIrReading::default(); poses.len()],
            ir_m: [None; MAX_IR_SENSORS],
            taps: [TapList::new(), TapList::new()],
            block: vec![0.0; 2 * MAX_BLOCK_FRAMES],
            min_clearance: (c0, t0),
            min_distance_m: start.position().dist(speaker.position),
            path_length_m: 0.0,
            first_entry_ns: None,
            hold_since_ns: None,
            settled_ns: None,
            hold_ns: ns(criteria.hold_s),
            observe_ns: ns(criteria.observe_s),
            contact: ContactLog::default(),
            world,
            end: None,
        })
    }

    /// Simulated time now (`t_k`).
    pub(crate) fn now(&self) -> Time {
        Time::from_nanos(self.steps * self.step_ns)
    }

    /// The plant's step, ns.
    pub(crate) fn step_ns(&self) -> u64 {
        self.step_ns
    }

    /// The plant (true state).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The world.
    pub(crate) fn world(&self) -> &World {
        &self.world
    }

    /// The microphones' parameters (sample rate, sensitivity).
    pub(crate) fn mic_params(&self) -> &MicParams {
        &self.mic_params
    }

    /// `cfg` with the free-field calibration of eq. 8 for this speaker and
    /// these microphones ([`super::lockstep::calibrated`]).
    pub(crate) fn calibrated(
        &self,
        cfg: &crate::localize::LocalizerConfig,
        lp: &LoopParams,
    ) -> crate::localize::LocalizerConfig {
        super::lockstep::calibrated(cfg, &self.mic_params, self.speaker_level_db, lp)
    }

    /// The encoders' parameters (counts per wheel revolution).
    pub(crate) fn encoder_params(&self) -> &EncoderParams {
        &self.enc_params
    }

    /// Step 1: reads the infrared sensors when due; true when it did.
    pub fn sense_ir(&mut self) -> bool {
        let t_ns = self.steps * self.step_ns;
        if t_ns < self.next_ir_ns {
            return false;
        }
        self.next_ir_ns += self.ir_period_ns;
        let pose = self.plant.state().pose;
        // The buffer was sized for the sensors; read cannot fail.
        if self
            .ir
            .read(&self.world, &pose, &mut self.ir_readings)
            .is_ok()
        {
            for (m, r) in self.ir_m.iter_mut().zip(&self.ir_readings) {
                *m = r.distance_m;
            }
        }
        true
    }

    /// The held infrared readings with their kind (one per real sensor).
    pub(crate) fn ir_readings(&self) -> &[SimIrReading] {
        &self.ir_readings
    }

    /// Step 2: the encoder counters `[left, right]` at `t_k`.
    pub fn read_encoders(&mut self) -> [Option<i64>; 2] {
        self.encoders.read(self.plant.state().wheel_angle_rad)
    }

    /// Step 3: one plant step on the wheel setpoints `[left, right]`
    /// (rad/s), stopped at contact, the audio of `[t_k, t_{k+1})` into
    /// `sink(block, frames)`, and the end check. `Some` once the run has
    /// ended (and from then on; the world keeps stepping, still physical,
    /// for an owner that goes on).
    pub fn advance(
        &mut self,
        wheels_radps: [f64; 2],
        mut sink: impl FnMut(&[f32], usize),
    ) -> Option<WorldEnd> {
        let t0_ns = self.steps * self.step_ns;
        let pose = self.plant.state().pose;
        let before = self.plant.snapshot();
        self.plant.step(wheels_radps);
        self.steps += 1;
        let t1_ns = self.steps * self.step_ns;
        let mut new_pose = self.plant.state().pose;
        let (clearance, target) = self
            .world
            .clearance(new_pose.position(), self.body_radius_m);
        let touching = clearance < 0.0;
        if touching {
            self.plant.block_translation(&before);
            new_pose = self.plant.state().pose;
            if self.contact.now.is_none() {
                self.contact.events += 1;
            }
            self.contact
                .first
                .get_or_insert((t1_ns as f64 * 1e-9, target));
            self.contact.now = Some(target);
        } else if clearance >= RELEASE_GAP_M {
            self.contact.now = None;
        }
        self.path_length_m += new_pose.position().dist(pose.position());
        let mics = [
            new_pose.to_world(Vec2::new(0.0, self.mic_half_m)),
            new_pose.to_world(Vec2::new(0.0, -self.mic_half_m)),
        ];
        self.paths.compute_pair(mics, &mut self.taps);
        let first = self.frames_before(t0_ns);
        let mut remaining = (self.frames_before(t1_ns) - first) as usize;
        let at = mics.map(|m| [m.x, m.y]);
        while remaining > 0 {
            let n = remaining.min(MAX_BLOCK_FRAMES);
            if self
                .mics
                .render(&self.taps, at, n, &mut self.block)
                .is_err()
            {
                break;
            }
            sink(&self.block[..2 * n], n);
            remaining -= n;
        }
        self.check_end(t1_ns, &new_pose, (clearance, target))
    }

    /// The verdict, once the run has ended.
    pub fn end(&self) -> Option<WorldEnd> {
        self.end
    }

    /// The body's contacts so far (before and after the verdict).
    pub fn contact(&self) -> ContactLog {
        self.contact
    }

    /// The settled hold's start, s, once the body has settled.
    pub fn settled_s(&self) -> Option<f64> {
        self.settled_ns.map(|(t, _)| t as f64 * 1e-9)
    }

    /// Clearance of the body now, m, and what is nearest.
    pub fn clearance(&self) -> (f64, Target) {
        let pose = self.plant.state().pose;
        self.world.clearance(pose.position(), self.body_radius_m)
    }

    /// Distance from the robot's centre to the speaker, m, and the bearing
    /// of the speaker from the heading, rad (the truth).
    pub fn to_speaker(&self) -> (f64, f64) {
        let pose = self.plant.state().pose;
        let to = self.speaker - pose.position();
        (to.norm(), wrap_angle(to.angle() - pose.heading_rad))
    }

    /// Frames whose capture time is before `t_ns`: `ceil(t·f_s)`.
    fn frames_before(&self, t_ns: u64) -> u64 {
        let num = u128::from(t_ns) * u128::from(self.fs);
        num.div_ceil(1_000_000_000) as u64
    }

    /// The verdict at `t_ns` for the body at `pose` after a step whose
    /// attempted pose had `attempted` clearance (negative: contact).
    fn check_end(&mut self, t_ns: u64, pose: &Pose, attempted: (f64, Target)) -> Option<WorldEnd> {
        if self.end.is_some() {
            return self.end;
        }
        let (c, target) = attempted;
        if c < self.min_clearance.0 {
            self.min_clearance = attempted;
        }
        let to = self.speaker - pose.position();
        let distance_m = to.norm();
        self.min_distance_m = self.min_distance_m.min(distance_m);
        let contact = c < 0.0;
        if self.first_entry_ns.is_none() && self.criteria.entered(pose, self.speaker, self.r_s_m) {
            self.first_entry_ns = Some(t_ns);
        }
        if self.settled_ns.is_none() {
            let resting = !contact
                && self.plant.max_wheel_ground_speed_mps() < self.criteria.settle_speed_mps
                && self.criteria.in_band(pose, self.speaker, self.r_s_m);
            if resting {
                let since = *self.hold_since_ns.get_or_insert(t_ns);
                if t_ns - since >= self.hold_ns {
                    self.settled_ns = Some((since, t_ns));
                }
            } else {
                self.hold_since_ns = None;
            }
        }
        let outcome = if contact {
            Outcome::Collision
        } else if let Some((_, done)) = self.settled_ns {
            if t_ns - done < self.observe_ns {
                return None;
            }
            Outcome::Success
        } else if t_ns >= self.timeout_ns {
            Outcome::Timeout
        } else {
            return None;
        };
        let secs = |t: u64| t as f64 * 1e-9;
        self.end = Some(WorldEnd {
            outcome,
            time_s: secs(t_ns),
            min_clearance_m: self.min_clearance.0,
            collided_with: (outcome == Outcome::Collision).then_some(target),
            final_distance_m: distance_m,
            final_bearing_deg: wrap_angle(to.angle() - pose.heading_rad).to_degrees(),
            path_length_m: self.path_length_m,
            settled_s: self.settled_ns.map(|(t, _)| secs(t)),
            first_entry_s: self.first_entry_ns.map(secs),
            overshoot_m: (self.r_s_m - self.min_distance_m).max(0.0),
            min_distance_m: self.min_distance_m,
        });
        self.end
    }
}
