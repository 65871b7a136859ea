//! The values the CAN codecs exchange with their callers, independent of the
//! profile on the wire.
//!
//! Units are SI at this boundary: wheel angular velocity in rad/s (positive
//! drives the robot forward, REP-103), wheel angle in rad, distances in mm
//! only where the wire carries integers ([`WireIrReading`]) with an `_m` accessor.
//! Wheel values here are always in the *wheel* frame: the per-wheel direction
//! sign and gear ratio from the config are applied by the codecs.

use super::errframe::BusErrors;
use super::frame::Frame;

/// Which wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WheelSide {
    /// The left wheel (positive y).
    Left,
    /// The right wheel.
    Right,
}

impl WheelSide {
    /// Both sides, left first.
    pub const BOTH: [WheelSide; 2] = [WheelSide::Left, WheelSide::Right];

    /// `"left"` or `"right"`.
    pub(crate) const fn name(self) -> &'static str {
        match self {
            WheelSide::Left => "left",
            WheelSide::Right => "right",
        }
    }
}

/// What the daemon asks of the drivers; the mode field of the setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum WireMode {
    /// Bridge off or holding zero; velocities are zero on the wire. A driver
    /// arms only on a `Disarmed` → `Velocity` edge.
    #[default]
    Disarmed = 0,
    /// Track the commanded wheel velocities.
    Velocity = 1,
    /// Brake to zero at once and latch until a `Disarmed` frame arrives.
    Estop = 2,
}

impl WireMode {
    /// The variant's name (`"Disarmed"`, `"Velocity"`, `"Estop"`), as the
    /// recordings write it and replay compares it.
    pub(crate) const fn name(self) -> &'static str {
        match self {
            WireMode::Disarmed => "Disarmed",
            WireMode::Velocity => "Velocity",
            WireMode::Estop => "Estop",
        }
    }

    /// The wire code, or `None` for a reserved value.
    pub(crate) const fn from_code(code: u8) -> Option<WireMode> {
        match code {
            0 => Some(WireMode::Disarmed),
            1 => Some(WireMode::Velocity),
            2 => Some(WireMode::Estop),
            _ => None,
        }
    }
}

/// One infrared distance reading as it travels on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WireIrReading {
    /// A target at this distance, in millimetres (0–4000).
    Distance {
        /// Distance in mm.
        mm: u16,
    },
    /// Something is closer than the sensor's minimum range: treat as an
    /// obstacle at (or inside) the minimum range.
    TooClose,
    /// Nothing within range.
    NoTarget,
    /// The sensor reports a fault (or is not connected).
    Fault,
}

impl WireIrReading {
    /// Largest distance the wire carries, mm.
    pub(crate) const MAX_MM: u16 = 4000;

    /// The distance in metres, if this is a distance.
    pub fn distance_m(self) -> Option<f64> {
        match self {
            WireIrReading::Distance { mm } => Some(f64::from(mm) / 1000.0),
            _ => None,
        }
    }
}

/// Driver state as reported in its status/heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriverState {
    /// Booting, calibrating or otherwise not ready.
    Init,
    /// Ready but not driving.
    Disarmed,
    /// Tracking velocity setpoints.
    Running,
    /// Latched emergency stop.
    Estop,
    /// Faulted; see the error flags.
    Fault,
}

impl DriverState {
    /// The `phonotaxis` wire code.
    pub const fn code(self) -> u8 {
        match self {
            DriverState::Init => 0,
            DriverState::Disarmed => 1,
            DriverState::Running => 2,
            DriverState::Estop => 3,
            DriverState::Fault => 4,
        }
    }

    /// From a `phonotaxis` wire code; `None` when reserved.
    pub(crate) const fn from_code(code: u8) -> Option<DriverState> {
        match code {
            0 => Some(DriverState::Init),
            1 => Some(DriverState::Disarmed),
            2 => Some(DriverState::Running),
            3 => Some(DriverState::Estop),
            4 => Some(DriverState::Fault),
            _ => None,
        }
    }
}

/// A driver's status/heartbeat, common to the profiles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverStatus {
    /// State machine of the driver.
    pub state: DriverState,
    /// Error flags: [`super::phonotaxis::status_flags`] in our profile,
    /// ODrive's `Axis_Error` word in the `odrive` profile.
    pub errors: u32,
    /// Supply voltage, V (our profile only; `None` when not reported).
    pub supply_v: Option<f32>,
    /// Driver temperature, °C (our profile only; `None` when not reported).
    pub temperature_c: Option<f32>,
    /// Alive counter of the status message (our profile only).
    pub counter: Option<u8>,
    /// Alive counter of the last setpoint the driver accepted (our profile
    /// only): lets the daemon see its setpoints arrive.
    pub last_setpoint_counter: Option<u8>,
    /// The CiA 402 power state its statusword reported (`cia402` only):
    /// which of the three disarmed states the drive is in, so the host
    /// sends the controlword for that state ([`cia402::power::controlword`]).
    ///
    /// [`cia402::power::controlword`]: super::cia402::power::controlword
    pub cia402_state: Option<super::cia402::power::PowerState>,
}

impl DriverStatus {
    /// A status that carries only a state and an error word, as the
    /// profiles without telemetry or alive counters report it (an ODrive
    /// heartbeat, a CiA 402 statusword) and as the simulator states it.
    pub fn state_only(state: DriverState, errors: u32) -> Self {
        DriverStatus {
            state,
            errors,
            supply_v: None,
            temperature_c: None,
            counter: None,
            last_setpoint_counter: None,
            cia402_state: None,
        }
    }
}

/// Encoder feedback of one wheel, in the wheel frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderFeedback {
    /// Wheel angle, rad. In our profile it comes from the wrapping 32-bit
    /// count and so wraps with it (after 2^31 counts); use
    /// [`EncoderFeedback::counts`] with `wrapping_sub` for increments.
    pub position_rad: f64,
    /// Wheel angular velocity, rad/s.
    pub velocity_radps: f64,
    /// The raw quadrature count in the wheel frame (our profile only).
    pub counts: Option<i32>,
    /// Alive counter (our profile only).
    pub counter: Option<u8>,
}

/// Infrared readings from one frame of the sensor node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IrFrame {
    /// Which IR frame (0 carries sensors 0–3, 1 carries 4–7, …).
    pub frame_index: u8,
    /// Index of the sensor in `readings[0]` (`4 * frame_index`).
    pub first_sensor: u8,
    /// Up to four readings; only the first `count` belong to configured
    /// sensors.
    pub readings: [WireIrReading; 4],
    /// How many of `readings` are configured sensors (1–4).
    pub count: u8,
    /// Alive counter.
    pub counter: u8,
}

impl IrFrame {
    /// The readings of configured sensors.
    pub fn sensors(&self) -> &[WireIrReading] {
        &self.readings[..usize::from(self.count).min(4)]
    }
}

/// A decoded frame addressed to the daemon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inbound {
    /// Encoder feedback of one wheel.
    Encoder {
        /// Which wheel.
        side: WheelSide,
        /// The feedback.
        feedback: EncoderFeedback,
    },
    /// Status/heartbeat of one wheel's driver.
    Status {
        /// Which wheel.
        side: WheelSide,
        /// The status.
        status: DriverStatus,
    },
    /// Infrared readings.
    Ir(IrFrame),
    /// A Linux error frame: controller, bus and transceiver events.
    BusError(BusErrors),
    /// A CANopen heartbeat of a wheel's node in the operational state
    /// (`cia402`); any other NMT state arrives as a `Status` in `Init`.
    Heartbeat {
        /// Which wheel.
        side: WheelSide,
    },
    /// A CANopen emergency message of a wheel's drive (`cia402`).
    Emcy {
        /// Which wheel.
        side: WheelSide,
        /// Emergency error code (0 = error reset).
        error_code: u16,
        /// Error register 0x1001.
        error_register: u8,
        /// Manufacturer-specific error field.
        manufacturer: [u8; 5],
    },
}

/// A decoded frame addressed to the drivers (what `sim-node` receives).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriverCommand {
    /// Both wheels at once (`phonotaxis` profile), in the wheel frame.
    Setpoint {
        /// Requested mode.
        mode: WireMode,
        /// Left wheel angular velocity, rad/s.
        left_radps: f64,
        /// Right wheel angular velocity, rad/s.
        right_radps: f64,
        /// Alive counter.
        counter: u8,
    },
    /// One wheel's velocity (ODrive `Set_Input_Vel`), in the wheel frame.
    WheelVelocity {
        /// Which wheel.
        side: WheelSide,
        /// Wheel angular velocity, rad/s.
        radps: f64,
        /// Torque feed-forward as sent, N·m at the motor.
        torque_ff_nm: f32,
    },
    /// ODrive `Set_Axis_State`.
    AxisState {
        /// Which wheel.
        side: WheelSide,
        /// Requested ODrive axis state (1 idle, 8 closed loop, …).
        requested: u32,
    },
    /// ODrive `Set_Controller_Mode`.
    ControllerMode {
        /// Which wheel.
        side: WheelSide,
        /// ODrive control mode (2 = velocity).
        control_mode: u32,
        /// ODrive input mode (1 = passthrough).
        input_mode: u32,
    },
    /// ODrive `Clear_Errors`.
    ClearErrors {
        /// Which wheel.
        side: WheelSide,
    },
    /// ODrive `Estop`.
    Estop {
        /// Which wheel.
        side: WheelSide,
    },
}

/// A change of drive state that some profiles need as explicit commands.
/// The `phonotaxis` profile carries it in the setpoint's mode field and
/// emits no frames for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Before the first `Velocity` setpoint after `start`.
    Arm,
    /// The arm request again, when the drivers did not confirm it.
    RetryArm,
    /// After `stop`, `estop` or a fault.
    Disarm,
    /// Clear the drivers' latched errors (operator `start` refused for a
    /// driver error); never arms.
    ClearErrors,
}

/// Capacity of a [`FrameBatch`].
pub const BATCH_CAPACITY: usize = 8;

/// A fixed-capacity list of frames to send, in order (no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameBatch {
    frames: [Frame; BATCH_CAPACITY],
    len: usize,
}

/// The frames of one setpoint: one in the `phonotaxis` profile, two in
/// `odrive`.
pub type SetpointFrames = FrameBatch;

impl FrameBatch {
    /// Appends a frame. The codecs never exceed the capacity; a call beyond
    /// it is a bug and is ignored (debug builds assert).
    pub(crate) fn push(&mut self, f: Frame) {
        debug_assert!(self.len < BATCH_CAPACITY, "FrameBatch overflow");
        if let Some(slot) = self.frames.get_mut(self.len) {
            *slot = f;
            self.len += 1;
        }
    }

    /// Appends every frame of `other` (the same capacity rule as
    /// [`Self::push`]).
    pub(crate) fn append(&mut self, other: &FrameBatch) {
        for f in other.as_slice() {
            self.push(*f);
        }
    }

    /// The frames.
    pub fn as_slice(&self) -> &[Frame] {
        &self.frames[..self.len]
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl<'a> IntoIterator for &'a FrameBatch {
    type Item = &'a Frame;
    type IntoIter = std::slice::Iter<'a, Frame>;
    fn into_iter(self) -> Self::IntoIter {
        self.as_slice().iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wire_mode_is_named_as_recordings_have_always_named_it() {
        // Recordings made before `name` existed carry the `Debug` form.
        for m in [WireMode::Disarmed, WireMode::Velocity, WireMode::Estop] {
            assert_eq!(m.name(), format!("{m:?}"));
        }
    }
}
