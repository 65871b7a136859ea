//! The occupancy grid allocates once, at construction; updating
//! it from every ray, scrolling it and querying it for the governor
//! allocate nothing.

#![allow(clippy::unwrap_used)]

use phonotaxis::config::Config;
use phonotaxis::controller::{IrMeasurement, SensorPose};
use phonotaxis::map::{MapParams, ObstacleMap};
use phonotaxis::pilot::odometry::OdomPose;
use phonotaxis::rt::alloc_count::count_allocations;

#[test]
fn map_update_scroll_and_query_allocate_nothing() {
    // The map is opt-in for now (docs/navigation.md, "Status").
    let mut cfg = Config::shipped();
    cfg.map.enabled = true;
    let p = MapParams::new(&cfg.robot, &cfg.map).unwrap();
    let poses: Vec<SensorPose> = (0..cfg.robot.ir_sensors.len())
        .map(|i| cfg.robot.sensor_pose(i).unwrap())
        .collect();
    let mut map = ObstacleMap::new(p.cell_m);
    let ir = [
        IrMeasurement::at(0.3),
        IrMeasurement::clear(),
        IrMeasurement::at(0.01),
        IrMeasurement::missing(),
    ];
    let ages = [0.0; 4];
    let (points, n) = count_allocations(|| {
        let mut points = 0usize;
        for k in 0..4000 {
            // 6 m of travel with turns: the window scrolls several times.
            let t = f64::from(k) * 0.005;
            let pose = OdomPose {
                x_m: 0.3 * t,
                y_m: 0.5 * (0.5 * t).sin(),
                heading_rad: 0.7 * t,
            };
            map.update(&p, &pose, &ir, &ages, &poses, 0.005);
            map.obstacles(&p, &pose, 0.37, |_, _| {
                points += 1;
                true
            });
        }
        points
    });
    assert!(points > 0);
    assert_eq!(n, 0, "{n} allocations in 4000 ticks");
}
