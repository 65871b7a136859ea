//! The systemd units of the package, checked on the host with systemd's own
//! tools: `systemd-analyze verify` accepts them, `systemd-analyze security
//! --offline=true` rates `phonotaxis.service` at most 2.0 (the
//! target), and the unit keeps what the daemon needs (a hardening option
//! that would break it on a robot must not creep in for a better score).
//!
//! These run in every `cargo test`: systemd-analyze is part of systemd, which
//! `scripts/setup --rig` installs. A missing tool fails the test loudly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The exposure `systemd-analyze security` reports must not exceed this.
const MAX_EXPOSURE: f64 = 2.0;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("read {rel}: {e}"))
}

fn systemd_analyze(args: &[&str]) -> Output {
    Command::new("systemd-analyze")
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run systemd-analyze ({e}): it is part of systemd; \
                 install it with `scripts/setup --rig` (apt-get install systemd)"
            )
        })
}

/// `unit` copied into `dir` under `name`, with the packaged binary's path
/// replaced by the one cargo built (verify checks that ExecStart exists and
/// is executable; nothing else changes).
fn staged(dir: &Path, unit: &str, name: &str) -> PathBuf {
    let text = read(unit).replace("/usr/bin/phonotaxis", env!("CARGO_BIN_EXE_phonotaxis"));
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write the staged unit");
    path
}

fn verify(path: &Path) {
    let out = systemd_analyze(&["verify", path.to_str().expect("a UTF-8 path")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let name = path.file_name().expect("a file name").to_string_lossy();
    // systemd-analyze also loads the units ours refers to (multi-user.target,
    // ...) and may complain about the host's; ours must be silent.
    let ours: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains(name.as_ref()) || l.contains("phonotaxis"))
        .collect();
    assert!(
        out.status.success() && ours.is_empty(),
        "systemd-analyze verify {name}: {}\n{stderr}",
        out.status
    );
}

#[test]
fn systemd_analyze_verify_accepts_the_service() {
    let dir = tempfile::tempdir().expect("a temp dir");
    verify(&staged(
        dir.path(),
        "systemd/phonotaxis.service",
        "phonotaxis.service",
    ));
}

#[test]
fn systemd_analyze_verify_accepts_the_can_bring_up_template() {
    let dir = tempfile::tempdir().expect("a temp dir");
    // A template is verified through an instance.
    verify(&staged(
        dir.path(),
        "systemd/phonotaxis-can@.service",
        "phonotaxis-can@robotcan.service",
    ));
}

#[test]
fn verify_rejects_a_broken_unit() {
    // The check above can fail: an unknown directive in our unit is reported.
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("phonotaxis.service");
    let text = read("systemd/phonotaxis.service")
        .replace("/usr/bin/phonotaxis", env!("CARGO_BIN_EXE_phonotaxis"))
        .replace("[Service]\n", "[Service]\nRestartt=always\n");
    std::fs::write(&path, text).expect("write");
    let out = systemd_analyze(&["verify", path.to_str().expect("UTF-8")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("Restartt"), "{stderr}");
}

/// The overall exposure from `systemd-analyze security` output.
fn exposure(stdout: &str) -> Option<f64> {
    let line = stdout
        .lines()
        .find(|l| l.contains("Overall exposure level for"))?;
    line.split(':')
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn exposure_parser_reads_systemd_analyze_output() {
    let text = "  NAME  DESCRIPTION  EXPOSURE\n\u{2192} Overall exposure level for phonotaxis.service: 1.2 OK \u{1F642}\n";
    assert_eq!(exposure(text), Some(1.2));
    assert_eq!(exposure("no summary"), None);
}

#[test]
fn security_exposure_is_at_most_2_0() {
    let unit = repo().join("systemd/phonotaxis.service");
    let out = systemd_analyze(&[
        "security",
        "--offline=true",
        "--no-pager",
        unit.to_str().expect("UTF-8"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let score = exposure(&stdout).unwrap_or_else(|| {
        panic!(
            "no overall exposure in the output ({}):\n{stdout}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )
    });
    eprintln!("systemd-analyze security --offline=true: exposure {score}");
    assert!(
        score <= MAX_EXPOSURE,
        "exposure {score} > {MAX_EXPOSURE}:\n{stdout}"
    );
    // docs/install.md quotes the figure; keep it in step.
    let doc = read("docs/install.md");
    assert!(
        doc.contains(&format!("exposure of {score:.1}")),
        "docs/install.md should say \"exposure of {score:.1}\""
    );
}

#[test]
fn security_check_can_fail() {
    // The same measurement on an unhardened unit is far above the target.
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("plain.service");
    std::fs::write(
        &path,
        "[Service]\nType=notify\nExecStart=/usr/bin/phonotaxis run\n",
    )
    .expect("write");
    let out = systemd_analyze(&[
        "security",
        "--offline=true",
        "--no-pager",
        path.to_str().expect("UTF-8"),
    ]);
    let score = exposure(&String::from_utf8_lossy(&out.stdout)).expect("a score");
    assert!(score > 9.0, "an unhardened unit scored {score}");
}

/// `Key=value` settings of one section, in order (comments skipped).
fn settings(unit: &str, section: &str) -> Vec<(String, String)> {
    let mut inside = false;
    let mut out = Vec::new();
    for line in unit.lines().map(str::trim) {
        if line.starts_with('[') {
            inside = line == format!("[{section}]");
        } else if inside && !line.is_empty() && !line.starts_with('#') && !line.starts_with(';') {
            if let Some((k, v)) = line.split_once('=') {
                out.push((k.trim().to_owned(), v.trim().to_owned()));
            }
        }
    }
    out
}

fn value<'a>(s: &'a [(String, String)], key: &str) -> Option<&'a str> {
    s.iter()
        .rev()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

#[test]
fn the_unit_keeps_what_the_daemon_needs() {
    let s = settings(&read("systemd/phonotaxis.service"), "Service");
    let v = |k| value(&s, k);
    // The service contract with the daemon.
    assert_eq!(v("Type"), Some("notify"));
    assert!(
        v("WatchdogSec").is_some(),
        "the control loop pings WATCHDOG=1"
    );
    assert_eq!(v("Restart"), Some("on-failure"));
    assert_eq!(v("User"), Some("phonotaxis"));
    assert_eq!(v("RuntimeDirectory"), Some("phonotaxis"));
    assert_eq!(v("ConfigurationDirectory"), Some("phonotaxis"));
    // `save` renames a temporary file in /etc/phonotaxis.
    assert_eq!(v("ProtectSystem"), Some("strict"));
    assert_eq!(v("ReadWritePaths"), Some("/etc/phonotaxis"));
    // CAN and the control socket; no IP, no netlink.
    assert_eq!(v("RestrictAddressFamilies"), Some("AF_UNIX AF_CAN"));
    assert_eq!(v("DevicePolicy"), Some("closed"));
    assert_eq!(v("DeviceAllow"), Some("char-alsa rw"));
    // SCHED_FIFO for the control thread and mlockall.
    let rtprio: u32 = v("LimitRTPRIO")
        .and_then(|p| p.parse().ok())
        .expect("LimitRTPRIO");
    let default_priority = phonotaxis::config::Config::default().control.rt_priority;
    assert!(
        rtprio >= u32::from(default_priority),
        "LimitRTPRIO {rtprio}"
    );
    assert_eq!(v("LimitMEMLOCK"), Some("infinity"));
    let filters: Vec<&str> = s
        .iter()
        .filter(|(k, _)| k == "SystemCallFilter")
        .map(|(_, v)| v.as_str())
        .collect();
    assert_eq!(filters.first(), Some(&"@system-service"));
    assert_eq!(
        filters.last(),
        Some(&"sched_setscheduler"),
        "the last filter line must allow sched_setscheduler back"
    );
    // What would break the daemon on a robot, whatever it does for the score.
    for (key, why) in [
        ("PrivateNetwork", "hides the CAN interface"),
        ("PrivateDevices", "hides /dev/snd"),
        ("RestrictRealtime", "refuses SCHED_FIFO"),
        ("CPUSchedulingPolicy", "makes every thread real-time"),
        ("DynamicUser", "the package creates a static user"),
    ] {
        let on = v(key).is_some_and(|x| !matches!(x, "no" | "false" | "0" | "other"));
        assert!(!on, "{key}= {why}");
    }
    assert_eq!(
        value(
            &settings(&read("systemd/phonotaxis.service"), "Install"),
            "WantedBy"
        ),
        Some("multi-user.target")
    );
}
