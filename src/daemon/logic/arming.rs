//! Arming the drivers and clearing their latched errors, for profiles whose
//! drivers arm on explicit commands (ODrive CAN Simple). Pure.
//!
//! Purpose: in the `odrive` profile a `start` is a request, not a fact: the
//! axis enters closed-loop control only if it can (no latched error,
//! calibrated, powered), and only its heartbeat says whether it did. The
//! control core asks [`ArmGate::may_move`] before every tick that would
//! move the wheels; until both axes have confirmed, the tick sends zero
//! velocity and the pilot does not advance.
//!
//! Algorithm (`odrive`; the `phonotaxis` profile passes straight through,
//! its drivers arm on the setpoint's mode edge):
//! 1. first motion tick: send `Transition::Arm` (Set_Controller_Mode,
//!    Set_Axis_State closed loop) and wait;
//! 2. confirmed when both axes send a heartbeat *received after the
//!    request* in the running state (closed loop, no error);
//! 3. no confirmation within [`ATTEMPT_HEARTBEATS`] status periods: send
//!    `Transition::RetryArm`; after [`ARM_ATTEMPTS`] requests, the cause
//!    [`Faults::DRIVER_NOT_ARMED`];
//! 4. once confirmed, a newer heartbeat that is not running (the axis fell
//!    back to idle: its watchdog, an error, a reset) is the cause
//!    [`Faults::DRIVER_DISARMED`];
//! 5. leaving motion (stop, fault, estop) forgets all of it; an arm request
//!    still pending is withdrawn with `Transition::Disarm`.
//!
//! Clearing errors: a `start` refused with [`Faults::DRIVER_ERROR`] among
//! its causes sends `Transition::ClearErrors` in that tick (the operator's
//! request; never automatic). Clear_Errors leaves an ODrive axis idle, so it
//! cannot move a wheel; the next `start` arms if the heartbeat shows the
//! error gone. In `EStop` the core then stops repeating the ODrive Estop
//! command, which would latch the error again (the axes stay idle; only a
//! `start` arms them).
//!
//! Invariants: no allocation, no clock, no I/O. `may_move` is true only
//! after a confirmation newer than the last request.

use crate::clock::Time;
use crate::daemon::logic::sensors::{SensorSnapshot, Stamped};
use crate::daemon::logic::state::Faults;
use crate::protocol::can::{CanProfile, DriverState, DriverStatus, FrameBatch, Transition};
use std::time::Duration;

/// Arm requests before the arming counts as failed.
pub(crate) const ARM_ATTEMPTS: u32 = 3;
/// Status periods to wait for a confirmation after each request.
pub(crate) const ATTEMPT_HEARTBEATS: u32 = 3;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not moving, nothing requested.
    Idle,
    /// Arm requested at `since` (`attempts` requests so far).
    Arming { since: Time, attempts: u32 },
    /// Both axes confirmed closed-loop control at `at`.
    Armed { at: Time },
    /// The axes did not confirm.
    Failed,
}

/// The arming state of the drivers. See the module documentation.
#[derive(Debug, Clone)]
pub(crate) struct ArmGate {
    confirms: bool,
    attempt_window: Duration,
    phase: Phase,
    clear_requested: bool,
    cleared_in_estop: bool,
}

fn running_since(d: &Option<Stamped<DriverStatus>>, t: Time) -> Option<bool> {
    d.filter(|d| d.t > t)
        .map(|d| d.value.state == DriverState::Running && d.value.errors == 0)
}

impl ArmGate {
    /// The gate for `profile`.
    pub(crate) fn new(profile: &CanProfile) -> Self {
        ArmGate {
            confirms: profile.confirms_arming(),
            attempt_window: profile.status_period() * ATTEMPT_HEARTBEATS,
            phase: Phase::Idle,
            clear_requested: false,
            cleared_in_estop: false,
        }
    }

    /// The causes the gate holds at `now`: arming failed, or an armed axis
    /// fell out of closed-loop control.
    pub(crate) fn faults(&self, s: &SensorSnapshot) -> Faults {
        match self.phase {
            Phase::Failed => Faults::DRIVER_NOT_ARMED,
            Phase::Armed { at } => {
                let left = s
                    .drivers
                    .iter()
                    .any(|d| running_since(d, at) == Some(false));
                if left {
                    Faults::DRIVER_DISARMED
                } else {
                    Faults::NONE
                }
            }
            Phase::Idle | Phase::Arming { .. } => Faults::NONE,
        }
    }

    /// A tick that would move the wheels: whether they may, with the arm
    /// requests to send first pushed to `out`. `false` leaves the wheels at
    /// zero this tick; a failure shows in [`Self::faults`] at once.
    pub(crate) fn may_move(
        &mut self,
        now: Time,
        s: &SensorSnapshot,
        profile: &CanProfile,
        out: &mut FrameBatch,
    ) -> bool {
        if !self.confirms {
            return true;
        }
        match self.phase {
            Phase::Armed { .. } => true,
            Phase::Failed => false,
            Phase::Idle => {
                out.append(&profile.encode_transition(Transition::Arm));
                self.phase = Phase::Arming {
                    since: now,
                    attempts: 1,
                };
                false
            }
            Phase::Arming { since, attempts } => {
                let confirmed = s
                    .drivers
                    .iter()
                    .all(|d| running_since(d, since) == Some(true));
                if confirmed {
                    self.phase = Phase::Armed { at: now };
                    return true;
                }
                if now.saturating_since(since) < self.attempt_window {
                    return false;
                }
                if attempts >= ARM_ATTEMPTS {
                    self.phase = Phase::Failed;
                } else {
                    out.append(&profile.encode_transition(Transition::RetryArm));
                    self.phase = Phase::Arming {
                        since: now,
                        attempts: attempts + 1,
                    };
                }
                false
            }
        }
    }

    /// A tick that does not move the wheels: forget the arming; withdraw a
    /// pending request (the axes are told idle; once they were armed the
    /// core's own disarm transition does that).
    pub(crate) fn release(&mut self, profile: &CanProfile, out: &mut FrameBatch) {
        if matches!(self.phase, Phase::Arming { .. } | Phase::Failed) {
            out.append(&profile.encode_transition(Transition::Disarm));
        }
        self.phase = Phase::Idle;
    }

    /// `start` was refused with `causes`: a driver error among them makes
    /// this tick send Clear_Errors (see the module documentation).
    pub(crate) fn start_refused(&mut self, causes: Faults) {
        if causes.contains(Faults::DRIVER_ERROR) {
            self.clear_requested = true;
        }
    }

    /// `estop` was commanded: the Estop command is sent again.
    pub(crate) fn estop_commanded(&mut self) {
        self.cleared_in_estop = false;
    }

    /// Pushes a requested Clear_Errors to `out`; `in_estop` remembers that
    /// the latch was cleared on purpose during this estop.
    pub(crate) fn take_clear(
        &mut self,
        profile: &CanProfile,
        in_estop: bool,
        out: &mut FrameBatch,
    ) {
        if std::mem::take(&mut self.clear_requested) {
            let frames = profile.encode_transition(Transition::ClearErrors);
            if in_estop && !frames.is_empty() {
                self.cleared_in_estop = true;
            }
            out.append(&frames);
        }
    }

    /// Whether an estop tick should send zero velocity instead of the Estop
    /// command: the operator cleared the drivers' latched estop (they are
    /// idle and stay so until a `start` arms them).
    pub(crate) fn estop_cleared(&self) -> bool {
        self.cleared_in_estop
    }

    /// The estop is over (any state but `EStop`).
    pub(crate) fn estop_over(&mut self) {
        self.cleared_in_estop = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::can::{CanConfig, ProfileKind};

    fn odrive() -> CanProfile {
        let c = CanConfig {
            profile: ProfileKind::Odrive,
            ..CanConfig::default()
        };
        CanProfile::from_config(&c).unwrap()
    }

    fn ms(n: u64) -> Time {
        Time::from_nanos(n * 1_000_000)
    }

    fn heartbeat(s: &mut SensorSnapshot, t: Time, state: DriverState, errors: u32) {
        let st = DriverStatus::state_only(state, errors);
        s.drivers = [Some(Stamped { value: st, t }); 2];
    }

    #[test]
    fn confirms_on_a_newer_closed_loop_heartbeat_only() {
        let p = odrive();
        let mut g = ArmGate::new(&p);
        let mut s = SensorSnapshot::default();
        heartbeat(&mut s, ms(0), DriverState::Running, 0);
        let mut out = FrameBatch::default();
        assert!(!g.may_move(ms(10), &s, &p, &mut out));
        assert_eq!(out.len(), 4, "controller mode and axis state, two axes");
        // The heartbeat from before the request does not count.
        let mut out = FrameBatch::default();
        assert!(!g.may_move(ms(15), &s, &p, &mut out));
        assert!(out.is_empty());
        heartbeat(&mut s, ms(20), DriverState::Running, 0);
        assert!(g.may_move(ms(25), &s, &p, &mut out));
        assert_eq!(g.faults(&s), Faults::NONE);
        // An armed axis that drops to idle is a cause.
        heartbeat(&mut s, ms(120), DriverState::Disarmed, 0);
        assert_eq!(g.faults(&s), Faults::DRIVER_DISARMED);
    }

    #[test]
    fn retries_a_bounded_number_of_times_then_fails_and_withdraws() {
        let p = odrive();
        let mut g = ArmGate::new(&p);
        let mut s = SensorSnapshot::default();
        let mut requests = 0;
        let mut t = 0;
        while g.faults(&s).is_empty() {
            heartbeat(&mut s, ms(t), DriverState::Disarmed, 0);
            let mut out = FrameBatch::default();
            assert!(!g.may_move(ms(t), &s, &p, &mut out));
            requests += usize::from(!out.is_empty());
            t += 5;
            assert!(t < 10_000, "never gave up");
        }
        assert_eq!(requests, ARM_ATTEMPTS as usize);
        assert_eq!(g.faults(&s), Faults::DRIVER_NOT_ARMED);
        // About ARM_ATTEMPTS windows of 3 heartbeats at 10 Hz.
        assert!((850..=950).contains(&t), "{t} ms");
        let mut out = FrameBatch::default();
        g.release(&p, &mut out);
        assert_eq!(out.len(), 2, "Set_Axis_State idle, two axes");
        assert_eq!(g.faults(&s), Faults::NONE, "a new start may try again");
    }

    #[test]
    fn a_refused_start_clears_driver_errors_once() {
        let p = odrive();
        let mut g = ArmGate::new(&p);
        g.start_refused(Faults::IR_STALE);
        let mut out = FrameBatch::default();
        g.take_clear(&p, false, &mut out);
        assert!(out.is_empty(), "no driver error, nothing to clear");
        g.start_refused(Faults::DRIVER_ERROR | Faults::IR_STALE);
        g.take_clear(&p, true, &mut out);
        assert_eq!(out.len(), 2);
        assert!(g.estop_cleared());
        let mut again = FrameBatch::default();
        g.take_clear(&p, true, &mut again);
        assert!(again.is_empty(), "once per refused start");
        g.estop_commanded();
        assert!(!g.estop_cleared());
    }
}
