//! Replay of a simulator recording (`simulate --scenario … --record
//! X.mcap`): the recorded measurements and audio through `sim::Onboard`,
//! the same onboard computer (and `ControlCore`) the lockstep loop drives,
//! in file order (the lockstep loop is single-threaded, so file order is
//! the order it heard and ticked in).

use super::{ReplayError, ReplayReport, TickPair, recorded_config};
use crate::clock::Time;
use crate::config::Config;
use crate::record::audio_codec::{self, Decoded};
use crate::record::channels::topic;
use crate::record::mcap_read::McapFile;
use crate::record::sim::{MEASUREMENTS, ONBOARD, OnboardParams, parse_ir};
use crate::sim::onboard::{Measurements, Onboard};
use serde_json::Value;

fn bad(topic: &'static str, e: impl std::fmt::Display) -> ReplayError {
    ReplayError::Message {
        topic,
        error: e.to_string(),
    }
}

fn measurements(v: &Value) -> Result<(Measurements, [f64; 2], String), ReplayError> {
    let mut m = Measurements::default();
    let ir = v["ir"].as_array().ok_or(bad(MEASUREMENTS, "no ir"))?;
    for (slot, r) in m.ir.iter_mut().zip(ir) {
        *slot = parse_ir(r).map_err(|e| bad(MEASUREMENTS, e))?;
    }
    for (k, c) in m.encoder_counts.iter_mut().enumerate() {
        *c = v["encoder_counts"][k].as_i64();
    }
    let bits = |k: usize| {
        v["desired_bits"][k]
            .as_u64()
            .map(f64::from_bits)
            .ok_or(bad(MEASUREMENTS, "desired_bits"))
    };
    let mode = v["mode"].as_str().unwrap_or_default().to_owned();
    Ok((m, [bits(0)?, bits(1)?], mode))
}

/// Replays a simulator recording with `config` (None: the recorded one;
/// the localizer keeps its recorded calibration either way).
pub(crate) fn replay_sim(
    file: &McapFile,
    s: &super::streams::Streams,
    config: Option<Config>,
) -> Result<ReplayReport, ReplayError> {
    let cfg = match config {
        Some(c) => c,
        None => recorded_config(s)?,
    };
    let onboard = file
        .on(ONBOARD)
        .next()
        .ok_or(ReplayError::Format("no /sim/onboard message"))?;
    let p: OnboardParams =
        serde_json::from_slice(file.data(onboard)).map_err(|e| bad(ONBOARD, e))?;
    let mut ob = Onboard::new(&cfg, &p.localizer, p.rate_hz, p.counts_per_wheel_rev)
        .map_err(|e| ReplayError::Config(e.to_string()))?;
    let (audio, meas) = (file.channel(topic::AUDIO), file.channel(MEASUREMENTS));
    let mut r = ReplayReport {
        ticks: 0,
        diverged: 0,
        first_divergence: None,
        max_abs_diff_radps: 0.0,
        pairs: Vec::new(),
        duration_s: 0.0,
        warnings: Vec::new(),
    };
    if file.truncated {
        r.warnings
            .push("the file has no footer (the simulator did not finish it)".to_owned());
    }
    for m in &file.messages {
        let t = Time::from_nanos(m.log_time_ns);
        if Some(m.channel) == audio {
            match audio_codec::decode(file.data(m))? {
                Decoded::I16(v) => ob.hear_i16(&v, t),
                Decoded::I32(v) => ob.hear_i32(&v, t),
                Decoded::F32(_) => return Err(ReplayError::Format("f32 audio in a simulator run")),
            }
        } else if Some(m.channel) == meas {
            let v: Value =
                serde_json::from_slice(file.data(m)).map_err(|e| bad(MEASUREMENTS, e))?;
            let (mm, recorded, mode) = measurements(&v)?;
            let st = ob.tick(t, &mm);
            let pair = TickPair {
                t_s: t.as_secs_f64(),
                recorded,
                replayed: st.desired_radps,
            };
            let tick = r.ticks as u64;
            r.push(tick, pair, st.mode_sent.name() == mode);
        }
    }
    Ok(r)
}
