//! The daemon's threads and tasks: each loop owns its timing and its
//! queues, and calls the pure logic in [`super::logic`] for every decision.
//! I/O goes through the traits of [`super::adapters`].

pub mod audio;
pub(crate) mod can_thread;
pub(crate) mod canopen_boot;
pub mod control_loop;
pub(crate) mod localizer_sink;
pub(crate) mod reporter;
pub(crate) mod socket;
pub(crate) mod stats;
