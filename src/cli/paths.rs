//! Where the daemon's files are by default, for the daemon and `ctl` alike.

use std::path::{Path, PathBuf};

/// The system-wide configuration file (the Debian package's conffile).
pub(crate) const SYSTEM_CONFIG: &str = "/etc/phonotaxis/phonotaxis.toml";

/// A per-user socket path for daemons run without root (`run --sim`):
/// `$XDG_RUNTIME_DIR/phonotaxis/control.sock`, else
/// `/tmp/phonotaxis-$UID/control.sock`.
pub(crate) fn user_socket() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => Path::new(&d).join("phonotaxis/control.sock"),
        // SAFETY: getuid has no preconditions and cannot fail.
        _ => PathBuf::from(format!("/tmp/phonotaxis-{}/control.sock", unsafe {
            libc::getuid()
        })),
    }
}

/// The configuration file to use: the one given, else the system file when
/// it exists, else none (the caller then uses `Config::shipped()`).
pub(crate) fn config_file(given: Option<&Path>) -> Option<PathBuf> {
    match given {
        Some(p) => Some(p.to_path_buf()),
        None => Some(PathBuf::from(SYSTEM_CONFIG)).filter(|p| p.exists()),
    }
}
