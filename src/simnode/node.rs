//! The simulated robot behind the daemon's real interfaces: the motor
//! drivers and the infrared node on CAN frames, the microphones as an
//! interleaved f32 stream, around the simulator's world ([`Hardware`]).
//!
//! Purpose: the one piece that both `run --sim` (in-process: a memory bus
//! and an audio link) and `sim-node` (vcan and an ALSA playback device)
//! step in real time. It only speaks the wire protocol: the daemon learns
//! nothing it could not learn from a real robot.
//!
//! Algorithm, per plant step (1 ms), given the clock time `now`:
//! 1. setpoint frames that arrived since the last step go through the
//!    drives of the configured profile ([`DriveEmulator`]: the `phonotaxis`
//!    drivers' rules of docs/can-protocol.md, or emulated ODrive axes);
//!    each drive ticks its watchdog;
//! 2. infrared frames when the world's sensors are due (`[can]
//!    ir_rate_hz`), unless muted; encoder frames at `encoder_rate_hz` and
//!    driver status at `status_rate_hz`, from the plant's wheels;
//! 3. the world steps on the drivers' wheel commands and renders the
//!    step's audio (silence while the audio is muted: the stream goes on,
//!    as a microphone that hears nothing would). Contact is the world's
//!    ([`Hardware`]): a body pushed against a wall, an obstacle or the
//!    speaker stops there, before and after the verdict, whatever the
//!    drivers command; it can still turn or back away.
//!
//! Invariants: the wheels turn only on what a driver in `running` commands;
//! frames out are built by the project's device codec (so the DBC decodes
//! them); a step does not allocate.

use super::emulator::{self, DriveEmulator};
use crate::clock::Time;
use crate::config::Config;
use crate::protocol::can::{
    DeviceCodec, DriverState, Frame, ProtocolError, WheelSide, WireIrReading,
};
use crate::sim::{ContactLog, Hardware, LoopParams, SimError, WorldEnd, scenario::Scenario};

/// Why the node could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The scenario, the plant or a sensor.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The CAN configuration.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
}

/// Faults injected on command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    /// No infrared frames.
    pub mute_ir: bool,
    /// Silence on both microphones.
    pub mute_audio: bool,
    /// No encoder or status frames (the drivers fell off the bus).
    pub mute_drivers: bool,
}

/// What the node shows about itself (the truth, for progress lines).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeStatus {
    /// Simulated time since the start, s.
    pub t_s: f64,
    /// Pose `[x_m, y_m, heading_rad]`.
    pub pose: [f64; 3],
    /// Distance to the speaker, m.
    pub distance_m: f64,
    /// Bearing of the speaker from the heading, rad.
    pub bearing_rad: f64,
    /// Clearance of the body, m.
    pub clearance_m: f64,
    /// The drivers' states `[left, right]`.
    pub drivers: [DriverState; 2],
    /// The drivers' commands `[left, right]`, rad/s.
    pub command_radps: [f64; 2],
    /// Frames that failed to decode (garbage on the bus).
    pub rejected_frames: u64,
    /// Frames sent.
    pub sent_frames: u64,
    /// The world's verdict, once there is one.
    pub end: Option<WorldEnd>,
    /// The body's contacts (also those after the verdict).
    pub contact: ContactLog,
}

/// The simulated robot. See the module documentation.
#[derive(Debug)]
pub struct HardwareNode {
    hw: Hardware,
    dev: DeviceCodec,
    drives: Box<dyn DriveEmulator>,
    encoder_period_ns: u64,
    status_period_ns: u64,
    next_encoder_ns: u64,
    next_status_ns: u64,
    ir_frames: u8,
    counter: u8,
    rad_per_count: f64,
    injected: Injected,
    rejected: u64,
    sent: u64,
    silence: Vec<f32>,
}

fn period_ns(rate_hz: f64) -> u64 {
    ((1e9 / rate_hz).round() as u64).max(1)
}

impl HardwareNode {
    /// The robot of `cfg` in `scenario`; `lp.ir_rate_hz` is taken from
    /// `[can] ir_rate_hz`.
    pub fn new(cfg: &Config, scenario: &Scenario, lp: &LoopParams) -> Result<Self, NodeError> {
        let c = &cfg.can;
        let lp = LoopParams {
            ir_rate_hz: c.ir_rate_hz,
            ..*lp
        };
        let hw = Hardware::new(cfg, scenario, &lp)?;
        let dev = DeviceCodec::from_config(c)?;
        let rad_per_count = std::f64::consts::TAU / hw.encoder_params().counts_per_wheel_rev();
        Ok(HardwareNode {
            hw,
            dev,
            drives: emulator::for_config(c),
            encoder_period_ns: period_ns(c.encoder_rate_hz),
            status_period_ns: period_ns(c.status_rate_hz),
            next_encoder_ns: 0,
            next_status_ns: 0,
            ir_frames: c.ir_frames(),
            counter: 0,
            rad_per_count,
            injected: Injected::default(),
            rejected: 0,
            sent: 0,
            silence: vec![0.0; 2 * crate::sim::mics::MAX_BLOCK_FRAMES],
        })
    }

    /// The world (for calibration and plots).
    pub(crate) fn hardware(&self) -> &Hardware {
        &self.hw
    }

    /// The plant's step, ns: call [`Self::step`] this often.
    pub(crate) fn step_ns(&self) -> u64 {
        self.hw.step_ns()
    }

    /// Sets the injected faults.
    pub fn inject(&mut self, injected: Injected) {
        self.injected = injected;
    }

    /// The injected faults.
    pub(crate) fn injected(&self) -> Injected {
        self.injected
    }

    /// A frame from the daemon, received at `now`. Frames that are not
    /// setpoints for us are ignored; malformed ones are counted (and
    /// flagged by the drivers).
    pub fn on_frame(&mut self, frame: &Frame, now: Time) {
        let decoded = self.dev.decode_command(frame);
        if decoded.is_err() {
            self.rejected += 1;
        }
        self.drives.on_command(decoded, now);
        self.drives.on_frame(frame, now);
    }

    /// One plant step at clock time `now`: frames out through `send`, the
    /// step's audio through `audio(interleaved, frames)`. `Some` once the
    /// world has a verdict.
    pub fn step(
        &mut self,
        now: Time,
        mut send: impl FnMut(&Frame),
        mut audio: impl FnMut(&[f32], usize),
    ) -> Option<WorldEnd> {
        let t_ns = self.hw.now().as_nanos();
        self.drives.tick(now);
        let mut sent = 0u64;
        let mut out = |f: &Frame| {
            sent += 1;
            send(f);
        };
        if self.injected.mute_drivers {
            self.drives.emit(&mut |_| {});
        } else {
            self.drives.emit(&mut out);
        }
        if self.hw.sense_ir() && !self.injected.mute_ir {
            self.counter = self.counter.wrapping_add(1);
            self.send_ir(&mut out);
        }
        let wheels = self.hw.plant().state();
        if t_ns >= self.next_encoder_ns {
            self.next_encoder_ns += self.encoder_period_ns;
            let counts = self.hw.read_encoders();
            if !self.injected.mute_drivers {
                for (i, side) in WheelSide::BOTH.into_iter().enumerate() {
                    let Some(c) = counts[i] else { continue };
                    let pos = c as f64 * self.rad_per_count;
                    let vel = wheels.wheel_speed_radps[i];
                    if let Ok(f) = self.drives.encoder_frame(&self.dev, side, pos, vel) {
                        out(&f);
                    }
                }
            }
        }
        if t_ns >= self.next_status_ns {
            self.next_status_ns += self.status_period_ns;
            if !self.injected.mute_drivers {
                for side in WheelSide::BOTH {
                    if let Ok(f) = self.drives.status_frame(&self.dev, side) {
                        out(&f);
                    }
                }
            }
        }
        self.sent += sent;
        let cmd = self.drives.command_radps();
        let mute = self.injected.mute_audio;
        let silence = &self.silence;
        self.hw.advance(cmd, |block, frames| {
            if mute {
                audio(&silence[..2 * frames], frames);
            } else {
                audio(block, frames);
            }
        })
    }

    fn send_ir(&mut self, out: &mut impl FnMut(&Frame)) {
        let readings = self.hw.ir_readings();
        for k in 0..self.ir_frames {
            let mut four = [WireIrReading::NoTarget; 4];
            for (j, slot) in four.iter_mut().enumerate() {
                let Some(r) = readings.get(usize::from(k) * 4 + j) else {
                    break;
                };
                *slot = crate::sim::onboard::node_report(r);
            }
            if let Ok(f) = self.dev.encode_ir(k, &four, self.counter) {
                out(&f);
            }
        }
    }

    /// The node's state (the truth).
    pub fn status(&self) -> NodeStatus {
        let st = self.hw.plant().state();
        let (distance_m, bearing_rad) = self.hw.to_speaker();
        NodeStatus {
            t_s: self.hw.now().as_secs_f64(),
            pose: [st.pose.x_m, st.pose.y_m, st.pose.heading_rad],
            distance_m,
            bearing_rad,
            clearance_m: self.hw.clearance().0,
            drivers: self.drives.states(),
            command_radps: self.drives.command_radps(),
            rejected_frames: self.rejected,
            sent_frames: self.sent,
            end: self.hw.end(),
            contact: self.hw.contact(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::can::{CanProfile, Inbound, WireMode};
    use crate::sim::scenario::Scenario;

    fn node(name: &str) -> (HardwareNode, CanProfile) {
        let cfg = Config::default();
        let sc = Scenario::builtin(name).unwrap();
        let n = HardwareNode::new(&cfg, &sc, &LoopParams::default()).unwrap();
        (n, CanProfile::from_config(&cfg.can).unwrap())
    }

    fn ms(k: u64) -> Time {
        Time::from_nanos(k * 1_000_000)
    }

    /// Steps `k` ms, collecting what the daemon would receive.
    fn run(n: &mut HardwareNode, from: u64, k: u64) -> (Vec<Frame>, usize) {
        let mut frames = Vec::new();
        let mut samples = 0;
        for i in from..from + k {
            n.step(ms(i), |f| frames.push(*f), |b, _| samples += b.len());
        }
        (frames, samples)
    }

    #[test]
    fn it_speaks_the_profile_at_the_configured_rates_and_streams_audio() {
        let (mut n, profile) = node("empty-room");
        let (frames, samples) = run(&mut n, 0, 1000);
        let c = Config::default().can;
        let (mut ir, mut enc, mut st) = (0, 0, 0);
        for f in &frames {
            match profile.decode_inbound(f) {
                Ok(Some(Inbound::Ir(_))) => ir += 1,
                Ok(Some(Inbound::Encoder { .. })) => enc += 1,
                Ok(Some(Inbound::Status { .. })) => st += 1,
                other => panic!("unexpected {other:?}"),
            }
        }
        let near = |got: usize, want: f64| (got as f64 - want).abs() <= 2.0;
        assert!(near(ir, c.ir_rate_hz * f64::from(c.ir_frames())), "{ir}");
        assert!(near(enc, 2.0 * c.encoder_rate_hz), "{enc}");
        assert!(near(st, 2.0 * c.status_rate_hz), "{st}");
        // One second of stereo audio at the configured rate.
        assert_eq!(samples, 2 * Config::default().audio.rate_hz as usize);
    }

    #[test]
    fn wheels_turn_only_after_the_arming_edge_and_stop_on_silence() {
        let (mut n, _) = node("empty-room");
        let cfg = Config::default();
        let mut prof = CanProfile::from_config(&cfg.can).unwrap();
        let mut sp = |mode, l, r| prof.encode_setpoint(l, r, mode).unwrap().as_slice()[0];
        // Velocity without the disarmed edge first: nothing moves.
        n.on_frame(&sp(WireMode::Velocity, 2.0, 2.0), ms(0));
        run(&mut n, 0, 20);
        assert_eq!(n.status().command_radps, [0.0, 0.0]);
        n.on_frame(&sp(WireMode::Disarmed, 0.0, 0.0), ms(20));
        n.on_frame(&sp(WireMode::Velocity, 2.0, -2.0), ms(21));
        run(&mut n, 21, 20);
        assert_eq!(n.status().command_radps, [2.0, -2.0]);
        assert!(n.hardware().plant().state().wheel_speed_radps[0] > 0.1);
        // No more setpoints: the drivers' watchdog stops the wheels.
        run(&mut n, 41, 500);
        assert_eq!(n.status().command_radps, [0.0, 0.0]);
        assert_eq!(n.status().drivers, [DriverState::Fault; 2]);
    }

    #[test]
    fn muting_stops_exactly_what_was_muted_and_garbage_is_counted() {
        let (mut n, profile) = node("empty-room");
        n.inject(Injected {
            mute_ir: true,
            mute_audio: true,
            mute_drivers: false,
        });
        let mut frames = Vec::new();
        let mut loud = 0usize;
        for i in 0..300 {
            n.step(
                ms(i),
                |f| frames.push(*f),
                |b, _| loud += b.iter().filter(|x| **x != 0.0).count(),
            );
        }
        assert_eq!(loud, 0);
        assert!(
            frames
                .iter()
                .all(|f| !matches!(profile.decode_inbound(f), Ok(Some(Inbound::Ir(_)))))
        );
        assert!(!frames.is_empty());
        let garbage = Frame::standard(Config::default().can.setpoint_id, &[1, 2]).unwrap();
        n.on_frame(&garbage, ms(300));
        assert_eq!(n.status().rejected_frames, 1);
        assert_eq!(n.status().command_radps, [0.0, 0.0]);
    }

    #[test]
    fn body_driven_at_the_speaker_stops_at_contact_in_the_node() {
        let cfg = Config::default();
        let mut sc = Scenario::builtin("empty-room").unwrap();
        sc.speaker.position_m = [1.0, 2.0];
        sc.speaker.body_radius_m = 0.1;
        sc.robot.position_m = [2.2, 2.0];
        sc.robot.heading_deg = 180.0;
        let mut n = HardwareNode::new(&cfg, &sc, &LoopParams::default()).unwrap();
        let mut prof = CanProfile::from_config(&cfg.can).unwrap();
        let mut sp = |mode, w| prof.encode_setpoint(w, w, mode).unwrap().as_slice()[0];
        n.on_frame(&sp(WireMode::Disarmed, 0.0), ms(0));
        // 10 rad/s = 0.3 m/s at the speaker for 5 s: 1.5 m, through the
        // speaker's body, were contact not physical.
        let mut worst = f64::INFINITY;
        let mut first_report = None;
        for k in 1..5000 {
            if k % 10 == 0 {
                n.on_frame(&sp(WireMode::Velocity, 10.0), ms(k));
            }
            if n.step(ms(k), |_| {}, |_, _| {}).is_some() && first_report.is_none() {
                first_report = Some(n.status());
            }
            worst = worst.min(n.status().clearance_m);
        }
        let at_verdict = first_report.expect("a verdict");
        let end = at_verdict.end.unwrap();
        assert_eq!(end.outcome, crate::sim::Outcome::Collision);
        assert_eq!(end.collided_with, Some(crate::sim::Target::Speaker));
        assert_eq!(at_verdict.contact.now, Some(crate::sim::Target::Speaker));
        // The drivers still push (nothing zeroes them), yet the body never
        // overlapped and is still at the speaker.
        let st = n.status();
        assert_eq!(st.command_radps, [10.0, 10.0]);
        assert!(worst >= 0.0, "overlap {worst}");
        assert!(st.clearance_m < 1e-3, "{}", st.clearance_m);
        assert!(st.contact.now.is_some() && st.contact.events >= 1);
        assert!((st.pose[0] - (1.0 + 0.1 + cfg.robot.body_radius_m)).abs() < 2e-3);
    }
}
