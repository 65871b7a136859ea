//! Room acoustics for two microphones: the signal side of the simulator and
//! of the localizer's tests and accuracy benchmark.
//!
//! Purpose: synthesize what the left and right microphones of the robot hear
//! from a source in a room, deterministically for a seed, with the ground
//! truth that the localizer is judged against.
//!
//! Pieces (each file documents its algorithm):
//! - [`geometry`]: positions, path-length differences, the true lateral
//!   angle `asin(Δ / d_m)`, the speed of sound from the air temperature.
//! - [`fractional_delay`]: a Kaiser-windowed-sinc kernel table and a
//!   streaming delay line whose delay may change every sample.
//! - [`room`]: shoebox rooms, RT60 → wall absorption (Eyring or Sabine),
//!   image-source impulse responses, the Schroeder RT60 estimate.
//! - [`convolve`]: FFT convolution.
//! - [`diffuse`]: the late reverberant tail (a feedback delay network heard
//!   as plane waves from all directions: a room's decay, energy and the
//!   diffuse-field interaural coherence).
//! - `render` (test-only): a moving source heard by a moving microphone pair in the
//!   free field, sample by sample (exact time-varying delays, 1/r gain).
//! - [`signal`]: white noise, bursts and sensor noise at a given SNR
//!   (ChaCha8, so every signal is reproducible from its seed).
//!
//! Invariants: pure functions and plain structs: no I/O, no clock, no global
//! state; invalid arguments give an [`AcousticsError`], never a panic.
//!
//! Typical use (a static scene):
//! ```
//! use phonotaxis::acoustics::{geometry::MicPair, room::*, signal};
//! let room = ShoeboxRoom::with_rt60([6.0, 5.0, 3.0], 0.4, 343.0, AbsorptionModel::Eyring)?;
//! let mics = MicPair::on_robot([3.0, 2.0, 0.3], 0.0, 0.30);
//! let source = [4.2, 2.8, 0.9];
//! let truth_rad = mics.lateral_angle_rad(source);
//! let s = signal::white_noise(1, 4_800, 0.1);
//! let [mut l, mut r] = room.render_pair(&s, source, &mics, &RirParams::new(48_000.0, 0.4))?;
//! signal::add_noise_at_snr(&mut [&mut l, &mut r], 10.0, None, 2);
//! # assert!(truth_rad > 0.0);
//! # Ok::<(), phonotaxis::acoustics::AcousticsError>(())
//! ```

pub(crate) mod convolve;
pub(crate) mod diffuse;
pub mod fractional_delay;
pub mod geometry;
#[cfg(test)]
mod render;
pub mod room;
pub mod signal;

/// Why an acoustic computation was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AcousticsError {
    /// Room dimensions or wall coefficients out of range.
    #[error("invalid room: {0}")]
    InvalidRoom(String),
    /// A source or microphone outside the room.
    #[error("{0}")]
    OutsideRoom(String),
    /// A sample rate, speed, duration or RT60 out of range.
    #[error("invalid acoustic parameters: {0}")]
    InvalidParams(String),
}
