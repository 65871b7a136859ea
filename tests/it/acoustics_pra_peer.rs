//! The closed-loop simulator's reverberant rendering (image
//! sources to order 1 and the diffuse tail) against an independent peer,
//! pyroomacoustics (pinned in scripts/setup's venv): the same shoebox room,
//! speaker and microphone pairs give a level-versus-distance curve (relative
//! to 1 m) within 1.5 dB and an RT60 within 10 %; our bearing is within 1°
//! of the truth at 1–4 m and of pyroomacoustics' at 1 m. What does not agree
//! (the absolute level, pyroomacoustics' bearings beyond 1 m) is printed and
//! documented in docs/simulator.md, not asserted.
//! tests/acoustics_pra.py measures both renderings with the same code.
//!
//! Needs the venv that `scripts/setup` creates under `.cache/venv`. Without
//! it this test FAILS (it does not skip): run `scripts/setup`.

#![allow(clippy::unwrap_used)]

use crate::venv;

use phonotaxis::sim::paths::max_path_m;
use phonotaxis::sim::{BurstSpec, MicParams, MicSynth, Scenario, TapList, Vec2};
use serde_json::{Value, json};
use std::path::Path;
use std::process::Command;

const FS: u32 = 48_000;
const SPACING_M: f64 = 0.3;

fn scenario(rt60_s: f64) -> Scenario {
    let text = format!(
        "[room]\nwalls_m = [[0,0],[6,0],[6,5],[0,5]]\n[speaker]\nposition_m = [1.0, 2.5]\n\
         [robot]\nposition_m = [3.0, 2.5]\n[acoustics]\nrt60_s = {rt60_s}\nroom_height_m = 3.0\n\
         mic_self_noise = false\n"
    );
    Scenario::from_toml(&text, "pra-peer").unwrap()
}

/// `seconds` of both microphones at `mics`, interleaved, optionally bursty.
fn render(
    s: &Scenario,
    mics: [Vec2; 2],
    seconds: f64,
    bursts: Option<BurstSpec>,
) -> (Vec<f32>, f64) {
    let world = s.world().unwrap();
    let r = s.room_acoustics().unwrap().unwrap();
    let paths = s.sound_paths(&world, Some(&r)).unwrap();
    let mut taps = [TapList::new(), TapList::new()];
    paths.compute_pair(mics, &mut taps);
    let at = mics.map(|m| [m.x, m.y]);
    let c = s.acoustics.speed_of_sound_mps;
    let params = MicParams {
        sample_rate_hz: FS,
        speed_of_sound_mps: c,
        self_noise: false,
        bursts,
        max_path_m: max_path_m(world.room(), r.max_order),
        tail: Some(r.tail_params(FS, SPACING_M, c, 1)),
        ..MicParams::default()
    };
    let mut synth = MicSynth::new(params, world.speaker().level_db, 3).unwrap();
    let block = 480;
    let n = (seconds * f64::from(FS)) as usize / block;
    let mut out = vec![0f32; 2 * block * n];
    for k in 0..n {
        synth
            .render(
                &taps,
                at,
                block,
                &mut out[2 * block * k..2 * block * (k + 1)],
            )
            .unwrap();
    }
    (out, synth.tap_rms(1.0))
}

fn write_f32(path: &Path, x: &[f32]) {
    let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn reverberant_rendering_agrees_with_pyroomacoustics() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let py = venv::python("the reverberation cross-check needs pyroomacoustics");
    let dir = tempfile::tempdir().unwrap();
    let rt60_s = 0.6;
    let s = scenario(rt60_s);
    let bursts = BurstSpec {
        on_s: 1.0,
        off_s: 1.0,
        ramp_s: 0.002,
    };
    let mut pairs = Vec::new();
    let mut amp_1m = 0.0;
    for (k, r) in [1.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
        // The source 30° to the left of a pair r from it, facing −x rotated.
        let centre = Vec2::new(1.0 + r, 2.5);
        let heading = 150f64.to_radians();
        let left = Vec2::new(-heading.sin(), heading.cos()) * (SPACING_M / 2.0);
        let mics = [centre + left, centre - left];
        let (cont, amp) = render(&s, mics, 4.0, None);
        let (burst, _) = render(&s, mics, 9.0, Some(bursts));
        amp_1m = amp;
        let (pc, pb) = (
            dir.path().join(format!("c{k}.f32")),
            dir.path().join(format!("b{k}.f32")),
        );
        write_f32(&pc, &cont);
        write_f32(&pb, &burst);
        pairs.push(json!({
            "distance_m": r, "true_deg": 30.0,
            "left_m": [mics[0].x, mics[0].y], "right_m": [mics[1].x, mics[1].y],
            "continuous": pc, "bursty": pb,
        }));
    }
    let job = json!({
        "fs": FS, "c": s.acoustics.speed_of_sound_mps, "mic_spacing_m": SPACING_M,
        "room_m": [6.0, 5.0, 3.0], "height_m": 1.5, "speaker_m": [1.0, 2.5], "rt60_s": rt60_s,
        "continuous_s": 4.0, "bursty_s": 9.0, "burst_on_s": 1.0, "burst_off_s": 1.0,
        "skip_s": 1.0, "amp_1m": amp_1m, "pairs": pairs,
    });
    let job_path = dir.path().join("job.json");
    std::fs::write(&job_path, job.to_string()).unwrap();
    let out = Command::new(&py)
        .arg(root.join("tests/acoustics_pra.py"))
        .arg(&job_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{v:#}");
    let pairs = v["pairs"].as_array().unwrap();
    let f = |p: &Value, k: &str| p[k].as_f64().unwrap();
    let (ours_1m, pra_1m) = (f(&pairs[0], "ours_level_db"), f(&pairs[0], "pra_level_db"));
    for p in pairs {
        let r = f(p, "distance_m");
        // The level-versus-distance curve, relative to its value at 1 m:
        // what eq. 8's distance reads once calibrated. (The absolute level
        // is not asserted: pyroomacoustics' image sources carry about 1.5×
        // the reverberant energy of the statistical room equation our tail
        // follows, +2.1 to +2.5 dB here; docs/simulator.md.)
        let dl = (f(p, "ours_level_db") - ours_1m) - (f(p, "pra_level_db") - pra_1m);
        assert!(
            dl.abs() <= 1.5,
            "{r} m: level curve {dl:+.2} dB off pyroomacoustics"
        );
        let dt = f(p, "ours_rt60_s") / f(p, "pra_rt60_s") - 1.0;
        assert!(dt.abs() <= 0.10, "{r} m: RT60 {:+.1} % off", 100.0 * dt);
        // Our bearing stays within 1° of the truth at every distance.
        let da = f(p, "ours_deg") - f(p, "true_deg");
        assert!(
            da.abs() <= 1.0,
            "{r} m: our bearing {da:+.2}° off the truth"
        );
    }
    // Where the direct sound dominates (1 m) both renderings agree within 1°.
    // Beyond it pyroomacoustics' specular higher-order and floor/ceiling
    // reflections pull its bearing 9–30° off at 2–4 m: our rendering (first
    // order and a diffuse tail) is kinder than a bare shoebox (not asserted;
    // reported in docs/simulator.md).
    let da = f(&pairs[0], "ours_deg") - f(&pairs[0], "pra_deg");
    assert!(
        da.abs() <= 1.0,
        "1 m: bearing {da:+.2}° off pyroomacoustics"
    );
}
