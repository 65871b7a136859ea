//! The occupancy grid's cost per control tick (target: map update
//! plus the governor's query ≤ 50 µs per tick).
//!
//! `cargo bench --bench map`
//!
//! Scenes, each one control tick of the shipped configuration's map:
//! - `map_update_open`: four new "nothing seen" readings (the longest
//!   beams: 20 cells each freed) and one decayed row;
//! - `map_update_and_query_wall`: the robot 0.5 m from a 3 m wall it has
//!   seen (occupied cells along it, unknown space beside), four new
//!   readings, then the governor's query (the unknown-space guard off, as
//!   shipped);
//! - `map_governor_tick_wall`: the whole governor tick (beams, faces and
//!   the grid's points through `Governor::limit`) in the same scene;
//! - `map_governor_tick_wall_moved`: the same wall tick with the robot in
//!   another cell than at the tick before, so the map's memo of its ring
//!   walk misses (as after entering a cell or a change of the map's bits);
//! - `map_governor_tick_open`: the same on open floor the robot has driven
//!   over (free cells only, clear readings): the common tick;
//! - `map_governor_tick_reverse_driven`, `map_governor_tick_reverse_fresh`:
//!   a backward setpoint of the shipped robot (no rear beam), so the
//!   unknown cells behind it count: on the open floor it has driven over
//!   (its footprint free behind it), and on a map that has seen nothing
//!   (every cell behind unknown: the most points, the speed cut to zero);
//! - `map_navigate_replan_wall`, `map_navigate_tick_wall`: the opt-in
//!   navigation layer in the wall scene, the source 2 m away beyond the
//!   wall: one replan, and one tick between replans.

use criterion::{Criterion, criterion_group, criterion_main};
use phonotaxis::config::Config;
use phonotaxis::controller::{IrMeasurement, MAX_IR_SENSORS};
use phonotaxis::map::ObstacleMap;
use phonotaxis::map::navigate::{NavParams, Navigator};
use phonotaxis::pilot::PilotParams;
use phonotaxis::pilot::odometry::OdomPose;
use phonotaxis::safety::{Governor, Scene};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // The map is opt-in for now (docs/navigation.md, "Status").
    let mut cfg = Config::shipped();
    cfg.map.enabled = true;
    let p = PilotParams::from_config(&cfg).expect("shipped config is valid");
    let mp = p.map.expect("the map is on");
    let sp = p.safety.expect("the governor is on in the shipped config");
    let n = p.real_ir;
    let poses = &p.sensor_poses[..n];
    let ages = [0.0; MAX_IR_SENSORS];
    let clear = [IrMeasurement::clear(); MAX_IR_SENSORS];
    // A wall along y = 0.5 m seen while driving 3 m beside it.
    let mut wall = ObstacleMap::new(mp.cell_m);
    for k in 0..600 {
        let pose = OdomPose {
            x_m: 0.005 * f64::from(k),
            y_m: 0.0,
            heading_rad: 0.0,
        };
        let mut ir = clear;
        ir[0] = IrMeasurement::at(0.25 / 60f64.to_radians().sin());
        ir[1] = IrMeasurement::at(0.28);
        wall.update(&mp, &pose, &ir[..n], &ages[..n], poses, 0.005);
    }
    let here = OdomPose {
        x_m: 1.5,
        y_m: 0.0,
        heading_rad: 0.3,
    };
    let mut open = ObstacleMap::new(mp.cell_m);
    c.bench_function("map_update_open", |b| {
        b.iter(|| {
            open.update(&mp, black_box(&here), &clear[..n], &ages[..n], poses, 0.005);
        })
    });
    let mut w = wall.clone();
    let mut ir = clear;
    ir[0] = IrMeasurement::at(0.3);
    c.bench_function("map_update_and_query_wall", |b| {
        b.iter(|| {
            w.update(&mp, black_box(&here), &ir[..n], &ages[..n], poses, 0.005);
            let mut k = 0usize;
            w.obstacles(&mp, &here, sp.governor.keep_radius_m, |x, y| {
                k += usize::from(black_box(x + y).is_finite());
                k < 768
            });
            black_box(k)
        })
    });
    let mut g = Governor::default();
    // Open floor: 3 m driven with nothing seen.
    let mut floor = ObstacleMap::new(mp.cell_m);
    for k in 0..600 {
        let pose = OdomPose {
            x_m: 0.005 * f64::from(k),
            ..here
        };
        floor.update(&mp, &pose, &clear[..n], &ages[..n], poses, 0.005);
    }

    // One governor tick at `here` in each scene.
    let open_scene = Scene {
        ir: &clear[..n],
        ir_age_s: &ages[..n],
        poses,
        pose: here,
        memory: None,
        map: Some((&floor, &mp)),
    };
    let scenes = [
        ("map_governor_tick_open", open_scene),
        (
            "map_governor_tick_wall",
            Scene {
                ir: &ir[..n],
                map: Some((&wall, &mp)),
                ..open_scene
            },
        ),
    ];
    for (name, s) in scenes {
        c.bench_function(name, |b| {
            b.iter(|| black_box(g.limit(&sp, black_box([12.0, 13.0]), 0.005, &s)))
        });
    }
    // The wall scene with the robot in another cell at every tick, so the
    // map's memo of its ring walk never holds (the tick after the robot
    // enters a cell, or after a bit of the map changed).
    let there = OdomPose {
        x_m: here.x_m + mp.cell_m,
        ..here
    };
    let moving = [here, there].map(|pose| Scene {
        ir: &ir[..n],
        map: Some((&wall, &mp)),
        pose,
        ..open_scene
    });
    let mut k = 0usize;
    c.bench_function("map_governor_tick_wall_moved", |b| {
        b.iter(|| {
            k += 1;
            black_box(g.limit(&sp, black_box([12.0, 13.0]), 0.005, &moving[k % 2]))
        })
    });
    let mut fresh = ObstacleMap::new(mp.cell_m);
    fresh.update(&mp, &here, &clear[..n], &ages[..n], poses, 0.005);
    let backward = [
        ("map_governor_tick_reverse_driven", open_scene),
        (
            "map_governor_tick_reverse_fresh",
            Scene {
                map: Some((&fresh, &mp)),
                ..open_scene
            },
        ),
    ];
    for (name, s) in backward {
        c.bench_function(name, |b| {
            b.iter(|| black_box(g.limit(&sp, black_box([-3.0, -2.5]), 0.005, &s)))
        });
    }
    // The navigation layer (opt-in) beside the wall, the source beyond it:
    // a replan (inflate every occupied cell, one wavefront over the window)
    // and a tick between replans (the waypoint's descent only).
    let mut cfg_nav = cfg.clone();
    cfg_nav.map.navigate = true;
    let np = PilotParams::from_config(&cfg_nav)
        .expect("valid")
        .map
        .and_then(|m| m.navigate)
        .expect("navigation on");
    let mut nav = Navigator::default();
    let replan = NavParams {
        replan_s: 0.0,
        ..np
    };
    c.bench_function("map_navigate_replan_wall", |b| {
        b.iter(|| black_box(nav.bearing(wall.grid(), &here, (1.2, 2.0), 0.005, &replan)))
    });
    nav.clear();
    c.bench_function("map_navigate_tick_wall", |b| {
        b.iter(|| black_box(nav.bearing(wall.grid(), &here, (1.2, 2.0), 0.005, &np)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
