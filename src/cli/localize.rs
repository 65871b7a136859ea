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
use crate::wav::{Block, DEFAULT_BLOCK_FRAMES, RawFormat, WavError, WavReader};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `localize`.
#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The stereo WAV file (channel 0 = left microphone); `-` reads stdin.
    pub file: PathBuf,
    /// The input is raw interleaved stereo PCM without a header
    /// (`arecord -t raw -c 2 …`); needs `--rate` and `--format`.
    #[arg(long, requires_all = ["rate", "format"])]
    pub raw: bool,
    /// Sample rate of raw input, Hz.
    #[arg(long, value_name = "HZ", requires = "raw")]
    pub rate: Option<u32>,
    /// Sample format of raw input: S16_LE, S32_LE or FLOAT_LE.
    #[arg(long, value_name = "FMT", requires = "raw")]
    pub format: Option<RawFormat>,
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
pub(crate) fn localizer_config(args: &Args) -> anyhow::Result<LocalizerConfig> {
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

/// Appends `v` as serde_json writes an `f64`: the shortest representation
/// that round-trips (the `zmij` crate, which serde_json itself uses), `null`
/// when not finite.
fn push_f64(buf: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        buf.extend_from_slice(zmij::Buffer::new().format_finite(v).as_bytes());
    } else {
        buf.extend_from_slice(b"null");
    }
}

/// Appends `e` as one JSON line (with its newline) to `buf`: byte for byte
/// what `serde_json::to_vec` gives for the documented object (the test
/// `json_line_is_byte_identical_to_serde_json` checks it), without its
/// per-field machinery.
pub(crate) fn format_json_line(buf: &mut Vec<u8>, e: &Estimate) {
    buf.extend_from_slice(b"{\"t_s\":");
    push_f64(buf, e.t.as_secs_f64());
    buf.extend_from_slice(b",\"itd_s\":");
    push_f64(buf, e.itd_s);
    buf.extend_from_slice(b",\"bearing_deg\":");
    push_f64(buf, e.bearing_rad.to_degrees());
    buf.extend_from_slice(b",\"level_db\":");
    push_f64(buf, e.level_db);
    buf.extend_from_slice(b",\"distance_m\":");
    match e.distance_m {
        Some(d) => push_f64(buf, d),
        None => buf.extend_from_slice(b"null"),
    }
    buf.extend_from_slice(b",\"confidence\":");
    push_f64(buf, e.confidence);
    buf.extend_from_slice(b",\"coherence\":");
    push_f64(buf, e.coherence);
    buf.extend_from_slice(if e.valid {
        b",\"valid\":true,\"invalid_reason\":"
    } else {
        b",\"valid\":false,\"invalid_reason\":"
    });
    match e.invalid_reason {
        // The names are plain lower-case ASCII: nothing to escape.
        Some(r) => {
            buf.push(b'"');
            buf.extend_from_slice(r.as_str().as_bytes());
            buf.push(b'"');
        }
        None => buf.extend_from_slice(b"null"),
    }
    buf.extend_from_slice(b"}\n");
}

/// Runs the localizer over `input` block by block, pushing it in hop-sized
/// pieces as the audio thread would, writing JSON lines to `out` (all
/// estimates, or only the valid ones) and showing every estimate to
/// `observe`. Memory does not grow with the input. When the input turns out
/// to be truncated (or unreadable) part-way, every complete hop before the
/// damage has been written and shown when the error is returned.
pub fn process<R: Read>(
    input: &mut WavReader<R>,
    cfg: &LocalizerConfig,
    out: &mut impl Write,
    valid_only: bool,
    mut observe: impl FnMut(&Estimate),
) -> anyhow::Result<Summary> {
    let rate = input.sample_rate_hz();
    let mut loc = Localizer::new(cfg, rate)?;
    let hop = loc.hop_samples();
    // Blocks of whole hops, so that every push below is one hop that starts
    // on a hop boundary, whatever block size the reader came with.
    input.set_block_frames(hop * (DEFAULT_BLOCK_FRAMES / hop).max(1));
    let fs = f64::from(rate);
    let mut summary = Summary::default();
    let mut io_result = Ok(());
    // Set when writing failed (a closed pipe): stop reading the input.
    let failed = std::cell::Cell::new(false);
    let mut line = Vec::with_capacity(256);
    let mut on = |e: &Estimate| {
        summary.hops += 1;
        summary.valid += usize::from(e.valid);
        observe(e);
        if io_result.is_ok() && (e.valid || !valid_only) {
            line.clear();
            format_json_line(&mut line, e);
            io_result = out.write_all(&line);
            failed.set(io_result.is_err());
        }
    };
    // Pieces of one hop, stamped with the time of their first frame: the
    // stamps (and so every `t_s`) do not depend on the reader's block size.
    let time_of = |frame: u64| Time::from_secs_f64(frame as f64 / fs);
    let mut frame = 0u64;
    let read_result = loop {
        let block = match input.next_block() {
            Ok(b) if b.is_empty() => break Ok(()),
            Ok(b) => b,
            Err(e) => break Err(e),
        };
        match block {
            Block::I16(v) => {
                for chunk in v.chunks(2 * hop) {
                    loc.push_i16(chunk, time_of(frame), &mut on);
                    frame += (chunk.len() / 2) as u64;
                }
            }
            Block::I32(v) => {
                for chunk in v.chunks(2 * hop) {
                    loc.push_i32(chunk, time_of(frame), &mut on);
                    frame += (chunk.len() / 2) as u64;
                }
            }
            Block::F32(v) => {
                for chunk in v.chunks(2 * hop) {
                    loc.push_f32(chunk, time_of(frame), &mut on);
                    frame += (chunk.len() / 2) as u64;
                }
            }
        }
        if failed.get() {
            break Ok(());
        }
    };
    io_result?;
    read_result?;
    Ok(summary)
}

/// Opens the input the arguments name: a WAV file, a WAV on stdin (`-`),
/// or raw PCM on stdin or in a file (`--raw`).
fn open_input(args: &Args) -> anyhow::Result<WavReader<Box<dyn Read>>> {
    let stdin = args.file.as_os_str() == "-";
    let origin = if stdin {
        "<stdin>".to_owned()
    } else {
        args.file.display().to_string()
    };
    let block = DEFAULT_BLOCK_FRAMES;
    let reader = if let Some(format) = args.format.filter(|_| args.raw) {
        let rate = args.rate.unwrap_or(0);
        let r: Box<dyn Read> = if stdin {
            Box::new(std::io::stdin().lock())
        } else {
            Box::new(
                std::fs::File::open(&args.file).map_err(|source| WavError::Io {
                    path: origin.clone(),
                    source,
                })?,
            )
        };
        WavReader::raw(r, &origin, rate, format, block)
    } else if stdin {
        let r: Box<dyn Read> = Box::new(std::io::stdin().lock());
        WavReader::from_pipe(r, &origin, block)
    } else {
        // A file can seek (a data chunk before the fmt chunk); box it after.
        WavReader::open(&args.file, block).map(WavReader::boxed)
    };
    // An I/O error names the file itself; a format error gets it prefixed.
    reader.map_err(|e| match e {
        WavError::Io { .. } => anyhow::Error::from(e),
        other => anyhow::Error::from(other).context(origin),
    })
}

/// Runs the command.
pub(crate) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let cfg = localizer_config(args)?;
    let mut input = open_input(args)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
    let result = process(&mut input, &cfg, &mut out, args.valid_only, |_| {});
    // Every complete hop reaches stdout, also before a truncation error.
    let flushed = out.flush().map_err(anyhow::Error::from);
    match result.and(flushed) {
        Err(e) if is_broken_pipe(&e) => Ok(ExitCode::SUCCESS),
        Err(e) => Err(e.context(if args.file.as_os_str() == "-" {
            "<stdin>".to_owned()
        } else {
            args.file.display().to_string()
        })),
        Ok(()) => Ok(ExitCode::SUCCESS),
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::InvalidReason;
    use proptest::prelude::*;

    /// The object as serde_json wrote it before `localize` took real
    /// recordings (the older field set).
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

    fn serde_line(e: &Estimate) -> Vec<u8> {
        let mut v = serde_json::to_vec(&Line {
            t_s: e.t.as_secs_f64(),
            itd_s: e.itd_s,
            bearing_deg: e.bearing_rad.to_degrees(),
            level_db: e.level_db,
            distance_m: e.distance_m,
            confidence: e.confidence,
            coherence: e.coherence,
            valid: e.valid,
            invalid_reason: e.invalid_reason.map(|r| r.as_str()),
        })
        .unwrap();
        v.push(b'\n');
        v
    }

    const REASONS: [Option<InvalidReason>; 6] = [
        None,
        Some(InvalidReason::NonFinite),
        Some(InvalidReason::Silent),
        Some(InvalidReason::Faded),
        Some(InvalidReason::Incoherent),
        Some(InvalidReason::NoPeak),
    ];

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>(),
            -1e3f64..1e3,
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(1e-300),
            Just(5e-324),
        ]
    }

    proptest! {
        #[test]
        fn json_line_is_byte_identical_to_serde_json(
            t_ns in any::<u64>(),
            v in proptest::collection::vec(any_f64(), 6),
            d in proptest::option::of(any_f64()),
            valid in any::<bool>(),
            reason in 0usize..6,
        ) {
            let e = Estimate {
                t: Time::from_nanos(t_ns),
                itd_s: v[0],
                bearing_rad: v[1],
                level_db: v[2],
                distance_m: d,
                confidence: v[3],
                coherence: v[4],
                direct_fraction: 1.0,
                valid,
                invalid_reason: REASONS[reason],
            };
            let mut mine = Vec::new();
            format_json_line(&mut mine, &e);
            let want = serde_line(&e);
            prop_assert_eq!(String::from_utf8_lossy(&mine), String::from_utf8_lossy(&want));
        }
    }
}
