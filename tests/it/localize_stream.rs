//! The streaming `phonotaxis localize` — the built binary on files,
//! on a WAV piped into stdin and on raw PCM piped into stdin.
//!
//! The golden files under `tests/localize_support/golden/` were written by
//! the binary of the commit before the streaming reader (whole-file reader,
//! serde_json output), so these tests prove the output is unchanged byte
//! for byte. To re-create them with another binary:
//! `PHONOTAXIS_GOLDEN_BIN=path/to/phonotaxis PHONOTAXIS_BLESS=1 cargo test
//! --test it -- localize_stream::golden`.

use crate::localize_support;

use localize_support::*;
use phonotaxis::acoustics::signal::{Bursts, burst_noise};
use phonotaxis::wav::{Encoding, WavSpec, encode};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    match std::env::var_os("PHONOTAXIS_GOLDEN_BIN") {
        Some(p) => Command::new(p),
        None => Command::new(env!("CARGO_BIN_EXE_phonotaxis")),
    }
}

fn spec(encoding: Encoding, extensible: bool) -> WavSpec {
    WavSpec {
        sample_rate_hz: FS,
        channels: 2,
        encoding,
        extensible,
    }
}

fn localize(args: &[&str], stdin: Option<&[u8]>) -> Output {
    let mut child = bin()
        .arg("localize")
        .args(args)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run phonotaxis");
    if let Some(bytes) = stdin {
        let mut pipe = child.stdin.take().expect("stdin");
        let bytes = bytes.to_vec();
        // Write from a thread: the child writes stdout while we feed it.
        std::thread::spawn(move || {
            let _ = pipe.write_all(&bytes);
        });
    }
    child.wait_with_output().expect("wait")
}

/// Bursts (with silences, so every reason and null appears) at −40°.
fn bursts(seconds: f64, seed: u64) -> Vec<f32> {
    let n = (seconds * f64::from(FS)) as usize;
    let mut env = Bursts::new(0.2, 0.2, 0.005, f64::from(FS), 0.1);
    let (s, _) = burst_noise(seed, n, 0.1, &mut env);
    let (l, r) = far_field_pair(&s, itd_samples(-40.0));
    interleave(&l, &r)
}

/// Owned command-line arguments.
fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| (*s).to_owned()).collect()
}

/// The golden cases: name, file, extra arguments.
fn cases(dir: &Path) -> Vec<(&'static str, PathBuf, Vec<String>)> {
    let write = |name: &str, spec: &WavSpec, x: &[f32]| {
        let p = dir.join(name);
        std::fs::write(&p, encode(spec, x).expect("encode")).expect("write");
        p
    };
    let noise = noisy_source(30.0, 1.5, 20.0, 11);
    let b = bursts(1.5, 12);
    let mut nan = noisy_source(-10.0, 1.0, 10.0, 13);
    nan[20_001] = f32::NAN;
    let pcm16 = write("pcm16.wav", &spec(Encoding::Pcm16, false), &noise);
    let total = dir.join("total_level.toml");
    std::fs::write(&total, "[localizer]\ndirect_sound_distance = false\n").expect("write");
    let total_level = total.to_str().expect("utf-8");
    vec![
        ("pcm16_default", pcm16.clone(), args(&[])),
        (
            "pcm24_odd_hop",
            write("pcm24.wav", &spec(Encoding::Pcm24, false), &noise),
            args(&["--frame", "1000", "--hop", "300"]),
        ),
        (
            "pcm32_ncc",
            write("pcm32.wav", &spec(Encoding::Pcm32, true), &noise),
            args(&["--method", "ncc", "--speed-of-sound", "343"]),
        ),
        (
            // Eq. 8 on the total level, as before the direct-sound distance
            // (this golden file predates it).
            "bursts_calibrated",
            write("bursts.wav", &spec(Encoding::Pcm16, false), &b),
            args(&[
                "--reference-level",
                "-25",
                "--reference-distance",
                "1.5",
                "--config",
                total_level,
            ]),
        ),
        (
            "bursts_calibrated_direct",
            dir.join("bursts.wav"),
            args(&["--reference-level", "-25", "--reference-distance", "1.5"]),
        ),
        (
            "bursts_valid_only",
            dir.join("bursts.wav"),
            args(&["--valid-only", "--hop", "256"]),
        ),
        (
            "float_nan",
            write("nan.wav", &spec(Encoding::Float32, false), &nan),
            args(&[]),
        ),
    ]
}

fn golden_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/localize_support/golden")
        .join(format!("{name}.jsonl"))
}

#[test]
fn golden_output_is_unchanged_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bless = std::env::var_os("PHONOTAXIS_BLESS").is_some();
    for (name, file, extra) in cases(dir.path()) {
        let mut argv = vec![file.to_str().expect("utf-8")];
        argv.extend(extra.iter().map(String::as_str));
        let out = localize(&argv, None);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let path = golden_path(name);
        if bless {
            std::fs::create_dir_all(path.parent().expect("dir")).expect("mkdir");
            std::fs::write(&path, &out.stdout).expect("bless");
            continue;
        }
        let want = std::fs::read(&path).expect("golden file");
        assert!(want.len() > 1000, "{name}: golden file too short");
        assert!(
            out.stdout == want,
            "{name}: output differs from {}",
            path.display()
        );
    }
}

#[test]
fn stdin_wav_and_raw_pcm_give_the_file_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let x = noisy_source(20.0, 1.0, 20.0, 21);
    for (enc, fmt) in [
        (Encoding::Pcm16, "S16_LE"),
        (Encoding::Pcm32, "S32_LE"),
        (Encoding::Float32, "FLOAT_LE"),
    ] {
        let bytes = encode(&spec(enc, false), &x).expect("encode");
        let p = dir.path().join("a.wav");
        std::fs::write(&p, &bytes).expect("write");
        let from_file = localize(&[p.to_str().expect("utf-8")], None);
        assert!(from_file.status.success());
        assert!(from_file.stdout.len() > 1000);
        let from_pipe = localize(&["-"], Some(&bytes));
        assert!(
            from_pipe.status.success(),
            "{}",
            String::from_utf8_lossy(&from_pipe.stderr)
        );
        assert!(from_pipe.stdout == from_file.stdout, "{fmt}: WAV on stdin");
        // Raw: the data chunk without its 44-byte header.
        let raw = localize(
            &["-", "--raw", "--rate", "48000", "--format", fmt],
            Some(&bytes[44..]),
        );
        assert!(
            raw.status.success(),
            "{}",
            String::from_utf8_lossy(&raw.stderr)
        );
        assert!(raw.stdout == from_file.stdout, "{fmt}: raw on stdin");
    }
    // --raw without its rate and format is refused by the argument parser.
    let out = localize(&["-", "--raw"], Some(b""));
    assert_eq!(out.status.code(), Some(2));
    // A raw stream that ends inside a frame: every hop, then the error.
    let bytes = encode(&spec(Encoding::Pcm16, false), &x).expect("encode");
    let out = localize(
        &["-", "--raw", "--rate", "48000", "--format", "S16_LE"],
        Some(&bytes[44..bytes.len() - 1]),
    );
    assert_eq!(out.status.code(), Some(65));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("inside a frame"), "{err}");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().count(),
        (48_000 - 1 - 1024) / 512 + 1
    );
}

#[test]
fn truncated_file_gives_every_complete_hop_then_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let x = noisy_source(-35.0, 1.0, 20.0, 31);
    let bytes = encode(&spec(Encoding::Pcm24, false), &x).expect("encode");
    let full = dir.path().join("full.wav");
    std::fs::write(&full, &bytes).expect("write");
    let whole = localize(&[full.to_str().expect("utf-8")], None);
    assert!(whole.status.success());
    // Keep 30 000 frames and half a frame.
    let cut = dir.path().join("cut.wav");
    std::fs::write(&cut, &bytes[..44 + 30_000 * 6 + 3]).expect("write");
    let out = localize(&[cut.to_str().expect("utf-8")], None);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(65), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("truncated") && err.contains("cut.wav"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let hops = (30_000 - 1024) / 512 + 1;
    let got = String::from_utf8_lossy(&out.stdout);
    assert_eq!(got.lines().count(), hops);
    // They are exactly the first lines of the whole file's output.
    let want: Vec<&str> = std::str::from_utf8(&whole.stdout)
        .expect("utf-8")
        .lines()
        .take(hops)
        .collect();
    assert_eq!(got.lines().collect::<Vec<_>>(), want);
}
