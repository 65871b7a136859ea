//! `phonotaxis simulate`: the closed loop on a scenario, the paper's Table II
//! (27 cases beside the paper's ○/×), or the randomized benchmark.
//!
//! The run's outcome is printed (text or `--json`); the exit code is 0
//! whenever the simulation ran, whatever its outcome.

use crate::config::Config;
use crate::sim::lockstep::{LoopParams, Outcome, RunSummary};
use crate::sim::mics::BurstSpec;
use crate::sim::plots::{self, MapStyle};
use crate::sim::runner::{self, RandomResult, Table2Result};
use crate::sim::{Scenario, Target};
use anyhow::Context as _;
use serde_json::json;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Which pilot to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PilotArg {
    /// `[pilot]` and `[safety]` as configured (the shipped file: the
    /// improved pilot with the safety governor).
    Config,
    /// Every improvement off and no governor: the paper's controller
    /// exactly as published.
    Paper,
    /// Every improvement on, other `[pilot]` values and `[safety]` as
    /// configured (the governor is on unless the file turns it off).
    Improved,
    /// Both `paper` and `improved`, side by side (Table II, random).
    Both,
}

/// Image format of `--plot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PlotFormat {
    /// Bitmap images.
    Png,
    /// Vector images.
    Svg,
}

impl PlotFormat {
    fn ext(self) -> &'static str {
        match self {
            PlotFormat::Png => "png",
            PlotFormat::Svg => "svg",
        }
    }
}

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["scenario", "table2", "random"])))]
pub(super) struct Args {
    /// A built-in scenario (`empty-room`, `fig4-wall`, `table2`,
    /// `table2-low-p3-s45`, …), a random one (`random-<seed>-<index>`), or a
    /// scenario TOML file.
    #[arg(long, value_name = "NAME|FILE")]
    scenario: Option<String>,
    /// The paper's Table II: 27 runs beside the paper's outcomes.
    #[arg(long)]
    table2: bool,
    /// N random start poses and obstacle layouts.
    #[arg(long, value_name = "N")]
    random: Option<u64>,
    /// With --random: the layout class (mixed, concave, corridor, wall-gap,
    /// clutter, model-error, reverberant), reported with the path-length ratio.
    #[arg(long, value_name = "CLASS", requires = "random")]
    class: Option<String>,
    /// Seed: the scenario's noise seed, or the random layouts' seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Configuration file (default: the shipped configuration, as in
    /// config/phonotaxis.toml: the improved pilot with the safety governor).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Which pilot.
    #[arg(long, value_enum, default_value = "config")]
    pilot: PilotArg,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Write the trajectory over the map and the time series of the paper's
    /// Figs. 8–10 into DIR (`trajectory.png`, `timeseries.png`).
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Image format of `--plot`.
    #[arg(long, value_enum, default_value = "png", requires = "plot")]
    plot_format: PlotFormat,
    /// Write the time series of a scenario run as CSV, or (`.mcap`) the
    /// run as a recording with the ground truth (docs/recording.md).
    #[arg(long, value_name = "FILE.csv|FILE.mcap")]
    record: Option<PathBuf>,
    /// Threads for batches (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Override the scenario's time limit, s.
    #[arg(long, value_name = "S")]
    timeout: Option<f64>,
    /// Speaker bursts "ON,OFF" seconds (default: continuous noise).
    #[arg(long, value_name = "ON,OFF")]
    bursts: Option<String>,
}

fn load_config(path: Option<&Path>) -> anyhow::Result<Config> {
    Ok(match path {
        Some(p) => Config::from_file(p)?,
        None => Config::shipped(),
    })
}

fn with_pilot(base: &Config, which: PilotArg) -> Config {
    let mut c = base.clone();
    match which {
        PilotArg::Config | PilotArg::Both => {}
        // `set_all`, not the presets: the file's other `[pilot]` values
        // stay (they are what `--pilot improved` documents, and what a
        // recording's configuration shows).
        PilotArg::Paper => {
            c.pilot.set_all(false);
            // The paper's controller exactly: no governor either.
            c.safety.enabled = false;
            c.map.enabled = false;
            // Eq. 8 from the total level, as published.
            c.localizer.direct_sound_distance = false;
        }
        PilotArg::Improved => {
            c.pilot.set_all(true);
        }
    }
    c
}

/// The pilot's label in the reports (text, JSON, plot titles).
fn pilot_name(c: &Config) -> &'static str {
    let p = &c.pilot;
    match (!p.any_enabled(), p.all_enabled(), c.safety.enabled) {
        (true, _, false) => "paper",
        (true, _, true) => "paper+governor",
        (_, true, true) => "improved+governor",
        (_, true, false) => "improved (no governor)",
        (_, _, true) => "custom+governor",
        (_, _, false) => "custom (no governor)",
    }
}

/// `<class>-<seed>-<index>`: a layout of `--random N --class C`.
fn class_by_name(spec: &str, cfg: &Config) -> Option<anyhow::Result<Scenario>> {
    use crate::sim::random_classes::{RandomClass, class_scenario};
    RandomClass::ALL.into_iter().find_map(|c| {
        let rest = spec.strip_prefix(c.label())?.strip_prefix('-')?;
        let (seed, index) = rest.split_once('-')?;
        let params = crate::sim::random::RandomParams {
            body_radius_m: cfg.robot.body_radius_m,
            ..Default::default()
        };
        let (seed, index) = (seed.parse().ok()?, index.parse().ok()?);
        Some(class_scenario(c, seed, index, &params, cfg.controller.r_s_m).map_err(Into::into))
    })
}

/// `random-<seed>-<index>`: the randomized benchmark's scenario.
fn random_by_name(spec: &str, cfg: &Config) -> Option<Scenario> {
    let rest = spec.strip_prefix("random-")?;
    let (seed, index) = rest.split_once('-')?;
    let params = crate::sim::random::RandomParams {
        body_radius_m: cfg.robot.body_radius_m,
        ..Default::default()
    };
    Some(crate::sim::random::random_scenario(
        seed.parse().ok()?,
        index.parse().ok()?,
        &params,
    ))
}

/// A scenario by file, random name or built-in name (also `run --sim` and
/// `sim-node`).
pub(super) fn load_scenario(spec: &str, cfg: &Config) -> anyhow::Result<Scenario> {
    let path = Path::new(spec);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        Ok(Scenario::from_file(path)?)
    } else if let Some(s) = random_by_name(spec, cfg) {
        Ok(s)
    } else if let Some(s) = class_by_name(spec, cfg) {
        s
    } else {
        Ok(Scenario::builtin(spec)?)
    }
}

fn parse_bursts(s: &str) -> anyhow::Result<BurstSpec> {
    let (on, off) = s
        .split_once(',')
        .context("--bursts wants ON,OFF in seconds, e.g. 0.2,0.1")?;
    let on: f64 = on.trim().parse().context("--bursts: ON is not a number")?;
    let off: f64 = off
        .trim()
        .parse()
        .context("--bursts: OFF is not a number")?;
    Ok(BurstSpec {
        on_s: on,
        off_s: off,
        ramp_s: (on / 10.0).min(0.01),
    })
}

fn jobs(a: &Args) -> usize {
    a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    })
}

/// Runs the subcommand.
pub(super) fn run(a: &Args) -> anyhow::Result<ExitCode> {
    let base = load_config(a.config.as_deref())?;
    let lp = LoopParams {
        bursts: a.bursts.as_deref().map(parse_bursts).transpose()?,
        ..LoopParams::default()
    };
    let pilots: Vec<Config> = match a.pilot {
        PilotArg::Both => vec![
            with_pilot(&base, PilotArg::Paper),
            with_pilot(&base, PilotArg::Improved),
        ],
        p => vec![with_pilot(&base, p)],
    };
    let started = std::time::Instant::now();
    let mut out = String::new();
    if let Some(spec) = &a.scenario {
        let mut s = load_scenario(spec, &base)?;
        if let Some(seed) = a.seed {
            s.seed = seed;
        }
        if let Some(t) = a.timeout {
            s.timeout_s = t;
        }
        let cfg = &pilots[0];
        scenario_run(a, cfg, &s, &lp, &mut out)?;
    } else if a.table2 {
        let mut all = Vec::new();
        for cfg in &pilots {
            all.push((
                pilot_name(cfg),
                runner::run_table2(cfg, &lp, a.seed, jobs(a))?,
            ));
        }
        if a.json {
            let v: Vec<_> = all.iter().map(|(n, r)| table2_json(n, r)).collect();
            let doc = if v.len() == 1 { v[0].clone() } else { json!(v) };
            writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
        } else {
            for (n, r) in &all {
                out.push_str(&table2_text(n, r));
            }
        }
    } else if let (Some(n), Some(class)) = (a.random, &a.class) {
        let class = super::simulate_class::parse(class)?;
        let named: Vec<(&'static str, Config)> =
            pilots.iter().map(|c| (pilot_name(c), c.clone())).collect();
        let seed = a.seed.unwrap_or(1);
        let batch = super::simulate_class::Batch {
            class,
            n,
            seed,
            jobs: jobs(a),
            json: a.json,
        };
        super::simulate_class::run(&named, &lp, &batch, &mut out)?;
    } else if let Some(n) = a.random {
        let seed = a.seed.unwrap_or(1);
        let mut all = Vec::new();
        for cfg in &pilots {
            all.push((
                pilot_name(cfg),
                runner::run_random(cfg, &lp, n, seed, jobs(a))?,
            ));
        }
        if a.json {
            let v: Vec<_> = all.iter().map(|(n, r)| random_json(n, seed, r)).collect();
            let doc = if v.len() == 1 { v[0].clone() } else { json!(v) };
            writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
        } else {
            for (n, r) in &all {
                out.push_str(&random_text(n, seed, r));
            }
        }
    }
    if !a.json {
        writeln!(out, "(wall time {:.2} s)", started.elapsed().as_secs_f64())?;
    }
    std::io::stdout().write_all(out.as_bytes())?;
    Ok(ExitCode::SUCCESS)
}

fn target_name(t: Option<Target>) -> String {
    t.map(Target::label).unwrap_or_default()
}

fn opt_round(x: Option<f64>, digits: i32) -> Option<f64> {
    x.map(|x| round(x, digits))
}

fn summary_json(s: &RunSummary) -> serde_json::Value {
    json!({
        "outcome": s.world.outcome.as_str(),
        "settled": s.world.outcome == Outcome::Success,
        "collision": s.world.outcome == Outcome::Collision,
        "time_s": round(s.world.time_s, 3),
        "settled_s": opt_round(s.world.settled_s, 3),
        "first_entry_s": opt_round(s.world.first_entry_s, 3),
        "overshoot_m": round(s.world.overshoot_m, 4),
        "min_distance_m": round(s.world.min_distance_m, 4),
        "min_clearance_m": round(s.world.min_clearance_m, 4),
        "collided_with": (s.world.outcome == Outcome::Collision).then(|| target_name(s.world.collided_with)),
        "final_distance_m": round(s.world.final_distance_m, 4),
        "final_bearing_deg": round(s.world.final_bearing_deg, 2),
        "path_length_m": round(s.world.path_length_m, 3),
        "estimates": s.estimates.0,
        "valid_estimates": s.estimates.1,
        "faulted_steps": s.faulted_steps,
        "clipped_samples": s.clipped_samples,
    })
}

fn round(x: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (x * k).round() / k
}

fn scenario_run(
    a: &Args,
    cfg: &Config,
    s: &Scenario,
    lp: &LoopParams,
    out: &mut String,
) -> anyhow::Result<()> {
    let mcap = a
        .record
        .as_deref()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"));
    let lp = LoopParams {
        trace: a.plot.is_some() || (a.record.is_some() && mcap.is_none()),
        ..*lp
    };
    let (summary, trace) = match mcap {
        Some(path) => run_recorded(cfg, s, &lp, path)?,
        None => runner::run_scenario(cfg, s, &lp)?,
    };
    if let (Some(path), Some(t), None) = (&a.record, &trace, mcap) {
        let f = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        t.write_csv(std::io::BufWriter::new(f))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let (Some(dir), Some(t)) = (&a.plot, &trace) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let world = s.world()?;
        let title = format!(
            "{} ({} pilot): {} after {:.1} s",
            s.name,
            pilot_name(cfg),
            outcome_text(&summary),
            summary.world.time_s
        );
        let style = MapStyle {
            body_radius_m: cfg.robot.body_radius_m,
            r_s_m: s.success.target_distance_m.unwrap_or(cfg.controller.r_s_m),
            tolerance_m: s.success.distance_tolerance_m,
        };
        plots::write_trajectory(
            &dir.join(format!("trajectory.{}", a.plot_format.ext())),
            &title,
            &world,
            t.samples(),
            t.map_cells(),
            &style,
        )?;
        plots::write_time_series(
            &dir.join(format!("timeseries.{}", a.plot_format.ext())),
            &s.name,
            t.samples(),
            style.r_s_m,
            cfg.localizer.mic_spacing_m,
            s.acoustics.speed_of_sound_mps,
        )?;
    }
    if a.json {
        let mut v = summary_json(&summary);
        v["scenario"] = json!(s.name);
        v["pilot"] = json!(pilot_name(cfg));
        v["seed"] = json!(s.seed);
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        let (n, valid) = summary.estimates;
        writeln!(
            out,
            "{} ({} pilot, seed {}): {} after {:.2} s",
            s.name,
            pilot_name(cfg),
            s.seed,
            outcome_text(&summary),
            summary.world.time_s
        )?;
        writeln!(
            out,
            "  settled {}, first entry {}, overshoot past r_s {:.3} m (closest {:.3} m)",
            secs_or_dash(summary.world.settled_s),
            secs_or_dash(summary.world.first_entry_s),
            summary.world.overshoot_m,
            summary.world.min_distance_m
        )?;
        writeln!(
            out,
            "  final distance {:.3} m, bearing {:.1}°, path {:.2} m, min clearance {:.3} m",
            summary.world.final_distance_m,
            summary.world.final_bearing_deg,
            summary.world.path_length_m,
            summary.world.min_clearance_m
        )?;
        writeln!(
            out,
            "  estimates {n} ({:.0} % valid)",
            if n > 0 {
                100.0 * valid as f64 / n as f64
            } else {
                0.0
            }
        )?;
    }
    Ok(())
}

fn mark(success: bool) -> &'static str {
    if success { "○" } else { "×" }
}

/// "collision (speaker)", "settled", "timeout".
fn outcome_text(s: &RunSummary) -> String {
    match s.world.outcome {
        Outcome::Collision => format!("collision ({})", target_name(s.world.collided_with)),
        Outcome::Success => "settled".to_owned(),
        Outcome::Timeout => "timeout".to_owned(),
    }
}

fn secs_or_dash(t: Option<f64>) -> String {
    t.map_or_else(|| "--".to_owned(), |t| format!("{t:.1} s"))
}

fn opt_cell(t: Option<f64>) -> String {
    t.map_or_else(|| "--".to_owned(), |t| format!("{t:.1}"))
}

/// The success criterion in one line, for the reports.
const CRITERION: &str = "settled = within r_s ± 0.10 m, facing the source within ±10°, \
slower than 0.02 m/s for 2 s, then no contact for 3 s more; \
first entry = the paper's \"reached\" (r_s ± 0.15 m, ±15°)";

fn table2_text(pilot: &str, results: &[Table2Result]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Table II, {pilot} pilot ({CRITERION})");
    let _ = writeln!(
        s,
        "No. obstacle pos  σ    paper settled reached | outcome                end s  settle s  entry s  overshoot m  min clearance m"
    );
    for r in results {
        let c = &r.case;
        let o = &r.summary;
        let _ = writeln!(
            s,
            "{:>3} {:<8} p{} {:>3.0}°   {}      {}       {}    | {:<22} {:>5.1} {:>9} {:>8} {:>12.3} {:>16.3}",
            c.row,
            c.obstacle.label(),
            c.position,
            c.sigma_deg,
            mark(c.paper_success),
            mark(o.world.outcome == Outcome::Success),
            mark(r.reached()),
            outcome_text(o),
            o.world.time_s,
            opt_cell(o.world.settled_s),
            opt_cell(o.world.first_entry_s),
            o.world.overshoot_m,
            o.world.min_clearance_m
        );
    }
    let t = table2_totals(results);
    let _ = writeln!(
        s,
        "settled {}/27 (paper's ○ 20/27), agreement {}/27; reached (first entry) {}/27, agreement {}/27; \
         no-obstacle settled {}/9; collisions {} ({} with the speaker), timeouts {}; \
         overshoot past r_s max {:.3} m; min clearance {:.3} m\n",
        t.all.settled,
        t.agreements,
        t.all.first_entries,
        t.agreements_reached,
        t.no_obstacle.settled,
        t.all.collisions,
        t.all.speaker_collisions,
        t.all.timeouts,
        t.all.max_overshoot_m,
        t.all.min_clearance_m
    );
    s
}

struct Table2Totals {
    all: runner::RandomTotals,
    no_obstacle: runner::RandomTotals,
    agreements: usize,
    agreements_reached: usize,
}

fn table2_totals(results: &[Table2Result]) -> Table2Totals {
    Table2Totals {
        all: runner::totals(results.iter().map(|r| &r.summary)),
        no_obstacle: runner::totals(results.iter().take(9).map(|r| &r.summary)),
        agreements: results.iter().filter(|r| r.agrees()).count(),
        agreements_reached: results.iter().filter(|r| r.agrees_reached()).count(),
    }
}

fn table2_json(pilot: &str, results: &[Table2Result]) -> serde_json::Value {
    let cases: Vec<_> = results
        .iter()
        .map(|r| {
            let c = &r.case;
            let mut v = summary_json(&r.summary);
            v["name"] = json!(c.scenario.name);
            v["row"] = json!(c.row);
            v["obstacle"] = json!(c.obstacle.label());
            v["position"] = json!(format!("p{}", c.position));
            v["start_m"] = json!(c.start_m);
            v["sigma_deg"] = json!(c.sigma_deg);
            v["paper"] = json!(if c.paper_success {
                "success"
            } else {
                "failure"
            });
            v["agrees"] = json!(r.agrees());
            v["reached"] = json!(r.reached());
            v["agrees_reached"] = json!(r.agrees_reached());
            v
        })
        .collect();
    let t = table2_totals(results);
    json!({
        "pilot": pilot,
        "criterion": CRITERION,
        "cases": cases,
        "totals": {
            "cases": results.len(),
            "settled": t.all.settled,
            "paper_successes": results.iter().filter(|r| r.case.paper_success).count(),
            "agreements": t.agreements,
            "reached": t.all.first_entries,
            "agreements_reached": t.agreements_reached,
            "no_obstacle_settled": t.no_obstacle.settled,
            "collisions": t.all.collisions,
            "speaker_collisions": t.all.speaker_collisions,
            "timeouts": t.all.timeouts,
            "max_overshoot_m": round(t.all.max_overshoot_m, 4),
            "min_clearance_m": round(t.all.min_clearance_m, 4),
        }
    })
}

fn totals_row(label: &str, t: &runner::RandomTotals) -> String {
    format!(
        "  {label:<6} {:>5} {:>8} ({:5.1} %) {:>5} ({:>4}) {:>8} {:>8} {:>13.3} {:>10} {:>10} {:>12.3}",
        t.runs,
        t.settled,
        100.0 * t.settled_rate,
        t.collisions,
        t.speaker_collisions,
        t.timeouts,
        t.first_entries,
        t.min_clearance_m,
        if t.settled > 0 {
            format!("{:.1}", t.mean_settle_time_s)
        } else {
            "--".to_owned()
        },
        if t.first_entries > 0 {
            format!("{:.1}", t.mean_first_entry_s)
        } else {
            "--".to_owned()
        },
        t.max_overshoot_m
    )
}

fn random_text(pilot: &str, seed: u64, results: &[RandomResult]) -> String {
    let t = runner::random_totals(results);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Random benchmark, {pilot} pilot, seed {seed}: {}/{} settled ({:.1} %), {} collisions ({} with the speaker), {} timeouts; mean time to settle {:.1} s",
        t.settled,
        t.runs,
        100.0 * t.settled_rate,
        t.collisions,
        t.speaker_collisions,
        t.timeouts,
        t.mean_settle_time_s
    );
    let _ = writeln!(
        s,
        "  class   runs  settled            collisions (speaker) timeouts  entered min clearance  settle s   entry s  overshoot m"
    );
    for (c, ct) in runner::class_totals(results) {
        let _ = writeln!(s, "{}", totals_row(c.label(), &ct));
    }
    let _ = writeln!(s, "{}", totals_row("all", &t));
    for r in results
        .iter()
        .filter(|r| r.summary.world.outcome != Outcome::Success)
    {
        let _ = writeln!(
            s,
            "  {:<16} {:<5} {:>9} at {:5.1} s  obstacles {} ({} high)  start {:.2} m  end {:.2} m {:6.1}°  {}",
            r.name,
            r.class.label(),
            r.summary.world.outcome.as_str(),
            r.summary.world.time_s,
            r.obstacles.0,
            r.obstacles.1,
            r.start_distance_m,
            r.summary.world.final_distance_m,
            r.summary.world.final_bearing_deg,
            target_name(r.summary.world.collided_with)
        );
    }
    s.push('\n');
    s
}

fn random_json(pilot: &str, seed: u64, results: &[RandomResult]) -> serde_json::Value {
    let runs: Vec<_> = results
        .iter()
        .map(|r| {
            let mut v = summary_json(&r.summary);
            v["name"] = json!(r.name);
            v["class"] = json!(r.class.label());
            v["obstacles"] = json!(r.obstacles.0);
            v["high_obstacles"] = json!(r.obstacles.1);
            v["start_distance_m"] = json!(round(r.start_distance_m, 3));
            v
        })
        .collect();
    let classes: serde_json::Map<String, serde_json::Value> = runner::class_totals(results)
        .into_iter()
        .map(|(c, t)| (c.label().to_owned(), json!(t)))
        .collect();
    json!({
        "pilot": pilot,
        "seed": seed,
        "criterion": CRITERION,
        "runs": runs,
        "classes": classes,
        "totals": runner::random_totals(results),
    })
}

/// Runs `scenario` in lockstep, recording it to `path` (`--record X.mcap`).
fn run_recorded(
    cfg: &Config,
    scenario: &Scenario,
    lp: &LoopParams,
    path: &Path,
) -> anyhow::Result<(RunSummary, Option<crate::sim::record::Trace>)> {
    use crate::record::sim::{SimRecording, world_json};
    let mut l = crate::sim::Lockstep::new(cfg, scenario, lp)?;
    let (world, points) = world_json(l.world());
    let rec = SimRecording::create(path, cfg, l.onboard_params(), &world, points)?;
    l.record_to(rec);
    let summary = l.run();
    if let Some(r) = l.take_recording() {
        r.finish()?;
    }
    Ok((summary, l.take_trace()))
}
