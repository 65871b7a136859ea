//! `phonotaxis run --sim`: the daemon on the built-in simulator.
//!
//! The daemon's real threads, control socket and safety logic run
//! unchanged on the backend of [`in_process`] (an in-memory bus and audio
//! link to a simulated robot stepped in real time). This file only loads
//! the scenario and formats: progress (the truth of the simulated world
//! next to the daemon's state) goes to stderr once a second, then the
//! world's verdict.

use super::run::Args;
use crate::daemon::run::{RunOptions, run as run_daemon};
use crate::daemon::threads::socket::hub::Hub;
use crate::protocol::can::DriverState;
use crate::sim::{LoopParams, Outcome, WorldEnd, scenario::Scenario};
use crate::simnode::in_process;
use crate::simnode::node::{HardwareNode, NodeStatus};
use anyhow::Context as _;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

/// One progress line.
fn progress(s: &NodeStatus, hub: Option<&Arc<Hub>>) -> String {
    let daemon = hub.map_or_else(
        || "starting".to_owned(),
        |h| {
            let c = h.status();
            let bearing = c.estimate.filter(|e| e.valid).map_or_else(
                || "  --  ".to_owned(),
                |e| format!("{:+5.1}°", e.bearing_rad.to_degrees()),
            );
            format!("daemon {:<9} heard {bearing}", c.state.name())
        },
    );
    let wheels = match s.drivers {
        [DriverState::Running, DriverState::Running] => format!(
            "wheels {:+5.1} {:+5.1} rad/s",
            s.command_radps[0], s.command_radps[1]
        ),
        [l, r] if l == r => format!("drivers {l:?}").to_lowercase(),
        [l, r] => format!("drivers {l:?}/{r:?}").to_lowercase(),
    };
    let contact = match (s.contact.now, s.contact.first) {
        (Some(t), _) => format!("  CONTACT: pushing against the {}", t.label()),
        (None, Some((at, t))) => format!(
            "  contacts {} (first: {} at t = {at:.1} s)",
            s.contact.events,
            t.label()
        ),
        (None, None) => String::new(),
    };
    format!(
        "t {:6.1} s  {daemon}  {wheels}  robot at ({:5.2}, {:5.2}) m  speaker {:4.2} m {:+6.1}°  clearance {:4.2} m{contact}",
        s.t_s,
        s.pose[0],
        s.pose[1],
        s.distance_m,
        s.bearing_rad.to_degrees(),
        s.clearance_m,
    )
}

/// The line that announces the world's verdict.
fn verdict_line(end: &WorldEnd) -> String {
    let what = match (end.outcome, end.collided_with) {
        (Outcome::Collision, Some(t)) => format!("collision with the {}", t.label()),
        (Outcome::Success, _) => match end.settled_s {
            Some(at) => format!("settled (at rest from t = {at:.1} s, no contact)"),
            None => "settled".to_owned(),
        },
        (o, _) => o.as_str().to_owned(),
    };
    format!(
        "simulated robot: {what} at t = {:.1} s ({:.2} m from the speaker, {:+.1}°, min clearance {:.3} m)",
        end.time_s, end.final_distance_m, end.final_bearing_deg, end.min_clearance_m
    )
}

/// The exit code of `run --sim`: with `--exit-on-arrival` 0 only for a
/// settled run without contact; a collision (or no verdict) is 1.
fn exit_code(exit_on_arrival: bool, outcome: Option<Outcome>) -> ExitCode {
    match (exit_on_arrival, outcome) {
        (true, Some(Outcome::Success)) | (false, _) => ExitCode::SUCCESS,
        (true, _) => ExitCode::FAILURE,
    }
}

/// Runs the daemon against the simulated robot.
pub(super) fn run(
    args: &Args,
    mut opts: RunOptions,
    shutdown: &Arc<AtomicBool>,
) -> anyhow::Result<ExitCode> {
    let sc = super::simulate::load_scenario(&args.scenario, &opts.config)?;
    let sc = Scenario {
        seed: args.seed,
        ..sc
    };
    let lp = LoopParams::default();
    let node = HardwareNode::new(&opts.config, &sc, &lp).context("simulated robot")?;
    // Eq. 8 needs a reference level: the free-field calibration a user
    // would do with this speaker, unless the config has one.
    let hw = node.hardware();
    opts.config.localizer = hw.calibrated(&opts.config.localizer, &lp);

    let hub: Arc<OnceLock<Arc<Hub>>> = Arc::new(OnceLock::new());
    let verdict: Arc<Mutex<Option<Outcome>>> = Arc::new(Mutex::new(None));
    let exit_on_arrival = args.exit_on_arrival;
    let on_status = {
        let (hub, verdict, shutdown) =
            (Arc::clone(&hub), Arc::clone(&verdict), Arc::clone(shutdown));
        let mut reported = false;
        move |s: &NodeStatus| {
            eprintln!("{}", progress(s, hub.get()));
            if let (Some(end), false) = (s.end, reported) {
                reported = true;
                eprintln!("{}", verdict_line(&end));
                if let Ok(mut v) = verdict.lock() {
                    *v = Some(end.outcome);
                }
                if exit_on_arrival {
                    shutdown.store(true, Ordering::Relaxed);
                }
            }
        }
    };
    let clock = Arc::clone(&opts.clock);
    let (backend, robot) =
        in_process::start(node, &opts.config, clock, Duration::from_secs(1), on_status)?;
    tracing::info!(
        scenario = %args.scenario,
        seed = args.seed,
        socket = %opts.config.socket.path,
        "starting on the simulator; try: phonotaxis ctl --socket {} start",
        opts.config.socket.path
    );
    let hub_slot = Arc::clone(&hub);
    let result = run_daemon(&opts, backend, shutdown, move |h, _| {
        let _ = hub_slot.set(Arc::clone(h));
    });
    robot.stop();
    result?;
    let outcome = verdict.lock().ok().and_then(|v| *v);
    Ok(exit_code(exit_on_arrival, outcome))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_on_arrival_is_0_only_when_settled() {
        assert_eq!(exit_code(true, Some(Outcome::Success)), ExitCode::SUCCESS);
        assert_eq!(exit_code(true, Some(Outcome::Collision)), ExitCode::FAILURE);
        assert_eq!(exit_code(true, Some(Outcome::Timeout)), ExitCode::FAILURE);
        assert_eq!(exit_code(true, None), ExitCode::FAILURE);
        assert_eq!(
            exit_code(false, Some(Outcome::Collision)),
            ExitCode::SUCCESS
        );
    }
}
