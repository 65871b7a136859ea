//! CANopen (CiA 301) and the CiA 402 drive profile, for `[can] profile =
//! "cia402"`: the daemon is the CANopen master of the two wheel
//! nodes named in `[can.left]` / `[can.right]` and touches no other node.
//!
//! Purpose: everything the daemon, the emulated drive in `sim-node` and the
//! tests need to speak to a CiA 402 drive, as pure, sans-IO cores:
//! - [`nmt`]: identifiers, NMT commands, SYNC, boot-up/heartbeat;
//! - [`sdo`] (client) and [`sdo_server`] (server): expedited and segmented
//!   transfers, timeouts, aborts; [`abort`]: abort codes with meanings;
//! - [`pdo`]: the PDO mapping the daemon configures and its codecs;
//! - [`emcy`]: emergency messages;
//! - [`power`]: statusword decoding and controlword sequencing;
//! - [`units`]: wheel rad/s and rad ↔ drive units;
//! - [`plan`] and [`boot`]: the boot of one node (NMT reset communication,
//!   boot-up, configuration with read-back, NMT start);
//! - [`config`]: the `[can.cia402]` section.
//!
//! Invariants: no I/O, no clock (time is a parameter), no allocation on any
//! per-frame or per-tick call; decoders never panic; every error is a
//! [`CanopenError`] naming node, object and reason.

pub(crate) mod abort;
pub mod boot;
pub(crate) mod config;
pub mod emcy;
mod error;
pub mod host;
pub mod nmt;
pub mod pdo;
pub(crate) mod plan;
pub mod power;
pub(crate) mod sdo;
pub(crate) mod sdo_server;
pub(crate) mod units;

pub(crate) use config::Cia402Config;
pub(crate) use error::CanopenError;
