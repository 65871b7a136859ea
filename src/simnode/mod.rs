//! The robot's hardware, simulated in real time: the motor drivers, the
//! infrared node and the microphones, speaking the daemon's real interfaces
//! (`phonotaxis sim-node` on vcan0 and an ALSA playback device; the
//! in-process backend of `phonotaxis run --sim`).

pub(crate) mod alsa_play;
pub(crate) mod audio_link;
pub mod cia402;
pub(crate) mod cia402_od;
pub(crate) mod driver;
pub mod emulator;
pub(crate) mod in_process;
pub mod node;
pub(crate) mod odrive;
pub(crate) mod on_interfaces;
pub(crate) mod realtime;

use std::time::Duration;

/// Frames each direction of the in-memory bus between the daemon side and
/// the simulated node holds (both wirings).
pub(crate) const BUS_FRAMES: usize = 4096;
/// How long a receive on that in-memory bus waits before it looks again.
pub(crate) const BUS_POLL: Duration = Duration::from_millis(20);
