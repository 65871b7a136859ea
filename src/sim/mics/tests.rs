use super::*;
use crate::clock::Time;
use crate::localize::{Localizer, LocalizerConfig};
use crate::sim::paths::{Tap, TapKind};

fn direct(length_m: f64) -> Tap {
    Tap {
        length_m,
        gain: 1.0 / length_m,
        kind: TapKind::Direct,
        excess_m: 0.0,
    }
}

fn pair(l: &[Tap], r: &[Tap]) -> [TapList; 2] {
    [TapList::from_slice(l), TapList::from_slice(r)]
}

fn quiet() -> MicParams {
    MicParams {
        self_noise: false,
        ..MicParams::default()
    }
}

/// Where the microphones are (the tail, when there is one, is heard there).
const AT: [[f64; 2]; 2] = [[0.0, 0.15], [0.0, -0.15]];

/// `blocks` blocks of `frames` frames with fixed taps, interleaved.
fn run(s: &mut MicSynth, taps: &[TapList; 2], blocks: usize, frames: usize) -> Vec<f32> {
    let mut out = vec![0.0; 2 * frames * blocks];
    for b in 0..blocks {
        s.render(
            taps,
            AT,
            frames,
            &mut out[2 * frames * b..2 * frames * (b + 1)],
        )
        .unwrap();
    }
    out
}

fn channel(x: &[f32], ch: usize) -> Vec<f32> {
    x.iter().skip(ch).step_by(2).copied().collect()
}

fn rms(x: &[f32]) -> f64 {
    (x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64).sqrt()
}

#[test]
fn sensitivity_maps_spl_to_full_scale() {
    let p = MicParams::default();
    assert!((p.dbfs_of_spl(94.0) + 26.0).abs() < 1e-12);
    assert!((20.0 * p.fs_per_pa().log10() + 26.0).abs() < 1e-12);
    // The speaker's 80 dB at 1 m: −40 dBFS; at 0.5 m, 6 dB more.
    let mut s = MicSynth::new(quiet(), 80.0, 1).unwrap();
    let x = run(&mut s, &pair(&[direct(1.0)], &[direct(0.5)]), 500, 48);
    let l = 20.0 * rms(&channel(&x, 0)[4800..]).log10();
    let r = 20.0 * rms(&channel(&x, 1)[4800..]).log10();
    assert!((l + 40.0).abs() < 0.2, "{l}");
    assert!((r + 33.98).abs() < 0.2, "{r}");
}

#[test]
fn the_level_does_not_depend_on_the_fractional_delay() {
    // Path lengths whose delays end in .0, .25, .5 and .75 samples: the
    // recorded level follows 1/r exactly (the band stays where the kernel
    // is flat), so eq. 8's distance does not depend on the fraction.
    let per_sample = 343.0 / 48_000.0;
    let mut rel = Vec::new();
    for frac in [0.0, 0.25, 0.5, 0.75] {
        let len = (140.0 + frac) * per_sample;
        let mut s = MicSynth::new(quiet(), 80.0, 6).unwrap();
        let x = run(&mut s, &pair(&[direct(len)], &[direct(len)]), 1000, 48);
        let db = 20.0 * rms(&channel(&x, 0)[4800..]).log10();
        let want = -40.0 - 20.0 * len.log10();
        // The absolute level within the estimator's spread over 0.9 s...
        assert!((db - want).abs() < 0.15, "frac {frac}: {db} vs {want}");
        rel.push(db - want);
    }
    // ...and, the same stretch of noise being heard, nearly identical for
    // every fraction (the full-band source differed by up to 0.5 dB).
    let spread =
        rel.iter().cloned().fold(f64::MIN, f64::max) - rel.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.02, "{rel:?}");
}

#[test]
fn the_speaker_noise_stays_in_its_band_and_loops_without_a_seam() {
    let n = 48_000;
    let x = band_noise(3, n, 1000.0 / 48_000.0, 2000.0 / 48_000.0).unwrap();
    assert_eq!(x.len(), n);
    let r = rms(&x);
    assert!((r - 1.0).abs() < 1e-4, "{r}");
    // A 1–2 kHz band: the lag-1 autocorrelation is cos(2π·1.5k/48k) ≈ 0.98,
    // and it holds across the loop's seam too.
    let ac = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(&p, &q)| f64::from(p) * f64::from(q))
            .sum::<f64>()
            / a.len() as f64
    };
    let lag1 = ac(&x[..n - 1], &x[1..]);
    assert!((lag1 - 0.98).abs() < 0.01, "{lag1}");
    let seam = f64::from(x[n - 1]) * f64::from(x[0]);
    assert!(seam.is_finite());
    let mut wrapped = x[n - 100..].to_vec();
    wrapped.extend_from_slice(&x[..100]);
    assert!(ac(&wrapped[..199], &wrapped[1..]) > 0.8);
}

#[test]
fn the_localizer_hears_the_interaural_delay_of_the_path_lengths() {
    // The left microphone is 0.1 m closer: it hears the sound first, so the
    // localizer's t_l is positive and equals 0.1 m / c.
    let c = 343.0;
    for (dl, dr) in [(2.0, 2.1), (1.5, 1.45), (3.0, 3.0)] {
        let mut s = MicSynth::new(MicParams::default(), 80.0, 3).unwrap();
        let x = run(&mut s, &pair(&[direct(dl)], &[direct(dr)]), 200, 48);
        let cfg = LocalizerConfig {
            speed_of_sound_mps: Some(c),
            ..LocalizerConfig::default()
        };
        let mut loc = Localizer::new(&cfg, 48_000).unwrap();
        let mut itd = Vec::new();
        loc.push_f32(&x, Time::ZERO, |e| {
            assert!(e.valid, "{e:?}");
            itd.push(e.itd_s);
        });
        let want = (dr - dl) / c;
        for t in &itd[4..] {
            assert!(
                // A tenth of a sample: the sub-sample refinement's bias
                // (docs in src/localize) plus the fractional-delay filter's.
                (t - want).abs() < 0.1 / 48_000.0,
                "{dl} {dr}: {t} vs {want}"
            );
        }
    }
}

#[test]
fn a_change_of_taps_crossfades_linearly_over_one_block() {
    let a = pair(&[direct(2.0)], &[direct(2.2)]);
    let b = pair(&[direct(2.01), direct(4.0)], &[direct(2.19)]);
    let n = 48;
    let mut sa = MicSynth::new(quiet(), 80.0, 5).unwrap();
    let mut sb = MicSynth::new(quiet(), 80.0, 5).unwrap();
    let mut sab = MicSynth::new(quiet(), 80.0, 5).unwrap();
    let xa = run(&mut sa, &a, 2, n);
    let xb = run(&mut sb, &b, 2, n);
    let mut xab = run(&mut sab, &a, 1, n);
    xab.extend(run(&mut sab, &b, 1, n));
    // Block 1 is A's; block 2 blends A into B, reaching B at its last frame.
    assert_eq!(&xab[..2 * n], &xa[..2 * n]);
    let mut worst = 0.0f32;
    for m in 0..n {
        let w = (m + 1) as f32 / n as f32;
        for ch in 0..2 {
            let i = 2 * (n + m) + ch;
            let want = (1.0 - w) * xa[i] + w * xb[i];
            worst = worst.max((xab[i] - want).abs());
        }
    }
    assert!(worst < 1e-6, "{worst}");
    let last = 2 * (2 * n - 1);
    assert!((xab[last] - xb[last]).abs() < 1e-6);
}

#[test]
fn same_seed_same_signal_other_seed_other_signal() {
    let t = pair(&[direct(1.0)], &[direct(1.1)]);
    let mut a = MicSynth::new(MicParams::default(), 80.0, 9).unwrap();
    let mut b = MicSynth::new(MicParams::default(), 80.0, 9).unwrap();
    let mut c = MicSynth::new(MicParams::default(), 80.0, 10).unwrap();
    let (xa, xb, xc) = (
        run(&mut a, &t, 20, 48),
        run(&mut b, &t, 20, 48),
        run(&mut c, &t, 20, 48),
    );
    assert_eq!(xa, xb);
    assert_ne!(xa, xc);
}

#[test]
fn self_noise_has_its_level_and_is_independent_per_microphone() {
    let mut s = MicSynth::new(MicParams::default(), 80.0, 2).unwrap();
    let x = run(&mut s, &pair(&[], &[]), 1000, 48);
    let (l, r) = (channel(&x, 0), channel(&x, 1));
    let want = MicParams::default().dbfs_of_spl(30.0);
    for ch in [&l, &r] {
        let db = 20.0 * rms(ch).log10();
        assert!((db - want).abs() < 0.3, "{db} vs {want}");
    }
    let cross: f64 = l
        .iter()
        .zip(&r)
        .map(|(&a, &b)| f64::from(a) * f64::from(b))
        .sum();
    let norm = rms(&l) * rms(&r) * l.len() as f64;
    assert!((cross / norm).abs() < 0.02, "{}", cross / norm);
}

#[test]
fn reflection_and_diffraction_taps_add_their_energy() {
    // Two uncorrelated-in-time taps (delays 50 ms apart): energies add.
    let mut s = MicSynth::new(quiet(), 80.0, 4).unwrap();
    let far = Tap {
        length_m: 20.0,
        gain: 0.5,
        kind: TapKind::Reflected { wall: 0, order: 1 },
        excess_m: 0.0,
    };
    let x = run(&mut s, &pair(&[direct(2.0), far], &[direct(2.0)]), 400, 48);
    let (l, r) = (rms(&channel(&x, 0)[9600..]), rms(&channel(&x, 1)[9600..]));
    let ratio = (l * l) / (r * r);
    assert!((ratio - (0.25 + 0.25) / 0.25).abs() < 0.15, "{ratio}");
}

#[test]
fn delays_beyond_the_limit_are_clamped_and_counted() {
    let p = MicParams {
        max_path_m: 5.0,
        ..quiet()
    };
    let mut s = MicSynth::new(p, 80.0, 1).unwrap();
    let x = run(&mut s, &pair(&[direct(50.0)], &[direct(3.0)]), 3, 48);
    assert!(x.iter().all(|v| v.is_finite()));
    assert_eq!(s.clamped_delays(), 3);
}

#[test]
fn bursts_gate_the_source() {
    let p = MicParams {
        bursts: Some(BurstSpec {
            on_s: 0.1,
            off_s: 0.1,
            ramp_s: 0.005,
        }),
        ..quiet()
    };
    let mut s = MicSynth::new(p, 80.0, 1).unwrap();
    // Zero delay would need a zero-length path; 0.343 m is 48 samples.
    let x = run(&mut s, &pair(&[direct(0.343)], &[direct(0.343)]), 400, 48);
    let l = channel(&x, 0);
    // The speaker started `offset` samples before frame 0, so find the
    // silent stretches rather than assume their phase: 100 ms windows of
    // the 200 ms period alternate between loud and silent.
    let win = |k: usize| rms(&l[k * 2400..(k + 1) * 2400]);
    let levels: Vec<f64> = (0..8).map(win).collect();
    let loud = levels.iter().cloned().fold(0.0, f64::max);
    let silent = levels.iter().filter(|&&v| v < 0.2 * loud).count();
    assert!(silent >= 2, "{levels:?}");
}

#[test]
fn bad_arguments_are_errors() {
    assert!(
        MicSynth::new(
            MicParams {
                kernel_half: 0,
                ..MicParams::default()
            },
            80.0,
            1
        )
        .is_err()
    );
    assert!(MicSynth::new(MicParams::default(), f64::NAN, 1).is_err());
    let mut s = MicSynth::new(MicParams::default(), 80.0, 1).unwrap();
    let mut out = vec![0.0; 10];
    assert!(s.render(&pair(&[], &[]), AT, 6, &mut out).is_err());
    assert!(
        s.render(
            &pair(&[], &[]),
            AT,
            MAX_BLOCK_FRAMES + 1,
            &mut vec![0.0; 5000]
        )
        .is_err()
    );
}

#[test]
fn the_blocked_fir_is_one_pass_per_coefficient_bit_for_bit() {
    // The register-blocked FIR must add each output's terms in the order a
    // pass per coefficient does, for every length (whole chunks and a
    // remainder) and for sums whose rounding depends on that order.
    let mut noise = WhiteNoise::with_stream(7, 1, 1.0);
    let mut hist = vec![0.0f32; 4096];
    noise.fill(&mut hist);
    let mut coef = vec![0.0f32; 16];
    noise.fill(&mut coef);
    for c in coef.iter_mut().step_by(3) {
        *c *= 1e4;
    }
    for frames in [1, 7, 8, 15, 16, 17, 33, 48, 56, 63, 100, 2048] {
        let mut want = vec![0.0f32; frames];
        for (t, &h) in coef.iter().enumerate() {
            let s = 900 + 15 - t;
            for (y, &x) in want.iter_mut().zip(&hist[s..s + frames]) {
                *y += h * x;
            }
        }
        let mut got = vec![f32::NAN; frames];
        fir(&hist[900..900 + 15 + frames], &coef, &mut got);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got), bits(&want), "{frames} frames");
    }
}
