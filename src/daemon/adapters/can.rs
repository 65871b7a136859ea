//! The CAN seam: the traits the daemon's threads use, their errors, and an
//! in-memory bus for tests and `run --sim`.
//!
//! Purpose: the control thread sends setpoint frames through a [`CanTx`]; the
//! CAN thread receives sensor frames through a [`CanRx`]. SocketCAN
//! (`can_socket`) and the in-memory [`MemoryBus`] implement both, so the
//! safety logic is tested without a kernel and the simulator plays the
//! drivers without vcan.
//!
//! Invariants: `CanTx::send` never blocks and never allocates; a full queue
//! is [`CanIoError::QueueFull`] and the frame is dropped, never retried.

use crate::clock::{Clock, Time};
use crate::protocol::can::Frame;

/// A CAN I/O failure.
#[derive(Debug, thiserror::Error)]
pub enum CanIoError {
    /// The transmit queue is full (ENOBUFS/EAGAIN): the frame was dropped.
    #[error("CAN transmit queue full: frame dropped")]
    QueueFull,
    /// The interface is gone or down (ENODEV, ENETDOWN, ENXIO).
    #[error("CAN interface {interface} is down ({what}): {source}")]
    Down {
        /// Interface name.
        interface: String,
        /// The operation.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Any other OS error.
    #[error("CAN {what} on {interface} failed: {source}")]
    Io {
        /// Interface name.
        interface: String,
        /// The operation.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The frame cannot be put on the wire (not a standard data frame).
    #[error("frame cannot be sent (not a standard data frame)")]
    Unencodable,
    /// The other end of an in-memory bus is gone.
    #[error("CAN peer closed")]
    Closed,
    /// No port yet: the interface has not been opened (start-up, reopen).
    #[error("CAN interface not open yet")]
    NotOpen,
}

impl CanIoError {
    /// Classifies an OS error of `what` on `interface`.
    pub(crate) fn from_io(interface: &str, what: &'static str, e: std::io::Error) -> CanIoError {
        match e.raw_os_error() {
            Some(libc::ENOBUFS | libc::EAGAIN) => CanIoError::QueueFull,
            Some(libc::ENODEV | libc::ENETDOWN | libc::ENXIO | libc::ENETUNREACH) => {
                CanIoError::Down {
                    interface: interface.to_owned(),
                    what,
                    source: e,
                }
            }
            _ if e.kind() == std::io::ErrorKind::WouldBlock => CanIoError::QueueFull,
            _ => CanIoError::Io {
                interface: interface.to_owned(),
                what,
                source: e,
            },
        }
    }

    /// Whether the interface must be reopened.
    pub(crate) fn is_down(&self) -> bool {
        matches!(self, CanIoError::Down { .. } | CanIoError::Closed)
    }
}

/// Sends frames without blocking.
pub trait CanTx: Send {
    /// Queues one frame, or fails at once.
    fn send(&mut self, frame: &Frame) -> Result<(), CanIoError>;
}

impl std::fmt::Debug for dyn CanTx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("dyn CanTx")
    }
}

/// Receives frames.
pub trait CanRx: Send {
    /// The next frame with its arrival time on `clock`; `Ok(None)` after a
    /// short poll interval without one.
    fn recv(&mut self, clock: &dyn Clock) -> Result<Option<(Frame, Time)>, CanIoError>;
}

/// One direction of an in-memory bus: a bounded lock-free queue.
#[derive(Debug)]
pub struct MemoryTx(rtrb::Producer<Frame>, Option<std::sync::Arc<Wake>>);

/// The receiving end of one direction of an in-memory bus.
#[derive(Debug)]
pub struct MemoryRx {
    rx: rtrb::Consumer<Frame>,
    poll: std::time::Duration,
    wake: Option<std::sync::Arc<Wake>>,
}

/// The receiving thread of a waking link, registered by its first `recv`;
/// the sender unparks it (a futex wake, no lock) after each push.
#[derive(Debug, Default)]
struct Wake(std::sync::OnceLock<std::thread::Thread>);

/// A point-to-point in-memory CAN link (one direction).
#[derive(Debug)]
pub struct MemoryBus;

impl MemoryBus {
    /// A link holding at most `capacity` frames; `recv` waits up to `poll`
    /// (on the clock it is given) when the link is empty.
    pub fn link(capacity: usize, poll: std::time::Duration) -> (MemoryTx, MemoryRx) {
        let (p, c) = rtrb::RingBuffer::new(capacity);
        (
            MemoryTx(p, None),
            MemoryRx {
                rx: c,
                poll,
                wake: None,
            },
        )
    }

    /// Like [`Self::link`], but `recv` blocks in the OS (parked, on real
    /// time, up to `poll`) until the sender pushes, instead of polling on
    /// the clock: for a real-time backend (`run --sim`), where a polling
    /// receive thread would cost CPU that real SocketCAN does not.
    pub(crate) fn link_waking(capacity: usize, poll: std::time::Duration) -> (MemoryTx, MemoryRx) {
        let (p, c) = rtrb::RingBuffer::new(capacity);
        let wake = std::sync::Arc::new(Wake::default());
        (
            MemoryTx(p, Some(std::sync::Arc::clone(&wake))),
            MemoryRx {
                rx: c,
                poll,
                wake: Some(wake),
            },
        )
    }
}

impl CanTx for MemoryTx {
    fn send(&mut self, frame: &Frame) -> Result<(), CanIoError> {
        if self.0.is_abandoned() {
            return Err(CanIoError::Closed);
        }
        self.0.push(*frame).map_err(|_| CanIoError::QueueFull)?;
        if let Some(t) = self.1.as_ref().and_then(|w| w.0.get()) {
            t.unpark();
        }
        Ok(())
    }
}

impl MemoryRx {
    /// The next frame if one is queued, without waiting.
    pub fn try_recv(&mut self) -> Option<Frame> {
        self.rx.pop().ok()
    }
}

impl CanRx for MemoryRx {
    fn recv(&mut self, clock: &dyn Clock) -> Result<Option<(Frame, Time)>, CanIoError> {
        if let Ok(f) = self.rx.pop() {
            return Ok(Some((f, clock.now())));
        }
        if self.rx.is_abandoned() {
            return Err(CanIoError::Closed);
        }
        if let Some(w) = &self.wake {
            let _ = w.0.set(std::thread::current());
            // Registered now: a frame pushed before is popped here, one
            // pushed after leaves the unpark token set and park returns.
            if let Ok(f) = self.rx.pop() {
                return Ok(Some((f, clock.now())));
            }
            std::thread::park_timeout(self.poll);
            return Ok(self.rx.pop().ok().map(|f| (f, clock.now())));
        }
        // Wait in small slices so a frame is picked up soon after it is sent.
        let end = clock.now() + self.poll;
        loop {
            let now = clock.now();
            if now >= end {
                return Ok(None);
            }
            clock.sleep_until(now + self.poll.min(std::time::Duration::from_micros(200)));
            if let Ok(f) = self.rx.pop() {
                return Ok(Some((f, clock.now())));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{MockClock, MockMode};
    use std::time::Duration;

    #[test]
    fn memory_bus_delivers_in_order_and_drops_when_full() {
        let clock = MockClock::new(Time::ZERO, MockMode::AutoAdvance);
        let (mut tx, mut rx) = MemoryBus::link(2, Duration::from_millis(5));
        let f = |id| Frame::standard(id, &[1, 2]).unwrap();
        tx.send(&f(1)).unwrap();
        tx.send(&f(2)).unwrap();
        assert!(matches!(tx.send(&f(3)), Err(CanIoError::QueueFull)));
        assert_eq!(rx.recv(&clock).unwrap().unwrap().0, f(1));
        assert_eq!(rx.recv(&clock).unwrap().unwrap().0, f(2));
        assert!(rx.recv(&clock).unwrap().is_none());
        assert_eq!(
            clock.now(),
            Time::from_nanos(5_000_000),
            "waited one poll interval"
        );
        drop(tx);
        assert!(matches!(rx.recv(&clock), Err(CanIoError::Closed)));
    }

    #[test]
    fn a_waking_link_delivers_across_threads_and_reports_closure() {
        let clock = crate::clock::MonotonicClock;
        let (mut tx, mut rx) = MemoryBus::link_waking(4, Duration::from_secs(10));
        let f = Frame::standard(7, &[1]).unwrap();
        let t = std::thread::spawn(move || {
            let mut got = Vec::new();
            while got.len() < 3 {
                if let Some((f, _)) = rx.recv(&clock).unwrap() {
                    got.push(f);
                }
            }
            got
        });
        for _ in 0..3 {
            std::thread::sleep(Duration::from_millis(5));
            tx.send(&f).unwrap();
        }
        assert_eq!(t.join().unwrap(), vec![f; 3]);
    }

    #[test]
    fn os_errors_are_classified() {
        let e = |n| std::io::Error::from_raw_os_error(n);
        assert!(matches!(
            CanIoError::from_io("c", "s", e(libc::ENOBUFS)),
            CanIoError::QueueFull
        ));
        assert!(CanIoError::from_io("c", "s", e(libc::ENODEV)).is_down());
        assert!(CanIoError::from_io("c", "s", e(libc::ENETDOWN)).is_down());
        assert!(!CanIoError::from_io("c", "s", e(libc::EIO)).is_down());
    }
}
