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

/// The CSV columns, in order.
pub const CSV_HEADER: &str = "t_s,x_m,y_m,heading_rad,true_distance_m,true_bearing_rad,clearance_m,\
desired_left_radps,desired_right_radps,actual_left_radps,actual_right_radps,voltage_left_v,\
voltage_right_v,itd_s,bearing_rad,level_dbfs,distance_m,level_difference_db,estimate_valid,\
bearing_used_rad,v_mps,yaw_rate_radps,belief,search,memory_points";

impl Trace {
    /// Room for `n` samples.
    pub fn with_capacity(n: usize) -> Trace {
        Trace {
            samples: Vec::with_capacity(n),
            dropped: 0,
            map_cells: Vec::new(),
        }
    }

    /// Sets the end-of-run map ([`Trace::map_cells`]).
    pub fn set_map_cells(&mut self, cells: Vec<(f64, f64)>) {
        self.map_cells = cells;
    }

    /// The robot's occupied cells at the end of the run, world frame (empty
    /// with `[map]` off).
    pub fn map_cells(&self) -> &[(f64, f64)] {
        &self.map_cells
    }

    /// Appends a sample if there is room (never allocates).
    pub fn push(&mut self, s: TraceSample) {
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

    /// Writes the trace as CSV with [`CSV_HEADER`].
    pub fn write_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        writeln!(w, "{CSV_HEADER}")?;
        for s in &self.samples {
            let belief = match s.belief {
                Belief::Front => "front",
                Belief::Back => "back",
            };
            let search = match s.search {
                Phase::Idle => "idle",
                Phase::Turning => "turning",
                Phase::Wandering => "wandering",
            };
            writeln!(
                w,
                "{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},\
                 {:.4e},{:.5},{:.3},{:.4},{:.3},{},{:.5},{:.5},{:.5},{},{},{}",
                s.t_s,
                s.x_m,
                s.y_m,
                s.heading_rad,
                s.true_distance_m,
                s.true_bearing_rad,
                s.clearance_m,
                s.desired_radps[0],
                s.desired_radps[1],
                s.actual_radps[0],
                s.actual_radps[1],
                s.voltage_v[0],
                s.voltage_v[1],
                s.itd_s,
                s.bearing_rad,
                s.level_db,
                s.distance_m,
                s.level_difference_db,
                u8::from(s.estimate_valid),
                s.bearing_used_rad,
                s.v_mps,
                s.yaw_rate_radps,
                belief,
                search,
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
            belief: Belief::Back,
            search: Phase::Turning,
            memory_points: 3,
        }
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
        let cols = CSV_HEADER.split(',').count();
        for l in &lines[1..] {
            assert_eq!(l.split(',').count(), cols, "{l}");
        }
        assert!(lines[2].starts_with("0.0050,1.00000,"));
        assert!(lines[1].contains(",NaN,NaN,1,"), "{}", lines[1]);
        assert!(lines[1].ends_with(",back,turning,3"));
    }
}
