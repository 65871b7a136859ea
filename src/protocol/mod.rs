//! Wire formats: the CAN profiles and the control-socket protocol. Pure
//! codecs: no sockets, no clock; the CAN per-frame paths do not allocate.
//!
//! - [`can`]: frames between the daemon, the wheel drivers and the infrared
//!   sensor node (both directions, both profiles).
//! - [`ctl`]: the control socket's line-delimited JSON requests and replies.

pub mod can;
pub mod ctl;
