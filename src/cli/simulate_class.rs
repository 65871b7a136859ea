//! `simulate --random N --class C`: the per-class benchmark's run and its
//! text and JSON reports.

use crate::config::Config;
use crate::sim::class_bench::{self, ClassResult};
use crate::sim::lockstep::{LoopParams, Outcome};
use crate::sim::random_classes::RandomClass;
use crate::sim::runner;
use serde_json::json;
use std::fmt::Write as _;

/// Parses `--class` (the error names the class and lists the known ones).
pub(super) fn parse(name: &str) -> anyhow::Result<RandomClass> {
    Ok(name.parse::<RandomClass>()?)
}

/// What to run: `--random N --class C --seed S --jobs J [--json]`.
pub(super) struct Batch {
    /// The class.
    pub class: RandomClass,
    /// Runs.
    pub n: u64,
    /// Layout seed.
    pub seed: u64,
    /// Threads.
    pub jobs: usize,
    /// JSON instead of text.
    pub json: bool,
}

/// Runs the class benchmark for each pilot and renders it.
pub(super) fn run(
    pilots: &[(&'static str, Config)],
    lp: &LoopParams,
    b: &Batch,
    out: &mut String,
) -> anyhow::Result<()> {
    let (class, n, seed, jobs, as_json) = (b.class, b.n, b.seed, b.jobs, b.json);
    let mut docs = Vec::new();
    for (name, cfg) in pilots {
        let r = class_bench::run_class(cfg, lp, class, n, seed, jobs)?;
        if as_json {
            docs.push(report_json(name, class, seed, &r));
        } else {
            out.push_str(&report_text(name, class, seed, &r));
        }
    }
    if as_json {
        let doc = if docs.len() == 1 {
            docs[0].clone()
        } else {
            json!(docs)
        };
        writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(())
}

fn report_text(pilot: &str, class: RandomClass, seed: u64, r: &[ClassResult]) -> String {
    let t = runner::totals(r.iter().map(|x| &x.summary));
    let q = class_bench::ratio_stats(r);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Class {} benchmark, {pilot} pilot, seed {seed}: {}/{} settled ({:.1} %), {} collisions ({} with the speaker), {} timeouts; mean time to settle {:.1} s; min clearance {:.3} m",
        class.label(),
        t.settled,
        t.runs,
        100.0 * t.settled_rate,
        t.collisions,
        t.speaker_collisions,
        t.timeouts,
        t.mean_settle_time_s,
        t.min_clearance_m,
    );
    let _ = writeln!(
        s,
        "  path / shortest collision-free path (settled runs): mean {:.2}, max {:.2}, {}/{} within 1.5",
        q.mean, q.max, q.within_1_5, q.runs
    );
    for x in r
        .iter()
        .filter(|x| x.summary.world.outcome != Outcome::Success)
    {
        let _ = writeln!(
            s,
            "  {:<22} {:>9} at {:5.1} s  start {:.2} m  shortest {}  end {:.2} m {:6.1}°",
            x.name,
            x.summary.world.outcome.as_str(),
            x.summary.world.time_s,
            x.start_distance_m,
            x.shortest_m.map_or("-".into(), |v| format!("{v:.2} m")),
            x.summary.world.final_distance_m,
            x.summary.world.final_bearing_deg,
        );
    }
    s
}

fn report_json(pilot: &str, class: RandomClass, seed: u64, r: &[ClassResult]) -> serde_json::Value {
    let t = runner::totals(r.iter().map(|x| &x.summary));
    json!({
        "pilot": pilot,
        "class": class.label(),
        "seed": seed,
        "totals": t,
        "path_ratio": class_bench::ratio_stats(r),
        "runs": r.iter().map(|x| json!({
            "name": x.name,
            "outcome": x.summary.world.outcome.as_str(),
            "time_s": x.summary.world.time_s,
            "min_clearance_m": x.summary.world.min_clearance_m,
            "path_length_m": x.summary.world.path_length_m,
            "shortest_m": x.shortest_m,
            "path_ratio": x.path_ratio(),
        })).collect::<Vec<_>>(),
    })
}
