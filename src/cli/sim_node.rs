//! `phonotaxis sim-node`: the robot's hardware side in real time on real
//! interfaces — the motor drivers and the infrared node on a CAN interface
//! (vcan0), the microphones on an ALSA playback device (the snd-aloop
//! Loopback's playback side), around the simulator's world.
//!
//! Threads: the node loop ([`realtime::run`], 1 kHz absolute deadlines), a
//! CAN receive thread feeding it through a lock-free queue, an ALSA
//! playback thread fed through the in-memory audio link (its blocking
//! writes never stall the node), and this thread reading commands from
//! stdin: `mute-ir`, `unmute-ir`, `mute-audio`, `unmute-audio`,
//! `mute-drivers`, `unmute-drivers`, `garbage N`, `quit` (`--mute-drivers`
//! starts muted). Status goes to stdout as one JSON object per line.

use crate::clock::{Clock, MonotonicClock};
use crate::config::Config;
use crate::daemon::adapters::can::{CanRx, MemoryBus};
use crate::daemon::adapters::can_socket;
use crate::daemon::threads::audio::{AudioBlock, AudioError, AudioSource};
use crate::protocol::can::DeviceCodec;
use crate::sim::{LoopParams, scenario::Scenario};
use crate::simnode::alsa_play::AlsaPlayback;
use crate::simnode::audio_link;
use crate::simnode::node::{HardwareNode, NodeStatus};
use crate::simnode::realtime::{self, NodeControl, Ports};
use anyhow::Context as _;
use std::io::{BufRead as _, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Arguments of `sim-node`.
#[derive(Debug, clap::Args)]
pub struct Args {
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
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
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
    let mut node = HardwareNode::new(&config, &sc, &lp).context("simulated robot")?;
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
    let dev = DeviceCodec::from_config(&config.can)?;
    let filters: Vec<(u32, u32)> = dev
        .receive_filters()
        .as_slice()
        .iter()
        .map(|f| (f.id, f.mask))
        .collect();
    let mut rx = can_socket::open_rx(&iface, &filters, Duration::from_millis(50))
        .with_context(|| format!("CAN interface {iface}"))?;
    let mut tx = can_socket::open_tx(&iface).with_context(|| format!("CAN interface {iface}"))?;
    let a = &config.audio;
    let mut playback = AlsaPlayback::open(
        &args.audio,
        a.format,
        a.rate_hz,
        a.period_frames,
        a.buffer_frames,
    )
    .with_context(|| format!("ALSA playback device {}", args.audio))?;

    let clock: Arc<dyn Clock> = Arc::new(MonotonicClock);
    let control = Arc::new(NodeControl::default());
    control
        .mute_drivers
        .store(args.mute_drivers, Ordering::Relaxed);
    let (mut to_node, from_daemon) = MemoryBus::link(4096, Duration::from_millis(20));
    let period = a.period_frames as usize;
    let (mut feed, mut source) = audio_link::link(a.rate_hz as usize / 2, period, a.rate_hz);

    let can_thread = {
        let (control, clock) = (Arc::clone(&control), Arc::clone(&clock));
        std::thread::Builder::new()
            .name("node-can-rx".into())
            .spawn(move || {
                use crate::daemon::adapters::can::CanTx as _;
                while !control.stop.load(Ordering::Relaxed) {
                    match rx.recv(clock.as_ref()) {
                        Ok(Some((f, _))) => {
                            let _ = to_node.send(&f);
                        }
                        Ok(None) => {}
                        // A bus error frame or a vanished interface: keep going.
                        Err(_) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            })?
    };
    let play_thread = {
        let (control, clock) = (Arc::clone(&control), Arc::clone(&clock));
        std::thread::Builder::new()
            .name("node-playback".into())
            .spawn(move || {
                while !control.stop.load(Ordering::Relaxed) {
                    match source.read(clock.as_ref()) {
                        Ok((AudioBlock::F32(b), _)) => {
                            let _ = playback.write(b);
                        }
                        Ok(_) | Err(AudioError::Again | AudioError::Overrun) => {}
                        Err(_) => return,
                    }
                }
            })?
    };
    let node_thread = {
        let (control, clock) = (Arc::clone(&control), Arc::clone(&clock));
        let can = config.can.clone();
        let every = Duration::from_secs_f64(args.status_every_s);
        std::thread::Builder::new()
            .name("node".into())
            .spawn(move || {
                let mut audio = |b: &[f32], t| feed.push(b, t);
                realtime::run(
                    &mut node,
                    clock.as_ref(),
                    Ports {
                        from_daemon,
                        to_daemon: &mut tx,
                        audio: &mut audio,
                    },
                    &control,
                    &can,
                    every,
                    |s| {
                        let line = status_json(s, &control).to_string();
                        let mut out = std::io::stdout().lock();
                        let _ = writeln!(out, "{line}");
                        let _ = out.flush();
                    },
                );
            })?
    };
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
    control.stop.store(true, Ordering::Relaxed);
    let _ = node_thread.join();
    let _ = can_thread.join();
    let _ = play_thread.join();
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
