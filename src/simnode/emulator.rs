//! The wheel drivers of the simulated robot, one implementation per CAN
//! profile behind one trait, so the node ([`super::node::HardwareNode`])
//! steps whichever drives `[can] profile` names and a new profile (CANopen
//! CiA 402) adds an implementation, not a branch in the node.
//!
//! Purpose: [`DriveEmulator`] is everything the node needs from a pair of
//! drives: take the host's decoded commands, run their watchdogs, say what
//! the wheels are commanded to, and build their feedback frames (encoder
//! and status/heartbeat), each stream with its own alive counter where the
//! profile has one.
//!
//! Implementations: [`PhonotaxisDrives`] (two [`DriverModel`]s, the rules
//! of docs/can-protocol.md), [`super::odrive::OdriveDrives`] (two
//! emulated ODrive CAN Simple axes) and [`super::cia402::Cia402Drives`]
//! (two CANopen CiA 402 drives, which take raw frames through
//! [`DriveEmulator::on_frame`] and send their own through
//! [`DriveEmulator::emit`]).
//!
//! Invariants: pure (caller-given time), no allocation per call; a wheel
//! command is zero unless the emulated drive is in its driving state.

use super::driver::DriverModel;
use super::odrive::OdriveDrives;
use crate::clock::Time;
use crate::protocol::can::{
    CanConfig, DecodeError, DeviceCodec, DriverCommand, DriverState, DriverStatus, EncodeError,
    Frame, ProfileKind, WheelSide,
};
use std::time::Duration;

/// A pair of emulated wheel drives. See the module documentation.
pub trait DriveEmulator: std::fmt::Debug + Send {
    /// A frame from the host at `now`, decoded by the device codec
    /// (`Ok(None)`: not for the drives; `Err`: malformed on their ids).
    fn on_command(&mut self, cmd: Result<Option<DriverCommand>, DecodeError>, now: Time);
    /// Every frame from the host at `now`, raw, for drives that decode
    /// their own protocol (CANopen: NMT, SDO, PDO, SYNC). Default: nothing.
    fn on_frame(&mut self, _f: &Frame, _now: Time) {}
    /// Frames the drives send on their own (SDO answers, boot-up,
    /// heartbeats, synchronous PDOs, EMCY) since the last call. Default:
    /// none.
    fn emit(&mut self, _out: &mut dyn FnMut(&Frame)) {}
    /// Watchdogs, once per plant step.
    fn tick(&mut self, now: Time);
    /// The wheel velocities the drives' own loops track, `[left, right]`,
    /// rad/s in the wheel frame.
    fn command_radps(&self) -> [f64; 2];
    /// The drives' states in the common vocabulary.
    fn states(&self) -> [DriverState; 2];
    /// The encoder feedback frame of `side` (wheel angle and velocity).
    fn encoder_frame(
        &mut self,
        dev: &DeviceCodec,
        side: WheelSide,
        position_rad: f64,
        velocity_radps: f64,
    ) -> Result<Frame, EncodeError>;
    /// The status (heartbeat) frame of `side`.
    fn status_frame(&mut self, dev: &DeviceCodec, side: WheelSide) -> Result<Frame, EncodeError>;
}

/// The drives of `c`'s profile, powered up (disarmed / idle).
pub(crate) fn for_config(c: &CanConfig) -> Box<dyn DriveEmulator> {
    let timeout = Duration::from_secs_f64(c.setpoint_timeout_s);
    match c.profile {
        ProfileKind::Phonotaxis => Box::new(PhonotaxisDrives::new(timeout)),
        ProfileKind::Odrive => Box::new(OdriveDrives::new(timeout)),
        ProfileKind::Cia402 => Box::new(super::cia402::Cia402Drives::new(c)),
    }
}

pub(crate) fn index(side: WheelSide) -> usize {
    match side {
        WheelSide::Left => 0,
        WheelSide::Right => 1,
    }
}

/// Two drives of the `phonotaxis` profile.
#[derive(Debug, Clone)]
pub(crate) struct PhonotaxisDrives {
    drivers: [DriverModel; 2],
    encoder_counter: [u8; 2],
    status_counter: [u8; 2],
}

impl PhonotaxisDrives {
    /// Two powered-up drives with setpoint watchdog `timeout`.
    pub(crate) fn new(timeout: Duration) -> Self {
        PhonotaxisDrives {
            drivers: [
                DriverModel::new(WheelSide::Left, timeout),
                DriverModel::new(WheelSide::Right, timeout),
            ],
            encoder_counter: [0; 2],
            status_counter: [0; 2],
        }
    }
}

impl DriveEmulator for PhonotaxisDrives {
    fn on_command(&mut self, cmd: Result<Option<DriverCommand>, DecodeError>, now: Time) {
        for d in &mut self.drivers {
            d.on_frame(cmd, now);
        }
    }

    fn tick(&mut self, now: Time) {
        for d in &mut self.drivers {
            d.tick(now);
        }
    }

    fn command_radps(&self) -> [f64; 2] {
        [
            self.drivers[0].command_radps(),
            self.drivers[1].command_radps(),
        ]
    }

    fn states(&self) -> [DriverState; 2] {
        [self.drivers[0].state(), self.drivers[1].state()]
    }

    fn encoder_frame(
        &mut self,
        dev: &DeviceCodec,
        side: WheelSide,
        position_rad: f64,
        velocity_radps: f64,
    ) -> Result<Frame, EncodeError> {
        let c = &mut self.encoder_counter[index(side)];
        *c = c.wrapping_add(1);
        dev.encode_encoder(side, position_rad, velocity_radps, *c)
    }

    fn status_frame(&mut self, dev: &DeviceCodec, side: WheelSide) -> Result<Frame, EncodeError> {
        let i = index(side);
        let c = &mut self.status_counter[i];
        *c = c.wrapping_add(1);
        let d = &mut self.drivers[i];
        let st = DriverStatus {
            state: d.state(),
            errors: u32::from(d.take_flags()),
            supply_v: Some(24.0),
            temperature_c: Some(35.0),
            counter: Some(*c),
            last_setpoint_counter: Some(d.last_counter()),
            cia402_state: None,
        };
        dev.encode_status(side, &st)
    }
}

#[cfg(test)]
mod tests {
    use crate::clock::Time;
    use crate::config::Config;
    use crate::protocol::can::{
        CanProfile, DriverState, Frame, Inbound, ProfileKind, Transition, WireMode,
    };
    use crate::sim::LoopParams;
    use crate::sim::scenario::Scenario;
    use crate::simnode::node::HardwareNode;

    fn ms(k: u64) -> Time {
        Time::from_nanos(k * 1_000_000)
    }

    fn odrive_node() -> (HardwareNode, CanProfile) {
        let mut cfg = Config::default();
        cfg.can.profile = ProfileKind::Odrive;
        let sc = Scenario::builtin("empty-room").unwrap();
        let n = HardwareNode::new(&cfg, &sc, &LoopParams::default()).unwrap();
        (n, CanProfile::from_config(&cfg.can).unwrap())
    }

    /// Steps `[from, from + k)` ms, feeding `host` frames every 5 ms.
    fn drive(
        n: &mut HardwareNode,
        from: u64,
        k: u64,
        mut host: impl FnMut(u64) -> Vec<Frame>,
    ) -> Vec<Frame> {
        let mut out = Vec::new();
        for i in from..from + k {
            if i % 5 == 0 {
                for f in host(i) {
                    n.on_frame(&f, ms(i));
                }
            }
            n.step(ms(i), |f| out.push(*f), |_, _| {});
        }
        out
    }

    #[test]
    fn sim_node_plays_odrive_axes_arm_drive_watchdog() {
        let (mut n, mut host) = odrive_node();
        let heard = drive(&mut n, 0, 200, |_| Vec::new());
        // Heartbeats (idle) and encoder estimates from both axes.
        let hb: Vec<_> = heard
            .iter()
            .filter_map(|f| match host.decode_inbound(f) {
                Ok(Some(Inbound::Status { status, .. })) => Some(status.state),
                _ => None,
            })
            .collect();
        assert!(hb.len() >= 2, "{hb:?}");
        assert!(hb.iter().all(|s| *s == DriverState::Disarmed), "{hb:?}");
        // Velocity without arming moves nothing.
        let mut h2 = host.clone();
        drive(&mut n, 200, 50, |_| {
            h2.encode_setpoint(2.0, 2.0, WireMode::Velocity)
                .unwrap()
                .as_slice()
                .to_vec()
        });
        assert_eq!(n.status().command_radps, [0.0, 0.0]);
        // Arm, then velocity: the wheels follow.
        let arm = host.encode_transition(Transition::Arm);
        for f in arm.as_slice() {
            n.on_frame(f, ms(250));
        }
        let heard = drive(&mut n, 250, 300, |_| {
            host.encode_setpoint(2.0, -1.0, WireMode::Velocity)
                .unwrap()
                .as_slice()
                .to_vec()
        });
        assert_eq!(n.status().drivers, [DriverState::Running; 2]);
        let c = n.status().command_radps;
        assert!(
            (c[0] - 2.0).abs() < 1e-5 && (c[1] + 1.0).abs() < 1e-5,
            "{c:?}"
        );
        assert!(n.hardware().plant().state().wheel_speed_radps[0] > 0.1);
        assert!(heard.iter().any(|f| matches!(
            host.decode_inbound(f),
            Ok(Some(Inbound::Status { status, .. })) if status.state == DriverState::Running
        )));
        // Silence: the ODrive watchdog disarms (latched error), the wheels
        // are no longer driven.
        drive(&mut n, 550, 400, |_| Vec::new());
        assert_eq!(n.status().command_radps, [0.0, 0.0]);
        assert_eq!(n.status().drivers, [DriverState::Fault; 2]);
    }
}
