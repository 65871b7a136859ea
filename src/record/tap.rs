//! The real-time side of recording: one bounded single-producer queue per
//! thread (CAN receive, audio, control), written without waiting.
//!
//! Algorithm: each tap checks a shared "recording" flag (one relaxed
//! atomic load when off) and pushes a fixed-size `Copy` event into an
//! `rtrb` ring; audio samples go into a second ring of i32 beside their
//! header, both or neither (a period that does not fit whole is dropped).
//! Each ring keeps its thread's order, which is all `replay` needs: a tick
//! record names how far the CAN stream and the estimates had got.
//!
//! Invariants: no allocation, lock, syscall or formatting; a full ring
//! drops and counts (`RecorderStats::dropped`), and a drop sets a flag so
//! the file says the run has a gap.

use super::recorder::RecorderStats;
use crate::clock::Time;
use crate::daemon::logic::control::ControlStatus;
use crate::daemon::logic::sensors::SensorSnapshot;
use crate::daemon::logic::state::{Faults, OperatorCommand};
use crate::pilot::PilotStatus;
use crate::protocol::can::{Frame, FrameBatch};
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// Capacity of the CAN event ring (about 2 s of the default traffic).
pub(crate) const CAN_EVENTS: usize = 4096;
/// Capacity of the tick ring (about 1.3 s at 200 Hz).
pub(crate) const TICK_EVENTS: usize = 256;
/// Capacity of the audio header ring.
pub(crate) const AUDIO_EVENTS: usize = 128;
/// Capacity of the audio sample ring (1 s of 48 kHz stereo).
pub(crate) const AUDIO_SAMPLES: usize = 96_000;
/// Capacity of the map snapshot ring (2 s of snapshots).
pub(crate) const MAP_EVENTS: usize = 4;
/// Occupied cells a map snapshot holds at most (the nearest are not
/// preferred: past this the snapshot is marked truncated).
pub(crate) const MAP_CELLS: usize = 1024;
/// Ticks between two map snapshots (0.5 s at 200 Hz).
pub(crate) const MAP_EVERY_TICKS: u64 = 100;

/// The robot's occupancy grid at one tick, for `/scene`: its
/// occupied world cells (odometry frame, in cells of `cell_m`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MapSnapshot {
    /// The tick's time.
    pub now: Time,
    /// Edge of a cell, m.
    pub cell_m: f64,
    /// How many of `cells` hold cells.
    pub n: u16,
    /// More cells were occupied than fit.
    pub truncated: bool,
    /// The occupied cells.
    pub cells: [(i32, i32); MAP_CELLS],
}

/// What the CAN receive thread saw, in order.
#[derive(Debug, Clone, Copy)]
pub enum CanEvent {
    /// A frame received at `t`.
    Rx(Frame, Time),
    /// The link went down (`true`) or came back.
    Link(bool, Time),
}

/// Sample format of a recorded period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AudioFormat {
    /// S16, widened to i32 in the ring.
    I16,
    /// S32.
    I32,
    /// f32 bit patterns.
    F32,
}

/// What the audio thread saw, in order.
#[derive(Debug, Clone, Copy)]
pub(crate) enum AudioEvent {
    /// A period of `samples` interleaved samples starting at `t_first`.
    Block(Time, AudioFormat, u32),
    /// The stream had a gap (overrun, reopen): the localizer was reset.
    Gap,
}

/// One control tick: its inputs (what replay needs) and outputs.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord {
    /// The tick's time.
    pub now: Time,
    /// The operator command given to it.
    pub command: Option<OperatorCommand>,
    /// Whether the previous send failed.
    pub tx_failed: bool,
    /// Causes from outside the inputs.
    pub extra_faults: Faults,
    /// The transmit port was replaced just before this tick.
    pub port_replaced: bool,
    /// A new configuration took effect just before this tick.
    pub config_changed: bool,
    /// The sensor snapshot the tick read.
    pub sensors: SensorSnapshot,
    /// The time of the estimate the tick read.
    pub estimate_t: Option<Time>,
    /// The status after the tick.
    pub status: ControlStatus,
    /// The pilot's telemetry after the tick (odometry pose, memory, …).
    pub pilot: PilotStatus,
    /// The frames the tick produced.
    pub frames: FrameBatch,
}

fn active(stats: &Option<Arc<RecorderStats>>) -> Option<&RecorderStats> {
    stats
        .as_deref()
        .filter(|s| s.recording.load(Ordering::Relaxed))
}

/// The CAN receive thread's tap.
#[derive(Debug, Default)]
pub struct CanTap {
    q: Option<rtrb::Producer<CanEvent>>,
    stats: Option<Arc<RecorderStats>>,
}

impl CanTap {
    pub(super) fn new(q: rtrb::Producer<CanEvent>, stats: Arc<RecorderStats>) -> Self {
        CanTap {
            q: Some(q),
            stats: Some(stats),
        }
    }

    /// Records an event; never waits.
    pub fn push(&mut self, e: CanEvent) {
        if let (Some(st), Some(q)) = (active(&self.stats), self.q.as_mut()) {
            if q.push(e).is_err() {
                st.drop_one();
            }
        }
    }
}

/// The audio thread's tap.
#[derive(Debug, Default)]
pub struct AudioTap {
    q: Option<(rtrb::Producer<AudioEvent>, rtrb::Producer<i32>)>,
    stats: Option<Arc<RecorderStats>>,
}

impl AudioTap {
    pub(super) fn new(
        ev: rtrb::Producer<AudioEvent>,
        samples: rtrb::Producer<i32>,
        stats: Arc<RecorderStats>,
    ) -> Self {
        AudioTap {
            q: Some((ev, samples)),
            stats: Some(stats),
        }
    }

    /// Records a period given as i32 words; never waits.
    pub fn block(
        &mut self,
        t_first: Time,
        format: AudioFormat,
        n: usize,
        words: impl Iterator<Item = i32>,
    ) {
        let (Some(st), Some((ev, samples))) = (active(&self.stats), self.q.as_mut()) else {
            return;
        };
        if ev.slots() == 0 || samples.slots() < n || n > u32::MAX as usize {
            st.drop_one();
            return;
        }
        if let Ok(chunk) = samples.write_chunk_uninit(n) {
            let written = chunk.fill_from_iter(words);
            // `n` words were reserved and the iterator yields `n`: a short
            // one is accounted for by the header's count.
            let _ = ev.push(AudioEvent::Block(t_first, format, written as u32));
        } else {
            st.drop_one();
        }
    }

    /// Records a stream gap.
    pub(crate) fn gap(&mut self) {
        if let (Some(st), Some((ev, _))) = (active(&self.stats), self.q.as_mut()) {
            if ev.push(AudioEvent::Gap).is_err() {
                st.drop_one();
            }
        }
    }
}

/// The control thread's tap.
#[derive(Debug, Default)]
pub struct TickTap {
    q: Option<rtrb::Producer<TickRecord>>,
    map: Option<rtrb::Producer<MapSnapshot>>,
    /// Ticks recorded, for the map's cadence.
    ticks: u64,
    stats: Option<Arc<RecorderStats>>,
}

impl TickTap {
    /// A tap that records nothing.
    pub fn off() -> Self {
        TickTap::default()
    }

    pub(super) fn new(
        q: rtrb::Producer<TickRecord>,
        map: rtrb::Producer<MapSnapshot>,
        stats: Arc<RecorderStats>,
    ) -> Self {
        TickTap {
            q: Some(q),
            map: Some(map),
            ticks: 0,
            stats: Some(stats),
        }
    }

    /// Whether a recording is on (the caller may skip building the record).
    pub(crate) fn is_recording(&self) -> bool {
        active(&self.stats).is_some()
    }

    /// Records a tick; never waits. Every [`MAP_EVERY_TICKS`] recorded
    /// ticks, `map` (the pilot's grid, when on) is snapshotted too.
    pub fn push(&mut self, r: &TickRecord, map: Option<&crate::map::OccupancyGrid>) {
        let Some(st) = active(&self.stats) else {
            return;
        };
        if let Some(q) = self.q.as_mut() {
            if q.push(*r).is_err() {
                st.drop_one();
            }
        }
        let due = self.ticks % MAP_EVERY_TICKS == 0;
        self.ticks += 1;
        if let (true, Some(g), Some(q)) = (due, map, self.map.as_mut()) {
            let mut s = MapSnapshot {
                now: r.now,
                cell_m: g.cell_m(),
                n: 0,
                truncated: false,
                cells: [(0, 0); MAP_CELLS],
            };
            for (x, y) in g.occupied_cells() {
                if usize::from(s.n) == MAP_CELLS {
                    s.truncated = true;
                    break;
                }
                // World cells stay within ±2^31 for any odometry a robot
                // can drive (cells of ≥ 3 cm: ±64 000 km).
                s.cells[usize::from(s.n)] = (x as i32, y as i32);
                s.n += 1;
            }
            if q.push(s).is_err() {
                st.drop_one();
            }
        }
    }
}
