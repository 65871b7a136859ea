//! The robot's hardware, simulated in real time: the motor drivers, the
//! infrared node and the microphones, speaking the daemon's real interfaces
//! (`phonotaxis sim-node` on vcan0 and an ALSA playback device; the
//! in-process backend of `phonotaxis run --sim`).

pub mod alsa_play;
pub mod audio_link;
pub mod cia402;
pub mod cia402_od;
pub mod driver;
pub mod emulator;
pub mod in_process;
pub mod node;
pub mod odrive;
pub mod on_interfaces;
pub mod realtime;
