//! The arm64 Debian package against the amd64 one: the same
//! files with the same owners and modes, the same conffiles, maintainer
//! scripts and unit, the library dependencies of the arm64 binary, and an
//! aarch64 binary that runs (in qemu-aarch64) on the packaged config.
//!
//! Needs both packages — `scripts/package` (amd64, target/debian/) and
//! `scripts/package --arch arm64` (target/aarch64-unknown-linux-gnu/debian/;
//! or `$PHONOTAXIS_DEB_ARM64`) — so the tests are ignored; scripts/test-arm64
//! builds the arm64 one and runs them with `--ignored` after scripts/test
//! built the amd64 one.

mod packaging_support;

use packaging_support::{BUILD_HINT, deb, dpkg_deb, newest_deb, target_dir};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const IGNORED: &str = "needs both .debs: scripts/package and scripts/package --arch arm64";

/// The newest `phonotaxis_*_arm64.deb`.
fn arm64_deb() -> PathBuf {
    if let Some(p) = std::env::var_os("PHONOTAXIS_DEB_ARM64") {
        return PathBuf::from(p);
    }
    let dir = target_dir().join("aarch64-unknown-linux-gnu/debian");
    newest_deb(&dir, "_arm64.deb").unwrap_or_else(|| {
        panic!(
            "no phonotaxis_*_arm64.deb in {}: scripts/package --arch arm64 builds it",
            dir.display()
        )
    })
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `dpkg-deb --contents` as path → (mode string, owner), sizes left out.
fn contents(deb: &Path) -> BTreeMap<String, (String, String)> {
    dpkg_deb(&["--contents", s(deb)])
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let path = f.get(5)?.trim_start_matches("./").trim_end_matches('/');
            Some((path.to_owned(), (f[0].to_owned(), f[1].to_owned())))
        })
        .filter(|(p, _)| !p.is_empty())
        .collect()
}

fn field(deb: &Path, name: &str) -> String {
    dpkg_deb(&["--field", s(deb), name]).trim().to_owned()
}

/// The package names of a Depends field, version constraints left out.
fn names(depends: &str) -> Vec<String> {
    let mut v: Vec<String> = depends
        .split(',')
        .map(|d| d.split_whitespace().next().unwrap_or("").to_owned())
        .collect();
    v.sort();
    v
}

#[test]
#[ignore = "needs both .debs: scripts/package and scripts/package --arch arm64"]
fn arm64_deb_has_the_amd64_files_modes_and_owners() {
    let _ = IGNORED;
    let (amd, arm) = (deb(), arm64_deb());
    assert!(
        arm.file_name().is_some_and(|n| n
            .to_string_lossy()
            .ends_with(&format!("{}-1_arm64.deb", env!("CARGO_PKG_VERSION")))),
        "{}",
        arm.display()
    );
    let (a, b) = (contents(&amd), contents(&arm));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the two packages' file lists ({BUILD_HINT})"
    );
    assert_eq!(a, b, "owners and modes");
    assert!(b.contains_key("usr/bin/phonotaxis"));
    assert!(b.contains_key("usr/lib/systemd/system/phonotaxis.service"));
}

#[test]
#[ignore = "needs both .debs: scripts/package and scripts/package --arch arm64"]
fn arm64_deb_control_fields_and_library_dependencies() {
    let (amd, arm) = (deb(), arm64_deb());
    assert_eq!(field(&arm, "Architecture"), "arm64");
    assert_eq!(field(&amd, "Architecture"), "amd64");
    for f in [
        "Package",
        "Version",
        "Recommends",
        "Suggests",
        "Section",
        "Priority",
    ] {
        assert_eq!(field(&arm, f), field(&amd, f), "{f}");
    }
    let depends = field(&arm, "Depends");
    // dpkg-shlibdeps resolved the target's libraries to the arm64 archive's
    // packages, not to the cross toolchain's (libc6-arm64-cross).
    assert!(!depends.contains("cross"), "{depends}");
    assert_eq!(
        names(&depends),
        names(&field(&amd, "Depends")),
        "the same packages as amd64: {depends}"
    );
    for d in ["libc6 (>=", "libasound2 (>=", "systemd"] {
        assert!(depends.contains(d), "Depends lacks {d}: {depends}");
    }
}

#[test]
#[ignore = "needs both .debs: scripts/package and scripts/package --arch arm64"]
fn arm64_deb_ships_the_same_scripts_unit_and_an_aarch64_binary() {
    let (amd, arm) = (deb(), arm64_deb());
    let (ca, cb) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    dpkg_deb(&["--control", s(&amd), s(ca.path())]);
    dpkg_deb(&["--control", s(&arm), s(cb.path())]);
    for f in ["conffiles", "postinst", "prerm", "postrm"] {
        let x = std::fs::read(ca.path().join(f)).unwrap_or_else(|e| panic!("amd64 {f}: {e}"));
        let y = std::fs::read(cb.path().join(f)).unwrap_or_else(|e| panic!("arm64 {f}: {e}"));
        assert_eq!(x, y, "{f} differs between the packages");
    }
    let (xa, xb) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    dpkg_deb(&["--extract", s(&amd), s(xa.path())]);
    dpkg_deb(&["--extract", s(&arm), s(xb.path())]);
    for (path, (mode, _)) in contents(&arm) {
        if mode.starts_with('d') || path == "usr/bin/phonotaxis" {
            continue;
        }
        let x = std::fs::read(xa.path().join(&path)).expect("amd64 file");
        let y = std::fs::read(xb.path().join(&path)).expect("arm64 file");
        assert!(x == y, "{path} differs between the packages");
    }
    let bin = xb.path().join("usr/bin/phonotaxis");
    let elf = std::fs::read(&bin).expect("the packaged binary");
    // ELF, 64-bit, little-endian, e_machine EM_AARCH64 (183).
    assert_eq!(&elf[..6], b"\x7fELF\x02\x01");
    assert_eq!(u16::from_le_bytes([elf[18], elf[19]]), 183, "e_machine");
    let run = |args: &[&str]| {
        Command::new("qemu-aarch64")
            .arg(&bin)
            .args(args)
            .output()
            .expect("qemu-aarch64 (scripts/setup --cross arm64)")
    };
    let conf = xb.path().join("etc/phonotaxis/phonotaxis.toml");
    let out = run(&["check-config", s(&conf)]);
    assert!(
        out.status.success(),
        "packaged check-config: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run(&["--version"]);
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("phonotaxis {}", env!("CARGO_PKG_VERSION"))
    );
}
