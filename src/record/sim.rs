//! `simulate --scenario … --record FILE.mcap`: the lockstep simulator's
//! run as a recording, with the ground truth beside what the robot saw.
//!
//! The lockstep loop builds the robot's sensor snapshot from its
//! measurements (`sim::onboard`), not from CAN frames, so a simulator
//! recording carries those measurements per tick (`/sim/measurements`)
//! and the onboard computer's parameters (`/sim/onboard`: the calibrated
//! localizer, the encoder resolution) instead of `/can/rx` and
//! `/replay/tick`; `replay` then drives the same `sim::Onboard` (the
//! daemon's `ControlCore` behind it) in file order. Ground truth:
//! `/sim/truth` (pose, true bearing and distance, every tick) and the room,
//! the obstacles and the speaker once at the start (`/sim/world`), also
//! drawn into `/scene`.
//!
//! Single-threaded and synchronous (the simulator is not real-time): the
//! first write error is kept, later writes are skipped, and
//! [`SimRecording::finish`] returns it.

use super::channels::{self, topic};
use super::mcap::McapWriter;
use super::{RecordError, audio_codec};
use crate::clock::Time;
use crate::config::Config;
use crate::daemon::logic::control::ControlStatus;
use crate::daemon::logic::sensors::Stamped;
use crate::localize::LocalizerConfig;
use crate::protocol::can::WireIrReading;
use crate::sim::onboard::Measurements;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Topic of the per-tick measurements.
pub(crate) const MEASUREMENTS: &str = "/sim/measurements";
/// Topic of the onboard computer's parameters.
pub(crate) const ONBOARD: &str = "/sim/onboard";
/// Topic of the static world.
pub(crate) const WORLD: &str = "/sim/world";

/// The extra channels of a simulator recording.
pub(crate) const SIM_CHANNELS: &[(&str, &str, &str)] = &[
    (MEASUREMENTS, "phonotaxis.SimMeasurements", "json"),
    (ONBOARD, "phonotaxis.SimOnboard", "json"),
    (WORLD, "phonotaxis.SimWorld", "json"),
];

/// The onboard computer's parameters (what `Onboard::new` takes).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct OnboardParams {
    /// The calibrated localizer.
    pub localizer: LocalizerConfig,
    /// Audio rate, Hz.
    pub rate_hz: u32,
    /// Encoder counts per wheel revolution.
    pub counts_per_wheel_rev: f64,
}

/// The world's ground truth at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Truth {
    /// Pose x, m.
    pub x_m: f64,
    /// Pose y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
    /// True bearing of the speaker, rad (left positive).
    pub bearing_rad: f64,
    /// True distance to the speaker, m.
    pub distance_m: f64,
}

/// A simulator run being written.
#[derive(Debug)]
pub(crate) struct SimRecording {
    w: McapWriter<std::io::BufWriter<std::fs::File>>,
    ids: Vec<(String, u16)>,
    path: PathBuf,
    error: Option<std::io::Error>,
    buf: Vec<u8>,
    encoder: audio_codec::Encoder,
    ticks: u64,
    last_estimate_t: Option<Time>,
    obstacles: Vec<(f64, f64)>,
    /// Edge of the robot's map cells, m (`[map] cell_m`; 0: map off).
    map_cell_m: f64,
}

/// Ticks between two `/scene` updates of the robot's map (0.5 s at 200 Hz).
pub(crate) const MAP_SCENE_TICKS: u64 = 100;

fn io(path: &Path, e: &std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.display().to_string(),
        error: e.to_string(),
    }
}

fn ir_json(r: &Option<Stamped<WireIrReading>>) -> Value {
    match r {
        None => Value::Null,
        Some(s) => {
            let (kind, mm) = match s.value {
                WireIrReading::Distance { mm } => ("distance", Some(mm)),
                WireIrReading::TooClose => ("too_close", None),
                WireIrReading::NoTarget => ("no_target", None),
                WireIrReading::Fault => ("fault", None),
            };
            json!({"kind": kind, "mm": mm, "t_ns": s.t.as_nanos()})
        }
    }
}

/// Parses what [`ir_json`] wrote.
pub(crate) fn parse_ir(v: &Value) -> Result<Option<Stamped<WireIrReading>>, String> {
    if v.is_null() {
        return Ok(None);
    }
    let t = Time::from_nanos(v["t_ns"].as_u64().ok_or("t_ns")?);
    let value = match v["kind"].as_str().ok_or("kind")? {
        "distance" => WireIrReading::Distance {
            mm: v["mm"]
                .as_u64()
                .and_then(|m| u16::try_from(m).ok())
                .ok_or("mm")?,
        },
        "too_close" => WireIrReading::TooClose,
        "no_target" => WireIrReading::NoTarget,
        "fault" => WireIrReading::Fault,
        k => return Err(format!("unknown infrared kind {k:?}")),
    };
    Ok(Some(Stamped { value, t }))
}

impl SimRecording {
    /// Creates `path` and writes the configuration, the onboard parameters
    /// and the world (`rooms`: polygons, `(x, y)` vertices in m).
    pub(crate) fn create(
        path: &Path,
        cfg: &Config,
        onboard: &OnboardParams,
        world: &Value,
        obstacle_points: Vec<(f64, f64)>,
    ) -> Result<Self, RecordError> {
        let f = std::fs::File::create(path).map_err(|e| io(path, &e))?;
        let sink = std::io::BufWriter::with_capacity(256 * 1024, f);
        let lib = concat!("phonotaxis ", env!("CARGO_PKG_VERSION"), " simulate");
        let mut w = McapWriter::new(sink, lib).map_err(|e| io(path, &e))?;
        let mut ids = Vec::new();
        let base = channels::declare(&mut w).map_err(|e| io(path, &e))?;
        for (c, id) in channels::CHANNELS.iter().zip(base) {
            ids.push((c.0.to_owned(), id));
        }
        for &(t, schema, enc) in SIM_CHANNELS {
            let sid = w
                .add_schema(super::mcap::Schema {
                    name: schema.to_owned(),
                    encoding: "jsonschema".to_owned(),
                    data: format!(r#"{{"title":"{schema}","type":"object"}}"#).into_bytes(),
                })
                .map_err(|e| io(path, &e))?;
            let id = w
                .add_channel(super::mcap::Channel {
                    topic: t.to_owned(),
                    message_encoding: enc.to_owned(),
                    schema_id: sid,
                })
                .map_err(|e| io(path, &e))?;
            ids.push((t.to_owned(), id));
        }
        let mut r = SimRecording {
            w,
            ids,
            path: path.to_path_buf(),
            error: None,
            buf: Vec::new(),
            encoder: audio_codec::Encoder::default(),
            ticks: 0,
            last_estimate_t: None,
            obstacles: obstacle_points,
            map_cell_m: if cfg.map.enabled { cfg.map.cell_m } else { 0.0 },
        };
        let c = serde_json::to_vec(cfg).map_err(|e| RecordError::Message {
            topic: topic::CONFIG,
            error: e.to_string(),
        })?;
        r.put(topic::CONFIG, Time::ZERO, &c);
        let o = serde_json::to_value(onboard).unwrap_or(Value::Null);
        r.json(ONBOARD, Time::ZERO, &o);
        let mut wj = world.clone();
        wj["timestamp"] = channels::stamp(Time::ZERO);
        r.json(WORLD, Time::ZERO, &wj);
        Ok(r)
    }

    fn put(&mut self, t: &str, at: Time, data: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let Some(&(_, id)) = self.ids.iter().find(|(n, _)| n == t) else {
            return;
        };
        if let Err(e) = self.w.message(id, at.as_nanos(), data) {
            self.error = Some(e);
        }
    }

    /// Serializes `v` into the reused buffer and writes it on `t`.
    fn json(&mut self, t: &str, at: Time, v: &impl serde::Serialize) {
        let mut b = std::mem::take(&mut self.buf);
        b.clear();
        match serde_json::to_writer(&mut b, v) {
            Ok(()) => self.put(t, at, &b),
            Err(e) => self.error = Some(std::io::Error::other(e)),
        }
        self.buf = b;
    }

    /// One captured S16 period (before the localizer hears it).
    pub(crate) fn audio_i16(&mut self, s: &[i16], t_first: Time) {
        let mut b = std::mem::take(&mut self.buf);
        b.clear();
        self.encoder.encode_i16(s, &mut b);
        self.put(topic::AUDIO, t_first, &b);
        self.buf = b;
    }

    /// One captured S32 period.
    pub(crate) fn audio_i32(&mut self, s: &[i32], t_first: Time) {
        let mut b = std::mem::take(&mut self.buf);
        b.clear();
        self.encoder.encode_i32(s, &mut b);
        self.put(topic::AUDIO, t_first, &b);
        self.buf = b;
    }

    /// One control tick: its measurements, its outputs, the truth.
    /// `map_cells` gives the robot's occupied map cells in the room frame
    /// (empty with the map off); it is called every [`MAP_SCENE_TICKS`].
    pub(crate) fn tick(
        &mut self,
        now: Time,
        m: &Measurements,
        st: &ControlStatus,
        truth: &Truth,
        map_cells: impl FnOnce() -> Vec<(f64, f64)>,
    ) {
        let ir: Vec<Value> = m.ir.iter().map(ir_json).collect();
        let meas = json!({
            "timestamp": channels::stamp(now),
            "ir": ir,
            "encoder_counts": m.encoder_counts,
            "desired_bits": [st.desired_radps[0].to_bits(), st.desired_radps[1].to_bits()],
            "mode": st.mode_sent.name(),
        });
        self.json(MEASUREMENTS, now, &meas);
        let rec = super::tap::TickRecord {
            now,
            command: None,
            tx_failed: false,
            extra_faults: crate::daemon::logic::state::Faults::NONE,
            port_replaced: false,
            config_changed: false,
            sensors: crate::daemon::logic::sensors::SensorSnapshot::default(),
            estimate_t: st.estimate.map(|e| e.t),
            status: *st,
            pilot: crate::pilot::PilotStatus::default(),
            frames: crate::protocol::can::FrameBatch::default(),
        };
        self.json(topic::CONTROL, now, &channels::control(&rec));
        self.json(topic::SAFETY, now, &channels::safety(&rec));
        if let Some(e) = st.estimate.filter(|e| Some(e.t) != self.last_estimate_t) {
            self.last_estimate_t = Some(e.t);
            self.json(topic::ESTIMATE, e.t, &channels::estimate(&e));
        }
        let truth_v = json!({
            "timestamp": channels::stamp(now),
            "x_m": truth.x_m, "y_m": truth.y_m, "heading_rad": truth.heading_rad,
            "true_bearing_rad": truth.bearing_rad, "true_distance_m": truth.distance_m,
        });
        self.json(topic::TRUTH, now, &truth_v);
        if self.ticks % 10 == 0 {
            // The simulator's frame is the world: `odom` is the room here.
            let tf = channels::frame_transform(now, truth.x_m, truth.y_m, truth.heading_rad);
            self.json(topic::TF, now, &tf);
            let ray = st.sound.valid.then_some(st.sound.bearing_rad);
            let obstacles = std::mem::take(&mut self.obstacles);
            self.json(topic::SCENE, now, &channels::scene(now, ray, &obstacles));
            self.obstacles = obstacles;
        }
        if self.map_cell_m > 0.0 && self.ticks % MAP_SCENE_TICKS == 0 {
            let cells = map_cells();
            let v = channels::map_scene(now, &cells, self.map_cell_m);
            self.json(topic::SCENE, now, &v);
        }
        self.ticks += 1;
    }

    /// Finishes the file; the first error of the run, if any.
    pub(crate) fn finish(self) -> Result<(), RecordError> {
        if let Some(e) = &self.error {
            return Err(io(&self.path, e));
        }
        let path = self.path.clone();
        self.w.finish().map(|_| ()).map_err(|e| io(&path, &e))
    }
}

/// The room, the obstacles and the speaker as JSON, and the obstacles'
/// vertices for `/scene`.
pub(crate) fn world_json(w: &crate::sim::world::World) -> (Value, Vec<(f64, f64)>) {
    let poly = |p: &crate::sim::geometry::Polygon| -> Vec<[f64; 2]> {
        p.vertices().iter().map(|v| [v.x, v.y]).collect()
    };
    let mut points = Vec::new();
    let obstacles: Vec<Value> = w
        .obstacles()
        .iter()
        .map(|o| {
            points.extend(o.polygon.vertices().iter().map(|v| (v.x, v.y)));
            json!({"kind": format!("{:?}", o.kind), "polygon_m": poly(&o.polygon)})
        })
        .collect();
    let sp = w.speaker();
    let v = json!({
        "room_m": poly(w.room()),
        "obstacles": obstacles,
        "speaker": {"position_m": [sp.position.x, sp.position.y], "level_db": sp.level_db,
            "body_radius_m": sp.body_radius_m},
    });
    (v, points)
}
