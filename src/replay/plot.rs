//! `replay --plot`: recorded and replayed wheel setpoints over time, and
//! their difference.

use super::ReplayReport;
use crate::plot::{self, Panel, PlotError, Series, Style};
use std::path::Path;

/// Draws the report into `path` (`.png` or `.svg`).
pub(crate) fn draw(report: &ReplayReport, path: &Path) -> Result<(), PlotError> {
    let pts = |f: &dyn Fn(&super::TickPair) -> f64| -> Vec<(f64, f64)> {
        report.pairs.iter().map(|p| (p.t_s, f(p))).collect()
    };
    let rec_l = pts(&|p| p.recorded[0]);
    let rec_r = pts(&|p| p.recorded[1]);
    let new_l = pts(&|p| p.replayed[0]);
    let new_r = pts(&|p| p.replayed[1]);
    let diff_l = pts(&|p| p.replayed[0] - p.recorded[0]);
    let diff_r = pts(&|p| p.replayed[1] - p.recorded[1]);
    let line = |label, points, color| Series {
        label,
        points,
        style: Style::Line(2),
        color,
    };
    let speeds = Panel {
        title: "Wheel setpoints: recorded vs replayed",
        x_label: "t [s]",
        y_label: "rad/s",
        series: vec![
            line("recorded left", &rec_l, 0),
            line("recorded right", &rec_r, 1),
            line("replayed left", &new_l, 2),
            line("replayed right", &new_r, 3),
        ],
        ..Panel::default()
    };
    let diff = Panel {
        title: "Replayed − recorded",
        x_label: "t [s]",
        y_label: "rad/s",
        series: vec![line("left", &diff_l, 0), line("right", &diff_r, 1)],
        ..Panel::default()
    };
    plot::render(path, &[speeds, diff], 1, (1000, 800))
}
