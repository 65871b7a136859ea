//! The CiA 402 power state machine (CiA 402-2 §6.2): statusword decoding
//! and the controlword the host sends to reach the state it wants.
//!
//! Algorithm: [`PowerState::from_statusword`] applies the standard masks.
//! [`controlword_for`] is one step of the host's sequencer: given the
//! drive's current state and the target, the controlword that moves the
//! drive one transition closer (shutdown → switch on → enable operation).
//! The rules the daemon needs:
//! - **Fault reset only on request**: in `Fault` the controlword is 0 unless
//!   the caller asks for a reset (the operator's `start`), and then it is
//!   the fault-reset bit, whose rising edge the drive acts on.
//! - **Quick stop for estop**: [`Target::QuickStop`] sends the quick-stop
//!   command in every state (from operation enabled the drive brakes on its
//!   quick-stop ramp, from lower states it goes to switch on disabled).
//! - **Disarmed is "switched on" or lower**: [`Target::Disarmed`] never
//!   enables operation; from operation enabled it sends disable operation.
//!
//! Invariants: pure, no allocation; no target except `Enabled` ever yields
//! the enable-operation command.

/// Controlword: shutdown (→ ready to switch on).
pub(crate) const CW_SHUTDOWN: u16 = 0x0006;
/// Controlword: switch on (→ switched on); also "disable operation".
pub(crate) const CW_SWITCH_ON: u16 = 0x0007;
/// Controlword: enable operation (→ operation enabled).
pub const CW_ENABLE_OPERATION: u16 = 0x000F;
/// Controlword: disable voltage (→ switch on disabled).
pub(crate) const CW_DISABLE_VOLTAGE: u16 = 0x0000;
/// Controlword: quick stop (bit 2 clear, bit 1 set).
pub const CW_QUICK_STOP: u16 = 0x0002;
/// Controlword: fault reset (bit 7, rising edge).
pub(crate) const CW_FAULT_RESET: u16 = 0x0080;

#[cfg(test)]
/// Statusword bit 7: warning.
pub(crate) const SW_WARNING: u16 = 1 << 7;
#[cfg(test)]
/// Statusword bit 9: remote (controlword is obeyed).
pub(crate) const SW_REMOTE: u16 = 1 << 9;
#[cfg(test)]
/// Statusword bit 10: target reached.
pub(crate) const SW_TARGET_REACHED: u16 = 1 << 10;

/// The drive's power state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerState {
    /// Not ready to switch on (the drive initialises itself).
    NotReadyToSwitchOn,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage on, no torque).
    SwitchedOn,
    /// Operation enabled (the drive follows the target).
    OperationEnabled,
    /// Quick stop active (braking or held after a quick stop).
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl PowerState {
    /// Decodes the state bits of a statusword. Patterns that match no
    /// state (bits 0–3 and 5–6 contradicting each other) are `None`.
    pub(crate) const fn from_statusword(sw: u16) -> Option<PowerState> {
        match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => Some(PowerState::NotReadyToSwitchOn),
            (0x40, _) => Some(PowerState::SwitchOnDisabled),
            (0x0F, _) => Some(PowerState::FaultReactionActive),
            (0x08, _) => Some(PowerState::Fault),
            (_, 0x21) => Some(PowerState::ReadyToSwitchOn),
            (_, 0x23) => Some(PowerState::SwitchedOn),
            (_, 0x27) => Some(PowerState::OperationEnabled),
            (_, 0x07) => Some(PowerState::QuickStopActive),
            _ => None,
        }
    }

    /// The state bits of a statusword in this state (what an emulated
    /// drive reports; other bits clear).
    pub(crate) const fn statusword_bits(self) -> u16 {
        match self {
            PowerState::NotReadyToSwitchOn => 0x00,
            PowerState::SwitchOnDisabled => 0x40,
            PowerState::ReadyToSwitchOn => 0x21,
            PowerState::SwitchedOn => 0x23,
            PowerState::OperationEnabled => 0x27,
            PowerState::QuickStopActive => 0x07,
            PowerState::FaultReactionActive => 0x0F,
            PowerState::Fault => 0x08,
        }
    }

    #[cfg(test)]
    /// Whether the drive is in a fault state.
    pub(crate) const fn is_fault(self) -> bool {
        matches!(self, PowerState::Fault | PowerState::FaultReactionActive)
    }
}

/// What the host wants of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Hold at "switched on" (or lower): never operation enabled.
    Disarmed,
    /// Reach and hold "operation enabled".
    Enabled,
    /// Quick stop (estop).
    QuickStop,
}

/// The controlword that moves a drive in `state` towards `target`.
/// `fault_reset` asks for a fault reset in `Fault` (send it once per
/// operator request; the drive acts on the rising edge of bit 7, and every
/// other controlword here has bit 7 clear).
pub(crate) const fn controlword_for(state: PowerState, target: Target, fault_reset: bool) -> u16 {
    use PowerState as S;
    match target {
        Target::QuickStop => CW_QUICK_STOP,
        Target::Disarmed => match state {
            S::Fault if fault_reset => CW_FAULT_RESET,
            S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn => CW_DISABLE_VOLTAGE,
            S::QuickStopActive => CW_DISABLE_VOLTAGE,
            S::SwitchOnDisabled => CW_SHUTDOWN,
            S::ReadyToSwitchOn | S::SwitchedOn | S::OperationEnabled => CW_SWITCH_ON,
        },
        Target::Enabled => match state {
            S::Fault if fault_reset => CW_FAULT_RESET,
            S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn => CW_DISABLE_VOLTAGE,
            S::QuickStopActive => CW_DISABLE_VOLTAGE,
            S::SwitchOnDisabled => CW_SHUTDOWN,
            S::ReadyToSwitchOn => CW_SWITCH_ON,
            S::SwitchedOn | S::OperationEnabled => CW_ENABLE_OPERATION,
        },
    }
}

/// The transition a drive makes on `controlword` from `state` (CiA 402-2
/// figure 7, device side): what an emulated drive does. `prev_cw` is the
/// previous controlword, for the fault-reset edge.
pub(crate) const fn drive_transition(
    state: PowerState,
    controlword: u16,
    prev_cw: u16,
) -> PowerState {
    use PowerState as S;
    let reset_edge = controlword & CW_FAULT_RESET != 0 && prev_cw & CW_FAULT_RESET == 0;
    let cw = controlword & 0x0F;
    let disable_voltage = cw & 0x02 == 0;
    let quick_stop = cw & 0x06 == 0x02;
    let shutdown = cw & 0x07 == 0x06;
    let switch_on = cw & 0x0F == 0x07;
    let enable = cw & 0x0F == 0x0F;
    match state {
        S::Fault if reset_edge => S::SwitchOnDisabled,
        S::Fault | S::NotReadyToSwitchOn | S::FaultReactionActive => state,
        _ if disable_voltage => S::SwitchOnDisabled,
        S::OperationEnabled if quick_stop => S::QuickStopActive,
        S::QuickStopActive => state,
        _ if quick_stop => S::SwitchOnDisabled,
        S::SwitchOnDisabled if shutdown => S::ReadyToSwitchOn,
        S::SwitchOnDisabled => state,
        S::ReadyToSwitchOn if switch_on || enable => S::SwitchedOn,
        S::ReadyToSwitchOn => state,
        S::SwitchedOn if enable => S::OperationEnabled,
        S::SwitchedOn if shutdown => S::ReadyToSwitchOn,
        S::SwitchedOn => state,
        S::OperationEnabled if switch_on => S::SwitchedOn,
        S::OperationEnabled if shutdown => S::ReadyToSwitchOn,
        S::OperationEnabled => state,
    }
}

/// What the host knows of a drive's state: the common [`crate::protocol::can::DriverState`]
/// decoded from its statusword ([`PowerState::driver_state`]).
pub(crate) type Coarse = crate::protocol::can::DriverState;

impl PowerState {
    /// The common driver state: operation enabled is running, quick stop
    /// active is estop, the fault states are fault, not ready to switch on
    /// is init, the rest ("switched on" or lower) is disarmed.
    pub(crate) const fn driver_state(self) -> Coarse {
        match self {
            PowerState::OperationEnabled => Coarse::Running,
            PowerState::QuickStopActive => Coarse::Estop,
            PowerState::Fault | PowerState::FaultReactionActive => Coarse::Fault,
            PowerState::NotReadyToSwitchOn => Coarse::Init,
            PowerState::SwitchOnDisabled | PowerState::ReadyToSwitchOn | PowerState::SwitchedOn => {
                Coarse::Disarmed
            }
        }
    }
}

/// The host's controlword for one drive this tick. `state` is the drive's
/// last reported common state (`None`: never reported), `power` the CiA
/// 402 state its statusword said. The controlword is a function of the
/// state the drive *reports*, so it is the same until the drive reports the
/// next one: a drive that takes several ticks for a transition, or whose
/// statusword arrives late, is never sent a step back (an enable sequence
/// that stepped on every tick would send "shutdown" again while an enabled
/// drive still reported "switched on"). Never a fault reset (that is
/// [`CW_FAULT_RESET`], sent only on the operator's request).
pub(crate) const fn controlword(
    state: Option<Coarse>,
    power: Option<PowerState>,
    target: Target,
) -> u16 {
    match (target, state, power) {
        (Target::QuickStop, _, _) => CW_QUICK_STOP,
        // Leave quick stop active and fault without resetting anything.
        (_, Some(Coarse::Estop | Coarse::Fault | Coarse::Init) | None, _) => CW_DISABLE_VOLTAGE,
        (Target::Disarmed, Some(_), _) => CW_SHUTDOWN,
        (Target::Enabled, Some(_), Some(p)) => controlword_for(p, Target::Enabled, false),
        // A common state without its statusword (not from this profile's
        // receive path): enable only what reports running.
        (Target::Enabled, Some(Coarse::Running), None) => CW_ENABLE_OPERATION,
        (Target::Enabled, Some(_), None) => CW_SHUTDOWN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PowerState as S;

    const ALL: [PowerState; 8] = [
        S::NotReadyToSwitchOn,
        S::SwitchOnDisabled,
        S::ReadyToSwitchOn,
        S::SwitchedOn,
        S::OperationEnabled,
        S::QuickStopActive,
        S::FaultReactionActive,
        S::Fault,
    ];

    #[test]
    fn statusword_patterns_decode_and_ignore_other_bits() {
        for s in ALL {
            assert_eq!(PowerState::from_statusword(s.statusword_bits()), Some(s));
            let noisy = s.statusword_bits() | SW_REMOTE | SW_TARGET_REACHED | SW_WARNING;
            let noisy = noisy | if s == S::SwitchOnDisabled { 0 } else { 0x10 };
            assert_eq!(PowerState::from_statusword(noisy), Some(s), "{s:?}");
        }
        // Typical values of real drives.
        assert_eq!(
            PowerState::from_statusword(0x0250),
            Some(S::SwitchOnDisabled)
        );
        assert_eq!(
            PowerState::from_statusword(0x0237),
            Some(S::OperationEnabled)
        );
        assert_eq!(PowerState::from_statusword(0x0218), Some(S::Fault));
        assert_eq!(
            PowerState::from_statusword(0x0001),
            None,
            "contradictory bits"
        );
    }

    /// Runs the sequencer against the drive-side transitions.
    fn settle(mut s: PowerState, target: Target, mut reset: bool) -> (PowerState, Vec<u16>) {
        let mut sent = Vec::new();
        let mut prev = 0;
        for _ in 0..10 {
            let cw = controlword_for(s, target, reset);
            reset = false;
            sent.push(cw);
            s = drive_transition(s, cw, prev);
            prev = cw;
        }
        (s, sent)
    }

    #[test]
    fn enable_walks_the_standard_sequence() {
        let (s, sent) = settle(S::SwitchOnDisabled, Target::Enabled, false);
        assert_eq!(s, S::OperationEnabled);
        assert_eq!(
            &sent[..3],
            &[CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION]
        );
    }

    #[test]
    fn disarmed_never_enables_operation_from_any_state() {
        for s0 in ALL {
            let (s, sent) = settle(s0, Target::Disarmed, false);
            assert!(!sent.contains(&CW_ENABLE_OPERATION), "{s0:?}");
            assert_ne!(s, S::OperationEnabled, "{s0:?}");
            if !s0.is_fault() && s0 != S::NotReadyToSwitchOn {
                assert_eq!(s, S::SwitchedOn, "{s0:?}");
            }
        }
    }

    #[test]
    fn a_fault_is_reset_only_on_request() {
        let (s, sent) = settle(S::Fault, Target::Enabled, false);
        assert_eq!(s, S::Fault, "no reset without a request");
        assert!(sent.iter().all(|&c| c & CW_FAULT_RESET == 0));
        let (s, sent) = settle(S::Fault, Target::Enabled, true);
        assert_eq!(sent[0], CW_FAULT_RESET);
        assert_eq!(s, S::OperationEnabled);
        // A held fault-reset bit is not an edge.
        assert_eq!(
            drive_transition(S::Fault, CW_FAULT_RESET, CW_FAULT_RESET),
            S::Fault
        );
    }

    /// Runs the host's controlword against the drive, which reports its
    /// state `lag` ticks late (as a TPDO after the next SYNC, or a drive
    /// whose transition takes time).
    fn settle_reported(mut s: PowerState, target: Target, lag: usize) -> (PowerState, Vec<u16>) {
        let mut sent = Vec::new();
        let mut seen = vec![s; lag + 1];
        let mut prev = 0;
        for _ in 0..12 * (lag + 1) {
            let r = seen[0];
            let cw = controlword(Some(r.driver_state()), Some(r), target);
            sent.push(cw);
            s = drive_transition(s, cw, prev);
            prev = cw;
            seen.remove(0);
            seen.push(s);
        }
        (s, sent)
    }

    #[test]
    fn the_host_enables_from_every_non_fault_state_and_never_resets_whatever_the_lag() {
        for lag in [0, 1, 3] {
            for s0 in ALL {
                let (s, sent) = settle_reported(s0, Target::Enabled, lag);
                assert!(sent.iter().all(|&c| c & CW_FAULT_RESET == 0), "{s0:?}");
                if s0.is_fault() || s0 == S::NotReadyToSwitchOn {
                    assert_eq!(s, s0, "a fault stays until reset");
                } else {
                    assert_eq!(s, S::OperationEnabled, "{s0:?} lag {lag}");
                }
                // Once enabled, never a step back while the report lags.
                let first = sent.iter().position(|&c| c == CW_ENABLE_OPERATION);
                if let Some(k) = first {
                    assert!(
                        sent[k..].iter().all(|&c| c == CW_ENABLE_OPERATION),
                        "{s0:?} lag {lag}: {sent:?}"
                    );
                }
                let (s, sent) = settle_reported(s0, Target::Disarmed, lag);
                assert!(!sent.contains(&CW_ENABLE_OPERATION), "{s0:?}");
                assert_ne!(s, S::OperationEnabled, "{s0:?}");
                let (s, _) = settle_reported(s0, Target::QuickStop, lag);
                assert_ne!(s, S::OperationEnabled, "{s0:?}");
            }
        }
        assert_eq!(controlword(None, None, Target::Enabled), CW_DISABLE_VOLTAGE);
        // Without a statusword, only a running report is enabled.
        let running = Some(Coarse::Running);
        assert_eq!(
            controlword(running, None, Target::Enabled),
            CW_ENABLE_OPERATION
        );
        let disarmed = Some(Coarse::Disarmed);
        assert_eq!(controlword(disarmed, None, Target::Enabled), CW_SHUTDOWN);
    }

    #[test]
    fn a_blind_three_step_cycle_would_kick_a_slow_drive_back_and_this_does_not() {
        // The drive reports two ticks late. Each controlword comes from the
        // report, so the drive walks 6 → 7 → 15 once and stays enabled.
        let (s, sent) = settle_reported(S::SwitchOnDisabled, Target::Enabled, 2);
        assert_eq!(s, S::OperationEnabled);
        let mut steps = sent.clone();
        steps.dedup();
        assert_eq!(
            steps,
            [CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION],
            "{sent:?}"
        );
    }

    #[test]
    fn quick_stop_from_operation_holds_and_from_lower_states_disables() {
        let (s, _) = settle(S::OperationEnabled, Target::QuickStop, false);
        assert_eq!(s, S::QuickStopActive);
        for s0 in [S::ReadyToSwitchOn, S::SwitchedOn] {
            assert_eq!(settle(s0, Target::QuickStop, false).0, S::SwitchOnDisabled);
        }
        // After the quick stop, start enables again via switch on disabled.
        let (s, sent) = settle(S::QuickStopActive, Target::Enabled, false);
        assert_eq!(sent[0], CW_DISABLE_VOLTAGE);
        assert_eq!(s, S::OperationEnabled);
    }
}
