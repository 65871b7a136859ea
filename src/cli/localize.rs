//! `phonotaxis localize FILE.wav`: run the localizer over a stereo recording
//! and print one JSON object per analysis hop.
//!
//! Purpose: calibration (read `level_db` at the desired distance and put it
//! in `reference_level_db`), debugging, and the accuracy benchmark, which
//! drives [`process`] — the very function behind this command.
//!
//! Output, one line per hop on stdout:
//! `{"t_s":…,"itd_s":…,"bearing_deg":…,"level_db":…,"distance_m":null,
//! "confidence":…,"coherence":…,"valid":true,"invalid_reason":null}`;
//! `t_s` is the centre of the hop's analysis frame from the start of the
//! file, `bearing_deg` is positive on the left (channel 0 = left microphone),
//! `distance_m` is null without calibration or when silent.
//!
//! Invariants: bad input (missing file, not a WAV, mono, unsupported
//! encoding, truncated, empty, a configuration that does not fit the file's
//! sample rate) gives one message on stderr and a non-zero exit (65 for bad
//! data, 66 for a missing file, 78 for a bad configuration), never a panic.
//! A closed stdout (`| head`) ends the run quietly.

use crate::clock::Time;
use crate::config::Config;
use crate::localize::{Estimate, Localizer, LocalizerConfig, Method};
use crate::wav::{Samples, Wav};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `localize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The stereo WAV file (channel 0 = left microphone).
    pub file: PathBuf,
    /// A configuration file; its `[localizer]` section is used.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Distance between the microphones, metres.
    #[arg(long, value_name = "M")]
    pub mic_spacing: Option<f64>,
    /// ITD estimator.
    #[arg(long, value_parser = ["gcc-phat", "ncc"])]
    pub method: Option<String>,
    /// Analysis frame, samples.
    #[arg(long, value_name = "N")]
    pub frame: Option<u32>,
    /// Hop between estimates, samples.
    #[arg(long, value_name = "N")]
    pub hop: Option<u32>,
    /// Speed of sound, m/s (overrides the temperature).
    #[arg(long, value_name = "M/S")]
    pub speed_of_sound: Option<f64>,
    /// Air temperature, °C.
    #[arg(long, value_name = "C")]
    pub temperature: Option<f64>,
    /// Level measured at the reference distance, dB re full scale.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub reference_level: Option<f64>,
    /// Distance of the reference level, metres.
    #[arg(long, value_name = "M")]
    pub reference_distance: Option<f64>,
    /// Print only valid estimates.
    #[arg(long)]
    pub valid_only: bool,
}

/// What one run saw.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Summary {
    /// Estimates produced.
    pub hops: usize,
    /// Of which valid.
    pub valid: usize,
}

/// The `[localizer]` section after the file and the flags.
pub fn localizer_config(args: &Args) -> anyhow::Result<LocalizerConfig> {
    let mut cfg = match &args.config {
        Some(p) => Config::from_file(p)?.localizer,
        None => LocalizerConfig::default(),
    };
    if let Some(v) = args.mic_spacing {
        cfg.mic_spacing_m = v;
    }
    if let Some(m) = &args.method {
        cfg.method = m.parse::<Method>().map_err(anyhow::Error::msg)?;
    }
    if let Some(v) = args.frame {
        cfg.frame_samples = v;
    }
    if let Some(v) = args.hop {
        cfg.hop_samples = v;
    }
    if let Some(v) = args.speed_of_sound {
        cfg.speed_of_sound_mps = Some(v);
    }
    if let Some(v) = args.temperature {
        cfg.air_temperature_c = v;
    }
    if let Some(v) = args.reference_level {
        cfg.reference_level_db = Some(v);
    }
    if let Some(v) = args.reference_distance {
        cfg.reference_distance_m = v;
    }
    Ok(cfg)
}

/// One JSON line.
#[derive(serde::Serialize)]
struct Line {
    t_s: f64,
    itd_s: f64,
    bearing_deg: f64,
    level_db: f64,
    distance_m: Option<f64>,
    confidence: f64,
    coherence: f64,
    valid: bool,
    invalid_reason: Option<&'static str>,
}

/// Writes `e` as one JSON line.
pub fn write_json_line(out: &mut impl Write, e: &Estimate) -> std::io::Result<()> {
    let line = Line {
        t_s: e.t.as_secs_f64(),
        itd_s: e.itd_s,
        bearing_deg: e.bearing_rad.to_degrees(),
        level_db: e.level_db,
        distance_m: e.distance_m,
        confidence: e.confidence,
        coherence: e.coherence,
        valid: e.valid,
        invalid_reason: e.invalid_reason.map(|r| r.as_str()),
    };
    // Serialize first, so that write errors (a closed pipe) keep their kind.
    let mut text = serde_json::to_vec(&line).map_err(std::io::Error::other)?;
    text.push(b'\n');
    out.write_all(&text)
}

/// Runs the localizer over `wav` in hop-sized blocks, as the audio thread
/// would, writing JSON lines to `out` (all estimates, or only the valid ones)
/// and showing every estimate to `observe`.
pub fn process(
    wav: &Wav,
    cfg: &LocalizerConfig,
    out: &mut impl Write,
    valid_only: bool,
    mut observe: impl FnMut(&Estimate),
) -> anyhow::Result<Summary> {
    let mut loc = Localizer::new(cfg, wav.sample_rate_hz)?;
    let block = 2 * loc.hop_samples();
    let fs = f64::from(wav.sample_rate_hz);
    let mut summary = Summary::default();
    let mut io_result = Ok(());
    let mut on = |e: &Estimate| {
        summary.hops += 1;
        summary.valid += usize::from(e.valid);
        observe(e);
        if io_result.is_ok() && (e.valid || !valid_only) {
            io_result = write_json_line(out, e);
        }
    };
    let time_of = |i: usize| Time::from_secs_f64((i / 2) as f64 / fs);
    match &wav.samples {
        Samples::I16(v) => {
            for (b, chunk) in v.chunks(block).enumerate() {
                loc.push_i16(chunk, time_of(b * block), &mut on);
            }
        }
        Samples::I32(v) => {
            for (b, chunk) in v.chunks(block).enumerate() {
                loc.push_i32(chunk, time_of(b * block), &mut on);
            }
        }
        Samples::F32(v) => {
            for (b, chunk) in v.chunks(block).enumerate() {
                loc.push_f32(chunk, time_of(b * block), &mut on);
            }
        }
    }
    io_result?;
    Ok(summary)
}

/// Runs the command.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let cfg = localizer_config(args)?;
    // An I/O error names the file itself; a format error gets it prefixed.
    let wav = crate::wav::read_file(&args.file).map_err(|e| match e {
        crate::wav::WavError::Io { .. } => anyhow::Error::from(e),
        other => anyhow::Error::from(other).context(args.file.display().to_string()),
    })?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
    let result = process(&wav, &cfg, &mut out, args.valid_only, |_| {})
        .and_then(|_| out.flush().map_err(anyhow::Error::from));
    match result {
        Err(e) if is_broken_pipe(&e) => Ok(ExitCode::SUCCESS),
        Err(e) => Err(e.context(args.file.display().to_string())),
        Ok(()) => Ok(ExitCode::SUCCESS),
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
