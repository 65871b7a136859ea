//! The safety governor's cost per control tick (target: ≤ 0.5 µs).
//!
//! `cargo bench --bench safety`
//!
//! Three scenes: open floor (four clear readings, an empty memory), a
//! typical obstacle pass (two sensors hit a face, 40 remembered points along
//! 2 m of it, the robot beside them), and a full memory (all 256 slots live
//! along 13 m, the robot beside the first 2 m).

use criterion::{Criterion, criterion_group, criterion_main};
use phonotaxis::config::Config;
use phonotaxis::controller::{IrMeasurement, MAX_IR_SENSORS};
use phonotaxis::pilot::memory::{MAX_POINTS, MemoryParams, ObstacleMemory};
use phonotaxis::pilot::odometry::OdomPose;
use phonotaxis::pilot::{PilotInputs, PilotParams};
use phonotaxis::safety::{Governor, Scene};
use std::hint::black_box;

fn memory(points: usize, p: &PilotParams, mp: &MemoryParams) -> ObstacleMemory {
    let mut m = ObstacleMemory::default();
    for k in 0..points {
        // A robot sliding past a face: one new point per record.
        let pose = OdomPose {
            x_m: 0.05 * k as f64,
            y_m: 0.0,
            heading_rad: 0.0,
        };
        m.record(
            k % 4,
            &p.sensor_poses[k % 4],
            0.3 + 0.001 * k as f64,
            &pose,
            mp,
        );
    }
    m
}

fn bench(c: &mut Criterion) {
    let cfg = Config::shipped();
    let p = PilotParams::from_config(&cfg).expect("shipped config is valid");
    let sp = p.safety.expect("the governor is on in the shipped config");
    let mut mp = p.memory_configured;
    mp.forget_distance_m = 100.0;
    let open = PilotInputs {
        ir_age_s: [0.01; MAX_IR_SENSORS],
        ..PilotInputs::default()
    };
    let mut pass = open;
    pass.ir[0] = IrMeasurement::at(0.35);
    pass.ir[1] = IrMeasurement::at(0.5);
    let empty = ObstacleMemory::default();
    let typical = memory(40, &p, &mp);
    let full = memory(MAX_POINTS, &p, &mp);
    let here = |k: usize| OdomPose {
        x_m: 0.05 * (k % 40) as f64,
        y_m: 0.0,
        heading_rad: 0.0,
    };
    let n = p.real_ir;
    let wheels = [12.0, 13.0];
    let mut g = Governor::default();
    let cases: [(&str, &PilotInputs, &ObstacleMemory); 3] = [
        ("governor_open", &open, &empty),
        ("governor_typical", &pass, &typical),
        ("governor_full_memory", &pass, &full),
    ];
    for (name, inputs, mem) in cases {
        let mut k = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let scene = Scene {
                    ir: &inputs.ir[..n],
                    ir_age_s: &inputs.ir_age_s[..n],
                    poses: &p.sensor_poses[..n],
                    pose: here(k),
                    memory: Some(mem),
                    map: None,
                };
                black_box(g.limit(&sp, black_box(wheels), black_box(0.005), &scene))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
