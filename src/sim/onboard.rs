//! The robot's computer in the simulator: the REAL localizer and the pilot,
//! fed only what the robot's sensors report.
//!
//! Purpose: the one boundary between the simulated world and the code under
//! test. Everything the pilot ever sees passes through [`Onboard::hear_i16`]
//! (or `_i32`: the quantized microphone samples with their capture time) and
//! [`Onboard::tick`] (a [`Measurements`]: the infrared sensors' reported
//! distances and the encoders' counts). Neither type can carry a pose, a
//! true distance or a true angle, and this module does not import the
//! world, the plant or the sound paths, so no shortcut can hand the pilot
//! ground truth.
//!
//! Algorithm: audio goes to [`Localizer`] as the daemon's capture thread
//! would push it; its newest estimate is kept with its timestamp. A tick
//! turns the newest estimate into a [`SoundInput`] whose age is measured on
//! the tick's time (as the daemon's control core does), maps the infrared
//! reports as a CAN sensor node would (no reading → missing, a report at or
//! beyond the maximum range → nothing seen, otherwise the reported
//! distance — folded-back readings of an object too close are reported as
//! the distance they fold to, since the sensor cannot know), converts the
//! encoder counts to wheel angles and steps the [`Pilot`].
//!
//! Invariants: no allocation after construction; the pilot's inputs are
//! functions of the measurements and the audio only.

use crate::clock::Time;
use crate::config::Config;
use crate::controller::{IrReading, MAX_IR_SENSORS, Output, SoundInput};
use crate::localize::{Estimate, LocalizeError, Localizer, LocalizerConfig};
use crate::pilot::{Pilot, PilotError, PilotInputs};

/// What the robot's sensors reported at one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Each infrared sensor's reported distance, m; `None`: no reading.
    pub ir_m: [Option<f64>; MAX_IR_SENSORS],
    /// Encoder counts `[left, right]`; `None`: the read was lost.
    pub encoder_counts: [Option<i64>; 2],
}

/// Why the onboard computer could not be built.
#[derive(Debug, thiserror::Error)]
pub enum OnboardError {
    /// The pilot's configuration.
    #[error(transparent)]
    Pilot(#[from] PilotError),
    /// The localizer's configuration.
    #[error(transparent)]
    Localizer(#[from] LocalizeError),
}

/// The robot's computer. See the module documentation.
#[derive(Debug)]
pub struct Onboard {
    localizer: Localizer,
    pilot: Pilot,
    estimate: Option<Estimate>,
    estimates: u64,
    valid_estimates: u64,
    rad_per_count: f64,
    ir_max_range_m: f64,
    n_ir: usize,
}

impl Onboard {
    /// The localizer (for `rate_hz` audio, with `localizer`'s settings) and
    /// the armed pilot of `cfg`; encoders of `counts_per_wheel_rev`.
    pub fn new(
        cfg: &Config,
        localizer: &LocalizerConfig,
        rate_hz: u32,
        counts_per_wheel_rev: f64,
    ) -> Result<Onboard, OnboardError> {
        let mut pilot = Pilot::new(cfg)?;
        pilot.arm();
        Ok(Onboard {
            localizer: Localizer::new(localizer, rate_hz)?,
            pilot,
            estimate: None,
            estimates: 0,
            valid_estimates: 0,
            rad_per_count: std::f64::consts::TAU / counts_per_wheel_rev,
            ir_max_range_m: cfg.robot.ir_max_range_m,
            n_ir: cfg.robot.ir_sensors.len().min(MAX_IR_SENSORS),
        })
    }

    /// Feeds captured S16 samples (interleaved, channel 0 = LEFT) whose
    /// first frame was captured at `t_first`.
    pub fn hear_i16(&mut self, interleaved: &[i16], t_first: Time) {
        let (est, n, v) = (
            &mut self.estimate,
            &mut self.estimates,
            &mut self.valid_estimates,
        );
        self.localizer.push_i16(interleaved, t_first, |e| {
            *est = Some(*e);
            *n += 1;
            *v += u64::from(e.valid);
        });
    }

    /// As [`Self::hear_i16`] for S32 samples.
    pub fn hear_i32(&mut self, interleaved: &[i32], t_first: Time) {
        let (est, n, v) = (
            &mut self.estimate,
            &mut self.estimates,
            &mut self.valid_estimates,
        );
        self.localizer.push_i32(interleaved, t_first, |e| {
            *est = Some(*e);
            *n += 1;
            *v += u64::from(e.valid);
        });
    }

    /// The sound input the pilot gets at `now`.
    pub fn sound_input(&self, now: Time) -> SoundInput {
        match &self.estimate {
            Some(e) => SoundInput {
                bearing_rad: e.bearing_rad,
                distance_m: e.distance_m,
                valid: e.valid,
                age_s: now.secs_since(e.t).max(0.0),
            },
            None => SoundInput::none(),
        }
    }

    /// The pilot's inputs for the measurements `m` at `now`.
    pub fn inputs(&self, now: Time, m: &Measurements) -> PilotInputs {
        let mut inputs = PilotInputs {
            sound: self.sound_input(now),
            ..PilotInputs::default()
        };
        for (slot, r) in inputs.ir.iter_mut().zip(&m.ir_m).take(self.n_ir) {
            *slot = match *r {
                None => IrReading::missing(),
                Some(d) if d >= self.ir_max_range_m => IrReading::clear(),
                Some(d) => IrReading::at(d),
            };
        }
        inputs.wheel_angles_rad = match m.encoder_counts {
            [Some(l), Some(r)] => {
                Some([l as f64 * self.rad_per_count, r as f64 * self.rad_per_count])
            }
            _ => None,
        };
        inputs
    }

    /// One control tick: the pilot's step on the measurements `m` at `now`.
    pub fn tick(&mut self, now: Time, m: &Measurements, dt_s: f64) -> Output {
        let inputs = self.inputs(now, m);
        self.pilot.step(&inputs, dt_s)
    }

    /// The newest estimate.
    pub fn estimate(&self) -> Option<&Estimate> {
        self.estimate.as_ref()
    }

    /// Estimates so far, and how many were valid.
    pub fn estimate_counts(&self) -> (u64, u64) {
        (self.estimates, self.valid_estimates)
    }

    /// The pilot.
    pub fn pilot(&self) -> &Pilot {
        &self.pilot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn onboard() -> Onboard {
        Onboard::new(
            &Config::default(),
            &LocalizerConfig::default(),
            48_000,
            86_000.0,
        )
        .unwrap()
    }

    #[test]
    fn infrared_reports_map_like_a_sensor_node() {
        let o = onboard();
        let mut m = Measurements::default();
        m.ir_m[0] = None;
        m.ir_m[1] = Some(0.8);
        m.ir_m[2] = Some(0.31);
        m.ir_m[3] = Some(0.05);
        m.ir_m[4] = Some(0.2); // past the four configured sensors: ignored
        let i = o.inputs(Time::ZERO, &m);
        assert_eq!(i.ir[0], IrReading::missing());
        assert_eq!(i.ir[1], IrReading::clear());
        assert_eq!(i.ir[2], IrReading::at(0.31));
        assert_eq!(i.ir[3], IrReading::at(0.05));
        assert_eq!(i.ir[4], IrReading::clear());
    }

    #[test]
    fn encoder_counts_become_wheel_angles_and_a_lost_read_none() {
        let o = onboard();
        let mut m = Measurements {
            encoder_counts: [Some(86_000), Some(-43_000)],
            ..Measurements::default()
        };
        let a = o.inputs(Time::ZERO, &m).wheel_angles_rad.unwrap();
        assert!((a[0] - std::f64::consts::TAU).abs() < 1e-12);
        assert!((a[1] + std::f64::consts::PI).abs() < 1e-12);
        m.encoder_counts[1] = None;
        assert_eq!(o.inputs(Time::ZERO, &m).wheel_angles_rad, None);
    }

    #[test]
    fn no_estimate_is_no_sound_and_estimates_age_on_the_tick_clock() {
        let mut o = onboard();
        assert_eq!(o.sound_input(Time::ZERO), SoundInput::none());
        // Silence: estimates arrive (invalid: silent) after one frame.
        o.hear_i16(&vec![0i16; 2 * 2048], Time::from_nanos(1_000_000_000));
        let e = *o.estimate().unwrap();
        assert!(!e.valid);
        let s = o.sound_input(e.t + std::time::Duration::from_millis(30));
        assert!(!s.valid && (s.age_s - 0.03).abs() < 1e-9);
        assert_eq!(o.estimate_counts().1, 0);
    }
}
