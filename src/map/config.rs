//! `[map]`: the occupancy grid's switch, its inverse sensor model and the
//! governor's unknown-space guard, with the validation that owns their
//! bounds.
//!
//! The grid's size in cells is fixed ([`crate::map::grid::GRID_CELLS`], allocated at
//! start); `cell_m` sets the area it covers. Every number is a property of
//! the sensors and of how far odometry can be trusted, not of a test layout
//! (docs/navigation.md says what each default rests on).
//!
//! Invariants: after [`Validate`] passes every number is finite and within
//! the bounds below; `ctl set map.*` goes through the same checks.

use crate::config::{Validate, Validator};
use serde::{Deserialize, Serialize};

/// Bounds of `cell_m`, m: fine enough for a 5 cm margin, coarse enough that
/// the fixed grid spans at least 4.8 m.
pub(crate) const CELL_BOUNDS_M: (f64, f64) = (0.03, 0.08);
/// Bounds of the log-odds increments.
pub(crate) const LOGODDS_BOUNDS: (f64, f64) = (0.05, 4.0);
/// Bounds of `decay_time_s`, s.
pub(crate) const DECAY_BOUNDS_S: (f64, f64) = (1.0, 600.0);
/// Bounds of `guard_band_m` and `guard_near_m`, m.
pub(crate) const GUARD_BOUNDS_M: (f64, f64) = (0.0, 0.5);
/// Bounds of `reach_m`, m (at most a quarter of the smallest grid: the
/// robot stays within the central half of the window).
pub(crate) const REACH_BOUNDS_M: (f64, f64) = (0.3, 1.2);

/// `[map]`: the bounded local occupancy grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Switch. On by default; `simulate --pilot paper` and config/paper.toml
    /// turn it off (nothing reads it then).
    pub enabled: bool,
    /// Edge of one cell, m.
    pub cell_m: f64,
    /// Log-odds added to the cell a beam ends in (0.85: p = 0.7 per hit).
    pub hit_logodds: f64,
    /// Log-odds removed from each cell a beam passes (0.4: p = 0.4 per
    /// pass); smaller than a hit, so one grazing beam does not erase an
    /// obstacle seen once.
    pub free_logodds: f64,
    /// Time constant of the decay of every cell towards "unknown", s: what
    /// odometry drift and moved objects heal over.
    pub decay_time_s: f64,
    /// Largest distance from the robot's centre at which the governor reads
    /// occupied cells, m.
    pub reach_m: f64,
    /// Treat unknown cells (never seen free) near the body as obstacles
    /// when they lie near something seen: a corner between the beams. Off
    /// by default: on, it cost Table II cells and random-benchmark
    /// settles (BENCHMARKS.md, "obstacle map and class
    /// benchmark").
    pub guard_unknown: bool,
    /// How far beyond the governor's keep radius an unknown cell counts, m.
    pub guard_band_m: f64,
    /// An unknown cell counts only within this of an occupied cell, m.
    pub guard_near_m: f64,
    /// The navigation layer ([`super::navigate`]): steer along a path over
    /// the map when the straight line to the source is blocked. Off by
    /// default (BENCHMARKS.md, "obstacle map and class
    /// benchmark").
    pub navigate: bool,
    /// Clearance the path keeps beyond the body radius, m.
    pub nav_clearance_m: f64,
    /// Distance along the path to the waypoint steered at, m.
    pub nav_lookahead_m: f64,
    /// Time between two plans, s.
    pub nav_replan_s: f64,
    /// The path's bearing replaces the heard one only beyond this
    /// difference, deg.
    pub nav_min_deviation_deg: f64,
}

/// Bounds of `nav_clearance_m`, m.
pub(super) const NAV_CLEARANCE_BOUNDS_M: (f64, f64) = (0.0, 0.5);
/// Bounds of `nav_lookahead_m`, m.
pub(super) const NAV_LOOKAHEAD_BOUNDS_M: (f64, f64) = (0.1, 2.0);
/// Bounds of `nav_replan_s`, s.
pub(super) const NAV_REPLAN_BOUNDS_S: (f64, f64) = (0.02, 5.0);
/// Bounds of `nav_min_deviation_deg`, deg.
pub(super) const NAV_DEVIATION_BOUNDS_DEG: (f64, f64) = (0.0, 90.0);

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            // On: the governor reads the grid, and the steering plans
            // round what the governor limits by (docs/navigation.md).
            enabled: true,
            cell_m: 0.04,
            hit_logodds: 0.85,
            free_logodds: 0.4,
            decay_time_s: 30.0,
            reach_m: 1.0,
            guard_unknown: false,
            guard_band_m: 0.12,
            guard_near_m: 0.1,
            navigate: false,
            nav_clearance_m: 0.1,
            nav_lookahead_m: 0.6,
            nav_replan_s: 0.2,
            nav_min_deviation_deg: 20.0,
        }
    }
}

impl MapConfig {
    #[cfg(test)]
    /// The map off (the paper's controller).
    pub(crate) fn off() -> MapConfig {
        MapConfig {
            enabled: false,
            ..MapConfig::default()
        }
    }
}

impl Validate for MapConfig {
    fn validate(&self, v: &mut Validator) {
        let (lo, hi) = CELL_BOUNDS_M;
        v.range("cell_m", self.cell_m, lo, hi);
        let (lo, hi) = LOGODDS_BOUNDS;
        v.range("hit_logodds", self.hit_logodds, lo, hi);
        v.range("free_logodds", self.free_logodds, lo, hi);
        let (lo, hi) = DECAY_BOUNDS_S;
        v.range("decay_time_s", self.decay_time_s, lo, hi);
        let (lo, hi) = REACH_BOUNDS_M;
        v.range("reach_m", self.reach_m, lo, hi);
        let (lo, hi) = GUARD_BOUNDS_M;
        v.range("guard_band_m", self.guard_band_m, lo, hi);
        v.range("guard_near_m", self.guard_near_m, lo, hi);
        let (lo, hi) = NAV_CLEARANCE_BOUNDS_M;
        v.range("nav_clearance_m", self.nav_clearance_m, lo, hi);
        let (lo, hi) = NAV_LOOKAHEAD_BOUNDS_M;
        v.range("nav_lookahead_m", self.nav_lookahead_m, lo, hi);
        let (lo, hi) = NAV_REPLAN_BOUNDS_S;
        v.range("nav_replan_s", self.nav_replan_s, lo, hi);
        let (lo, hi) = NAV_DEVIATION_BOUNDS_DEG;
        v.range("nav_min_deviation_deg", self.nav_min_deviation_deg, lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(c: &MapConfig) -> Vec<String> {
        let mut v = Validator::default();
        v.section("map", |v| c.validate(v));
        v.into_errors().iter().map(ToString::to_string).collect()
    }

    #[test]
    fn defaults_are_valid_and_on() {
        assert!(errors(&MapConfig::default()).is_empty());
        assert!(MapConfig::default().enabled);
        assert!(!MapConfig::off().enabled);
    }

    #[test]
    fn out_of_range_and_non_finite_map_values_are_named() {
        let c = MapConfig {
            cell_m: 0.5,
            free_logodds: f64::NAN,
            decay_time_s: f64::INFINITY,
            guard_near_m: -0.1,
            ..MapConfig::default()
        };
        let e = errors(&c);
        assert_eq!(e.len(), 4, "{e:?}");
        assert!(e[0].starts_with("map.cell_m"), "{e:?}");
        assert!(e[1].starts_with("map.free_logodds") && e[1].contains("NaN"));
        assert!(e[2].starts_with("map.decay_time_s") && e[2].contains("inf"));
        assert!(e[3].starts_with("map.guard_near_m"));
    }
}
