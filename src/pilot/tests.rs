use super::*;
use crate::config::Config;

/// `pilot` without the safety governor (the improvements alone).
fn config(pilot: PilotConfig) -> Config {
    Config {
        pilot,
        ..Config::paper()
    }
}

fn armed(pilot: PilotConfig) -> Pilot {
    let mut p = Pilot::new(&config(pilot)).unwrap();
    p.arm();
    p
}

/// A deterministic pseudo-random sequence in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn with_every_switch_off_the_pilot_is_the_bare_controller_bit_for_bit() {
    let cfg = Config::paper();
    let mut pilot = Pilot::new(&cfg).unwrap();
    let mut bare = Controller::new(&cfg.robot, &cfg.controller).unwrap();
    let mut rng = Lcg(7);
    for k in 0..5000 {
        // Commands now and then, like an operator.
        match k % 1000 {
            0 => {
                pilot.arm();
                bare.arm();
            }
            700 => {
                pilot.command_stop();
                bare.command_stop();
            }
            950 => {
                pilot.estop();
                bare.estop();
            }
            _ => {}
        }
        let mut inputs = PilotInputs {
            sound: if rng.next() < 0.8 {
                SoundInput {
                    bearing_rad: 3.0 * (rng.next() - 0.5),
                    distance_m: (rng.next() < 0.7).then(|| 0.3 + 3.0 * rng.next()),
                    valid: rng.next() < 0.9,
                    age_s: 0.6 * rng.next(),
                }
            } else {
                SoundInput::none()
            },
            wheel_angles_rad: Some([rng.next(), rng.next()]),
            ..PilotInputs::default()
        };
        for r in inputs.ir.iter_mut().take(4) {
            let u = rng.next();
            *r = if u < 0.1 {
                IrMeasurement::missing()
            } else if u < 0.5 {
                IrMeasurement::clear()
            } else {
                IrMeasurement::at(u)
            };
        }
        // A malformed step once in a while.
        let dt = if k % 777 == 776 { f64::NAN } else { 0.005 };
        let a = pilot.step(&inputs, dt);
        let b = bare.step(
            &Inputs {
                sound: inputs.sound,
                ir: inputs.ir,
            },
            dt,
        );
        assert_eq!(a, b, "step {k}");
        assert_eq!(pilot.mode(), bare.mode());
    }
}

/// An ideal differential-drive robot following the pilot's setpoints, with
/// a point source: the pilot hears `asin(sin θ)` (two microphones) and the
/// true distance, and reads its wheel angles.
#[derive(Clone, Copy)]
struct Kinematic {
    x: f64,
    y: f64,
    heading: f64,
    wheels: [f64; 2],
    source: (f64, f64),
}

impl Kinematic {
    fn true_bearing(&self) -> f64 {
        let b = (self.source.1 - self.y).atan2(self.source.0 - self.x) - self.heading;
        crate::controller::fade::wrap_angle(b)
    }

    fn distance(&self) -> f64 {
        (self.source.0 - self.x).hypot(self.source.1 - self.y)
    }

    fn inputs(&self, heard: bool) -> PilotInputs {
        PilotInputs {
            sound: if heard {
                SoundInput::fresh(self.true_bearing().sin().asin(), Some(self.distance()))
            } else {
                SoundInput::none()
            },
            wheel_angles_rad: Some(self.wheels),
            ..PilotInputs::default()
        }
    }

    fn advance(&mut self, o: &Output, dt: f64) {
        let (r, l) = (0.03, 0.25);
        self.wheels[0] += o.wheel_left_radps * dt;
        self.wheels[1] += o.wheel_right_radps * dt;
        let v = r * (o.wheel_left_radps + o.wheel_right_radps) / 2.0;
        let w = r * (o.wheel_right_radps - o.wheel_left_radps) / (2.0 * l);
        self.heading += w * dt;
        self.x += v * self.heading.cos() * dt;
        self.y += v * self.heading.sin() * dt;
    }
}

/// Runs `secs`; returns the robot and the largest distance from the source.
fn drive(pilot: &mut Pilot, k: &mut Kinematic, secs: f64) -> f64 {
    let dt = 0.005;
    let mut farthest: f64 = 0.0;
    for _ in 0..(secs / dt) as usize {
        let o = pilot.step(&k.inputs(true), dt);
        k.advance(&o, dt);
        farthest = farthest.max(k.distance());
    }
    farthest
}

fn behind(bearing_deg: f64) -> Kinematic {
    // Source 2 m away at `bearing_deg` from the robot's heading (+x).
    let b = bearing_deg.to_radians();
    Kinematic {
        x: 0.0,
        y: 0.0,
        heading: 0.0,
        wheels: [0.0; 2],
        source: (2.0 * b.cos(), 2.0 * b.sin()),
    }
}

#[test]
fn front_back_turns_towards_a_source_straight_behind_where_the_paper_drives_away() {
    // 176°: nearly straight behind, so the mirrored bearing is 4° ahead.
    let only_fb = PilotConfig {
        front_back: FrontBackConfig {
            enabled: true,
            ..FrontBackConfig::default()
        },
        ..PilotConfig::paper()
    };
    let mut paper = armed(PilotConfig::paper());
    let mut k = behind(176.0);
    let far = drive(&mut paper, &mut k, 4.0);
    assert!(far > 2.5, "the paper's controller drives away: {far}");

    let mut improved = armed(only_fb);
    let mut k = behind(176.0);
    let far = drive(&mut improved, &mut k, 8.0);
    assert!(far < 2.3, "no long drive away: {far}");
    assert!(
        k.true_bearing().abs() < 15f64.to_radians(),
        "faces the source: {}",
        k.true_bearing().to_degrees()
    );
    assert!(k.distance() < 1.5, "and approaches it: {}", k.distance());
    assert_eq!(improved.status().belief, Belief::Front);
}

#[test]
fn front_back_grid_of_start_bearings_all_end_facing_the_source() {
    let mut cfg = PilotConfig::paper();
    cfg.front_back.enabled = true;
    for deg in [-170.0, -135.0, -100.0, -45.0, 0.0, 30.0, 95.0, 140.0, 179.0] {
        let mut p = armed(cfg.clone());
        let mut k = behind(deg);
        drive(&mut p, &mut k, 12.0);
        assert!(
            k.true_bearing().abs() < 15f64.to_radians() && k.distance() < 1.0,
            "{deg}: bearing {} distance {}",
            k.true_bearing().to_degrees(),
            k.distance()
        );
    }
}

#[test]
fn search_turns_on_the_spot_when_the_sound_is_lost_where_the_paper_sits_still() {
    let mut cfg = PilotConfig::paper();
    cfg.search.enabled = true;
    for (pilot_cfg, should_turn) in [(PilotConfig::paper(), false), (cfg, true)] {
        let mut p = armed(pilot_cfg);
        let mut k = behind(0.0);
        let dt = 0.005;
        let mut turned = 0.0;
        let start = (k.x, k.y);
        for _ in 0..(5.0 / dt) as usize {
            let o = p.step(&k.inputs(false), dt);
            k.advance(&o, dt);
            turned += o.yaw_rate_radps.abs() * dt;
        }
        let moved = (k.x - start.0).hypot(k.y - start.1);
        if should_turn {
            assert!(turned > 2.0, "{turned}");
            assert!(moved < 0.05, "on the spot: {moved}");
            assert_eq!(p.status().search, Phase::Turning);
        } else {
            assert!(turned < 1e-9 && moved < 1e-9);
        }
    }
}

#[test]
fn memory_replays_an_obstacle_that_left_the_beams_and_steers_away() {
    let mut cfg = PilotConfig::paper();
    cfg.memory.enabled = true;
    let mut with = armed(cfg);
    let mut without = armed(PilotConfig::paper());
    let n_real = RobotConfig::default().ir_sensors.len();
    assert_eq!(with.params().controller.ir_count, n_real + 6);
    // The right front sensor (index 2, 30° right) sees a post 0.25 m away
    // for one step; then nothing is seen while the robot turns right on the
    // spot by 30°, putting the post dead ahead, between the beams.
    let mut inputs = PilotInputs {
        wheel_angles_rad: Some([0.0, 0.0]),
        ..PilotInputs::default()
    };
    inputs.ir[2] = IrMeasurement::at(0.25);
    with.step(&inputs, 0.005);
    without.step(&inputs, 0.005);
    inputs.ir[2] = IrMeasurement::clear();
    // 30° right: Δθ_l − Δθ_r = 2 L Δφ / R.
    let dphi = 30f64.to_radians();
    let d = 0.25 * dphi / 0.03;
    inputs.wheel_angles_rad = Some([d, -d]);
    let a = with.step(&inputs, 0.005);
    let b = without.step(&inputs, 0.005);
    let seen = with
        .status()
        .nearest_virtual_m
        .expect("a virtual sensor sees it");
    assert!((seen - 0.25).abs() < 0.03, "{seen}");
    assert!(a.drive.force_n < b.drive.force_n, "brakes for it");
    assert_eq!(b.drive, crate::controller::ModelDrive::default());
}

#[test]
fn malformed_inputs_fault_like_the_controller_and_leave_the_pilot_state() {
    let mut p = armed(PilotConfig::improved());
    let mut inputs = PilotInputs {
        sound: SoundInput::fresh(0.3, Some(2.0)),
        wheel_angles_rad: Some([0.0, 0.0]),
        ..PilotInputs::default()
    };
    p.step(&inputs, 0.005);
    let before = p.status();
    inputs.sound.bearing_rad = f64::NAN;
    let o = p.step(&inputs, 0.005);
    assert_eq!(o.fault, Some(controller::Fault::SoundMalformed));
    assert_eq!((o.wheel_left_radps, o.wheel_right_radps), (0.0, 0.0));
    assert_eq!(p.status().odom, before.odom);
    inputs.sound.bearing_rad = 0.3;
    inputs.ir[1] = IrMeasurement::at(f64::INFINITY);
    assert!(matches!(
        p.step(&inputs, 0.005).fault,
        Some(controller::Fault::IrMalformed { index: 1 })
    ));
    inputs.ir[1] = IrMeasurement::clear();
    assert_eq!(p.step(&inputs, -1.0).fault, Some(controller::Fault::BadDt));
    // Garbage in the virtual sensors' slots is ignored, not read.
    let mut q = armed(PilotConfig::improved());
    inputs.ir[6] = IrMeasurement::at(f64::NAN);
    assert_eq!(q.step(&inputs, 0.005).fault, None);
}

#[test]
fn too_many_virtual_sensors_are_refused() {
    let mut c = PilotConfig::improved();
    let s = c.memory.virtual_sensors[0].clone();
    c.memory.virtual_sensors = vec![s; 13];
    match Pilot::new(&config(c)) {
        Err(PilotError::Config(e)) => assert_eq!(e[0].key, "pilot.memory.virtual_sensors"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn set_params_switches_improvements_at_a_step_boundary() {
    let mut p = armed(PilotConfig::improved());
    let inputs = PilotInputs {
        wheel_angles_rad: Some([0.0, 0.0]),
        ..PilotInputs::default()
    };
    p.step(&inputs, 0.005);
    let paper = PilotParams::from_config(&Config::paper()).unwrap();
    p.set_params(paper);
    assert_eq!(p.params().controller.ir_count, 4);
    assert_eq!(p.mode(), ControllerMode::Running);
    assert_eq!(p.step(&inputs, 0.005).fault, None);
    assert!(p.memory().is_empty());
}

/// A robot on a line driving at a wall `wall_m` ahead of its start, its
/// front sensors' beams hitting the wall; returns the smallest gap between
/// the body's edge and the wall.
fn drive_at_wall(cfg: &Config, wall_m: f64) -> (f64, u64) {
    let mut p = Pilot::new(cfg).unwrap();
    p.arm();
    let poses: Vec<_> = (0..4).map(|i| cfg.robot.sensor_pose(i).unwrap()).collect();
    let (r, dt) = (cfg.robot.wheel_radius_m, 0.005);
    let (mut x, mut angle) = (0.0f64, 0.0f64);
    let mut gap = f64::INFINITY;
    let mut wheels = 0.0;
    for _ in 0..4000 {
        let mut inputs = PilotInputs {
            sound: SoundInput::fresh(0.0, Some(wall_m + 2.0 - x)),
            wheel_angles_rad: Some([angle, angle]),
            ..PilotInputs::default()
        };
        for (i, s) in poses.iter().enumerate() {
            let along = (wall_m - x - s.x_m) / s.beam_rad.cos();
            inputs.ir[i] = if along <= cfg.robot.ir_max_range_m {
                IrMeasurement::at(along.max(0.0))
            } else {
                IrMeasurement::clear()
            };
        }
        let o = p.step(&inputs, dt);
        // Ideal drives that brake no harder than the governor assumes.
        let target = (o.wheel_left_radps + o.wheel_right_radps) / 2.0;
        let max_step = cfg.safety.decel_mps2 / r * dt;
        wheels = if target < wheels {
            (wheels - max_step).max(target)
        } else {
            target
        };
        angle += wheels * dt;
        x += wheels * r * dt;
        gap = gap.min(wall_m - x - cfg.robot.body_radius_m);
    }
    (gap, p.status().safety.interventions)
}

#[test]
fn the_governor_stops_the_paper_controller_before_a_wall() {
    // Without the governor the paper's controller drives into the wall (its
    // obstacle terms are too weak to stop it in time: docs/controller.md).
    let paper = Config::paper();
    let (gap, n) = drive_at_wall(&paper, 1.5);
    assert!(gap < 0.0, "the paper's controller stopped by itself: {gap}");
    assert_eq!(n, 0);
    // With it, the body keeps the margin.
    let governed = Config {
        safety: crate::safety::SafetyConfig::default(),
        ..Config::paper()
    };
    let (gap, n) = drive_at_wall(&governed, 1.5);
    // The margin is kept to the points the beams hit; the wall's nearest
    // point lies in the blind strip between them, so the clearance to the
    // wall itself is somewhat smaller (docs/controller.md).
    assert!(gap > 0.01, "gap {gap}");
    assert!(
        gap <= governed.safety.margin_m + 0.02,
        "stopped early: {gap}"
    );
    assert!(n > 0, "the governor intervened");
}

#[test]
fn the_governed_setpoint_is_written_back_into_the_model() {
    let cfg = Config {
        safety: crate::safety::SafetyConfig::default(),
        ..Config::paper()
    };
    let mut p = Pilot::new(&cfg).unwrap();
    p.arm();
    let mut inputs = PilotInputs {
        sound: SoundInput::fresh(0.0, Some(3.0)),
        wheel_angles_rad: Some([0.0, 0.0]),
        ..PilotInputs::default()
    };
    let mut o = p.step(&inputs, 0.005);
    for _ in 0..600 {
        o = p.step(&inputs, 0.005);
    }
    assert!(o.v_mps > 0.2, "cruising: {}", o.v_mps);
    // Something appears close in front of a front sensor.
    inputs.ir[1] = IrMeasurement::at(0.1);
    let g = p.step(&inputs, 0.005);
    assert!(p.status().safety.limited);
    assert!(g.v_mps < 0.05, "cut: {}", g.v_mps);
    let s = p.controller().state();
    assert_eq!((s.v_mps, s.yaw_rate_radps), (g.v_mps, g.yaw_rate_radps));
}

/// Drives [`Kinematic`] with one hop heard at the start and held after it
/// (as the daemon's sound hold hands it on while the localizer gates the
/// hops after it); returns, per step, the age of the hop, the bearing the
/// controller was given, its age, and the true bearing.
fn held_hop(carry: bool, secs: f64) -> Vec<(f64, f64, f64, f64)> {
    let mut cfg = PilotConfig::paper();
    cfg.carry.enabled = carry;
    let mut pilot = armed(cfg);
    let mut k = behind(60.0);
    let heard = k.inputs(true).sound;
    let dt = 0.005;
    let mut out = Vec::new();
    for step in 0..(secs / dt) as usize {
        let age_s = step as f64 * dt;
        let inputs = PilotInputs {
            sound: SoundInput { age_s, ..heard },
            ..k.inputs(false)
        };
        let o = pilot.step(&inputs, dt);
        let used = pilot.status().sound_used;
        out.push((age_s, used.bearing_rad, used.age_s, k.true_bearing()));
        k.advance(&o, dt);
    }
    out
}

#[test]
fn a_held_sound_is_carried_by_odometry_while_the_robot_turns() {
    let max_age_s = CarryConfig::default().max_age_s;
    let fresh_s = Config::paper().controller.sound_max_age_s;
    let carried = held_hop(true, 1.5);
    let mut turned = 0.0_f64;
    for &(age, used, used_age, truth) in &carried {
        if age <= max_age_s {
            assert!((used - truth).abs() < 2e-3, "age {age}: {used} vs {truth}");
            assert_eq!(used_age, age.min(fresh_s), "age {age}");
            turned = turned.max((truth - carried[0].3).abs());
        } else {
            // Too old: handed on as heard, and stale.
            assert!(
                (used - 60f64.to_radians()).abs() < 1e-9,
                "age {age}: {used}"
            );
            assert_eq!(used_age, age, "age {age}");
        }
    }
    assert!(turned > 0.3, "the robot turned only {turned} rad");
    // Without the carry the held bearing stays where it was heard.
    let held = held_hop(false, 0.5);
    let (_, used, _, truth) = held[held.len() - 1];
    assert!((used - truth).abs() > 0.1, "{used} vs {truth}");
}

#[test]
fn carry_shorter_than_the_controllers_freshness_is_refused() {
    let mut cfg = config(PilotConfig::default());
    cfg.pilot.carry.max_age_s = 0.4;
    cfg.controller.sound_max_age_s = 0.5;
    let err = Pilot::new(&cfg).unwrap_err().to_string();
    assert!(err.contains("pilot.carry.max_age_s"), "{err}");
    cfg.pilot.carry.max_age_s = 2.5;
    let err = Pilot::new(&cfg).unwrap_err().to_string();
    assert!(err.contains("pilot.carry.max_age_s"), "{err}");
    cfg.pilot.carry.enabled = false;
    cfg.pilot.carry.max_age_s = 0.4;
    assert!(Pilot::new(&cfg).is_ok());
}

/// Drives `k` for `secs` hearing the true bearing (folded to the front,
/// as two microphones hear it) with a level range `level_scale` times the
/// truth, a new hop every 4 steps at coherence 0.3; returns every step's
/// wheel setpoints.
fn drive_heard(pilot: &mut Pilot, k: &mut Kinematic, secs: f64, level_scale: f64) -> Vec<[f64; 2]> {
    let dt = 0.005;
    let mut wheels = Vec::new();
    for step in 0..(secs / dt) as usize {
        let mut i = k.inputs(true);
        i.sound.distance_m = Some(level_scale * k.distance());
        i.new_hop_coherence = (step % 4 == 0).then_some(0.3);
        let o = pilot.step(&i, dt);
        k.advance(&o, dt);
        wheels.push([o.wheel_left_radps, o.wheel_right_radps]);
    }
    wheels
}

#[test]
fn the_source_estimator_observes_without_steering_and_finds_the_range_a_biased_level_misses() {
    let mut off = PilotConfig::default();
    off.source_track.enabled = false;
    let (mut with, mut without) = (armed(PilotConfig::default()), armed(off));
    let start = Kinematic {
        source: (1.0, 2.5),
        ..behind(0.0)
    };
    let (mut k1, mut k2) = (start, start);
    // The level reads half the distance (a reverberant room's bias).
    let a = drive_heard(&mut with, &mut k1, 12.0, 0.5);
    let b = drive_heard(&mut without, &mut k2, 12.0, 0.5);
    assert!(a == b, "the estimator changed the motion");
    assert!(without.status().source.is_none());
    let v = with.status().source.expect("an estimate");
    let (r, psi) = (k1.distance(), k1.true_bearing());
    assert!(
        (v.range_m - r).abs() < 0.15 * r,
        "range {} ± {} against {r} (level {})",
        v.range_m,
        v.range_sigma_m,
        0.5 * r
    );
    assert!(
        (v.bearing_rad - psi).abs() < 5f64.to_radians(),
        "{v:?}, ψ {psi}"
    );
    assert!(v.hops as usize >= 12 * 200 / 4 - 1, "{v:?}");
}

#[test]
fn a_bad_source_estimator_key_is_refused_by_name() {
    let mut cfg = config(PilotConfig::default());
    cfg.pilot.source_track.particles = 0;
    let err = Pilot::new(&cfg).unwrap_err().to_string();
    assert!(
        err.contains("pilot.source_track.particles: must be in 1..=4096, got 0"),
        "{err}"
    );
    cfg.pilot.source_track.particles = 384;
    cfg.pilot.source_track.range_min_m = f64::NAN;
    let err = Pilot::new(&cfg).unwrap_err().to_string();
    assert!(err.contains("pilot.source_track.range_min_m"), "{err}");
    // Checked when off, too: switching it on live must not meet a bad value.
    cfg.pilot.source_track.enabled = false;
    assert!(Pilot::new(&cfg).is_err());
    cfg.pilot.source_track.range_min_m = 0.2;
    assert!(Pilot::new(&cfg).is_ok());
}
