//! The sensor state the CAN receive thread assembles from frames. Pure.
//!
//! Purpose: turn a stream of timestamped frames into one `Copy` snapshot of
//! the newest infrared readings, encoder feedback, driver statuses and bus
//! state, each with the time it arrived, so the control thread can read it
//! through a triple buffer and judge every age against its own clock.
//!
//! Algorithm: `SensorHub::on_frame` decodes with the configured profile.
//! Frames not addressed to us are counted and ignored; a malformed frame on
//! one of our identifiers is counted and remembered (the reporter logs it,
//! rate-limited) and changes nothing else — a bad frame is never mistaken
//! for data. Error frames drive the bus state ([`BusState::after`]):
//! bus-off and error-passive are faults; bus-off is left only when the
//! controller reports itself restarted or error-active, or the interface is
//! reopened — a later warning-only frame does not hide it.
//!
//! Alive counters (docs/can-protocol.md): every sender's counter is tracked
//! per stream (each wheel's encoder and status, each IR frame) with an
//! [`AliveMonitor`]. A frame whose counter repeats the previous one is a
//! stuck or replaying sender: it is counted and does **not** refresh the
//! value or its arrival time, so a frozen counter ages into the same
//! timeout as silence. A gap (lost frames) is accepted. ODrive frames carry
//! no counter; only their age is checked.
//!
//! Invariants: no allocation, no clock; a snapshot only ever holds values
//! that decoded cleanly and, where the wire has a counter, advanced it.

use crate::clock::Time;
use crate::protocol::can::{
    AliveMonitor, AliveStatus, BusState, CanProfile, DecodeError, DriverStatus, EncoderFeedback,
    Frame, Inbound, MAX_IR_SENSORS, WheelSide, WireIrReading,
};

const N_IR: usize = MAX_IR_SENSORS as usize;
const N_IR_FRAMES: usize = N_IR.div_ceil(4);

/// A value with the time it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// Arrival time on the daemon's clock.
    pub t: Time,
}

/// The newest state of every sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSnapshot {
    /// Infrared readings by sensor index (`robot.ir_sensors`).
    pub ir: [Option<Stamped<WireIrReading>>; N_IR],
    /// Encoder feedback, `[left, right]`.
    pub encoders: [Option<Stamped<EncoderFeedback>>; 2],
    /// Driver status/heartbeat, `[left, right]`.
    pub drivers: [Option<Stamped<DriverStatus>>; 2],
    /// Controller state from error frames (error-active until told otherwise).
    pub bus: BusState,
    /// Whether the interface is down (set by the receive thread).
    pub link_down: bool,
    /// Frames decoded into a snapshot field.
    pub frames_used: u64,
    /// Arrival time of the newest such frame.
    pub newest_t: Option<Time>,
    /// Frames not addressed to us.
    pub frames_ignored: u64,
    /// Malformed frames on our identifiers.
    pub frames_rejected: u64,
    /// Frames that repeated their sender's previous alive counter (stuck or
    /// replayed): not used.
    pub frames_repeated: u64,
    /// The last rejection, with its identifier.
    pub last_rejection: Option<(u32, DecodeError)>,
    /// Arrival of each wheel node's last operational CANopen heartbeat
    /// (`cia402`; `None` in the other profiles, whose status frame is the
    /// heartbeat).
    pub heartbeats: [Option<Time>; 2],
    /// CANopen emergency messages per wheel (`cia402`).
    pub emcy: [EmcySeen; 2],
    /// Why the last CiA 402 boot failed (cleared by a successful boot).
    pub boot_failure: Option<crate::protocol::can::cia402::CanopenError>,
}

/// The emergency messages of one wheel's drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmcySeen {
    /// Messages received.
    pub count: u32,
    /// The last one: error code, error register, manufacturer field.
    pub last: Option<(u16, u8, [u8; 5])>,
    /// Arrival of the last one.
    pub t: Option<Time>,
}

impl Default for SensorSnapshot {
    fn default() -> Self {
        SensorSnapshot {
            ir: [None; N_IR],
            encoders: [None; 2],
            drivers: [None; 2],
            bus: BusState::ErrorActive,
            link_down: false,
            frames_used: 0,
            newest_t: None,
            frames_ignored: 0,
            frames_rejected: 0,
            frames_repeated: 0,
            last_rejection: None,
            heartbeats: [None; 2],
            emcy: [EmcySeen::default(); 2],
            boot_failure: None,
        }
    }
}

impl SensorSnapshot {
    /// The oldest arrival time among the first `count` infrared sensors, or
    /// `None` when one of them has never reported.
    pub fn oldest_ir(&self, count: usize) -> Option<Time> {
        self.ir[..count.min(N_IR)]
            .iter()
            .try_fold(None::<Time>, |acc, s| {
                let t = s.as_ref()?.t;
                Some(Some(acc.map_or(t, |a| a.min(t))))
            })
            .flatten()
    }
}

/// What happened to one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameOutcome {
    /// Decoded into the snapshot.
    Used,
    /// Not ours.
    Ignored,
    /// Malformed on one of our identifiers.
    Rejected(DecodeError),
    /// Well-formed, but its alive counter repeats the previous one: stale.
    Repeated,
    /// An error frame changed the bus state.
    Bus,
}

/// Builds [`SensorSnapshot`]s from frames.
#[derive(Debug, Clone)]
pub struct SensorHub {
    profile: CanProfile,
    snap: SensorSnapshot,
    alive_encoder: [AliveMonitor; 2],
    alive_status: [AliveMonitor; 2],
    alive_ir: [AliveMonitor; N_IR_FRAMES],
}

/// Whether a frame with `counter` (if its wire has one) is new.
fn advances(m: &mut AliveMonitor, counter: Option<u8>) -> bool {
    counter.is_none_or(|c| m.observe(c) != AliveStatus::Repeated)
}

fn index(side: WheelSide) -> usize {
    match side {
        WheelSide::Left => 0,
        WheelSide::Right => 1,
    }
}

impl SensorHub {
    /// A hub decoding with `profile` (its encoder side is not used).
    pub fn new(profile: CanProfile) -> Self {
        SensorHub {
            profile,
            snap: SensorSnapshot::default(),
            alive_encoder: [AliveMonitor::new(); 2],
            alive_status: [AliveMonitor::new(); 2],
            alive_ir: [AliveMonitor::new(); N_IR_FRAMES],
        }
    }

    /// The current snapshot.
    pub fn snapshot(&self) -> &SensorSnapshot {
        &self.snap
    }

    /// The profile the hub decodes with.
    pub fn profile(&self) -> &CanProfile {
        &self.profile
    }

    /// Records the outcome of a CiA 402 boot (`None`: succeeded).
    pub(crate) fn set_boot_failure(
        &mut self,
        e: Option<crate::protocol::can::cia402::CanopenError>,
    ) {
        self.snap.boot_failure = e;
    }

    /// Marks the interface down or up again (a reopened link starts
    /// error-active).
    pub(crate) fn set_link_down(&mut self, down: bool) {
        if self.snap.link_down && !down {
            self.snap.bus = BusState::ErrorActive;
        }
        self.snap.link_down = down;
    }

    /// Takes one frame that arrived at `t`.
    pub fn on_frame(&mut self, f: &Frame, t: Time) -> FrameOutcome {
        let s = &mut self.snap;
        match self.profile.decode_inbound(f) {
            Ok(None) => {
                s.frames_ignored += 1;
                FrameOutcome::Ignored
            }
            Err(e) => {
                s.frames_rejected += 1;
                s.last_rejection = Some((f.id, e));
                FrameOutcome::Rejected(e)
            }
            Ok(Some(msg)) => {
                let fresh = match msg {
                    Inbound::Encoder { side, feedback } => {
                        let i = index(side);
                        let new = advances(&mut self.alive_encoder[i], feedback.counter);
                        if new {
                            s.encoders[i] = Some(Stamped { value: feedback, t });
                        }
                        new
                    }
                    Inbound::Status { side, status } => {
                        let i = index(side);
                        let new = advances(&mut self.alive_status[i], status.counter);
                        if new {
                            s.drivers[i] = Some(Stamped { value: status, t });
                        }
                        new
                    }
                    Inbound::Ir(frame) => {
                        let monitor = self.alive_ir.get_mut(usize::from(frame.frame_index));
                        let new = monitor.is_none_or(|m| advances(m, Some(frame.counter)));
                        if new {
                            let first = usize::from(frame.first_sensor);
                            for (k, r) in frame.sensors().iter().enumerate() {
                                if let Some(slot) = s.ir.get_mut(first + k) {
                                    *slot = Some(Stamped { value: *r, t });
                                }
                            }
                        }
                        new
                    }
                    Inbound::BusError(e) => {
                        s.bus = s.bus.after(&e);
                        return FrameOutcome::Bus;
                    }
                    Inbound::Heartbeat { side } => {
                        s.heartbeats[index(side)] = Some(t);
                        true
                    }
                    Inbound::Emcy {
                        side,
                        error_code,
                        error_register,
                        manufacturer,
                    } => {
                        let e = &mut s.emcy[index(side)];
                        e.count = e.count.saturating_add(1);
                        e.last = Some((error_code, error_register, manufacturer));
                        e.t = Some(t);
                        true
                    }
                };
                if !fresh {
                    s.frames_repeated += 1;
                    return FrameOutcome::Repeated;
                }
                s.frames_used += 1;
                s.newest_t = Some(s.newest_t.map_or(t, |n| n.max(t)));
                FrameOutcome::Used
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::can::{CanConfig, DeviceCodec, DriverState};

    fn hub() -> (SensorHub, DeviceCodec) {
        let c = CanConfig::default();
        (
            SensorHub::new(CanProfile::from_config(&c).unwrap()),
            DeviceCodec::from_config(&c).unwrap(),
        )
    }

    #[test]
    fn frames_from_the_devices_fill_the_snapshot_with_their_times() {
        let (mut hub, dev) = hub();
        let t = Time::from_nanos(5);
        let enc = dev.encode_encoder(WheelSide::Right, 1.0, 2.0, 3).unwrap();
        assert_eq!(hub.on_frame(&enc, t), FrameOutcome::Used);
        let got = hub.snapshot().encoders[1].unwrap();
        assert_eq!(got.t, t);
        assert!((got.value.velocity_radps - 2.0).abs() < 0.01);
        assert!(hub.snapshot().encoders[0].is_none());

        let readings = [
            WireIrReading::Distance { mm: 300 },
            WireIrReading::NoTarget,
            WireIrReading::TooClose,
            WireIrReading::Fault,
        ];
        let f = dev.encode_ir(0, &readings, 1).unwrap();
        assert_eq!(hub.on_frame(&f, Time::from_nanos(9)), FrameOutcome::Used);
        let s = hub.snapshot();
        assert_eq!(s.ir[0].unwrap().value, WireIrReading::Distance { mm: 300 });
        assert_eq!(s.ir[3].unwrap().value, WireIrReading::Fault);
        assert_eq!(s.oldest_ir(4), Some(Time::from_nanos(9)));
        assert_eq!(s.oldest_ir(5), None, "sensor 4 never reported");
    }

    #[test]
    fn malformed_and_foreign_frames_change_nothing_but_counters() {
        let (mut hub, dev) = hub();
        let status = DriverStatus {
            state: DriverState::Running,
            errors: 0,
            supply_v: Some(24.0),
            temperature_c: Some(30.0),
            counter: Some(1),
            last_setpoint_counter: Some(0),
            cia402_state: None,
        };
        let good = dev.encode_status(WheelSide::Left, &status).unwrap();
        // Same identifier, wrong length.
        let mut bad = good;
        bad.len = 3;
        let before = *hub.snapshot();
        assert!(matches!(
            hub.on_frame(&bad, Time::ZERO),
            FrameOutcome::Rejected(_)
        ));
        let foreign = Frame::standard(0x7A5, &[1, 2, 3]).unwrap();
        assert_eq!(hub.on_frame(&foreign, Time::ZERO), FrameOutcome::Ignored);
        let after = hub.snapshot();
        assert_eq!(after.drivers, before.drivers);
        assert_eq!(after.frames_rejected, 1);
        assert_eq!(after.frames_ignored, 1);
        assert_eq!(after.last_rejection.map(|r| r.0), Some(good.id));
        assert_eq!(hub.on_frame(&good, Time::ZERO), FrameOutcome::Used);
        assert_eq!(
            hub.snapshot().drivers[0].unwrap().value.state,
            DriverState::Running
        );
    }

    #[test]
    fn a_repeated_alive_counter_does_not_refresh_the_data() {
        let (mut hub, dev) = hub();
        let ms = |n: u64| Time::from_nanos(n * 1_000_000);
        let enc = dev.encode_encoder(WheelSide::Left, 1.0, 2.0, 7).unwrap();
        assert_eq!(hub.on_frame(&enc, ms(0)), FrameOutcome::Used);
        // A stuck node resends the same frame: counter 7 again.
        assert_eq!(hub.on_frame(&enc, ms(50)), FrameOutcome::Repeated);
        assert_eq!(hub.snapshot().encoders[0].unwrap().t, ms(0), "still old");
        let ir = dev.encode_ir(0, &[WireIrReading::NoTarget; 4], 3).unwrap();
        assert_eq!(hub.on_frame(&ir, ms(10)), FrameOutcome::Used);
        assert_eq!(hub.on_frame(&ir, ms(60)), FrameOutcome::Repeated);
        assert_eq!(hub.snapshot().oldest_ir(4), Some(ms(10)));
        let st = DriverStatus {
            state: DriverState::Running,
            errors: 0,
            supply_v: None,
            temperature_c: None,
            counter: Some(9),
            last_setpoint_counter: Some(0),
            cia402_state: None,
        };
        let f = dev.encode_status(WheelSide::Right, &st).unwrap();
        assert_eq!(hub.on_frame(&f, ms(20)), FrameOutcome::Used);
        assert_eq!(hub.on_frame(&f, ms(70)), FrameOutcome::Repeated);
        assert_eq!(hub.snapshot().drivers[1].unwrap().t, ms(20));
        assert_eq!(hub.snapshot().frames_repeated, 3);
        // The next counter (and a gap: lost frames) refresh again.
        let enc = dev.encode_encoder(WheelSide::Left, 1.0, 2.0, 9).unwrap();
        assert_eq!(hub.on_frame(&enc, ms(80)), FrameOutcome::Used);
        assert_eq!(hub.snapshot().encoders[0].unwrap().t, ms(80));
        // Streams are independent: the right encoder has its own counter.
        let right = dev.encode_encoder(WheelSide::Right, 1.0, 2.0, 9).unwrap();
        assert_eq!(hub.on_frame(&right, ms(81)), FrameOutcome::Used);
    }

    #[test]
    fn odrive_frames_without_counters_always_refresh() {
        let c = CanConfig {
            profile: crate::protocol::can::ProfileKind::Odrive,
            ..CanConfig::default()
        };
        let mut hub = SensorHub::new(CanProfile::from_config(&c).unwrap());
        let dev = DeviceCodec::from_config(&c).unwrap();
        let enc = dev.encode_encoder(WheelSide::Left, 1.0, 0.0, 0).unwrap();
        assert_eq!(hub.on_frame(&enc, Time::from_nanos(1)), FrameOutcome::Used);
        assert_eq!(hub.on_frame(&enc, Time::from_nanos(2)), FrameOutcome::Used);
        assert_eq!(hub.snapshot().encoders[0].unwrap().t, Time::from_nanos(2));
    }

    #[test]
    fn a_warning_frame_after_bus_off_keeps_bus_off() {
        use crate::protocol::can::errframe as ef;
        let (mut hub, _) = hub();
        let err = |classes: u32, d1: u8| Frame {
            id: crate::protocol::can::CAN_ERR_FLAG | classes,
            len: 8,
            data: [0, d1, 0, 0, 0, 0, 0, 0],
        };
        hub.on_frame(&err(ef::CAN_ERR_BUSOFF, 0), Time::ZERO);
        assert_eq!(hub.snapshot().bus, BusState::BusOff);
        let warn = err(ef::CAN_ERR_CRTL, ef::CAN_ERR_CRTL_TX_WARNING);
        assert_eq!(hub.on_frame(&warn, Time::ZERO), FrameOutcome::Bus);
        assert_eq!(hub.snapshot().bus, BusState::BusOff);
        hub.on_frame(&err(ef::CAN_ERR_RESTARTED, 0), Time::ZERO);
        assert_eq!(hub.snapshot().bus, BusState::ErrorActive);
        // Reopening the interface also starts error-active.
        hub.on_frame(&err(ef::CAN_ERR_BUSOFF, 0), Time::ZERO);
        hub.set_link_down(true);
        hub.set_link_down(false);
        assert_eq!(hub.snapshot().bus, BusState::ErrorActive);
    }

    #[test]
    fn error_frames_drive_the_bus_state() {
        let (mut hub, _) = hub();
        // linux/can/error.h: CAN_ERR_BUSOFF in the id, no data needed.
        let busoff = Frame {
            id: crate::protocol::can::CAN_ERR_FLAG | 0x40,
            len: 8,
            data: [0; 8],
        };
        assert_eq!(hub.on_frame(&busoff, Time::ZERO), FrameOutcome::Bus);
        assert_eq!(hub.snapshot().bus, BusState::BusOff);
        // CAN_ERR_RESTARTED.
        let restarted = Frame {
            id: crate::protocol::can::CAN_ERR_FLAG | 0x100,
            len: 8,
            data: [0; 8],
        };
        hub.on_frame(&restarted, Time::ZERO);
        assert_eq!(hub.snapshot().bus, BusState::ErrorActive);
    }
}
