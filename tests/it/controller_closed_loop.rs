//! The controller in a closed loop with a minimal world: a unicycle that
//! tracks the setpoints exactly, a point sound source (no occlusion) and
//! wall segments seen by ray-cast infrared sensors. Checks rate invariance
//! (100 Hz against 1 kHz), the approach to r_s and wall avoidance.

use phonotaxis::controller::{
    Controller, ControllerConfig, Inputs, IrMeasurement, Output, RobotConfig, SensorPose,
    SoundInput,
};

type P = (f64, f64);

struct World {
    source: P,
    walls: Vec<(P, P)>,
}

#[derive(Debug, Clone, Copy)]
struct Pose {
    x: f64,
    y: f64,
    th: f64,
}

/// Distance along the ray `o + t·d` (|d| = 1) to the segment `a–b`.
fn ray_segment(o: P, d: P, a: P, b: P) -> Option<f64> {
    let e = (b.0 - a.0, b.1 - a.1);
    let den = d.0 * e.1 - d.1 * e.0;
    if den.abs() < 1e-12 {
        return None;
    }
    let w = (a.0 - o.0, a.1 - o.1);
    let t = (w.0 * e.1 - w.1 * e.0) / den;
    let u = (w.0 * d.1 - w.1 * d.0) / den;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

/// Distance from a point to the segment `a–b`.
fn point_segment(p: P, a: P, b: P) -> f64 {
    let e = (b.0 - a.0, b.1 - a.1);
    let t = (((p.0 - a.0) * e.0 + (p.1 - a.1) * e.1) / (e.0 * e.0 + e.1 * e.1)).clamp(0.0, 1.0);
    let q = (a.0 + t * e.0, a.1 + t * e.1);
    (p.0 - q.0).hypot(p.1 - q.1)
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

fn sense(w: &World, poses: &[SensorPose], r: Pose) -> Inputs {
    let (s, c) = r.th.sin_cos();
    let mut i = Inputs::clear();
    for (k, p) in poses.iter().enumerate() {
        let o = (r.x + c * p.x_m - s * p.y_m, r.y + s * p.x_m + c * p.y_m);
        let d = ((r.th + p.beam_rad).cos(), (r.th + p.beam_rad).sin());
        let hit = w
            .walls
            .iter()
            .filter_map(|&(a, b)| ray_segment(o, d, a, b))
            .fold(f64::INFINITY, f64::min);
        i.ir[k] = if hit.is_finite() {
            IrMeasurement::at(hit)
        } else {
            IrMeasurement::clear()
        };
    }
    let (dx, dy) = (w.source.0 - r.x, w.source.1 - r.y);
    i.sound = SoundInput::fresh(wrap(dy.atan2(dx) - r.th), Some(dx.hypot(dy)));
    i
}

/// Exact unicycle motion at constant (v, ω) for dt.
fn advance(r: Pose, v: f64, w: f64, dt: f64) -> Pose {
    if w.abs() < 1e-9 {
        Pose {
            x: r.x + v * dt * r.th.cos(),
            y: r.y + v * dt * r.th.sin(),
            th: r.th,
        }
    } else {
        let th = r.th + w * dt;
        Pose {
            x: r.x + v / w * (th.sin() - r.th.sin()),
            y: r.y - v / w * (th.cos() - r.th.cos()),
            th,
        }
    }
}

struct Run {
    /// Pose every 10 ms.
    track: Vec<Pose>,
    last: Output,
    min_wall_clearance_m: f64,
}

fn simulate(w: &World, start: Pose, rate_hz: f64, seconds: f64) -> Run {
    let robot = RobotConfig::default();
    let poses: Vec<_> = (0..robot.ir_sensors.len())
        .map(|i| robot.sensor_pose(i).expect("in range"))
        .collect();
    let mut c = Controller::new(&robot, &ControllerConfig::default()).expect("defaults are valid");
    c.arm();
    let dt = 1.0 / rate_hz;
    let steps = (seconds * rate_hz).round() as usize;
    let every = (rate_hz / 100.0).round() as usize;
    let mut r = start;
    let mut track = vec![r];
    let mut last = None;
    let mut clearance = f64::INFINITY;
    for k in 1..=steps {
        let o = c.step(&sense(w, &poses, r), dt);
        r = advance(r, o.v_mps, o.yaw_rate_radps, dt);
        for &(a, b) in &w.walls {
            clearance = clearance.min(point_segment((r.x, r.y), a, b) - robot.body_radius_m);
        }
        if k % every == 0 {
            track.push(r);
        }
        last = Some(o);
    }
    Run {
        track,
        last: last.expect("at least one step"),
        min_wall_clearance_m: clearance,
    }
}

fn max_deviation(a: &Run, b: &Run) -> f64 {
    a.track
        .iter()
        .zip(&b.track)
        .map(|(p, q)| (p.x - q.x).hypot(p.y - q.y))
        .fold(0.0, f64::max)
}

fn open_field() -> World {
    World {
        source: (3.0, 2.0),
        walls: vec![],
    }
}

/// A wall to the right of the direct path: the robot must steer around it.
fn wall_course() -> World {
    World {
        source: (4.0, -0.9),
        walls: vec![((0.6, -0.45), (2.6, -0.45))],
    }
}

const START: Pose = Pose {
    x: 0.0,
    y: 0.0,
    th: 0.0,
};

#[test]
fn trajectory_does_not_depend_on_the_control_rate() {
    for (name, w) in [("open field", open_field()), ("wall", wall_course())] {
        let slow = simulate(&w, START, 100.0, 15.0);
        let fast = simulate(&w, START, 1000.0, 15.0);
        assert_eq!(slow.track.len(), fast.track.len());
        let dev = max_deviation(&slow, &fast);
        assert!(dev < 0.01, "{name}: 100 Hz and 1 kHz differ by {dev} m");
    }
}

#[test]
fn approaches_the_source_to_the_desired_distance_and_stops() {
    let w = open_field();
    let run = simulate(&w, START, 200.0, 40.0);
    let end = run.track.last().expect("track");
    let r = (w.source.0 - end.x).hypot(w.source.1 - end.y);
    assert!(
        (r - 0.5).abs() < 0.02,
        "ends {r} m from the source (r_s = 0.5 m)"
    );
    assert!(run.last.v_mps.abs() < 1e-3 && run.last.yaw_rate_radps.abs() < 1e-3);
    // Facing it.
    let bearing = wrap((w.source.1 - end.y).atan2(w.source.0 - end.x) - end.th);
    assert!(bearing.abs() < 0.02, "{bearing}");
}

#[test]
fn steers_around_a_wall_without_touching_it() {
    let w = wall_course();
    let run = simulate(&w, START, 200.0, 40.0);
    assert!(
        run.min_wall_clearance_m > 0.0,
        "body hit the wall: {}",
        run.min_wall_clearance_m
    );
    let end = run.track.last().expect("track");
    let r = (w.source.0 - end.x).hypot(w.source.1 - end.y);
    assert!(r < 0.6, "did not reach the source: {r} m");
}
