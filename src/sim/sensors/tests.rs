use super::*;
use crate::sim::world::ObstacleKind;
use std::f64::consts::{FRAC_PI_2, TAU};

fn world(kind: ObstacleKind) -> World {
    crate::sim::world::test_box_room(kind)
}

fn quiet() -> IrParams {
    IrParams {
        noise: false,
        ..IrParams::default()
    }
}

fn read_one(ir: &mut IrArray, w: &World, pose: Pose) -> SimIrReading {
    let mut out = [SimIrReading::default(); 1];
    ir.read(w, &pose, &mut out).unwrap();
    out[0]
}

#[test]
fn ranges_against_hand_computed_geometry() {
    for kind in [ObstacleKind::Low, ObstacleKind::High] {
        let w = world(kind);
        let front = IrSensorPose::new([0.1, 0.0], 0.0);
        let mut ir = IrArray::new(&[front], quiet(), 1).unwrap();
        // 0.9 m to the box face: beyond 0.8 m.
        let r = read_one(&mut ir, &w, Pose::new(1.0, 1.5, 0.0));
        assert_eq!(r.status, IrStatus::OutOfRange);
        assert_eq!(r.distance_m, Some(0.8));
        assert_eq!(r.true_distance_m, None);
        // 0.4 m.
        let r = read_one(&mut ir, &w, Pose::new(1.5, 1.5, 0.0));
        assert_eq!(r.status, IrStatus::InRange);
        assert!((r.distance_m.unwrap() - 0.4).abs() < 1e-12, "{kind:?}");
        // Robot turned left by 90°, sensor aimed 90° right of forward: the
        // mount turns with the robot, so (0.1, 0) in the robot frame is
        // (1.5, 1.6) in the world, and the beam looks along +x: 0.5 m.
        let side = IrSensorPose::new([0.1, 0.0], -FRAC_PI_2);
        let mut ir2 = IrArray::new(&[side], quiet(), 1).unwrap();
        let r = read_one(&mut ir2, &w, Pose::new(1.5, 1.5, FRAC_PI_2));
        assert!((r.distance_m.unwrap() - 0.5).abs() < 1e-12);
        // Looking up to the top wall from y = 2.5: 0.5 m.
        let r = read_one(&mut ir, &w, Pose::new(1.0, 2.4, FRAC_PI_2));
        assert!((r.distance_m.unwrap() - 0.5).abs() < 1e-12);
    }
}

#[test]
fn below_minimum_range_folds_back_to_a_larger_reading() {
    let w = world(ObstacleKind::Low);
    let mut ir = IrArray::new(&[IrSensorPose::new([0.0, 0.0], 0.0)], quiet(), 1).unwrap();
    let r = read_one(&mut ir, &w, Pose::new(1.97, 1.5, 0.0));
    assert_eq!(r.status, IrStatus::TooClose);
    assert!((r.true_distance_m.unwrap() - 0.03).abs() < 1e-12);
    let want = 0.04 * 0.04 / 0.03;
    assert!((r.distance_m.unwrap() - want).abs() < 1e-12);
    assert!(r.distance_m.unwrap() > 0.04);
    // Very close reads as far.
    let r = read_one(&mut ir, &w, Pose::new(1.999, 1.5, 0.0));
    assert!((r.distance_m.unwrap() - 0.8).abs() < 1e-9);
}

#[test]
fn noise_has_the_documented_deviation() {
    let w = world(ObstacleKind::Low);
    let mut ir = IrArray::new(
        &[IrSensorPose::new([0.1, 0.0], 0.0)],
        IrParams::default(),
        9,
    )
    .unwrap();
    let n = 20_000;
    let (mut m1, mut m2) = (0.0, 0.0);
    for _ in 0..n {
        let d = read_one(&mut ir, &w, Pose::new(1.5, 1.5, 0.0))
            .distance_m
            .unwrap();
        m1 += d;
        m2 += d * d;
    }
    let mean = m1 / f64::from(n);
    let std = (m2 / f64::from(n) - mean * mean).sqrt();
    // σ(0.4) = 0.002 + 0.02·(0.4/0.8)² = 0.007.
    assert!((mean - 0.4).abs() < 2e-4, "{mean}");
    assert!((std - 0.007).abs() < 3e-4, "{std}");
}

#[test]
fn dropout_loses_readings_at_the_given_rate() {
    let w = world(ObstacleKind::Low);
    let params = IrParams {
        dropout_prob: 0.2,
        ..quiet()
    };
    let mut ir = IrArray::new(&[IrSensorPose::new([0.1, 0.0], 0.0)], params, 5).unwrap();
    let n = 20_000;
    let lost = (0..n)
        .filter(|_| {
            let r = read_one(&mut ir, &w, Pose::new(1.5, 1.5, 0.0));
            assert_eq!(r.distance_m.is_none(), r.status == IrStatus::Dropout);
            r.status == IrStatus::Dropout
        })
        .count();
    let p = lost as f64 / f64::from(n);
    assert!((p - 0.2).abs() < 0.01, "{p}");
}

#[test]
fn beam_width_catches_a_corner_a_single_ray_misses() {
    let w = world(ObstacleKind::Low);
    // From (1.5, 0.97) looking along +x: the box's bottom face is at y = 1,
    // 3 cm above the ray. At 0.5 m to x = 2 a 4° half-beam rises 3.5 cm.
    let pose = Pose::new(1.5, 0.97, 0.0);
    let s = [IrSensorPose::new([0.0, 0.0], 0.0)];
    let mut narrow = IrArray::new(&s, quiet(), 1).unwrap();
    assert_eq!(read_one(&mut narrow, &w, pose).status, IrStatus::OutOfRange);
    let wide = IrParams {
        beam_half_angle_rad: 4f64.to_radians(),
        ..quiet()
    };
    let mut wide = IrArray::new(&s, wide, 1).unwrap();
    let r = read_one(&mut wide, &w, pose);
    assert_eq!(r.status, IrStatus::InRange);
    assert!(r.distance_m.unwrap() > 0.5 && r.distance_m.unwrap() < 0.8);
}

#[test]
fn same_seed_same_readings() {
    let w = world(ObstacleKind::High);
    let sensors = [
        IrSensorPose::new([0.2, 0.1], 0.5),
        IrSensorPose::new([0.2, -0.1], -0.5),
    ];
    let params = IrParams {
        dropout_prob: 0.1,
        ..IrParams::default()
    };
    let run = |seed| {
        let mut ir = IrArray::new(&sensors, params, seed).unwrap();
        let mut all = Vec::new();
        for k in 0..200 {
            let mut out = [SimIrReading::default(); 2];
            let pose = Pose::new(1.0 + 0.004 * f64::from(k), 1.4, 0.1);
            ir.read(&w, &pose, &mut out).unwrap();
            all.extend(out);
        }
        all
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn wrong_buffer_length_is_an_error() {
    let w = world(ObstacleKind::Low);
    let mut ir = IrArray::new(&[IrSensorPose::new([0.0, 0.0], 0.0)], quiet(), 1).unwrap();
    let mut out = [SimIrReading::default(); 2];
    assert_eq!(
        ir.read(&w, &Pose::default(), &mut out),
        Err(SimError::BufferLength {
            got: 2,
            expected: 1
        })
    );
    let bad = IrSensorPose {
        max_range_m: f64::NAN,
        ..IrSensorPose::new([0.0, 0.0], 0.0)
    };
    assert!(IrArray::new(&[bad], quiet(), 1).is_err());
}

#[test]
fn encoders_count_a_known_rotation() {
    let enc = Encoders::new(EncoderParams::default(), 1).unwrap();
    let cpr = 500.0 * 4.0 * 43.0;
    assert_eq!(enc.params().counts_per_wheel_rev(), cpr);
    assert_eq!(enc.count(TAU), 86_000);
    assert_eq!(enc.count(-TAU / 2.0), -43_000);
    assert_eq!(enc.count(10.0 * TAU), 860_000);
    // Quantisation: less than one count reads 0, a hair below zero reads −1.
    let one = TAU / cpr;
    assert_eq!(enc.count(0.999 * one), 0);
    assert_eq!(enc.count(1.001 * one), 1);
    assert_eq!(enc.count(-0.001 * one), -1);
    assert_eq!(enc.count(f64::NAN), 0);
    // A directly driven wheel (no gear): 2000 counts per turn.
    let direct = Encoders::new(
        EncoderParams {
            gear_ratio: 1.0,
            ..EncoderParams::default()
        },
        1,
    )
    .unwrap();
    assert_eq!(direct.count(TAU), 2000);
}

#[test]
fn encoders_follow_the_plant_and_drop_reads() {
    use crate::sim::plant::{Plant, PlantParams};
    let mut p = Plant::new(PlantParams::default(), Pose::default()).unwrap();
    for _ in 0..1000 {
        p.step([2.0, -1.0]);
    }
    let s = p.state();
    let mut enc = Encoders::new(EncoderParams::default(), 2).unwrap();
    let [l, r] = enc.read(s.wheel_angle_rad);
    let cpr = 86_000.0;
    assert_eq!(l, Some((s.wheel_angle_rad[0] / TAU * cpr).floor() as i64));
    assert_eq!(r, Some((s.wheel_angle_rad[1] / TAU * cpr).floor() as i64));
    assert!(l.unwrap() > 0 && r.unwrap() < 0);
    let mut lossy = Encoders::new(
        EncoderParams {
            dropout_prob: 0.3,
            ..EncoderParams::default()
        },
        2,
    )
    .unwrap();
    let lost = (0..10_000)
        .flat_map(|_| lossy.read([1.0, 1.0]))
        .filter(Option::is_none)
        .count();
    let p = lost as f64 / 20_000.0;
    assert!((p - 0.3).abs() < 0.015, "{p}");
}
