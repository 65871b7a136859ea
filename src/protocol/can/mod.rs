//! CAN codecs of the daemon: pure, allocation-free encoders and
//! decoders for both sides of the bus.
//!
//! Purpose: the daemon's SocketCAN adapter, the hardware simulator
//! `sim-node` and the tests all speak the bus through this module. It knows
//! two profiles, chosen by `[can] profile`:
//! - `phonotaxis` (default): our own layout, documented in
//!   `config/phonotaxis.dbc` and `docs/can-protocol.md`: one setpoint frame
//!   for both wheels with mode, alive counter and CRC-8; per-wheel encoder
//!   feedback and driver status; infrared readings, four per frame.
//! - `odrive`: ODrive "CAN Simple" for the wheels ([`odrive`]); infrared stays
//!   on our frame.
//!
//! Layers:
//! - [`Frame`]: a socket-independent classic frame (Linux `can_id` word).
//! - [`phonotaxis`] and [`odrive`]: single-message layouts (wire values).
//! - [`CanProfile`] (host) and [`DeviceCodec`] (drivers and IR node):
//!   identifier dispatch and the wheel ↔ wire conversions from the config.
//! - [`errframe`]: Linux error frames → bus events; [`FilterList`]: kernel
//!   receive filters; [`AliveMonitor`]: alive-counter supervision;
//!   `busload::bus_load` (test-only): the bus load of a configuration.
//!
//! Invariants: no I/O, no clock, no allocation on any per-frame call; a
//! decoder never panics, whatever the bytes; a malformed frame on one of our
//! identifiers is a typed [`DecodeError`], any other frame is `Ok(None)`.

pub(crate) mod alive;
#[cfg(test)]
mod busload;
pub mod cia402;
mod config;
pub mod crc;
mod device;
pub mod errframe;
mod error;
mod filter;
mod frame;
pub mod odrive;
pub mod phonotaxis;
mod profile;
mod types;
mod wheels;

pub use alive::{AliveMonitor, AliveStatus};
pub use config::{
    CanConfig, LeftWheelCanConfig, MAX_IR_SENSORS, ODRIVE_MAX_NODE_ID, ProfileKind,
    RightWheelCanConfig, WheelParams,
};
pub use device::DeviceCodec;
pub use errframe::{BusErrors, BusEvent, BusState};
pub use error::{DecodeError, EncodeError, ProtocolError};
pub use filter::{FILTER_CAPACITY, Filter, FilterList};
pub use frame::{CAN_EFF_FLAG, CAN_EFF_MASK, CAN_ERR_FLAG, CAN_RTR_FLAG, CAN_SFF_MASK, Frame};
pub use profile::CanProfile;
pub use types::{
    BATCH_CAPACITY, DriverCommand, DriverState, DriverStatus, EncoderFeedback, FrameBatch, Inbound,
    IrFrame, SetpointFrames, Transition, WheelSide, WireIrReading, WireMode,
};
