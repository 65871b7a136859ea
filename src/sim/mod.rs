//! Simulator of the robot's world: room, obstacles, speaker, robot plant and
//! sensors. Pure cores: no I/O, no clock, no
//! allocation on the per-step path.
//!
//! Purpose: give the lockstep closed loop (assembled by the integrator with
//! the real localization and controller code) a world to drive in:
//! - [`geometry`]: vectors, segments, simple polygons;
//! - [`world`]: room walls, low/high obstacles, speaker; ray casts,
//!   body-circle clearance, line of sight per medium;
//! - [`paths`]: per-microphone sound propagation taps (direct, diffracted
//!   around high obstacles with Maekawa's loss, first-order wall
//!   reflections), recomputed cheaply every audio block;
//! - [`plant`]: the robot's dynamics (eqs. 1–4) with DC wheel motors and
//!   their PI velocity controllers, friction, model error and disturbance;
//! - [`sensors`]: infrared rangers (Sharp-type) and quadrature encoders, with
//!   noise and dropout, deterministic for a seed;
//! - [`scenario`]: TOML scenario files, the paper's Table II cases
//!   ([`table2`]) and a seeded random-scenario generator ([`random`]).
//!
//! Invariants: every type here is deterministic given its inputs and seed
//! (same seed, bit-identical results); queries and steps do not allocate.

pub(crate) mod class_bench;
pub(crate) mod geometry;
pub(crate) mod hardware;
pub mod lockstep;
pub(crate) mod mics;
pub mod onboard;
pub mod paths;
pub(crate) mod plant;
pub(crate) mod plots;
pub mod random;
pub(crate) mod random_classes;
pub mod record;
pub(crate) mod reverb;
pub(crate) mod rng;
pub mod runner;
pub mod scenario;
pub(crate) mod sensors;
pub(crate) mod shortest;
pub mod table2;
pub(crate) mod world;

pub use geometry::{Polygon, Segment, Vec2};
pub use hardware::{ContactLog, Hardware, WorldEnd};
pub use lockstep::{Lockstep, LoopError, LoopParams, Outcome, RunSummary};
pub use mics::{BurstSpec, MicParams, MicSynth};
pub use paths::{PathParams, SoundPaths, Tap, TapKind, TapList};
pub use plant::{Disturbance, ModelError, MotorParams, Plant, PlantParams, PlantState, Pose};
pub use scenario::{Scenario, ScenarioError};
pub use sensors::{
    EncoderParams, Encoders, IrArray, IrParams, IrSensorPose, IrStatus, SimIrReading,
};
pub use world::{Medium, Obstacle, ObstacleKind, RayHit, Speaker, Target, World};

/// Errors of the simulator's world model.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    /// A polygon or the world layout is invalid.
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// A parameter is out of its range.
    #[error("invalid parameter {name}: {message}")]
    Parameter {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A caller buffer has the wrong length.
    #[error("buffer length {got}, expected {expected}")]
    BufferLength {
        /// Given length.
        got: usize,
        /// Needed length.
        expected: usize,
    },
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub(crate) fn check_range(
    name: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<(), SimError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SimError::Parameter {
            name,
            message: format!("must be finite and in [{lo}, {hi}], got {value}"),
        })
    }
}
