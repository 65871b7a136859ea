//! `phonotaxis replay`: a recording's CAN frames and audio through the
//! same control core again, on the recorded clock, as fast as possible.
//!
//! Algorithm: build the [`SensorHub`], the [`Localizer`] and the
//! [`ControlCore`] from the recorded configuration (or another one), then
//! for each recorded tick: feed CAN events in their order until the hub is
//! where the tick's snapshot was (the `/replay/tick` message names the
//! snapshot's frame counters, bus and link state), feed audio periods
//! until the localizer has produced the estimate the tick read (by its
//! time), apply the tick's command and flags, run `ControlCore::tick` at
//! the recorded time, and compare its setpoints with the recorded ones bit
//! for bit. The daemon's threads raced; the recording fixed the outcome of
//! each race, so the same version and configuration give the same bits.
//!
//! Limits (reported, never hidden): a recording with dropped events, a
//! retuned localizer or a configuration change during the run can diverge
//! for that reason; replay says so. Replay starts at the first tick of the
//! file, so a recording begun mid-run (`RecordControl::start`) or a rotated
//! continuation file starts from a fresh core and is expected to differ.

pub(crate) mod plot;
pub(crate) mod sim;
pub mod streams;

use crate::clock::Time;
use crate::config::Config;
use crate::daemon::logic::control::{ControlCore, CoreConfig, TickIn};
use crate::daemon::logic::sensors::SensorHub;
use crate::localize::{Estimate, Localizer};
use crate::protocol::can::CanProfile;
use crate::record::RecordError;
use crate::record::audio_codec::Decoded;
use crate::record::mcap_read::McapFile;
use std::collections::VecDeque;
use streams::{AudioIn, CanIn, Streams};

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A structural problem of the recording.
    #[error("recording: {0}")]
    Format(&'static str),
    /// A message that does not parse.
    #[error("bad {topic} message: {error}")]
    Message {
        /// Topic.
        topic: &'static str,
        /// Why.
        error: String,
    },
    /// The configuration cannot build the cores.
    #[error("configuration: {0}")]
    Config(String),
    /// The streams end before a tick's inputs (dropped events).
    #[error(
        "tick {tick}: the recorded {stream} stream ends before this tick's input (events were dropped while recording?)"
    )]
    Exhausted {
        /// Tick number.
        tick: u64,
        /// `CAN` or `audio`.
        stream: &'static str,
    },
}

/// One tick, recorded and replayed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickPair {
    /// Tick time, s from the first tick.
    pub t_s: f64,
    /// Recorded setpoints, rad/s.
    pub recorded: [f64; 2],
    /// Replayed setpoints, rad/s.
    pub replayed: [f64; 2],
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    /// Ticks replayed.
    pub ticks: usize,
    /// Ticks whose setpoints (or mode) are not bit-identical.
    pub diverged: usize,
    /// The first such tick: number, time and both setpoints.
    pub first_divergence: Option<(u64, TickPair)>,
    /// Largest |recorded − replayed| over both wheels, rad/s.
    pub max_abs_diff_radps: f64,
    /// Every tick (for `--plot`).
    pub pairs: Vec<TickPair>,
    /// Recorded duration, s.
    pub duration_s: f64,
    /// Things that may explain a divergence.
    pub warnings: Vec<String>,
}

/// The configuration recorded at the start of the file.
pub fn recorded_config(s: &Streams) -> Result<Config, ReplayError> {
    let first = s
        .configs
        .first()
        .ok_or(ReplayError::Format("no /config message"))?;
    let cfg: Config =
        serde_json::from_slice(first).map_err(|e| ReplayError::Config(e.to_string()))?;
    let errors = cfg.check();
    if !errors.is_empty() {
        return Err(ReplayError::Config(crate::config::join_field_errors(
            &errors,
        )));
    }
    Ok(cfg)
}

/// Replays `file` with `config` (None: the recorded one).
pub fn replay(file: &McapFile, config: Option<Config>) -> Result<ReplayReport, ReplayError> {
    let s = Streams::parse(file)?;
    if file.channel(crate::record::sim::MEASUREMENTS).is_some() {
        return sim::replay_sim(file, &s, config);
    }
    let cfg = match config {
        Some(c) => c,
        None => recorded_config(&s)?,
    };
    let cerr = |e: &dyn std::fmt::Display| ReplayError::Config(e.to_string());
    let core_cfg = CoreConfig::from_config(&cfg).map_err(|e| cerr(&e))?;
    let profile = CanProfile::from_config(&cfg.can).map_err(|e| cerr(&e))?;
    let mut core = ControlCore::new(core_cfg, profile, cfg.daemon.autostart);
    let mut hub = SensorHub::new(CanProfile::from_config(&cfg.can).map_err(|e| cerr(&e))?);
    let mut loc = Localizer::new(&cfg.localizer, cfg.audio.rate_hz).map_err(|e| cerr(&e))?;

    let mut warnings = Vec::new();
    if file.truncated {
        warnings.push("the file has no footer (the recorder did not finish it)".to_owned());
    }
    if s.configs.len() > 1 {
        warnings.push(format!(
            "{} configuration changes during the run are not replayed",
            s.configs.len() - 1
        ));
    }
    let (mut can_i, mut audio_i) = (0usize, 0usize);
    let mut produced: VecDeque<Estimate> = VecDeque::new();
    let t0 = s.ticks.first().map_or(Time::ZERO, |t| t.now);
    let mut report = ReplayReport {
        ticks: 0,
        diverged: 0,
        first_divergence: None,
        max_abs_diff_radps: 0.0,
        pairs: Vec::with_capacity(s.ticks.len()),
        duration_s: 0.0,
        warnings,
    };
    for rec in &s.ticks {
        if rec.port_replaced {
            core.port_replaced();
        }
        while !rec.sensors.matches(hub.snapshot()) {
            match s.can.get(can_i) {
                Some(CanIn::Frame(f, t)) => {
                    hub.on_frame(f, *t);
                }
                Some(CanIn::Link(d)) => hub.set_link_down(*d),
                None => {
                    return Err(ReplayError::Exhausted {
                        tick: rec.tick,
                        stream: "CAN",
                    });
                }
            }
            can_i += 1;
        }
        let estimate = match rec.estimate_t {
            None => None,
            Some(target) => loop {
                if let Some(pos) = produced.iter().position(|e| e.t == target) {
                    produced.drain(..pos);
                    break produced.front().copied();
                }
                match s.audio.get(audio_i) {
                    Some(AudioIn::Block(i, t)) => {
                        let mut push = |e: &Estimate| produced.push_back(*e);
                        match streams::decode_audio(file, *i)? {
                            Decoded::I16(v) => loc.push_i16(&v, *t, &mut push),
                            Decoded::I32(v) => loc.push_i32(&v, *t, &mut push),
                            Decoded::F32(v) => loc.push_f32(&v, *t, &mut push),
                        }
                    }
                    Some(AudioIn::Gap) => loc.reset(),
                    None => {
                        return Err(ReplayError::Exhausted {
                            tick: rec.tick,
                            stream: "audio",
                        });
                    }
                }
                audio_i += 1;
            },
        };
        let out = core.tick(TickIn {
            now: rec.now,
            sensors: hub.snapshot(),
            estimate: estimate.as_ref(),
            command: rec.command,
            tx_failed: rec.tx_failed,
            extra_faults: rec.extra_faults,
        });
        let pair = TickPair {
            t_s: rec.now.saturating_since(t0).as_secs_f64(),
            recorded: rec.desired_radps,
            replayed: out.status.desired_radps,
        };
        report.push(rec.tick, pair, out.status.mode_sent.name() == rec.mode);
    }
    Ok(report)
}

impl ReplayReport {
    /// Adds one tick; `same_mode`: the replayed mode equals the recorded.
    pub(crate) fn push(&mut self, tick: u64, pair: TickPair, same_mode: bool) {
        let same_bits = pair
            .replayed
            .iter()
            .zip(&pair.recorded)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        if !same_bits || !same_mode {
            self.diverged += 1;
            if self.first_divergence.is_none() {
                self.first_divergence = Some((tick, pair));
            }
        }
        for k in 0..2 {
            let d = (pair.replayed[k] - pair.recorded[k]).abs();
            if d > self.max_abs_diff_radps || d.is_nan() {
                self.max_abs_diff_radps = d;
            }
        }
        self.duration_s = pair.t_s;
        self.pairs.push(pair);
        self.ticks += 1;
    }
}
