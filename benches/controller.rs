//! One reference-model controller step (target: ≤ 1 µs).
//!
//! `cargo bench --bench controller`

use criterion::{Criterion, criterion_group, criterion_main};
use phonotaxis::controller::{
    Controller, ControllerConfig, Inputs, IrMeasurement, RobotConfig, SoundInput,
};
use std::hint::black_box;

fn inputs(k: usize) -> Inputs {
    let t = k as f64 * 0.005;
    let mut i = Inputs {
        sound: SoundInput::fresh(0.4 * (0.7 * t).sin(), Some(1.5 + 0.5 * t.cos())),
        ..Inputs::clear()
    };
    // Two sensors see an obstacle, one reads nothing, one is missing.
    i.ir[0] = IrMeasurement::at(0.3 + 0.1 * t.sin());
    i.ir[2] = IrMeasurement::at(0.2);
    i.ir[3] = if k % 5 == 0 {
        IrMeasurement::missing()
    } else {
        IrMeasurement::clear()
    };
    i
}

fn bench(c: &mut Criterion) {
    let mut ctl = Controller::new(&RobotConfig::default(), &ControllerConfig::default())
        .expect("defaults are valid");
    ctl.arm();
    // 64 distinct inputs, cycled, so nothing folds into a constant.
    let set: Vec<Inputs> = (0..64).map(inputs).collect();
    let mut k = 0usize;
    c.bench_function("controller_step", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            black_box(ctl.step(black_box(&set[k]), black_box(0.005)))
        })
    });
    let mut faulting = ctl.clone();
    let mut bad = set[0];
    bad.sound.bearing_rad = f64::NAN;
    c.bench_function("controller_step_fault", |b| {
        b.iter(|| black_box(faulting.step(black_box(&bad), black_box(0.005))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
