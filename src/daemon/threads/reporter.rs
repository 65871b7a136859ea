//! The reporter: turns the real-time threads' counters and status into log
//! lines and systemd `STATUS=` text, off the fast path.
//!
//! Purpose: the audio, CAN and control threads never format a log line; they
//! bump counters. Once a second the reporter compares the counters with the
//! previous second and logs what changed: state transitions (always), and
//! rejected CAN frames, dropped setpoints, loop overruns and audio trouble,
//! each rate-limited to one line per [`LINE_INTERVAL`] with the number of
//! events since the previous line, because outside input drives them.
//!
//! Invariants: at most one line per category per interval, whatever arrives
//! on the bus or the socket.

use crate::clock::Time;
use crate::daemon::adapters::notify::Notifier;
use crate::daemon::logic::control::ControlStatus;
use crate::daemon::logic::state::RunState;
use crate::daemon::threads::audio::AudioState;
use crate::daemon::threads::socket::hub::Hub;
use crate::daemon::threads::stats::Stats;
use crate::rt::RateLimit;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Least time between two lines of one category.
pub(crate) const LINE_INTERVAL: Duration = Duration::from_secs(10);

#[derive(Default, Clone, Copy)]
struct Seen {
    rejected: u64,
    tx_dropped: u64,
    tx_errors: u64,
    overruns: u64,
    missed: u64,
    audio_overruns: u64,
    bad_requests: u64,
    slow_clients: u64,
    emcy: [u32; 2],
}

/// Logs what the counters say.
pub(crate) struct Reporter {
    hub: Arc<Hub>,
    stats: Arc<Stats>,
    notifier: Arc<Notifier>,
    seen: Seen,
    state: Option<RunState>,
    audio: AudioState,
    rt_reported: bool,
    limits: [RateLimit; 7],
}

impl std::fmt::Debug for Reporter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reporter").finish_non_exhaustive()
    }
}

impl Reporter {
    /// A reporter over the daemon's hub and counters.
    pub(crate) fn new(hub: Arc<Hub>, stats: Arc<Stats>, notifier: Arc<Notifier>) -> Self {
        Reporter {
            hub,
            stats,
            notifier,
            seen: Seen::default(),
            state: None,
            audio: AudioState::Starting,
            rt_reported: false,
            limits: [const { RateLimit::new(LINE_INTERVAL) }; 7],
        }
    }

    /// Reports once a second, forever.
    pub(crate) async fn run(&mut self) {
        let mut every = tokio::time::interval(Duration::from_secs(1));
        loop {
            every.tick().await;
            self.report(Time::from_secs_f64(self.hub.uptime_s()));
        }
    }

    fn limited(&self, which: usize, now: Time) -> Option<u64> {
        self.limits[which].allow(now)
    }

    /// One round of reporting at `now`.
    pub(crate) fn report(&mut self, now: Time) {
        let s = self.hub.status();
        self.report_transitions(&s);
        self.report_counters(&s, now);
        if self.notifier.is_enabled() {
            self.notify_status(&s);
        }
    }

    /// The run state, the real-time setup (once) and the audio capture's
    /// state, each when it changes.
    fn report_transitions(&mut self, s: &ControlStatus) {
        let st = &self.stats;
        if self.state != Some(s.state) {
            let reason = s.latched.to_string();
            match s.state {
                RunState::Fault => {
                    tracing::warn!(state = s.state.name(), reason = %reason, "state fault: {reason}")
                }
                _ => tracing::info!(state = s.state.name(), "state {}", s.state.name()),
            }
            self.state = Some(s.state);
        }
        if !self.rt_reported && st.rt.done.load(Ordering::Relaxed) == 1 {
            self.rt_reported = true;
            if !st.rt.fifo.load(Ordering::Relaxed) {
                tracing::warn!(
                    "control thread runs without SCHED_FIFO (no CAP_SYS_NICE or LimitRTPRIO); fine at 100-200 Hz on an idle board"
                );
            }
            if !st.rt.memory_locked.load(Ordering::Relaxed) {
                tracing::warn!(
                    "memory not locked (mlockall refused or disabled); page faults may delay ticks"
                );
            }
        }
        let audio = st.audio.state();
        if audio != self.audio {
            match audio {
                AudioState::Reopening => tracing::warn!(
                    errno = st.audio.last_errno(),
                    "audio device lost; reopening with backoff"
                ),
                AudioState::Streaming => tracing::info!("audio capture streaming"),
                _ => {}
            }
            self.audio = audio;
        }
    }

    /// The counters of what went wrong since the last report, each at most
    /// as often as its rate limit allows (what a suppressed report held is
    /// reported with the next).
    fn report_counters(&mut self, s: &ControlStatus, now: Time) {
        let st = &self.stats;
        let now_seen = Seen {
            rejected: s.can_rejected,
            tx_dropped: st.control.tx_dropped.get(),
            tx_errors: st.control.tx_errors.get(),
            overruns: st.control.overruns.get(),
            missed: st.control.missed.get(),
            audio_overruns: st.audio.overruns.get(),
            bad_requests: st.socket.bad_requests.get(),
            slow_clients: st.socket.slow_clients.get(),
            emcy: s.emcy.map(|e| e.count),
        };
        let prev = self.seen;
        if now_seen.emcy != prev.emcy && self.limited(6, now).is_some() {
            for (side, e) in ["left", "right"].iter().zip(s.emcy) {
                if let Some((code, register, manufacturer)) = e.last {
                    tracing::warn!(
                        wheel = side,
                        count = e.count,
                        "drive EMCY: error code {code:#06x}, error register {register:#04x}, manufacturer {manufacturer:02x?}"
                    );
                }
            }
            self.seen.emcy = now_seen.emcy;
        }
        if now_seen.rejected > prev.rejected {
            if let Some(_suppressed) = self.limited(0, now) {
                let last = s
                    .last_rejection
                    .map(|(id, e)| format!("{id:#x}: {e}"))
                    .unwrap_or_default();
                tracing::warn!(count = now_seen.rejected - prev.rejected, total = now_seen.rejected, last = %last, "malformed CAN frames rejected");
                self.seen.rejected = now_seen.rejected;
            }
        }
        if now_seen.tx_dropped + now_seen.tx_errors > prev.tx_dropped + prev.tx_errors
            && self.limited(1, now).is_some()
        {
            tracing::warn!(
                dropped = now_seen.tx_dropped - prev.tx_dropped,
                errors = now_seen.tx_errors - prev.tx_errors,
                "setpoint frames not sent (queue full or interface down)"
            );
            self.seen.tx_dropped = now_seen.tx_dropped;
            self.seen.tx_errors = now_seen.tx_errors;
        }
        if now_seen.overruns + now_seen.missed > prev.overruns + prev.missed
            && self.limited(2, now).is_some()
        {
            let p99 = st.control.lateness.snapshot().quantile_upper(0.99);
            tracing::warn!(overruns = now_seen.overruns - prev.overruns, missed = now_seen.missed - prev.missed, lateness_p99 = ?p99, "control loop late");
            self.seen.overruns = now_seen.overruns;
            self.seen.missed = now_seen.missed;
        }
        if now_seen.audio_overruns > prev.audio_overruns && self.limited(3, now).is_some() {
            tracing::warn!(
                count = now_seen.audio_overruns - prev.audio_overruns,
                "audio capture overruns (samples lost)"
            );
            self.seen.audio_overruns = now_seen.audio_overruns;
        }
        if now_seen.bad_requests > prev.bad_requests && self.limited(4, now).is_some() {
            tracing::info!(
                count = now_seen.bad_requests - prev.bad_requests,
                "malformed control-socket requests answered with errors"
            );
            self.seen.bad_requests = now_seen.bad_requests;
        }
        if now_seen.slow_clients > prev.slow_clients && self.limited(5, now).is_some() {
            tracing::info!(
                count = now_seen.slow_clients - prev.slow_clients,
                "control-socket clients dropped for not reading"
            );
            self.seen.slow_clients = now_seen.slow_clients;
        }
    }

    /// The one-line state for systemd (`systemctl status`).
    fn notify_status(&self, s: &ControlStatus) {
        let sound = match s.estimate {
            Some(e) if e.valid => format!(
                "bearing {:+.0} deg, distance {}",
                e.bearing_rad.to_degrees(),
                e.distance_m.map_or("?".into(), |d| format!("{d:.2} m"))
            ),
            _ => "no sound".into(),
        };
        let fault = if s.latched.is_empty() {
            String::new()
        } else {
            format!(" ({})", s.latched)
        };
        self.notifier
            .status(&format!("{}{fault}; {sound}", s.state.name()));
    }
}
