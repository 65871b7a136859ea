//! Plots of a closed-loop run: the trajectory over the map, and the time
//! series of the paper's Figs. 8–10 (level difference, ITD, desired and
//! actual wheel speeds, motor voltages) plus the bearing.
//!
//! Purpose: `phonotaxis simulate --plot DIR`. Drawing goes through the
//! shared [`crate::plot`] helper (PNG or SVG by the file extension).
//!
//! Invariants: I/O only in [`crate::plot::render`]; empty or non-finite
//! data give empty series, never a panic.

use super::geometry::Vec2;
use super::record::TraceSample;
use super::world::{ObstacleKind, World};
use crate::plot::{self, Legend, Panel, PlotError, Series, Style};
use std::path::Path;

/// What the trajectory plot shows besides the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MapStyle {
    /// The robot's body radius, m (start and end circles).
    pub body_radius_m: f64,
    /// The keep distance r_s, m (a ring round the speaker).
    pub r_s_m: f64,
    /// Tolerance of the settled distance, m (two more rings).
    pub tolerance_m: f64,
}

fn circle(c: Vec2, r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 72.0;
            (c.x + r * a.cos(), c.y + r * a.sin())
        })
        .collect()
}

fn closed(vs: &[Vec2]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = vs.iter().map(|v| (v.x, v.y)).collect();
    if let Some(&first) = p.first() {
        p.push(first);
    }
    p
}

/// Points every `step_m` along the closed outline `vs` (a dotted line).
fn dotted(vs: &[Vec2], step_m: f64) -> Vec<(f64, f64)> {
    let mut p = Vec::new();
    for (i, &a) in vs.iter().enumerate() {
        let b = vs[(i + 1) % vs.len()];
        let n = (a.dist(b) / step_m).ceil().max(1.0) as usize;
        for k in 0..n {
            let f = k as f64 / n as f64;
            p.push((a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)));
        }
    }
    p
}

/// Positions at every whole multiple of `every_s` seconds after the start.
fn time_marks(trace: &[TraceSample], every_s: f64) -> Vec<(f64, f64)> {
    let mut next = every_s;
    let mut p = Vec::new();
    for s in trace {
        if s.t_s >= next {
            p.push((s.x_m, s.y_m));
            next += every_s;
        }
    }
    p
}

/// The map's ranges: the room (and the path, should it leave it) with a
/// margin, and free space right of it for the legend.
fn map_ranges(walls: &[(f64, f64)], route: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = x;
    for &(px, py) in walls.iter().chain(route) {
        if px.is_finite() && py.is_finite() {
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
    }
    if !(x.0 < x.1 && y.0 < y.1) {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let m = 0.05 * (x.1 - x.0).max(y.1 - y.0);
    ((x.0 - m, x.1 + m + 0.45 * (x.1 - x.0)), (y.0 - m, y.1 + m))
}

fn heading_tick(s: &TraceSample, len: f64) -> Vec<(f64, f64)> {
    vec![
        (s.x_m, s.y_m),
        (
            s.x_m + len * s.heading_rad.cos(),
            s.y_m + len * s.heading_rad.sin(),
        ),
    ]
}

/// Draws the room, the obstacles, the speaker with its target rings, the
/// robot's path and — with `[map]` on — the occupied cells of its map at
/// the end (`map_cells`, world frame) into `path` (`.png` or `.svg`).
pub(crate) fn write_trajectory(
    path: &Path,
    title: &str,
    world: &World,
    trace: &[TraceSample],
    map_cells: &[(f64, f64)],
    style: &MapStyle,
) -> Result<(), PlotError> {
    let walls = closed(world.room().vertices());
    let user = world.user_obstacles();
    let low: Vec<Vec<(f64, f64)>> = user
        .iter()
        .filter(|o| o.kind == ObstacleKind::Low)
        .map(|o| dotted(o.polygon.vertices(), 0.025))
        .collect();
    let high: Vec<Vec<(f64, f64)>> = user
        .iter()
        .filter(|o| o.kind == ObstacleKind::High)
        .map(|o| closed(o.polygon.vertices()))
        .collect();
    let spk = world.speaker();
    let speaker = [(spk.position.x, spk.position.y)];
    let speaker_body = circle(spk.position, spk.body_radius_m.max(0.02));
    let ring = circle(spk.position, style.r_s_m);
    let ring_in = circle(spk.position, (style.r_s_m - style.tolerance_m).max(0.0));
    let ring_out = circle(spk.position, style.r_s_m + style.tolerance_m);
    let route: Vec<(f64, f64)> = trace.iter().map(|s| (s.x_m, s.y_m)).collect();
    let marks = time_marks(trace, 5.0);
    let (x_range, y_range) = map_ranges(&walls, &route);
    let (start, end) = match (trace.first(), trace.last()) {
        (Some(a), Some(b)) => (
            (
                circle(Vec2::new(a.x_m, a.y_m), style.body_radius_m),
                heading_tick(a, style.body_radius_m),
            ),
            (
                circle(Vec2::new(b.x_m, b.y_m), style.body_radius_m),
                heading_tick(b, style.body_radius_m),
            ),
        ),
        _ => ((Vec::new(), Vec::new()), (Vec::new(), Vec::new())),
    };
    let mut series = vec![Series::new("walls", &walls, Style::Line(3), 7)];
    if !map_cells.is_empty() {
        series.push(Series::new(
            "robot's map at the end: occupied cells",
            map_cells,
            Style::Dots(2),
            7,
        ));
    }
    for (i, o) in low.iter().enumerate() {
        series.push(Series {
            label: if i == 0 {
                "low obstacle (blocks motion, IR)"
            } else {
                ""
            },
            points: o,
            style: Style::Dots(2),
            color: 5,
        });
    }
    for (i, o) in high.iter().enumerate() {
        series.push(Series {
            label: if i == 0 {
                "high obstacle (blocks sound too)"
            } else {
                ""
            },
            points: o,
            style: Style::Line(5),
            color: 4,
        });
    }
    series.extend([
        Series::new("", &speaker_body, Style::Line(2), 1),
        Series::new("speaker", &speaker, Style::Dots(5), 1),
        Series::new("r_s ± tolerance (settled band)", &ring, Style::Line(1), 6),
        Series::new("", &ring_in, Style::Line(1), 6),
        Series::new("", &ring_out, Style::Line(1), 6),
        Series::new("robot path", &route, Style::Line(2), 0),
        Series::new("every 5 s", &marks, Style::Dots(4), 0),
        Series::new("start pose (body, heading)", &start.0, Style::Line(2), 2),
        Series::new("", &start.1, Style::Line(3), 2),
        Series::new("end pose", &end.0, Style::Line(2), 3),
        Series::new("", &end.1, Style::Line(2), 3),
    ]);
    let panel = Panel {
        title,
        x_label: "x [m]",
        y_label: "y [m]",
        x_range: Some(x_range),
        y_range: Some(y_range),
        equal_aspect: true,
        legend: Legend::UpperRight,
        series,
    };
    plot::render(path, &[panel], 1, (1150, 860))
}

/// Draws the time series (Figs. 8–10, the source distance by the level
/// and by the bearing-only estimator, the bearing, and the wheels'
/// tracking error) into `path`.
/// `mic_spacing_m` and `speed_of_sound_mps` give the far-field ITD of the
/// true bearing for comparison.
pub(crate) fn write_time_series(
    path: &Path,
    title: &str,
    trace: &[TraceSample],
    r_s_m: f64,
    mic_spacing_m: f64,
    speed_of_sound_mps: f64,
) -> Result<(), PlotError> {
    let pts = |f: &dyn Fn(&TraceSample) -> f64| -> Vec<(f64, f64)> {
        trace.iter().map(|s| (s.t_s, f(s))).collect()
    };
    let ld = pts(&|s| s.level_difference_db);
    let ld_true = pts(&|s| 20.0 * (s.true_distance_m / r_s_m).log10());
    let r_level = pts(&|s| s.distance_m);
    let r_track = pts(&|s| s.track_range_m);
    let r_band = [-1.0, 1.0].map(|k| pts(&|s| s.track_range_m + k * s.track_range_sigma_m));
    let r_true = pts(&|s| s.true_distance_m);
    let itd = pts(&|s| s.itd_s * 1e3);
    let itd_true = pts(&|s| mic_spacing_m * s.true_bearing_rad.sin() / speed_of_sound_mps * 1e3);
    let psi = pts(&|s| {
        if s.estimate_valid {
            s.bearing_rad.to_degrees()
        } else {
            f64::NAN
        }
    });
    let used = pts(&|s| s.bearing_used_rad.to_degrees());
    let truth = pts(&|s| s.true_bearing_rad.to_degrees());
    let wd = [pts(&|s| s.desired_radps[0]), pts(&|s| s.desired_radps[1])];
    let wa = [pts(&|s| s.actual_radps[0]), pts(&|s| s.actual_radps[1])];
    let err = [
        pts(&|s| s.desired_radps[0] - s.actual_radps[0]),
        pts(&|s| s.desired_radps[1] - s.actual_radps[1]),
    ];
    let volts = [pts(&|s| s.voltage_v[0]), pts(&|s| s.voltage_v[1])];
    let line = |label, points, color| Series::new(label, points, Style::Line(2), color);
    let wide = |label, points, color| Series::new(label, points, Style::Line(3), color);
    let thin = |label, points, color| Series::new(label, points, Style::Line(1), color);
    let caption_ld = format!("{title}: level difference l_d (eq. 8)");
    let panels = [
        Panel {
            title: &caption_ld,
            x_label: "t [s]",
            y_label: "l_d [dB]",
            series: vec![
                line("from the level (r_d)", &ld, 0),
                thin("true distance", &ld_true, 7),
            ],
            ..Panel::default()
        },
        Panel {
            title: "distance to the source: the level (eq. 8) and the bearings with odometry",
            x_label: "t [s]",
            y_label: "distance [m]",
            series: vec![
                line("from the level (r_d, eq. 8)", &r_level, 0),
                line("bearing-only estimate", &r_track, 3),
                thin("its ±1σ", &r_band[0], 4),
                thin("", &r_band[1], 4),
                thin("true", &r_true, 7),
            ],
            ..Panel::default()
        },
        Panel {
            title: "interaural time difference t_l",
            x_label: "t [s]",
            y_label: "ITD t_l [ms]",
            series: vec![
                Series::new("estimated", &itd, Style::Dots(1), 0),
                thin("far field, true bearing", &itd_true, 7),
            ],
            ..Panel::default()
        },
        Panel {
            title: "bearing of the sound",
            x_label: "t [s]",
            y_label: "bearing [deg]",
            series: vec![
                Series::new("estimated ψ (valid)", &psi, Style::Dots(1), 0),
                thin("given to the controller", &used, 3),
                thin("true", &truth, 7),
            ],
            ..Panel::default()
        },
        Panel {
            title: "wheel angular velocities: desired (reference model) and actual",
            x_label: "t [s]",
            y_label: "wheel speed [rad/s]",
            legend: Legend::LowerRight,
            series: vec![
                wide("desired left", &wd[0], 0),
                wide("desired right", &wd[1], 1),
                thin("actual (left, right)", &wa[0], 7),
                thin("", &wa[1], 7),
            ],
            ..Panel::default()
        },
        Panel {
            title: "wheel speed tracking error (desired − actual)",
            x_label: "t [s]",
            y_label: "error [rad/s]",
            legend: Legend::LowerRight,
            series: vec![thin("left", &err[0], 0), thin("right", &err[1], 1)],
            ..Panel::default()
        },
        Panel {
            title: "motor voltages v_l, v_r",
            x_label: "t [s]",
            y_label: "voltage [V]",
            legend: Legend::LowerRight,
            series: vec![line("v_l", &volts[0], 0), line("v_r", &volts[1], 1)],
            ..Panel::default()
        },
    ];
    plot::render(path, &panels, 1, (1000, 2040))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, x_m: f64) -> TraceSample {
        TraceSample {
            t_s,
            x_m,
            y_m: 0.0,
            heading_rad: 0.0,
            true_distance_m: 1.0,
            true_bearing_rad: 0.0,
            clearance_m: 1.0,
            desired_radps: [0.0; 2],
            actual_radps: [0.0; 2],
            voltage_v: [0.0; 2],
            itd_s: f64::NAN,
            bearing_rad: f64::NAN,
            level_db: f64::NAN,
            distance_m: f64::NAN,
            level_difference_db: f64::NAN,
            estimate_valid: false,
            bearing_used_rad: f64::NAN,
            v_mps: 0.0,
            yaw_rate_radps: 0.0,
            track_range_m: f64::NAN,
            track_range_sigma_m: f64::NAN,
            track_bearing_rad: f64::NAN,
            belief: Default::default(),
            search: Default::default(),
            memory_points: 0,
        }
    }

    #[test]
    fn dotted_outline_lies_on_the_edges_at_the_spacing() {
        let sq = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let p = dotted(&sq, 0.1);
        assert_eq!(p.len(), 40);
        for (a, b) in p.iter().zip(p.iter().skip(1)) {
            let d = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
            assert!(d <= 0.1 + 1e-12, "{a:?} {b:?}");
        }
        for &(x, y) in &p {
            let on_edge = [x, y]
                .iter()
                .any(|&c| c.abs() < 1e-12 || (c - 1.0).abs() < 1e-12);
            assert!(on_edge, "({x}, {y})");
        }
    }

    #[test]
    fn time_marks_fall_on_multiples_of_the_interval() {
        let trace: Vec<TraceSample> = (0..=1200)
            .map(|k| sample(f64::from(k) * 0.01, f64::from(k)))
            .collect();
        let m = time_marks(&trace, 5.0);
        assert_eq!(m.len(), 2);
        assert!(
            (m[0].0 - 500.0).abs() <= 1.0 && (m[1].0 - 1000.0).abs() <= 1.0,
            "{m:?}"
        );
        assert!(time_marks(&[], 5.0).is_empty());
    }

    #[test]
    fn map_ranges_hold_the_room_and_leave_room_for_the_legend() {
        let walls = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0), (0.0, 0.0)];
        let route = [(1.0, 1.0), (f64::NAN, 2.0), (5.0, 1.0)];
        let (x, y) = map_ranges(&walls, &route);
        assert!(x.0 < 0.0 && y.0 < 0.0 && y.1 > 3.0);
        // The path outside the room stays in view, with space beyond it.
        assert!(x.1 > 5.0 + 0.4 * 5.0, "{x:?}");
        assert_eq!(map_ranges(&[], &[]), ((0.0, 1.0), (0.0, 1.0)));
    }
}
