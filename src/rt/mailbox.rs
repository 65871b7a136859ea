//! Hand a heap value to a real-time thread without the real-time thread
//! allocating or freeing anything.
//!
//! Purpose: a tuning change or a reloaded configuration is built and
//! validated on a normal thread; the control thread must pick it up at a tick
//! boundary, atomically, without calling the allocator.
//!
//! Algorithm: two atomic pointers. `post` boxes the value and swaps it into
//! `pending` (freeing any older value that was never taken, on the posting
//! thread). The consumer's `take_into` swaps `pending` out, exchanges the
//! box's contents with its live value by `mem::swap` (no allocation: a `Vec`
//! swaps its pointer), and parks the box, now holding the old value, in
//! `retired`. The producer frees retired boxes at its next `post` or
//! `collect`.
//!
//! Invariants: the consumer never allocates or deallocates; each box is owned
//! by exactly one of the producer, `pending`, the consumer (during
//! `take_into`) or `retired`. One producer and one consumer.

use std::ptr;
use std::sync::Arc;
use std::sync::atomic::{AtomicPtr, Ordering};

struct Slots<T> {
    pending: AtomicPtr<T>,
    retired: AtomicPtr<T>,
}

impl<T> Drop for Slots<T> {
    fn drop(&mut self) {
        for p in [self.pending.get_mut(), self.retired.get_mut()] {
            if !p.is_null() {
                // SAFETY: a non-null pointer in a slot came from Box::into_raw
                // and is owned by the slot; we are its last owner.
                drop(unsafe { Box::from_raw(*p) });
            }
        }
    }
}

/// The posting end.
pub struct Poster<T> {
    slots: Arc<Slots<T>>,
}

/// The real-time end.
pub struct Taker<T> {
    slots: Arc<Slots<T>>,
}

impl<T> std::fmt::Debug for Poster<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("mailbox::Poster").finish_non_exhaustive()
    }
}

impl<T> std::fmt::Debug for Taker<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("mailbox::Taker").finish_non_exhaustive()
    }
}

/// A connected poster/taker pair.
pub fn mailbox<T: Send>() -> (Poster<T>, Taker<T>) {
    let slots = Arc::new(Slots {
        pending: AtomicPtr::new(ptr::null_mut()),
        retired: AtomicPtr::new(ptr::null_mut()),
    });
    (
        Poster {
            slots: Arc::clone(&slots),
        },
        Taker { slots },
    )
}

impl<T: Send> Poster<T> {
    /// Offers `value` to the taker, replacing an offer not yet taken.
    pub fn post(&mut self, value: T) {
        self.collect();
        let new = Box::into_raw(Box::new(value));
        let old = self.slots.pending.swap(new, Ordering::AcqRel);
        if !old.is_null() {
            // SAFETY: `old` came from Box::into_raw in an earlier `post` and
            // the swap made us its only owner.
            drop(unsafe { Box::from_raw(old) });
        }
    }

    #[cfg(test)]
    /// Whether the last posted value is still waiting to be taken.
    pub(crate) fn is_pending(&self) -> bool {
        !self.slots.pending.load(Ordering::Acquire).is_null()
    }

    /// Frees the value the taker replaced, if any.
    pub(crate) fn collect(&mut self) {
        let old = self.slots.retired.swap(ptr::null_mut(), Ordering::AcqRel);
        if !old.is_null() {
            // SAFETY: the taker parked a Box::into_raw pointer in `retired`
            // and the swap made us its only owner.
            drop(unsafe { Box::from_raw(old) });
        }
    }
}

impl<T: Send> Taker<T> {
    /// If a value was posted, swaps it into `live` and returns true. Never
    /// allocates or frees. If the previous old value has not been collected
    /// yet, the new offer waits for the next call (returns false).
    pub(crate) fn take_into(&mut self, live: &mut T) -> bool {
        if self.slots.pending.load(Ordering::Relaxed).is_null()
            || !self.slots.retired.load(Ordering::Acquire).is_null()
        {
            return false;
        }
        let p = self.slots.pending.swap(ptr::null_mut(), Ordering::AcqRel);
        if p.is_null() {
            return false;
        }
        // SAFETY: `p` came from Box::into_raw in `post` (valid, aligned,
        // initialised); the swap made this thread its only owner until it is
        // parked in `retired` below, so it cannot overlap `live`.
        unsafe { std::ptr::swap(p, live) };
        // `retired` was null (checked above) and only this thread fills it.
        self.slots.retired.store(p, Ordering::Release);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taker_swaps_in_the_newest_value_and_the_poster_frees_the_old() {
        let (mut post, mut take) = mailbox::<Vec<u32>>();
        let mut live = vec![0];
        assert!(!take.take_into(&mut live));
        post.post(vec![1]);
        post.post(vec![2]); // replaces the untaken [1]
        assert!(post.is_pending());
        assert!(take.take_into(&mut live));
        assert_eq!(live, [2]);
        assert!(!post.is_pending());
        // Old value parked until collected: the next offer waits.
        post.post(vec![3]);
        post.collect();
        assert!(take.take_into(&mut live));
        assert_eq!(live, [3]);
    }

    #[test]
    fn taking_does_not_allocate_or_free() {
        // The crate's counting allocator is not global in unit tests, so
        // check the mechanism instead: the live Vec keeps the posted buffer.
        let (mut post, mut take) = mailbox::<Vec<u8>>();
        let v = vec![7u8; 1024];
        let ptr_before = v.as_ptr();
        post.post(v);
        let mut live = Vec::new();
        assert!(take.take_into(&mut live));
        assert_eq!(live.as_ptr(), ptr_before, "moved, not copied");
    }

    #[test]
    fn many_posts_across_threads_end_with_the_last() {
        let (mut post, mut take) = mailbox::<(u64, u64)>();
        let h = std::thread::spawn(move || {
            for i in 1..=10_000u64 {
                post.post((i, i * 3));
            }
            post
        });
        let mut live = (0, 0);
        let mut last = 0;
        while last < 10_000 {
            if take.take_into(&mut live) {
                assert_eq!(live.1, live.0 * 3);
                assert!(live.0 > last);
                last = live.0;
            }
            if h.is_finished() && live.0 < 10_000 {
                // The producer is done; drain what is left.
                let mut post = h.join().unwrap();
                post.collect();
                assert!(take.take_into(&mut live));
                assert_eq!(live.0, 10_000);
                break;
            }
        }
    }
}
