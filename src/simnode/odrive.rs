//! An ODrive axis as the CAN Simple protocol shows it, as a pure state
//! machine: what `sim-node` and `run --sim` play when `[can] profile =
//! "odrive"`.
//!
//! Behaviour emulated (ODrive documentation, firmware 0.5.x error numbering):
//! - axis states: powers up `IDLE` (1); `Set_Axis_State(8)` enters
//!   `CLOSED_LOOP_CONTROL` only with no latched error (otherwise the request
//!   is refused and the axis stays idle); `Set_Axis_State(1)` goes idle;
//!   other requests (calibration, ...) are not modelled and ignored;
//! - `Set_Controller_Mode`: the control mode powers up as position control,
//!   so `Set_Input_Vel` drives the wheel only after velocity mode (2) was
//!   set, in closed loop;
//! - watchdog (`axis.config.enable_watchdog`, timeout = `[can]
//!   setpoint_timeout_s`): every command addressed to the axis feeds it; in
//!   closed loop an expiry latches `WATCHDOG_TIMER_EXPIRED` and disarms the
//!   axis — the motor coasts (modelled as a zero command), it does not brake;
//! - `Estop` latches `ESTOP_REQUESTED` and disarms; `Clear_Errors` clears
//!   the latched errors and leaves the axis idle (it never arms);
//! - heartbeat: `Axis_Error`, `Axis_State`, bytes 5–7 zero; encoder
//!   estimates: position and velocity in motor turns (the device codec's
//!   conversion). Neither carries an alive counter.
//!
//! Invariants: pure, no allocation; the wheel command is zero unless the
//! axis is in closed loop, in velocity control, without error.

use super::emulator::{DriveEmulator, index};
use crate::clock::Time;
use crate::protocol::can::odrive as od;
use crate::protocol::can::{
    DecodeError, DeviceCodec, DriverCommand, DriverState, EncodeError, Frame, WheelSide,
};
use std::time::Duration;

/// One emulated ODrive axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OdriveAxis {
    state: u8,
    error: u32,
    control_mode: u32,
    input_vel_radps: f64,
    watchdog: Duration,
    last_feed: Option<Time>,
}

impl OdriveAxis {
    /// A powered-up axis (idle, position control) with watchdog `timeout`.
    pub(crate) fn new(watchdog: Duration) -> Self {
        OdriveAxis {
            state: od::AXIS_STATE_IDLE as u8,
            error: 0,
            control_mode: od::CONTROL_MODE_POSITION,
            input_vel_radps: 0.0,
            watchdog,
            last_feed: None,
        }
    }

    /// `Axis_State` as the heartbeat reports it.
    pub(crate) fn axis_state(&self) -> u8 {
        self.state
    }

    /// `Axis_Error` as the heartbeat reports it.
    pub(crate) fn axis_error(&self) -> u32 {
        self.error
    }

    fn closed_loop(&self) -> bool {
        u32::from(self.state) == od::AXIS_STATE_CLOSED_LOOP
    }

    fn disarm(&mut self, error: u32) {
        self.error |= error;
        self.state = od::AXIS_STATE_IDLE as u8;
        self.input_vel_radps = 0.0;
    }

    /// A command addressed to this axis at `now`.
    pub(crate) fn on_command(&mut self, cmd: &DriverCommand, now: Time) {
        self.last_feed = Some(now);
        match *cmd {
            DriverCommand::AxisState { requested, .. } => {
                if requested == od::AXIS_STATE_CLOSED_LOOP {
                    if self.error == 0 {
                        self.state = od::AXIS_STATE_CLOSED_LOOP as u8;
                    }
                } else if requested == od::AXIS_STATE_IDLE {
                    self.disarm(0);
                }
            }
            DriverCommand::ControllerMode { control_mode, .. } => self.control_mode = control_mode,
            DriverCommand::WheelVelocity { radps, .. } => self.input_vel_radps = radps,
            DriverCommand::ClearErrors { .. } => self.error = 0,
            DriverCommand::Estop { .. } => self.disarm(od::AXIS_ERROR_ESTOP_REQUESTED),
            DriverCommand::Setpoint { .. } => {}
        }
    }

    /// The watchdog at `now`.
    pub(crate) fn tick(&mut self, now: Time) {
        let starved = self
            .last_feed
            .is_none_or(|t| now.saturating_since(t) > self.watchdog);
        if self.closed_loop() && starved {
            self.disarm(od::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED);
        }
    }

    /// The wheel velocity the axis tracks, rad/s.
    pub(crate) fn command_radps(&self) -> f64 {
        if self.closed_loop() && self.error == 0 && self.control_mode == od::CONTROL_MODE_VELOCITY {
            self.input_vel_radps
        } else {
            0.0
        }
    }

    /// The common state: running in closed loop, estop or fault with a
    /// latched error, disarmed when idle, init otherwise.
    pub(crate) fn common_state(&self) -> DriverState {
        if self.error & od::AXIS_ERROR_ESTOP_REQUESTED != 0 {
            DriverState::Estop
        } else if self.error != 0 {
            DriverState::Fault
        } else if self.closed_loop() {
            DriverState::Running
        } else if u32::from(self.state) == od::AXIS_STATE_IDLE {
            DriverState::Disarmed
        } else {
            DriverState::Init
        }
    }
}

/// Two emulated ODrive axes, left and right.
#[derive(Debug, Clone)]
pub(crate) struct OdriveDrives {
    axes: [OdriveAxis; 2],
}

impl OdriveDrives {
    /// Two powered-up axes with watchdog `timeout`.
    pub(crate) fn new(watchdog: Duration) -> Self {
        OdriveDrives {
            axes: [OdriveAxis::new(watchdog); 2],
        }
    }
}

fn side_of(cmd: &DriverCommand) -> Option<WheelSide> {
    match *cmd {
        DriverCommand::WheelVelocity { side, .. }
        | DriverCommand::AxisState { side, .. }
        | DriverCommand::ControllerMode { side, .. }
        | DriverCommand::ClearErrors { side }
        | DriverCommand::Estop { side } => Some(side),
        DriverCommand::Setpoint { .. } => None,
    }
}

impl DriveEmulator for OdriveDrives {
    fn on_command(&mut self, cmd: Result<Option<DriverCommand>, DecodeError>, now: Time) {
        // A malformed frame is dropped by the firmware: no feed, no effect.
        let Ok(Some(cmd)) = cmd else { return };
        if let Some(side) = side_of(&cmd) {
            self.axes[index(side)].on_command(&cmd, now);
        }
    }

    fn tick(&mut self, now: Time) {
        for a in &mut self.axes {
            a.tick(now);
        }
    }

    fn command_radps(&self) -> [f64; 2] {
        [self.axes[0].command_radps(), self.axes[1].command_radps()]
    }

    fn states(&self) -> [DriverState; 2] {
        [self.axes[0].common_state(), self.axes[1].common_state()]
    }

    fn encoder_frame(
        &mut self,
        dev: &DeviceCodec,
        side: WheelSide,
        position_rad: f64,
        velocity_radps: f64,
    ) -> Result<Frame, EncodeError> {
        dev.encode_encoder(side, position_rad, velocity_radps, 0)
    }

    fn status_frame(&mut self, dev: &DeviceCodec, side: WheelSide) -> Result<Frame, EncodeError> {
        let a = &self.axes[index(side)];
        let m = od::HeartbeatMsg {
            axis_error: a.axis_error(),
            axis_state: a.axis_state(),
            extra: [0; 3],
        };
        dev.encode_heartbeat(side, &m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Time {
        Time::from_nanos(n * 1_000_000)
    }

    fn cmd(a: &mut OdriveAxis, c: DriverCommand, t: u64) {
        a.on_command(&c, ms(t));
    }

    const S: WheelSide = WheelSide::Left;

    fn arm(a: &mut OdriveAxis, t: u64) {
        cmd(
            a,
            DriverCommand::ControllerMode {
                side: S,
                control_mode: od::CONTROL_MODE_VELOCITY,
                input_mode: od::INPUT_MODE_PASSTHROUGH,
            },
            t,
        );
        cmd(
            a,
            DriverCommand::AxisState {
                side: S,
                requested: od::AXIS_STATE_CLOSED_LOOP,
            },
            t,
        );
    }

    fn vel(a: &mut OdriveAxis, radps: f64, t: u64) {
        cmd(
            a,
            DriverCommand::WheelVelocity {
                side: S,
                radps,
                torque_ff_nm: 0.0,
            },
            t,
        );
    }

    #[test]
    fn velocity_needs_closed_loop_and_velocity_mode() {
        let mut a = OdriveAxis::new(Duration::from_millis(100));
        vel(&mut a, 2.0, 0);
        assert_eq!(a.command_radps(), 0.0, "idle");
        cmd(
            &mut a,
            DriverCommand::AxisState {
                side: S,
                requested: od::AXIS_STATE_CLOSED_LOOP,
            },
            1,
        );
        assert_eq!(a.common_state(), DriverState::Running);
        assert_eq!(a.command_radps(), 0.0, "still position control");
        arm(&mut a, 2);
        vel(&mut a, 2.0, 3);
        assert_eq!(a.command_radps(), 2.0);
        cmd(
            &mut a,
            DriverCommand::AxisState {
                side: S,
                requested: od::AXIS_STATE_IDLE,
            },
            4,
        );
        assert_eq!(
            (a.common_state(), a.command_radps()),
            (DriverState::Disarmed, 0.0)
        );
    }

    #[test]
    fn the_watchdog_disarms_and_latches_until_clear_errors() {
        let mut a = OdriveAxis::new(Duration::from_millis(100));
        arm(&mut a, 0);
        vel(&mut a, 1.0, 50);
        a.tick(ms(150));
        assert_eq!(a.command_radps(), 1.0);
        a.tick(ms(151));
        assert_eq!(a.axis_error(), od::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED);
        assert_eq!(u32::from(a.axis_state()), od::AXIS_STATE_IDLE);
        assert_eq!(a.command_radps(), 0.0, "disarmed: the motor coasts");
        // A latched error refuses closed loop.
        arm(&mut a, 160);
        assert_eq!(a.common_state(), DriverState::Fault);
        cmd(&mut a, DriverCommand::ClearErrors { side: S }, 170);
        assert_eq!(
            a.common_state(),
            DriverState::Disarmed,
            "cleared, still idle"
        );
        arm(&mut a, 180);
        vel(&mut a, 1.0, 181);
        assert_eq!(a.command_radps(), 1.0);
    }

    #[test]
    fn estop_latches_and_only_clear_errors_releases_it() {
        let mut a = OdriveAxis::new(Duration::from_millis(100));
        arm(&mut a, 0);
        vel(&mut a, 1.0, 1);
        cmd(&mut a, DriverCommand::Estop { side: S }, 2);
        assert_eq!(
            (a.common_state(), a.command_radps()),
            (DriverState::Estop, 0.0)
        );
        arm(&mut a, 3);
        vel(&mut a, 1.0, 4);
        assert_eq!(a.command_radps(), 0.0);
        cmd(&mut a, DriverCommand::ClearErrors { side: S }, 5);
        arm(&mut a, 6);
        vel(&mut a, 1.0, 7);
        assert_eq!(a.command_radps(), 1.0);
    }

    #[test]
    fn the_pair_routes_commands_by_side_and_reports_heartbeats() {
        use crate::protocol::can::{CanConfig, CanProfile, Inbound, ProfileKind};
        let c = CanConfig {
            profile: ProfileKind::Odrive,
            ..CanConfig::default()
        };
        let dev = DeviceCodec::from_config(&c).unwrap();
        let host = CanProfile::from_config(&c).unwrap();
        let mut d = OdriveDrives::new(Duration::from_millis(100));
        d.on_command(
            Ok(Some(DriverCommand::AxisState {
                side: WheelSide::Right,
                requested: od::AXIS_STATE_CLOSED_LOOP,
            })),
            ms(0),
        );
        assert_eq!(d.states(), [DriverState::Disarmed, DriverState::Running]);
        let f = d.status_frame(&dev, WheelSide::Right).unwrap();
        let Ok(Some(Inbound::Status { side, status })) = host.decode_inbound(&f) else {
            panic!("{f}")
        };
        assert_eq!(
            (side, status.state),
            (WheelSide::Right, DriverState::Running)
        );
    }
}
