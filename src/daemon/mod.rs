//! The daemon: threads, run states and I/O adapters around the pure cores.
//!
//! Pure parts: [`state`] (run states and safety rules), [`control`] (one
//! control tick), [`sensors`] (frames → snapshot), [`tuning`] (dotted keys,
//! `save`). Threads: [`audio`] (capture + localization), [`can_thread`]
//! (receive, and the CiA 402 boot in [`canopen_boot`]), [`control_loop`] (fixed rate, SCHED_FIFO), [`socket`] (tokio,
//! control socket) with the [`reporter`]. Adapters: [`audio_alsa`],
//! [`can_socket`], the in-memory bus in [`can`], [`notify`], [`rtsched`].
//! [`run`] wires them together. See ARCHITECTURE.md for the thread diagram.

pub mod arming;
pub mod audio;
pub mod audio_alsa;
pub mod can;
pub mod can_socket;
pub mod can_thread;
pub mod canopen_boot;
pub mod control;
pub mod control_loop;
pub mod notify;
pub mod reporter;
pub mod rtsched;
pub mod run;
pub mod sensors;
pub mod socket;
pub mod state;
pub mod stats;
pub mod tuning;
