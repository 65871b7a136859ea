//! Cost of the simulator's world, plant and sensor steps.
//!
//! `cargo bench --bench sim_world`. Each figure is one call; the closed loop
//! makes 1000 plant steps, ~100 infrared reads and encoder reads, and one
//! `compute_pair` per audio block per simulated second.

use criterion::{Criterion, criterion_group, criterion_main};
use phonotaxis::sim::{
    Encoders, IrArray, IrSensorPose, Plant, PlantParams, Pose, SimIrReading, SoundPaths, TapList,
    Vec2, table2::table2_cases,
};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cases = table2_cases();
    let high = &cases[18].scenario; // high obstacle, p1, σ = 0, reflections on
    let world = high.world().expect("valid");
    let paths = SoundPaths::new(&world, high.path_params()).expect("valid");
    let mut taps = [TapList::new(), TapList::new()];
    let pose = high.start_pose();
    c.bench_function("paths_compute_pair_high_reflections", |b| {
        let mics = [
            pose.to_world(Vec2::new(0.0, 0.15)),
            pose.to_world(Vec2::new(0.0, -0.15)),
        ];
        b.iter(|| paths.compute_pair(black_box(mics), &mut taps));
    });
    let sensors: Vec<IrSensorPose> = [30f64, 75.0, -30.0, -75.0]
        .iter()
        .map(|&d| {
            let a = d.to_radians();
            IrSensorPose::new([0.23 * a.cos(), 0.23 * a.sin()], a)
        })
        .collect();
    let mut ir = IrArray::new(&sensors, high.ir_params(), 1).expect("valid");
    let mut out = vec![SimIrReading::default(); sensors.len()];
    c.bench_function("ir_read_4_sensors", |b| {
        b.iter(|| ir.read(&world, black_box(&pose), &mut out).expect("sized"));
    });
    c.bench_function("world_clearance", |b| {
        b.iter(|| world.clearance(black_box(pose.position()), 0.3));
    });
    let mut plant = Plant::new(PlantParams::default(), Pose::default()).expect("valid");
    c.bench_function("plant_step_1ms", |b| {
        b.iter(|| plant.step(black_box([5.0, 5.2])));
    });
    let mut enc = Encoders::new(Default::default(), 1).expect("valid");
    c.bench_function("encoders_read", |b| {
        b.iter(|| enc.read(black_box([1.0, 2.0])));
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
