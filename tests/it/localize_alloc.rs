//! The per-hop path allocates nothing: the counting allocator sees zero
//! allocations while the localizer runs hundreds of hops, for every sample
//! format, method, smoothing and calibration.

use phonotaxis::acoustics::fractional_delay::delay_signal;
use phonotaxis::acoustics::signal::white_noise;
use phonotaxis::clock::Time;
use phonotaxis::localize::{Localizer, LocalizerConfig, Method};
use phonotaxis::rt::alloc_count::count_allocations;

#[test]
fn per_hop_path_allocates_nothing() {
    let s = white_noise(1, 96_000, 0.1);
    let r = delay_signal(&s, 12.3, 32);
    let x: Vec<f32> = s.iter().zip(&r).flat_map(|(&a, &b)| [a, b]).collect();
    let x16: Vec<i16> = x.iter().map(|&v| (v * 32_767.0) as i16).collect();
    let x32: Vec<i32> = x.iter().map(|&v| (f64::from(v) * 2e9) as i32).collect();
    for method in [Method::GccPhat, Method::Ncc] {
        for equalize in [true, false] {
            let cfg = LocalizerConfig {
                method,
                minimum_phase_equalization: equalize,
                bearing_smoothing_s: 0.2,
                level_smoothing_s: 0.5,
                reference_level_db: Some(-30.0),
                ..LocalizerConfig::default()
            };
            let mut loc = Localizer::new(&cfg, 48_000).expect("valid");
            let mut hops = 0usize;
            let ((), n) = count_allocations(|| {
                for chunk in x.chunks(2 * 480) {
                    loc.push_f32(chunk, Time::ZERO, |_| hops += 1);
                }
                for chunk in x16.chunks(2 * 512) {
                    loc.push_i16(chunk, Time::from_nanos(5), |_| hops += 1);
                }
                for chunk in x32.chunks(2 * 1000) {
                    loc.push_i32(chunk, Time::from_nanos(5), |_| hops += 1);
                }
                loc.reset();
            });
            assert!(hops > 500, "{hops} hops");
            assert_eq!(
                n, 0,
                "{method:?} equalize {equalize}: {n} allocations on the hop path"
            );
        }
    }
}
