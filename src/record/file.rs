//! The recorder thread's writing side: one open MCAP file, the encoding of
//! each queued event onto its channels, and the file names of a rotated
//! recording.

use super::audio_codec::{Encoder, SampleFormat};
use super::channels::{self, topic};
use super::live::{LiveMsg, LiveTx};
use super::mcap::McapWriter;
use super::recorder::RecorderOptions;
use super::tap::{AudioEvent, AudioFormat, CanEvent, MapSnapshot, TickRecord};
use crate::clock::Time;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The consumer ends of the taps' queues.
pub(super) struct Queues {
    pub(super) can: rtrb::Consumer<CanEvent>,
    pub(super) audio: rtrb::Consumer<AudioEvent>,
    pub(super) samples: rtrb::Consumer<i32>,
    pub(super) tick: rtrb::Consumer<TickRecord>,
    pub(super) map: rtrb::Consumer<MapSnapshot>,
}

/// The `n`-th file of a recording: `run.mcap`, `run.1.mcap`, …
pub(super) fn rotated_path(base: &Path, n: u64) -> PathBuf {
    if n == 0 {
        return base.to_path_buf();
    }
    let stem = base.file_stem().map(|s| s.to_string_lossy().into_owned());
    let name = format!("{}.{n}.mcap", stem.unwrap_or_default());
    base.with_file_name(name)
}

pub(super) struct Open {
    pub(super) w: McapWriter<Box<dyn Write + Send>>,
    ids: Vec<u16>,
    pub(super) base: PathBuf,
    pub(super) index: u64,
    pub(super) config: Option<String>,
    last_estimate_t: Option<Time>,
    ticks: u64,
    pub(super) last_t: Time,
    /// The Foxglove live view, if on: every message goes there too.
    live: Option<LiveTx>,
    /// A real file (false: the live view alone, written nowhere).
    pub(super) is_file: bool,
    /// Where each JSON message is serialized (reused: no allocation per
    /// message once it has grown).
    json_buf: Vec<u8>,
}

/// The live view alone: messages encoded for it, no file.
pub(super) fn live_only(live: LiveTx, at: Time) -> Option<Open> {
    let sink: Box<dyn Write + Send> = Box::new(std::io::sink());
    let mut w = McapWriter::new(sink, "live").ok()?;
    let ids = channels::declare(&mut w).ok()?;
    Some(Open {
        w,
        ids,
        base: PathBuf::new(),
        index: 0,
        config: None,
        last_estimate_t: None,
        ticks: 0,
        last_t: at,
        live: Some(live),
        is_file: false,
        json_buf: Vec::new(),
    })
}

pub(super) fn io_err(path: &Path, e: &std::io::Error) -> String {
    format!("recording to {} stopped: {e}", path.display())
}

pub(super) fn open_file(
    opts: &mut RecorderOptions,
    base: PathBuf,
    index: u64,
    config: Option<String>,
    at: Time,
) -> Result<Open, String> {
    let path = rotated_path(&base, index);
    let sink = (opts.open)(&path).map_err(|e| io_err(&path, &e))?;
    let mut w = McapWriter::new(sink, concat!("phonotaxis ", env!("CARGO_PKG_VERSION")))
        .map_err(|e| io_err(&path, &e))?;
    let ids = channels::declare(&mut w).map_err(|e| io_err(&path, &e))?;
    let mut o = Open {
        w,
        ids,
        base,
        index,
        config,
        last_estimate_t: None,
        ticks: 0,
        last_t: at,
        live: opts.live.clone(),
        is_file: true,
        json_buf: Vec::new(),
    };
    if let Some(c) = o.config.clone() {
        o.put(topic::CONFIG, at, c.as_bytes())
            .map_err(|e| io_err(&path, &e))?;
    }
    Ok(o)
}

impl Open {
    pub(super) fn put(&mut self, topic: &str, t: Time, data: &[u8]) -> std::io::Result<()> {
        let i = channels::CHANNELS
            .iter()
            .position(|c| c.0 == topic)
            .ok_or_else(|| std::io::Error::other("unknown topic"))?;
        self.last_t = self.last_t.max(t);
        if let Some(l) = self.live.as_ref().filter(|l| l.receiver_count() > 0) {
            let _ = l.send(std::sync::Arc::new(LiveMsg {
                channel: i,
                t_ns: t.as_nanos(),
                data: data.to_vec(),
            }));
        }
        let id = self.ids.get(i).copied().unwrap_or_default();
        self.w.message(id, t.as_nanos(), data)
    }

    fn json(&mut self, topic: &str, t: Time, v: &impl serde::Serialize) -> std::io::Result<()> {
        let mut b = std::mem::take(&mut self.json_buf);
        b.clear();
        let r = serde_json::to_writer(&mut b, v)
            .map_err(std::io::Error::other)
            .and_then(|()| self.put(topic, t, &b));
        self.json_buf = b;
        r
    }

    fn tick(&mut self, r: &TickRecord) -> std::io::Result<()> {
        self.json(topic::TICK, r.now, &channels::tick_input(r))?;
        for f in r.frames.as_slice() {
            self.json(topic::CAN_TX, r.now, &channels::can_frame(f, r.now))?;
        }
        self.json(topic::CONTROL, r.now, &channels::control(r))?;
        self.json(topic::SAFETY, r.now, &channels::safety(r))?;
        if let Some(e) = r
            .status
            .estimate
            .filter(|e| Some(e.t) != self.last_estimate_t)
        {
            self.last_estimate_t = Some(e.t);
            self.json(topic::ESTIMATE, e.t, &channels::estimate(&e))?;
        }
        // The slower views at a tenth of the tick rate.
        if self.ticks % 10 == 0 {
            self.json(topic::IR, r.now, &channels::ir(r))?;
            let p = r.pilot.odom;
            let tf = channels::frame_transform(r.now, p.x_m, p.y_m, p.heading_rad);
            self.json(topic::TF, r.now, &tf)?;
            let ray = r.status.sound.valid.then_some(r.status.sound.bearing_rad);
            self.json(topic::SCENE, r.now, &channels::scene(r.now, ray, &[]))?;
        }
        self.ticks += 1;
        Ok(())
    }
}

/// The recorder thread's reused buffers: an encoded audio period and the
/// audio encoder's scratch.
#[derive(Debug, Default)]
pub(super) struct Scratch {
    /// The last encoded period.
    pub(super) out: Vec<u8>,
    encoder: Encoder,
}

/// Encodes the next `n` audio words of `q` as one period of `fmt` into
/// `out`; `false` when they are not all queued yet.
fn audio_block(q: &mut Queues, fmt: AudioFormat, n: u32, scratch: &mut Scratch) -> bool {
    let Ok(chunk) = q.samples.read_chunk(n as usize) else {
        return false;
    };
    let (a, b) = chunk.as_slices();
    let words = a.iter().chain(b).copied();
    let Scratch { out, encoder } = scratch;
    out.clear();
    // Each word widened as its format's encoder widens it (an f32 by its
    // bit pattern).
    let (format, widened): (SampleFormat, fn(i32) -> i64) = match fmt {
        AudioFormat::I16 => (SampleFormat::I16, |w| i64::from(w as i16)),
        AudioFormat::I32 => (SampleFormat::I32, i64::from),
        AudioFormat::F32 => (SampleFormat::F32Bits, i64::from),
    };
    encoder.encode(words.map(widened), format, out);
    chunk.commit_all();
    true
}

/// Drains every queue into `file` (or nowhere).
pub(super) fn drain(
    q: &mut Queues,
    file: &mut Option<Open>,
    scratch: &mut Scratch,
) -> std::io::Result<()> {
    while let Ok(e) = q.can.pop() {
        if let Some(o) = file.as_mut() {
            match e {
                CanEvent::Rx(f, t) => o.json(topic::CAN_RX, t, &channels::can_frame(&f, t))?,
                CanEvent::Link(down, t) => o.json(
                    topic::CAN_LINK,
                    t,
                    &serde_json::json!({"timestamp": channels::stamp(t), "down": down}),
                )?,
            }
        }
    }
    while let Ok(e) = q.audio.pop() {
        match e {
            AudioEvent::Block(t, fmt, n) => {
                if audio_block(q, fmt, n, scratch) {
                    if let Some(o) = file.as_mut() {
                        o.put(topic::AUDIO, t, &scratch.out)?;
                    }
                }
            }
            AudioEvent::Gap => {
                if let Some(o) = file.as_mut() {
                    let t = o.last_t;
                    o.json(
                        topic::AUDIO_GAP,
                        t,
                        &serde_json::json!({"timestamp": channels::stamp(t)}),
                    )?;
                }
            }
        }
    }
    while let Ok(r) = q.tick.pop() {
        if let Some(o) = file.as_mut() {
            o.tick(&r)?;
        }
    }
    while let Ok(m) = q.map.pop() {
        if let Some(o) = file.as_mut() {
            let cells = m.cells[..usize::from(m.n)].iter().map(|&(x, y)| {
                let c = m.cell_m;
                ((f64::from(x) + 0.5) * c, (f64::from(y) + 0.5) * c)
            });
            let cells: Vec<(f64, f64)> = cells.collect();
            o.json(
                topic::SCENE,
                m.now,
                &channels::map_scene(m.now, &cells, m.cell_m),
            )?;
        }
    }
    Ok(())
}
