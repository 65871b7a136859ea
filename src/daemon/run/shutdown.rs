//! The daemon's socket side until the shutdown, and its verdict after.
//!
//! Purpose: on the calling thread's current-thread runtime, serve the
//! control socket, route the control thread's replies and run the reporter
//! until SIGTERM/SIGINT or the shutdown flag (SIGHUP reloads); then keep
//! serving while the control thread ramps to zero, so `estop` is obeyed
//! during the ramp. After the join, the first thread that panicked decides
//! the daemon's error.

use super::spawn::{Ctx, Joined};
use super::{DaemonError, RunOptions};
use crate::config::Config;
use crate::daemon::adapters::can::CanTx;
use crate::daemon::logic::state::RunState;
use crate::daemon::threads::control_loop::{ReplyMsg, SHUTDOWN_RAMP_MAX};
use crate::daemon::threads::reporter::Reporter;
use crate::daemon::threads::socket::{self, hub::Hub};
use crate::daemon::threads::stats::Stats;
use crate::protocol::can::{CanProfile, WireMode};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How often the reply pump reads the control thread's replies while a
/// command waits: a bound on what a reply adds to a command's latency.
const REPLY_POLL: Duration = Duration::from_millis(5);

/// The socket side, on the calling thread's runtime, until the shutdown:
/// the control socket, the reply pump and the reporter. The socket keeps
/// serving (estop!) while the control thread ramps down.
pub(super) async fn serve_until_shutdown(
    ctx: &Ctx<'_>,
    opts: &RunOptions,
    listener: tokio::net::UnixListener,
    hub: &Arc<Hub>,
    mut replies: rtrb::Consumer<ReplyMsg>,
    control: &std::thread::JoinHandle<()>,
    on_ready: impl FnOnce(&Arc<Hub>, &Arc<Stats>),
) {
    let (cfg, stats, shutdown) = (&opts.config, ctx.stats, ctx.shutdown);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let notifier = Arc::clone(&opts.notifier);
    let server = tokio::spawn(socket::serve(
        listener,
        Arc::clone(hub),
        Arc::clone(stats),
        cfg.socket.clone(),
        cfg.control.rate_hz,
        stop_rx,
    ));
    // Replies of the control thread, routed to their waiting commands: the
    // queue is read every 5 ms while a command waits, and not at all while
    // none does (it used to be read every 5 ms always: 200 wakes a
    // second, most of this thread's CPU on an idle daemon).
    let pump_hub = Arc::clone(hub);
    let pump = tokio::spawn(async move {
        loop {
            if pump_hub.awaiting_replies() {
                tokio::time::sleep(REPLY_POLL).await;
            } else {
                pump_hub.command_sent().await;
            }
            while let Ok(r) = replies.pop() {
                pump_hub.deliver(r);
            }
        }
    });
    let mut reporter = Reporter::new(Arc::clone(hub), Arc::clone(stats), Arc::clone(&notifier));
    let report = tokio::spawn(async move { reporter.run().await });
    notifier.ready();
    tracing::info!(
        socket = %cfg.socket.path,
        autostart = cfg.daemon.autostart,
        "phonotaxis ready; the wheels move only after `start`"
    );
    on_ready(hub, stats);
    wait_for_shutdown(hub, shutdown).await;
    hub.begin_shutdown();
    notifier.stopping();
    shutdown.store(true, Ordering::SeqCst);
    // The control thread gives up its ramp after SHUTDOWN_RAMP_MAX, so
    // this wait is bounded.
    let ramp_end = tokio::time::Instant::now() + SHUTDOWN_RAMP_MAX + Duration::from_secs(1);
    while !control.is_finished() && tokio::time::Instant::now() < ramp_end {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    // The clients get the control thread's last replies (the pump runs
    // on) before their connections close; bounded.
    let _ = stop_tx.send(true);
    let _ = tokio::time::timeout(Duration::from_secs(1), server).await;
    pump.abort();
    report.abort();
}

/// The daemon's result: the first thread that panicked (after a last zero
/// frame on the emergency port if it was the control thread), or a clean
/// stop.
pub(super) fn verdict(
    joined: Joined,
    cfg: &Config,
    emergency_tx: &mut Option<Box<dyn CanTx>>,
    stats: &Stats,
    hub: &Hub,
) -> Result<(), DaemonError> {
    if joined.control {
        if let Some(tx) = emergency_tx.as_mut() {
            emergency_zero(cfg, tx.as_mut());
        }
        return Err(DaemonError::Panicked("control"));
    }
    if joined.audio {
        return Err(DaemonError::Panicked("audio"));
    }
    if joined.can_rx {
        return Err(DaemonError::Panicked("can-rx"));
    }
    if stats.panicked.load(Ordering::SeqCst) {
        return Err(DaemonError::Panicked("socket"));
    }
    let st = hub.status().state;
    tracing::info!(
        state = st.name(),
        "phonotaxis stopped; last setpoint was zero"
    );
    debug_assert!(st != RunState::Running);
    Ok(())
}

/// Sends a zero "disarmed" setpoint on the emergency port.
fn emergency_zero(cfg: &Config, tx: &mut dyn CanTx) {
    if let Ok(mut p) = CanProfile::from_config(&cfg.can) {
        if let Ok(frames) = p.encode_setpoint(0.0, 0.0, WireMode::Disarmed) {
            for f in frames.as_slice() {
                let _ = tx.send(f);
            }
        }
    }
}

/// Waits for SIGTERM/SIGINT or the shutdown flag; SIGHUP reloads.
async fn wait_for_shutdown(hub: &Arc<Hub>, shutdown: &AtomicBool) {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate()).ok();
    let mut int = signal(SignalKind::interrupt()).ok();
    let mut hup = signal(SignalKind::hangup()).ok();
    let mut poll = tokio::time::interval(Duration::from_millis(20));
    loop {
        tokio::select! {
            _ = async { match term.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                tracing::info!("SIGTERM: stopping");
                return;
            }
            _ = async { match int.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                tracing::info!("SIGINT: stopping");
                return;
            }
            _ = async { match hup.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {
                // A task of its own: the file system must not hold up the
                // signal loop (a SIGTERM right after must still be seen).
                let hub = Arc::clone(hub);
                tokio::spawn(async move {
                    match hub.reload().await {
                        Ok(r) => tracing::info!(applied = ?r.applied, need_restart = ?r.need_restart, "SIGHUP: configuration reloaded"),
                        Err(e) => tracing::warn!(error = %e, "SIGHUP: reload failed; the old configuration stays"),
                    }
                });
            }
            _ = poll.tick() => {
                if shutdown.load(Ordering::SeqCst) {
                    return;
                }
            }
        }
    }
}
