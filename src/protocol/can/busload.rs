//! Bus load of a configuration at its nominal rates.
//!
//! Algorithm: a classic base-format data frame with `n` data bytes occupies
//! `47 + 8n` bit times on the bus (SOF, 11-bit id, RTR, IDE, r0, DLC, data,
//! 15-bit CRC, delimiters, ACK, 7-bit EOF and the 3-bit intermission). Bit
//! stuffing adds at most `floor((34 + 8n − 1) / 4)` bits, since the 34 + 8n
//! bits from SOF to the end of the CRC are stuffed and the worst pattern
//! stuffs one bit per four after the first (Davis et al., "Controller Area
//! Network (CAN) schedulability analysis: refuted, revisited and revised",
//! 2007). For n = 8: 111 bits nominal, 135 worst case.
//!
//! The message set and rates come from `[can]` and the control rate; the
//! result is the fraction of `bitrate_bps` those frames occupy.

use super::config::{CanConfig, ProfileKind};

/// Bit times of a base-format data frame with `dlc` bytes (clamped to 8),
/// without stuffing.
pub(crate) const fn frame_bits_nominal(dlc: u8) -> u32 {
    let n = if dlc > 8 { 8 } else { dlc } as u32;
    47 + 8 * n
}

/// Bit times of a base-format data frame with `dlc` bytes, worst-case
/// stuffing.
pub(crate) const fn frame_bits_worst(dlc: u8) -> u32 {
    let n = if dlc > 8 { 8 } else { dlc } as u32;
    frame_bits_nominal(dlc) + (34 + 8 * n - 1) / 4
}

/// One message stream: frames per second and data length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stream {
    /// What it is.
    pub name: &'static str,
    /// Frames per second (all senders of this message together).
    pub frames_per_s: f64,
    /// Data length.
    pub dlc: u8,
}

/// The bus load of a configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BusLoad {
    /// The streams counted (setpoints, encoders, status, IR).
    pub streams: [Stream; 4],
    /// All frames per second.
    pub frames_per_s: f64,
    /// Bits per second without stuffing.
    pub bits_per_s_nominal: f64,
    /// Bits per second with worst-case stuffing.
    pub bits_per_s_worst: f64,
    /// `bits_per_s_nominal / bitrate`.
    pub load_nominal: f64,
    /// `bits_per_s_worst / bitrate`.
    pub load_worst: f64,
}

/// The load of `c` with setpoints sent at `setpoint_rate_hz` (the control
/// rate).
pub(crate) fn bus_load(c: &CanConfig, setpoint_rate_hz: f64) -> BusLoad {
    let (setpoint_frames, setpoint_name) = match c.profile {
        ProfileKind::Phonotaxis => (1.0, "setpoint (both wheels)"),
        ProfileKind::Odrive => (2.0, "Set_Input_Vel (per wheel)"),
        ProfileKind::Cia402
            if c.cia402.mode == super::cia402::config::MODE_CYCLIC_SYNC_VELOCITY =>
        {
            (3.0, "RPDO1 (per wheel) and SYNC")
        }
        ProfileKind::Cia402 => (2.0, "RPDO1 (per wheel)"),
    };
    let streams = [
        Stream {
            name: setpoint_name,
            frames_per_s: setpoint_frames * setpoint_rate_hz,
            dlc: 8,
        },
        Stream {
            name: "encoder feedback (2 wheels)",
            frames_per_s: 2.0 * c.encoder_rate_hz,
            dlc: 8,
        },
        Stream {
            name: "driver status / heartbeat (2 wheels)",
            frames_per_s: 2.0 * c.status_rate_hz,
            dlc: 8,
        },
        Stream {
            name: "infrared",
            frames_per_s: f64::from(c.ir_frames()) * c.ir_rate_hz,
            dlc: 8,
        },
    ];
    let mut frames = 0.0;
    let mut nominal = 0.0;
    let mut worst = 0.0;
    for s in &streams {
        frames += s.frames_per_s;
        nominal += s.frames_per_s * f64::from(frame_bits_nominal(s.dlc));
        worst += s.frames_per_s * f64::from(frame_bits_worst(s.dlc));
    }
    let rate = f64::from(c.bitrate_bps.max(1));
    BusLoad {
        streams,
        frames_per_s: frames,
        bits_per_s_nominal: nominal,
        bits_per_s_worst: worst,
        load_nominal: nominal / rate,
        load_worst: worst / rate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_bits_known_values() {
        assert_eq!(frame_bits_nominal(8), 111);
        assert_eq!(frame_bits_worst(8), 135);
        assert_eq!(frame_bits_nominal(0), 47);
        assert_eq!(frame_bits_worst(0), 55);
        assert_eq!(frame_bits_worst(200), 135);
    }

    #[test]
    fn default_load_matches_the_documented_figures() {
        // docs/can-protocol.md: 200 + 200 + 20 + 50 = 470 frames/s;
        // 470 × 111 = 52 170 bit/s (10.4 %), 470 × 135 = 63 450 bit/s
        // (12.7 %) at 500 kbit/s.
        let l = bus_load(&CanConfig::default(), 200.0);
        assert_eq!(l.frames_per_s, 470.0);
        assert_eq!(l.bits_per_s_nominal, 52_170.0);
        assert_eq!(l.bits_per_s_worst, 63_450.0);
        assert!((l.load_worst - 0.1269).abs() < 1e-12);
        let o = bus_load(
            &CanConfig {
                profile: ProfileKind::Odrive,
                ..CanConfig::default()
            },
            200.0,
        );
        // 400 + 200 + 20 + 50 = 670 frames/s, 670 × 135 = 90 450 bit/s.
        assert_eq!(o.frames_per_s, 670.0);
        assert_eq!(o.bits_per_s_worst, 90_450.0);
    }
}
