//! `phonotaxis run --sim`: the daemon on the built-in simulator.

use super::run::Args;
use crate::daemon::run::RunOptions;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Runs the daemon against the simulated robot.
pub fn run(
    _args: &Args,
    _opts: RunOptions,
    _shutdown: Arc<AtomicBool>,
) -> anyhow::Result<ExitCode> {
    anyhow::bail!("the simulator backend is not built yet")
}
