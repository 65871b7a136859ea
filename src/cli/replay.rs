//! `phonotaxis replay FILE.mcap [--config FILE] [--plot P]`
//! (docs/recording.md).

use crate::config::Config;
use crate::record::mcap_read::McapFile;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `replay`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
    /// The recording (`run --record`, `simulate --scenario … --record X.mcap`).
    pub file: PathBuf,
    /// Replay with this configuration instead of the recorded one.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Plot recorded and replayed setpoints (`.png` or `.svg`).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Exit 0 when every setpoint is bit-identical, 1 when some differ.
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let file = McapFile::open(&args.file)?;
    let cfg = match &args.config {
        Some(p) => Some(Config::from_file(p)?),
        None => None,
    };
    let started = std::time::Instant::now();
    let r = crate::replay::replay(&file, cfg)?;
    let wall = started.elapsed().as_secs_f64();
    use std::fmt::Write as _;
    let mut out = String::new();
    for w in &r.warnings {
        writeln!(out, "warning: {w}")?;
    }
    writeln!(
        out,
        "replayed {} ticks ({:.1} s recorded) in {:.3} s ({:.0}x real time)",
        r.ticks,
        r.duration_s,
        wall,
        r.duration_s / wall.max(1e-9)
    )?;
    let (stored, raw) = audio_sizes(&file);
    if raw > 0 {
        writeln!(
            out,
            "audio: {stored} bytes stored for {raw} bytes of raw PCM ({:.1} %)",
            100.0 * stored as f64 / raw as f64
        )?;
    }
    match r.first_divergence {
        None => writeln!(out, "setpoints: bit-identical on every tick")?,
        Some((tick, p)) => {
            writeln!(
                out,
                "setpoints differ on {} of {} ticks; first at tick {tick} (t = {:.3} s): \
                 recorded [{:.6}, {:.6}] rad/s, replayed [{:.6}, {:.6}] rad/s; largest difference {:.6} rad/s",
                r.diverged,
                r.ticks,
                p.t_s,
                p.recorded[0],
                p.recorded[1],
                p.replayed[0],
                p.replayed[1],
                r.max_abs_diff_radps
            )?;
        }
    }
    if let Some(p) = &args.plot {
        crate::replay::plot::draw(&r, p)?;
        writeln!(out, "plot: {}", p.display())?;
    }
    super::emit(&out)?;
    Ok(if r.diverged == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Bytes of the `/audio` messages, and of the raw PCM they stand for.
fn audio_sizes(file: &McapFile) -> (u64, u64) {
    let (mut stored, mut raw) = (0u64, 0u64);
    for m in file.on(crate::record::channels::topic::AUDIO) {
        let d = file.data(m);
        let (Some(&fmt), Some(n)) = (d.get(1), d.get(2..6)) else {
            continue;
        };
        let frames = u64::from(u32::from_le_bytes([n[0], n[1], n[2], n[3]]));
        let bytes = if fmt == 0 { 2 } else { 4 };
        stored += d.len() as u64;
        raw += frames * 2 * bytes;
    }
    (stored, raw)
}
