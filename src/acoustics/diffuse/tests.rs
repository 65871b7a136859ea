use super::*;
use crate::acoustics::room::estimate_rt60_s;
use crate::acoustics::signal::white_noise;

fn params(rt60_s: f64) -> TailParams {
    TailParams {
        sample_rate_hz: 48_000.0,
        rt60_s,
        mic_spacing_m: 0.3,
        speed_of_sound_mps: 343.0,
        pre_delay_s: 0.02,
        energy: 0.25,
        seed: 1,
        origin_m: [0.0, 0.0],
        reach_m: 4.0,
    }
}

/// A pair `mic_spacing_m` apart centred on `at`, its axis (right to left)
/// at `heading_rad` + 90° (a robot facing `heading_rad`).
fn pair(p: &TailParams, at: [f64; 2], heading_rad: f64) -> [[f64; 2]; 2] {
    let h = p.mic_spacing_m / 2.0;
    let (s, c) = heading_rad.sin_cos();
    [
        [at[0] - h * s, at[1] + h * c],
        [at[0] + h * s, at[1] - h * c],
    ]
}

/// The left and right responses to a unit impulse, `n` samples.
fn impulse(p: TailParams, n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut t = DiffuseTail::new(p).unwrap();
    let mut x = vec![0.0f32; n];
    x[0] = 1.0;
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    t.process(&x, p.mics_at_origin(), &mut l, &mut r);
    (l, r)
}

#[test]
fn decays_at_the_requested_rt60() {
    for rt in [0.3, 0.6, 1.0] {
        let (l, r) = impulse(params(rt), (1.2 * rt * 48_000.0) as usize);
        for h in [&l, &r] {
            let got = estimate_rt60_s(h, 48_000.0).unwrap();
            assert!(
                (got / rt - 1.0).abs() < 0.05,
                "RT60 {rt} s: measured {got} s"
            );
        }
    }
}

#[test]
fn starts_after_the_pre_delay() {
    let p = params(0.5);
    let (l, r) = impulse(p, 4_800);
    let first = |h: &[f32]| h.iter().position(|v| *v != 0.0).unwrap();
    let (fl, fr) = (first(&l), first(&r));
    let pre = (p.pre_delay_s * 48_000.0) as usize;
    // Within the largest interaural offset (0.3 m: 21 samples) of it.
    assert!(
        fl.abs_diff(pre) <= 21 && fr.abs_diff(pre) <= 21,
        "{fl} {fr} vs {pre}"
    );
    assert!(l[..pre - 21].iter().all(|v| *v == 0.0));
}

#[test]
fn white_input_gives_the_requested_energy() {
    let p = params(0.6);
    let mut t = DiffuseTail::new(p).unwrap();
    let n = 48_000 * 4;
    let x = white_noise(3, n, 1.0);
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    t.process(&x, p.mics_at_origin(), &mut l, &mut r);
    // After the build-up (one RT60), the power is stationary.
    let skip = 48_000;
    for h in [&l, &r] {
        let pow = h[skip..].iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / (n - skip) as f64;
        let db = 10.0 * (pow / p.energy).log10();
        assert!(db.abs() < 0.5, "power {pow} for {} ({db:.2} dB)", p.energy);
    }
}

/// Cross- and auto-spectra (Welch, 2048-point Hann, half overlap) of the
/// tail of 8 s of white noise heard by a pair at `mics`, after the
/// build-up, added into `acc`.
fn spectra(p: TailParams, mics: [[f64; 2]; 2], acc: &mut [[f64; 3]]) {
    use realfft::RealFftPlanner;
    let mut t = DiffuseTail::new(p).unwrap();
    let n = 48_000 * 8;
    let x = white_noise(p.seed, n, 1.0);
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    t.process(&x, mics, &mut l, &mut r);
    let seg = 2048;
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(seg);
    let win: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / seg as f64).cos())
        .collect();
    let mut start = 48_000;
    while start + seg <= n {
        let spec = |h: &[f32]| {
            let mut buf: Vec<f64> = (0..seg).map(|i| f64::from(h[start + i]) * win[i]).collect();
            let mut out = fft.make_output_vec();
            fft.process(&mut buf, &mut out).unwrap();
            out
        };
        let (a, b) = (spec(&l), spec(&r));
        for (k, s) in acc.iter_mut().enumerate() {
            s[0] += a[k].norm_sqr();
            s[1] += b[k].norm_sqr();
            s[2] += (a[k] * b[k].conj()).re;
        }
        start += seg / 2;
    }
}

/// Per third octave from 315 Hz to 8 kHz: (centre, measured coherence,
/// diffuse-field coherence averaged over the band).
fn band_coherence(acc: &[[f64; 3]], p: TailParams) -> Vec<(f64, f64, f64)> {
    let seg = 2 * (acc.len() - 1);
    let mut out = Vec::new();
    // From twice the Schroeder frequency of a 90 m³ room at 0.6 s.
    let mut fc: f64 = 315.0;
    while fc <= 8_000.0 {
        let (lo, hi) = (fc / 2f64.powf(1.0 / 6.0), fc * 2f64.powf(1.0 / 6.0));
        let (mut s, mut want, mut nb) = ([0.0; 3], 0.0, 0.0);
        for (k, a) in acc.iter().enumerate().skip(1) {
            let f = k as f64 * 48_000.0 / seg as f64;
            if f < lo || f >= hi {
                continue;
            }
            for i in 0..3 {
                s[i] += a[i];
            }
            let kd = 2.0 * std::f64::consts::PI * f * p.mic_spacing_m / p.speed_of_sound_mps;
            want += kd.sin() / kd;
            nb += 1.0;
        }
        out.push((fc, s[2] / (s[0] * s[1]).sqrt(), want / nb));
        fc *= 2f64.powf(1.0 / 3.0);
    }
    out
}

#[test]
fn coherence_is_that_of_a_diffuse_field() {
    // Over 8 seeds (8 room realizations, each heard by a pair at another
    // place and heading) the coherence is the diffuse field's; one
    // realization fluctuates about it by its modal statistics.
    let p = params(0.6);
    let mut all = vec![[0.0; 3]; 1025];
    let mut worst_single: f64 = 0.0;
    for seed in 1..=8 {
        let mut one = vec![[0.0; 3]; 1025];
        let (at, heading) = ([0.4 * seed as f64 - 1.8, 0.5], 0.785 * seed as f64);
        spectra(TailParams { seed, ..p }, pair(&p, at, heading), &mut one);
        for (fc, got, want) in band_coherence(&one, p) {
            // One realization: within 3 standard deviations of a band of
            // B·T60/2.2 modes, or 0.25 where that is smaller (64 directions
            // at whole-sample delays are a quadrature of the diffuse
            // integral, not the integral). A coherent tail would be ~1 off.
            let modes = fc * 0.2316 * p.rt60_s / 2.2;
            let allowed = (3.0 / modes.sqrt()).max(0.25);
            worst_single = worst_single.max((got - want).abs() / allowed);
        }
        for (a, o) in all.iter_mut().zip(&one) {
            for i in 0..3 {
                a[i] += o[i];
            }
        }
    }
    let bands = band_coherence(&all, p);
    let mut mean = 0.0;
    for &(fc, got, want) in &bands {
        eprintln!("{fc:7.0} Hz: coherence {got:+.3}, diffuse {want:+.3}");
        mean += (got - want).abs() / bands.len() as f64;
    }
    assert!(
        mean < 0.06,
        "mean |coherence − sinc| over 8 seeds = {mean:.3}"
    );
    assert!(
        worst_single <= 1.0,
        "one realization off by {worst_single:.2}× its allowance"
    );
}

#[test]
fn bad_parameters_are_refused_and_bad_input_stays_finite() {
    for p in [
        TailParams {
            rt60_s: 0.0,
            ..params(0.5)
        },
        TailParams {
            rt60_s: f64::NAN,
            ..params(0.5)
        },
        TailParams {
            energy: -1.0,
            ..params(0.5)
        },
        TailParams {
            sample_rate_hz: 1_000.0,
            ..params(0.5)
        },
    ] {
        let e = DiffuseTail::new(p).unwrap_err().to_string();
        assert!(e.contains("invalid acoustic parameters"), "{e}");
    }
    for p in [
        TailParams {
            reach_m: -1.0,
            ..params(0.5)
        },
        TailParams {
            reach_m: MAX_REACH_M + 1.0,
            ..params(0.5)
        },
        TailParams {
            origin_m: [f64::NAN, 0.0],
            ..params(0.5)
        },
    ] {
        let e = DiffuseTail::new(p).unwrap_err().to_string();
        assert!(e.contains("tail"), "{e}");
    }
    let p = params(0.5);
    let mut t = DiffuseTail::new(p).unwrap();
    let x = [f32::NAN, f32::INFINITY, 1.0, 0.5];
    let (mut l, mut r) = ([0.0f32; 4], [0.0f32; 4]);
    // Positions far outside the reach and non-finite ones included.
    let far = [[1e9, -1e9], [-1e9, 1e9]];
    let nan = [[f64::NAN, 0.0], [0.0, f64::INFINITY]];
    for i in 0..10_000 {
        let at = [p.mics_at_origin(), far, nan][i % 3];
        t.process(&x, at, &mut l, &mut r);
    }
    assert!(l.iter().chain(&r).all(|v| v.is_finite()));
}

#[test]
fn late_energy_follows_the_room_equation() {
    // 6 × 5 × 3 m: V = 90 m³, S = 126 m²; RT60 0.6 s.
    let a = crate::acoustics::room::sabine(90.0, 126.0, 0.6, 343.0);
    assert!((a - 0.1925).abs() < 0.001, "{a}");
    let (e0, t0) = late_energy(90.0, 126.0, a, 0, 343.0);
    // Critical distance √(1/e0): the textbook 0.057·√(V/T60), which
    // leaves out the first reflection's loss, over √(1 − ᾱ).
    let textbook = 0.057 * (90.0f64 / 0.6).sqrt() / (1.0 - a).sqrt();
    let rc = (1.0 / e0).sqrt();
    assert!((rc / textbook - 1.0).abs() < 0.02, "{rc} vs {textbook}");
    assert!((t0 - 4.0 * 90.0 / (126.0 * 343.0)).abs() < 1e-12);
    let (e2, t2) = late_energy(90.0, 126.0, a, 2, 343.0);
    assert!((e2 / e0 - (1.0 - a).powi(2)).abs() < 1e-12 && (t2 / t0 - 3.0).abs() < 1e-12);
}

/// The normalised correlation of `a` and `b` (over their common length).
fn correlation(a: &[f32], b: &[f32]) -> f64 {
    let dot = |x: &[f32], y: &[f32]| -> f64 {
        x.iter()
            .zip(y)
            .map(|(p, q)| f64::from(*p) * f64::from(*q))
            .sum()
    };
    dot(a, b) / (dot(a, a) * dot(b, b)).sqrt()
}

/// The interaural cross-correlation of an impulse response pair over
/// lags of ±`max_lag` samples.
fn interaural(l: &[f32], r: &[f32], max_lag: usize) -> Vec<f32> {
    (0..=2 * max_lag)
        .map(|i| {
            let lag = i as isize - max_lag as isize;
            (0..l.len())
                .filter_map(|n| {
                    let m = n as isize + lag;
                    (m >= 0 && (m as usize) < r.len()).then(|| l[n] * r[m as usize])
                })
                .sum()
        })
        .collect()
}

#[test]
fn the_tail_is_fixed_in_the_room_not_to_the_robot() {
    // A room's late response at one place and heading is one fixed
    // realization; half a wavelength away, or turned, the pair hears
    // another. The responses at a place are reproducible, those a metre
    // apart are nearly uncorrelated, and the interaural cross-correlation
    // (where a localizer's spurious peaks come from) of a turned pair is
    // another.
    let p = params(0.5);
    let n = 12_000;
    let hear = |mics: [[f64; 2]; 2]| {
        let mut t = DiffuseTail::new(p).unwrap();
        let mut x = vec![0.0f32; n];
        x[0] = 1.0;
        let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
        t.process(&x, mics, &mut l, &mut r);
        (l, r)
    };
    let here = hear(pair(&p, [0.5, 0.2], 0.3));
    let again = hear(pair(&p, [0.5, 0.2], 0.3));
    assert_eq!(here, again);
    let moved = hear(pair(&p, [1.5, 0.2], 0.3));
    let c = correlation(&here.0, &moved.0);
    assert!(
        c.abs() < 0.3,
        "left responses 1 m apart correlate by {c:.2}"
    );
    let turned = hear(pair(&p, [0.5, 0.2], 0.3 + std::f64::consts::FRAC_PI_2));
    let (a, b) = (
        interaural(&here.0, &here.1, 45),
        interaural(&turned.0, &turned.1, 45),
    );
    let c = correlation(&a, &b);
    assert!(
        c < 0.5,
        "interaural cross-correlations 90° apart correlate by {c:.2}"
    );
}

#[test]
fn a_moving_pair_hears_the_same_energy_without_clicks() {
    // Driving at 0.5 m/s and turning at 1 rad/s, 1 ms per call (the
    // simulator's plant step): every delay change is crossfaded, so the
    // power and the power of the first difference (what a click raises)
    // stay those of a pair at rest.
    let p = params(0.6);
    let n = 48_000 * 4;
    let x = white_noise(5, n, 1.0);
    let run = |moving: bool| {
        let mut t = DiffuseTail::new(p).unwrap();
        let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
        for (k, start) in (0..n).step_by(48).enumerate() {
            let s = k as f64 * 1e-3;
            let (at, heading) = if moving {
                ([-1.0 + 0.5 * s, 0.2 * s], s)
            } else {
                ([0.0, 0.0], 0.0)
            };
            let end = start + 48;
            t.process(
                &x[start..end],
                pair(&p, at, heading),
                &mut l[start..end],
                &mut r[start..end],
            );
        }
        let skip = 48_000;
        let pow = |h: &[f32]| h[skip..].iter().map(|v| f64::from(*v).powi(2)).sum::<f64>();
        let diff = |h: &[f32]| {
            h[skip..]
                .windows(2)
                .map(|w| f64::from(w[1] - w[0]).powi(2))
                .sum::<f64>()
        };
        (pow(&l) + pow(&r), diff(&l) + diff(&r))
    };
    let (still, moving) = (run(false), run(true));
    let db = |a: f64, b: f64| 10.0 * (a / b).log10();
    assert!(
        db(moving.0, still.0).abs() < 0.5,
        "power {:.2} dB",
        db(moving.0, still.0)
    );
    assert!(
        db(moving.1, still.1).abs() < 0.5,
        "first difference {:.2} dB",
        db(moving.1, still.1)
    );
}

#[test]
fn the_blocked_wave_sum_is_one_pass_per_wave_bit_for_bit() {
    // `add_waves` must add each output's waves in their order, as a pass
    // per wave over the output does, crossfading or not, for whole chunks
    // and a remainder.
    let ring = white_noise(3, 4096, 1.0);
    let waves: Vec<Wave> = (0..WAVES)
        .map(|k| Wave {
            to: 17 * k,
            was: 3000 - 29 * k,
            moved: k % 3 == 0,
        })
        .collect();
    for b in [1, 7, 8, 15, 16, 17, 33, 48, 56, 63, SUB_BLOCK] {
        let fade: Vec<f32> = (0..b).map(|j| (j + 1) as f32 / b as f32).collect();
        let start = white_noise(4, b, 1.0);
        let s = 0.37f32;
        let mut want = start.clone();
        for w in &waves {
            for (j, y) in want.iter_mut().enumerate() {
                let c = ring[w.to + j];
                *y += if w.moved {
                    let a = ring[w.was + j];
                    s * (a + fade[j] * (c - a))
                } else {
                    s * c
                };
            }
        }
        let mut got = start.clone();
        add_waves(&ring, &waves, &fade, s, &mut got);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got), bits(&want), "{b} samples");
    }
}
