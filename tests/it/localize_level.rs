//! Level and distance (the paper's eq. 8): calibrate at one distance, then
//! estimate others in the free field.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::geometry::MicPair;
use phonotaxis::acoustics::room::{RirParams, ShoeboxRoom};
use phonotaxis::acoustics::signal::white_noise;
use phonotaxis::localize::{Estimate, LocalizerConfig};

/// The microphone signals of a source `r` metres away at 30° left, in an
/// anechoic box (1/r spreading, no reflections).
fn at_distance(r: f64) -> Vec<f32> {
    let room = ShoeboxRoom::anechoic([20.0, 20.0, 6.0]).expect("room");
    let mics = MicPair::on_robot([10.0, 10.0, 1.0], 0.0, SPACING_M);
    let a = 30f64.to_radians();
    let src = [10.0 + r * a.cos(), 10.0 + r * a.sin(), 1.0];
    let s = white_noise(3, 24_000, 0.5);
    let [l, rr] = room
        .render_pair(&s, src, &mics, &RirParams::new(f64::from(FS), 0.05))
        .expect("inside");
    interleave(&l, &rr)
}

fn median_of(est: &[Estimate], f: impl Fn(&Estimate) -> Option<f64>) -> f64 {
    let mut v: Vec<f64> = est.iter().filter(|e| e.valid).filter_map(f).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn calibrated_distance_follows_the_inverse_distance_law() {
    let cfg = config();
    let est = run(&cfg, &at_distance(1.0));
    assert!(
        est.iter().all(|e| e.distance_m.is_none()),
        "no calibration, no distance"
    );
    let l_ref = median_of(&est, |e| Some(e.level_db));
    let cal = LocalizerConfig {
        reference_level_db: Some(l_ref),
        reference_distance_m: 1.0,
        ..cfg
    };
    for r in [0.5, 1.0, 1.5, 2.0, 3.0] {
        let est = run(&cal, &at_distance(r));
        let d = median_of(&est, |e| e.distance_m);
        assert!((d - r).abs() < 0.03 * r, "at {r} m: estimated {d:.3} m");
        // The level falls 6 dB per doubling.
        let l = median_of(&est, |e| Some(e.level_db));
        assert!(
            (l - (l_ref - 20.0 * r.log10())).abs() < 0.3,
            "at {r} m: {l:.2} dB"
        );
    }
}

#[test]
fn level_smoothing_lags_a_level_step_by_its_time_constant() {
    // 0.5 s at one level, then 0.5 s 20 dB louder.
    let quiet = noisy_source(10.0, 0.5, 30.0, 1);
    let loud: Vec<f32> = noisy_source(10.0, 0.5, 30.0, 2)
        .iter()
        .map(|v| v * 10.0)
        .collect();
    let x: Vec<f32> = quiet.into_iter().chain(loud).collect();
    let raw = run(&config(), &x);
    let smooth = run(
        &LocalizerConfig {
            level_smoothing_s: 0.1,
            ..config()
        },
        &x,
    );
    let after = |est: &[Estimate], t: f64| {
        est.iter()
            .find(|e| e.t.as_secs_f64() >= t)
            .map(|e| e.level_db)
            .expect("estimate")
    };
    // Raw: the step is complete one frame after it; smoothed: 63 % after τ.
    let (lo, hi) = (after(&raw, 0.3), after(&raw, 0.8));
    assert!((hi - lo - 20.0).abs() < 0.5, "{lo} {hi}");
    let s_tau = after(&smooth, 0.5 + 0.0107 + 0.1);
    let frac = (s_tau - lo) / (hi - lo);
    assert!(
        (0.5..0.8).contains(&frac),
        "after τ the smoothed level is {frac:.2} of the step"
    );
}
