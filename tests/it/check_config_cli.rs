//! `phonotaxis check-config FILE` as a user runs it: the built binary on
//! the shipped configuration and on broken ones (one of the CLI
//! tests that the arm64 CI stage also runs under qemu-aarch64).

use crate::runner_support;

use std::process::Output;

fn check(path: &std::path::Path) -> Output {
    runner_support::phonotaxis()
        .arg("check-config")
        .arg(path)
        .output()
        .expect("run phonotaxis")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_shipped_configuration_is_ok() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/phonotaxis.toml");
    let out = check(&path);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("{}: ok", path.display())
    );
    // Table I's front beams sit 30° off the heading and the shipped weave
    // swings ±25°: the check says so, without failing.
    let err = stderr(&out);
    assert!(
        err.contains("note: no infrared beam ever looks within ±5.0° of the heading"),
        "{err}"
    );
}

#[test]
fn a_weave_beyond_the_front_beams_leaves_no_note() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("wide.toml");
    std::fs::write(&p, "[pilot.scan]\namplitude_deg = 35.0\n").expect("write");
    let out = check(&p);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).is_empty(), "{}", stderr(&out));
}

#[test]
fn an_invalid_value_an_unknown_key_and_a_missing_file_fail_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, text, needle) in [
        ("range.toml", "[control]\nrate_hz = -5.0\n", "rate_hz"),
        (
            "unknown.toml",
            "[control]\nrate_hz_typo = 200.0\n",
            "rate_hz_typo",
        ),
        ("nan.toml", "[robot]\nmass_kg = nan\n", "mass_kg"),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        let out = check(&p);
        let err = stderr(&out);
        // EX_CONFIG, nothing on stdout, the offending key named, no panic.
        assert_eq!(out.status.code(), Some(78), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}");
        assert!(err.contains(needle), "{name}: {err:?} should name {needle}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let out = check(&dir.path().join("absent.toml"));
    // EX_NOINPUT.
    assert_eq!(out.status.code(), Some(66), "{}", stderr(&out));
}
