//! Invariants of the localizer, as properties over random sources and
//! inputs: mirror symmetry, gain invariance, totality.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::signal::white_noise;
use phonotaxis::clock::Time;
use phonotaxis::localize::{Localizer, LocalizerConfig, Method};
use proptest::prelude::*;

fn source(itd: f64, seed: u64) -> Vec<f32> {
    let s = white_noise(seed, 12_000, 0.1);
    let (l, r) = far_field_pair(&s, itd);
    interleave(&l, &r)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn swapping_the_channels_negates_the_bearing(itd in -40.0f64..40.0, seed in 0u64..1000, ncc in any::<bool>()) {
        let cfg = LocalizerConfig { method: if ncc { Method::Ncc } else { Method::GccPhat }, ..config() };
        let x = source(itd, seed);
        let a = run(&cfg, &x);
        let b = run(&cfg, &swap_channels(&x));
        prop_assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(&b).skip(2) {
            prop_assert!(p.valid && q.valid);
            prop_assert!((p.bearing_rad + q.bearing_rad).abs() < 1e-3, "{:?} vs {:?}", p, q);
            prop_assert!((p.itd_s + q.itd_s).abs() < 1e-7);
            prop_assert!((p.level_db - q.level_db).abs() < 1e-9);
        }
    }

    #[test]
    fn a_common_gain_shifts_the_level_but_not_the_bearing(itd in -40.0f64..40.0, seed in 0u64..1000, gain_db in -40.0f64..18.0) {
        let cfg = config();
        let x = source(itd, seed);
        let g = 10f64.powf(gain_db / 20.0) as f32;
        let y: Vec<f32> = x.iter().map(|v| v * g).collect();
        let a = run(&cfg, &x);
        let b = run(&cfg, &y);
        for (p, q) in a.iter().zip(&b).skip(2) {
            prop_assert_eq!(p.valid, q.valid);
            prop_assert!((p.bearing_rad - q.bearing_rad).abs() < 1e-4, "{:?} vs {:?}", p, q);
            prop_assert!((q.level_db - p.level_db - gain_db).abs() < 0.01, "{} vs {}", p.level_db, q.level_db);
            prop_assert!((p.coherence - q.coherence).abs() < 1e-3);
        }
    }

    #[test]
    fn any_input_gives_finite_estimates(samples in proptest::collection::vec(prop_oneof![
        4 => -1.0f32..1.0,
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => -1e9f32..1e9,
    ], 0..6000), ncc in any::<bool>()) {
        let cfg = LocalizerConfig {
            method: if ncc { Method::Ncc } else { Method::GccPhat },
            frame_samples: 512,
            hop_samples: 128,
            ..config()
        };
        let mut loc = Localizer::new(&cfg, FS).expect("valid");
        let mut n = 0;
        loc.push_f32(&samples, Time::ZERO, |e| {
            n += 1;
            assert!(e.itd_s.is_finite() && e.bearing_rad.is_finite() && e.level_db.is_finite());
            assert!((0.0..=1.0).contains(&e.confidence) && (0.0..=1.0).contains(&e.coherence));
            assert!(e.bearing_rad.abs() <= std::f64::consts::FRAC_PI_2);
            assert_eq!(e.valid, e.invalid_reason.is_none());
            assert!(e.distance_m.is_none());
        });
        let frames = samples.len() / 2;
        let expected = if frames >= 512 { (frames - 512) / 128 + 1 } else { 0 };
        prop_assert_eq!(n, expected);
    }

    #[test]
    fn i16_and_f32_paths_agree(itd in -40.0f64..40.0, seed in 0u64..1000) {
        let x = source(itd, seed);
        let x16: Vec<i16> = x.iter().map(|&v| (v * 32_768.0).round().clamp(-32_768.0, 32_767.0) as i16).collect();
        let xq: Vec<f32> = x16.iter().map(|&v| f32::from(v) / 32_768.0).collect();
        let cfg = config();
        let mut loc = Localizer::new(&cfg, FS).expect("valid");
        let mut a = Vec::new();
        loc.push_i16(&x16, Time::ZERO, |e| a.push(*e));
        prop_assert_eq!(a, run(&cfg, &xq));
    }
}
