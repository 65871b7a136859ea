//! The bearing-only source estimator's cost per localizer hop (target:
//! ≤ 20 µs per `update` for the particle filter).
//!
//! `cargo bench --bench source_track -- --warm-up-time 1 --measurement-time 3`
//!
//! Scenes, each one `SourceTrack::update` of the default configuration (384
//! particles):
//! - `source_track_update_after_init`: the hop after the initialisation,
//!   the cloud still two rays of log-uniform ranges (on a clone of that state per iteration;
//!   the clone is not timed);
//! - `source_track_update_converged`: after 2 m past a source 3 m away at
//!   1 m offset, no level range, the robot then driving back and forth over
//!   the last metre: one long-lived state, so this includes the occasional
//!   resampling (every ~15–20 hops) in its average;
//! - `source_track_update_converged_level`: the same with a level range and
//!   coherence 0.9 (one more `ln` and `exp` per particle);
//! - `source_track_update_resample`, `source_track_update_resample_level`:
//!   the converged states with `resample_ess_fraction = 1`, so every hop
//!   resamples and regularises: the worst case of one hop.
//!
//! Before measuring, it checks with the counting allocator (installed as
//! this binary's global allocator) that 1000 updates allocate nothing.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use phonotaxis::pilot::odometry::OdomPose;
use phonotaxis::pilot::source_track::{Observation, SourceTrack, SourceTrackConfig};
use phonotaxis::rt::alloc_count::{CountingAlloc, count_allocations};
use std::hint::black_box;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const SOURCE: (f64, f64) = (2.828, 1.0);

/// Hop `k` of the pass: 1 cm per hop along +x, a deterministic small
/// bearing error, the level range when `level`.
fn hop(k: usize, level: bool) -> Observation {
    let pose = OdomPose {
        x_m: 0.01 * k as f64,
        y_m: 0.0,
        heading_rad: 0.0,
    };
    let (xr, yr) = pose.to_robot(SOURCE.0, SOURCE.1);
    let wobble = 0.02 * (k as f64 * 1.7).sin();
    Observation {
        pose,
        bearing_rad: yr.atan2(xr).sin().asin() + wobble,
        coherence: 0.9,
        level_range_m: level.then(|| xr.hypot(yr)),
    }
}

fn converged(cfg: &SourceTrackConfig, level: bool) -> SourceTrack {
    let mut t = SourceTrack::new(cfg, 42).expect("valid config");
    for k in 0..200 {
        t.update(&hop(k, level));
    }
    t
}

/// Hop `k` after convergence: back and forth between x = 1 m and 2 m.
fn after(k: usize, level: bool) -> Observation {
    let phase = k % 200;
    hop(if phase < 100 { 200 - phase } else { phase }, level)
}

fn check_no_allocation() {
    let mut t = SourceTrack::new(&SourceTrackConfig::default(), 1).expect("valid config");
    let ((), n) = count_allocations(|| {
        for k in 0..1000 {
            t.update(&hop(k % 300, k % 2 == 0));
        }
    });
    assert_eq!(n, 0, "SourceTrack::update allocated {n} times");
    assert!(t.stats().resamples > 0, "the check must include resampling");
}

fn bench(c: &mut Criterion) {
    check_no_allocation();
    let cfg = SourceTrackConfig::default();
    let mut init = SourceTrack::new(&cfg, 42).expect("valid config");
    for k in 0..cfg.init_hops {
        init.update(&hop(k, false));
    }
    assert!(init.estimate().is_some());
    let second = hop(cfg.init_hops, false);
    c.bench_function("source_track_update_after_init", |b| {
        b.iter_batched_ref(
            || init.clone(),
            |t| black_box(t.update(black_box(&second))),
            BatchSize::PerIteration,
        )
    });
    let every_hop = SourceTrackConfig {
        resample_ess_fraction: 1.0,
        ..cfg
    };
    let cases = [
        ("source_track_update_converged", cfg, false),
        ("source_track_update_converged_level", cfg, true),
        ("source_track_update_resample", every_hop, false),
        ("source_track_update_resample_level", every_hop, true),
    ];
    for (name, cfg, level) in cases {
        let mut t = converged(&cfg, level);
        let hops: Vec<Observation> = (0..200).map(|k| after(k, level)).collect();
        let mut k = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % hops.len();
                black_box(t.update(black_box(&hops[k])))
            })
        });
        let s = t.stats();
        assert_eq!(s.reinits, 0, "{name}: the state must stay converged");
        assert!(s.resamples > 0, "{name}");
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
