//! `phonotaxis run`: the daemon, on real hardware (SocketCAN + ALSA) or on
//! the built-in simulator (`--sim`).

use super::paths;
use crate::clock::MonotonicClock;
use crate::config::Config;
use crate::daemon::adapters::audio_alsa::AlsaCapture;
use crate::daemon::adapters::can::{CanRx, CanTx};
use crate::daemon::adapters::can_socket;
use crate::daemon::adapters::notify::Notifier;
use crate::daemon::run::{Backend, RunOptions, run as run_daemon};
use crate::daemon::threads::audio::AudioSource;
use crate::protocol::can::CanProfile;
use anyhow::Context as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Arguments of `run`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
    /// Configuration file (default: /etc/phonotaxis/phonotaxis.toml if it
    /// exists, else the shipped configuration: the improved pilot with the
    /// safety governor, as in config/phonotaxis.toml).
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Run on the built-in simulator instead of CAN and ALSA: same threads,
    /// socket and safety logic, in real time, no hardware, no root.
    #[arg(long)]
    pub sim: bool,
    /// Scenario for `--sim` (a built-in name or a TOML file).
    #[arg(long, requires = "sim", default_value = "table2-none-p1-s45")]
    pub scenario: String,
    /// Seed of the simulated world's noise (`--sim`).
    #[arg(long, requires = "sim", default_value_t = 1)]
    pub seed: u64,
    /// With `--sim`: exit (0) once the robot has reached the speaker, or
    /// (1) after a collision or the scenario's timeout.
    #[arg(long, requires = "sim")]
    pub exit_on_arrival: bool,
    /// Control socket path (overrides `[socket] path`).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Arm the wheels at launch (overrides `[daemon] autostart`).
    #[arg(long)]
    pub autostart: bool,
    /// Record the run to this MCAP file (overrides `[telemetry] record`;
    /// docs/recording.md).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// Loads the configuration and applies the command-line overrides.
fn load(args: &Args) -> anyhow::Result<(Config, Option<PathBuf>)> {
    let path = paths::config_file(args.config.as_deref());
    let mut config = match &path {
        Some(p) => Config::from_file(p)?,
        None => Config::shipped(),
    };
    if let Some(s) = &args.socket {
        config.socket.path = s.display().to_string();
    } else if args.sim && config.socket == crate::config::SocketConfig::default() {
        // Without root /run/phonotaxis is not ours: use the user's runtime dir.
        config.socket.path = paths::user_socket().display().to_string();
    }
    if args.autostart {
        config.daemon.autostart = true;
    }
    if let Some(r) = &args.record {
        config.telemetry.record = r.display().to_string();
    }
    let errors = config.check();
    if !errors.is_empty() {
        anyhow::bail!(
            "invalid configuration after command-line overrides: {}",
            crate::config::join_field_errors(&errors)
        );
    }
    Ok((config, path))
}

fn hardware_backend(config: &Config) -> anyhow::Result<Backend> {
    let profile = CanProfile::from_config(&config.can)?;
    let filters: Vec<(u32, u32)> = profile
        .receive_filters()
        .as_slice()
        .iter()
        .map(|f| (f.id, f.mask))
        .collect();
    let iface = config.can.interface.clone();
    let audio_cfg = config.audio.clone();
    let emergency = can_socket::open_tx(&iface)
        .ok()
        .map(|t| Box::new(t) as Box<dyn CanTx>);
    Ok(Backend {
        open_audio: Box::new(move || {
            AlsaCapture::open(&audio_cfg).map(|a| Box::new(a) as Box<dyn AudioSource>)
        }),
        open_can: Box::new(move || {
            let rx = can_socket::open_rx(&iface, &filters, Duration::from_millis(50))?;
            let tx = can_socket::open_tx(&iface)?;
            Ok((
                Box::new(rx) as Box<dyn CanRx>,
                Box::new(tx) as Box<dyn CanTx>,
            ))
        }),
        emergency_tx: emergency,
    })
}

/// Runs the daemon until SIGTERM/SIGINT.
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (config, path) = load(args)?;
    let notifier = Arc::new(Notifier::from_env().context("systemd notify socket")?);
    let shutdown = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        config: config.clone(),
        config_path: path,
        clock: Arc::new(MonotonicClock),
        notifier,
    };
    if args.sim {
        return super::run_sim::run(args, opts, &shutdown);
    }
    let backend = hardware_backend(&config)?;
    tracing::info!(
        can = %config.can.interface,
        audio = %config.audio.device,
        rate_hz = config.control.rate_hz,
        "starting on hardware"
    );
    run_daemon(&opts, backend, &shutdown, |_, _| {})?;
    Ok(ExitCode::SUCCESS)
}
