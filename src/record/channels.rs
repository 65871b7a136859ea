//! The channels of a recording: topics, schemas and the JSON of each
//! message (written on the recorder thread, never on a real-time one).
//!
//! Foxglove's well-known schemas are used where one fits:
//! `foxglove.FrameTransform` (`/tf`: odometry pose, frame `odom` →
//! `base_link`) and `foxglove.SceneUpdate` (`/scene`: the robot's body, the
//! sound ray and the remembered obstacle points). The rest are
//! `phonotaxis.*` JSON schemas. Audio (`/audio`) is binary, in the
//! `phonotaxis.audio.rice.v2` encoding of [`super::audio_codec`]. Times
//! are the daemon's clock in ns. `/replay/tick` carries what `replay` needs
//! to line each tick up with the CAN and audio streams.
//!
//! The messages written on every tick, frame or estimate (`/can/*`,
//! `/replay/tick`, `/control`, `/safety`, `/localizer/estimate`, `/ir`,
//! and `/tf` and `/scene` in [`super::foxglove`]) are typed structs
//! serialized straight into the writer's buffer, with no
//! `serde_json::Value` tree in between: their fields are declared in
//! alphabetical order, the order a `Value` map writes, so the bytes are
//! the same as those of the `json!` form (unit tests compare the two). The
//! rare ones (`/can/link`, `/audio/gap`, the configuration) are built as
//! `Value`s.

pub(crate) use super::foxglove::{Stamp, frame_transform, map_scene, scene};
use super::mcap::{Channel, McapWriter, Schema};
use super::tap::TickRecord;
use crate::clock::Time;
use crate::daemon::logic::sensors::{SensorSnapshot, Stamped};
use crate::daemon::logic::state::OperatorCommand;
use crate::protocol::can::{BusState, Frame, WireIrReading};
use serde::Serialize;
use serde_json::{Value, json};
use std::io::Write;

/// Topic names.
pub mod topic {
    /// The configuration in force (at start and after every change).
    pub const CONFIG: &str = "/config";
    /// CAN frames received.
    pub(crate) const CAN_RX: &str = "/can/rx";
    /// CAN frames sent.
    pub(crate) const CAN_TX: &str = "/can/tx";
    /// CAN link up/down events.
    pub(crate) const CAN_LINK: &str = "/can/link";
    /// Stereo audio periods (lossless).
    pub(crate) const AUDIO: &str = "/audio";
    /// Audio stream gaps.
    pub(crate) const AUDIO_GAP: &str = "/audio/gap";
    /// Localizer estimates.
    pub(crate) const ESTIMATE: &str = "/localizer/estimate";
    /// Infrared ranges.
    pub(crate) const IR: &str = "/ir";
    /// Odometry pose.
    pub(crate) const TF: &str = "/tf";
    /// 3D scene: robot, sound ray, remembered obstacles.
    pub(crate) const SCENE: &str = "/scene";
    /// Reference model, setpoints and measured speeds.
    pub(crate) const CONTROL: &str = "/control";
    /// Safety state, faults, governor.
    pub(crate) const SAFETY: &str = "/safety";
    /// Tick inputs for replay.
    pub const TICK: &str = "/replay/tick";
    /// Simulator ground truth.
    pub(crate) const TRUTH: &str = "/sim/truth";
}

/// The audio message encoding.
pub(crate) const AUDIO_ENCODING: &str = "phonotaxis.audio.rice.v2";

const FRAME_TRANSFORM_SCHEMA: &str = r#"{"title":"foxglove.FrameTransform","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#;
const SCENE_UPDATE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array","items":{"type":"object"}},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

/// Every channel: topic, schema name, message encoding.
pub const CHANNELS: &[(&str, &str, &str)] = &[
    (topic::CONFIG, "phonotaxis.Config", "json"),
    (topic::CAN_RX, "phonotaxis.CanFrame", "json"),
    (topic::CAN_TX, "phonotaxis.CanFrame", "json"),
    (topic::CAN_LINK, "phonotaxis.CanLink", "json"),
    (topic::AUDIO, "", AUDIO_ENCODING),
    (topic::AUDIO_GAP, "phonotaxis.AudioGap", "json"),
    (topic::ESTIMATE, "phonotaxis.Estimate", "json"),
    (topic::IR, "phonotaxis.IrRanges", "json"),
    (topic::TF, "foxglove.FrameTransform", "json"),
    (topic::SCENE, "foxglove.SceneUpdate", "json"),
    (topic::CONTROL, "phonotaxis.Control", "json"),
    (topic::SAFETY, "phonotaxis.Safety", "json"),
    (topic::TICK, "phonotaxis.TickInput", "json"),
    (topic::TRUTH, "phonotaxis.GroundTruth", "json"),
];

/// The JSON schema of `name`.
pub(crate) fn schema_text(name: &str) -> String {
    match name {
        "foxglove.FrameTransform" => FRAME_TRANSFORM_SCHEMA.to_owned(),
        "foxglove.SceneUpdate" => SCENE_UPDATE_SCHEMA.to_owned(),
        n => format!(r#"{{"title":"{n}","type":"object"}}"#),
    }
}

/// Writes every schema and channel; returns the channel ids in
/// [`CHANNELS`] order.
pub(crate) fn declare<W: Write>(w: &mut McapWriter<W>) -> std::io::Result<Vec<u16>> {
    let mut schema_ids: Vec<(&str, u16)> = Vec::new();
    let mut ids = Vec::with_capacity(CHANNELS.len());
    for &(topic, schema, encoding) in CHANNELS {
        let schema_id = if schema.is_empty() {
            0
        } else if let Some(&(_, id)) = schema_ids.iter().find(|(n, _)| *n == schema) {
            id
        } else {
            let id = w.add_schema(Schema {
                name: schema.to_owned(),
                encoding: "jsonschema".to_owned(),
                data: schema_text(schema).into_bytes(),
            })?;
            schema_ids.push((schema, id));
            id
        };
        ids.push(w.add_channel(Channel {
            topic: topic.to_owned(),
            message_encoding: encoding.to_owned(),
            schema_id,
        })?);
    }
    Ok(ids)
}

/// Foxglove's `Time`.
pub(crate) fn stamp(t: Time) -> Value {
    json!(Stamp::of(t))
}

/// A CAN frame (`/can/rx`, `/can/tx`).
#[derive(Debug, Serialize)]
pub(crate) struct CanFrameMsg<'a> {
    data: &'a [u8],
    id: u32,
    len: u8,
    timestamp: Stamp,
}

/// A CAN frame.
pub(crate) fn can_frame(f: &Frame, t: Time) -> CanFrameMsg<'_> {
    let len = usize::from(f.len.min(8));
    CanFrameMsg {
        data: &f.data[..len],
        id: f.id,
        len: f.len,
        timestamp: Stamp::of(t),
    }
}

/// The recorded name of a bus state.
pub(crate) fn bus_name(b: BusState) -> &'static str {
    match b {
        BusState::ErrorActive => "error_active",
        BusState::ErrorWarning => "error_warning",
        BusState::ErrorPassive => "error_passive",
        BusState::BusOff => "bus_off",
    }
}

fn command_name(c: Option<OperatorCommand>) -> Option<&'static str> {
    c.map(|c| match c {
        OperatorCommand::Start => "start",
        OperatorCommand::Stop => "stop",
        OperatorCommand::EStop => "estop",
    })
}

/// Parses what [`command_name`] wrote.
pub(crate) fn parse_command(s: Option<&str>) -> Result<Option<OperatorCommand>, String> {
    match s {
        None => Ok(None),
        Some("start") => Ok(Some(OperatorCommand::Start)),
        Some("stop") => Ok(Some(OperatorCommand::Stop)),
        Some("estop") => Ok(Some(OperatorCommand::EStop)),
        Some(o) => Err(format!("unknown command {o:?}")),
    }
}

/// The part of a snapshot that replay lines the CAN stream up with.
#[derive(Debug, Serialize)]
pub(crate) struct SensorKey {
    bus: &'static str,
    frames_ignored: u64,
    frames_rejected: u64,
    frames_repeated: u64,
    frames_used: u64,
    link_down: bool,
}

/// The part of a snapshot that replay lines the CAN stream up with.
pub(crate) fn sensor_key(s: &SensorSnapshot) -> SensorKey {
    SensorKey {
        bus: bus_name(s.bus),
        frames_ignored: s.frames_ignored,
        frames_rejected: s.frames_rejected,
        frames_repeated: s.frames_repeated,
        frames_used: s.frames_used,
        link_down: s.link_down,
    }
}

/// The `/replay/tick` message.
#[derive(Debug, Serialize)]
pub(crate) struct TickInputMsg {
    command: Option<&'static str>,
    config_changed: bool,
    desired_bits: [u64; 2],
    estimate_t_ns: Option<u64>,
    extra_faults: u32,
    mode: &'static str,
    now_ns: u64,
    port_replaced: bool,
    sensors: SensorKey,
    tick: u64,
    timestamp: Stamp,
    tx_failed: bool,
}

/// The `/replay/tick` message.
pub(crate) fn tick_input(r: &TickRecord) -> TickInputMsg {
    let st = &r.status;
    TickInputMsg {
        command: command_name(r.command),
        config_changed: r.config_changed,
        desired_bits: [st.desired_radps[0].to_bits(), st.desired_radps[1].to_bits()],
        estimate_t_ns: r.estimate_t.map(Time::as_nanos),
        extra_faults: r.extra_faults.bits(),
        mode: st.mode_sent.name(),
        now_ns: r.now.as_nanos(),
        port_replaced: r.port_replaced,
        sensors: sensor_key(&r.sensors),
        tick: st.tick,
        timestamp: Stamp::of(r.now),
        tx_failed: r.tx_failed,
    }
}

/// The `/control` message.
#[derive(Debug, Serialize)]
pub(crate) struct ControlMsg {
    desired_left_radps: f64,
    desired_right_radps: f64,
    limited: bool,
    measured_left_radps: Option<f64>,
    measured_right_radps: Option<f64>,
    mode: &'static str,
    sound_age_s: f64,
    sound_bearing_rad: f64,
    sound_distance_m: Option<f64>,
    sound_valid: bool,
    sound_weights: [f64; 2],
    source_bearing_rad: Option<f64>,
    source_range_m: Option<f64>,
    source_range_sigma_m: Option<f64>,
    source_x_m: Option<f64>,
    source_y_m: Option<f64>,
    state: &'static str,
    timestamp: Stamp,
    v_mps: f64,
    yaw_rate_radps: f64,
}

/// The `/control` message: the reference model, setpoints and speeds
/// (the series of the paper's Figs. 8–10 that the daemon knows), and the
/// bearing-only source estimate beside eq. 8's `sound_distance_m` (null
/// while there is none): its position in `odom`, range, range σ and
/// bearing from the pose of the tick.
pub(crate) fn control(r: &TickRecord) -> ControlMsg {
    let st = &r.status;
    let src = st.source;
    ControlMsg {
        desired_left_radps: st.desired_radps[0],
        desired_right_radps: st.desired_radps[1],
        limited: st.limited,
        measured_left_radps: st.measured_radps[0],
        measured_right_radps: st.measured_radps[1],
        mode: st.mode_sent.name(),
        sound_age_s: st.sound.age_s,
        sound_bearing_rad: st.sound.bearing_rad,
        sound_distance_m: st.sound.distance_m,
        sound_valid: st.sound.valid,
        sound_weights: st.sound_weights,
        source_bearing_rad: src.map(|v| v.bearing_rad),
        source_range_m: src.map(|v| v.range_m),
        source_range_sigma_m: src.map(|v| v.range_sigma_m),
        source_x_m: src.map(|v| v.x_m),
        source_y_m: src.map(|v| v.y_m),
        state: st.state.name(),
        timestamp: Stamp::of(st.t),
        v_mps: st.v_mps,
        yaw_rate_radps: st.yaw_rate_radps,
    }
}

/// The `/safety` message.
#[derive(Debug, Serialize)]
pub(crate) struct SafetyMsg {
    active: Vec<&'static str>,
    bus: &'static str,
    controller_fault: Option<String>,
    governor_enabled: bool,
    governor_interventions: u64,
    governor_limiting: bool,
    governor_v_max_mps: Option<f64>,
    latched: Vec<&'static str>,
    state: &'static str,
    timestamp: Stamp,
}

/// The `/safety` message.
pub(crate) fn safety(r: &TickRecord) -> SafetyMsg {
    let st = &r.status;
    SafetyMsg {
        active: st.active.names().collect(),
        bus: bus_name(st.bus),
        controller_fault: st.controller_fault.map(|f| format!("{f:?}")),
        governor_enabled: st.safety.enabled,
        governor_interventions: st.safety.interventions,
        governor_limiting: st.safety.limited,
        governor_v_max_mps: st.safety.v_max_mps,
        latched: st.latched.names().collect(),
        state: st.state.name(),
        timestamp: Stamp::of(st.t),
    }
}

/// One sensor of the `/ir` message: its range, m (null: no target or no
/// reading), the raw reading kind, and its time (absent with no reading).
#[derive(Debug, Serialize)]
struct IrItem {
    kind: &'static str,
    range_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    t_ns: Option<u64>,
}

impl IrItem {
    fn of(s: &Option<Stamped<WireIrReading>>) -> IrItem {
        let Some(s) = s else {
            return IrItem {
                kind: "none",
                range_m: None,
                t_ns: None,
            };
        };
        IrItem {
            kind: match s.value {
                WireIrReading::Distance { .. } => "distance",
                WireIrReading::TooClose => "too_close",
                WireIrReading::NoTarget => "no_target",
                WireIrReading::Fault => "fault",
            },
            range_m: s.value.distance_m(),
            t_ns: Some(s.t.as_nanos()),
        }
    }
}

/// The sensors of an `/ir` message, serialized one [`IrItem`] at a time.
#[derive(Debug)]
struct IrList<'a>(&'a [Option<Stamped<WireIrReading>>]);

impl Serialize for IrList<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(IrItem::of))
    }
}

/// The `/ir` message.
#[derive(Debug, Serialize)]
pub(crate) struct IrMsg<'a> {
    sensors: IrList<'a>,
    timestamp: Stamp,
}

/// The `/ir` message: one range per sensor, m (null: no target or no
/// reading), with the raw reading kind.
pub(crate) fn ir(r: &TickRecord) -> IrMsg<'_> {
    IrMsg {
        sensors: IrList(&r.sensors.ir),
        timestamp: Stamp::of(r.now),
    }
}

/// The `/localizer/estimate` message (`invalid_reason` is the variant's
/// name, as `Debug` writes it).
#[derive(Debug, Serialize)]
pub(crate) struct EstimateMsg {
    bearing_rad: f64,
    coherence: f64,
    confidence: f64,
    direct_fraction: f64,
    distance_m: Option<f64>,
    invalid_reason: Option<&'static str>,
    itd_s: f64,
    level_db: f64,
    timestamp: Stamp,
    valid: bool,
}

/// The `/localizer/estimate` message.
pub(crate) fn estimate(e: &crate::localize::Estimate) -> EstimateMsg {
    EstimateMsg {
        bearing_rad: e.bearing_rad,
        coherence: e.coherence,
        confidence: e.confidence,
        direct_fraction: e.direct_fraction,
        distance_m: e.distance_m,
        invalid_reason: e.invalid_reason.map(|r| r.variant_name()),
        itd_s: e.itd_s,
        level_db: e.level_db,
        timestamp: Stamp::of(e.t),
        valid: e.valid,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every topic the shipped Foxglove layout shows is one we record, and
    /// every message field it plots is one we write.
    #[test]
    fn the_foxglove_layout_names_recorded_topics_and_fields() {
        let layout: Value =
            serde_json::from_str(include_str!("../../config/foxglove/phonotaxis.json"))
                .expect("layout is JSON");
        let mut paths = Vec::new();
        for panel in layout["configById"].as_object().expect("panels").values() {
            if let Some(p) = panel["topicPath"].as_str() {
                paths.push(p.to_owned());
            }
            for p in panel["paths"].as_array().into_iter().flatten() {
                paths.push(p["value"].as_str().expect("path").to_owned());
            }
        }
        assert!(paths.len() >= 10, "{paths:?}");
        let est = crate::localize::Estimate {
            t: Time::ZERO,
            itd_s: 0.0,
            bearing_rad: 0.0,
            level_db: 0.0,
            distance_m: None,
            confidence: 0.0,
            coherence: 0.0,
            direct_fraction: 1.0,
            valid: false,
            invalid_reason: None,
        };
        let rec = TickRecord {
            now: Time::ZERO,
            command: None,
            tx_failed: false,
            extra_faults: crate::daemon::logic::state::Faults::NONE,
            port_replaced: false,
            config_changed: false,
            sensors: SensorSnapshot::default(),
            estimate_t: None,
            status: crate::daemon::logic::control::ControlStatus::default(),
            pilot: crate::pilot::PilotStatus::default(),
            frames: crate::protocol::can::FrameBatch::default(),
        };
        for p in &paths {
            let (topic, field) = p.split_once('.').unwrap_or((p, ""));
            assert!(
                CHANNELS.iter().any(|c| c.0 == topic),
                "{topic} not recorded"
            );
            if field.is_empty() {
                continue;
            }
            let sample = match topic {
                topic::ESTIMATE => json!(estimate(&est)),
                topic::CONTROL => json!(control(&rec)),
                topic::SAFETY => json!(safety(&rec)),
                _ => continue,
            };
            assert!(sample.get(field).is_some(), "{topic} has no field {field}");
        }
    }

    /// The typed messages write the bytes a `Value` map of the same fields
    /// writes (keys in alphabetical order), on a record whose fields are
    /// not all zero.
    #[test]
    fn typed_messages_write_what_a_value_map_writes() {
        use crate::daemon::logic::state::{Faults, RunState};
        let t = Time::from_nanos(12_345_678_901);
        let mut status = crate::daemon::logic::control::ControlStatus {
            t,
            tick: 77,
            state: RunState::Running,
            desired_radps: [1.25, -0.5],
            measured_radps: [Some(1.0), None],
            v_mps: 0.1,
            yaw_rate_radps: -0.02,
            sound_weights: [1.0, 0.5],
            limited: true,
            ..Default::default()
        };
        status.active = Faults::PANIC;
        status.sound.distance_m = Some(1.5);
        status.sound.valid = true;
        status.safety.v_max_mps = Some(0.2);
        status.safety.interventions = 3;
        status.source = Some(crate::pilot::source_track::SourceView {
            x_m: 2.5,
            y_m: -0.75,
            range_m: 2.0,
            range_sigma_m: 0.25,
            bearing_rad: 0.125,
            ..Default::default()
        });
        let mut sensors = SensorSnapshot {
            frames_used: 9,
            frames_rejected: 2,
            ..Default::default()
        };
        sensors.ir[0] = Some(Stamped {
            value: WireIrReading::Distance { mm: 250 },
            t: Time::from_nanos(7),
        });
        sensors.ir[2] = Some(Stamped {
            value: WireIrReading::TooClose,
            t: Time::from_nanos(8),
        });
        let mut frames = crate::protocol::can::FrameBatch::default();
        let f = Frame::standard(0x123, &[1, 2, 3]).expect("a frame");
        frames.push(f);
        let rec = TickRecord {
            now: t,
            command: Some(OperatorCommand::Start),
            tx_failed: true,
            extra_faults: Faults::PANIC,
            port_replaced: false,
            config_changed: true,
            sensors,
            estimate_t: Some(Time::from_nanos(5)),
            status,
            pilot: crate::pilot::PilotStatus::default(),
            frames,
        };
        fn same(v: &impl Serialize) {
            let direct = serde_json::to_string(v).expect("serializes");
            let via = serde_json::to_string(&json!(v)).expect("serializes");
            assert_eq!(direct, via);
        }
        same(&can_frame(&f, t));
        same(&tick_input(&rec));
        same(&control(&rec));
        let c_text = serde_json::to_string(&control(&rec)).expect("serializes");
        assert!(
            c_text.contains(r#""source_bearing_rad":0.125,"source_range_m":2.0,"source_range_sigma_m":0.25,"source_x_m":2.5,"source_y_m":-0.75,"#),
            "{c_text}"
        );
        same(&safety(&rec));
        same(&ir(&rec));
        let ir_text = serde_json::to_string(&ir(&rec)).expect("serializes");
        assert!(
            ir_text.starts_with(
                r#"{"sensors":[{"kind":"distance","range_m":0.25,"t_ns":7},{"kind":"none","range_m":null},{"kind":"too_close","range_m":null,"t_ns":8},"#
            ),
            "{ir_text}"
        );
        let e = crate::localize::Estimate {
            t,
            itd_s: -1.5e-4,
            bearing_rad: 0.3,
            level_db: -31.25,
            distance_m: Some(1.2),
            confidence: 0.8,
            coherence: 0.6,
            direct_fraction: 1.0,
            valid: false,
            invalid_reason: Some(crate::localize::InvalidReason::NoPeak),
        };
        same(&estimate(&e));
        let e_text = serde_json::to_string(&estimate(&e)).expect("serializes");
        assert!(e_text.contains(r#""invalid_reason":"NoPeak""#), "{e_text}");
        let c = serde_json::to_string(&can_frame(&f, t)).expect("serializes");
        assert_eq!(
            c,
            r#"{"data":[1,2,3],"id":291,"len":3,"timestamp":{"nsec":345678901,"sec":12}}"#
        );
    }
}
