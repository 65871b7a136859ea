//! A motor driver's side of the `phonotaxis` CAN profile, as a pure state
//! machine: what a real drive must do with the setpoint stream
//! (docs/can-protocol.md, "Rules for the drivers").
//!
//! Rules implemented:
//! 1. the setpoint stream is the host heartbeat: no valid setpoint for
//!    `timeout` → brake to zero, state `fault` with the *setpoint timeout*
//!    flag, forget the counter;
//! 2. arm on an edge only: `running` only on a `disarmed` → `velocity`
//!    transition of consecutive valid setpoints;
//! 3. estop latches until a `disarmed` frame;
//! 4. reject, don't guess: a malformed frame or a repeated counter is dropped
//!    (the previous setpoint stays in force until the watchdog) and flagged
//!    *setpoint rejected* in the next status.
//!
//! Invariants: pure (caller-given time), no allocation; the wheel command is
//! zero in every state but `running`.

use crate::clock::Time;
use crate::protocol::can::phonotaxis::status_flags;
use crate::protocol::can::{
    AliveMonitor, AliveStatus, DecodeError, DriverCommand, DriverState, WheelSide, WireMode,
};
use std::time::Duration;

/// One wheel's driver.
#[derive(Debug, Clone)]
pub(crate) struct DriverModel {
    side: WheelSide,
    timeout: Duration,
    state: DriverState,
    alive: AliveMonitor,
    prev_mode: Option<WireMode>,
    last_valid: Option<Time>,
    command_radps: f64,
    flags: u16,
    last_counter: u8,
}

impl DriverModel {
    /// A driver for `side` that powered up disarmed.
    pub(crate) fn new(side: WheelSide, timeout: Duration) -> Self {
        DriverModel {
            side,
            timeout,
            state: DriverState::Disarmed,
            alive: AliveMonitor::new(),
            prev_mode: None,
            last_valid: None,
            command_radps: 0.0,
            flags: 0,
            last_counter: 0,
        }
    }

    /// The state reported in the status frame.
    pub(crate) fn state(&self) -> DriverState {
        self.state
    }

    /// The wheel velocity the driver's own loop tracks, rad/s.
    pub(crate) fn command_radps(&self) -> f64 {
        self.command_radps
    }

    /// Counter of the last accepted setpoint.
    pub(crate) fn last_counter(&self) -> u8 {
        self.last_counter
    }

    /// Error flags for the next status; clears the one-shot ones.
    pub(crate) fn take_flags(&mut self) -> u16 {
        let f = self.flags;
        self.flags &= !status_flags::SETPOINT_REJECTED;
        f
    }

    fn stop(&mut self) {
        self.command_radps = 0.0;
    }

    /// One decoded (or undecodable) frame addressed to the drivers at `now`.
    pub(crate) fn on_frame(
        &mut self,
        frame: Result<Option<DriverCommand>, DecodeError>,
        now: Time,
    ) {
        let (mode, left, right, counter) = match frame {
            Ok(Some(DriverCommand::Setpoint {
                mode,
                left_radps,
                right_radps,
                counter,
            })) => (mode, left_radps, right_radps, counter),
            Ok(_) => return,
            Err(_) => {
                self.flags |= status_flags::SETPOINT_REJECTED;
                return;
            }
        };
        if self.alive.observe(counter) == AliveStatus::Repeated {
            self.flags |= status_flags::SETPOINT_REJECTED;
            return;
        }
        self.last_valid = Some(now);
        self.last_counter = counter;
        let mine = match self.side {
            WheelSide::Left => left,
            WheelSide::Right => right,
        };
        match (self.state, mode) {
            (_, WireMode::Estop) => {
                self.state = DriverState::Estop;
                self.stop();
            }
            (DriverState::Estop | DriverState::Fault | DriverState::Init, WireMode::Disarmed) => {
                self.state = DriverState::Disarmed;
                self.flags &= !status_flags::SETPOINT_TIMEOUT;
                self.stop();
            }
            (DriverState::Estop | DriverState::Fault | DriverState::Init, WireMode::Velocity) => {
                self.stop()
            }
            (DriverState::Disarmed, WireMode::Velocity) => {
                if self.prev_mode == Some(WireMode::Disarmed) {
                    self.state = DriverState::Running;
                    self.command_radps = mine;
                }
            }
            (DriverState::Disarmed | DriverState::Running, WireMode::Disarmed) => {
                self.state = DriverState::Disarmed;
                self.stop();
            }
            (DriverState::Running, WireMode::Velocity) => self.command_radps = mine,
        }
        self.prev_mode = Some(mode);
    }

    /// The watchdog, once per driver loop step at `now`.
    pub(crate) fn tick(&mut self, now: Time) {
        let expired = self
            .last_valid
            .is_none_or(|t| now.saturating_since(t) > self.timeout);
        if expired && self.last_valid.is_some() && self.state != DriverState::Fault {
            self.state = DriverState::Fault;
            self.flags |= status_flags::SETPOINT_TIMEOUT;
            self.alive.reset();
            self.prev_mode = None;
            self.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sp(
        mode: WireMode,
        l: f64,
        r: f64,
        counter: u8,
    ) -> Result<Option<DriverCommand>, DecodeError> {
        Ok(Some(DriverCommand::Setpoint {
            mode,
            left_radps: l,
            right_radps: r,
            counter,
        }))
    }

    fn ms(n: u64) -> Time {
        Time::from_nanos(n * 1_000_000)
    }

    #[test]
    fn arms_only_on_a_disarmed_to_velocity_edge() {
        let mut d = DriverModel::new(WheelSide::Right, Duration::from_millis(100));
        d.on_frame(sp(WireMode::Velocity, 1.0, 2.0, 0), ms(0));
        assert_eq!((d.state(), d.command_radps()), (DriverState::Disarmed, 0.0));
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 1), ms(5));
        d.on_frame(sp(WireMode::Velocity, 1.0, 2.0, 2), ms(10));
        assert_eq!((d.state(), d.command_radps()), (DriverState::Running, 2.0));
    }

    #[test]
    fn the_watchdog_stops_and_faults_and_disarmed_frames_recover() {
        let mut d = DriverModel::new(WheelSide::Left, Duration::from_millis(100));
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 0), ms(0));
        d.on_frame(sp(WireMode::Velocity, 1.5, 2.0, 1), ms(5));
        d.tick(ms(100));
        assert_eq!(d.state(), DriverState::Running);
        d.tick(ms(106));
        assert_eq!((d.state(), d.command_radps()), (DriverState::Fault, 0.0));
        assert_ne!(d.take_flags() & status_flags::SETPOINT_TIMEOUT, 0);
        // Velocity frames alone do not restart it.
        d.on_frame(sp(WireMode::Velocity, 1.5, 2.0, 2), ms(110));
        assert_eq!(d.command_radps(), 0.0);
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 3), ms(115));
        assert_eq!(d.state(), DriverState::Disarmed);
        d.on_frame(sp(WireMode::Velocity, 1.5, 2.0, 4), ms(120));
        assert_eq!(d.command_radps(), 1.5);
    }

    #[test]
    fn repeated_counters_and_garbage_are_rejected_and_flagged() {
        let mut d = DriverModel::new(WheelSide::Left, Duration::from_millis(100));
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 7), ms(0));
        d.on_frame(sp(WireMode::Velocity, 1.0, 1.0, 8), ms(5));
        d.on_frame(sp(WireMode::Velocity, 9.0, 9.0, 8), ms(10));
        assert_eq!(d.command_radps(), 1.0, "a replayed frame is dropped");
        assert_ne!(d.take_flags() & status_flags::SETPOINT_REJECTED, 0);
        assert_eq!(
            d.take_flags() & status_flags::SETPOINT_REJECTED,
            0,
            "one-shot"
        );
        d.on_frame(
            Err(DecodeError::BadLength {
                id: 0x110,
                expected: 8,
                got: 3,
            }),
            ms(15),
        );
        assert_ne!(d.take_flags() & status_flags::SETPOINT_REJECTED, 0);
    }

    #[test]
    fn estop_latches_until_disarmed() {
        let mut d = DriverModel::new(WheelSide::Left, Duration::from_millis(100));
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 0), ms(0));
        d.on_frame(sp(WireMode::Velocity, 1.0, 1.0, 1), ms(5));
        d.on_frame(sp(WireMode::Estop, 0.0, 0.0, 2), ms(10));
        d.on_frame(sp(WireMode::Velocity, 1.0, 1.0, 3), ms(15));
        assert_eq!((d.state(), d.command_radps()), (DriverState::Estop, 0.0));
        d.on_frame(sp(WireMode::Disarmed, 0.0, 0.0, 4), ms(20));
        d.on_frame(sp(WireMode::Velocity, 1.0, 1.0, 5), ms(25));
        assert_eq!(d.command_radps(), 1.0);
    }
}
