//! The robot clock: one trait for every time the daemon reads or waits on.
//!
//! Purpose: pure cores never read a clock; they take caller-supplied [`Time`]
//! stamps and step sizes. The I/O layers (the control loop, sensor ages, the
//! socket's timeouts) get their time from a [`Clock`], so a test or the
//! simulator can substitute [`MockClock`] and run deterministically, as fast as
//! the CPU allows.
//!
//! Algorithm: [`MonotonicClock`] reads `CLOCK_MONOTONIC` and sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, so a periodic loop that
//! sleeps to absolute deadlines never accumulates drift. [`MockClock`] keeps
//! virtual nanoseconds in an atomic; in `AutoAdvance` mode `sleep_until` jumps
//! the clock to the deadline, in `Manual` mode it blocks until a test calls
//! [`MockClock::advance`].
//!
//! Invariants:
//! - [`Time`] is nanoseconds since an arbitrary epoch of its clock, never
//!   decreasing for a given clock.
//! - `sleep_until` returns a time `>= deadline` (or immediately if the deadline
//!   has passed) and never panics.

use std::ops::{Add, Sub};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// A point on a clock's monotonic time line, in nanoseconds since its epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Time(u64);

impl Time {
    /// The clock's epoch.
    pub const ZERO: Time = Time(0);

    /// A time `ns` nanoseconds after the epoch.
    pub const fn from_nanos(ns: u64) -> Self {
        Time(ns)
    }

    /// A time `s` seconds after the epoch; negative or NaN gives the epoch.
    pub fn from_secs_f64(s: f64) -> Self {
        if s.is_nan() || s <= 0.0 {
            return Time::ZERO;
        }
        // `as` saturates for values beyond u64::MAX.
        Time((s * 1e9) as u64)
    }

    /// Nanoseconds since the epoch.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self - earlier`, or zero when `earlier` is later.
    pub(crate) fn saturating_since(self, earlier: Time) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0))
    }

    /// Seconds from `earlier` to `self`; negative when `earlier` is later.
    pub(crate) fn secs_since(self, earlier: Time) -> f64 {
        (i128::from(self.0) - i128::from(earlier.0)) as f64 * 1e-9
    }
}

impl Add<Duration> for Time {
    type Output = Time;
    /// Saturates at the end of the time line instead of wrapping.
    fn add(self, d: Duration) -> Time {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Time(self.0.saturating_add(ns))
    }
}

impl Sub<Time> for Time {
    type Output = Duration;
    /// Saturates at zero.
    fn sub(self, rhs: Time) -> Duration {
        self.saturating_since(rhs)
    }
}

/// The one clock abstraction of the daemon: reading the time and waiting for
/// an absolute deadline.
pub trait Clock: Send + Sync {
    /// The current time.
    fn now(&self) -> Time;

    /// Blocks until `deadline` and returns the time at wake-up. Returns at
    /// once when the deadline has passed.
    fn sleep_until(&self, deadline: Time) -> Time;
}

/// `CLOCK_MONOTONIC`: the real clock of the daemon.
#[derive(Debug, Default, Clone, Copy)]
pub struct MonotonicClock;

impl MonotonicClock {
    fn read() -> Time {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, exclusively borrowed timespec for the call;
        // CLOCK_MONOTONIC is always supported on Linux, so the call cannot fail
        // with EINVAL, and EFAULT is impossible for a stack reference.
        unsafe {
            libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
        }
        Time((ts.tv_sec as u64).saturating_mul(1_000_000_000) + ts.tv_nsec as u64)
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Time {
        Self::read()
    }

    fn sleep_until(&self, deadline: Time) -> Time {
        let ts = libc::timespec {
            tv_sec: (deadline.0 / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline.0 % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: `ts` is a valid timespec that outlives the call; the
            // remainder pointer may be null with TIMER_ABSTIME.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            // clock_nanosleep returns the error number directly. EINTR (a
            // signal) means sleep again towards the same absolute deadline.
            if rc != libc::EINTR {
                break;
            }
        }
        Self::read()
    }
}

/// How a [`MockClock`] treats `sleep_until`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MockMode {
    /// `sleep_until` jumps the clock to the deadline: virtual time runs as
    /// fast as the code. For single-threaded lockstep simulation.
    AutoAdvance,
    /// `sleep_until` blocks until another thread advances the clock past the
    /// deadline. For tests that step a threaded loop tick by tick.
    Manual,
}

/// A clock under the control of a test or the simulator.
#[derive(Debug)]
pub struct MockClock {
    now_ns: AtomicU64,
    mode: MockMode,
    // Only used in Manual mode; a test double may lock.
    gate: Mutex<()>,
    moved: Condvar,
    sleepers: AtomicU64,
}

impl MockClock {
    /// A clock at `start` in the given mode.
    pub fn new(start: Time, mode: MockMode) -> Self {
        MockClock {
            now_ns: AtomicU64::new(start.0),
            mode,
            gate: Mutex::new(()),
            moved: Condvar::new(),
            sleepers: AtomicU64::new(0),
        }
    }

    /// Moves the clock forward by `d` and wakes sleepers whose deadline passed.
    pub fn advance(&self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.now_ns.fetch_add(ns, Ordering::SeqCst);
        self.notify();
    }

    #[cfg(test)]
    /// Sets the clock to `t` if that is later than now.
    pub(crate) fn set(&self, t: Time) {
        self.now_ns.fetch_max(t.0, Ordering::SeqCst);
        self.notify();
    }

    /// How many threads are blocked in `sleep_until` (Manual mode). Lets a
    /// test wait until a loop has reached its sleep before advancing.
    pub fn sleepers(&self) -> u64 {
        self.sleepers.load(Ordering::SeqCst)
    }

    fn notify(&self) {
        // Taking the gate orders the store before any sleeper's re-check.
        drop(self.gate.lock().unwrap_or_else(|e| e.into_inner()));
        self.moved.notify_all();
    }
}

impl Clock for MockClock {
    fn now(&self) -> Time {
        Time(self.now_ns.load(Ordering::SeqCst))
    }

    fn sleep_until(&self, deadline: Time) -> Time {
        match self.mode {
            MockMode::AutoAdvance => {
                self.now_ns.fetch_max(deadline.0, Ordering::SeqCst);
                self.now()
            }
            MockMode::Manual => {
                let mut guard = self.gate.lock().unwrap_or_else(|e| e.into_inner());
                self.sleepers.fetch_add(1, Ordering::SeqCst);
                while self.now() < deadline {
                    guard = self.moved.wait(guard).unwrap_or_else(|e| e.into_inner());
                }
                self.sleepers.fetch_sub(1, Ordering::SeqCst);
                self.now()
            }
        }
    }
}

impl<C: Clock + ?Sized> Clock for std::sync::Arc<C> {
    fn now(&self) -> Time {
        (**self).now()
    }
    fn sleep_until(&self, deadline: Time) -> Time {
        (**self).sleep_until(deadline)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn time_arithmetic_saturates() {
        let t = Time::from_nanos(5);
        assert_eq!(t - Time::from_nanos(9), Duration::ZERO);
        assert_eq!(
            Time::from_nanos(u64::MAX) + Duration::from_secs(1),
            Time::from_nanos(u64::MAX)
        );
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::ZERO);
        assert_eq!(Time::from_secs_f64(-1.0), Time::ZERO);
        assert_eq!(Time::from_secs_f64(1.5).as_nanos(), 1_500_000_000);
        assert!((Time::from_nanos(1).secs_since(Time::from_nanos(3)) + 2e-9).abs() < 1e-18);
    }

    #[test]
    fn monotonic_clock_moves_forward_and_sleeps_to_deadline() {
        let c = MonotonicClock;
        let a = c.now();
        let deadline = a + Duration::from_millis(2);
        let woke = c.sleep_until(deadline);
        assert!(woke >= deadline, "woke {woke:?} before {deadline:?}");
        // A past deadline returns at once and does not go backwards.
        assert!(c.sleep_until(a) >= woke);
    }

    #[test]
    fn auto_advance_mock_jumps_to_deadline_and_never_back() {
        let c = MockClock::new(Time::from_nanos(100), MockMode::AutoAdvance);
        assert_eq!(c.sleep_until(Time::from_nanos(50)), Time::from_nanos(100));
        assert_eq!(
            c.sleep_until(Time::from_nanos(1_000)),
            Time::from_nanos(1_000)
        );
        c.set(Time::from_nanos(10));
        assert_eq!(c.now(), Time::from_nanos(1_000));
    }

    #[test]
    fn manual_mock_blocks_until_advanced() {
        let c = Arc::new(MockClock::new(Time::ZERO, MockMode::Manual));
        let c2 = Arc::clone(&c);
        let h = std::thread::spawn(move || c2.sleep_until(Time::from_nanos(10_000)));
        while c.sleepers() == 0 {
            std::thread::yield_now();
        }
        c.advance(Duration::from_nanos(5_000));
        // Give a wrongly woken sleeper the chance to return.
        std::thread::sleep(Duration::from_millis(20));
        assert!(!h.is_finished(), "woke before its deadline");
        c.advance(Duration::from_nanos(5_000));
        assert_eq!(h.join().unwrap(), Time::from_nanos(10_000));
    }
}
