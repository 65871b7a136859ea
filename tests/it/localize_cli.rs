//! `phonotaxis localize` as a user runs it: the built binary on WAV files.

use crate::localize_support;
use crate::runner_support;

use localize_support::*;
use phonotaxis::wav::{Encoding, WavSpec, encode};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    runner_support::phonotaxis()
}

fn write_wav(dir: &Path, name: &str, spec: &WavSpec, samples: &[f32]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, encode(spec, samples).expect("encode")).expect("write");
    p
}

fn stereo(encoding: Encoding, rate: u32) -> WavSpec {
    WavSpec {
        sample_rate_hz: rate,
        channels: 2,
        encoding,
        extensible: false,
    }
}

fn localize(args: &[&str]) -> Output {
    bin()
        .arg("localize")
        .args(args)
        .output()
        .expect("run phonotaxis")
}

fn lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}

/// Asserts a clean failure: the exit code, one line on stderr mentioning
/// `needle`, nothing on stdout, no panic.
fn assert_fails(out: &Output, code: i32, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(out.stdout.is_empty());
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one message: {err}");
    assert!(err.contains(needle), "{err:?} should mention {needle:?}");
}

#[test]
fn writes_one_json_object_per_hop_for_every_encoding() {
    let dir = tempfile::tempdir().expect("tempdir");
    let x = noisy_source(30.0, 1.0, 20.0, 1);
    for (enc, ext) in [
        (Encoding::Pcm16, false),
        (Encoding::Pcm24, false),
        (Encoding::Pcm32, true),
        (Encoding::Float32, false),
        (Encoding::Float32, true),
    ] {
        let spec = WavSpec {
            extensible: ext,
            ..stereo(enc, FS)
        };
        let p = write_wav(dir.path(), &format!("{enc:?}{ext}.wav"), &spec, &x);
        let out = localize(&[p.to_str().expect("utf-8"), "--speed-of-sound", "343"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.stderr.is_empty());
        let v = lines(&out);
        assert_eq!(v.len(), (48_000 - 1024) / 512 + 1, "{enc:?}");
        let mut last_t = -1.0;
        for o in &v {
            for key in [
                "t_s",
                "itd_s",
                "bearing_deg",
                "level_db",
                "distance_m",
                "confidence",
                "coherence",
                "valid",
                "invalid_reason",
            ] {
                assert!(o.get(key).is_some(), "{key} missing in {o}");
            }
            let t = o["t_s"].as_f64().expect("number");
            assert!(t > last_t);
            last_t = t;
            assert!(o["distance_m"].is_null());
        }
        let valid: Vec<f64> = v
            .iter()
            .filter(|o| o["valid"] == true)
            .map(|o| o["bearing_deg"].as_f64().expect("number"))
            .collect();
        assert!(valid.len() > 80, "{enc:?}: {} valid", valid.len());
        assert!(
            valid.iter().all(|b| (b - 30.0).abs() < 0.5),
            "{enc:?}: {valid:?}"
        );
    }
}

#[test]
fn options_change_the_method_the_calibration_and_the_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let x = noisy_source(-50.0, 1.0, 20.0, 2);
    let p = write_wav(dir.path(), "a.wav", &stereo(Encoding::Pcm16, FS), &x);
    let f = p.to_str().expect("utf-8");
    let ncc = lines(&localize(&[
        f,
        "--method",
        "ncc",
        "--speed-of-sound",
        "343",
    ]));
    let b = ncc.last().expect("lines")["bearing_deg"]
        .as_f64()
        .expect("number");
    assert!((b + 50.0).abs() < 1.0, "{b}");
    let cal = lines(&localize(&[
        f,
        "--reference-level",
        "-20",
        "--reference-distance",
        "1.5",
    ]));
    assert!(
        cal.iter()
            .filter(|o| o["valid"] == true)
            .all(|o| o["distance_m"].as_f64().is_some())
    );
    let only = lines(&localize(&[
        f,
        "--valid-only",
        "--frame",
        "2048",
        "--hop",
        "256",
    ]));
    assert!(!only.is_empty() && only.iter().all(|o| o["valid"] == true));
    // A wider spacing than the real one scales sin ψ down.
    let wide = lines(&localize(&[
        f,
        "--mic-spacing",
        "0.6",
        "--speed-of-sound",
        "343",
    ]));
    let b = wide.last().expect("lines")["bearing_deg"]
        .as_f64()
        .expect("number");
    let want = (0.5 * 50f64.to_radians().sin()).asin().to_degrees();
    assert!((b + want).abs() < 1.0, "{b} vs −{want}");
}

#[test]
fn any_sample_rate_works() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 16 kHz: take every third sample of a 48 kHz recording.
    let x = noisy_source(20.0, 1.5, 20.0, 3);
    let down: Vec<f32> = x.chunks_exact(6).flat_map(|c| [c[0], c[1]]).collect();
    let p = write_wav(
        dir.path(),
        "16k.wav",
        &stereo(Encoding::Pcm16, 16_000),
        &down,
    );
    let out = localize(&[p.to_str().expect("utf-8"), "--speed-of-sound", "343"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = lines(&out);
    let b = v.last().expect("lines")["bearing_deg"]
        .as_f64()
        .expect("number");
    assert!((b - 20.0).abs() < 1.0, "{b}");
}

#[test]
fn bad_input_gives_one_message_and_the_right_exit_code() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let x = noisy_source(0.0, 0.1, 20.0, 4);
    let missing = d.join("nope.wav");
    assert_fails(
        &localize(&[missing.to_str().expect("utf-8")]),
        66,
        "nope.wav",
    );

    let mono = WavSpec {
        channels: 1,
        ..stereo(Encoding::Pcm16, FS)
    };
    let p = write_wav(d, "mono.wav", &mono, &x);
    assert_fails(&localize(&[p.to_str().expect("utf-8")]), 65, "stereo");

    let mut b8 = encode(&stereo(Encoding::Pcm16, FS), &x).expect("encode");
    b8[34] = 8;
    let p = d.join("8bit.wav");
    std::fs::write(&p, &b8).expect("write");
    assert_fails(
        &localize(&[p.to_str().expect("utf-8")]),
        65,
        "unsupported encoding",
    );

    // 64-bit float: a valid WAV this reader does not decode.
    let mut f64wav = encode(&stereo(Encoding::Float32, FS), &x).expect("encode");
    f64wav[32] = 16; // block align: 2 × 8 bytes
    f64wav[34] = 64;
    let p = d.join("float64.wav");
    std::fs::write(&p, &f64wav).expect("write");
    assert_fails(
        &localize(&[p.to_str().expect("utf-8")]),
        65,
        "unsupported encoding",
    );

    let full = encode(&stereo(Encoding::Pcm24, FS), &x).expect("encode");
    let p = d.join("cut.wav");
    std::fs::write(&p, &full[..full.len() / 2 + 1]).expect("write");
    // Cut inside the data: the complete hops first, then the error.
    let out = localize(&[p.to_str().expect("utf-8")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(65), "{err}");
    assert_eq!(lines(&out).len(), 3);
    assert!(
        err.contains("truncated") && !err.contains("panicked"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // Cut inside the fmt chunk, and inside the RIFF header.
    for (name, len) in [("cut_fmt.wav", 30), ("cut_riff.wav", 7)] {
        let p = d.join(name);
        std::fs::write(&p, &full[..len]).expect("write");
        assert_fails(&localize(&[p.to_str().expect("utf-8")]), 65, "truncated");
    }

    let p = write_wav(d, "empty.wav", &stereo(Encoding::Float32, FS), &[]);
    assert_fails(&localize(&[p.to_str().expect("utf-8")]), 65, "no audio");

    let p = d.join("text.wav");
    std::fs::write(&p, "this is not audio\n").expect("write");
    assert_fails(&localize(&[p.to_str().expect("utf-8")]), 65, "not a WAV");

    let good = write_wav(d, "good.wav", &stereo(Encoding::Pcm16, FS), &x);
    let cfg = d.join("bad.toml");
    std::fs::write(&cfg, "[localizer]\nmic_spacing_m = -1.0\n").expect("write");
    let out = localize(&[
        good.to_str().expect("utf-8"),
        "--config",
        cfg.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(78), "{err}");
    assert!(
        err.contains("localizer.mic_spacing_m") && !err.contains("panicked"),
        "{err}"
    );

    // A frame too short for the lags at this rate: the configuration does
    // not fit the file.
    let out = localize(&[
        good.to_str().expect("utf-8"),
        "--frame",
        "128",
        "--hop",
        "64",
    ]);
    assert_fails(&out, 65, "frames of at least");
}

#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let x = noisy_source(10.0, 5.0, 20.0, 5);
    let p = write_wav(dir.path(), "long.wav", &stereo(Encoding::Pcm16, FS), &x);
    let mut child = bin()
        .args(["localize", p.to_str().expect("utf-8"), "--hop", "32"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("read");
    assert!(first.starts_with('{'));
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "{:?}", out.status);
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
