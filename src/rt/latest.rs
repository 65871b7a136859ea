//! Latest-value hand-over between two threads: a triple buffer.
//!
//! Purpose: the audio thread publishes each new sound estimate and the
//! control thread reads the newest one at its tick; the CAN thread does the
//! same with sensor state. Neither side may wait for the other.
//!
//! Algorithm: three slots. The writer owns one (`back`), the reader owns one
//! (`front`), and the third is parked in an atomic byte together with a
//! "fresh" bit. `publish` writes into `back`, then swaps it with the parked
//! slot, setting the fresh bit. `read` swaps `front` with the parked slot only
//! if the fresh bit is set. Both are one atomic swap: wait-free.
//!
//! Invariants: at every instant each slot index is held by exactly one of the
//! writer, the reader, or the parked byte, so a slot is never accessed by both
//! threads at once. [`Writer`] and [`Reader`] are not `Clone`: one of each.

use std::cell::UnsafeCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

const INDEX_MASK: u8 = 0b011;
const FRESH: u8 = 0b100;

struct Shared<T> {
    slots: [UnsafeCell<T>; 3],
    parked: AtomicU8,
}

// SAFETY: a slot is only ever touched by the single thread that currently owns
// its index (see the module invariants); ownership passes through `parked` with
// AcqRel swaps, which order the writes to a slot before the reads of it.
unsafe impl<T: Send> Sync for Shared<T> {}

/// The producing end.
pub struct Writer<T> {
    shared: Arc<Shared<T>>,
    back: u8,
}

/// The consuming end.
pub struct Reader<T> {
    shared: Arc<Shared<T>>,
    front: u8,
}

impl<T> std::fmt::Debug for Writer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("latest::Writer").finish_non_exhaustive()
    }
}

impl<T> std::fmt::Debug for Reader<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("latest::Reader").finish_non_exhaustive()
    }
}

/// A connected writer/reader pair whose reader first sees `initial`.
pub fn channel<T: Copy + Send>(initial: T) -> (Writer<T>, Reader<T>) {
    let shared = Arc::new(Shared {
        slots: [
            UnsafeCell::new(initial),
            UnsafeCell::new(initial),
            UnsafeCell::new(initial),
        ],
        parked: AtomicU8::new(1),
    });
    (
        Writer {
            shared: Arc::clone(&shared),
            back: 0,
        },
        Reader { shared, front: 2 },
    )
}

impl<T: Copy + Send> Writer<T> {
    /// Makes `value` the newest value. Wait-free; never allocates.
    pub fn publish(&mut self, value: T) {
        // SAFETY: the writer exclusively owns slot `back` (module invariant).
        unsafe {
            *self.shared.slots[self.back as usize].get() = value;
        }
        let old = self.shared.parked.swap(self.back | FRESH, Ordering::AcqRel);
        self.back = old & INDEX_MASK;
    }
}

impl<T: Copy + Send> Reader<T> {
    /// The newest published value (or the previous one if nothing new came).
    pub fn read(&mut self) -> T {
        self.take_fresh();
        // SAFETY: the reader exclusively owns slot `front` (module invariant).
        unsafe { *self.shared.slots[self.front as usize].get() }
    }

    #[cfg(test)]
    /// The newest value if one was published since the last read.
    pub(crate) fn read_new(&mut self) -> Option<T> {
        if self.take_fresh() {
            // SAFETY: as in `read`.
            Some(unsafe { *self.shared.slots[self.front as usize].get() })
        } else {
            None
        }
    }

    fn take_fresh(&mut self) -> bool {
        if self.shared.parked.load(Ordering::Relaxed) & FRESH == 0 {
            return false;
        }
        let old = self.shared.parked.swap(self.front, Ordering::AcqRel);
        self.front = old & INDEX_MASK;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reader_sees_initial_then_newest() {
        let (mut w, mut r) = channel(0u64);
        assert_eq!(r.read(), 0);
        assert_eq!(r.read_new(), None);
        w.publish(1);
        w.publish(2);
        assert_eq!(r.read_new(), Some(2));
        assert_eq!(r.read_new(), None);
        assert_eq!(r.read(), 2);
        w.publish(3);
        assert_eq!(r.read(), 3);
    }

    #[test]
    fn values_are_never_torn_across_threads() {
        // Each value is a pair that must stay consistent.
        let (mut w, mut r) = channel((0u64, 0u64));
        let h = std::thread::spawn(move || {
            for i in 1..=200_000u64 {
                w.publish((i, i.wrapping_mul(0x9E37_79B9_7F4A_7C15)));
            }
        });
        let mut last = 0;
        while last < 200_000 {
            let (a, b) = r.read();
            assert_eq!(b, a.wrapping_mul(0x9E37_79B9_7F4A_7C15), "torn read");
            assert!(a >= last, "went backwards: {a} < {last}");
            last = a;
        }
        h.join().unwrap();
    }
}
