//! The full lockstep closed loop (audio synthesis + DSP + pilot + physics):
//! determinism per seed, the Table II targets, and bad scenario
//! files.
//!
//! The Table II tests run all 27 cases for each pilot (the paper's obstacle
//! runs end early, in collisions): with this crate's dev profile
//! (`opt-level = 1`, dependencies at 3) the whole file takes ~10 s on the
//! 2-core development machine, so they are normal tests.

#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::pilot::PilotConfig;
use phonotaxis::sim::lockstep::{LoopParams, Outcome};
use phonotaxis::sim::record::{NUMERIC_COLUMNS, TraceSample};
use phonotaxis::sim::runner::{run_scenario, run_table2};
use phonotaxis::sim::{Scenario, Target};
use std::process::Command;

fn config(improved: bool) -> Config {
    Config {
        pilot: PilotConfig::improved_if(improved),
        ..Config::default()
    }
}

fn jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Every number of a sample as its bit pattern (NaN marks included), and
/// the discrete fields as numbers.
fn bits(s: &TraceSample) -> Vec<u64> {
    let mut v: Vec<u64> = NUMERIC_COLUMNS
        .iter()
        .map(|c| (c.get)(s).to_bits())
        .collect();
    v.push(s.memory_points as u64);
    v.push(s.belief as u64);
    v.push(s.search as u64);
    v
}

/// The trajectory of `scenario` with `seed` for `secs` simulated seconds.
fn trajectory(cfg: &Config, name: &str, seed: u64, secs: f64) -> (Vec<Vec<u64>>, String) {
    let mut s = Scenario::builtin(name).unwrap();
    s.seed = seed;
    s.timeout_s = secs;
    let lp = LoopParams {
        trace: true,
        ..LoopParams::default()
    };
    let (summary, trace) = run_scenario(cfg, &s, &lp).unwrap();
    let trace = trace.unwrap();
    assert_eq!(trace.dropped(), 0);
    (
        trace.samples().iter().map(bits).collect(),
        format!("{summary:?}"),
    )
}

#[test]
fn same_seed_gives_a_bit_identical_trajectory() {
    // An obstacle case with everything on: diffraction, reflections, IR
    // noise, mic self-noise, the improved pilot's memory and search.
    let cfg = config(true);
    let (a, sa) = trajectory(&cfg, "table2-high-p1-s90", 7, 8.0);
    let (b, sb) = trajectory(&cfg, "table2-high-p1-s90", 7, 8.0);
    assert!(a.len() > 1000, "{} samples", a.len());
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "sample {i} differs");
    }
    // The summary includes min clearance, path length and estimate counts.
    assert_eq!(sa, sb);
}

#[test]
fn different_seeds_give_different_trajectories() {
    let cfg = config(false);
    let (a, _) = trajectory(&cfg, "table2-low-p2-s45", 1, 3.0);
    let (b, _) = trajectory(&cfg, "table2-low-p2-s45", 2, 3.0);
    // Same start, so the first sample agrees; the noise makes the rest
    // drift apart (position bits of the last sample).
    assert_eq!(a[0][1..3], b[0][1..3]);
    let n = a.len().min(b.len()) - 1;
    assert_ne!(a[n][1..4], b[n][1..4], "x, y, heading after 3 s");
    let differing = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    assert!(differing > a.len() / 2, "{differing} of {}", a.len());
}

#[test]
fn table2_paper_pilot_reaches_the_source_in_all_nine_no_obstacle_cases() {
    // The paper's "reached" (first entry into r_s ± 0.15 m, facing within
    // 15°), the Table II target. Settling is another matter: the paper's
    // controller overshoots r_s and runs into the speaker (a later
    // finding), which these runs must report as collisions.
    let r = run_table2(&config(false), &LoopParams::default(), None, jobs()).unwrap();
    let none: Vec<_> = r.iter().take(9).collect();
    for c in &none {
        assert_eq!(c.case.obstacle.label(), "none");
        let s = &c.summary;
        let name = &c.case.scenario.name;
        assert!(c.reached(), "{name}: {s:?}");
        assert!(s.world.first_entry_s.is_some_and(|t| t < 60.0), "{name}");
        // Never a clean result for a run that touched something.
        if s.world.outcome == Outcome::Collision {
            assert!(s.world.min_clearance_m < 0.0, "{name}: {s:?}");
            assert!(s.world.collided_with.is_some(), "{name}");
        }
    }
}

#[test]
fn table2_improved_pilot_reaches_all_27_without_touching_an_obstacle() {
    // The Table II target (27/27 without running into the box or a wall) on
    // the first entry. Whether the robot then settles without touching the
    // speaker is the pilot's arrive-and-stay (robot side);
    // until then a run may only end in a collision with the speaker,
    // after reaching it, and is counted as such.
    let r = run_table2(&config(true), &LoopParams::default(), None, jobs()).unwrap();
    assert_eq!(r.len(), 27);
    let failed: Vec<String> = r
        .iter()
        .filter(|c| {
            !c.reached()
                || (c.summary.world.outcome == Outcome::Collision
                    && c.summary.world.collided_with != Some(Target::Speaker))
        })
        .map(|c| format!("{}: {:?}", c.case.scenario.name, c.summary))
        .collect();
    assert!(failed.is_empty(), "{failed:?}");
    for c in &r {
        let s = &c.summary;
        assert_eq!(
            s.world.outcome == Outcome::Success,
            s.world.settled_s.is_some() && s.world.min_clearance_m >= 0.0,
            "{}: a success is settled and untouched",
            c.case.scenario.name
        );
    }
}

fn load_err(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let e = Scenario::from_file(&path).unwrap_err();
    format!("{e:#}")
}

#[test]
fn nan_or_infinite_scenario_values_are_named() {
    // Every float key of the format, one at a time.
    let cases = [
        ("", "timeout_s", "timeout_s"),
        ("[speaker]\n", "level_db", "speaker.level_db"),
        ("[speaker]\n", "body_radius_m", "speaker.body_radius_m"),
        ("[robot]\n", "heading_deg", "robot.heading_deg"),
        (
            "[success]\n",
            "target_distance_m",
            "success.target_distance_m",
        ),
        (
            "[success]\n",
            "distance_tolerance_m",
            "success.distance_tolerance_m",
        ),
        (
            "[success]\n",
            "heading_tolerance_deg",
            "success.heading_tolerance_deg",
        ),
        (
            "[sensors]\n",
            "ir_noise_std_at_max_m",
            "sensors.ir_noise_std_at_max_m",
        ),
        ("[sensors]\n", "ir_dropout_prob", "sensors.ir_dropout_prob"),
        (
            "[sensors]\n",
            "ir_beam_half_angle_deg",
            "sensors.ir_beam_half_angle_deg",
        ),
        (
            "[sensors]\n",
            "encoder_dropout_prob",
            "sensors.encoder_dropout_prob",
        ),
        (
            "[acoustics]\n",
            "wall_reflection_coefficient",
            "acoustics.wall_reflection_coefficient",
        ),
        (
            "[acoustics]\n",
            "diffraction_freq_hz",
            "acoustics.diffraction_freq_hz",
        ),
        (
            "[acoustics]\n",
            "speed_of_sound_mps",
            "acoustics.speed_of_sound_mps",
        ),
        (
            "[acoustics]\n",
            "mic_self_noise_db",
            "acoustics.mic_self_noise_db",
        ),
        ("[plant]\n", "mass_scale", "plant.mass_scale"),
        ("[plant]\n", "inertia_scale", "plant.inertia_scale"),
        ("[plant]\n", "half_track_scale", "plant.half_track_scale"),
        (
            "[plant]\n",
            "rolling_resistance",
            "plant.rolling_resistance",
        ),
        (
            "[plant]\n",
            "disturbance_torque_nm",
            "plant.disturbance_torque_nm",
        ),
    ];
    for (table, key, path) in cases {
        for bad in ["nan", "inf", "-inf"] {
            let e = load_err(&format!("{table}{key} = {bad}\n"));
            assert!(e.contains("bad.toml"), "{key} = {bad}: {e}");
            assert!(e.contains(path), "{key} = {bad}: {e}");
        }
    }
    // Array elements.
    for (text, path) in [
        ("[robot]\nposition_m = [nan, 1.0]\n", "robot.position_m"),
        ("[speaker]\nposition_m = [1.0, inf]\n", "speaker.position_m"),
        (
            "[plant]\nwheel_radius_scale = [1.0, nan]\n",
            "plant.wheel_radius_scale",
        ),
        (
            "[plant]\ndisturbance_force_n = [nan, 0.0]\n",
            "plant.disturbance_force_n",
        ),
        (
            "[room]\nwalls_m = [[0,0],[4,0],[4,nan],[0,4]]\n",
            "room.walls_m",
        ),
        (
            "[[obstacles]]\nrect = { center_m = [2, nan], size_m = [1, 1] }\n",
            "obstacles[0].rect",
        ),
        (
            "[[obstacles]]\nvertices_m = [[1,1],[2,1],[2,nan]]\n",
            "obstacles[0].vertices_m",
        ),
    ] {
        let e = load_err(text);
        assert!(e.contains(path), "{text}: {e}");
    }
}

#[test]
fn garbage_scenario_files_give_a_clear_error() {
    for (text, want) in [
        ("this is not toml", "bad.toml"),
        ("[speaker]\nlevel_db = \"loud\"\n", "speaker.level_db"),
        ("[speaker]\nvolume = 3\n", "volume"),
        ("\u{0}\u{1}\u{2}", "bad.toml"),
    ] {
        let e = load_err(text);
        assert!(e.contains(want), "{text:?}: {e}");
    }
}

#[test]
fn simulate_cli_rejects_a_nan_scenario_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nan.toml");
    std::fs::write(&path, "[plant]\nmass_scale = nan\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(["simulate", "--scenario", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nan.toml") && err.contains("plant.mass_scale"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "no run was printed");
}

#[test]
fn simulate_plot_writes_both_pngs_and_record_writes_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args([
            "simulate",
            "--scenario",
            "table2-low-p1-s0",
            "--timeout",
            "2",
        ])
        .arg("--plot")
        .arg(dir.path())
        .arg("--record")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["trajectory.png", "timeseries.png"] {
        let bytes = std::fs::read(dir.path().join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{f}");
        assert!(bytes.len() > 10_000, "{f}: {} bytes", bytes.len());
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], phonotaxis::sim::record::csv_header());
    // 2 s at the 200 Hz control rate.
    assert!((399..=402).contains(&(lines.len() - 1)), "{}", lines.len());
}

#[test]
fn simulate_plot_format_svg_writes_svg_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args([
            "simulate",
            "--scenario",
            "table2-high-p1-s0",
            "--timeout",
            "1",
        ])
        .args(["--plot-format", "svg", "--plot"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["trajectory.svg", "timeseries.svg"] {
        let text = std::fs::read_to_string(dir.path().join(f)).unwrap();
        assert!(text.contains("<svg") && text.contains("</svg>"), "{f}");
    }
    assert!(!dir.path().join("trajectory.png").exists());
}

/// `simulate --plot` draws the robot's map: the occupied cells at
/// the end of a run, placed in the world through the start pose, lie on the
/// surfaces the robot passed — the walls and the obstacle's face — within
/// two cells (a hit's cell holds the surface; odometry drifts a little).
#[test]
fn the_plotted_map_lies_on_the_real_surfaces() {
    let cfg = Config::shipped();
    let s = Scenario::builtin("table2-high-p1-s45").unwrap();
    let lp = LoopParams {
        trace: true,
        ..LoopParams::default()
    };
    let (_, trace) = run_scenario(&cfg, &s, &lp).unwrap();
    let cells = trace.unwrap().map_cells().to_vec();
    assert!(cells.len() >= 40, "{} cells", cells.len());
    let world = s.world().unwrap();
    let two_cells = 2.0 * cfg.map.cell_m;
    let mut on_obstacle = 0;
    for &(x, y) in &cells {
        let (gap, target) = world.clearance(phonotaxis::sim::Vec2::new(x, y), 0.0);
        assert!(
            gap.abs() <= two_cells,
            "({x:.3}, {y:.3}) is {gap:.3} m from {target:?}"
        );
        on_obstacle += usize::from(target != Target::Wall);
    }
    assert!(
        on_obstacle >= 10,
        "the obstacle's face: {on_obstacle} cells"
    );
    // With the map off nothing is drawn.
    let mut off = cfg.clone();
    off.map.enabled = false;
    let (_, trace) = run_scenario(&off, &s, &lp).unwrap();
    assert!(trace.unwrap().map_cells().is_empty());
}
