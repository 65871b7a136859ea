//! Stability and positional analysis of the closed loop (the paper's
//! section 3.3, eqs. 11–31, Fig. 7).
//!
//! Purpose: check, for the configured robot, gains and sensor angles, that
//! the reference-model controller stabilizes the approach along a wall
//! (`phonotaxis analyze poles`) and keeps the robot clear of it
//! (`phonotaxis analyze clearance`). docs/analysis.md derives everything.
//!
//! Parts:
//! - [`geometry`]: the wall of Fig. 4 as the sensors see it (eq. 11);
//! - [`linear`]: A of eq. 28, derived from eqs. 24–27 (row 5's sign fixed),
//!   in a general form that also carries the heading sensitivity of the
//!   sensor distances that eq. 12 drops;
//! - [`closed_loop`]: the nonlinear closed loop driven by the controller's
//!   own reference model, whose Jacobian is A (tested);
//! - [`modes`]: eigenvalues and the PBH split into controlled and fixed modes;
//! - [`mod@sweep`]: the Fig. 7 grid; [`mod@clearance`]: eqs. 29–31.
//!
//! Invariants: pure (no I/O); results are plain data with `Serialize`.

pub mod clearance;
pub mod closed_loop;
pub(crate) mod geometry;
pub mod linear;
pub mod modes;
pub mod sweep;

pub use clearance::{ClearanceReport, ClearanceSpec, clearance};
pub use sweep::{SweepModel, SweepReport, SweepSpec, sweep};

/// Why an analysis could not run.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::controller::ControllerError),
    /// Eq. 28 needs wall-side (left) sensors.
    #[error("no left infrared sensor: the wall of section 3.3 is on the robot's left")]
    NoWallSensors,
    /// No sensor beam meets the wall at this heading.
    #[error("no infrared beam meets the wall at phi_d = {phi_d_deg} deg")]
    WallNotSeen {
        /// φ_d, deg.
        phi_d_deg: f64,
    },
}
