//! The sign convention: channel 0 is the LEFT microphone, a source on the
//! left has a positive ITD and a positive bearing (ROS REP-103), for every
//! sample format the capture may deliver.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::geometry::MicPair;
use phonotaxis::acoustics::room::{RirParams, ShoeboxRoom};
use phonotaxis::acoustics::signal::white_noise;
use phonotaxis::clock::Time;
use phonotaxis::localize::{Localizer, Method};

/// Left and right microphone signals of a robot at the origin facing +x,
/// with a source 1.5 m away at 40° to its LEFT (+y), from the image-source
/// simulator (anechoic), interleaved.
fn robot_hears_source_on_its_left() -> (Vec<f32>, f64) {
    let room = ShoeboxRoom::anechoic([10.0, 10.0, 4.0]).expect("valid room");
    let mics = MicPair::on_robot([5.0, 5.0, 0.3], 0.0, SPACING_M);
    let a = 40f64.to_radians();
    let source = [5.0 + 1.5 * a.cos(), 5.0 + 1.5 * a.sin(), 0.3];
    let truth = mics.lateral_angle_rad(source).to_degrees();
    let s = white_noise(5, 24_000, 0.1);
    let [l, r] = room
        .render_pair(&s, source, &mics, &RirParams::new(f64::from(FS), 0.02))
        .expect("inside");
    (interleave(&l, &r), truth)
}

#[test]
fn sign_convention_source_on_the_left_gives_positive_itd_and_bearing() {
    let (x, truth) = robot_hears_source_on_its_left();
    assert!((truth - 40.0).abs() < 0.5, "geometry: {truth}");
    for method in [Method::GccPhat, Method::Ncc] {
        let cfg = phonotaxis::localize::LocalizerConfig { method, ..config() };
        let est = run(&cfg, &x);
        for e in est.iter().skip(2) {
            assert!(e.valid, "{method:?}: {e:?}");
            assert!(
                e.itd_s > 0.0,
                "{method:?}: left first must be t_l > 0: {e:?}"
            );
            assert!(
                e.bearing_rad > 0.0,
                "{method:?}: left must be positive: {e:?}"
            );
            assert!(
                (e.bearing_rad.to_degrees() - truth).abs() < 1.0,
                "{method:?}: {e:?}"
            );
        }
        // Swapping the microphones puts the source on the right.
        let est = run(&cfg, &swap_channels(&x));
        for e in est.iter().skip(2) {
            assert!(
                e.itd_s < 0.0 && e.bearing_rad < 0.0,
                "{method:?} swapped: {e:?}"
            );
        }
    }
}

#[test]
fn sign_convention_holds_for_i16_and_i32_capture() {
    let (x, truth) = robot_hears_source_on_its_left();
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let g = 0.5 / peak;
    let x16: Vec<i16> = x.iter().map(|&v| (v * g * 32_767.0) as i16).collect();
    let x32: Vec<i32> = x
        .iter()
        .map(|&v| (f64::from(v * g) * 2_147_483_647.0) as i32)
        .collect();
    let cfg = config();
    let mut a = Localizer::new(&cfg, FS).expect("valid");
    let mut b = Localizer::new(&cfg, FS).expect("valid");
    let (mut ea, mut eb) = (Vec::new(), Vec::new());
    a.push_i16(&x16, Time::ZERO, |e| ea.push(*e));
    b.push_i32(&x32, Time::ZERO, |e| eb.push(*e));
    assert_eq!(ea.len(), eb.len());
    for (p, q) in ea.iter().zip(&eb).skip(2) {
        assert!(p.valid && q.valid);
        assert!((p.bearing_rad.to_degrees() - truth).abs() < 1.0, "{p:?}");
        assert!((q.bearing_rad.to_degrees() - truth).abs() < 1.0, "{q:?}");
        // Same signal, same level: −6 dB peak scaling applies to both.
        assert!((p.level_db - q.level_db).abs() < 0.01);
    }
}
