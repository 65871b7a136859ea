//! The arm64 build against the x86-64 build: the same commands
//! on the same inputs give the same answers, within stated tolerances.
//!
//! Runs on the x86-64 host: this test's own `phonotaxis` binary against the
//! cross-built one (`target/aarch64-unknown-linux-gnu/release/phonotaxis`,
//! or `$PHONOTAXIS_ARM64_BIN`) in qemu-aarch64. Ignored by default (it needs
//! the cross build); `scripts/test-arm64` builds it and runs these with
//! `--ignored`.
//!
//! Tolerances. Both builds do IEEE arithmetic without contraction, but the
//! FFT library picks different SIMD algorithms (AVX vs NEON: other
//! orderings of the same f32 sums), and libm's transcendentals may differ in
//! the last bit. So:
//! - `analyze poles --json` (f64 linear algebra): every number within
//!   10⁻⁹ relative (or absolute below 1), every string and boolean equal;
//! - `localize` over a grid of 7 bearings × 3 SNRs (one JSON line per hop):
//!   the same hops, the same `valid`/`reason`, bearings within 10⁻³°, and
//!   every other number within 10⁻⁴ relative (or absolute below 1). The
//!   issue measured 1.4·10⁻⁶° on 60 s of audio.
//! - `check-config`: the same exit code and output on a good and a bad file.

mod localize_support;

use localize_support::{FS, noisy_source};
use phonotaxis::wav::{Encoding, WavSpec, encode};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const IGNORED: &str = "needs the aarch64 build and qemu-aarch64: scripts/test-arm64 runs it";

fn arm64_bin() -> PathBuf {
    if let Some(p) = std::env::var_os("PHONOTAXIS_ARM64_BIN") {
        return PathBuf::from(p);
    }
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target/aarch64-unknown-linux-gnu/release/phonotaxis");
    assert!(
        p.exists(),
        "no {}: cargo build --release --target aarch64-unknown-linux-gnu (scripts/test-arm64 does)",
        p.display()
    );
    p
}

/// Runs `args` with both builds.
fn both(args: &[&str]) -> (Output, Output) {
    let x86 = Command::new(env!("CARGO_BIN_EXE_phonotaxis"))
        .args(args)
        .output()
        .expect("run the x86-64 build");
    let arm = Command::new("qemu-aarch64")
        .arg(arm64_bin())
        .args(args)
        .output()
        .expect("run the arm64 build in qemu-aarch64 (scripts/setup --cross arm64)");
    (x86, arm)
}

fn success(out: &Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Compares two JSON values: same shape, equal strings/booleans, numbers
/// within `tol(key)` (relative above 1, absolute below).
fn same_json(a: &Value, b: &Value, path: &str, tol: &dyn Fn(&str) -> f64) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "keys of {path}"
            );
            for (k, v) in x {
                same_json(v, &y[k], &format!("{path}.{k}"), tol);
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "length of {path}");
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                same_json(v, w, &format!("{path}[{i}]"), tol);
            }
        }
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().expect("f64"), y.as_f64().expect("f64"));
            let key = path.rsplit('.').next().unwrap_or(path);
            let t = tol(key) * x.abs().max(y.abs()).max(1.0);
            assert!((x - y).abs() <= t, "{path}: x86-64 {x} vs arm64 {y}");
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
#[ignore = "needs the aarch64 build and qemu-aarch64: scripts/test-arm64 runs it"]
fn analyze_poles_json_is_the_same_on_arm64() {
    let _ = IGNORED;
    let (x86, arm) = both(&["analyze", "poles", "--json"]);
    let a: Value = serde_json::from_str(&success(&x86, "x86-64")).expect("JSON");
    let b: Value = serde_json::from_str(&success(&arm, "arm64")).expect("JSON");
    same_json(&a, &b, "poles", &|_| 1e-9);
}

#[test]
#[ignore = "needs the aarch64 build and qemu-aarch64: scripts/test-arm64 runs it"]
fn localize_grid_is_the_same_on_arm64() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = WavSpec {
        sample_rate_hz: FS,
        channels: 2,
        encoding: Encoding::Float32,
        extensible: false,
    };
    let mut hops = 0;
    for (i, bearing) in [-75.0, -50.0, -25.0, 0.0, 25.0, 50.0, 75.0]
        .into_iter()
        .enumerate()
    {
        for (j, snr) in [30.0, 10.0, 0.0].into_iter().enumerate() {
            let x = noisy_source(bearing, 0.5, snr, (10 * i + j) as u64);
            let p = dir.path().join(format!("b{bearing}_s{snr}.wav"));
            std::fs::write(&p, encode(&spec, &x).expect("encode")).expect("write");
            let p = p.to_str().expect("UTF-8");
            let (x86, arm) = both(&["localize", p, "--speed-of-sound", "343"]);
            let (a, b) = (success(&x86, "x86-64"), success(&arm, "arm64"));
            let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
            assert_eq!(a.len(), b.len(), "{p}: hops");
            assert!(!a.is_empty(), "{p}: no hop");
            for (k, (la, lb)) in a.iter().zip(&b).enumerate() {
                let va: Value = serde_json::from_str(la).expect("JSON line");
                let vb: Value = serde_json::from_str(lb).expect("JSON line");
                let tol = |key: &str| {
                    if key.starts_with("bearing") {
                        1e-3
                    } else {
                        1e-4
                    }
                };
                same_json(&va, &vb, &format!("{p} hop {k}"), &tol);
            }
            hops += a.len();
        }
    }
    assert!(hops >= 21 * 40, "{hops} hops compared");
}

#[test]
#[ignore = "needs the aarch64 build and qemu-aarch64: scripts/test-arm64 runs it"]
fn check_config_answers_the_same_on_arm64() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[localizer]\nhop_samples = 0\n").expect("write");
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/phonotaxis.toml");
    for p in [good.as_path(), bad.as_path()] {
        let p = p.to_str().expect("UTF-8");
        let (x86, arm) = both(&["check-config", p]);
        assert_eq!(x86.status.code(), arm.status.code(), "{p}: exit code");
        assert_eq!(x86.stdout, arm.stdout, "{p}: stdout");
        assert_eq!(x86.stderr, arm.stderr, "{p}: stderr");
    }
}
