//! The daemon's pure logic: what a tick, a frame or a tuning request does,
//! as functions of their inputs. No clock, no I/O, no threads; the threads
//! in [`super::threads`] drive it, and the simulator drives the same code.

pub(crate) mod arming;
pub mod control;
pub mod sensors;
pub(crate) mod sound_hold;
pub mod state;
pub(crate) mod tuning;
