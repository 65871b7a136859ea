//! The daemon's adapters: the hardware and the operating system behind
//! small traits, so that tests and `run --sim` can swap them.

pub(crate) mod audio_alsa;
pub mod can;
pub mod can_socket;
pub mod notify;
pub(crate) mod rtsched;
