//! `[can]`: the CAN interface, the profile on the wire, its identifiers and
//! the per-wheel mapping (node id, direction sign, gear ratio).
//!
//! Invariants after validation: every identifier the profile uses fits in 11
//! bits and no two collide; the two wheels have different node ids; every
//! rate, ratio and timeout is finite and inside its documented range. The
//! identifier arithmetic lives in [`IdPlan`], shared by validation, the
//! codecs, the receive filters and the bus-load figures.

use super::cia402::Cia402Config;
use super::cia402::nmt;
use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// Which frame layout the bus speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ProfileKind {
    /// Our own profile, documented in `config/phonotaxis.dbc`.
    #[default]
    Phonotaxis,
    /// ODrive "CAN Simple" for the wheels; infrared stays on our frame.
    Odrive,
    /// CANopen CiA 402 drives (`[can.cia402]`); infrared stays on our frame.
    Cia402,
}

/// Defines one wheel's section type. Two types rather than one, because
/// serde fills a missing key from the *type's* `Default`: `[can.right]` with
/// only `invert = true` must keep node id 2, not take the left wheel's 1.
macro_rules! wheel_section {
    ($(#[$doc:meta])* $name:ident, $node:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            /// Node id of the wheel's driver.
            pub node_id: u8,
            /// The motor is mounted mirrored: its positive direction drives
            /// the robot backwards. The codecs flip velocities and counts of
            /// this wheel.
            pub invert: bool,
            /// Motor revolutions per wheel revolution (encoder counts and
            /// ODrive turns are at the motor).
            pub gear_ratio: f64,
        }

        impl Default for $name {
            fn default() -> Self {
                $name {
                    node_id: $node,
                    invert: false,
                    gear_ratio: 1.0,
                }
            }
        }

        impl $name {
            /// The values as a side-independent [`WheelParams`].
            pub(crate) fn params(&self) -> WheelParams {
                WheelParams {
                    node_id: self.node_id,
                    invert: self.invert,
                    gear_ratio: self.gear_ratio,
                }
            }
        }
    };
}

wheel_section!(
    /// `[can.left]`: the left wheel's place on the bus (default node id 1).
    LeftWheelCanConfig,
    1
);
wheel_section!(
    /// `[can.right]`: the right wheel's place on the bus (default node id 2).
    RightWheelCanConfig,
    2
);

/// One wheel's settings, whichever side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelParams {
    /// Node id.
    pub node_id: u8,
    /// Mirrored motor.
    pub invert: bool,
    /// Motor revolutions per wheel revolution.
    pub gear_ratio: f64,
}

impl WheelParams {
    /// +1.0, or −1.0 when inverted.
    pub(crate) fn sign(&self) -> f64 {
        if self.invert { -1.0 } else { 1.0 }
    }
}

/// `[can]`: interface and identifiers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanConfig {
    /// SocketCAN interface name.
    pub interface: String,
    /// Frame layout on the wire.
    pub profile: ProfileKind,
    /// Bus bitrate, bit/s. The interface is configured outside the daemon
    /// (`ip link` / systemd-networkd); this value feeds the bus-load figures.
    pub bitrate_bps: u32,
    /// `phonotaxis`: identifier of the wheel setpoint frame (both wheels).
    pub setpoint_id: u16,
    /// `phonotaxis`: encoder feedback identifier = this + wheel node id.
    pub encoder_base_id: u16,
    /// `phonotaxis`: driver status identifier = this + wheel node id.
    pub status_base_id: u16,
    /// Both profiles: infrared frame k has identifier this + k.
    pub ir_base_id: u16,
    /// Number of infrared sensors (four per frame).
    pub ir_sensor_count: u8,
    /// Quadrature counts per motor revolution (500 PPR × 4 = 2000).
    pub encoder_counts_per_rev: u32,
    /// The drive-side watchdog: a driver stops when no valid setpoint has
    /// arrived for this long. Real drivers must be configured to match;
    /// `sim-node` plays it.
    pub setpoint_timeout_s: f64,
    /// Rate at which each driver sends encoder feedback, Hz.
    pub encoder_rate_hz: f64,
    /// Rate at which each driver sends its status/heartbeat, Hz.
    pub status_rate_hz: f64,
    /// Rate at which the sensor node sends each infrared frame, Hz.
    pub ir_rate_hz: f64,
    /// The left wheel.
    pub left: LeftWheelCanConfig,
    /// The right wheel.
    pub right: RightWheelCanConfig,
    /// The CiA 402 profile's settings.
    pub cia402: Cia402Config,
}

impl Default for CanConfig {
    fn default() -> Self {
        CanConfig {
            interface: "can0".into(),
            profile: ProfileKind::Phonotaxis,
            bitrate_bps: 500_000,
            setpoint_id: 0x100,
            encoder_base_id: 0x110,
            status_base_id: 0x130,
            ir_base_id: 0x120,
            ir_sensor_count: 4,
            encoder_counts_per_rev: 2000,
            setpoint_timeout_s: 0.1,
            encoder_rate_hz: 100.0,
            status_rate_hz: 10.0,
            ir_rate_hz: 50.0,
            left: LeftWheelCanConfig::default(),
            right: RightWheelCanConfig::default(),
            cia402: Cia402Config::default(),
        }
    }
}

impl CanConfig {
    /// The wheel's section.
    pub fn wheel(&self, side: super::WheelSide) -> WheelParams {
        match side {
            super::WheelSide::Left => self.left.params(),
            super::WheelSide::Right => self.right.params(),
        }
    }

    /// Number of infrared frames: `ceil(ir_sensor_count / 4)`.
    pub(crate) fn ir_frames(&self) -> u8 {
        self.ir_sensor_count.div_ceil(4)
    }
}

/// Highest ODrive node id (0x3F is the broadcast address in firmware 0.6).
pub const ODRIVE_MAX_NODE_ID: u8 = 0x3E;
/// Most infrared sensors (four frames).
pub const MAX_IR_SENSORS: u8 = 16;

/// Every identifier a configuration uses, with a name for messages. Built
/// with wide arithmetic so that an out-of-range base cannot wrap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct IdPlan {
    entries: [(&'static str, u32); 24],
    len: usize,
}

impl IdPlan {
    pub(crate) fn new(c: &CanConfig) -> IdPlan {
        let mut p = IdPlan {
            entries: [("", 0); 24],
            len: 0,
        };
        let l = u32::from(c.left.node_id);
        let r = u32::from(c.right.node_id);
        match c.profile {
            ProfileKind::Phonotaxis => {
                p.push("setpoint_id", u32::from(c.setpoint_id));
                p.push(
                    "encoder_base_id + left.node_id",
                    u32::from(c.encoder_base_id) + l,
                );
                p.push(
                    "encoder_base_id + right.node_id",
                    u32::from(c.encoder_base_id) + r,
                );
                p.push(
                    "status_base_id + left.node_id",
                    u32::from(c.status_base_id) + l,
                );
                p.push(
                    "status_base_id + right.node_id",
                    u32::from(c.status_base_id) + r,
                );
            }
            ProfileKind::Odrive => {
                // Every ODrive command of a node lies in node << 5 | 0x00..0x1F;
                // the checks below treat the whole block as taken.
                p.push("left.node_id (ODrive block)", l << 5);
                p.push("right.node_id (ODrive block)", r << 5);
            }
            ProfileKind::Cia402 => {
                p.push("NMT (0x000)", u32::from(nmt::NMT_ID));
                p.push("SYNC (0x080)", u32::from(nmt::SYNC_ID));
                for (side, n) in [("left", c.left.node_id), ("right", c.right.node_id)] {
                    let names: [&'static str; 7] = if side == "left" {
                        [
                            "left.node_id (EMCY)",
                            "left.node_id (TPDO1)",
                            "left.node_id (TPDO2)",
                            "left.node_id (RPDO1)",
                            "left.node_id (SDO answer)",
                            "left.node_id (SDO request)",
                            "left.node_id (heartbeat)",
                        ]
                    } else {
                        [
                            "right.node_id (EMCY)",
                            "right.node_id (TPDO1)",
                            "right.node_id (TPDO2)",
                            "right.node_id (RPDO1)",
                            "right.node_id (SDO answer)",
                            "right.node_id (SDO request)",
                            "right.node_id (heartbeat)",
                        ]
                    };
                    let ids = [
                        nmt::emcy_id(n),
                        nmt::tpdo_id(1, n),
                        nmt::tpdo_id(2, n),
                        nmt::rpdo_id(1, n),
                        nmt::sdo_tx_id(n),
                        nmt::sdo_rx_id(n),
                        nmt::heartbeat_id(n),
                    ];
                    for (name, id) in names.into_iter().zip(ids) {
                        p.push(name, u32::from(id));
                    }
                }
            }
        }
        const IR_NAMES: [&str; 4] = [
            "ir_base_id (frame 0)",
            "ir_base_id + 1 (frame 1)",
            "ir_base_id + 2 (frame 2)",
            "ir_base_id + 3 (frame 3)",
        ];
        for (k, name) in IR_NAMES
            .iter()
            .enumerate()
            .take(usize::from(c.ir_frames().min(4)))
        {
            p.push(name, u32::from(c.ir_base_id) + k as u32);
        }
        p
    }

    fn push(&mut self, name: &'static str, id: u32) {
        if let Some(e) = self.entries.get_mut(self.len) {
            *e = (name, id);
            self.len += 1;
        }
    }

    pub(crate) fn entries(&self) -> &[(&'static str, u32)] {
        &self.entries[..self.len]
    }
}

fn is_odrive_block(name: &str) -> bool {
    name.ends_with("(ODrive block)")
}

/// Whether two plan entries overlap: equal ids, or an id inside an ODrive
/// node's 32-identifier block.
fn overlaps(a: (&str, u32), b: (&str, u32)) -> bool {
    let block = |x: u32| x >> 5;
    match (is_odrive_block(a.0), is_odrive_block(b.0)) {
        (false, false) => a.1 == b.1,
        _ => block(a.1) == block(b.1),
    }
}

impl Validate for CanConfig {
    fn validate(&self, v: &mut Validator) {
        v.check(!self.interface.is_empty(), "interface", "must not be empty");
        v.check(
            self.interface.len() < 16,
            "interface",
            "must be shorter than 16 bytes (IFNAMSIZ)",
        );
        v.int_range("bitrate_bps", self.bitrate_bps.into(), 10_000, 1_000_000);
        v.int_range(
            "ir_sensor_count",
            self.ir_sensor_count.into(),
            1,
            MAX_IR_SENSORS.into(),
        );
        v.int_range(
            "encoder_counts_per_rev",
            self.encoder_counts_per_rev.into(),
            1,
            1 << 24,
        );
        v.range("setpoint_timeout_s", self.setpoint_timeout_s, 0.005, 1.0);
        v.range("encoder_rate_hz", self.encoder_rate_hz, 1.0, 1000.0);
        v.range("status_rate_hz", self.status_rate_hz, 0.5, 100.0);
        v.range("ir_rate_hz", self.ir_rate_hz, 1.0, 1000.0);
        for side in super::WheelSide::BOTH {
            let w = self.wheel(side);
            v.section(side.name(), |v| {
                v.range("gear_ratio", w.gear_ratio, 0.01, 1000.0);
                match self.profile {
                    ProfileKind::Odrive => {
                        v.int_range("node_id", w.node_id.into(), 0, ODRIVE_MAX_NODE_ID.into());
                    }
                    ProfileKind::Cia402 => {
                        v.int_range("node_id", w.node_id.into(), 1, nmt::MAX_NODE_ID.into());
                    }
                    ProfileKind::Phonotaxis => {}
                }
            });
        }
        v.check(
            self.left.node_id != self.right.node_id,
            "right.node_id",
            "must differ from left.node_id",
        );
        if self.profile == ProfileKind::Cia402 {
            v.section("cia402", |v| self.cia402.validate(v));
            if self.setpoint_timeout_s * 1000.0 > f64::from(u16::MAX) {
                v.error(
                    "setpoint_timeout_s",
                    "must fit the drive's 16-bit ms deadline",
                );
            }
        }
        let plan = IdPlan::new(self);
        let entries = plan.entries();
        for (i, &(name, id)) in entries.iter().enumerate() {
            if id > 0x7FF {
                v.error(
                    key_of(name),
                    format!("identifier {name} = {id:#X} does not fit in 11 bits"),
                );
            }
            for &(other, other_id) in &entries[..i] {
                if overlaps((name, id), (other, other_id)) {
                    v.error(
                        key_of(name),
                        format!(
                            "identifier {name} = {id:#05X} collides with {other} = {other_id:#05X}"
                        ),
                    );
                }
            }
        }
    }
}

/// The config key to blame for a plan entry.
fn key_of(name: &str) -> &str {
    name.split(' ').next().unwrap_or(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(c: &CanConfig) -> Vec<String> {
        let mut v = Validator::default();
        c.validate(&mut v);
        v.into_errors().iter().map(ToString::to_string).collect()
    }

    #[test]
    fn default_is_valid_in_both_profiles() {
        let c = CanConfig::default();
        assert!(errors(&c).is_empty(), "{:?}", errors(&c));
        let o = CanConfig {
            profile: ProfileKind::Odrive,
            ..CanConfig::default()
        };
        assert!(errors(&o).is_empty(), "{:?}", errors(&o));
    }

    #[test]
    fn colliding_ids_are_named() {
        let c = CanConfig {
            ir_base_id: 0x111,
            ..CanConfig::default()
        };
        let e = errors(&c);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].starts_with("ir_base_id:"), "{e:?}");
        assert!(e[0].contains("encoder_base_id + left.node_id"), "{e:?}");
    }

    #[test]
    fn id_past_11_bits_is_rejected() {
        let c = CanConfig {
            status_base_id: 0x7FF,
            ..CanConfig::default()
        };
        let e = errors(&c);
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(e.iter().all(|m| m.starts_with("status_base_id:")), "{e:?}");
    }

    #[test]
    fn odrive_node_block_must_not_hold_ir_frames() {
        let c = CanConfig {
            profile: ProfileKind::Odrive,
            ir_base_id: (2 << 5) | 0x1F,
            ..CanConfig::default()
        };
        let e = errors(&c);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].contains("right.node_id (ODrive block)"), "{e:?}");
        let c = CanConfig {
            profile: ProfileKind::Odrive,
            left: LeftWheelCanConfig {
                node_id: 63,
                ..Default::default()
            },
            ..CanConfig::default()
        };
        assert!(errors(&c).iter().any(|m| m.starts_with("left.node_id:")));
    }

    #[test]
    fn same_node_twice_and_bad_ranges() {
        let c = CanConfig {
            right: RightWheelCanConfig {
                node_id: 1,
                invert: true,
                gear_ratio: f64::NAN,
            },
            ir_sensor_count: 0,
            interface: String::new(),
            ..CanConfig::default()
        };
        let keys: Vec<String> = errors(&c)
            .iter()
            .map(|m| m.split(':').next().unwrap_or_default().to_owned())
            .collect();
        for k in [
            "interface",
            "ir_sensor_count",
            "right.gear_ratio",
            "right.node_id",
            "encoder_base_id",
        ] {
            assert!(keys.iter().any(|x| x == k), "{k} missing in {keys:?}");
        }
    }

    #[test]
    fn a_wheel_table_without_node_id_keeps_its_sides_default() {
        let c: CanConfig =
            toml::from_str("[right]\ninvert = true\n[left]\ngear_ratio = 2.0\n").unwrap();
        assert_eq!((c.left.node_id, c.right.node_id), (1, 2));
        assert!(c.right.invert && !c.left.invert);
        assert!(errors(&c).is_empty());
    }

    #[test]
    fn cia402_node_ids_and_settings_are_checked_with_their_keys() {
        let ok = CanConfig {
            profile: ProfileKind::Cia402,
            ..CanConfig::default()
        };
        assert!(errors(&ok).is_empty(), "{:?}", errors(&ok));
        let mut c = ok.clone();
        c.left.node_id = 0;
        c.right.node_id = 128;
        c.cia402.mode = 4;
        let e = errors(&c);
        for k in ["left.node_id:", "right.node_id:", "cia402.mode:"] {
            assert!(e.iter().any(|m| m.starts_with(k)), "{k} missing in {e:?}");
        }
        // An infrared frame on a TPDO identifier is a collision.
        let mut c = ok.clone();
        c.ir_base_id = 0x181;
        let e = errors(&c);
        assert!(
            e.iter().any(|m| m.contains("left.node_id (TPDO1)")),
            "{e:?}"
        );
        let c: CanConfig =
            toml::from_str("profile = \"cia402\"\n[left]\nnode_id = 5\n[cia402]\nmode = 3\n")
                .unwrap();
        assert_eq!(
            (c.profile, c.left.node_id, c.cia402.mode),
            (ProfileKind::Cia402, 5, 3)
        );
        assert!(toml::from_str::<CanConfig>("[cia402]\nbogus = 1\n").is_err());
    }

    #[test]
    fn ir_frame_count_rounds_up() {
        for (n, frames) in [(1, 1), (4, 1), (5, 2), (8, 2), (16, 4)] {
            let c = CanConfig {
                ir_sensor_count: n,
                ..CanConfig::default()
            };
            assert_eq!(c.ir_frames(), frames);
        }
    }
}
