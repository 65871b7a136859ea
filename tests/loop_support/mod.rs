//! Shared by the in-process drive-link tests (protocol_odrive_loop,
//! protocol_cia402_loop, protocol_cia402_peer): one control tick of the
//! daemon's core on the hub's snapshot and a sound estimate that is the
//! world's truth (what is under test is the drive link, not the localizer).

#![allow(dead_code)]

use phonotaxis::clock::Time;
use phonotaxis::daemon::logic::control::{ControlCore, TickIn, TickOut};
use phonotaxis::daemon::logic::sensors::SensorHub;
use phonotaxis::daemon::logic::state::{Faults, OperatorCommand, RunState};
use phonotaxis::localize::Estimate;

/// A valid estimate of a source at `bearing_rad` and `distance_m`.
pub fn truth(now: Time, bearing_rad: f64, distance_m: f64) -> Estimate {
    Estimate {
        t: now,
        itd_s: 0.0,
        bearing_rad,
        level_db: -30.0,
        distance_m: Some(distance_m),
        confidence: 0.9,
        coherence: 0.9,
        direct_fraction: 1.0,
        valid: true,
        invalid_reason: None,
    }
}

/// One tick at `now` on `hub`'s snapshot and the truth of a source at
/// `bearing_rad`, `distance_m`; `cmd` is applied first. Its reply, if any,
/// goes to `reply` as text.
pub fn tick(
    core: &mut ControlCore,
    hub: &SensorHub,
    now: Time,
    (bearing_rad, distance_m): (f64, f64),
    cmd: Option<OperatorCommand>,
    reply: &mut Option<Result<RunState, String>>,
) -> TickOut {
    let e = truth(now, bearing_rad, distance_m);
    let snap = *hub.snapshot();
    let out = core.tick(TickIn {
        now,
        sensors: &snap,
        estimate: Some(&e),
        command: cmd,
        tx_failed: false,
        extra_faults: Faults::NONE,
    });
    if let Some(r) = out.reply {
        *reply = Some(r.map_err(|e| e.to_string()));
    }
    out
}

/// Where a boot of `nodes` stands: `Some(Ok)` when all are operational,
/// `Some(Err)` with the first failure, `None` while in progress.
pub fn boot_verdict(
    nodes: &[phonotaxis::protocol::can::cia402::boot::BootNode],
) -> Option<Result<(), String>> {
    use phonotaxis::protocol::can::cia402::boot::BootStatus;
    if nodes.iter().all(|n| n.status() == BootStatus::Operational) {
        return Some(Ok(()));
    }
    nodes.iter().find_map(|n| match n.status() {
        BootStatus::Failed(e) => Some(Err(e.to_string())),
        _ => None,
    })
}
