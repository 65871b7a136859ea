//! The daemon: threads, run states and I/O adapters around the pure cores.
//!
//! Three groups, so that the split is visible:
//! - [`logic`], pure (no clock, no I/O, no threads): [`logic::state`] (run
//!   states and safety rules), [`logic::control`] (one control tick),
//!   [`logic::arming`] (arming confirmation), [`logic::sensors`] (frames →
//!   snapshot), [`logic::tuning`] (dotted keys, `save`).
//! - [`threads`], the loops that drive the logic: [`threads::audio`]
//!   (capture + localization), [`threads::can_thread`] (receive, and the
//!   CiA 402 boot in [`threads::canopen_boot`]), [`threads::control_loop`]
//!   (fixed rate, SCHED_FIFO), [`threads::socket`] (tokio, control socket)
//!   with the [`threads::reporter`], and the counters they share
//!   ([`threads::stats`]).
//! - [`adapters`], the hardware and OS behind traits: [`adapters::can`]
//!   (the CAN seam and the in-memory bus), [`adapters::can_socket`],
//!   [`adapters::audio_alsa`], [`adapters::notify`], [`adapters::rtsched`].
//!
//! [`run`] wires them together. See ARCHITECTURE.md for the thread diagram.

pub mod adapters;
pub mod logic;
pub mod run;
pub mod threads;
