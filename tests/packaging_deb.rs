//! The Debian package's contents, checked with dpkg-deb on the
//! .deb that `scripts/package` built: file list, owners and modes,
//! conffiles, maintainer scripts, dependencies, and that the packaged files
//! are the source tree's.
//!
//! Building the .deb needs a release build and cargo-deb, so these tests are
//! ignored: a plain `cargo test` reports them as not run. `scripts/test`
//! builds the .deb and runs them with `--ignored`; run alone, they fail with a
//! hint when there is no .deb.

mod packaging_support;

use packaging_support::{BUILD_HINT, VERBATIM, deb, dpkg_deb, same_as_source};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

const IGNORED: &str = "needs target/debian/phonotaxis_*.deb: scripts/package builds it";

fn deb_str() -> String {
    deb().to_str().expect("a UTF-8 path").to_owned()
}

/// One entry of `dpkg-deb --contents`.
#[derive(Debug)]
struct Entry {
    perms: String,
    owner: String,
}

/// `dpkg-deb --contents`, keyed by path without the leading `./`.
fn contents() -> BTreeMap<String, Entry> {
    dpkg_deb(&["--contents", &deb_str()])
        .lines()
        .filter_map(|l| {
            // drwxr-xr-x 0/0 0 2026-12-12 00:00 ./usr/
            let f: Vec<&str> = l.split_whitespace().collect();
            let path = f.get(5)?.trim_start_matches("./").trim_end_matches('/');
            Some((
                path.to_owned(),
                Entry {
                    perms: f[0].to_owned(),
                    owner: f[1].to_owned(),
                },
            ))
        })
        .filter(|(p, _)| !p.is_empty())
        .collect()
}

fn mode_string(mode: u32) -> String {
    let bits = ['r', 'w', 'x'];
    (0..9)
        .map(|i| {
            if mode & (1 << (8 - i)) != 0 {
                bits[i % 3]
            } else {
                '-'
            }
        })
        .collect()
}

#[test]
#[ignore = "needs target/debian/phonotaxis_*.deb: scripts/package builds it"]
fn the_deb_holds_exactly_the_expected_files() {
    let _ = IGNORED;
    let c = contents();
    let mut expected: BTreeMap<&str, u32> = VERBATIM.iter().map(|&(p, _, m)| (p, m)).collect();
    expected.insert("usr/bin/phonotaxis", 0o755);
    expected.insert("usr/share/doc/phonotaxis/copyright", 0o644);
    let files: Vec<&str> = c
        .iter()
        .filter(|(_, e)| !e.perms.starts_with('d'))
        .map(|(p, _)| p.as_str())
        .collect();
    assert_eq!(
        files,
        expected.keys().copied().collect::<Vec<_>>(),
        "the package's files"
    );
    for (path, e) in &c {
        assert_eq!(e.owner, "0/0", "{path} is not owned by root");
        if e.perms.starts_with('d') {
            assert_eq!(e.perms, "drwxr-xr-x", "directory {path}");
        } else {
            let want = format!("-{}", mode_string(expected[path.as_str()]));
            assert_eq!(e.perms, want, "mode of {path}");
        }
    }
}

#[test]
#[ignore = "needs target/debian/phonotaxis_*.deb: scripts/package builds it"]
fn the_packaged_files_are_the_source_tree_s() {
    let dir = tempfile::tempdir().expect("a temp dir");
    dpkg_deb(&["--extract", &deb_str(), dir.path().to_str().expect("UTF-8")]);
    for (pkg, src, _) in VERBATIM {
        assert!(
            same_as_source(dir.path(), pkg, src),
            "{pkg} differs from {src}: the .deb is stale; {BUILD_HINT}"
        );
    }
    // The packaged binary accepts the packaged configuration.
    let bin = dir.path().join("usr/bin/phonotaxis");
    let out = Command::new(&bin)
        .arg("check-config")
        .arg(dir.path().join("etc/phonotaxis/phonotaxis.toml"))
        .output()
        .expect("run the packaged binary");
    assert!(
        out.status.success(),
        "packaged check-config: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let version = Command::new(&bin)
        .arg("--version")
        .output()
        .expect("run the packaged binary");
    assert_eq!(
        String::from_utf8_lossy(&version.stdout).trim(),
        format!("phonotaxis {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
#[ignore = "needs target/debian/phonotaxis_*.deb: scripts/package builds it"]
fn control_fields_and_conffiles() {
    let deb = deb_str();
    let field = |f: &str| dpkg_deb(&["--field", &deb, f]).trim().to_owned();
    assert_eq!(field("Package"), "phonotaxis");
    assert_eq!(field("Version"), format!("{}-1", env!("CARGO_PKG_VERSION")));
    let depends = field("Depends");
    for d in ["libc6", "libasound2", "systemd"] {
        assert!(depends.contains(d), "Depends lacks {d}: {depends}");
    }
    let dir = tempfile::tempdir().expect("a temp dir");
    dpkg_deb(&["--control", &deb, dir.path().to_str().expect("UTF-8")]);
    let conffiles = std::fs::read_to_string(dir.path().join("conffiles")).expect("conffiles");
    assert_eq!(
        conffiles.lines().collect::<Vec<_>>(),
        [
            "/etc/phonotaxis/phonotaxis.toml",
            "/etc/udev/rules.d/70-phonotaxis.rules"
        ]
    );
}

fn script(dir: &Path, name: &str) -> String {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let syntax = Command::new("sh")
        .arg("-n")
        .arg(&path)
        .output()
        .expect("run sh -n");
    assert!(
        syntax.status.success(),
        "{name} is not valid sh: {}",
        String::from_utf8_lossy(&syntax.stderr)
    );
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&path).expect("stat").permissions().mode() & 0o777;
    assert_eq!(mode, 0o755, "{name} mode");
    text
}

#[test]
#[ignore = "needs target/debian/phonotaxis_*.deb: scripts/package builds it"]
fn maintainer_scripts_create_the_user_and_enable_nothing() {
    let dir = tempfile::tempdir().expect("a temp dir");
    dpkg_deb(&["--control", &deb_str(), dir.path().to_str().expect("UTF-8")]);
    let postinst = script(dir.path(), "postinst");
    // The user, from usr/lib/sysusers.d/phonotaxis.conf, before the chown.
    let run_sysusers = "systemd-sysusers ${DPKG_ROOT:+--root=\"$DPKG_ROOT\"} phonotaxis.conf";
    let sysusers = postinst
        .find(run_sysusers)
        .expect("postinst runs systemd-sysusers phonotaxis.conf");
    let chown = postinst
        .find("chown root:phonotaxis /etc/phonotaxis")
        .expect("postinst gives /etc/phonotaxis to the group");
    assert!(sysusers < chown, "the group must exist before the chown");
    assert!(postinst.contains("chmod 0775 /etc/phonotaxis"));
    assert!(postinst.contains("dpkg-statoverride --list /etc/phonotaxis"));
    // Not enabled (the "dont-enable" snippet only re-enables a unit the
    // admin had enabled) and not started on install.
    assert!(postinst.contains("deb-systemd-helper debian-installed phonotaxis.service"));
    for forbidden in [
        "deb-systemd-invoke start",
        "_dh_action=start",
        "systemctl enable",
        "systemctl start",
    ] {
        assert!(!postinst.contains(forbidden), "postinst has `{forbidden}`");
    }
    assert_eq!(postinst.matches("#DEBHELPER#").count(), 0);
    assert_eq!(postinst.matches(run_sysusers).count(), 1, "snippets once");
    // Removal stops the daemon (a stop ramps the wheels to zero).
    let prerm = script(dir.path(), "prerm");
    assert!(
        prerm.contains("deb-systemd-invoke stop phonotaxis.service"),
        "{prerm}"
    );
    let postrm = script(dir.path(), "postrm");
    assert!(postrm.contains("deb-systemd-helper purge phonotaxis.service"));
    assert!(postrm.contains("rmdir --ignore-fail-on-non-empty /etc/phonotaxis"));
}
