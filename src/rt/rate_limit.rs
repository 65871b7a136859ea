//! Rate limiting for log lines that outside input can trigger.
//!
//! A malformed CAN frame flood or a misbehaving socket client must not turn
//! into a log flood. Each such log site owns a [`RateLimit`]; `allow(now)`
//! returns `Some(suppressed)` at most once per interval, with the number of
//! events that were swallowed since the last line, so the line can say so.

use crate::clock::Time;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// At most one pass per interval; counts what it swallows. Lock-free, so a
/// real-time thread may call it, though it must then still not format a log
/// line itself: it hands the event to a reporter.
#[derive(Debug)]
pub(crate) struct RateLimit {
    interval_ns: u64,
    // Time of the last pass plus one (0 = never passed).
    last_ns: AtomicU64,
    suppressed: AtomicU64,
}

impl RateLimit {
    /// A limiter that passes at most once per `interval`.
    pub(crate) const fn new(interval: Duration) -> Self {
        RateLimit {
            interval_ns: interval.as_nanos() as u64,
            last_ns: AtomicU64::new(0),
            suppressed: AtomicU64::new(0),
        }
    }

    /// `Some(n)` if a line may be written now, `n` being how many events were
    /// suppressed since the previous line; `None` if this one is suppressed.
    pub(crate) fn allow(&self, now: Time) -> Option<u64> {
        let now_ns = now.as_nanos().saturating_add(1);
        let last = self.last_ns.load(Ordering::Relaxed);
        if last != 0 && now_ns.saturating_sub(last) < self.interval_ns {
            self.suppressed.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        match self
            .last_ns
            .compare_exchange(last, now_ns, Ordering::Relaxed, Ordering::Relaxed)
        {
            Ok(_) => Some(self.suppressed.swap(0, Ordering::Relaxed)),
            Err(_) => {
                self.suppressed.fetch_add(1, Ordering::Relaxed);
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_once_per_interval_and_counts_the_rest() {
        let rl = RateLimit::new(Duration::from_secs(1));
        let t = |ms: u64| Time::from_nanos(ms * 1_000_000);
        assert_eq!(rl.allow(t(0)), Some(0));
        assert_eq!(rl.allow(t(10)), None);
        assert_eq!(rl.allow(t(999)), None);
        assert_eq!(rl.allow(t(1_001)), Some(2));
        assert_eq!(rl.allow(t(1_500)), None);
        assert_eq!(rl.allow(t(5_000)), Some(1));
    }
}
