//! The daemon: threads, run states and I/O adapters around the pure cores.
//!
//! (Grows with issue 5; see ARCHITECTURE.md for the thread diagram.)

pub mod audio;
pub mod audio_alsa;
pub mod can;
pub mod can_socket;
pub mod can_thread;
pub mod control;
pub mod control_loop;
pub mod notify;
pub mod rtsched;
pub mod sensors;
pub mod state;
pub mod tuning;
