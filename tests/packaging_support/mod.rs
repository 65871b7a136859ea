//! Shared helpers for the package tests (`tests/packaging_deb.rs` on the
//! host, `tests/hil_systemd_package.rs` in the VM): where the .deb is and
//! which files it must hold.
//!
//! `scripts/package` (called by `scripts/test`) builds the .deb into cargo's
//! target dir, `debian/`. The tests that need it are `#[ignore]`d, so a plain
//! `cargo test` reports them as not run; when they are run and the .deb is
//! missing or stale they fail and say how to build it.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};

/// What to do when the .deb is missing or stale.
pub const BUILD_HINT: &str = "build it with scripts/package (scripts/test does)";

/// cargo's target dir, from this test executable's path
/// (`<target>/<profile>/deps/<test>-<hash>`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    exe.ancestors()
        .nth(3)
        .expect("the test executable lies in <target>/<profile>/deps")
        .to_path_buf()
}

/// The Debian architecture of the host this test was built for: the
/// package the host's tests check and the VM installs.
pub const HOST_DEB_ARCH: &str = if cfg!(target_arch = "aarch64") {
    "arm64"
} else {
    "amd64"
};

/// The newest `phonotaxis_*_<host arch>.deb` in `<target>/debian/` (or
/// `$PHONOTAXIS_DEB`), if any. Only the host's architecture: cargo-deb also
/// links a cross-built package (`--target`) into `<target>/debian/`, and
/// the newest .deb there may be the arm64 one.
pub fn find_deb() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("PHONOTAXIS_DEB") {
        return Some(PathBuf::from(p));
    }
    newest_deb(
        &target_dir().join("debian"),
        &format!("_{HOST_DEB_ARCH}.deb"),
    )
}

/// The newest `phonotaxis_*` file in `dir` whose name ends with `suffix`.
pub fn newest_deb(dir: &Path, suffix: &str) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name().is_some_and(|n| {
                let n = n.to_string_lossy();
                n.starts_with("phonotaxis_") && n.ends_with(suffix)
            })
        })
        .max_by_key(|p| p.metadata().and_then(|m| m.modified()).ok())
}

/// `dpkg-deb ARGS`' standard output; fails the test if it fails.
pub fn dpkg_deb(args: &[&str]) -> String {
    let out = std::process::Command::new("dpkg-deb")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run dpkg-deb ({e}): apt-get install dpkg"));
    assert!(
        out.status.success(),
        "dpkg-deb {args:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The .deb, or a failure that says how to build it.
pub fn deb() -> PathBuf {
    find_deb().unwrap_or_else(|| {
        panic!(
            "no phonotaxis_*.deb in {}: {BUILD_HINT}",
            target_dir().join("debian").display()
        )
    })
}

/// The source tree.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Files the package installs from the source tree verbatim:
/// (path in the package, path in the source tree, mode).
pub const VERBATIM: &[(&str, &str, u32)] = &[
    (
        "etc/phonotaxis/phonotaxis.toml",
        "config/phonotaxis.toml",
        0o644,
    ),
    (
        "etc/udev/rules.d/70-phonotaxis.rules",
        "udev/70-phonotaxis.rules",
        0o644,
    ),
    (
        "usr/share/phonotaxis/phonotaxis.dbc",
        "config/phonotaxis.dbc",
        0o644,
    ),
    (
        "usr/share/phonotaxis/odrive.dbc",
        "config/odrive.dbc",
        0o644,
    ),
    (
        "usr/lib/systemd/system/phonotaxis.service",
        "systemd/phonotaxis.service",
        0o644,
    ),
    (
        "usr/lib/systemd/system/phonotaxis-can@.service",
        "systemd/phonotaxis-can@.service",
        0o644,
    ),
    (
        "usr/lib/sysusers.d/phonotaxis.conf",
        "systemd/phonotaxis.sysusers",
        0o644,
    ),
    (
        "usr/share/doc/phonotaxis/examples/80-phonotaxis-can.network",
        "systemd/network/80-phonotaxis-can.network",
        0o644,
    ),
    (
        "usr/share/doc/phonotaxis/install.md",
        "docs/install.md",
        0o644,
    ),
    (
        "usr/share/doc/phonotaxis/can-protocol.md",
        "docs/can-protocol.md",
        0o644,
    ),
    ("usr/share/doc/phonotaxis/README.md", "README.md", 0o644),
];

/// Whether the installed (or extracted) file `root/pkg_path` has the same
/// bytes as the source tree's `src`.
pub fn same_as_source(root: &Path, pkg_path: &str, src: &str) -> bool {
    let a = std::fs::read(root.join(pkg_path));
    let b = std::fs::read(repo().join(src));
    matches!((a, b), (Ok(a), Ok(b)) if a == b)
}
