//! A run recorded by `run --sim --record` replays through the
//! same control core bit for bit with its own configuration, and a changed
//! gain shows as a difference (text, exit code and `--plot`).

#![allow(clippy::unwrap_used)]

use crate::record_support;

use phonotaxis::config::Config;
use phonotaxis::record::mcap_read::McapFile;
use phonotaxis::replay::{recorded_config, replay, streams::Streams};
use std::process::Command;

#[test]
fn a_sim_run_replays_bit_identically_and_a_changed_gain_differs() {
    let dir = tempfile::tempdir().unwrap();
    let (path, err) = record_support::record_sim_run(dir.path(), 4.0, &[]);
    let file = McapFile::open(&path).unwrap();
    assert!(!file.truncated, "the recorder finished the file: {err}");

    let same = replay(&file, None).unwrap();
    assert!(same.ticks > 400, "{} ticks", same.ticks);
    assert!(
        same.pairs.iter().any(|p| p.recorded[0].abs() > 0.5),
        "the robot drove (otherwise bit-identity proves little)"
    );
    assert_eq!(same.diverged, 0, "first: {:?}", same.first_divergence);
    assert!(same.warnings.is_empty(), "{:?}", same.warnings);

    // A changed bearing gain: the setpoints differ once the robot steers.
    let streams = Streams::parse(&file).unwrap();
    let mut cfg: Config = recorded_config(&streams).unwrap();
    cfg.controller.k_phi *= 1.5;
    let changed = replay(&file, Some(cfg.clone())).unwrap();
    assert!(changed.diverged > 0);
    assert!(
        changed.max_abs_diff_radps > 1e-3,
        "{}",
        changed.max_abs_diff_radps
    );

    // The command line: exit 0 and "bit-identical"; exit 1, the first
    // difference and a plot with the changed gain.
    let bin = env!("CARGO_BIN_EXE_phonotaxis");
    let ok = Command::new(bin).arg("replay").arg(&path).output().unwrap();
    let text = String::from_utf8_lossy(&ok.stdout);
    assert!(ok.status.success(), "{text}");
    assert!(text.contains("bit-identical"), "{text}");
    let toml_path = dir.path().join("changed.toml");
    std::fs::write(&toml_path, toml::to_string(&cfg).unwrap()).unwrap();
    let plot = dir.path().join("diff.png");
    let bad = Command::new(bin)
        .arg("replay")
        .arg(&path)
        .arg("--config")
        .arg(&toml_path)
        .arg("--plot")
        .arg(&plot)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&bad.stdout);
    assert_eq!(bad.status.code(), Some(1), "{text}");
    assert!(text.contains("setpoints differ on"), "{text}");
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
}

#[test]
fn a_truncated_or_foreign_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, b"not an mcap file at all").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .arg("replay")
        .arg(&p)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("bad magic"), "{err}");
}

#[test]
fn a_simulator_recording_has_the_ground_truth_and_replays_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let file = record_simulation(dir.path(), "table2-none-p1-s45", "6");
    assert!(!file.truncated);
    let truth: Vec<_> = file.on("/sim/truth").collect();
    assert!(truth.len() > 1000, "{} truth messages", truth.len());
    let last: serde_json::Value =
        serde_json::from_slice(file.data(truth[truth.len() - 1])).unwrap();
    assert!(last["true_bearing_rad"].as_f64().unwrap().is_finite());
    let world: serde_json::Value =
        serde_json::from_slice(file.data(file.on("/sim/world").next().unwrap())).unwrap();
    assert!(world["room_m"].as_array().unwrap().len() >= 3);

    let same = replay(&file, None).unwrap();
    assert!(same.ticks > 1000);
    assert!(same.pairs.iter().any(|p| p.recorded[0].abs() > 0.5));
    assert_eq!(same.diverged, 0, "first: {:?}", same.first_divergence);

    let streams = Streams::parse(&file).unwrap();
    let mut cfg = recorded_config(&streams).unwrap();
    cfg.controller.k_phi *= 1.5;
    assert!(replay(&file, Some(cfg)).unwrap().diverged > 0);
}

/// `simulate --scenario NAME --timeout S --record DIR/sim.mcap`, opened.
fn record_simulation(dir: &std::path::Path, name: &str, timeout_s: &str) -> McapFile {
    let path = dir.join("sim.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(["simulate", "--scenario", name, "--timeout", timeout_s])
        .arg("--record")
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    McapFile::open(&path).unwrap()
}

/// The `robot_map` updates of a recording's `/scene`.
fn map_updates(file: &McapFile) -> Vec<serde_json::Value> {
    file.on("/scene")
        .map(|m| serde_json::from_slice::<serde_json::Value>(file.data(m)).unwrap())
        .filter(|v| v["entities"][0]["id"] == "robot_map")
        .collect()
}

/// Every cube of the last map update, taken from `odom` to the room by
/// `odom_in_room` (x, y, heading), lies on one of `scenario`'s surfaces
/// within two cells; returns how many cubes there are.
fn map_on_surfaces(maps: &[serde_json::Value], scenario: &str, odom_in_room: [f64; 3]) -> usize {
    let last = &maps[maps.len() - 1]["entities"][0];
    assert_eq!(last["frame_id"], "odom");
    let cubes = last["cubes"].as_array().unwrap();
    let world = phonotaxis::sim::Scenario::builtin(scenario)
        .unwrap()
        .world()
        .unwrap();
    let [ox, oy, h] = odom_in_room;
    let (sn, cs) = h.sin_cos();
    for c in cubes {
        let p = &c["pose"]["position"];
        let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
        let (x, y) = (ox + cs * x - sn * y, oy + sn * x + cs * y);
        let (gap, _) = world.clearance(phonotaxis::sim::Vec2::new(x, y), 0.0);
        assert!(
            gap.abs() <= 0.08,
            "({x:.3}, {y:.3}) is {gap:.3} m off a surface"
        );
    }
    cubes.len()
}

/// The simulator's recording draws the robot's map in `/scene`:
/// a `robot_map` entity every 0.5 s whose cubes — the occupied cells, in
/// the room frame — lie on the room's real surfaces within two cells.
#[test]
fn a_simulator_recording_shows_the_robots_map_on_the_real_surfaces() {
    let dir = tempfile::tempdir().unwrap();
    let name = "table2-high-p1-s45";
    let maps = map_updates(&record_simulation(dir.path(), name, "20"));
    // 20 s at one update per 0.5 s.
    assert!(
        (38..=42).contains(&maps.len()),
        "{} map updates",
        maps.len()
    );
    // The simulator's `odom` is the room.
    let n = map_on_surfaces(&maps, name, [0.0, 0.0, 0.0]);
    assert!(n >= 40, "{n} cubes");
}

/// The daemon's recording (`run --sim`) carries the map too: the control
/// thread's snapshots, in the odometry frame, which starts at the start
/// pose.
#[test]
fn a_daemon_recording_shows_the_robots_map_on_the_real_surfaces() {
    let dir = tempfile::tempdir().unwrap();
    let name = "table2-high-p1-s45";
    let (path, err) = record_support::record_sim_run(dir.path(), 4.0, &["--scenario", name]);
    let file = McapFile::open(&path).unwrap();
    let maps = map_updates(&file);
    assert!(maps.len() >= 5, "{} map updates: {err}", maps.len());
    let start = phonotaxis::sim::Scenario::builtin(name)
        .unwrap()
        .start_pose();
    let n = map_on_surfaces(&maps, name, [start.x_m, start.y_m, start.heading_rad]);
    assert!(n >= 5, "{n} cubes");
    // The snapshots leave replay bit-identical.
    let same = replay(&file, None).unwrap();
    assert_eq!(same.diverged, 0, "first: {:?}", same.first_divergence);
}
