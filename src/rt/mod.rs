//! Real-time plumbing shared by the threads of the daemon.
//!
//! Purpose: everything the fast path (audio → DSP → control → CAN) needs to
//! talk to the rest of the process without allocating, locking or logging.
//!
//! - [`Counter`]: a relaxed atomic event counter, read by the reporter thread.
//! - [`Histogram`]: fixed log-spaced buckets of atomic counts (loop lateness).
//! - [`latest`]: a triple buffer that hands the newest value of a `Copy` type
//!   from one producer thread to one consumer thread, wait-free on both ends.
//! - [`mailbox`]: hands a heap value (a new configuration) to a real-time
//!   thread, which swaps it in without allocating or freeing.
//! - [`alloc_count`]: a counting global allocator for the tests that prove the
//!   per-hop and per-tick paths allocate nothing.
//! - [`RateLimit`]: lets through at most one log line per interval for a line
//!   that outside input can trigger.
//!
//! Invariants: nothing here allocates after construction, and no operation on
//! the real-time side blocks.

pub mod alloc_count;
mod counter;
mod histogram;
pub mod latest;
pub mod mailbox;
mod rate_limit;

pub(crate) use counter::Counter;
pub(crate) use histogram::Histogram;
pub(crate) use rate_limit::RateLimit;
