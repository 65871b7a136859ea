//! Level and distance (the paper's eq. 8): calibrate at one distance, then
//! estimate others in the free field.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::geometry::MicPair;
use phonotaxis::acoustics::room::{AbsorptionModel, RirParams, ShoeboxRoom};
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

/// The microphone signals of a source `r` metres away at 30° left, 0.3 m
/// above them, in a 6 × 5 × 3 m room of `rt60_s` (0: anechoic), from the
/// image-source simulator (not the closed-loop simulator's renderer).
fn in_room(r: f64, rt60_s: f64, seed: u64) -> Vec<f32> {
    let dims = [6.0, 5.0, 3.0];
    let room = if rt60_s > 0.0 {
        ShoeboxRoom::with_rt60(dims, rt60_s, SPEED, AbsorptionModel::Sabine).expect("room")
    } else {
        ShoeboxRoom::anechoic(dims).expect("room")
    };
    let c = [1.2, 1.5, 0.3];
    let mics = MicPair::on_robot(c, 0.0, SPACING_M);
    let a = 30f64.to_radians();
    let h = (r * r - 0.09).sqrt();
    let src = [c[0] + h * a.cos(), c[1] + h * a.sin(), 0.6];
    let s = white_noise(seed, FS as usize * 3 / 2, 0.1);
    let p = RirParams {
        speed_of_sound_mps: SPEED,
        ..RirParams::new(f64::from(FS), rt60_s.max(0.05))
    };
    let [l, rr] = room.render_pair(&s, src, &mics, &p).expect("inside");
    interleave(&l, &rr)
}

#[test]
fn the_direct_sound_distance_survives_a_reverberant_room() {
    // Calibrated in the free field at 0.5 m (the robot's keep distance),
    // as the closed-loop simulator calibrates; then 1-3 m away in an
    // office-like room, RT60 0.6 s, critical distance about 0.6 m.
    let rt60 = 0.6;
    let distance = |direct: bool, r: f64, rt60_s: f64, l_ref: Option<f64>| {
        let cfg = LocalizerConfig {
            direct_sound_distance: direct,
            reference_level_db: l_ref,
            reference_distance_m: 0.5,
            ..config()
        };
        let est = run(&cfg, &in_room(r, rt60_s, 11));
        // After the room's tail has built up.
        let late: Vec<Estimate> = est
            .into_iter()
            .filter(|e| e.t.as_secs_f64() > 0.7)
            .collect();
        match l_ref {
            None => median_of(&late, |e| Some(e.direct_level_db())),
            Some(_) => median_of(&late, |e| e.distance_m),
        }
    };
    for direct in [true, false] {
        let l_ref = distance(direct, 0.5, 0.0, None);
        for r in [1.0, 2.0, 3.0] {
            let d = distance(direct, r, rt60, Some(l_ref));
            let err = (d - r).abs() / r;
            if direct {
                // Measured 0.86, 1.88, 2.08 m: the floor's and the
                // ceiling's images arrive at nearly the direct sound's lag
                // and count as direct, so the estimate errs short.
                assert!(err < 0.35, "direct sound, at {r} m: estimated {d:.2} m");
            } else if r >= 2.0 {
                // The paper's eq. 8 on the total level: the reverberant
                // field holds the level up, so it reads far short
                // (measured 0.51, 0.64, 0.68 m).
                assert!(d < 0.6 * r, "total level, at {r} m: estimated {d:.2} m");
            }
        }
    }
}
