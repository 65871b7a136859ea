//! Wire formats: the CAN profile and the control-socket protocol. Pure codecs.

pub mod can;
