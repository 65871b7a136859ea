//! The daemon's run states and the safety rules between them. Pure.
//!
//! Purpose: one small machine decides whether the wheels may move. The
//! control thread feeds it the operator's commands and the currently active
//! fault causes once per tick; it answers what the tick must do.
//!
//! States:
//! - `Disarmed`: zero setpoints in "disarmed" mode. The state at launch,
//!   after a stop ramp, and after a restart. With `autostart` the machine
//!   leaves it by itself at the first tick with no active fault cause (the
//!   drivers and sensors may come up after the daemon); any operator command
//!   cancels that pending start.
//! - `Running`: the reference model drives the wheels.
//! - `Stopping`: the commanded stop: decelerate within the acceleration limit,
//!   then `Disarmed`.
//! - `Fault`: zero setpoints from the tick the cause appeared; latched with
//!   the cause(s) until `start` (or `stop`) once every cause is gone.
//! - `EStop`: immediate zero in "estop" mode; latched until `start`.
//!
//! Invariants:
//! - Motion (`Running`, `Stopping`) requires no active fault cause: any cause
//!   moves to `Fault` in the same tick.
//! - Only `start` leads to `Running`, and only when no cause is active.
//! - `estop` is obeyed in every state.

use std::fmt;

/// A set of fault causes, as bits.
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Faults(u32);

macro_rules! fault_bits {
    ($($(#[$doc:meta])* $name:ident = $bit:expr, $text:expr;)*) => {
        impl Faults {
            $( $(#[$doc])* pub const $name: Faults = Faults(1 << $bit); )*
            const NAMES: &'static [(Faults, &'static str)] = &[$((Faults::$name, $text)),*];
        }
    };
}

fault_bits! {
    /// Infrared readings older than `control.ir_timeout_s`.
    IR_STALE = 0, "infrared feedback timed out";
    /// Encoder feedback older than `control.encoder_timeout_s`.
    ENCODER_STALE = 1, "encoder feedback timed out";
    /// A driver heartbeat older than `control.heartbeat_timeout_s`.
    HEARTBEAT_LOST = 2, "motor driver heartbeat lost";
    /// A driver reports an error state.
    DRIVER_ERROR = 3, "motor driver reports an error";
    /// The CAN controller is bus-off.
    CAN_BUS_OFF = 4, "CAN bus-off";
    /// The CAN controller is error-passive.
    CAN_ERROR_PASSIVE = 5, "CAN error-passive";
    /// The CAN interface is gone or cannot be opened.
    CAN_DOWN = 6, "CAN interface down";
    /// A NaN or infinity reached the controller.
    NON_FINITE = 7, "non-finite value in the control inputs";
    /// Setpoints could not be sent for several ticks in a row.
    CAN_TX = 8, "setpoints cannot be sent";
    /// A thread of the daemon panicked.
    PANIC = 9, "internal error (a thread panicked)";
    /// The drivers did not confirm closed-loop control after the bounded
    /// arm requests (`odrive`, daemon/logic/arming.rs).
    DRIVER_NOT_ARMED = 10, "motor driver did not enter closed-loop control";
    /// An armed driver reported that it left closed-loop control.
    DRIVER_DISARMED = 11, "motor driver left closed-loop control";
}

impl Faults {
    /// No fault.
    pub const NONE: Faults = Faults(0);

    /// Whether no cause is set.
    pub(crate) fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether every cause in `other` is set.
    pub fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0
    }

    /// The raw bits (for atomics and telemetry).
    pub(crate) fn bits(self) -> u32 {
        self.0
    }

    /// From raw bits; unknown bits are kept (and printed as such).
    pub(crate) fn from_bits(bits: u32) -> Faults {
        Faults(bits)
    }

    /// Human-readable cause names.
    pub(crate) fn names(self) -> impl Iterator<Item = &'static str> {
        Faults::NAMES
            .iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| *n)
    }
}

impl std::ops::BitOr for Faults {
    type Output = Faults;
    fn bitor(self, rhs: Faults) -> Faults {
        Faults(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for Faults {
    fn bitor_assign(&mut self, rhs: Faults) {
        self.0 |= rhs.0;
    }
}

impl fmt::Debug for Faults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Faults({self})")
    }
}

impl fmt::Display for Faults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        let mut first = true;
        for n in self.names() {
            if !first {
                f.write_str(", ")?;
            }
            f.write_str(n)?;
            first = false;
        }
        Ok(())
    }
}

/// Where the daemon is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Zero setpoints, drivers disarmed; waiting for `start`.
    Disarmed,
    /// The reference model drives the wheels.
    Running,
    /// Ramping down after `stop`.
    Stopping,
    /// Zero setpoints; latched causes.
    Fault,
    /// Emergency stop; latched until `start`.
    EStop,
}

impl RunState {
    /// The lowercase name used in status replies.
    pub(crate) fn name(self) -> &'static str {
        match self {
            RunState::Disarmed => "disarmed",
            RunState::Running => "running",
            RunState::Stopping => "stopping",
            RunState::Fault => "fault",
            RunState::EStop => "estop",
        }
    }
}

/// An operator command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorCommand {
    /// Arm and run (also: recover from `Fault`/`EStop`).
    Start,
    /// Ramp to zero and disarm.
    Stop,
    /// Immediate zero, latched.
    EStop,
}

/// What a tick must do with the wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WheelAction {
    /// Step the controller normally.
    Run,
    /// Step the controller in its stop ramp.
    Ramp,
    /// Zero setpoints, drivers disarmed.
    Zero,
    /// Zero setpoints, emergency-stop mode.
    EStop,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// `start` while a fault cause is active.
    #[error("cannot start: {0}")]
    Faulted(Faults),
}

/// The run-state machine.
#[derive(Debug, Clone)]
pub(crate) struct Machine {
    state: RunState,
    latched: Faults,
    autostart_pending: bool,
}

impl Machine {
    /// A machine in `Disarmed`; with `autostart` it starts at the first
    /// tick without an active fault cause.
    pub(crate) fn new(autostart: bool) -> Self {
        Machine {
            state: RunState::Disarmed,
            latched: Faults::NONE,
            autostart_pending: autostart,
        }
    }

    /// Whether an autostart is still waiting for the causes to clear.
    pub(crate) fn autostart_pending(&self) -> bool {
        self.autostart_pending
    }

    /// The current state.
    pub(crate) fn state(&self) -> RunState {
        self.state
    }

    /// The causes that put the machine into `Fault` (empty otherwise).
    pub(crate) fn latched(&self) -> Faults {
        self.latched
    }

    /// Applies an operator command given the currently active causes.
    pub(crate) fn command(
        &mut self,
        cmd: OperatorCommand,
        active: Faults,
    ) -> Result<RunState, Refused> {
        self.autostart_pending = false;
        match cmd {
            OperatorCommand::EStop => {
                self.state = RunState::EStop;
            }
            OperatorCommand::Start => {
                if !active.is_empty() {
                    return Err(Refused::Faulted(active));
                }
                self.state = RunState::Running;
                self.latched = Faults::NONE;
            }
            OperatorCommand::Stop => match self.state {
                RunState::Running => self.state = RunState::Stopping,
                RunState::Fault if active.is_empty() => {
                    self.state = RunState::Disarmed;
                    self.latched = Faults::NONE;
                }
                // Stopping continues; Disarmed, EStop and a still-active
                // Fault are already at zero.
                _ => {}
            },
        }
        Ok(self.state)
    }

    /// A cause found after this tick's [`Machine::tick`] (a controller fault
    /// while stepping): moves to `Fault` at once if the wheels were moving.
    pub(crate) fn report(&mut self, causes: Faults) {
        if causes.is_empty() {
            return;
        }
        if matches!(self.state, RunState::Running | RunState::Stopping) {
            self.state = RunState::Fault;
            self.latched = causes;
        } else if self.state == RunState::Fault {
            self.latched |= causes;
        }
    }

    /// The stop ramp reached zero during this tick.
    pub(crate) fn ramp_done(&mut self) {
        if self.state == RunState::Stopping {
            self.state = RunState::Disarmed;
        }
    }

    /// Called once per tick with the active causes and whether the stop ramp
    /// has reached zero; returns what the tick must do.
    pub(crate) fn tick(&mut self, active: Faults, at_rest: bool) -> WheelAction {
        if self.autostart_pending && self.state == RunState::Disarmed && active.is_empty() {
            self.state = RunState::Running;
            self.autostart_pending = false;
        }
        if !active.is_empty() && matches!(self.state, RunState::Running | RunState::Stopping) {
            self.state = RunState::Fault;
            self.latched = active;
        } else if self.state == RunState::Fault {
            // Remember every cause seen while latched.
            self.latched |= active;
        }
        if self.state == RunState::Stopping && at_rest {
            self.state = RunState::Disarmed;
        }
        match self.state {
            RunState::Running => WheelAction::Run,
            RunState::Stopping => WheelAction::Ramp,
            RunState::Disarmed | RunState::Fault => WheelAction::Zero,
            RunState::EStop => WheelAction::EStop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn running() -> Machine {
        let mut m = Machine::new(false);
        m.command(OperatorCommand::Start, Faults::NONE).unwrap();
        m
    }

    #[test]
    fn autostart_waits_for_the_causes_to_clear_and_yields_to_commands() {
        let mut m = Machine::new(true);
        assert_eq!(m.tick(Faults::IR_STALE, false), WheelAction::Zero);
        assert_eq!(
            m.state(),
            RunState::Disarmed,
            "a pending autostart is not a fault"
        );
        assert_eq!(m.tick(Faults::NONE, false), WheelAction::Run);
        assert!(!m.autostart_pending());
        let mut m = Machine::new(true);
        m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
        assert_eq!(
            m.tick(Faults::NONE, false),
            WheelAction::Zero,
            "stop cancels autostart"
        );
    }

    #[test]
    fn starts_disarmed_and_only_start_runs() {
        let mut m = Machine::new(false);
        assert_eq!(m.state(), RunState::Disarmed);
        assert_eq!(m.tick(Faults::NONE, true), WheelAction::Zero);
        assert_eq!(
            m.command(OperatorCommand::Stop, Faults::NONE),
            Ok(RunState::Disarmed)
        );
        assert_eq!(
            m.command(OperatorCommand::Start, Faults::NONE),
            Ok(RunState::Running)
        );
        assert_eq!(m.tick(Faults::NONE, false), WheelAction::Run);
    }

    #[test]
    fn a_fault_zeroes_in_the_same_tick_and_latches_until_start() {
        let mut m = running();
        assert_eq!(m.tick(Faults::IR_STALE, false), WheelAction::Zero);
        assert_eq!(m.state(), RunState::Fault);
        // The cause goes away: still latched, still zero.
        assert_eq!(m.tick(Faults::NONE, false), WheelAction::Zero);
        assert_eq!(m.latched(), Faults::IR_STALE);
        // Start is refused while a cause is active, with the reason.
        let err = m
            .command(OperatorCommand::Start, Faults::CAN_BUS_OFF)
            .unwrap_err();
        assert_eq!(err.to_string(), "cannot start: CAN bus-off");
        assert_eq!(m.state(), RunState::Fault);
        assert_eq!(
            m.command(OperatorCommand::Start, Faults::NONE),
            Ok(RunState::Running)
        );
        assert_eq!(m.latched(), Faults::NONE);
    }

    #[test]
    fn stop_ramps_then_disarms() {
        let mut m = running();
        m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
        assert_eq!(m.tick(Faults::NONE, false), WheelAction::Ramp);
        assert_eq!(m.tick(Faults::NONE, true), WheelAction::Zero);
        assert_eq!(m.state(), RunState::Disarmed);
    }

    #[test]
    fn fault_during_stop_ramp_zeroes_at_once() {
        let mut m = running();
        m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
        assert_eq!(m.tick(Faults::NON_FINITE, false), WheelAction::Zero);
        assert_eq!(m.state(), RunState::Fault);
    }

    #[test]
    fn estop_is_obeyed_everywhere_and_latched() {
        for setup in [
            None,
            Some(OperatorCommand::Start),
            Some(OperatorCommand::Stop),
        ] {
            let mut m = Machine::new(false);
            if let Some(c) = setup {
                m.command(c, Faults::NONE).unwrap();
            }
            m.command(OperatorCommand::EStop, Faults::NONE).unwrap();
            assert_eq!(m.tick(Faults::NONE, true), WheelAction::EStop);
            m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
            assert_eq!(
                m.tick(Faults::NONE, true),
                WheelAction::EStop,
                "stop does not clear estop"
            );
        }
        let mut m = Machine::new(false);
        m.command(OperatorCommand::EStop, Faults::NONE).unwrap();
        // Estop while faulted too; start needs the cause gone.
        assert!(
            m.command(OperatorCommand::Start, Faults::HEARTBEAT_LOST)
                .is_err()
        );
        assert_eq!(m.tick(Faults::HEARTBEAT_LOST, true), WheelAction::EStop);
        assert_eq!(
            m.command(OperatorCommand::Start, Faults::NONE),
            Ok(RunState::Running)
        );
    }

    #[test]
    fn stop_acknowledges_a_cleared_fault() {
        let mut m = running();
        m.tick(Faults::ENCODER_STALE, false);
        m.command(OperatorCommand::Stop, Faults::ENCODER_STALE)
            .unwrap();
        assert_eq!(m.state(), RunState::Fault);
        m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
        assert_eq!(m.state(), RunState::Disarmed);
    }

    #[test]
    fn report_and_ramp_done_act_only_where_they_apply() {
        let mut m = running();
        m.report(Faults::NONE);
        assert_eq!(m.state(), RunState::Running);
        m.report(Faults::NON_FINITE);
        assert_eq!(
            (m.state(), m.latched()),
            (RunState::Fault, Faults::NON_FINITE)
        );
        m.ramp_done();
        assert_eq!(
            m.state(),
            RunState::Fault,
            "ramp_done does not clear a fault"
        );
        let mut m = Machine::new(false);
        m.report(Faults::NON_FINITE);
        assert_eq!(m.state(), RunState::Disarmed, "no latch when not moving");
        let mut m = running();
        m.command(OperatorCommand::Stop, Faults::NONE).unwrap();
        m.ramp_done();
        assert_eq!(m.state(), RunState::Disarmed);
    }

    #[test]
    fn faults_print_their_causes() {
        assert_eq!(Faults::NONE.to_string(), "none");
        let f = Faults::IR_STALE | Faults::CAN_DOWN;
        assert_eq!(
            f.to_string(),
            "infrared feedback timed out, CAN interface down"
        );
        assert!(f.contains(Faults::CAN_DOWN) && !f.contains(Faults::PANIC));
        assert_eq!(Faults::from_bits(f.bits()), f);
    }

    /// Exhaustive over every state, command and fault combination: motion
    /// never coexists with an active fault cause after a tick.
    #[test]
    fn no_motion_with_an_active_fault_from_any_state() {
        let cmds = [
            None,
            Some(OperatorCommand::Start),
            Some(OperatorCommand::Stop),
            Some(OperatorCommand::EStop),
        ];
        for first in cmds {
            for second in cmds {
                for bits in 0..(1u32 << 10) {
                    let active = Faults::from_bits(bits);
                    let mut m = running();
                    for c in [first, second].into_iter().flatten() {
                        let _ = m.command(c, Faults::NONE);
                    }
                    let _ = m.tick(Faults::NONE, false);
                    let drive = m.tick(active, false);
                    if !active.is_empty() {
                        assert!(
                            matches!(drive, WheelAction::Zero | WheelAction::EStop),
                            "{first:?} {second:?} {active}: {drive:?}"
                        );
                    }
                }
            }
        }
    }
}
