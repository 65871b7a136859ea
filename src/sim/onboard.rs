//! The robot's computer in the simulator: the REAL localizer and the
//! daemon's REAL control core ([`ControlCore`]: state machine, staleness
//! checks, limits, pilot and safety governor), fed only what the robot's
//! sensors report, in the types the daemon's CAN and audio threads produce.
//!
//! Purpose: the one boundary between the simulated world and the code under
//! test, and the proof that the simulator measures what the daemon runs.
//! Everything the robot ever sees passes through [`Onboard::hear_i16`] (or
//! `_i32`: the quantized microphone samples with their capture time) and
//! [`Onboard::tick`] (a [`Measurements`]: the infrared node's reports with
//! the time they were read, and the encoders' counts). Neither type can
//! carry a pose, a true distance or a true angle, and this module does not
//! import the world, the plant or the sound paths, so no shortcut can hand
//! the robot ground truth.
//!
//! Algorithm: audio goes to [`Localizer`] as the daemon's capture thread
//! would push it; its newest estimate is kept with its timestamp (the
//! daemon's `latest::Writer<Estimate>`). A tick writes the measurements into
//! a [`SensorSnapshot`] as the CAN receive thread's `SensorHub` would — the
//! infrared reports as the node encodes them ([`node_report`]: a dropout is
//! `Fault`, nothing within range `NoTarget`, otherwise the distance in whole
//! millimetres, folded-back readings included since the sensor cannot know),
//! stamped with the time they were read; the encoder counts as wheel angles
//! and speeds stamped now (a lost read keeps the previous, ageing sample);
//! the drivers' heartbeats as an ideal driver's — and runs one
//! [`ControlCore::tick`], the daemon's control tick. The core is built with
//! `autostart`, so it arms at the first tick whose feedback is complete
//! (t = 0 in lockstep), exactly as `phonotaxis run --autostart` does.
//!
//! Invariants: no allocation after construction; the core's inputs are
//! functions of the measurements and the audio only.

use crate::clock::Time;
use crate::config::Config;
use crate::controller::MAX_IR_SENSORS;
use crate::daemon::logic::control::{ControlCore, ControlStatus, CoreConfig, TickIn};
use crate::daemon::logic::sensors::{SensorSnapshot, Stamped};
use crate::daemon::logic::state::Faults;
use crate::localize::{Estimate, LocalizeError, Localizer, LocalizerConfig};
use crate::pilot::{Pilot, PilotError};
use crate::protocol::can::{
    CanProfile, DriverState, DriverStatus, EncoderFeedback, ProtocolError, WireIrReading, WireMode,
};
use crate::sim::sensors::{IrStatus, SimIrReading};

/// What the robot's sensors reported at one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Each infrared sensor's report as the node sends it, with the time it
    /// was read; `None`: never read.
    pub ir: [Option<Stamped<WireIrReading>>; MAX_IR_SENSORS],
    /// Encoder counts `[left, right]`; `None`: the read was lost.
    pub encoder_counts: [Option<i64>; 2],
}

/// The infrared node's report of one simulated reading: the one mapping
/// shared by the lockstep loop and `sim-node`'s CAN frames.
pub(crate) fn node_report(r: &SimIrReading) -> WireIrReading {
    match (r.status, r.distance_m) {
        (IrStatus::Dropout, _) | (_, None) => WireIrReading::Fault,
        (IrStatus::OutOfRange, _) => WireIrReading::NoTarget,
        // InRange, or TooClose folded back: what the sensor says.
        (_, Some(d)) => WireIrReading::Distance {
            mm: (d * 1000.0).round().clamp(0.0, 4000.0) as u16,
        },
    }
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
    /// The CAN profile (the core encodes real setpoint frames).
    #[error(transparent)]
    Can(#[from] ProtocolError),
}

/// The robot's computer. See the module documentation.
#[derive(Debug)]
pub struct Onboard {
    localizer: Localizer,
    core: ControlCore,
    snapshot: SensorSnapshot,
    last_encoder: [Option<(f64, Time)>; 2],
    status: ControlStatus,
    estimate: Option<Estimate>,
    estimates: u64,
    valid_estimates: u64,
    rad_per_count: f64,
    n_ir: usize,
}

impl Onboard {
    /// The localizer (for `rate_hz` audio, with `localizer`'s settings) and
    /// the control core of `cfg` (autostart); encoders of
    /// `counts_per_wheel_rev`.
    pub fn new(
        cfg: &Config,
        localizer: &LocalizerConfig,
        rate_hz: u32,
        counts_per_wheel_rev: f64,
    ) -> Result<Onboard, OnboardError> {
        let core = ControlCore::new(
            CoreConfig::from_config(cfg)?,
            CanProfile::from_config(&cfg.can)?,
            true,
        );
        Ok(Onboard {
            localizer: Localizer::new(localizer, rate_hz)?,
            core,
            snapshot: SensorSnapshot::default(),
            last_encoder: [None; 2],
            status: ControlStatus::default(),
            estimate: None,
            estimates: 0,
            valid_estimates: 0,
            rad_per_count: std::f64::consts::TAU / counts_per_wheel_rev,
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
    pub(crate) fn hear_i32(&mut self, interleaved: &[i32], t_first: Time) {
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

    /// Writes the measurements `m` taken at `now` into the sensor snapshot
    /// as the daemon's CAN receive thread would, and returns it.
    pub(crate) fn sense(&mut self, now: Time, m: &Measurements) -> &SensorSnapshot {
        let s = &mut self.snapshot;
        for (slot, r) in s.ir.iter_mut().zip(&m.ir).take(self.n_ir) {
            if r.is_some() {
                *slot = *r;
            }
        }
        for side in 0..2 {
            let Some(c) = m.encoder_counts[side] else {
                continue;
            };
            let pos = c as f64 * self.rad_per_count;
            let velocity_radps = match self.last_encoder[side] {
                Some((p0, t0)) if now > t0 => (pos - p0) / now.secs_since(t0),
                _ => 0.0,
            };
            self.last_encoder[side] = Some((pos, now));
            s.encoders[side] = Some(Stamped {
                value: EncoderFeedback {
                    position_rad: pos,
                    velocity_radps,
                    counts: None,
                    counter: None,
                },
                t: now,
            });
            // An ideal driver: ready, following what it was last sent.
            let state = if self.status.mode_sent == WireMode::Velocity {
                DriverState::Running
            } else {
                DriverState::Disarmed
            };
            s.drivers[side] = Some(Stamped {
                value: DriverStatus::state_only(state, 0),
                t: now,
            });
        }
        &self.snapshot
    }

    /// One control tick at `now`: the daemon's control tick on the
    /// measurements `m` and the newest estimate. Returns its status (the
    /// setpoints sent are `desired_radps`).
    pub fn tick(&mut self, now: Time, m: &Measurements) -> &ControlStatus {
        self.sense(now, m);
        let out = self.core.tick(TickIn {
            now,
            sensors: &self.snapshot,
            estimate: self.estimate.as_ref(),
            command: None,
            tx_failed: false,
            extra_faults: Faults::NONE,
        });
        self.status = out.status;
        &self.status
    }

    /// The status of the last tick.
    pub(crate) fn status(&self) -> &ControlStatus {
        &self.status
    }

    /// The newest estimate.
    pub(crate) fn estimate(&self) -> Option<&Estimate> {
        self.estimate.as_ref()
    }

    /// Estimates so far, and how many were valid.
    pub(crate) fn estimate_counts(&self) -> (u64, u64) {
        (self.estimates, self.valid_estimates)
    }

    /// The pilot inside the core.
    pub(crate) fn pilot(&self) -> &Pilot {
        self.core.pilot()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::logic::state::RunState;
    use crate::localize::Estimate;
    use std::time::Duration;

    fn onboard(cfg: &Config) -> Onboard {
        Onboard::new(cfg, &LocalizerConfig::default(), 48_000, 86_000.0).unwrap()
    }

    fn sim_ir(status: IrStatus, d: Option<f64>) -> SimIrReading {
        SimIrReading {
            distance_m: d,
            true_distance_m: d,
            status,
        }
    }

    #[test]
    fn infrared_reports_map_like_the_sensor_node() {
        assert_eq!(
            node_report(&sim_ir(IrStatus::Dropout, Some(0.3))),
            WireIrReading::Fault
        );
        assert_eq!(
            node_report(&sim_ir(IrStatus::OutOfRange, Some(0.8))),
            WireIrReading::NoTarget
        );
        assert_eq!(
            node_report(&sim_ir(IrStatus::InRange, Some(0.3114))),
            WireIrReading::Distance { mm: 311 }
        );
        assert_eq!(
            node_report(&sim_ir(IrStatus::TooClose, Some(0.12))),
            WireIrReading::Distance { mm: 120 }
        );
    }

    #[test]
    fn encoder_counts_become_wheel_angles_and_a_lost_read_keeps_the_old_sample() {
        let mut o = onboard(&Config::default());
        let mut m = Measurements {
            encoder_counts: [Some(86_000), Some(-43_000)],
            ..Measurements::default()
        };
        let s = *o.sense(Time::ZERO, &m);
        let l = s.encoders[0].unwrap();
        assert!((l.value.position_rad - std::f64::consts::TAU).abs() < 1e-12);
        assert!((s.encoders[1].unwrap().value.position_rad + std::f64::consts::PI).abs() < 1e-12);
        m.encoder_counts[1] = None;
        let later = Time::ZERO + Duration::from_millis(5);
        let s = *o.sense(later, &m);
        assert_eq!(s.encoders[0].unwrap().t, later);
        assert_eq!(s.encoders[1].unwrap().t, Time::ZERO, "ages, as on the bus");
    }

    fn clear_ir(t: Time) -> [Option<Stamped<WireIrReading>>; MAX_IR_SENSORS] {
        [Some(Stamped {
            value: WireIrReading::NoTarget,
            t,
        }); MAX_IR_SENSORS]
    }

    #[test]
    fn lockstep_arms_at_t0_like_autostart_and_faults_on_stale_infrared() {
        let mut o = onboard(&Config::default());
        let m = Measurements {
            ir: clear_ir(Time::ZERO),
            encoder_counts: [Some(0), Some(0)],
        };
        assert_eq!(o.tick(Time::ZERO, &m).state, RunState::Running);
        // The infrared node falls silent: the daemon's staleness fault.
        let mut t = Time::ZERO;
        for _ in 0..60 {
            t = t + Duration::from_millis(5);
            o.tick(t, &m);
        }
        let st = o.status();
        assert_eq!(st.state, RunState::Fault, "{:?}", st.active);
        assert_eq!(st.desired_radps, [0.0, 0.0]);
    }

    #[test]
    fn a_lockstep_tick_and_a_daemon_tick_give_the_same_setpoints() {
        // The daemon's control thread ticks the core on the snapshot its CAN
        // receive thread built; the lockstep onboard builds the snapshot from
        // the simulated sensors. Same inputs, same core: same setpoints.
        let mut cfg = Config::shipped();
        cfg.pilot.scan.look_s = 0.0; // drive off at once
        let mut sim = onboard(&cfg);
        let mut daemon = ControlCore::new(
            CoreConfig::from_config(&cfg).unwrap(),
            CanProfile::from_config(&cfg.can).unwrap(),
            true,
        );
        let mut t = Time::ZERO;
        let mut moved = false;
        let mut limited = false;
        for k in 0..400u32 {
            // An obstacle closing in on the front-left sensor.
            let mut ir = clear_ir(t);
            let d_mm = 700u32.saturating_sub(2 * k).max(60) as u16;
            ir[1] = Some(Stamped {
                value: WireIrReading::Distance { mm: d_mm },
                t,
            });
            let counts = i64::from(k) * 40;
            let m = Measurements {
                ir,
                encoder_counts: [Some(counts), Some(counts + i64::from(k))],
            };
            let e = Estimate {
                t,
                itd_s: 0.0,
                bearing_rad: 0.2,
                level_db: -40.0,
                distance_m: Some(2.0),
                confidence: 0.9,
                coherence: 0.9,
                direct_fraction: 1.0,
                valid: true,
                invalid_reason: None,
            };
            sim.estimate = Some(e);
            let snap = *sim.sense(t, &m);
            let b = daemon
                .tick(TickIn {
                    now: t,
                    sensors: &snap,
                    estimate: Some(&e),
                    command: None,
                    tx_failed: false,
                    extra_faults: Faults::NONE,
                })
                .status;
            let a = *sim.tick(t, &m);
            assert_eq!(a.desired_radps, b.desired_radps, "tick {k}");
            assert_eq!(a.state, b.state);
            assert_eq!(a.safety, b.safety);
            moved |= a.desired_radps[0] != 0.0;
            limited |= a.safety.limited;
            t = t + Duration::from_millis(5);
        }
        assert!(
            moved && limited,
            "the run exercised motion and the governor"
        );
    }
}
