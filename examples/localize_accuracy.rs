//! The localization accuracy benchmark (docs/benchmarks/localize.md).
//!
//! Generates two-microphone recordings (d_m = 0.30 m, 48 kHz, 16-bit WAV) of
//! a white-noise or bursty source 1–2 m away and above the microphones in
//! random shoebox rooms with the image-source simulator of
//! `phonotaxis::acoustics`, runs `phonotaxis::cli::localize::process` — the
//! code path of `phonotaxis localize` — on each file, and prints, per
//! condition (RT60 × SNR × source), the share of files whose median valid
//! bearing is within 5° of the true lateral angle `asin(Δ / d_m)`, then the
//! totals and, with both sources pooled, each RT60 × SNR condition (the
//! issue's "worst condition" is the last of these: RT60 0.6 s, 0 dB).
//! A file without any valid hop counts as a miss.
//!
//! Run: `cargo run --release --example localize_accuracy -- [OPTIONS]`
//!   --files N         files per condition (default 25)
//!   --seed S          master seed (default 1)
//!   --duration S      seconds per file (default 2.0)
//!   --method M        gcc-phat | ncc | both (default both)
//!   --set KEY=VALUE   override a [localizer] key (TOML value), repeatable
//!   --rt60 LIST       comma-separated nominal RT60s (default 0,0.2,0.4,0.6)
//!   --snr LIST        comma-separated SNRs in dB (default 30,10,0)
//!   --near-wall M     only sources at most M metres from a side wall (the
//!                     reverberant near-wall grid of
//!                     docs/benchmarks/localize.md: `--rt60 0.6,0.7,0.8
//!                     --snr 30 --near-wall 0.6`); default: no constraint
//!   --dir DIR         where the WAV files go (default target/localize_accuracy)
//!   --keep            keep the WAV files (and reuse them on the next run)
//!
//! Dataset (per file, from its own seed): room Lx ∈ [4, 8], Ly ∈ [3, 6],
//! Lz ∈ [2.5, 3.5] m, walls from the nominal RT60 by Sabine's formula (as
//! pyroomacoustics' `inverse_sabine`; the measured T20 of such rooms is
//! longer, and is printed); robot at a random position (0.5 m from the
//! walls) and heading, microphones 0.2–0.5 m above the floor; source at a
//! 3-D distance of 1–2 m, 0.2–0.8 m above the microphones, at a random
//! azimuth within ±90° of the robot's heading, 0.3 m from the walls;
//! source white Gaussian noise, or 200 ms bursts with 200 ms silences (5 ms
//! ramps, random phase); independent white noise on each microphone at the
//! SNR (signal power averaged over both microphones and over the bursts).
//! The peak of each file is scaled to −6 dBFS before 16-bit quantization.

use phonotaxis::acoustics::geometry::{MicPair, Point3, distance};
use phonotaxis::acoustics::room::{AbsorptionModel, RirParams, ShoeboxRoom, estimate_rt60_s};
use phonotaxis::acoustics::signal::{Bursts, add_noise_at_snr, burst_noise, white_noise};
use phonotaxis::config::Config;
use phonotaxis::localize::{LocalizerConfig, Method};
use phonotaxis::wav::{Encoding, WavSpec};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

const FS: u32 = 48_000;
const SPACING_M: f64 = 0.30;
const SPEED: f64 = 343.0;

#[derive(Clone, Copy, Debug)]
enum Source {
    White,
    Bursts,
}

struct Options {
    files: usize,
    seed: u64,
    duration_s: f64,
    methods: Vec<Method>,
    sets: Vec<String>,
    rt60: Vec<f64>,
    snr: Vec<f64>,
    dir: PathBuf,
    keep: bool,
    verbose: bool,
    near_wall_m: Option<f64>,
}

fn parse_list(s: &str) -> Vec<f64> {
    s.split(',').filter_map(|x| x.trim().parse().ok()).collect()
}

fn options() -> Options {
    let mut o = Options {
        files: 25,
        seed: 1,
        duration_s: 2.0,
        methods: vec![Method::GccPhat, Method::Ncc],
        sets: Vec::new(),
        rt60: vec![0.0, 0.2, 0.4, 0.6],
        snr: vec![30.0, 10.0, 0.0],
        dir: PathBuf::from("target/localize_accuracy"),
        keep: false,
        verbose: false,
        near_wall_m: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--files" => o.files = val().parse().expect("--files N"),
            "--seed" => o.seed = val().parse().expect("--seed S"),
            "--duration" => o.duration_s = val().parse().expect("--duration S"),
            "--method" => {
                o.methods = match val().as_str() {
                    "both" => vec![Method::GccPhat, Method::Ncc],
                    m => vec![m.parse().expect("--method gcc-phat|ncc|both")],
                }
            }
            "--set" => o.sets.push(val()),
            "--rt60" => o.rt60 = parse_list(&val()),
            "--snr" => o.snr = parse_list(&val()),
            "--dir" => o.dir = PathBuf::from(val()),
            "--keep" => o.keep = true,
            "--near-wall" => o.near_wall_m = Some(val().parse().expect("--near-wall M")),
            "--verbose" => o.verbose = true,
            other => {
                panic!("unknown option {other}; see the header of examples/localize_accuracy.rs")
            }
        }
    }
    o
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

struct Scene {
    room: ShoeboxRoom,
    mics: MicPair,
    source: Point3,
}

/// A random scene; rejection-samples the source until it fits the room.
fn scene(rng: &mut ChaCha8Rng, rt60: f64, near_wall_m: Option<f64>) -> Scene {
    loop {
        let dims = [
            uniform(rng, 4.0, 8.0),
            uniform(rng, 3.0, 6.0),
            uniform(rng, 2.5, 3.5),
        ];
        let center = [
            uniform(rng, 0.5, dims[0] - 0.5),
            uniform(rng, 0.5, dims[1] - 0.5),
            uniform(rng, 0.2, 0.5),
        ];
        let yaw = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
        let r = uniform(rng, 1.0, 2.0);
        let dz = uniform(rng, 0.2, 0.8);
        let az = yaw + uniform(rng, -90.0, 90.0).to_radians();
        let horiz = (r * r - dz * dz).sqrt();
        let source = [
            center[0] + horiz * az.cos(),
            center[1] + horiz * az.sin(),
            center[2] + dz,
        ];
        let inside = (0..3).all(|i| source[i] > 0.3 && source[i] < dims[i] - 0.3);
        if !inside {
            continue;
        }
        let wall_m = (0..2)
            .map(|i| source[i].min(dims[i] - source[i]))
            .fold(f64::INFINITY, f64::min);
        if near_wall_m.is_some_and(|m| wall_m > m) {
            continue;
        }
        let room = ShoeboxRoom::with_rt60(dims, rt60, SPEED, AbsorptionModel::Sabine)
            .expect("RT60 0–0.8 s fits these rooms");
        return Scene {
            room,
            mics: MicPair::on_robot(center, yaw, SPACING_M),
            source,
        };
    }
}

struct FileResult {
    truth_deg: f64,
    median_deg: Option<f64>,
    valid_fraction: f64,
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Makes (or reuses) one WAV file; returns its path, truth and measured RT60.
fn make_file(
    path: &Path,
    seed: u64,
    rt60: f64,
    snr: f64,
    src: Source,
    o: &Options,
) -> (f64, Option<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sc = scene(&mut rng, rt60, o.near_wall_m);
    let truth = sc.mics.lateral_angle_rad(sc.source).to_degrees();
    if o.verbose {
        println!(
            "#   scene {}: room {:?} mics L {:?} R {:?} source {:?} truth {truth:.1}",
            path.display(),
            sc.room.dims_m(),
            sc.mics.left,
            sc.mics.right,
            sc.source
        );
    }
    let n = (o.duration_s * f64::from(FS)) as usize;
    let sig_seed = rng.next_u64();
    let (dry, active) = match src {
        Source::White => (white_noise(sig_seed, n, 0.1), None),
        Source::Bursts => {
            let mut env = Bursts::new(0.2, 0.2, 0.005, f64::from(FS), uniform(&mut rng, 0.0, 0.4));
            let (x, a) = burst_noise(sig_seed, n, 0.1, &mut env);
            (x, Some(a))
        }
    };
    let direct_ms = distance(sc.source, sc.mics.center()) / SPEED;
    let rir_len = if rt60 > 0.0 { rt60 } else { direct_ms + 0.01 };
    let measured_rt60 = (rt60 > 0.0).then(|| {
        let h = sc
            .room
            .impulse_response(
                sc.source,
                sc.mics.left,
                &RirParams::new(16_000.0, rt60 * 1.6),
            )
            .expect("inside");
        estimate_rt60_s(&h, 16_000.0).unwrap_or(f64::NAN)
    });
    if o.keep && path.exists() {
        return (truth, measured_rt60.flatten_nan());
    }
    let params = RirParams {
        speed_of_sound_mps: SPEED,
        ..RirParams::new(f64::from(FS), rir_len)
    };
    let [mut l, mut r] = sc
        .room
        .render_pair(&dry, sc.source, &sc.mics, &params)
        .expect("inside");
    add_noise_at_snr(
        &mut [&mut l, &mut r],
        snr,
        active.as_deref(),
        rng.next_u64(),
    );
    let peak = l.iter().chain(&r).fold(0.0f32, |m, v| m.max(v.abs()));
    let g = if peak > 0.0 { 0.5 / peak } else { 1.0 };
    let inter: Vec<f32> = l
        .iter()
        .zip(&r)
        .flat_map(|(&a, &b)| [a * g, b * g])
        .collect();
    let spec = WavSpec {
        sample_rate_hz: FS,
        channels: 2,
        encoding: Encoding::Pcm16,
        extensible: false,
    };
    let f = std::fs::File::create(path).expect("create WAV");
    phonotaxis::wav::write(std::io::BufWriter::new(f), &spec, &inter).expect("write WAV");
    (truth, measured_rt60.flatten_nan())
}

trait FlattenNan {
    fn flatten_nan(self) -> Option<f64>;
}
impl FlattenNan for Option<f64> {
    fn flatten_nan(self) -> Option<f64> {
        self.filter(|v| v.is_finite())
    }
}

fn localize(path: &Path, cfg: &LocalizerConfig) -> (Option<f64>, f64) {
    let mut wav = phonotaxis::wav::WavReader::open(path, phonotaxis::wav::DEFAULT_BLOCK_FRAMES)
        .expect("read back");
    let mut bearings = Vec::new();
    let mut sink = std::io::sink();
    let s = phonotaxis::cli::localize::process(&mut wav, cfg, &mut sink, false, |e| {
        if e.valid {
            bearings.push(e.bearing_rad.to_degrees());
        }
    })
    .expect("localize");
    (median(&mut bearings), s.valid as f64 / s.hops.max(1) as f64)
}

fn main() {
    let o = options();
    std::fs::create_dir_all(&o.dir).expect("create output dir");
    let mut toml = String::from("[localizer]\n");
    for s in &o.sets {
        toml.push_str(s);
        toml.push('\n');
    }
    let base = Config::from_toml(&toml, "--set")
        .expect("valid --set values")
        .localizer;
    println!(
        "# {} files/condition, {:.1} s each, seed {}, overrides: {:?}, near wall: {:?}",
        o.files, o.duration_s, o.seed, o.sets, o.near_wall_m
    );
    let sources = [Source::White, Source::Bursts];
    let mut totals: Vec<(usize, usize)> = vec![(0, 0); o.methods.len()];
    let mut worst: Vec<(f64, String)> = vec![(101.0, String::new()); o.methods.len()];
    // Per method, per (RT60, SNR) with both sources pooled: (pass, files).
    let mut pooled: Vec<Vec<(f64, f64, usize, usize)>> = vec![Vec::new(); o.methods.len()];
    print!(
        "{:<8} {:>5} {:<7} {:>8}",
        "RT60(s)", "SNR", "source", "T20(s)"
    );
    for m in &o.methods {
        print!(
            " | {:>9} {:>6} {:>6} {:>6}",
            format!("{m:?}"),
            "pass%",
            "med|e|",
            "p90|e|"
        );
    }
    println!();
    for &rt60 in &o.rt60 {
        for &snr in &o.snr {
            for (ki, &src) in sources.iter().enumerate() {
                let mut results: Vec<Vec<FileResult>> =
                    (0..o.methods.len()).map(|_| Vec::new()).collect();
                let mut t20s = Vec::new();
                for f in 0..o.files {
                    // The seed depends on the condition's values (not on its
                    // position in the lists), so a file is the same in every run.
                    let cond = ((rt60 * 1000.0).round() as u64) << 32
                        | (((snr + 100.0) * 10.0).round() as u64) << 16
                        | (ki as u64) << 12;
                    let seed = o.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ cond ^ f as u64;
                    let wall = o.near_wall_m.map_or(String::new(), |m| format!("_w{m}"));
                    let path = o.dir.join(format!(
                        "s{}_d{}_rt{rt60}_snr{snr}{wall}_{src:?}_{f}.wav",
                        o.seed, o.duration_s
                    ));
                    let (truth, t20) = make_file(&path, seed, rt60, snr, src, &o);
                    if let Some(t) = t20 {
                        t20s.push(t);
                    }
                    for (mi, &m) in o.methods.iter().enumerate() {
                        let cfg = LocalizerConfig {
                            method: m,
                            mic_spacing_m: SPACING_M,
                            speed_of_sound_mps: Some(SPEED),
                            ..base.clone()
                        };
                        let (med, vf) = localize(&path, &cfg);
                        if o.verbose && med.is_none_or(|m| (m - truth).abs() > 5.0) {
                            println!(
                                "#   miss {m:?} {}: truth {truth:.1}°, median {med:?}, valid {:.0}%",
                                path.display(),
                                100.0 * vf
                            );
                        }
                        results[mi].push(FileResult {
                            truth_deg: truth,
                            median_deg: med,
                            valid_fraction: vf,
                        });
                    }
                    if !o.keep {
                        let _ = std::fs::remove_file(&path);
                    }
                }
                let t20 = median(&mut t20s).map_or("-".into(), |v| format!("{v:.2}"));
                print!("{rt60:<8.1} {snr:>5.0} {:<7} {t20:>8}", format!("{src:?}"));
                for (mi, res) in results.iter().enumerate() {
                    let mut errs: Vec<f64> = res
                        .iter()
                        .map(|r| r.median_deg.map_or(180.0, |m| (m - r.truth_deg).abs()))
                        .collect();
                    let pass = errs.iter().filter(|&&e| e <= 5.0).count();
                    let vf = res.iter().map(|r| r.valid_fraction).sum::<f64>() / res.len() as f64;
                    let pct = 100.0 * pass as f64 / res.len() as f64;
                    totals[mi].0 += pass;
                    totals[mi].1 += res.len();
                    match pooled[mi].iter_mut().find(|c| c.0 == rt60 && c.1 == snr) {
                        Some(c) => {
                            c.2 += pass;
                            c.3 += res.len();
                        }
                        None => pooled[mi].push((rt60, snr, pass, res.len())),
                    }
                    if pct < worst[mi].0 {
                        worst[mi] = (pct, format!("RT60 {rt60} s, {snr} dB, {src:?}"));
                    }
                    print!(
                        " | valid{:>3.0}% {:>6.1} {:>6.2} {:>6.2}",
                        100.0 * vf,
                        pct,
                        percentile(&mut errs.clone(), 0.5),
                        percentile(&mut errs, 0.9)
                    );
                }
                println!();
            }
        }
    }
    for (mi, m) in o.methods.iter().enumerate() {
        let (p, n) = totals[mi];
        println!(
            "# {m:?}: {p}/{n} files = {:.1} % within 5°; worst cell {} at {:.1} %",
            100.0 * p as f64 / n as f64,
            worst[mi].1,
            worst[mi].0
        );
        // The conditions pool both sources: per RT60 × SNR.
        let cells: Vec<String> = pooled[mi]
            .iter()
            .map(|&(rt, snr, p, n)| {
                format!("{rt}s/{snr}dB {:.1}%", 100.0 * p as f64 / n.max(1) as f64)
            })
            .collect();
        println!("# {m:?} by RT60/SNR (sources pooled): {}", cells.join(", "));
        if let Some(&(rt, snr, p, n)) = pooled[mi]
            .iter()
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)))
        {
            println!(
                "# {m:?}: hardest condition (RT60 {rt} s, SNR {snr} dB, both sources): {p}/{n} = {:.1} % within 5°",
                100.0 * p as f64 / n.max(1) as f64
            );
        }
    }
}
