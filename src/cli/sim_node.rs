//! `phonotaxis sim-node`: the robot's hardware side in real time on real
//! interfaces (the motor drivers and the infrared node on vcan0, the
//! microphones on an ALSA playback device), around the simulator's world.
//!
//! The threads are [`on_interfaces`]'s; this thread reads commands from
//! stdin: `mute-ir`, `unmute-ir`, `mute-audio`, `unmute-audio`,
//! `mute-drivers`, `unmute-drivers`, `garbage N`, `quit` (`--mute-drivers`
//! starts muted). Status goes to stdout as one JSON object per line.

use crate::clock::{Clock, MonotonicClock};
use crate::config::Config;
use crate::sim::{LoopParams, scenario::Scenario};
use crate::simnode::node::{HardwareNode, NodeStatus};
use crate::simnode::on_interfaces;
use crate::simnode::realtime::NodeControl;
use anyhow::Context as _;
use std::io::{BufRead as _, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Arguments of `sim-node`.
#[derive(Debug, clap::Args)]
pub(super) struct Args {
    /// The daemon's configuration file (robot, CAN ids and rates, audio
    /// format); default: the shipped configuration (config/phonotaxis.toml).
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Scenario (a built-in name or a TOML file).
    #[arg(long, default_value = "table2-none-p1-s45")]
    pub scenario: String,
    /// Seed of the simulated world's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// CAN interface (default: `[can] interface`).
    #[arg(long)]
    pub can: Option<String>,
    /// ALSA playback device for the microphone signals.
    #[arg(long, default_value = "hw:Loopback,0,0")]
    pub audio: String,
    /// Seconds between status lines on stdout.
    #[arg(long, default_value_t = 0.5)]
    pub status_every_s: f64,
    /// Start with the drivers muted (as after `mute-drivers`): other drives
    /// answer on the bus under the same node ids (a real drive, or the
    /// Python CANopen drives of tests/canopen/cia402_peer.py). The emulated
    /// drives still hear every command and move the simulated world by it;
    /// they send nothing. `unmute-drivers` lets them speak.
    #[arg(long)]
    pub mute_drivers: bool,
    /// Print the `[localizer] reference_level_db` the daemon needs for this
    /// scenario's speaker (eq. 8's free-field calibration) and exit.
    #[arg(long)]
    pub print_calibration: bool,
}

fn status_json(s: &NodeStatus, c: &NodeControl) -> serde_json::Value {
    serde_json::json!({
        "t_s": s.t_s,
        "x_m": s.pose[0],
        "y_m": s.pose[1],
        "heading_rad": s.pose[2],
        "distance_m": s.distance_m,
        "bearing_deg": s.bearing_rad.to_degrees(),
        "clearance_m": s.clearance_m,
        "drivers": [format!("{:?}", s.drivers[0]).to_lowercase(), format!("{:?}", s.drivers[1]).to_lowercase()],
        "command_radps": s.command_radps,
        "rejected_frames": s.rejected_frames,
        "sent_frames": s.sent_frames,
        "tx_errors": c.tx_errors.get(),
        "slips": c.slips.get(),
        "outcome": s.end.map(|e| e.outcome.as_str()),
        "end_time_s": s.end.map(|e| e.time_s),
        "collided_with": s.end.and_then(|e| e.collided_with).map(|t| t.label()),
        "settled_s": s.end.and_then(|e| e.settled_s),
        "contact": s.contact.now.map(|t| t.label()),
        "contacts": s.contact.events,
        "first_contact": s.contact.first.map(|(t, what)| serde_json::json!({"t_s": t, "with": what.label()})),
    })
}

/// Applies one stdin command; false for `quit`.
fn command(line: &str, c: &NodeControl) -> Result<bool, String> {
    let mut words = line.split_whitespace();
    let set = |flag: &std::sync::atomic::AtomicBool, v: bool| flag.store(v, Ordering::Relaxed);
    match (words.next(), words.next()) {
        (None, _) => {}
        (Some("mute-ir"), None) => set(&c.mute_ir, true),
        (Some("unmute-ir"), None) => set(&c.mute_ir, false),
        (Some("mute-audio"), None) => set(&c.mute_audio, true),
        (Some("unmute-audio"), None) => set(&c.mute_audio, false),
        (Some("mute-drivers"), None) => set(&c.mute_drivers, true),
        (Some("unmute-drivers"), None) => set(&c.mute_drivers, false),
        (Some("garbage"), Some(n)) => {
            let n: u32 = n
                .parse()
                .map_err(|_| format!("garbage: `{n}` is not a count"))?;
            c.garbage.fetch_add(n, Ordering::Relaxed);
        }
        (Some("quit"), None) => return Ok(false),
        _ => return Err(format!("unknown command `{line}`")),
    }
    Ok(true)
}

/// Runs the simulated hardware until `quit` or the end of stdin.
pub(super) fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut config = match &args.config {
        Some(p) => Config::from_file(p)?,
        None => Config::shipped(),
    };
    if let Some(i) = &args.can {
        config.can.interface.clone_from(i);
    }
    let sc = super::simulate::load_scenario(&args.scenario, &config)?;
    let sc = Scenario {
        seed: args.seed,
        ..sc
    };
    let lp = LoopParams::default();
    let node = HardwareNode::new(&config, &sc, &lp).context("simulated robot")?;
    if args.print_calibration {
        let hw = node.hardware();
        let c = hw.calibrated(&config.localizer, &lp);
        println!("{}", c.reference_level_db.unwrap_or(f64::NAN));
        return Ok(ExitCode::SUCCESS);
    }
    if !(args.status_every_s.is_finite() && args.status_every_s > 0.0) {
        anyhow::bail!("--status-every-s must be a positive number of seconds");
    }
    let iface = config.can.interface.clone();
    let clock: Arc<dyn Clock> = Arc::new(MonotonicClock);
    let control = Arc::new(NodeControl::default());
    control
        .mute_drivers
        .store(args.mute_drivers, Ordering::Relaxed);
    let every = Duration::from_secs_f64(args.status_every_s);
    let status_control = Arc::clone(&control);
    let threads = on_interfaces::start(
        node,
        &config,
        &args.audio,
        &control,
        &clock,
        every,
        move |s| {
            let line = status_json(s, &status_control).to_string();
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{line}");
            let _ = out.flush();
        },
    )?;
    eprintln!(
        "sim-node: {} on {iface}, microphones on {}",
        args.scenario, args.audio
    );
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        match command(line.trim(), &control) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => eprintln!("sim-node: {e}"),
        }
    }
    threads.stop();
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stdin_commands_set_the_injections_and_reject_nonsense() {
        let c = NodeControl::default();
        assert_eq!(command("mute-ir", &c), Ok(true));
        assert!(c.mute_ir.load(Ordering::Relaxed));
        assert_eq!(command("unmute-ir", &c), Ok(true));
        assert!(!c.mute_ir.load(Ordering::Relaxed));
        assert_eq!(command("garbage 7", &c), Ok(true));
        assert_eq!(c.garbage.load(Ordering::Relaxed), 7);
        assert!(command("garbage seven", &c).is_err());
        assert!(command("fly", &c).is_err());
        assert!(command("mute-ir now", &c).is_err());
        assert_eq!(command("quit", &c), Ok(false));
    }
}
