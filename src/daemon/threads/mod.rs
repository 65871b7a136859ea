//! The daemon's threads and tasks: each loop owns its timing and its
//! queues, and calls the pure logic in [`super::logic`] for every decision.
//! I/O goes through the traits of [`super::adapters`].

pub mod audio;
pub mod can_thread;
pub mod canopen_boot;
pub mod control_loop;
pub(crate) mod localizer_sink;
pub mod reporter;
pub mod socket;
pub mod stats;
