//! The daemon's threads of the fast path (audio, CAN receive, control):
//! the queues between them, their start and their join.
//!
//! Invariants: every thread is named, has [`THREAD_STACK_BYTES`] of stack
//! and catches its own panic, which flags the daemon (the control thread
//! zeroes the wheels at its next tick) and starts the shutdown; the input
//! threads stop only after the control thread, whose stop ramp needs fresh
//! sensors.

use super::{DaemonError, OpenAudio, OpenCan, Pieces, RunOptions, SocketEnds, THREAD_STACK_BYTES};
use crate::clock::Clock;
use crate::daemon::adapters::can::CanTx;
use crate::daemon::adapters::rtsched;
use crate::daemon::logic::control::{ControlCore, ControlStatus, CoreConfig};
use crate::daemon::logic::sensors::{SensorHub, SensorSnapshot};
use crate::daemon::threads::audio::run_capture;
use crate::daemon::threads::can_thread::run_can_rx;
use crate::daemon::threads::control_loop::{ControlPorts, NoTx, ReplyMsg, run_control};
use crate::daemon::threads::localizer_sink::LocalizerSink;
use crate::daemon::threads::socket::hub::ControlEnds;
use crate::daemon::threads::stats::Stats;
use crate::localize::{Estimate, Localizer};
use crate::record::{AudioTap, CanTap, TickTap};
use crate::rt::{latest, mailbox};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Starts a named thread whose panic flags the daemon (the control thread
/// zeroes the wheels at its next tick) and starts the shutdown, then
/// propagates to `join`.
fn spawn<F: FnOnce() + Send + 'static>(
    name: &'static str,
    stats: &Arc<Stats>,
    shutdown: &Arc<AtomicBool>,
    f: F,
) -> Result<std::thread::JoinHandle<()>, DaemonError> {
    let (stats, shutdown) = (Arc::clone(stats), Arc::clone(shutdown));
    std::thread::Builder::new()
        .name(name.into())
        .stack_size(THREAD_STACK_BYTES)
        .spawn(move || {
            if let Err(p) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
                stats.panicked.store(true, Ordering::SeqCst);
                shutdown.store(true, Ordering::SeqCst);
                std::panic::resume_unwind(p);
            }
        })
        .map_err(DaemonError::Start)
}

/// What every thread spawn needs.
pub(super) struct Ctx<'a> {
    pub(super) clock: &'a Arc<dyn Clock>,
    pub(super) stats: &'a Arc<Stats>,
    /// Set by a signal, `run`'s caller or a panic.
    pub(super) shutdown: &'a Arc<AtomicBool>,
    /// Stops the input threads, after the control thread.
    pub(super) io_stop: &'a Arc<AtomicBool>,
}

/// The three threads of the fast path.
pub(super) struct Threads {
    pub(super) audio: std::thread::JoinHandle<()>,
    pub(super) can_rx: std::thread::JoinHandle<()>,
    pub(super) control: std::thread::JoinHandle<()>,
}

/// Creates the queues between the threads and starts the audio, CAN
/// receive and control threads; returns the ends the socket side keeps.
pub(super) fn start_threads(
    ctx: &Ctx<'_>,
    opts: &RunOptions,
    pieces: Pieces,
    (audio_tap, can_tap, tick_tap): (AudioTap, CanTap, TickTap),
    open_audio: OpenAudio,
    open_can: OpenCan,
) -> Result<(Threads, SocketEnds), DaemonError> {
    let cfg = &opts.config;
    let locked = cfg.control.lock_memory && rtsched::lock_all_memory().is_ok();
    let (sensors_w, sensors_r) = latest::channel(SensorSnapshot::default());
    let (sound_w, sound_r) = latest::channel(None::<Estimate>);
    let (status_w, status_r) = latest::channel(ControlStatus::default());
    let (cmd_p, cmd_c) = rtrb::RingBuffer::new(16);
    let (rep_p, rep_c) = rtrb::RingBuffer::<ReplyMsg>::new(16);
    let (core_post, core_take) = mailbox::mailbox::<CoreConfig>();
    let (loc_post, loc_take) = mailbox::mailbox::<Localizer>();
    let (tx_post, tx_take) = mailbox::mailbox::<Box<dyn CanTx>>();
    let sink = LocalizerSink {
        localizer: pieces.localizer,
        swap: loc_take,
        out: sound_w,
        tap: audio_tap,
    };
    let audio = spawn_audio(ctx, open_audio, sink, cfg.audio.reopen_backoff_max_s)?;
    let hub = SensorHub::new(pieces.rx_profile);
    let can_rx = spawn_can_rx(ctx, open_can, hub, can_tap, tx_post, sensors_w)?;
    let ports = ControlPorts {
        tx: Box::new(NoTx),
        tx_replace: tx_take,
        sensors: sensors_r,
        sound: sound_r,
        commands: cmd_c,
        replies: rep_p,
        config: core_take,
        status: status_w,
        record: tick_tap,
    };
    let priority = cfg.control.rt_priority;
    let control = spawn_control(ctx, opts, pieces.core, ports, priority, locked)?;
    let threads = Threads {
        audio,
        can_rx,
        control,
    };
    let ends = SocketEnds {
        control: ControlEnds {
            commands: cmd_p,
            core_config: core_post,
            localizer: loc_post,
            status: status_r,
        },
        replies: rep_c,
    };
    Ok((threads, ends))
}

/// The audio thread: capture, reopened after a loss with a bounded backoff.
fn spawn_audio(
    ctx: &Ctx<'_>,
    mut open: OpenAudio,
    mut sink: LocalizerSink,
    backoff_max_s: f64,
) -> Result<std::thread::JoinHandle<()>, DaemonError> {
    let (clock, st, sd) = (
        Arc::clone(ctx.clock),
        Arc::clone(ctx.stats),
        Arc::clone(ctx.io_stop),
    );
    let backoff = Duration::from_secs_f64(backoff_max_s);
    spawn("audio", ctx.stats, ctx.shutdown, move || {
        run_capture(&mut open, &mut sink, &*clock, &st.audio, &sd, backoff);
    })
}

/// The CAN receive thread: sensor frames into the hub's snapshot, each
/// frame to the recorder, and a reopened transmit port to the control
/// thread after a loss.
fn spawn_can_rx(
    ctx: &Ctx<'_>,
    mut open: OpenCan,
    mut hub: SensorHub,
    mut tap: CanTap,
    mut tx_post: mailbox::Poster<Box<dyn CanTx>>,
    mut out: latest::Writer<SensorSnapshot>,
) -> Result<std::thread::JoinHandle<()>, DaemonError> {
    let (clock, st, sd) = (
        Arc::clone(ctx.clock),
        Arc::clone(ctx.stats),
        Arc::clone(ctx.io_stop),
    );
    spawn("can-rx", ctx.stats, ctx.shutdown, move || {
        run_can_rx(
            &mut open,
            &mut hub,
            &mut tap,
            &mut tx_post,
            &mut out,
            &*clock,
            &st.can,
            &st.control,
            &sd,
            Duration::from_secs(5),
        );
    })
}

/// The control thread, at SCHED_FIFO `priority` if it is above 0 and the
/// system allows it. It stops on the shutdown flag (after its ramp).
fn spawn_control(
    ctx: &Ctx<'_>,
    opts: &RunOptions,
    mut core: ControlCore,
    mut ports: ControlPorts,
    priority: u8,
    locked: bool,
) -> Result<std::thread::JoinHandle<()>, DaemonError> {
    let (clock, st, sd) = (
        Arc::clone(ctx.clock),
        Arc::clone(ctx.stats),
        Arc::clone(ctx.shutdown),
    );
    let notifier = Arc::clone(&opts.notifier);
    spawn("control", ctx.stats, ctx.shutdown, move || {
        let fifo = priority > 0 && rtsched::set_fifo_priority(priority).is_ok();
        st.rt.record(fifo, locked);
        run_control(
            &mut core,
            &mut ports,
            &*clock,
            &st.control,
            &sd,
            &st.panicked,
            &notifier,
        );
    })
}

/// Which threads panicked.
#[derive(Debug, Clone, Copy)]
pub(super) struct Joined {
    pub(super) control: bool,
    pub(super) audio: bool,
    pub(super) can_rx: bool,
}

/// Joins the control thread, then stops and joins the input threads.
pub(super) fn join_all(threads: Threads, io_stop: &AtomicBool) -> Joined {
    let control = threads.control.join().is_err();
    io_stop.store(true, Ordering::SeqCst);
    Joined {
        control,
        audio: threads.audio.join().is_err(),
        can_rx: threads.can_rx.join().is_err(),
    }
}
