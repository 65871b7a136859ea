//! The recorded streams, parsed: CAN events, audio events and tick inputs,
//! each in the order its thread produced them.

use super::ReplayError;
use crate::clock::Time;
use crate::daemon::logic::state::{Faults, OperatorCommand};
use crate::protocol::can::Frame;
use crate::record::audio_codec::{self, Decoded};
use crate::record::channels::{self, topic};
use crate::record::mcap_read::McapFile;
use serde::Deserialize;

/// One event of the CAN receive thread.
#[derive(Debug, Clone, Copy)]
pub enum CanIn {
    /// A frame at its arrival time.
    Frame(Frame, Time),
    /// Link down (`true`) or up.
    Link(bool),
}

/// One event of the audio thread.
#[derive(Debug, Clone, Copy)]
pub enum AudioIn {
    /// Message index of an audio period and its first frame's time.
    Block(usize, Time),
    /// A stream gap.
    Gap,
}

/// Where the CAN stream had got when a tick read its snapshot.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct SensorKey {
    /// `frames_used`.
    pub frames_used: u64,
    /// `frames_ignored`.
    pub frames_ignored: u64,
    /// `frames_rejected`.
    pub frames_rejected: u64,
    /// `frames_repeated`.
    pub frames_repeated: u64,
    /// Bus state name.
    pub bus: String,
    /// Link down.
    pub link_down: bool,
}

impl SensorKey {
    /// Whether a live snapshot is at this position.
    pub(crate) fn matches(&self, s: &crate::daemon::logic::sensors::SensorSnapshot) -> bool {
        self.frames_used == s.frames_used
            && self.frames_ignored == s.frames_ignored
            && self.frames_rejected == s.frames_rejected
            && self.frames_repeated == s.frames_repeated
            && self.link_down == s.link_down
            && self.bus == channels::bus_name(s.bus)
    }
}

#[derive(Debug, Deserialize)]
struct TickJson {
    tick: u64,
    now_ns: u64,
    command: Option<String>,
    tx_failed: bool,
    extra_faults: u32,
    port_replaced: bool,
    config_changed: bool,
    sensors: SensorKey,
    estimate_t_ns: Option<u64>,
    desired_bits: [u64; 2],
    mode: String,
}

/// The recorded inputs and outputs of one tick.
#[derive(Debug, Clone)]
pub struct TickIn {
    /// Tick number.
    pub tick: u64,
    /// Tick time.
    pub now: Time,
    /// Operator command.
    pub command: Option<OperatorCommand>,
    /// Previous send failed.
    pub tx_failed: bool,
    /// Extra fault causes.
    pub extra_faults: Faults,
    /// Port replaced before the tick.
    pub port_replaced: bool,
    /// Configuration changed before the tick.
    pub config_changed: bool,
    /// The CAN stream's position.
    pub sensors: SensorKey,
    /// The estimate's time.
    pub estimate_t: Option<Time>,
    /// Recorded setpoints, rad/s.
    pub desired_radps: [f64; 2],
    /// Recorded mode (Debug name).
    pub mode: String,
}

fn msg_err(topic: &'static str, e: impl std::fmt::Display) -> ReplayError {
    ReplayError::Message {
        topic,
        error: e.to_string(),
    }
}

#[derive(Debug, Deserialize)]
struct FrameJson {
    id: u32,
    len: u8,
    data: Vec<u8>,
}

#[derive(Debug, Deserialize)]
struct LinkJson {
    down: bool,
}

/// Every stream of a file.
#[derive(Debug)]
pub struct Streams {
    /// CAN receive events.
    pub can: Vec<CanIn>,
    /// Audio events.
    pub audio: Vec<AudioIn>,
    /// Ticks.
    pub ticks: Vec<TickIn>,
    /// The configuration messages (JSON), first = at start.
    pub configs: Vec<Vec<u8>>,
}

impl Streams {
    /// Parses the streams of `f`.
    pub fn parse(f: &McapFile) -> Result<Self, ReplayError> {
        let ch = |t| f.channel(t);
        let (rx, link) = (ch(topic::CAN_RX), ch(topic::CAN_LINK));
        let (audio, gap) = (ch(topic::AUDIO), ch(topic::AUDIO_GAP));
        let (tick, config) = (ch(topic::TICK), ch(topic::CONFIG));
        let mut s = Streams {
            can: Vec::new(),
            audio: Vec::new(),
            ticks: Vec::new(),
            configs: Vec::new(),
        };
        for (i, m) in f.messages.iter().enumerate() {
            let c = Some(m.channel);
            let t = Time::from_nanos(m.log_time_ns);
            let data = f.data(m);
            if c == rx {
                let j: FrameJson =
                    serde_json::from_slice(data).map_err(|e| msg_err(topic::CAN_RX, e))?;
                if j.len > 8 || j.data.len() != usize::from(j.len) {
                    return Err(msg_err(topic::CAN_RX, "frame length"));
                }
                let mut d = [0u8; 8];
                d[..j.data.len()].copy_from_slice(&j.data);
                s.can.push(CanIn::Frame(
                    Frame {
                        id: j.id,
                        len: j.len,
                        data: d,
                    },
                    t,
                ));
            } else if c == link {
                let j: LinkJson =
                    serde_json::from_slice(data).map_err(|e| msg_err(topic::CAN_LINK, e))?;
                s.can.push(CanIn::Link(j.down));
            } else if c == audio {
                s.audio.push(AudioIn::Block(i, t));
            } else if c == gap {
                s.audio.push(AudioIn::Gap);
            } else if c == tick {
                let j: TickJson =
                    serde_json::from_slice(data).map_err(|e| msg_err(topic::TICK, e))?;
                s.ticks.push(TickIn {
                    tick: j.tick,
                    now: Time::from_nanos(j.now_ns),
                    command: channels::parse_command(j.command.as_deref())
                        .map_err(|e| msg_err(topic::TICK, e))?,
                    tx_failed: j.tx_failed,
                    extra_faults: Faults::from_bits(j.extra_faults),
                    port_replaced: j.port_replaced,
                    config_changed: j.config_changed,
                    sensors: j.sensors,
                    estimate_t: j.estimate_t_ns.map(Time::from_nanos),
                    desired_radps: j.desired_bits.map(f64::from_bits),
                    mode: j.mode,
                });
            } else if c == config {
                s.configs.push(data.to_vec());
            }
        }
        Ok(s)
    }
}

/// Decodes the audio message with index `i`.
pub(crate) fn decode_audio(f: &McapFile, i: usize) -> Result<Decoded, ReplayError> {
    let m = f
        .messages
        .get(i)
        .ok_or(ReplayError::Format("audio index"))?;
    audio_codec::decode(f.data(m)).map_err(ReplayError::Record)
}
