//! Simulated bearing-only runs (no dependency on `sim`): a static source, a
//! robot pose trajectory, noisy two-microphone bearings (σ 2°, 10 % outliers
//! uniform in ±90°) and a level range, biased as in a reverberant room where
//! the test says so.

use super::*;
use std::f64::consts::PI;

/// The test's own noise (independent of the estimator's generator).
struct Noise(SplitMix64);

impl Noise {
    fn new(seed: u64) -> Noise {
        Noise(SplitMix64(seed ^ 0x5EED_F00D))
    }

    fn uniform(&mut self) -> f64 {
        self.0.uniform()
    }

    /// Box–Muller: a true normal, unlike the estimator's approximation.
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

#[derive(Debug, Clone, Copy)]
enum Level {
    /// No level range (uncalibrated).
    Absent,
    /// Free field: the true range with 5 % log-normal noise.
    Unbiased { coherence: f64 },
    /// Reverberant: beyond 1 m reads 0.3× the true range (5 % noise).
    Reverberant { coherence: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Room {
    source: (f64, f64),
    level: Level,
    outliers: f64,
}

impl Room {
    fn at(x: f64, y: f64, level: Level) -> Room {
        Room {
            source: (x, y),
            level,
            outliers: 0.1,
        }
    }

    fn true_range(&self, pose: &OdomPose) -> f64 {
        (self.source.0 - pose.x_m).hypot(self.source.1 - pose.y_m)
    }

    fn true_bearing(&self, pose: &OdomPose) -> f64 {
        let (xr, yr) = pose.to_robot(self.source.0, self.source.1);
        yr.atan2(xr)
    }

    /// What a two-microphone localizer reports: ψ in [−90°, 90°].
    fn hop(&self, noise: &mut Noise, pose: OdomPose) -> Observation {
        let theta = self.true_bearing(&pose);
        let bearing_rad = if noise.uniform() < self.outliers {
            (noise.uniform() - 0.5) * PI
        } else {
            theta.sin().asin() + 2f64.to_radians() * noise.gauss()
        };
        let r = self.true_range(&pose);
        let jitter = (0.05 * noise.gauss()).exp();
        let (level_range_m, coherence) = match self.level {
            Level::Absent => (None, 0.9),
            Level::Unbiased { coherence } => (Some(r * jitter), coherence),
            Level::Reverberant { coherence } => {
                let read = if r > 1.0 { 0.3 * r } else { r };
                (Some(read * jitter), coherence)
            }
        };
        Observation {
            pose,
            bearing_rad,
            coherence,
            level_range_m,
        }
    }
}

fn pose(x_m: f64, y_m: f64, heading_rad: f64) -> OdomPose {
    OdomPose {
        x_m,
        y_m,
        heading_rad,
    }
}

/// `hops` steps of 1 cm along a straight line.
fn straight(start: OdomPose, hops: usize) -> impl Iterator<Item = OdomPose> {
    (0..hops).map(move |k| {
        let d = 0.01 * k as f64;
        pose(
            start.x_m + d * start.heading_rad.cos(),
            start.y_m + d * start.heading_rad.sin(),
            start.heading_rad,
        )
    })
}

/// `hops` steps of 1 cm along a left arc of `radius_m` starting at the
/// origin facing +x.
fn arc(radius_m: f64, hops: usize) -> impl Iterator<Item = OdomPose> {
    (0..hops).map(move |k| {
        let phi = 0.01 * k as f64 / radius_m;
        pose(radius_m * phi.sin(), radius_m * (1.0 - phi.cos()), phi)
    })
}

/// `hops` steps turning on the spot at `from`, `total_rad` in all.
fn turn(from: OdomPose, total_rad: f64, hops: usize) -> impl Iterator<Item = OdomPose> {
    (0..=hops).map(move |k| {
        pose(
            from.x_m,
            from.y_m,
            from.heading_rad + total_rad * k as f64 / hops as f64,
        )
    })
}

fn tracker(seed: u64) -> SourceTrack {
    SourceTrack::new(&SourceTrackConfig::default(), seed).unwrap()
}

/// Runs the hops; returns the last pose.
fn drive(
    t: &mut SourceTrack,
    noise: &mut Noise,
    room: &Room,
    poses: impl Iterator<Item = OdomPose>,
) -> OdomPose {
    let mut last = OdomPose::default();
    for p in poses {
        let o = t.update(&room.hop(noise, p));
        assert_ne!(o, Outcome::Rejected);
        last = p;
    }
    last
}

fn range_error(t: &SourceTrack, room: &Room, at: &OdomPose) -> f64 {
    let e = t.estimate().unwrap();
    (e.range_m(at) - room.true_range(at)).abs() / room.true_range(at)
}

fn bearing_error(t: &SourceTrack, room: &Room, at: &OdomPose) -> f64 {
    let e = t.estimate().unwrap();
    let d = e.bearing_rad(at) - room.true_bearing(at);
    d.sin().atan2(d.cos()).abs()
}

const SEEDS: [u64; 6] = [1, 2, 3, 4, 5, 6];

/// 2 m past a source 3 m away at 1 m lateral offset: the room and the poses
/// (201 hops of 1 cm from the origin facing +x).
fn pass_by(level: Level) -> (Room, impl Iterator<Item = OdomPose>) {
    let room = Room::at(8f64.sqrt(), 1.0, level);
    (room, straight(pose(0.0, 0.0, 0.0), 201))
}

/// A pass-by run with `seed` for both the estimator and the noise.
fn pass_by_run(level: Level, seed: u64) -> (SourceTrack, Room, OdomPose) {
    let (room, poses) = pass_by(level);
    let mut t = tracker(seed);
    let mut noise = Noise::new(seed);
    let end = drive(&mut t, &mut noise, &room, poses);
    (t, room, end)
}

fn assert_finite(t: &SourceTrack) {
    for p in &t.particles {
        assert!(p.x_m.is_finite() && p.y_m.is_finite(), "{p:?}");
        assert!(
            p.w.is_finite() && p.w >= 0.0 && p.level_acc.is_finite(),
            "{p:?}"
        );
    }
    if let Some(e) = t.estimate() {
        let v = [
            e.x_m,
            e.y_m,
            e.cov_m2[0][0],
            e.cov_m2[0][1],
            e.cov_m2[1][1],
            e.mode_probability,
            e.front_probability,
        ];
        assert!(v.iter().all(|x| x.is_finite()), "{e:?}");
    }
}

#[test]
fn pass_by_range_within_15_percent_without_level() {
    for seed in SEEDS {
        let (t, room, end) = pass_by_run(Level::Absent, seed);
        let e = t.estimate().unwrap();
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
        assert!(bearing_error(&t, &room, &end) < 3f64.to_radians());
        assert!(e.range_observable, "seed {seed}: {e:?}");
        assert!(
            e.front_probability > 0.95 && e.mode_probability > 0.95,
            "{e:?}"
        );
        // 10 % outliers must not look like a lost cloud.
        assert_eq!(t.stats().reinits, 0, "seed {seed}");
        assert!(t.stats().resamples > 0);
        assert_finite(&t);
    }
}

#[test]
fn reverberant_level_does_not_drag_the_range_at_low_coherence() {
    for seed in SEEDS {
        let (t, room, end) = pass_by_run(Level::Reverberant { coherence: 0.3 }, seed);
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
        // No worse than without any level, within noise.
        let (t0, _, _) = pass_by_run(Level::Absent, seed);
        let err0 = range_error(&t0, &room, &end);
        assert!(
            err <= err0 + 0.05,
            "seed {seed}: {err:.3} vs {err0:.3} without level"
        );
        assert_eq!(t.stats().reinits, 0);
    }
}

#[test]
fn trusted_biased_level_sets_the_prior_but_bearings_overrule_it() {
    // The contrast to the test above: the same 0.3x level, but claimed at
    // coherence 1, sets the range at initialisation (at coherence 0.3 it
    // hardly does); over the pass the bearings still win, because the
    // level's factor in the proposal is floored (header, step 4).
    for seed in SEEDS {
        let (room, mut poses) = pass_by(Level::Absent);
        let start = poses.next().unwrap();
        let truth = room.true_range(&start);
        let ratio = |coherence: f64| {
            let mut t = tracker(seed);
            let mut noise = Noise::new(seed);
            let mut room = room;
            room.level = Level::Reverberant { coherence };
            drive(&mut t, &mut noise, &room, std::iter::repeat_n(start, 5));
            t.estimate().unwrap().range_m(&start) / truth
        };
        let (trusted, distrusted) = (ratio(1.0), ratio(0.3));
        assert!((trusted - 0.3).abs() < 0.06, "seed {seed}: {trusted:.3}");
        assert!(distrusted > 1.3 * trusted, "seed {seed}: {distrusted:.3}");
        let (t, room, end) = pass_by_run(Level::Reverberant { coherence: 1.0 }, seed);
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
    }
}

#[test]
fn arc_range_within_15_percent() {
    for seed in SEEDS {
        let room = Room::at(3.0, 1.5, Level::Reverberant { coherence: 0.3 });
        let mut t = tracker(seed);
        let mut noise = Noise::new(seed);
        // 2.5 m on a 2 m radius: 72° of turn.
        let end = drive(&mut t, &mut noise, &room, arc(2.0, 251));
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
        assert!(bearing_error(&t, &room, &end) < 3f64.to_radians());
        assert!(t.estimate().unwrap().range_observable);
    }
}

#[test]
fn straight_at_the_source_needs_the_level() {
    // 1.5 m straight at a source 3 m ahead.
    let cfg = SourceTrackConfig::default();
    let coherence = 0.97;
    let sigma = cfg.level_log_sigma(coherence).unwrap();
    let mut total = 0.0;
    for seed in SEEDS {
        let run = |level: Level| {
            let room = Room::at(3.0, 0.0, level);
            let mut t = tracker(seed);
            let mut noise = Noise::new(seed);
            let end = drive(
                &mut t,
                &mut noise,
                &room,
                straight(pose(0.0, 0.0, 0.0), 151),
            );
            (t, room, end)
        };
        // A free-field, unbiased level: the range converges to what one
        // level measurement of σ_ρ allows (front/back stays unresolved:
        // both mirror images match the level, so the line of sight is
        // checked through sin, not the bearing itself).
        let (t, room, end) = run(Level::Unbiased { coherence });
        let e = t.estimate().unwrap();
        let err = range_error(&t, &room, &end);
        assert!(err <= 2.0 * sigma, "seed {seed}: range error {err:.3}");
        total += err;
        assert!(bearing_error(&t, &room, &end).sin().abs() < 0.05, "{e:?}");
        let with_level = e.range_rel_sigma(&end);
        // The reported σ is honest.
        assert!(
            err <= 3.0 * with_level,
            "seed {seed}: {err} vs σ {with_level}"
        );
        // Bearings alone: no range information, and the estimate says so.
        let (t, _, end) = run(Level::Absent);
        let e = t.estimate().unwrap();
        assert!(!e.range_observable, "seed {seed}: {e:?}");
        let without = e.range_rel_sigma(&end);
        assert!(
            without > 0.3 && without > 1.5 * with_level,
            "seed {seed}: {e:?}"
        );
    }
    let mean = total / SEEDS.len() as f64;
    assert!(mean <= sigma, "mean range error {mean:.3} > σ_ρ {sigma:.3}");
}

#[test]
fn turn_resolves_front_back() {
    // A source behind-left (true bearing 162°, heard as 18°) and, as the
    // control, its mirror image in front (heard the same). 20 hops standing,
    // then a 90° left turn on the spot.
    for (sx, sy) in [(-2.5, 0.8), (2.5, 0.8)] {
        for seed in SEEDS {
            let room = Room::at(sx, sy, Level::Absent);
            let mut t = tracker(seed);
            let mut noise = Noise::new(seed);
            let o = pose(0.0, 0.0, 0.0);
            drive(&mut t, &mut noise, &room, std::iter::repeat_n(o, 20));
            let e = t.estimate().unwrap();
            // Standing still, front and back are equally likely.
            assert!(e.mode_probability < 0.7, "({sx}, {sy}) seed {seed}: {e:?}");
            assert!((e.front_probability - 0.5).abs() < 0.2, "{e:?}");
            let end = drive(&mut t, &mut noise, &room, turn(o, PI / 2.0, 100));
            let e = t.estimate().unwrap();
            let berr = bearing_error(&t, &room, &end);
            assert!(berr < 5f64.to_radians(), "({sx}, {sy}) seed {seed}: {berr}");
            assert!(e.mode_probability > 0.95, "{e:?}");
            // After the turn both are in front: the behind one at 72°, its
            // mirror at −72°; the wrong hypothesis would read the opposite.
            let truth_front = room.true_bearing(&end).cos() > 0.0;
            let p = e.front_probability;
            assert!(if truth_front { p > 0.95 } else { p < 0.05 }, "{e:?}");
        }
    }
}

#[test]
fn estimate_survives_blocked_sound_in_odometry_frame() {
    let (mut t, room, end) = pass_by_run(Level::Absent, 7);
    let e0 = t.estimate().unwrap();
    let snapshot = t.particles.clone();
    let stats0 = t.stats();
    // 200 hops without a measurement: 1 m on past the source (it goes
    // behind), then a 90° left turn on the spot.
    let on = straight(end, 101).skip(1);
    let past = pose(end.x_m + 1.0, 0.0, 0.0);
    let blocked: Vec<OdomPose> = on.chain(turn(past, PI / 2.0, 100).skip(1)).collect();
    assert_eq!(blocked.len(), 200);
    for p in &blocked {
        let e = t.estimate().unwrap();
        assert_eq!(e, e0, "the estimate is fixed in the odometry frame");
        let berr = (e.bearing_rad(p) - room.true_bearing(p)).sin().abs();
        assert!(berr < 5f64.to_radians().sin(), "{p:?}: {berr}");
        let rerr = (e.range_m(p) - room.true_range(p)).abs() / room.true_range(p);
        assert!(rerr < 0.15, "{p:?}: {rerr}");
        let front = t.front_probability(p).unwrap();
        let (xr, _) = p.to_robot(room.source.0, room.source.1);
        if xr.abs() > 0.15 {
            assert_eq!(front > 0.5, xr > 0.0, "{p:?}: {front}");
        }
    }
    // Behind at the end of the straight part, in front after the turn.
    assert!(t.front_probability(&past).unwrap() < 0.1);
    assert!(t.front_probability(blocked.last().unwrap()).unwrap() > 0.9);
    assert_eq!(
        t.particles, snapshot,
        "reading the estimate changes nothing"
    );
    assert_eq!(t.stats(), stats0);
    // The sound is back: the cloud still explains it, no re-initialisation.
    let resume = straight(*blocked.last().unwrap(), 50);
    let mut noise = Noise::new(77);
    for p in resume {
        assert_eq!(t.update(&room.hop(&mut noise, p)), Outcome::Updated);
    }
    assert_eq!(t.stats().reinits, 0);
    let last = straight(*blocked.last().unwrap(), 50).last().unwrap();
    assert!(range_error(&t, &room, &last) <= 0.15);
}

fn bad_observations(good: Observation) -> Vec<Observation> {
    let mut v = Vec::new();
    for b in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        v.push(Observation {
            bearing_rad: b,
            ..good
        });
        v.push(Observation {
            coherence: b,
            ..good
        });
        v.push(Observation {
            level_range_m: Some(b),
            ..good
        });
        let mut p = good;
        p.pose.x_m = b;
        v.push(p);
        let mut p = good;
        p.pose.y_m = b;
        v.push(p);
        let mut p = good;
        p.pose.heading_rad = b;
        v.push(p);
    }
    for r in [0.0, -1.0] {
        v.push(Observation {
            level_range_m: Some(r),
            ..good
        });
    }
    let mut p = good;
    p.pose.x_m = 2.0 * MAX_POSE_M;
    v.push(p);
    v
}

#[test]
fn nan_inputs_are_counted_and_ignored() {
    let room = Room::at(3.0, 1.0, Level::Unbiased { coherence: 0.9 });
    let mut noise = Noise::new(3);
    // Before the first good hop: nothing initialises.
    let mut fresh = tracker(3);
    let good = room.hop(&mut noise, pose(0.0, 0.0, 0.0));
    let bad = bad_observations(good);
    for o in &bad {
        assert_eq!(fresh.update(o), Outcome::Rejected, "{o:?}");
    }
    assert_eq!(fresh.estimate(), None);
    assert_eq!(fresh.stats().rejected, bad.len() as u64);
    assert_eq!(fresh.stats().accepted, 0);
    // After 50 good hops: the state does not move.
    let mut t = tracker(3);
    let end = drive(&mut t, &mut noise, &room, straight(pose(0.0, 0.0, 0.0), 50));
    let (snapshot, e0, stats0) = (t.particles.clone(), t.estimate(), t.stats());
    let good = room.hop(&mut noise, end);
    for o in &bad {
        assert_eq!(t.update(o), Outcome::Rejected, "{o:?}");
    }
    assert_eq!(t.particles, snapshot);
    assert_eq!(t.estimate(), e0);
    assert_eq!(t.stats().rejected, stats0.rejected + bad.len() as u64);
    assert_eq!(t.stats().accepted, stats0.accepted);
    assert_eq!(t.front_probability(&bad[3].pose), None);
    assert_eq!(t.update(&good), Outcome::Updated);
    assert_finite(&t);
}

#[test]
fn extreme_finite_inputs_keep_the_state_finite() {
    let room = Room::at(3.0, 1.0, Level::Unbiased { coherence: 0.9 });
    let mut noise = Noise::new(4);
    let mut t = tracker(4);
    let mut poses = straight(pose(0.0, 0.0, 0.0), 400);
    for k in 0..400 {
        let p = poses.next().unwrap();
        let mut o = room.hop(&mut noise, p);
        match k % 8 {
            0 => o.bearing_rad = 1.0e6,
            1 => o.coherence = -3.0,
            2 => o.coherence = 7.0,
            3 => o.level_range_m = Some(1.0e-300),
            4 => o.level_range_m = Some(1.0e300),
            5 => o.pose.heading_rad += 1.0e9,
            6 => o.pose.x_m = MAX_POSE_M,
            _ => {}
        }
        assert_ne!(t.update(&o), Outcome::Rejected, "{o:?}");
        assert_finite(&t);
    }
}

#[test]
fn first_hop_reflection_does_not_seed_the_cloud() {
    for seed in SEEDS {
        let (room, mut poses) = pass_by(Level::Absent);
        let mut t = tracker(seed);
        let mut noise = Noise::new(seed);
        // The first hop is a reflection from the right.
        let mut o = room.hop(&mut noise, poses.next().unwrap());
        o.bearing_rad = -60f64.to_radians();
        assert_eq!(t.update(&o), Outcome::Collecting);
        for _ in 1..SourceTrackConfig::default().init_hops - 1 {
            let p = poses.next().unwrap();
            assert_eq!(t.update(&room.hop(&mut noise, p)), Outcome::Collecting);
            assert_eq!(t.estimate(), None);
        }
        let p = poses.next().unwrap();
        assert_eq!(t.update(&room.hop(&mut noise, p)), Outcome::Initialised);
        // Started from a true bearing: both rays straddle the source's.
        let e = t.estimate().unwrap();
        let (xr, yr) = p.to_robot(e.x_m, e.y_m);
        let truth = room.true_bearing(&p).sin();
        assert!((yr / xr.hypot(yr) - truth).abs() < 0.1, "{e:?}");
        let end = drive(&mut t, &mut noise, &room, poses);
        assert_eq!(t.stats().reinits, 0, "seed {seed}");
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
    }
}

#[test]
fn burst_of_reflections_is_recovered() {
    for seed in SEEDS {
        let (room, mut poses) = pass_by(Level::Absent);
        let mut t = tracker(seed);
        let mut noise = Noise::new(seed);
        // The first 10 hops all come from a wall on the right: the cloud
        // starts on a wrong ray and must notice.
        for _ in 0..10 {
            let mut o = room.hop(&mut noise, poses.next().unwrap());
            o.bearing_rad = -60f64.to_radians() + 0.01 * noise.gauss();
            t.update(&o);
        }
        assert!(t.estimate().unwrap().bearing_rad(&pose(0.1, 0.0, 0.0)) < 0.0);
        let end = drive(&mut t, &mut noise, &room, poses);
        assert!(t.stats().reinits >= 1, "seed {seed}");
        let err = range_error(&t, &room, &end);
        assert!(err <= 0.15, "seed {seed}: range error {err:.3}");
    }
}

#[test]
fn deterministic_for_a_seed() {
    let run = |seed: u64| {
        let (room, poses) = pass_by(Level::Reverberant { coherence: 0.5 });
        let mut t = tracker(seed);
        let mut noise = Noise::new(1);
        poses
            .map(|p| {
                t.update(&room.hop(&mut noise, p));
                t.estimate()
            })
            .collect::<Vec<_>>()
    };
    let (a, b, c) = (run(11), run(11), run(12));
    assert_eq!(a, b);
    assert_ne!(a, c, "the seed drives the filter's randomness");
    let (room, poses) = pass_by(Level::Absent);
    let end = poses.last().unwrap();
    for e in [a.last().unwrap().unwrap(), c.last().unwrap().unwrap()] {
        let err = (e.range_m(&end) - room.true_range(&end)).abs() / room.true_range(&end);
        assert!(err <= 0.15, "{err}");
    }
}

#[test]
fn regularisation_prevents_collapse() {
    // Resample at every hop (any weight spread is below ESS = N).
    let cfg = SourceTrackConfig {
        resample_ess_fraction: 1.0,
        ..SourceTrackConfig::default()
    };
    let (room, poses) = pass_by(Level::Absent);
    let mut room = room;
    let mut t = SourceTrack::new(&cfg, 8).unwrap();
    let mut noise = Noise::new(8);
    let end = drive(&mut t, &mut noise, &room, poses);
    room.outliers = 0.0;
    let resamples = t.stats().resamples;
    // 1000 hops standing still with exact bearings: 1000 resamplings, each
    // duplicating particles.
    for _ in 0..1000 {
        let theta = room.true_bearing(&end);
        t.update(&Observation {
            pose: end,
            bearing_rad: theta,
            coherence: 0.9,
            level_range_m: None,
        });
    }
    assert!(t.stats().resamples >= resamples + 990, "{:?}", t.stats());
    let mut xy: Vec<(u64, u64)> = t
        .particles
        .iter()
        .map(|p| (p.x_m.to_bits(), p.y_m.to_bits()))
        .collect();
    xy.sort_unstable();
    xy.dedup();
    assert!(xy.len() > t.particles.len() / 2, "{} distinct", xy.len());
    let e = t.estimate().unwrap();
    let c = e.cov_m2;
    assert!(c[0][0] * c[1][1] - c[0][1] * c[0][1] > 0.0, "{c:?}");
    // Standing still gives no range information and every resampling adds
    // Monte Carlo noise, so the mean wanders along the line of sight; it
    // stays within what the cloud itself claims.
    let err_m = range_error(&t, &room, &end) * room.true_range(&end);
    assert!(err_m <= 4.0 * e.range_sigma_m(&end), "{err_m} vs {e:?}");
    assert!(bearing_error(&t, &room, &end) < 2f64.to_radians());
}

#[test]
fn update_never_reallocates_the_particle_storage() {
    // Not the counting allocator (that needs a global allocator for the
    // whole lib test binary; the bench installs it and checks `update`):
    // here only that the two buffers stay the same.
    let (room, poses) = pass_by(Level::Unbiased { coherence: 0.8 });
    let mut t = tracker(9);
    fn bufs(t: &SourceTrack) -> [(usize, usize); 2] {
        let mut v = [
            (t.particles.as_ptr() as usize, t.particles.capacity()),
            (t.scratch.as_ptr() as usize, t.scratch.capacity()),
        ];
        v.sort_unstable();
        v
    }
    let before = bufs(&t);
    let mut noise = Noise::new(9);
    drive(&mut t, &mut noise, &room, poses);
    assert!(t.stats().resamples > 0);
    assert_eq!(bufs(&t), before);
}

#[test]
fn reset_forgets_and_reinitialises() {
    let (mut t, room, end) = pass_by_run(Level::Absent, 10);
    t.reset();
    assert_eq!(t.estimate(), None);
    assert_eq!(t.front_probability(&end), None);
    let mut noise = Noise::new(10);
    let k = t.config().init_hops;
    for _ in 1..k {
        assert_eq!(t.update(&room.hop(&mut noise, end)), Outcome::Collecting);
    }
    assert_eq!(t.estimate(), None);
    assert_eq!(t.update(&room.hop(&mut noise, end)), Outcome::Initialised);
    assert!(t.estimate().unwrap().mode_probability < 0.9);
}

#[test]
fn estimate_helpers_project_the_covariance() {
    let e = SourceEstimate {
        x_m: 3.0,
        y_m: 4.0,
        // σ 0.3 m along x, 0.1 m along y.
        cov_m2: [[0.09, 0.0], [0.0, 0.01]],
        mode_probability: 1.0,
        front_probability: 1.0,
        range_observable: true,
        pose: OdomPose::default(),
    };
    let o = OdomPose::default();
    assert!((e.range_m(&o) - 5.0).abs() < 1e-12);
    assert!((e.bearing_rad(&o) - 4f64.atan2(3.0)).abs() < 1e-12);
    // Line of sight (0.6, 0.8): σ² = 0.36·0.09 + 0.64·0.01.
    let want = (0.36f64 * 0.09 + 0.64 * 0.01).sqrt();
    assert!((e.range_sigma_m(&o) - want).abs() < 1e-12);
    let across = (0.64f64 * 0.09 + 0.36 * 0.01).sqrt() / 5.0;
    assert!((e.bearing_sigma_rad(&o) - across).abs() < 1e-12);
    assert!((e.range_rel_sigma(&o) - want / 5.0).abs() < 1e-12);
    // From a pose facing +y at (3, 0), the source is 4 m straight ahead.
    let p = pose(3.0, 0.0, PI / 2.0);
    assert!(e.bearing_rad(&p).abs() < 1e-12);
    assert!((e.range_sigma_m(&p) - 0.1).abs() < 1e-12);
}

#[test]
fn level_sigma_grows_as_the_coherence_falls() {
    let c = SourceTrackConfig::default();
    assert_eq!(c.level_log_sigma(1.0), Some(c.level_sigma_min));
    assert_eq!(c.level_log_sigma(5.0), Some(c.level_sigma_min));
    let mut last = c.level_sigma_min;
    for g in [0.9, 0.7, 0.5, 0.3, 0.21] {
        let s = c.level_log_sigma(g).unwrap();
        assert!(s > last, "σ({g}) = {s}");
        // Above the crude diffuse-field bias ½|ln γ| (the header's check).
        assert!(s > 0.5 * g.ln().abs(), "σ({g}) = {s}");
        last = s;
    }
    for g in [0.2, 0.1, 0.0, -1.0, f64::NAN] {
        assert_eq!(c.level_log_sigma(g), None, "{g}");
    }
}

#[test]
fn config_validation_names_the_key() {
    let d = SourceTrackConfig::default();
    assert_eq!(d.check(), Ok(()));
    let key = |c: SourceTrackConfig| match c.check() {
        Err(SourceTrackError::Invalid { key, .. }) => key,
        other => panic!("{other:?}"),
    };
    type Set = fn(&mut SourceTrackConfig);
    let cases: [(&str, Set); 18] = [
        ("range_min_m", |c| c.range_min_m = 0.0),
        ("range_max_m", |c| c.range_max_m = f64::INFINITY),
        ("bearing_sigma", |c| c.bearing_sigma = 0.0),
        ("bearing_sigma", |c| c.bearing_sigma = f64::NAN),
        ("outlier_fraction", |c| c.outlier_fraction = 0.0),
        ("outlier_fraction", |c| c.outlier_fraction = 1.0),
        ("level_sigma_min", |c| c.level_sigma_min = -0.1),
        ("level_coherence_off", |c| c.level_coherence_off = 1.0),
        ("level_memory_hops", |c| c.level_memory_hops = 0.5),
        ("roughen_bandwidth", |c| c.roughen_bandwidth = 1.0),
        ("roughen_floor_m", |c| c.roughen_floor_m = 0.0),
        ("drift_per_m", |c| c.drift_per_m = -0.01),
        ("drift_per_m", |c| c.drift_per_m = f64::NAN),
        ("resample_ess_fraction", |c| c.resample_ess_fraction = 0.0),
        ("lost_outlier_fraction", |c| c.lost_outlier_fraction = 1.5),
        ("lost_memory_hops", |c| c.lost_memory_hops = 0.0),
        ("observable_rel_sigma", |c| c.observable_rel_sigma = 0.0),
        ("observable_rel_sigma", |c| {
            c.observable_rel_sigma = f64::NAN
        }),
    ];
    for (want, set) in cases {
        let mut c = d;
        set(&mut c);
        assert_eq!(key(c), want);
        assert!(SourceTrack::new(&c, 0).is_err());
        let msg = c.check().unwrap_err().to_string();
        assert!(msg.contains(want), "{msg}");
    }
    for n in [0, MAX_PARTICLES + 1] {
        let c = SourceTrackConfig { particles: n, ..d };
        assert!(matches!(
            c.check(),
            Err(SourceTrackError::Count { key: "particles", value, .. }) if value == n
        ));
        assert!(c.check().unwrap_err().to_string().contains("particles"));
    }
    for n in [0, MAX_INIT_HOPS + 1] {
        let c = SourceTrackConfig { init_hops: n, ..d };
        assert!(matches!(
            c.check(),
            Err(SourceTrackError::Count { key: "init_hops", value, .. }) if value == n
        ));
    }
    let c = SourceTrackConfig {
        range_min_m: 2.0,
        range_max_m: 2.0,
        ..d
    };
    assert!(matches!(
        c.check(),
        Err(SourceTrackError::RangeOrder { .. })
    ));
    assert!(c.check().unwrap_err().to_string().contains("range_min_m"));
    // A single particle is valid and runs.
    let mut one = SourceTrack::new(&SourceTrackConfig { particles: 1, ..d }, 0).unwrap();
    let room = Room::at(3.0, 1.0, Level::Absent);
    let mut noise = Noise::new(0);
    drive(
        &mut one,
        &mut noise,
        &room,
        straight(pose(0.0, 0.0, 0.0), 50),
    );
    assert_finite(&one);
}

#[test]
fn config_serde_fills_defaults_and_rejects_unknown_keys() {
    let c: SourceTrackConfig = toml::from_str("particles = 256\nrange_max_m = 5.0").unwrap();
    assert_eq!(
        c,
        SourceTrackConfig {
            particles: 256,
            range_max_m: 5.0,
            ..SourceTrackConfig::default()
        }
    );
    let back: SourceTrackConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
    let err = toml::from_str::<SourceTrackConfig>("partikles = 256").unwrap_err();
    assert!(err.to_string().contains("partikles"), "{err}");
}

#[test]
fn a_new_configuration_reuses_the_storage_and_forgets_the_source() {
    let mut t = SourceTrack::with_capacity(1024, 3);
    // Resampling swaps the two buffers, so either may hold the particles.
    let buffers = [t.particles.as_ptr(), t.scratch.as_ptr()];
    let pose = OdomPose::default();
    for _ in 0..10 {
        t.update(&Observation {
            pose,
            bearing_rad: 0.3,
            coherence: 0.9,
            level_range_m: Some(2.0),
        });
    }
    assert!(t.estimate().is_some());
    let bigger = SourceTrackConfig {
        particles: 1000,
        ..SourceTrackConfig::default()
    };
    assert_eq!(t.reconfigure(&bigger), Ok(()));
    assert_eq!(t.particles.len(), 1000);
    // The same buffers: no allocation.
    assert!(buffers.contains(&t.particles.as_ptr()) && buffers.contains(&t.scratch.as_ptr()));
    assert_eq!((t.particles.capacity(), t.scratch.capacity()), (1024, 1024));
    assert!(t.estimate().is_none(), "the source is forgotten");
    assert_eq!(t.stats().accepted, 10, "the counters are kept");
    // Beyond the storage: refused, and nothing changes.
    let too_many = SourceTrackConfig {
        particles: 1025,
        ..SourceTrackConfig::default()
    };
    assert!(matches!(
        t.reconfigure(&too_many),
        Err(SourceTrackError::Count {
            key: "particles",
            value: 1025,
            max: 1024
        })
    ));
    assert_eq!(t.config().particles, 1000);
    assert_eq!(t.particles.len(), 1000);
    let bad = SourceTrackConfig {
        bearing_sigma: f64::NAN,
        ..bigger
    };
    assert!(t.reconfigure(&bad).is_err());
    assert_eq!(*t.config(), bigger);
}
