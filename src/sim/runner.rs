//! Batches of closed-loop runs: one scenario, the 27 Table II cases, the
//! randomized benchmark.
//!
//! Purpose: what `phonotaxis simulate` and the tests call. Each run is an
//! independent [`Lockstep`]; batches run on `jobs` threads (scoped, work
//! shared through an atomic counter) and return their results in case
//! order, so the figures do not depend on the thread count.
//!
//! Invariants: a batch's results depend only on the configuration, the
//! scenarios and their seeds.

use super::lockstep::{Lockstep, LoopError, LoopParams, Outcome, RunSummary};
use super::random::{RandomParams, random_scenarios};
use super::record::Trace;
use super::scenario::Scenario;
use super::table2::{Table2Case, table2_cases};
use crate::config::Config;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs `scenario` to its end; the trace when `lp.trace`.
pub fn run_scenario(
    cfg: &Config,
    scenario: &Scenario,
    lp: &LoopParams,
) -> Result<(RunSummary, Option<Trace>), LoopError> {
    let mut l = Lockstep::new(cfg, scenario, lp)?;
    let s = l.run();
    Ok((s, l.take_trace()))
}

/// Runs `f(i)` for `i in 0..n` on `jobs` threads; results in index order.
pub fn parallel_map<T: Send>(n: usize, jobs: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let jobs = jobs.clamp(1, n.max(1));
    if jobs == 1 {
        return (0..n).map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut parts: Vec<Vec<(usize, T)>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..jobs)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        out.push((i, f(i)));
                    }
                    out
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut all: Vec<(usize, T)> = parts.drain(..).flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, t)| t).collect()
}

/// One Table II case and how it went.
#[derive(Debug, Clone)]
pub struct Table2Result {
    /// The case (row, condition, start, σ, the paper's outcome).
    pub case: Table2Case,
    /// The run.
    pub summary: RunSummary,
}

impl Table2Result {
    /// Whether our outcome agrees with the paper's ○/×.
    pub fn agrees(&self) -> bool {
        (self.summary.outcome == Outcome::Success) == self.case.paper_success
    }
}

/// Runs the 27 cases (with `seed` instead of the scenario's when given).
pub fn run_table2(
    cfg: &Config,
    lp: &LoopParams,
    seed: Option<u64>,
    jobs: usize,
) -> Result<Vec<Table2Result>, LoopError> {
    let cases = table2_cases();
    let runs = parallel_map(cases.len(), jobs, |i| {
        let mut s = cases[i].scenario.clone();
        if let Some(seed) = seed {
            s.seed = seed;
        }
        let lp = LoopParams {
            trace: false,
            ..*lp
        };
        run_scenario(cfg, &s, &lp).map(|(summary, _)| summary)
    });
    cases
        .into_iter()
        .zip(runs)
        .map(|(case, r)| Ok(Table2Result { case, summary: r? }))
        .collect()
}

/// One randomized run.
#[derive(Debug, Clone)]
pub struct RandomResult {
    /// The scenario's name (`random-<seed>-<index>`).
    pub name: String,
    /// Number of obstacles, and how many of them are high.
    pub obstacles: (usize, usize),
    /// Straight-line start distance to the speaker, m.
    pub start_distance_m: f64,
    /// The run.
    pub summary: RunSummary,
}

/// Totals of a randomized benchmark.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RandomTotals {
    /// Runs.
    pub runs: usize,
    /// Successes.
    pub successes: usize,
    /// Collisions.
    pub collisions: usize,
    /// Timeouts.
    pub timeouts: usize,
    /// Successes / runs.
    pub success_rate: f64,
    /// Mean simulated time of the successful runs, s.
    pub mean_success_time_s: f64,
}

/// Totals of `results`.
pub fn random_totals(results: &[RandomResult]) -> RandomTotals {
    let count = |o: Outcome| results.iter().filter(|r| r.summary.outcome == o).count();
    let successes = count(Outcome::Success);
    let t: f64 = results
        .iter()
        .filter(|r| r.summary.outcome == Outcome::Success)
        .map(|r| r.summary.time_s)
        .sum();
    RandomTotals {
        runs: results.len(),
        successes,
        collisions: count(Outcome::Collision),
        timeouts: count(Outcome::Timeout),
        success_rate: if results.is_empty() {
            0.0
        } else {
            successes as f64 / results.len() as f64
        },
        mean_success_time_s: if successes > 0 {
            t / successes as f64
        } else {
            0.0
        },
    }
}

/// Runs `n` random scenarios of `seed` (the body radius from `cfg`).
pub fn run_random(
    cfg: &Config,
    lp: &LoopParams,
    n: u64,
    seed: u64,
    jobs: usize,
) -> Result<Vec<RandomResult>, LoopError> {
    let params = RandomParams {
        body_radius_m: cfg.robot.body_radius_m,
        ..RandomParams::default()
    };
    let scenarios = random_scenarios(seed, n, &params);
    let runs = parallel_map(scenarios.len(), jobs, |i| {
        let lp = LoopParams {
            trace: false,
            ..*lp
        };
        run_scenario(cfg, &scenarios[i], &lp).map(|(summary, _)| summary)
    });
    scenarios
        .into_iter()
        .zip(runs)
        .map(|(s, r)| {
            let start = super::geometry::Vec2::from_array(s.robot.position_m);
            let speaker = super::geometry::Vec2::from_array(s.speaker.position_m);
            let high = s
                .obstacles
                .iter()
                .filter(|o| o.kind == super::world::ObstacleKind::High)
                .count();
            Ok(RandomResult {
                obstacles: (s.obstacles.len(), high),
                start_distance_m: start.dist(speaker),
                name: s.name,
                summary: r?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_map_keeps_the_order_for_any_thread_count() {
        let want: Vec<usize> = (0..37).map(|i| i * i).collect();
        for jobs in [1, 2, 5, 64] {
            assert_eq!(parallel_map(37, jobs, |i| i * i), want, "{jobs}");
        }
        assert!(parallel_map(0, 4, |i| i).is_empty());
    }
}
