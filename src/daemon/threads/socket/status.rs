//! The JSON bodies of `status` replies and telemetry lines.

use crate::daemon::logic::control::ControlStatus;
use crate::daemon::threads::stats::Stats;
use serde_json::{Map, Value as Json, json};
use std::sync::atomic::Ordering;

fn num(x: f64) -> Json {
    serde_json::Number::from_f64(x).map_or(Json::Null, Json::Number)
}

fn opt(x: Option<f64>) -> Json {
    x.map_or(Json::Null, num)
}

fn us(d: Option<std::time::Duration>) -> Json {
    d.map_or(Json::Null, |d| num(d.as_secs_f64() * 1e6))
}

/// The bearing-only source estimate (`[pilot.source_track]`), beside eq.
/// 8's `sound.distance_m`: null while off or not yet initialised. The
/// position and covariance are in the odometry frame; range, its σ and the
/// bearing are seen from this tick's pose.
fn source_track(s: &ControlStatus) -> Json {
    let Some(v) = s.source else {
        return Json::Null;
    };
    let c = v.cov_m2;
    json!({
        "x_m": num(v.x_m),
        "y_m": num(v.y_m),
        "cov_m2": [[num(c[0][0]), num(c[0][1])], [num(c[1][0]), num(c[1][1])]],
        "range_m": num(v.range_m),
        "range_sigma_m": num(v.range_sigma_m),
        "bearing_deg": num(v.bearing_rad.to_degrees()),
        "front_probability": num(v.front_probability),
        "mode_probability": num(v.mode_probability),
        "range_observable": v.range_observable,
        "hops": v.hops,
        "reinits": v.reinits,
    })
}

/// The compact state part, shared by `status` and telemetry.
fn state_fields(s: &ControlStatus, out: &mut Map<String, Json>) {
    out.insert("state".into(), json!(s.state.name()));
    let reason: Vec<&str> = s.latched.names().collect();
    out.insert(
        "fault".into(),
        if reason.is_empty() {
            Json::Null
        } else {
            json!(reason.join(", "))
        },
    );
    out.insert(
        "active_faults".into(),
        json!(s.active.names().collect::<Vec<_>>()),
    );
    let e = s.estimate;
    out.insert(
        "sound".into(),
        json!({
            "bearing_deg": e.map_or(Json::Null, |e| num(e.bearing_rad.to_degrees())),
            "distance_m": opt(e.and_then(|e| e.distance_m)),
            "level_db": e.map_or(Json::Null, |e| num(e.level_db)),
            "direct_fraction": e.map_or(Json::Null, |e| num(e.direct_fraction)),
            "direct_level_db": e.map_or(Json::Null, |e| num(e.direct_level_db())),
            "confidence": e.map_or(Json::Null, |e| num(e.confidence)),
            "valid": e.is_some_and(|e| e.valid),
            "age_s": if e.is_some() { num(s.sound.age_s) } else { Json::Null },
        }),
    );
    out.insert("source_track".into(), source_track(s));
    out.insert(
        "wheels".into(),
        json!({
            "desired_radps": [num(s.desired_radps[0]), num(s.desired_radps[1])],
            "measured_radps": [opt(s.measured_radps[0]), opt(s.measured_radps[1])],
            "v_mps": num(s.v_mps),
            "yaw_rate_radps": num(s.yaw_rate_radps),
        }),
    );
    out.insert(
        "safety".into(),
        json!({
            "enabled": s.safety.enabled,
            "limiting": s.safety.limited,
            "interventions": s.safety.interventions,
            "v_max_mps": opt(s.safety.v_max_mps),
        }),
    );
}

/// The body of a `status` reply.
pub(crate) fn status_json(
    s: &ControlStatus,
    stats: &Stats,
    rate_hz: f64,
    uptime_s: f64,
) -> Map<String, Json> {
    let mut m = Map::new();
    state_fields(s, &mut m);
    m.insert("autostart_pending".into(), json!(s.autostart_pending));
    m.insert(
        "sensor_ages_s".into(),
        json!({
            "infrared": opt(s.ir_age_s),
            "encoder_left": opt(s.encoder_age_s[0]),
            "encoder_right": opt(s.encoder_age_s[1]),
            "heartbeat_left": opt(s.heartbeat_age_s[0]),
            "heartbeat_right": opt(s.heartbeat_age_s[1]),
        }),
    );
    let lat = stats.control.lateness.snapshot();
    m.insert(
        "loop".into(),
        json!({
            "rate_hz": num(rate_hz),
            "ticks": stats.control.ticks.get(),
            "overruns": stats.control.overruns.get(),
            "missed_deadlines": stats.control.missed.get(),
            "lateness_p50_us": us(lat.quantile_upper(0.5)),
            "lateness_p99_us": us(lat.quantile_upper(0.99)),
            "lateness_max_us": num(lat.max_ns as f64 / 1e3),
            "sensor_to_setpoint_p99_us": us(stats.control.sensor_to_setpoint.snapshot().quantile_upper(0.99)),
            "sensor_to_setpoint_max_us": num(stats.control.sensor_to_setpoint.snapshot().max_ns as f64 / 1e3),
            "sched_fifo": stats.rt.fifo.load(Ordering::Relaxed),
            "memory_locked": stats.rt.memory_locked.load(Ordering::Relaxed),
        }),
    );
    m.insert(
        "can".into(),
        json!({
            "bus": format!("{:?}", s.bus),
            "frames_rx": stats.can.frames.get(),
            "frames_rejected": s.can_rejected,
            "frames_ignored": s.can_ignored,
            "last_rejection": s.last_rejection.map_or(Json::Null, |(id, e)| json!(format!("{id:#x}: {e}"))),
            "error_frames": stats.can.error_frames.get(),
            "opens": stats.can.opens.get(),
            "tx_frames": stats.control.tx_frames.get(),
            "tx_dropped": stats.control.tx_dropped.get(),
            "tx_errors": stats.control.tx_errors.get(),
            "tx_not_open": stats.control.tx_not_open.get(),
            "emcy": s.emcy.map(|e| json!({
                "count": e.count,
                "error_code": e.last.map(|l| l.0),
                "error_register": e.last.map(|l| l.1),
                "manufacturer": e.last.map(|l| l.2),
            })),
            "boot_failure": s.boot_failure.map(|e| e.to_string()),
        }),
    );
    m.insert(
        "audio".into(),
        json!({
            "state": stats.audio.state().name(),
            "periods": stats.audio.periods.get(),
            "overruns": stats.audio.overruns.get(),
            "opens": stats.audio.opens.get(),
        }),
    );
    m.insert(
        "record".into(),
        crate::record::recorder::status_json(&stats.record),
    );
    m.insert(
        "socket".into(),
        json!({
            "connections": stats.socket.connections.get(),
            "refused": stats.socket.refused.get(),
            "bad_requests": stats.socket.bad_requests.get(),
            "slow_clients": stats.socket.slow_clients.get(),
            "idle_dropped": stats.socket.idle_dropped.get(),
        }),
    );
    m.insert("uptime_s".into(), num(uptime_s));
    m
}

/// The body of one telemetry line.
pub(crate) fn telemetry_json(s: &ControlStatus) -> Map<String, Json> {
    let mut m = Map::new();
    m.insert("t_s".into(), num(s.t.as_secs_f64()));
    state_fields(s, &mut m);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SafetyStatus;

    #[test]
    fn status_and_telemetry_show_the_governor() {
        let s = ControlStatus {
            safety: SafetyStatus {
                enabled: true,
                limited: true,
                interventions: 42,
                v_max_mps: Some(0.12),
            },
            ..ControlStatus::default()
        };
        let t = telemetry_json(&s);
        assert_eq!(t["safety"]["interventions"], json!(42));
        assert_eq!(t["safety"]["limiting"], json!(true));
        assert_eq!(t["safety"]["enabled"], json!(true));
        assert_eq!(t["safety"]["v_max_mps"], json!(0.12));
        let off = telemetry_json(&ControlStatus::default());
        assert_eq!(off["safety"]["v_max_mps"], Json::Null);
        assert_eq!(off["safety"]["interventions"], json!(0));
    }

    #[test]
    fn status_and_telemetry_show_the_source_estimate_beside_eq_8() {
        use crate::pilot::source_track::SourceView;
        let view = SourceView {
            x_m: 2.0,
            y_m: -1.0,
            cov_m2: [[0.04, 0.01], [0.01, 0.09]],
            range_m: 2.5,
            range_sigma_m: 0.2,
            bearing_rad: -0.5,
            mode_probability: 0.9,
            front_probability: 0.8,
            range_observable: true,
            hops: 17,
            reinits: 1,
        };
        let s = ControlStatus {
            source: Some(view),
            ..ControlStatus::default()
        };
        let t = telemetry_json(&s);
        let v = &t["source_track"];
        assert_eq!(v["x_m"], json!(2.0));
        assert_eq!(v["y_m"], json!(-1.0));
        assert_eq!(v["cov_m2"], json!([[0.04, 0.01], [0.01, 0.09]]));
        assert_eq!(v["range_m"], json!(2.5));
        assert_eq!(v["range_sigma_m"], json!(0.2));
        assert_eq!(v["bearing_deg"], json!((-0.5f64).to_degrees()));
        assert_eq!(v["front_probability"], json!(0.8));
        assert_eq!(v["range_observable"], json!(true));
        assert_eq!(v["hops"], json!(17));
        assert_eq!(v["reinits"], json!(1));
        // eq. 8's distance stays where it was.
        assert!(t["sound"].get("distance_m").is_some());
        let m = status_json(&s, &Stats::default(), 200.0, 1.0);
        assert_eq!(m["source_track"], *v);
        let off = telemetry_json(&ControlStatus::default());
        assert_eq!(off["source_track"], Json::Null);
    }
}
