//! The CAN link: regression tests through the daemon's public
//! pieces (the sensor hub, the control core, the codecs), with the drives
//! played frame by frame through the device codec.
//!
//! - alive counters: a repeated counter does not refresh the data (item 6);
//! - bus state: a warning after bus-off does not hide it (item 15; the
//!   error frames are injected into the decode path here, the socket side
//!   runs in the VM rig, tests/hil_can_link.rs);
//! - ODrive: a latched error is cleared by `start` (16), arming waits for
//!   the closed-loop heartbeat and faults after bounded retries (17), the
//!   frames other ODrive tools send decode (18).

// Test code: a failed unwrap is a failed test (helpers are not #[test] fns).
#![allow(clippy::unwrap_used)]

use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::control::{ControlCore, CoreConfig, TickIn, TickOut};
use phonotaxis::daemon::logic::sensors::SensorHub;
use phonotaxis::daemon::logic::state::{Faults, OperatorCommand as Op, RunState};
use phonotaxis::localize::Estimate;
use phonotaxis::protocol::can::{
    BusState, CAN_ERR_FLAG, CanConfig, CanProfile, DeviceCodec, DriverCommand, DriverState,
    DriverStatus, Frame, Inbound, ProfileKind, WheelSide, WireIrReading, errframe as ef,
    odrive as od,
};
use std::time::Duration;

fn odrive_can() -> CanConfig {
    CanConfig {
        profile: ProfileKind::Odrive,
        ..CanConfig::default()
    }
}

/// The daemon's core and hub on the ODrive profile, the axes played by
/// hand: `axis` is what both heartbeats say.
struct Bench {
    core: ControlCore,
    hub: SensorHub,
    dev: DeviceCodec,
    now: Time,
    counter: u8,
    axis: (DriverState, u32),
}

impl Bench {
    fn new() -> Bench {
        let can = odrive_can();
        Bench {
            core: ControlCore::new(
                CoreConfig::from_config(&Config::default()).unwrap(),
                CanProfile::from_config(&can).unwrap(),
                false,
            ),
            hub: SensorHub::new(CanProfile::from_config(&can).unwrap()),
            dev: DeviceCodec::from_config(&can).unwrap(),
            now: Time::ZERO,
            counter: 0,
            axis: (DriverState::Disarmed, 0),
        }
    }

    /// A bench whose axes armed after a `start` and ran for 200 ms.
    fn running() -> Bench {
        let mut b = Bench::new();
        b.tick(None);
        b.tick(Some(Op::Start));
        b.axis = (DriverState::Running, 0);
        for _ in 0..40 {
            b.tick(None);
        }
        b
    }

    /// Fresh encoder estimates, heartbeats (`self.axis`) and infrared.
    fn feed(&mut self) {
        self.counter = self.counter.wrapping_add(1);
        let t = self.now;
        for side in WheelSide::BOTH {
            let f = self.dev.encode_encoder(side, 0.0, 0.0, 0).unwrap();
            self.hub.on_frame(&f, t);
            let st = DriverStatus {
                state: self.axis.0,
                errors: self.axis.1,
                supply_v: None,
                temperature_c: None,
                counter: None,
                last_setpoint_counter: None,
                cia402_state: None,
            };
            let f = self.dev.encode_status(side, &st).unwrap();
            self.hub.on_frame(&f, t);
        }
        let f = self
            .dev
            .encode_ir(0, &[WireIrReading::NoTarget; 4], self.counter)
            .unwrap();
        self.hub.on_frame(&f, t);
    }

    fn tick(&mut self, cmd: Option<Op>) -> TickOut {
        self.feed();
        let snap = *self.hub.snapshot();
        let e = Estimate {
            t: self.now,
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
        let out = self.core.tick(TickIn {
            now: self.now,
            sensors: &snap,
            estimate: Some(&e),
            command: cmd,
            tx_failed: false,
            extra_faults: Faults::NONE,
        });
        self.now = self.now + Duration::from_millis(5);
        out
    }

    fn commands(&self, out: &TickOut) -> Vec<DriverCommand> {
        out.frames
            .as_slice()
            .iter()
            .filter_map(|f| self.dev.decode_command(f).unwrap())
            .collect()
    }
}

fn max_speed(cmds: &[DriverCommand]) -> f64 {
    cmds.iter()
        .map(|c| match c {
            DriverCommand::WheelVelocity { radps, .. } => radps.abs(),
            _ => 0.0,
        })
        .fold(0.0, f64::max)
}

fn count(cmds: &[DriverCommand], want: impl Fn(&DriverCommand) -> bool) -> usize {
    cmds.iter().filter(|c| want(c)).count()
}

fn closed_loop_request(c: &DriverCommand) -> bool {
    matches!(c, DriverCommand::AxisState { requested, .. } if *requested == od::AXIS_STATE_CLOSED_LOOP)
}

#[test]
fn odrive_motion_waits_for_the_closed_loop_heartbeat() {
    let mut b = Bench::new();
    b.tick(None);
    let out = b.tick(Some(Op::Start));
    assert_eq!(out.reply, Some(Ok(RunState::Running)));
    // The axes stay idle for 100 ms: no wheel command but zero.
    for _ in 0..20 {
        let out = b.tick(None);
        assert_eq!(max_speed(&b.commands(&out)), 0.0, "moved before arming");
    }
    b.axis = (DriverState::Running, 0);
    let mut moved = false;
    for _ in 0..100 {
        let out = b.tick(None);
        moved |= max_speed(&b.commands(&out)) > 0.0;
    }
    assert!(moved, "drives once the heartbeat confirms closed loop");
    assert_eq!(b.core.state(), RunState::Running);
}

#[test]
fn odrive_arming_is_retried_a_bounded_number_of_times_then_faults() {
    let mut b = Bench::new();
    b.tick(None);
    assert_eq!(b.tick(Some(Op::Start)).reply, Some(Ok(RunState::Running)));
    let mut requests = 0;
    let mut fault = None;
    // 3 s, far beyond the bounded retries (a few heartbeat periods each).
    for _ in 0..600 {
        let out = b.tick(None);
        let cmds = b.commands(&out);
        requests += count(&cmds, closed_loop_request);
        assert_eq!(max_speed(&cmds), 0.0);
        if out.status.state == RunState::Fault && fault.is_none() {
            fault = Some((b.now, out.status.latched));
        }
    }
    let (at, latched) = fault.expect("an axis that never arms is a fault");
    assert!(at < Time::from_secs_f64(1.5), "faulted late: {at:?}");
    assert!(
        latched.to_string().contains("closed-loop"),
        "the reason is given: {latched}"
    );
    // Two axes, a bounded number of requests each.
    assert!((2..=6).contains(&requests), "{requests} requests");
}

#[test]
fn odrive_an_armed_axis_that_drops_to_idle_is_a_fault() {
    let mut b = Bench::running();
    assert_eq!(b.core.state(), RunState::Running);
    b.axis = (DriverState::Disarmed, 0);
    let out = b.tick(None);
    assert_eq!(out.status.state, RunState::Fault);
    assert_eq!(max_speed(&b.commands(&out)), 0.0);
}

#[test]
fn odrive_start_clears_a_latched_error_and_the_next_start_arms() {
    let mut b = Bench::new();
    // Watchdog expired: the heartbeat carries the error, the axis is idle.
    b.axis = (DriverState::Fault, od::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED);
    b.tick(None);
    let out = b.tick(Some(Op::Start));
    assert!(out.reply.unwrap().is_err(), "refused while the error shows");
    let cmds = b.commands(&out);
    assert_eq!(
        count(&cmds, |c| matches!(c, DriverCommand::ClearErrors { .. })),
        2,
        "Clear_Errors to both axes: {cmds:?}"
    );
    assert_eq!(count(&cmds, closed_loop_request), 0, "clearing never arms");
    assert_eq!(max_speed(&cmds), 0.0);
    // Only on request: the next ticks send no more Clear_Errors.
    let out = b.tick(None);
    assert_eq!(
        count(&b.commands(&out), |c| matches!(
            c,
            DriverCommand::ClearErrors { .. }
        )),
        0
    );
    b.axis = (DriverState::Disarmed, 0);
    b.tick(None);
    assert_eq!(b.tick(Some(Op::Start)).reply, Some(Ok(RunState::Running)));
}

#[test]
fn odrive_estop_then_start_recovers_without_relatching() {
    let mut b = Bench::running();
    let out = b.tick(Some(Op::EStop));
    let is_estop = |c: &DriverCommand| matches!(c, DriverCommand::Estop { .. });
    assert_eq!(count(&b.commands(&out), is_estop), 2);
    b.axis = (DriverState::Estop, od::AXIS_ERROR_ESTOP_REQUESTED);
    b.tick(None);
    let out = b.tick(Some(Op::Start));
    assert!(out.reply.unwrap().is_err());
    assert_eq!(
        count(&b.commands(&out), |c| matches!(
            c,
            DriverCommand::ClearErrors { .. }
        )),
        2
    );
    // The estop is not sent again after the operator cleared it.
    b.axis = (DriverState::Disarmed, 0);
    for _ in 0..5 {
        let out = b.tick(None);
        assert_eq!(count(&b.commands(&out), is_estop), 0);
        assert_eq!(max_speed(&b.commands(&out)), 0.0);
    }
    assert_eq!(
        b.core.state(),
        RunState::EStop,
        "still latched in the daemon"
    );
    let out = b.tick(Some(Op::Start));
    assert_eq!(out.reply, Some(Ok(RunState::Running)));
    let mut requested = count(&b.commands(&out), closed_loop_request);
    for _ in 0..10 {
        let out = b.tick(None);
        requested += count(&b.commands(&out), closed_loop_request);
    }
    assert_eq!(requested, 2, "arms both axes again");
    // A new estop is sent again.
    let out = b.tick(Some(Op::EStop));
    assert_eq!(count(&b.commands(&out), is_estop), 2);
}

#[test]
fn repeated_alive_counters_age_like_silence() {
    let c = CanConfig::default();
    let mut hub = SensorHub::new(CanProfile::from_config(&c).unwrap());
    let dev = DeviceCodec::from_config(&c).unwrap();
    let ms = |n: u64| Time::from_nanos(n * 1_000_000);
    // A stuck node: the same encoder, status and IR frame every 10 ms.
    let enc = dev.encode_encoder(WheelSide::Left, 0.5, 1.0, 4).unwrap();
    let st = dev
        .encode_status(
            WheelSide::Left,
            &DriverStatus {
                state: DriverState::Running,
                errors: 0,
                supply_v: Some(24.0),
                temperature_c: Some(30.0),
                counter: Some(4),
                last_setpoint_counter: Some(0),
                cia402_state: None,
            },
        )
        .unwrap();
    let ir = dev.encode_ir(0, &[WireIrReading::NoTarget; 4], 4).unwrap();
    for k in 0..50 {
        for f in [&enc, &st, &ir] {
            hub.on_frame(f, ms(10 * k));
        }
    }
    let s = hub.snapshot();
    assert_eq!(s.encoders[0].unwrap().t, ms(0), "encoder never refreshed");
    assert_eq!(s.drivers[0].unwrap().t, ms(0), "status never refreshed");
    assert_eq!(s.oldest_ir(4), Some(ms(0)), "infrared never refreshed");
}

#[test]
fn a_warning_frame_after_bus_off_does_not_hide_it() {
    let mut hub = SensorHub::new(CanProfile::from_config(&CanConfig::default()).unwrap());
    let err = |classes: u32, d1: u8| Frame {
        id: CAN_ERR_FLAG | classes,
        len: 8,
        data: [0, d1, 0, 0, 0, 0, 0, 0],
    };
    hub.on_frame(&err(ef::CAN_ERR_BUSOFF, 0), Time::ZERO);
    hub.on_frame(
        &err(ef::CAN_ERR_CRTL, ef::CAN_ERR_CRTL_RX_WARNING),
        Time::ZERO,
    );
    assert_eq!(hub.snapshot().bus, BusState::BusOff);
    hub.on_frame(&err(ef::CAN_ERR_RESTARTED, 0), Time::ZERO);
    assert_eq!(hub.snapshot().bus, BusState::ErrorActive);
}

#[test]
fn eight_byte_odrive_commands_and_new_axis_states_decode() {
    let c = odrive_can();
    let dev = DeviceCodec::from_config(&c).unwrap();
    // Set_Axis_State as ODrive's DBC declares it: 8 bytes.
    let f = Frame::standard(
        od::can_id(1, od::CMD_SET_AXIS_STATE),
        &[8, 0, 0, 0, 0, 0, 0, 0],
    )
    .unwrap();
    assert_eq!(
        dev.decode_command(&f),
        Ok(Some(DriverCommand::AxisState {
            side: WheelSide::Left,
            requested: 8
        }))
    );
    let f = Frame::standard(od::can_id(2, od::CMD_ESTOP), &[0; 8]).unwrap();
    assert_eq!(
        dev.decode_command(&f),
        Ok(Some(DriverCommand::Estop {
            side: WheelSide::Right
        }))
    );
    // A heartbeat with an axis state this firmware table does not know.
    let host = CanProfile::from_config(&c).unwrap();
    let f = Frame::standard(od::can_id(1, od::CMD_HEARTBEAT), &[0, 0, 0, 0, 20, 0, 0, 0]).unwrap();
    let Ok(Some(Inbound::Status { status, .. })) = host.decode_inbound(&f) else {
        panic!("a heartbeat with Axis_State 20 is a heartbeat")
    };
    assert_eq!(status.state, DriverState::Init, "not ready, not an error");
}
