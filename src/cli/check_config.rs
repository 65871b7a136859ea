//! `phonotaxis check-config FILE`: validate a configuration file.

use crate::config::Config;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `check-config`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
    /// The TOML file to check.
    pub file: PathBuf,
}

/// Parses and validates the file; prints `FILE: ok` on success, then each
/// of [`Config::advisories`] on stderr as `FILE: note: …` (not an error).
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let cfg = Config::from_file(&args.file)?;
    // A closed pipe (`| head`) is not an error of the check.
    let _ = writeln!(std::io::stdout(), "{}: ok", args.file.display());
    for note in cfg.advisories() {
        let _ = writeln!(std::io::stderr(), "{}: note: {note}", args.file.display());
    }
    Ok(ExitCode::SUCCESS)
}
