//! `[telemetry]`: recording to MCAP and the Foxglove live view.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// `[telemetry]` (all off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetryConfig {
    /// Record every run to this MCAP file from the start (empty: off;
    /// `phonotaxis run --record FILE` sets it).
    pub record: String,
    /// Start the next file (`NAME.1.mcap`, …) past this size, MB.
    pub record_max_file_mb: u32,
    /// Where `ctl record start NAME` writes (an absolute directory; the
    /// systemd unit's StateDirectory). A client names only the file in it.
    pub record_dir: String,
    /// Foxglove WebSocket live view, `host:port` (empty: off). Loopback
    /// unless the administrator sets otherwise.
    pub foxglove_ws: String,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        TelemetryConfig {
            record: String::new(),
            record_max_file_mb: 1024,
            record_dir: "/var/lib/phonotaxis".into(),
            foxglove_ws: String::new(),
        }
    }
}

impl Validate for TelemetryConfig {
    fn validate(&self, v: &mut Validator) {
        v.int_range(
            "record_max_file_mb",
            self.record_max_file_mb.into(),
            1,
            1_000_000,
        );
        v.check(
            self.record_dir.starts_with('/'),
            "record_dir",
            "must be an absolute directory, like /var/lib/phonotaxis",
        );
        v.check(
            self.foxglove_ws.is_empty() || self.foxglove_ws.parse::<std::net::SocketAddr>().is_ok(),
            "foxglove_ws",
            "must be empty or an address like 127.0.0.1:8765",
        );
    }
}
