//! Speed of the whole lockstep closed loop (audio synthesis + DSP + control
//! + physics) on one core, and a per-phase breakdown.
//!
//! Run: `cargo bench --bench sim_loop`. Figures, the machine and how to read
//! them: `docs/benchmarks/simulator.md`.
//!
//! `loop/*` runs a Table II case from its start to its end (success) on one
//! thread. The throughput is declared as one element per simulated
//! millisecond (one plant step), so criterion's `Kelem/s` figure reads
//! directly as "× real time" (1 Kelem/s = 1000 simulated ms per wall second
//! = 1× real time). Setting up the run (allocation, FFT plans) is outside
//! the timing.
//!
//! `phase/*` times one call of each part the loop makes; multiplied by the
//! calls per simulated second (printed by the bench before it starts, from
//! the default configuration) they add up to the loop's cost.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use phonotaxis::clock::Time;
use phonotaxis::config::Config;
use phonotaxis::daemon::logic::sensors::Stamped;
use phonotaxis::pilot::PilotConfig;
use phonotaxis::protocol::can::WireIrReading;
use phonotaxis::sim::lockstep::{Lockstep, LoopParams, calibrated};
use phonotaxis::sim::onboard::{Measurements, Onboard};
use phonotaxis::sim::paths::max_path_m;
use phonotaxis::sim::scenario::AcousticsSpec;
use phonotaxis::sim::table2::table2_cases;
use phonotaxis::sim::{
    MicParams, MicSynth, Plant, PlantParams, Scenario, SoundPaths, TapList, Vec2,
};
use std::hint::black_box;

/// The configuration with the paper's pilot or the improved one.
fn config(improved: bool) -> Config {
    Config {
        pilot: PilotConfig::improved_if(improved),
        ..Config::default()
    }
}

fn case(name: &str) -> Scenario {
    table2_cases()
        .into_iter()
        .find(|c| c.scenario.name == name)
        .map(|c| c.scenario)
        .expect("a Table II case of that name")
}

/// Plant steps (1 ms each) of a full run, and its outcome.
fn run_length(cfg: &Config, s: &Scenario) -> (u64, String) {
    let mut l = Lockstep::new(cfg, s, &LoopParams::default()).expect("valid case");
    let sum = l.run();
    (
        (sum.world.time_s * 1e3).round() as u64,
        sum.world.outcome.as_str().to_owned(),
    )
}

fn whole_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("loop");
    g.sample_size(10);
    let runs = [
        ("table2-none-p1-s0", false, "paper"),
        ("table2-none-p1-s0", true, "improved"),
        ("table2-high-p1-s0", true, "improved"),
        ("table2-low-p1-s0", true, "improved"),
    ];
    for (name, improved, pilot) in runs {
        let cfg = config(improved);
        let s = case(name);
        let (steps, outcome) = run_length(&cfg, &s);
        eprintln!(
            "{name} ({pilot} pilot): {outcome} after {:.3} s simulated",
            steps as f64 / 1e3
        );
        g.throughput(Throughput::Elements(steps));
        g.bench_function(format!("{name}_{pilot}"), |b| {
            b.iter_batched(
                || Lockstep::new(&cfg, &s, &LoopParams::default()).expect("valid case"),
                |mut l| black_box(l.run()),
                BatchSize::PerIteration,
            );
        });
    }
    // The same room reverberant, RT60 0.6 s, its height set for
    // 60 m³ (image sources to order 1 and the diffuse tail).
    let cfg = config(true);
    let s = reverberant(case("table2-high-p1-s0"));
    let (steps, outcome) = run_length(&cfg, &s);
    eprintln!(
        "{} reverberant (improved pilot): {outcome} after {:.3} s simulated",
        s.name,
        steps as f64 / 1e3
    );
    g.throughput(Throughput::Elements(steps));
    g.bench_function("table2-high-p1-s0_rt60_0.6_60m3_improved", |b| {
        b.iter_batched(
            || Lockstep::new(&cfg, &s, &LoopParams::default()).expect("valid case"),
            |mut l| black_box(l.run()),
            BatchSize::PerIteration,
        );
    });
    g.finish();
}

/// `s` in a 60 m³ room with RT60 0.6 s.
fn reverberant(mut s: Scenario) -> Scenario {
    let area = s.world().expect("valid").room().area();
    s.acoustics.rt60_s = Some(0.6);
    s.acoustics.room_height_m = 60.0 / area;
    // The walls reflect with √(1 − α): Table II's coefficient is refused.
    s.acoustics.wall_reflection_coefficient = AcousticsSpec::default().wall_reflection_coefficient;
    s
}

fn phases(c: &mut Criterion) {
    let cfg = config(true);
    let s = case("table2-high-p1-s0");
    let world = s.world().expect("valid");
    let fs = cfg.audio.rate_hz;
    let period = cfg.audio.period_frames as usize;
    let block = (f64::from(fs) * 1e-3).ceil() as usize; // frames per 1 ms plant step
    eprintln!(
        "calls per simulated second: plant step, sound paths, mic render ({block} frames) 1000; \
         localizer period ({period} frames) {:.2}; control tick {}; infrared read {}",
        f64::from(fs) / period as f64,
        cfg.control.rate_hz,
        LoopParams::default().ir_rate_hz
    );
    let mut g = c.benchmark_group("phase");
    // Sound paths of both microphones (direct, diffracted, reflected).
    let paths = SoundPaths::new(&world, s.path_params()).expect("valid");
    let pose = s.start_pose();
    let half = cfg.localizer.mic_spacing_m / 2.0;
    let mics = [
        pose.to_world(Vec2::new(0.0, half)),
        pose.to_world(Vec2::new(0.0, -half)),
    ];
    let mut taps = [TapList::new(), TapList::new()];
    let at = mics.map(|m| [m.x, m.y]);
    g.bench_function("sound_paths_pair", |b| {
        b.iter(|| paths.compute_pair(black_box(mics), &mut taps));
    });
    // Synthesis of one plant step's frames.
    let mp = MicParams {
        sample_rate_hz: fs,
        self_noise: s.acoustics.mic_self_noise,
        self_noise_db_spl: s.acoustics.mic_self_noise_db,
        speed_of_sound_mps: s.acoustics.speed_of_sound_mps,
        max_path_m: max_path_m(world.room(), 1),
        ..MicParams::default()
    };
    let mut synth = MicSynth::new(mp, world.speaker().level_db, 1).expect("valid");
    let mut out = vec![0f32; 2 * period.max(block)];
    g.bench_function(format!("mic_render_{block}_frames"), |b| {
        b.iter(|| synth.render(&taps, at, block, &mut out).expect("sized"));
    });
    // The same with the reverberant room's images and diffuse tail.
    {
        let rs = reverberant(s.clone());
        let r = rs.room_acoustics().expect("valid").expect("reverberant");
        let rpaths = rs.sound_paths(&world, Some(&r)).expect("valid");
        let mut rtaps = [TapList::new(), TapList::new()];
        rpaths.compute_pair(mics, &mut rtaps);
        let rmp = MicParams {
            tail: Some(r.tail_params(
                fs,
                cfg.localizer.mic_spacing_m,
                rs.acoustics.speed_of_sound_mps,
                1,
            )),
            ..mp
        };
        let mut rsynth = MicSynth::new(rmp, world.speaker().level_db, 1).expect("valid");
        g.bench_function(format!("mic_render_{block}_frames_rt60_0.6"), |b| {
            b.iter(|| rsynth.render(&rtaps, at, block, &mut out).expect("sized"));
        });
        // The worst case of a moving robot: the pair 2 cm apart in turn,
        // so every wave's delays change, and crossfade, in every block.
        let moved = at.map(|[x, y]| [x + 0.02, y + 0.02]);
        let mut flip = false;
        g.bench_function(format!("mic_render_{block}_frames_rt60_0.6_moving"), |b| {
            b.iter(|| {
                flip = !flip;
                let here = if flip { moved } else { at };
                rsynth.render(&rtaps, here, block, &mut out).expect("sized")
            });
        });
    }
    // The localizer on one capture period of that audio.
    synth.render(&taps, at, period, &mut out).expect("sized");
    let pcm: Vec<i16> = out[..2 * period]
        .iter()
        .map(|&x| phonotaxis::wav::pcm::to_s16(x))
        .collect();
    let loc = calibrated(
        &cfg.localizer,
        &mp,
        world.speaker().level_db,
        &LoopParams::default(),
    );
    let counts = s
        .encoder_params(PlantParams::default().motor.gear_ratio)
        .counts_per_wheel_rev();
    let mut onboard = Onboard::new(&cfg, &loc, fs, counts).expect("valid");
    let mut t_ns = 0u64;
    let period_ns = period as u64 * 1_000_000_000 / u64::from(fs);
    g.bench_function(format!("localizer_period_{period}_frames"), |b| {
        b.iter(|| {
            onboard.hear_i16(black_box(&pcm), Time::from_nanos(t_ns));
            t_ns += period_ns;
        });
    });
    // One control tick of the improved pilot with the sound heard above.
    let mut m = Measurements {
        encoder_counts: [Some(0), Some(0)],
        ..Measurements::default()
    };
    for r in m.ir.iter_mut() {
        *r = Some(Stamped {
            value: WireIrReading::NoTarget,
            t: Time::from_nanos(t_ns),
        });
    }
    // The daemon's control tick (state machine, pilot, governor, frames).
    g.bench_function("control_tick_improved", |b| {
        b.iter(|| {
            black_box(onboard.tick(Time::from_nanos(t_ns), black_box(&m)));
        });
    });
    // The body and motors, one 1 ms step.
    let mut plant = Plant::new(PlantParams::default(), pose).expect("valid");
    g.bench_function("plant_step", |b| {
        b.iter(|| plant.step(black_box([5.0, 5.2])));
    });
    g.bench_function("world_clearance", |b| {
        b.iter(|| world.clearance(black_box(pose.position()), cfg.robot.body_radius_m));
    });
    g.finish();
}

criterion_group!(benches, whole_loop, phases);
criterion_main!(benches);
