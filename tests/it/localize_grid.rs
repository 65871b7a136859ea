//! Accuracy grids in the free field: angle × SNR × frame size, fractional
//! delays, and both ITD estimators.

use crate::localize_support;

use localize_support::*;
use phonotaxis::localize::{LocalizerConfig, Method};

/// Largest allowed error of the median bearing, degrees: an ITD error of
/// `itd_err` samples mapped through `asin` (whose slope grows as `1/cos ψ`
/// towards endfire), at least 0.1°.
fn tolerance_for_itd(bearing_deg: f64, itd_err: f64) -> f64 {
    let per_sample = SPEED / (SPACING_M * f64::from(FS)); // sin ψ per sample
    let x = bearing_deg.to_radians().sin().abs();
    let worse = (x + itd_err * per_sample).min(1.0).asin();
    (worse - x.asin()).to_degrees().max(0.1)
}

/// The grid's tolerance: 0.05 sample of ITD at 10 dB SNR and above, 0.12
/// sample at 0 dB.
fn tolerance_deg(bearing_deg: f64, snr_db: f64) -> f64 {
    tolerance_for_itd(bearing_deg, if snr_db >= 10.0 { 0.05 } else { 0.12 })
}

#[test]
fn angle_snr_frame_grid_gcc_phat() {
    let mut worst = (0.0f64, String::new());
    for frame in [256u32, 512, 1024, 2048] {
        let cfg = LocalizerConfig {
            frame_samples: frame,
            hop_samples: frame / 2,
            ..config()
        };
        for snr in [30.0, 10.0, 0.0] {
            for (i, angle) in (-85..=85).step_by(10).enumerate() {
                let angle = f64::from(angle);
                let x = noisy_source(angle, 0.6, snr, 100 + i as u64);
                let est = run(&cfg, &x);
                let valid = est.iter().filter(|e| e.valid).count();
                assert!(
                    valid * 10 >= est.len() * 9,
                    "frame {frame} snr {snr} angle {angle}: only {valid}/{} valid",
                    est.len()
                );
                let med = median_valid_deg(&est).expect("valid estimates");
                let err = (med - angle).abs();
                let tol = tolerance_deg(angle, snr);
                assert!(
                    err <= tol,
                    "frame {frame} snr {snr} angle {angle}: median {med:.3}° (tolerance {tol:.3}°)"
                );
                if err / tol > worst.0 {
                    worst = (
                        err / tol,
                        format!("frame {frame} snr {snr} angle {angle}: {err:.3}°"),
                    );
                }
            }
        }
    }
    eprintln!(
        "worst error relative to tolerance: {:.2} ({})",
        worst.0, worst.1
    );
}

#[test]
fn angle_grid_ncc_at_high_snr() {
    let cfg = LocalizerConfig {
        method: Method::Ncc,
        ..config()
    };
    for angle in (-85..=85).step_by(10) {
        let angle = f64::from(angle);
        let x = noisy_source(angle, 0.5, 30.0, 7);
        let med = median_valid_deg(&run(&cfg, &x)).expect("valid estimates");
        // The parabola's bias on the sharp full-band peak: ≤ 0.15 sample.
        let tol = tolerance_for_itd(angle, 0.15);
        assert!(
            (med - angle).abs() <= tol,
            "NCC angle {angle}: {med:.3}° (tolerance {tol:.3}°)"
        );
    }
}

#[test]
fn fractional_delays_are_resolved_to_a_fiftieth_of_a_sample() {
    let cfg = config();
    for whole in [-30.0, -7.0, 0.0, 3.0, 25.0] {
        for frac in [0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9] {
            let itd = whole + frac;
            let s = phonotaxis::acoustics::signal::white_noise(3, 24_000, 0.1);
            let (l, r) = far_field_pair(&s, itd);
            let est = run(&cfg, &interleave(&l, &r));
            for e in est.iter().skip(3) {
                let got = e.itd_s * f64::from(FS);
                assert!(e.valid, "{itd}: {e:?}");
                assert!((got - itd).abs() < 0.02, "ITD {itd} samples: got {got:.4}");
            }
        }
    }
}

#[test]
fn block_size_does_not_change_the_estimates() {
    let x = noisy_source(37.0, 0.5, 10.0, 11);
    let cfg = config();
    let whole = run(&cfg, &x);
    for block in [1, 17, 256, 512, 1000] {
        let parts = run_blocks(&cfg, &x, block);
        assert_eq!(parts.len(), whole.len(), "block {block}");
        for (a, b) in parts.iter().zip(&whole) {
            assert_eq!(a.itd_s, b.itd_s, "block {block}");
            assert_eq!(a.valid, b.valid);
            // Each block's own time stamp is rounded to a nanosecond.
            let dt = a.t.as_nanos().abs_diff(b.t.as_nanos());
            assert!(dt <= 2, "block {block}: {:?} vs {:?}", a.t, b.t);
        }
    }
}
