//! The control thread: a fixed-rate loop with absolute deadlines around
//! [`ControlCore::tick`].
//!
//! Purpose: every period, read the newest sensor snapshot and sound estimate,
//! take at most one operator command and any new configuration, run the
//! tick, send its frames without blocking, and publish the status.
//!
//! Algorithm: deadlines advance by exactly one period from the start, and the
//! thread sleeps to each with [`Clock::sleep_until`] (`clock_nanosleep`
//! `TIMER_ABSTIME` on the real clock), so lateness does not accumulate. The
//! lateness of each wake-up goes into a histogram; a wake-up more than one
//! period late is an overrun, and deadlines that already passed are skipped
//! (counted), never run in a burst. On shutdown the loop commands a stop,
//! keeps ticking while the wheels ramp down (at most `SHUTDOWN_RAMP_MAX`),
//! then sends a final zero "disarmed" setpoint and returns; during the ramp
//! it still takes operator commands (an `estop` cuts the ramp short, a
//! `start` counts as a `stop`).
//!
//! Invariants: in steady state a tick allocates nothing, takes no lock and
//! formats nothing. A frame the queue will not take is dropped and counted,
//! never retried later (a stale setpoint is worse than none).

use crate::clock::{Clock, Time};
use crate::daemon::adapters::can::{CanIoError, CanTx};
use crate::daemon::adapters::notify::Notifier;
use crate::daemon::logic::control::{ControlCore, ControlStatus, CoreConfig, TickIn};
use crate::daemon::logic::sensors::SensorSnapshot;
use crate::daemon::logic::state::{Faults, OperatorCommand, Refused, RunState};
use crate::localize::Estimate;
use crate::protocol::can::WireMode;
use crate::record::{TickRecord, TickTap};
use crate::rt::{Counter, Histogram, latest, mailbox};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The longest a shutdown waits for the stop ramp before zeroing at once.
pub(crate) const SHUTDOWN_RAMP_MAX: Duration = Duration::from_secs(3);

/// An operator command with the id its reply is routed by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandMsg {
    /// Request id chosen by the socket thread.
    pub id: u64,
    /// The command.
    pub cmd: OperatorCommand,
}

/// The control thread's answer to a [`CommandMsg`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplyMsg {
    /// The request id.
    pub id: u64,
    /// The state after the command, or why it was refused.
    pub result: Result<RunState, Refused>,
}

/// Timing and transmit statistics of the control thread.
#[derive(Debug, Default)]
pub struct LoopStats {
    /// Ticks run.
    pub ticks: Counter,
    /// Wake-ups more than one period late.
    pub overruns: Counter,
    /// Deadlines skipped because they had already passed.
    pub missed: Counter,
    /// Lateness of each wake-up after its deadline.
    pub lateness: Histogram,
    /// From the arrival of the newest sensor frame to the tick that used it
    /// (recorded when a tick sees frames it had not seen before).
    pub sensor_to_setpoint: Histogram,
    /// Frames sent.
    pub tx_frames: Counter,
    /// Frames dropped because the transmit queue was full.
    pub tx_dropped: Counter,
    /// Frames that failed otherwise (interface down, …).
    pub tx_errors: Counter,
    /// Frames not sent because no port was open yet.
    pub tx_not_open: Counter,
    /// Watchdog pings sent to systemd.
    pub watchdog_pings: Counter,
    /// Set by the loop when the transmit side reports the interface down;
    /// cleared by the receive thread when it hands over a new socket.
    pub tx_down: AtomicBool,
}

/// Everything the control thread talks through.
#[derive(Debug)]
pub struct ControlPorts {
    /// The transmit port.
    pub tx: Box<dyn CanTx>,
    /// A new transmit port after a reopen.
    pub tx_replace: mailbox::Taker<Box<dyn CanTx>>,
    /// Newest sensor state.
    pub sensors: latest::Reader<SensorSnapshot>,
    /// Newest sound estimate.
    pub sound: latest::Reader<Option<Estimate>>,
    /// Operator commands.
    pub commands: rtrb::Consumer<CommandMsg>,
    /// Replies to the commands.
    pub replies: rtrb::Producer<ReplyMsg>,
    /// New tunable configuration.
    pub config: mailbox::Taker<CoreConfig>,
    /// Status after each tick.
    pub status: latest::Writer<ControlStatus>,
    /// The recorder's queue; [`TickTap::off`] records nothing.
    pub record: TickTap,
}

/// A transmit port that is not connected (before the first open).
#[derive(Debug, Default)]
pub(crate) struct NoTx;

impl CanTx for NoTx {
    fn send(&mut self, _frame: &crate::protocol::can::Frame) -> Result<(), CanIoError> {
        Err(CanIoError::NotOpen)
    }
}

fn send_all(
    ports: &mut ControlPorts,
    frames: &[crate::protocol::can::Frame],
    stats: &LoopStats,
) -> bool {
    let mut failed = false;
    for f in frames {
        match ports.tx.send(f) {
            Ok(()) => stats.tx_frames.inc(),
            Err(CanIoError::QueueFull) => {
                stats.tx_dropped.inc();
                failed = true;
            }
            // Before the receive thread hands over the first port: nothing
            // to send on yet (and the link is reported down meanwhile).
            Err(CanIoError::NotOpen) => {
                stats.tx_not_open.inc();
                failed = true;
            }
            Err(e) => {
                stats.tx_errors.inc();
                if e.is_down() {
                    stats.tx_down.store(true, Ordering::Relaxed);
                }
                failed = true;
            }
        }
    }
    failed
}

/// Runs the control loop until `shutdown` is set and the wheels are at rest.
pub fn run_control(
    core: &mut ControlCore,
    ports: &mut ControlPorts,
    clock: &dyn Clock,
    stats: &LoopStats,
    shutdown: &AtomicBool,
    panicked: &AtomicBool,
    notifier: &Notifier,
) {
    let period = core.config().period;
    let watchdog_every = notifier.watchdog_interval();
    let mut next_watchdog = clock.now();
    let mut deadline = clock.now() + period;
    let mut tx_failed = false;
    let mut live_cfg = *core.config();
    let mut stopping_since: Option<Time> = None;
    let mut frames_seen = 0u64;
    let wake_early = core.config().wake_early;
    loop {
        let woke = wait_for(clock, deadline, wake_early);
        let late = woke.saturating_since(deadline);
        stats.lateness.record(late);
        if late > period {
            stats.overruns.inc();
        }
        let config_changed = ports.config.take_into(&mut live_cfg);
        if config_changed {
            core.set_config(live_cfg);
        }
        // A reopened port: the old one goes back through the mailbox to be
        // closed on the receive thread, so nothing is freed here.
        let port_replaced = ports.tx_replace.take_into(&mut ports.tx);
        if port_replaced {
            tx_failed = false;
            core.port_replaced();
        }

        let shutting_down = shutdown.load(Ordering::Relaxed);
        let (command, command_id) = if shutting_down && stopping_since.is_none() {
            stopping_since = Some(woke);
            let running = core.state() == RunState::Running;
            (running.then_some(OperatorCommand::Stop), None)
        } else {
            next_command(&mut ports.commands, shutting_down)
        };
        let sensors = ports.sensors.read();
        if sensors.frames_used != frames_seen {
            frames_seen = sensors.frames_used;
            if let Some(t) = sensors.newest_t {
                stats.sensor_to_setpoint.record(woke.saturating_since(t));
            }
        }
        let sound = ports.sound.read();
        let tin = TickIn {
            now: woke,
            sensors: &sensors,
            estimate: sound.as_ref(),
            command,
            tx_failed,
            extra_faults: if panicked.load(Ordering::Relaxed) {
                Faults::PANIC
            } else {
                Faults::NONE
            },
        };
        let out = core.tick(tin);
        tap_tick(
            &mut ports.record,
            core,
            &tin,
            &out,
            [port_replaced, config_changed],
        );
        tx_failed = send_all(ports, out.frames.as_slice(), stats);
        ports.status.publish(out.status);
        if let (Some(id), Some(result)) = (command_id, out.reply) {
            // The socket thread drains replies every few ms; a full queue
            // means it is gone, and the reply has nobody to go to.
            let _ = ports.replies.push(ReplyMsg { id, result });
        }
        stats.ticks.inc();
        if let Some(every) = watchdog_every {
            if woke >= next_watchdog {
                notifier.watchdog();
                stats.watchdog_pings.inc();
                next_watchdog = woke + every;
            }
        }
        if stopping_since.is_some_and(|since| ramp_over(core, &out.status, since, woke)) {
            final_zero(core, ports, woke, stats);
            return;
        }
        deadline = next_deadline(deadline, period, clock.now(), stats);
    }
}

/// Whether the shutdown's stop ramp, begun at `since`, is over at `now`:
/// the wheels at rest and no longer commanded in velocity mode, or the ramp
/// out of time ([`SHUTDOWN_RAMP_MAX`]).
fn ramp_over(core: &ControlCore, status: &ControlStatus, since: Time, now: Time) -> bool {
    let at_rest = !matches!(core.state(), RunState::Running | RunState::Stopping);
    (at_rest && status.mode_sent != WireMode::Velocity)
        || now.saturating_since(since) > SHUTDOWN_RAMP_MAX
}

/// Sleeps to `deadline` (to `wake_early` before it, then spins) and returns
/// the time of the wake-up.
fn wait_for(clock: &dyn Clock, deadline: Time, wake_early: Duration) -> Time {
    if wake_early.is_zero() {
        return clock.sleep_until(deadline);
    }
    let early = Time::from_nanos(
        deadline
            .as_nanos()
            .saturating_sub(wake_early.as_nanos() as u64),
    );
    let mut now = clock.sleep_until(early);
    while now < deadline {
        std::hint::spin_loop();
        now = clock.now();
    }
    now
}

/// The next operator command and its id, if one waits. Commands are obeyed
/// in every state, the shutdown ramp included (estop!); only nothing may
/// arm the wheels then, so a `start` during the shutdown counts as a `stop`.
fn next_command(
    commands: &mut rtrb::Consumer<CommandMsg>,
    shutting_down: bool,
) -> (Option<OperatorCommand>, Option<u64>) {
    let Ok(msg) = commands.pop() else {
        return (None, None);
    };
    let cmd = match msg.cmd {
        OperatorCommand::Start if shutting_down => OperatorCommand::Stop,
        c => c,
    };
    (Some(cmd), Some(msg.id))
}

/// The deadline after `deadline`; deadlines that passed while the tick ran
/// (`now` beyond them) are skipped and counted, never run in a burst.
fn next_deadline(deadline: Time, period: Duration, now: Time, stats: &LoopStats) -> Time {
    let next = deadline + period;
    if next >= now {
        return next;
    }
    let behind = now.saturating_since(next).as_nanos() / period.as_nanos().max(1);
    stats.missed.add(behind as u64 + 1);
    next + period * (behind as u32 + 1)
}

/// Sends the last setpoint of the process: zero, drivers disarmed (or estop
/// if the ramp did not finish in time).
fn final_zero(core: &mut ControlCore, ports: &mut ControlPorts, now: Time, stats: &LoopStats) {
    let sensors = ports.sensors.read();
    let moving = matches!(core.state(), RunState::Running | RunState::Stopping);
    let cmd = if moving {
        Some(OperatorCommand::EStop)
    } else {
        None
    };
    let tin = TickIn {
        now,
        sensors: &sensors,
        estimate: None,
        command: cmd,
        tx_failed: false,
        extra_faults: Faults::NONE,
    };
    let out = core.tick(tin);
    tap_tick(&mut ports.record, core, &tin, &out, [false, false]);
    send_all(ports, out.frames.as_slice(), stats);
    ports.status.publish(out.status);
}

/// Hands a tick to the recorder: a copy into a bounded queue,
/// skipped at one atomic load when nothing records.
fn tap_tick(
    tap: &mut TickTap,
    core: &ControlCore,
    tin: &TickIn<'_>,
    out: &crate::daemon::logic::control::TickOut,
    [port_replaced, config_changed]: [bool; 2],
) {
    if tap.is_recording() {
        tap.push(
            &TickRecord {
                now: tin.now,
                command: tin.command,
                tx_failed: tin.tx_failed,
                extra_faults: tin.extra_faults,
                port_replaced,
                config_changed,
                sensors: *tin.sensors,
                estimate_t: tin.estimate.map(|e| e.t),
                status: out.status,
                pilot: core.pilot().status(),
                frames: out.frames,
            },
            core.pilot().params().map.map(|_| core.pilot().map().grid()),
        );
    }
}
