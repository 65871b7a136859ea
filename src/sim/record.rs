//! The time series of a closed-loop run: one sample per control tick.
//!
//! Purpose: what `--plot` draws (the trajectory and the paper's Figs. 8–10:
//! level difference, ITD, desired and actual wheel speeds) and what
//! `--record` writes as CSV. Samples mix what the robot estimated with the
//! ground truth (pose, true bearing and distance) for comparison; the trace
//! is written by the lockstep loop's world side and never read by the
//! pilot.
//!
//! Invariants: [`Trace::with_capacity`] allocates once; [`Trace::push`]
//! never allocates (a full trace drops further samples and counts them).

use crate::pilot::{Belief, Phase};
use std::io::Write;

/// One control tick. `NaN` marks "no value" (no estimate, no distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Simulated time, s.
    pub t_s: f64,
    /// True position, m.
    pub x_m: f64,
    /// True position, m.
    pub y_m: f64,
    /// True heading, rad.
    pub heading_rad: f64,
    /// True distance from the robot's centre to the speaker, m.
    pub true_distance_m: f64,
    /// True bearing of the speaker, rad (left positive).
    pub true_bearing_rad: f64,
    /// Clearance of the body from everything solid, m.
    pub clearance_m: f64,
    /// Desired wheel speeds `[θ̇_ld, θ̇_rd]`, rad/s.
    pub desired_radps: [f64; 2],
    /// Actual wheel speeds, rad/s.
    pub actual_radps: [f64; 2],
    /// Motor terminal voltages, V (the paper's v_l, v_r).
    pub voltage_v: [f64; 2],
    /// Estimated ITD t_l, s.
    pub itd_s: f64,
    /// Estimated bearing ψ, rad.
    pub bearing_rad: f64,
    /// Estimated level, dBFS.
    pub level_db: f64,
    /// Estimated distance r_d, m.
    pub distance_m: f64,
    /// Level difference `l_d = 20 log10(r_d / r_s)` (eq. 8), dB.
    pub level_difference_db: f64,
    /// Whether the newest estimate was valid.
    pub estimate_valid: bool,
    /// Bearing the controller was given (after the pilot's rewriting), rad.
    pub bearing_used_rad: f64,
    /// Reference-model speed, m/s.
    pub v_mps: f64,
    /// Reference-model yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// The bearing-only source estimator's range from the odometry pose, m
    /// (NaN while it has none; `[pilot.source_track]`).
    pub track_range_m: f64,
    /// Its standard deviation, m (NaN while none).
    pub track_range_sigma_m: f64,
    /// Its bearing from the odometry pose, rad, front/back resolved (NaN
    /// while none).
    pub track_bearing_rad: f64,
    /// Front/back belief.
    pub belief: Belief,
    /// Search phase.
    pub search: Phase,
    /// Remembered obstacle points.
    pub memory_points: usize,
}

/// A run's samples.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    samples: Vec<TraceSample>,
    dropped: u64,
    /// The robot's occupancy grid at the end, occupied cell centres in the
    /// world frame (placed through the start pose: what the robot believes,
    /// odometry drift included).
    map_cells: Vec<(f64, f64)>,
}

/// How a CSV column writes its number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Fixed point with this many decimals.
    Fixed(usize),
    /// Scientific with this many decimals.
    Exp(usize),
    /// A flag, `0` or `1`.
    Flag,
}

/// One numeric column of a sample.
#[derive(Debug, Clone, Copy)]
pub struct Column {
    /// The CSV header name (with its unit).
    pub name: &'static str,
    /// How the CSV writes it.
    pub format: Format,
    /// The value (a flag as 0 or 1).
    pub get: fn(&TraceSample) -> f64,
}

const fn col(name: &'static str, format: Format, get: fn(&TraceSample) -> f64) -> Column {
    Column { name, format, get }
}

/// Every numeric field of a sample, in CSV order: the one list that the
/// CSV writer, its header and the determinism tests read. The discrete
/// fields, [`DISCRETE_COLUMNS`], follow them.
pub const NUMERIC_COLUMNS: [Column; 25] = {
    use Format::{Exp, Fixed, Flag};
    [
        col("t_s", Fixed(4), |s| s.t_s),
        col("x_m", Fixed(5), |s| s.x_m),
        col("y_m", Fixed(5), |s| s.y_m),
        col("heading_rad", Fixed(5), |s| s.heading_rad),
        col("true_distance_m", Fixed(5), |s| s.true_distance_m),
        col("true_bearing_rad", Fixed(5), |s| s.true_bearing_rad),
        col("clearance_m", Fixed(5), |s| s.clearance_m),
        col("desired_left_radps", Fixed(4), |s| s.desired_radps[0]),
        col("desired_right_radps", Fixed(4), |s| s.desired_radps[1]),
        col("actual_left_radps", Fixed(4), |s| s.actual_radps[0]),
        col("actual_right_radps", Fixed(4), |s| s.actual_radps[1]),
        col("voltage_left_v", Fixed(4), |s| s.voltage_v[0]),
        col("voltage_right_v", Fixed(4), |s| s.voltage_v[1]),
        col("itd_s", Exp(4), |s| s.itd_s),
        col("bearing_rad", Fixed(5), |s| s.bearing_rad),
        col("level_dbfs", Fixed(3), |s| s.level_db),
        col("distance_m", Fixed(4), |s| s.distance_m),
        col("level_difference_db", Fixed(3), |s| s.level_difference_db),
        col("estimate_valid", Flag, |s| {
            f64::from(u8::from(s.estimate_valid))
        }),
        col("bearing_used_rad", Fixed(5), |s| s.bearing_used_rad),
        col("v_mps", Fixed(5), |s| s.v_mps),
        col("yaw_rate_radps", Fixed(5), |s| s.yaw_rate_radps),
        col("track_range_m", Fixed(4), |s| s.track_range_m),
        col("track_range_sigma_m", Fixed(4), |s| s.track_range_sigma_m),
        col("track_bearing_rad", Fixed(5), |s| s.track_bearing_rad),
    ]
};

/// The discrete fields, after [`NUMERIC_COLUMNS`]: `belief` and `search`
/// by name, `memory_points` as an integer.
pub(crate) const DISCRETE_COLUMNS: [&str; 3] = ["belief", "search", "memory_points"];

/// The CSV header line: every column name, in order.
pub fn csv_header() -> String {
    let names: Vec<&str> = NUMERIC_COLUMNS
        .iter()
        .map(|c| c.name)
        .chain(DISCRETE_COLUMNS)
        .collect();
    names.join(",")
}

impl TraceSample {
    /// The front/back belief as its CSV name.
    pub(crate) fn belief_name(&self) -> &'static str {
        match self.belief {
            Belief::Front => "front",
            Belief::Back => "back",
        }
    }

    /// The search phase as its CSV name.
    pub(crate) fn search_name(&self) -> &'static str {
        match self.search {
            Phase::Idle => "idle",
            Phase::Turning => "turning",
            Phase::Wandering => "wandering",
        }
    }
}

impl Trace {
    /// Room for `n` samples.
    pub(crate) fn with_capacity(n: usize) -> Trace {
        Trace {
            samples: Vec::with_capacity(n),
            dropped: 0,
            map_cells: Vec::new(),
        }
    }

    /// Sets the end-of-run map ([`Trace::map_cells`]).
    pub(crate) fn set_map_cells(&mut self, cells: Vec<(f64, f64)>) {
        self.map_cells = cells;
    }

    /// The robot's occupied cells at the end of the run, world frame (empty
    /// with `[map]` off).
    pub fn map_cells(&self) -> &[(f64, f64)] {
        &self.map_cells
    }

    /// Appends a sample if there is room (never allocates).
    pub(crate) fn push(&mut self, s: TraceSample) {
        if self.samples.len() < self.samples.capacity() {
            self.samples.push(s);
        } else {
            self.dropped += 1;
        }
    }

    /// The samples.
    pub fn samples(&self) -> &[TraceSample] {
        &self.samples
    }

    /// Samples that did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Writes the trace as CSV, [`csv_header`] first.
    pub(crate) fn write_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        writeln!(w, "{}", csv_header())?;
        for s in &self.samples {
            for c in &NUMERIC_COLUMNS {
                let x = (c.get)(s);
                match c.format {
                    Format::Fixed(p) => write!(w, "{x:.p$},")?,
                    Format::Exp(p) => write!(w, "{x:.p$e},")?,
                    Format::Flag => write!(w, "{x:.0},")?,
                }
            }
            writeln!(
                w,
                "{},{},{}",
                s.belief_name(),
                s.search_name(),
                s.memory_points
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> TraceSample {
        TraceSample {
            t_s: t,
            x_m: 1.0,
            y_m: 2.0,
            heading_rad: 0.5,
            true_distance_m: 2.2,
            true_bearing_rad: 0.1,
            clearance_m: 0.4,
            desired_radps: [1.0, 2.0],
            actual_radps: [1.1, 1.9],
            voltage_v: [3.0, 4.0],
            itd_s: 1e-4,
            bearing_rad: 0.12,
            level_db: -45.0,
            distance_m: f64::NAN,
            level_difference_db: f64::NAN,
            estimate_valid: true,
            bearing_used_rad: 0.12,
            v_mps: 0.2,
            yaw_rate_radps: 0.1,
            track_range_m: 2.0,
            track_range_sigma_m: 0.3,
            track_bearing_rad: 0.11,
            belief: Belief::Back,
            search: Phase::Turning,
            memory_points: 3,
        }
    }

    #[test]
    fn the_column_list_reads_every_numeric_field_once() {
        // Each field alone set to a marker value: exactly one column reads it.
        for k in 0..NUMERIC_FIELDS {
            let marked = marked_sample(k);
            let hits = NUMERIC_COLUMNS
                .iter()
                .filter(|c| (c.get)(&marked) == 1234.5)
                .count();
            assert_eq!(hits, 1, "field {k}");
        }
        let flag = NUMERIC_COLUMNS
            .iter()
            .filter(|c| c.format == Format::Flag)
            .count();
        assert_eq!(flag, 1, "estimate_valid");
        assert_eq!(csv_header().split(',').count(), NUMERIC_COLUMNS.len() + 3);
    }

    /// The `f64` fields of a sample (the flag and the discrete fields aside).
    const NUMERIC_FIELDS: usize = 24;

    /// A sample whose `k`-th `f64` field is 1234.5, every other one 0. The
    /// pattern is exhaustive: a new field breaks it, and so points here.
    fn marked_sample(k: usize) -> TraceSample {
        let mut s = TraceSample {
            distance_m: 0.0,
            level_difference_db: 0.0,
            ..sample(0.0)
        };
        let slots: [&mut f64; NUMERIC_FIELDS] = {
            let TraceSample {
                t_s,
                x_m,
                y_m,
                heading_rad,
                true_distance_m,
                true_bearing_rad,
                clearance_m,
                desired_radps: [dl, dr],
                actual_radps: [al, ar],
                voltage_v: [vl, vr],
                itd_s,
                bearing_rad,
                level_db,
                distance_m,
                level_difference_db,
                estimate_valid: _,
                bearing_used_rad,
                v_mps,
                yaw_rate_radps,
                track_range_m,
                track_range_sigma_m,
                track_bearing_rad,
                belief: _,
                search: _,
                memory_points: _,
            } = &mut s;
            [
                t_s,
                x_m,
                y_m,
                heading_rad,
                true_distance_m,
                true_bearing_rad,
                clearance_m,
                itd_s,
                bearing_rad,
                level_db,
                distance_m,
                level_difference_db,
                bearing_used_rad,
                v_mps,
                yaw_rate_radps,
                track_range_m,
                track_range_sigma_m,
                track_bearing_rad,
                dl,
                dr,
                al,
                ar,
                vl,
                vr,
            ]
        };
        for (i, x) in slots.into_iter().enumerate() {
            *x = if i == k { 1234.5 } else { 0.0 };
        }
        s
    }

    #[test]
    fn push_never_grows_past_the_capacity() {
        let mut t = Trace::with_capacity(2);
        for k in 0..5 {
            t.push(sample(f64::from(k)));
        }
        assert_eq!(t.samples().len(), 2);
        assert_eq!(t.dropped(), 3);
    }

    #[test]
    fn csv_has_the_header_and_one_line_per_sample_with_every_column() {
        let mut t = Trace::with_capacity(3);
        t.push(sample(0.0));
        t.push(sample(0.005));
        let mut out = Vec::new();
        t.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        let cols = csv_header().split(',').count();
        for l in &lines[1..] {
            assert_eq!(l.split(',').count(), cols, "{l}");
        }
        assert!(lines[2].starts_with("0.0050,1.00000,"));
        assert!(lines[1].contains(",NaN,NaN,1,"), "{}", lines[1]);
        assert!(lines[1].ends_with(",back,turning,3"));
    }
}
