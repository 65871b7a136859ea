//! The command line: clap definitions, logging set-up and dispatch.
//!
//! Purpose: the only place that knows about argv, exit codes and stdout.
//! Each subcommand lives in its own file with an `Args` struct and a `run`
//! function that calls into the library and returns `anyhow::Result`;
//! [`exit::classify`] maps the error chain to a sysexits-style exit code.
//!
//! Invariants: no subcommand panics on bad input; every failure prints one
//! message on stderr (the error chain) and exits non-zero.

mod analyze;
mod check_config;
mod ctl;
pub(crate) mod exit;
pub mod localize;
mod logging;
pub(crate) mod paths;
mod replay;
mod run;
mod run_sim;
mod sim_node;
mod simulate;
mod simulate_class;

use clap::{Parser, Subcommand};
use std::io::Write as _;
use std::process::ExitCode;

/// Writes `text` to stdout; a closed pipe (`| head`) is not an error.
pub(crate) fn emit(text: &str) -> anyhow::Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// Sound-source tracking with obstacle avoidance for a two-wheeled robot.
#[derive(Debug, Parser)]
#[command(name = "phonotaxis", version, about, long_about = None)]
pub(crate) struct Cli {
    /// Log filter (tracing EnvFilter syntax), e.g. `info` or `phonotaxis=debug`.
    /// RUST_LOG overrides it.
    #[arg(long, global = true, default_value = "info")]
    pub log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate a configuration file and exit.
    CheckConfig(check_config::Args),
    /// Stability and positional analysis of the controller (eqs. 28-31).
    Analyze(analyze::Args),
    /// Closed-loop simulation: a scenario, Table II, or random layouts.
    Simulate(simulate::Args),
    /// Estimate bearing and distance, hop by hop, from a stereo WAV file.
    Localize(localize::Args),
    /// The daemon: sound tracking on CAN and ALSA, or on the simulator.
    Run(run::Args),
    /// Talk to a running daemon over its control socket.
    Ctl(ctl::Args),
    /// Feed a recording's CAN frames and audio through the control core
    /// again and report where the setpoints differ from the recorded ones.
    Replay(replay::Args),
    /// The robot's hardware, simulated in real time on a CAN interface and
    /// an ALSA playback device (the HIL rig's other end).
    SimNode(sim_node::Args),
}

/// Entry point called by `main.rs`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(_) => {
            logging::init_for_daemon(&cli.log);
        }
        _ => logging::init_stderr(&cli.log),
    }
    let result = match cli.command {
        Command::CheckConfig(a) => check_config::run(&a),
        Command::Analyze(a) => analyze::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Localize(a) => localize::run(&a),
        Command::Run(a) => run::run(&a),
        Command::Ctl(a) => ctl::run(&a),
        Command::Replay(a) => replay::run(&a),
        Command::SimNode(a) => sim_node::run(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("phonotaxis: {e:#}");
            ExitCode::from(exit::classify(&e) as u8)
        }
    }
}
