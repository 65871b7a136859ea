//! Reverberant rooms from the image-source simulator: a source 1–2 m away
//! and above the microphones, RT60 0.3 and 0.6 s, 10 and 0 dB SNR,
//! continuous and bursty. Mirrors the accuracy benchmark on a small sample.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::geometry::MicPair;
use phonotaxis::acoustics::room::{AbsorptionModel, RirParams, ShoeboxRoom};
use phonotaxis::acoustics::signal::{Bursts, add_noise_at_snr, burst_noise, white_noise};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

/// One random scene: returns the interleaved signals and the true lateral
/// angle in degrees.
fn scene(seed: u64, rt60: f64, snr: f64, bursty: bool) -> (Vec<f32>, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    loop {
        let dims = [
            uniform(&mut rng, 4.0, 7.0),
            uniform(&mut rng, 3.0, 5.0),
            2.8,
        ];
        let c = [
            uniform(&mut rng, 0.6, dims[0] - 0.6),
            uniform(&mut rng, 0.6, dims[1] - 0.6),
            uniform(&mut rng, 0.2, 0.5),
        ];
        let yaw = uniform(&mut rng, -3.1, 3.1);
        let (r, dz) = (uniform(&mut rng, 1.0, 2.0), uniform(&mut rng, 0.2, 0.8));
        let az = yaw + uniform(&mut rng, -80.0, 80.0).to_radians();
        let h = (r * r - dz * dz).sqrt();
        let src = [c[0] + h * az.cos(), c[1] + h * az.sin(), c[2] + dz];
        if !(0..3).all(|i| src[i] > 0.3 && src[i] < dims[i] - 0.3) {
            continue;
        }
        let room =
            ShoeboxRoom::with_rt60(dims, rt60, SPEED, AbsorptionModel::Sabine).expect("room");
        let mics = MicPair::on_robot(c, yaw, SPACING_M);
        let n = FS as usize * 3 / 2;
        let (s, active) = if bursty {
            let mut env = Bursts::new(0.2, 0.2, 0.005, f64::from(FS), 0.0);
            let (s, a) = burst_noise(seed, n, 0.1, &mut env);
            (s, Some(a))
        } else {
            (white_noise(seed, n, 0.1), None)
        };
        let p = RirParams {
            speed_of_sound_mps: SPEED,
            ..RirParams::new(f64::from(FS), rt60)
        };
        let [mut l, mut rr] = room.render_pair(&s, src, &mics, &p).expect("inside");
        add_noise_at_snr(&mut [&mut l, &mut rr], snr, active.as_deref(), seed + 7);
        return (
            interleave(&l, &rr),
            mics.lateral_angle_rad(src).to_degrees(),
        );
    }
}

#[test]
fn reverberant_rooms_median_bearing_within_five_degrees() {
    let cfg = config();
    let mut errors = Vec::new();
    let mut seed = 40;
    for rt60 in [0.3, 0.6] {
        for snr in [10.0, 0.0] {
            for bursty in [false, true] {
                for _ in 0..2 {
                    seed += 1;
                    let (x, truth) = scene(seed, rt60, snr, bursty);
                    let med = median_valid_deg(&run(&cfg, &x));
                    let err = med.map_or(180.0, |m| (m - truth).abs());
                    eprintln!(
                        "RT60 {rt60} SNR {snr} bursty {bursty}: truth {truth:.1}°, median {med:?}, error {err:.2}°"
                    );
                    errors.push(err);
                }
            }
        }
    }
    let within = errors.iter().filter(|&&e| e <= 5.0).count();
    // The benchmark's rate is 99 %: of 16 scenes at most one may miss.
    assert!(
        within + 1 >= errors.len(),
        "{within}/{} within 5°: {errors:?}",
        errors.len()
    );
    errors.sort_by(f64::total_cmp);
    assert!(
        errors[errors.len() / 2] < 1.0,
        "median error {:.2}°",
        errors[errors.len() / 2]
    );
}
