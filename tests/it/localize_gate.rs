//! Gating: silence, incoherent noise, intermittent sources and corrupt
//! samples give invalid estimates, never wild bearings that could steer.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::signal::{Bursts, WhiteNoise, add_noise_at_snr, burst_noise};
use phonotaxis::clock::Time;
use phonotaxis::localize::{InvalidReason, Localizer};

/// 200 ms bursts every 400 ms from `bearing_deg`, with sensor noise at
/// `snr_db` (None: digital silence between bursts), interleaved, and per
/// frame whether the dry source is on.
fn bursts(bearing_deg: f64, seconds: f64, snr_db: Option<f64>, seed: u64) -> (Vec<f32>, Vec<bool>) {
    let n = (seconds * f64::from(FS)) as usize;
    let mut env = Bursts::new(0.2, 0.2, 0.005, f64::from(FS), 0.1);
    let (s, active) = burst_noise(seed, n, 0.1, &mut env);
    let (mut l, mut r) = far_field_pair(&s, itd_samples(bearing_deg));
    if let Some(snr) = snr_db {
        add_noise_at_snr(&mut [&mut l, &mut r], snr, Some(&active), seed + 1);
    }
    (interleave(&l, &r), active)
}

/// Whether the frame centred at `t_s` lies entirely in a silence, at least
/// `margin_s` away from any burst.
fn deep_in_silence(active: &[bool], t_s: f64, half_frame_s: f64, margin_s: f64) -> bool {
    let fs = f64::from(FS);
    let lo = ((t_s - half_frame_s - margin_s) * fs).max(0.0) as usize;
    let hi = (((t_s + half_frame_s) * fs) as usize).min(active.len());
    lo < hi && active[lo..hi].iter().all(|&a| !a)
}

#[test]
fn digital_silence_between_bursts_is_silent_and_bursts_are_valid() {
    let (x, active) = bursts(-35.0, 3.0, None, 1);
    let est = run(&config(), &x);
    let (mut silent, mut in_burst) = (0, 0);
    for e in &est {
        let t = e.t.as_secs_f64();
        if deep_in_silence(&active, t, 512.0 / 48_000.0, 0.0) {
            assert_eq!(e.invalid_reason, Some(InvalidReason::Silent), "{e:?}");
            assert!(!e.valid && e.distance_m.is_none());
            silent += 1;
        } else if e.valid {
            assert!((e.bearing_rad.to_degrees() + 35.0).abs() < 1.0, "{e:?}");
            in_burst += 1;
        }
    }
    assert!(
        silent >= 20 && in_burst >= 40,
        "{silent} silent, {in_burst} valid"
    );
}

#[test]
fn no_wild_bearings_in_noisy_silences_at_any_snr() {
    for snr in [30.0, 10.0, 0.0] {
        for (seed, angle) in [(2u64, 50.0f64), (3, -10.0), (4, 75.0)] {
            let (x, active) = bursts(angle, 4.0, Some(snr), seed);
            let est = run(&config(), &x);
            let mut deep = 0;
            let mut deep_valid = 0;
            for e in &est {
                if e.valid {
                    // Anything valid — in a burst or in the averaging's
                    // memory of one — points at the source.
                    let err = (e.bearing_rad.to_degrees() - angle).abs();
                    assert!(
                        err < 5.0,
                        "snr {snr} angle {angle}: wild valid bearing {e:?}"
                    );
                }
                // 50 ms into a silence (past the frame's own overlap).
                if deep_in_silence(&active, e.t.as_secs_f64(), 512.0 / 48_000.0, 0.05) {
                    deep += 1;
                    deep_valid += usize::from(e.valid);
                }
            }
            assert!(deep > 10, "{deep}");
            // At 10 dB SNR and more the silence is ≥ 10 dB quieter than the
            // bursts: the hops there have faded and do not steer. At 0 dB
            // it is only 3 dB quieter, and the averages keep pointing at the
            // source for a while (checked above: never wildly).
            if snr >= 10.0 {
                assert!(
                    deep_valid * 20 <= deep,
                    "snr {snr}: {deep_valid}/{deep} hops in the silences were valid"
                );
            }
        }
    }
}

#[test]
fn independent_noise_alone_is_incoherent() {
    let n = 10 * FS as usize;
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    WhiteNoise::with_stream(9, 0, 0.05).fill(&mut l);
    WhiteNoise::with_stream(9, 1, 0.05).fill(&mut r);
    let est = run(&config(), &interleave(&l, &r));
    let valid = est.iter().filter(|e| e.valid).count();
    assert!(
        valid * 200 <= est.len(),
        "{valid}/{} valid on pure noise",
        est.len()
    );
    assert!(est.iter().all(|e| e.valid || e.invalid_reason.is_some()));
    assert!(
        est.iter()
            .any(|e| e.invalid_reason == Some(InvalidReason::Incoherent))
    );
}

#[test]
fn non_finite_samples_invalidate_their_frames_then_recover() {
    let mut x = noisy_source(20.0, 1.0, 20.0, 5);
    let bad_frame = 24_000;
    x[2 * bad_frame] = f32::NAN;
    x[2 * bad_frame + 3] = f32::INFINITY;
    x[2 * (bad_frame + 100) + 1] = 1e30;
    let est = run(&config(), &x);
    let fs = f64::from(FS);
    for e in &est {
        assert!(e.itd_s.is_finite() && e.bearing_rad.is_finite() && e.level_db.is_finite());
        assert!(e.confidence.is_finite() && e.coherence.is_finite());
        let t = e.t.as_secs_f64();
        let (lo, hi) = (t - 512.0 / fs, t + 512.0 / fs);
        let touches = (lo..=hi).contains(&(bad_frame as f64 / fs))
            || (lo..=hi).contains(&((bad_frame + 101) as f64 / fs));
        if touches {
            assert_eq!(e.invalid_reason, Some(InvalidReason::NonFinite), "{e:?}");
        }
    }
    // Frames after the bad samples have left are valid and right again.
    let late: Vec<_> = est.iter().filter(|e| e.t.as_secs_f64() > 0.6).collect();
    assert!(
        late.iter()
            .all(|e| e.valid && (e.bearing_rad.to_degrees() - 20.0).abs() < 1.0)
    );
}

#[test]
fn reset_forgets_everything() {
    let x = noisy_source(-60.0, 0.5, 20.0, 6);
    let cfg = config();
    let mut loc = Localizer::new(&cfg, FS).expect("valid");
    let mut first = Vec::new();
    loc.push_f32(&x, Time::ZERO, |e| first.push(*e));
    loc.reset();
    let mut second = Vec::new();
    loc.push_f32(&x, Time::ZERO, |e| second.push(*e));
    assert_eq!(first, second);
}
