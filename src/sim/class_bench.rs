//! The per-class random benchmark: runs `n` layouts of one
//! [`RandomClass`] and measures each settled run's path against the
//! shortest collision-free path for the body on the true map.
//!
//! Purpose: `simulate --random N --class C`. The shortest path is computed
//! by the simulator for the report only ([`super::shortest`]); the robot
//! never sees it.
//!
//! Algorithm: generate the layouts (each checked solvable), run them in
//! parallel ([`super::runner::parallel_map`], results in index order), then
//! for each settled run the ratio `path_length / shortest`, where the
//! shortest path ends within r_s of the speaker for a circle of the body's
//! radius.
//!
//! Invariants: results are in index order whatever the thread count; the
//! same `(class, seed, n, cfg)` gives the same results.

use super::geometry::Vec2;
use super::lockstep::{LoopError, LoopParams, Outcome, RunSummary};
use super::random::RandomParams;
use super::random_classes::{ClassError, PATH_CELL_M, RandomClass, class_scenario};
use super::runner::{parallel_map, run_scenario};
use crate::config::Config;

/// Why a class benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub(crate) enum ClassBenchError {
    /// A layout could not be generated.
    #[error(transparent)]
    Class(#[from] ClassError),
    /// A run failed to start.
    #[error(transparent)]
    Loop(#[from] LoopError),
}

/// One run of the class benchmark.
#[derive(Debug, Clone)]
pub(crate) struct ClassResult {
    /// The scenario's name (`<class>-<seed>-<index>`).
    pub name: String,
    /// Straight-line start distance to the speaker, m.
    pub start_distance_m: f64,
    /// Shortest collision-free path for the body to within r_s, m.
    pub shortest_m: Option<f64>,
    /// The run.
    pub summary: RunSummary,
}

impl ClassResult {
    /// Path length over the shortest path, for a settled run.
    pub(crate) fn path_ratio(&self) -> Option<f64> {
        match (self.summary.world.outcome, self.shortest_m) {
            (Outcome::Success, Some(s)) if s > 0.05 => Some(self.summary.world.path_length_m / s),
            _ => None,
        }
    }
}

/// Path-ratio figures of the settled runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub(crate) struct RatioStats {
    /// Settled runs with a ratio.
    pub runs: usize,
    /// Mean ratio.
    pub mean: f64,
    /// Largest ratio.
    pub max: f64,
    /// Runs whose ratio is at most 1.5.
    pub within_1_5: usize,
}

/// Path-ratio figures of `results`.
pub(crate) fn ratio_stats(results: &[ClassResult]) -> RatioStats {
    let r: Vec<f64> = results.iter().filter_map(ClassResult::path_ratio).collect();
    let n = r.len();
    RatioStats {
        runs: n,
        mean: if n > 0 {
            r.iter().sum::<f64>() / n as f64
        } else {
            0.0
        },
        max: r.iter().copied().fold(0.0, f64::max),
        within_1_5: r.iter().filter(|&&x| x <= 1.5).count(),
    }
}

/// Runs `n` layouts of `class` with `seed` (the body radius and r_s from
/// `cfg`).
pub(crate) fn run_class(
    cfg: &Config,
    lp: &LoopParams,
    class: RandomClass,
    n: u64,
    seed: u64,
    jobs: usize,
) -> Result<Vec<ClassResult>, ClassBenchError> {
    let params = RandomParams {
        body_radius_m: cfg.robot.body_radius_m,
        ..RandomParams::default()
    };
    let r_s = cfg.controller.r_s_m;
    let scenarios = (0..n)
        .map(|i| class_scenario(class, seed, i, &params, r_s))
        .collect::<Result<Vec<_>, _>>()?;
    let runs = parallel_map(scenarios.len(), jobs, |i| {
        let s = &scenarios[i];
        let lp = LoopParams {
            trace: false,
            ..*lp
        };
        let start = Vec2::from_array(s.robot.position_m);
        let speaker = Vec2::from_array(s.speaker.position_m);
        let shortest = s.world().ok().and_then(|w| {
            super::shortest::shortest_path(
                &w,
                start,
                speaker,
                r_s,
                cfg.robot.body_radius_m,
                PATH_CELL_M,
            )
        });
        run_scenario(cfg, s, &lp).map(|(summary, _)| ClassResult {
            name: s.name.clone(),
            start_distance_m: start.dist(speaker),
            shortest_m: shortest.map(|p| p.length_m),
            summary,
        })
    });
    Ok(runs.into_iter().collect::<Result<Vec<_>, _>>()?)
}
