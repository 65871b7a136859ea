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
use super::random::{LayoutClass, RandomParams, classify, random_scenarios};
use super::record::Trace;
use super::scenario::Scenario;
use super::table2::{Table2Case, table2_cases};
use super::world::Target;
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
pub(crate) fn parallel_map<T: Send>(
    n: usize,
    jobs: usize,
    f: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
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
    /// Whether our outcome (settled) agrees with the paper's ○/×.
    pub(crate) fn agrees(&self) -> bool {
        (self.summary.world.outcome == Outcome::Success) == self.case.paper_success
    }

    /// Whether the robot *reached* the source by the paper's looser
    /// reading: it entered the entry band before any contact (a run ends
    /// at its first contact, so an entry recorded is before it).
    pub fn reached(&self) -> bool {
        self.summary.world.first_entry_s.is_some()
    }

    /// Whether [`Self::reached`] agrees with the paper's ○/×.
    pub(crate) fn agrees_reached(&self) -> bool {
        self.reached() == self.case.paper_success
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
pub(crate) struct RandomResult {
    /// The scenario's name (`random-<seed>-<index>`).
    pub name: String,
    /// Its layout class.
    pub class: LayoutClass,
    /// Number of obstacles, and how many of them are high.
    pub obstacles: (usize, usize),
    /// Straight-line start distance to the speaker, m.
    pub start_distance_m: f64,
    /// The run.
    pub summary: RunSummary,
}

/// Totals of a set of runs (a whole benchmark or one layout class).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub(crate) struct RandomTotals {
    /// Runs.
    pub runs: usize,
    /// Settled runs (successes).
    pub settled: usize,
    /// Collisions (runs with any contact, settled or not).
    pub collisions: usize,
    /// Of the collisions, those with the speaker's body.
    pub speaker_collisions: usize,
    /// Timeouts.
    pub timeouts: usize,
    /// Settled / runs.
    pub settled_rate: f64,
    /// Runs that entered the entry band at all (the paper's "reached").
    pub first_entries: usize,
    /// Mean time to settle (start of the hold) of the settled runs, s.
    pub mean_settle_time_s: f64,
    /// Mean first-entry time of the runs that entered, s.
    pub mean_first_entry_s: f64,
    /// Smallest clearance over all runs, m (negative: a collision).
    pub min_clearance_m: f64,
    /// Largest overshoot past r_s, m.
    pub max_overshoot_m: f64,
    /// Mean overshoot past r_s, m.
    pub mean_overshoot_m: f64,
}

/// Totals of `summaries`.
pub(crate) fn totals<'a>(summaries: impl IntoIterator<Item = &'a RunSummary>) -> RandomTotals {
    let mut t = RandomTotals {
        runs: 0,
        settled: 0,
        collisions: 0,
        speaker_collisions: 0,
        timeouts: 0,
        settled_rate: 0.0,
        first_entries: 0,
        mean_settle_time_s: 0.0,
        mean_first_entry_s: 0.0,
        min_clearance_m: f64::INFINITY,
        max_overshoot_m: 0.0,
        mean_overshoot_m: 0.0,
    };
    let (mut settle_sum, mut entry_sum, mut over_sum) = (0.0, 0.0, 0.0);
    for s in summaries {
        t.runs += 1;
        match s.world.outcome {
            Outcome::Success => {
                t.settled += 1;
                settle_sum += s.world.settled_s.unwrap_or(s.world.time_s);
            }
            Outcome::Collision => {
                t.collisions += 1;
                if s.world.collided_with == Some(Target::Speaker) {
                    t.speaker_collisions += 1;
                }
            }
            Outcome::Timeout => t.timeouts += 1,
        }
        if let Some(e) = s.world.first_entry_s {
            t.first_entries += 1;
            entry_sum += e;
        }
        t.min_clearance_m = t.min_clearance_m.min(s.world.min_clearance_m);
        t.max_overshoot_m = t.max_overshoot_m.max(s.world.overshoot_m);
        over_sum += s.world.overshoot_m;
    }
    let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
    t.settled_rate = mean(t.settled as f64, t.runs);
    t.mean_settle_time_s = mean(settle_sum, t.settled);
    t.mean_first_entry_s = mean(entry_sum, t.first_entries);
    t.mean_overshoot_m = mean(over_sum, t.runs);
    if t.runs == 0 {
        t.min_clearance_m = 0.0;
    }
    t
}

/// Totals of `results`.
pub(crate) fn random_totals(results: &[RandomResult]) -> RandomTotals {
    totals(results.iter().map(|r| &r.summary))
}

/// Totals per layout class, every class of the generator in report order
/// (a class without runs has `runs == 0`).
pub(crate) fn class_totals(results: &[RandomResult]) -> Vec<(LayoutClass, RandomTotals)> {
    LayoutClass::ALL
        .iter()
        .map(|&c| {
            let t = totals(results.iter().filter(|r| r.class == c).map(|r| &r.summary));
            (c, t)
        })
        .collect()
}

/// Runs `n` random scenarios of `seed` (the body radius from `cfg`).
pub(crate) fn run_random(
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
                class: classify(&s),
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
