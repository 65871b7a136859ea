//! Shared by the tests against the Python `canopen` drives
//! (tests/it/protocol_cia402_peer.rs on a pipe, tests/hil_cia402_peer.rs on
//! vcan0): what a drive's dictionary must hold once the daemon configured
//! it, as tests/canopen/cia402_peer.py reports it per node.

#![allow(dead_code)]

use serde_json::{Value, json};

/// `n` is one node of the peer's summary: operational, in `mode` (3 or
/// 9), with the heartbeat period `heartbeat_ms`, RPDO1 on `rpdo_cob`, and
/// the profile's mappings and transmission types (synchronous in mode 9,
/// event-driven in mode 3).
pub fn assert_configured(n: &Value, node: &str, mode: i64, heartbeat_ms: u16, rpdo_cob: u64) {
    assert_eq!(n["nmt"], "OPERATIONAL", "mode {mode} node {node}: {n}");
    assert_eq!(n["mode"], mode, "node {node}");
    assert_eq!(n["heartbeat_ms"], heartbeat_ms, "node {node}");
    assert_eq!(n["rpdo1_cob"], rpdo_cob, "node {node}");
    assert_eq!(n["rpdo1_map"], json!([0x6040_0010, 0x60FF_0020]));
    assert_eq!(n["tpdo1_map"], json!([0x6064_0020, 0x606C_0020]));
    assert_eq!(n["tpdo2_map"], json!([0x6041_0010]));
    let t = if mode == 9 { 1 } else { 255 };
    assert_eq!(n["tx_types"], json!([t, t, t]), "node {node}");
}
