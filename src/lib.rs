//! phonotaxis: a two-wheeled robot that finds a sound source and drives to it
//! while it steers around obstacles, after "Sound source tracking considering
//! obstacle avoidance for a mobile robot" (model reference control, eqs. 1–31).
//!
//! The crate is one library with a thin binary. Pure cores (no I/O, no clock,
//! no allocation on their per-step path) sit beside thin I/O adapters; see
//! ARCHITECTURE.md for the map.
//!
//! Conventions: SI units, the unit in the name where not obvious; ROS REP-103
//! frames (x forward, y left, angles counter-clockwise, so a source on the
//! left has a positive bearing); audio channel 0 is the left microphone.

#![warn(unreachable_pub)]
// The module headers are the developers' map: they link to the crate-private
// pieces they describe. Read them with `cargo doc --document-private-items`,
// where every such link resolves; scripts/test builds that with warnings as
// errors, so an unresolved link fails the tests.
#![allow(rustdoc::private_intra_doc_links)]

pub mod acoustics;
pub mod analysis;
pub mod cli;
pub mod clock;
pub mod config;
pub mod controller;
pub mod daemon;
pub mod localize;
pub mod map;
pub mod pilot;
pub(crate) mod plot;
pub mod protocol;
pub mod record;
pub mod replay;
pub mod rt;
pub mod safety;
pub mod sim;
pub mod simnode;
pub mod wav;
