//! The control thread with the in-process backend and a mock clock:
//! timeouts, fault and recovery, stop ramps, shutdown, timing statistics.
//! The test thread plays the drivers and the infrared node and steps the
//! clock one period at a time.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use phonotaxis::clock::{Clock, MockClock, MockMode, Time};
use phonotaxis::config::Config;
use phonotaxis::daemon::adapters::can::{CanTx, MemoryBus, MemoryRx};
use phonotaxis::daemon::adapters::notify::Notifier;
use phonotaxis::daemon::logic::control::{ControlCore, ControlStatus, CoreConfig};
use phonotaxis::daemon::logic::sensors::{SensorHub, SensorSnapshot};
use phonotaxis::daemon::logic::state::{OperatorCommand, RunState};
use phonotaxis::daemon::threads::control_loop::{
    CommandMsg, ControlPorts, LoopStats, ReplyMsg, run_control,
};
use phonotaxis::localize::Estimate;
use phonotaxis::protocol::can::{
    CanConfig, CanProfile, DeviceCodec, DriverCommand, DriverState, DriverStatus, WheelSide,
    WireIrReading, WireMode,
};
use phonotaxis::rt::alloc_count::count_allocations;
use phonotaxis::rt::{latest, mailbox};

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

struct Rig {
    clock: Arc<MockClock>,
    stats: Arc<LoopStats>,
    shutdown: Arc<AtomicBool>,
    bus: MemoryRx,
    hub: SensorHub,
    dev: DeviceCodec,
    sensors: latest::Writer<SensorSnapshot>,
    sound: latest::Writer<Option<Estimate>>,
    commands: rtrb::Producer<CommandMsg>,
    replies: rtrb::Consumer<ReplyMsg>,
    status: latest::Reader<ControlStatus>,
    period: Duration,
    config_post: mailbox::Poster<CoreConfig>,
    thread: Option<std::thread::JoinHandle<u64>>,
    feed_ir: bool,
    seq: u8,
    sent: Vec<(WireMode, f64, f64)>,
}

/// The paper's pilot with the governor: its wheels answer a fixed bearing
/// at once, which these loop tests read. (The improved pilot's front/back
/// check turns to probe, and a bearing that does not move as the robot
/// turns is not physical; the simulator tests that pilot.)
fn rig_config() -> Config {
    Config {
        pilot: phonotaxis::pilot::PilotConfig::paper(),
        ..Config::default()
    }
}

impl Rig {
    fn new() -> Rig {
        let config = rig_config();
        let can = CanConfig::default();
        let cfg = CoreConfig::from_config(&config).unwrap();
        let period = cfg.period;
        let clock = Arc::new(MockClock::new(
            Time::from_nanos(1_000_000_000),
            MockMode::Manual,
        ));
        let stats = Arc::new(LoopStats::default());
        let shutdown = Arc::new(AtomicBool::new(false));
        let (tx, bus) = MemoryBus::link(64, Duration::from_millis(1));
        let (sensors_w, sensors_r) = latest::channel(SensorSnapshot::default());
        let (sound_w, sound_r) = latest::channel(None);
        let (cmd_p, cmd_c) = rtrb::RingBuffer::new(8);
        let (rep_p, rep_c) = rtrb::RingBuffer::new(8);
        let (config_post, cfg_take) = mailbox::mailbox();
        let (_tx_post, tx_take) = mailbox::mailbox::<Box<dyn CanTx>>();
        let (status_w, status_r) = latest::channel(ControlStatus::default());
        let mut ports = ControlPorts {
            tx: Box::new(tx),
            tx_replace: tx_take,
            sensors: sensors_r,
            sound: sound_r,
            commands: cmd_c,
            replies: rep_p,
            config: cfg_take,
            status: status_w,
            record: phonotaxis::record::TickTap::off(),
        };
        let mut core = ControlCore::new(cfg, CanProfile::from_config(&can).unwrap(), false);
        let (c2, s2, d2) = (
            Arc::clone(&clock),
            Arc::clone(&stats),
            Arc::clone(&shutdown),
        );
        let thread = std::thread::spawn(move || {
            let _keep = _tx_post;
            let notifier = Notifier::disabled();
            let panicked = AtomicBool::new(false);
            // Everything the control thread does, from its first deadline to
            // its final zero frame, under the counting allocator.
            let ((), allocations) = count_allocations(|| {
                run_control(&mut core, &mut ports, &*c2, &s2, &d2, &panicked, &notifier);
            });
            allocations
        });
        Rig {
            clock,
            stats,
            shutdown,
            bus,
            hub: SensorHub::new(CanProfile::from_config(&can).unwrap()),
            dev: DeviceCodec::from_config(&can).unwrap(),
            sensors: sensors_w,
            sound: sound_w,
            commands: cmd_p,
            replies: rep_c,
            status: status_r,
            period,
            config_post,
            thread: Some(thread),
            feed_ir: true,
            seq: 0,
            sent: Vec::new(),
        }
    }

    /// Waits until the loop sleeps after `ticks` ticks.
    fn wait_asleep(&self, ticks: u64) {
        let mut spins = 0u64;
        while !(self.stats.ticks.get() >= ticks && self.clock.sleepers() == 1) {
            std::thread::yield_now();
            spins += 1;
            assert!(spins < 50_000_000, "control loop stuck");
        }
    }

    /// Plays the devices at the current time, then lets one tick run.
    fn tick(&mut self) {
        let t = self.clock.now();
        self.seq = self.seq.wrapping_add(1);
        for side in WheelSide::BOTH {
            let f = self.dev.encode_encoder(side, 0.0, 0.0, self.seq).unwrap();
            self.hub.on_frame(&f, t);
            let st = DriverStatus {
                state: DriverState::Running,
                errors: 0,
                supply_v: None,
                temperature_c: None,
                // A live driver advances its alive counter (a
                // repeated one is stale).
                counter: Some(self.seq),
                last_setpoint_counter: None,
                cia402_state: None,
            };
            self.hub
                .on_frame(&self.dev.encode_status(side, &st).unwrap(), t);
        }
        if self.feed_ir {
            let f = self
                .dev
                .encode_ir(0, &[WireIrReading::NoTarget; 4], self.seq)
                .unwrap();
            self.hub.on_frame(&f, t);
        }
        self.sensors.publish(*self.hub.snapshot());
        self.sound.publish(Some(Estimate {
            t,
            itd_s: 0.0,
            bearing_rad: 0.2,
            level_db: -40.0,
            distance_m: Some(2.0),
            confidence: 0.9,
            coherence: 0.9,
            direct_fraction: 1.0,
            valid: true,
            invalid_reason: None,
        }));
        let before = self.stats.ticks.get();
        self.wait_asleep(before);
        self.clock.advance(self.period);
        self.wait_asleep(before + 1);
        // The drivers read the bus as frames come.
        self.drain();
    }

    fn drain(&mut self) {
        while let Some(f) = self.bus.try_recv() {
            if let Some(DriverCommand::Setpoint {
                mode,
                left_radps,
                right_radps,
                ..
            }) = self.dev.decode_command(&f).unwrap()
            {
                self.sent.push((mode, left_radps, right_radps));
            }
        }
    }

    /// The setpoints sent since the last call, decoded.
    fn setpoints(&mut self) -> Vec<(WireMode, f64, f64)> {
        self.drain();
        std::mem::take(&mut self.sent)
    }

    fn command(&mut self, id: u64, cmd: OperatorCommand) -> Result<RunState, String> {
        self.commands.push(CommandMsg { id, cmd }).unwrap();
        self.tick();
        let r = self.replies.pop().expect("reply within one tick");
        assert_eq!(r.id, id);
        r.result.map_err(|e| e.to_string())
    }

    /// Stops the loop; returns the setpoints sent and the allocations the
    /// control thread made over its whole run.
    fn finish_counting(mut self) -> (Vec<(WireMode, f64, f64)>, u64) {
        self.shutdown.store(true, Ordering::Relaxed);
        let h = self.thread.take().unwrap();
        while !h.is_finished() {
            if self.clock.sleepers() == 1 {
                self.clock.advance(self.period);
            }
            self.drain();
            std::thread::yield_now();
        }
        let allocations = h.join().unwrap();
        (self.setpoints(), allocations)
    }

    fn finish(self) -> Vec<(WireMode, f64, f64)> {
        self.finish_counting().0
    }
}

#[test]
fn runs_on_absolute_deadlines_and_follows_the_sound_once_started() {
    let mut rig = Rig::new();
    for _ in 0..5 {
        rig.tick();
    }
    assert!(
        rig.setpoints()
            .iter()
            .all(|s| *s == (WireMode::Disarmed, 0.0, 0.0))
    );
    assert_eq!(
        rig.command(1, OperatorCommand::Start),
        Ok(RunState::Running)
    );
    for _ in 0..200 {
        rig.tick();
    }
    let sp = rig.setpoints();
    let &(mode, l, r) = sp.last().unwrap();
    assert_eq!(mode, WireMode::Velocity);
    assert!(
        r > l && l + r > 0.0,
        "turns left towards the source and approaches: {l} {r}"
    );
    let st = rig.status.read();
    assert_eq!(
        st.state,
        RunState::Running,
        "latched: {} fault {:?}",
        st.latched,
        st.controller_fault
    );
    // The mock clock is exact: every wake-up on time, no overruns.
    let lateness = rig.stats.lateness.snapshot();
    assert_eq!(lateness.max_ns, 0);
    assert_eq!(rig.stats.overruns.get(), 0);
    assert_eq!(rig.stats.tx_dropped.get(), 0);
    rig.finish();
}

#[test]
fn infrared_silence_zeroes_within_the_timeout_and_start_recovers() {
    let mut rig = Rig::new();
    rig.tick();
    rig.command(1, OperatorCommand::Start).unwrap();
    for _ in 0..100 {
        rig.tick();
    }
    rig.setpoints();
    rig.feed_ir = false;
    let timeout_ticks = (0.2 / rig.period.as_secs_f64()).ceil() as usize;
    let mut zero_after = None;
    for k in 0..(timeout_ticks + 10) {
        rig.tick();
        let sp = rig.setpoints();
        if zero_after.is_none() && sp.last().unwrap().0 == WireMode::Disarmed {
            zero_after = Some(k + 1);
        }
    }
    let k = zero_after.expect("robot stopped");
    assert!(
        k <= timeout_ticks + 1,
        "zero after {k} ticks, timeout is {timeout_ticks}"
    );
    let st = rig.status.read();
    assert_eq!(st.state, RunState::Fault);
    assert!(st.latched.to_string().contains("infrared"));
    // Start is refused while the cause lasts, accepted once it is gone.
    assert!(
        rig.command(2, OperatorCommand::Start)
            .unwrap_err()
            .contains("infrared")
    );
    rig.feed_ir = true;
    rig.tick();
    assert_eq!(
        rig.command(3, OperatorCommand::Start),
        Ok(RunState::Running)
    );
    rig.finish();
}

#[test]
fn shutdown_ramps_down_and_ends_with_a_zero_frame() {
    let mut rig = Rig::new();
    rig.tick();
    rig.command(1, OperatorCommand::Start).unwrap();
    for _ in 0..300 {
        rig.tick();
    }
    let cruising = rig.setpoints().last().unwrap().1;
    assert!(cruising > 0.5);
    let sp = rig.finish();
    assert!(sp.len() > 2, "ramped over several ticks: {}", sp.len());
    let last = *sp.last().unwrap();
    assert_eq!(last, (WireMode::Disarmed, 0.0, 0.0));
    // Monotonic ramp down, no jump to zero from speed.
    for w in sp.windows(2) {
        assert!(w[1].1 <= w[0].1 + 1e-9);
    }
}

#[test]
fn the_control_thread_allocates_nothing_per_tick() {
    let mut rig = Rig::new();
    rig.tick();
    rig.command(1, OperatorCommand::Start).unwrap();
    let mut hops = 0;
    for k in 0..600 {
        if k == 200 {
            // Retuning at a tick boundary: the swap must not allocate
            // either, nor the source estimator's new particle count (more
            // than it had: its storage was allocated for the most at start).
            let mut c = rig_config();
            c.controller.k_v = 4.0;
            c.pilot.source_track.particles = 2048;
            rig.config_post.post(CoreConfig::from_config(&c).unwrap());
        }
        if k == 300 {
            hops = rig.status.read().source.map_or(0, |v| v.hops);
            rig.feed_ir = false; // a fault and its zero setpoints
        }
        if k == 400 {
            rig.feed_ir = true;
        }
        rig.tick();
    }
    rig.command(2, OperatorCommand::Start).unwrap();
    rig.command(3, OperatorCommand::EStop).unwrap();
    let (sp, allocations) = rig.finish_counting();
    assert!(sp.len() > 600);
    // A new hop every tick: the estimator ran on the control thread.
    assert!(hops > 250, "{hops} hops estimated");
    assert_eq!(allocations, 0, "heap allocations on the control thread");
}
