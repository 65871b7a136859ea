//! systemd's notify protocol (sd_notify) without libsystemd.
//!
//! Purpose: `Type=notify` services tell systemd when they are ready
//! (`READY=1`), what they are doing (`STATUS=…`), that they are alive
//! (`WATCHDOG=1`, sent by the control loop itself so a stuck loop is caught)
//! and that they are stopping (`STOPPING=1`).
//!
//! Algorithm: one datagram per message to the AF_UNIX socket named by
//! `$NOTIFY_SOCKET` (a path, or `@name` for the abstract namespace). The
//! watchdog interval comes from `$WATCHDOG_USEC` (and `$WATCHDOG_PID`, which
//! must be ours); we ping at half of it.
//!
//! Invariants: outside systemd (no `$NOTIFY_SOCKET`) every call is a no-op.
//! The socket is opened once at start-up; `send` performs one non-blocking
//! `send` syscall and no allocation, so the control thread may call it.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// A connection to systemd's notify socket, or nothing outside systemd.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<UnixDatagram>,
    watchdog: Option<Duration>,
}

/// Why the notify socket could not be set up.
#[derive(Debug, thiserror::Error)]
pub(crate) enum NotifyError {
    /// `$NOTIFY_SOCKET` is set but cannot be connected.
    #[error("cannot connect to NOTIFY_SOCKET {path}: {source}")]
    Connect {
        /// The socket named by the environment.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
}

impl Notifier {
    /// A notifier that never sends (tests, and runs outside systemd).
    pub fn disabled() -> Self {
        Notifier {
            socket: None,
            watchdog: None,
        }
    }

    /// Connects to `$NOTIFY_SOCKET` if set and reads the watchdog interval.
    pub(crate) fn from_env() -> Result<Self, NotifyError> {
        let Some(path) = std::env::var_os("NOTIFY_SOCKET") else {
            return Ok(Self::disabled());
        };
        let path_str = path.to_string_lossy().into_owned();
        let socket = UnixDatagram::unbound().and_then(|s| {
            connect(&s, &path_str)?;
            s.set_nonblocking(true)?;
            Ok(s)
        });
        let socket = socket.map_err(|source| NotifyError::Connect {
            path: path_str,
            source,
        })?;
        let watchdog = watchdog_from(
            std::env::var("WATCHDOG_USEC").ok().as_deref(),
            std::env::var("WATCHDOG_PID").ok().as_deref(),
            std::process::id(),
        );
        Ok(Notifier {
            socket: Some(socket),
            watchdog,
        })
    }

    /// The interval at which `WATCHDOG=1` must be sent (half of systemd's
    /// `WatchdogSec`), when the watchdog is armed for this process.
    pub(crate) fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog.map(|d| d / 2)
    }

    /// Whether messages go anywhere.
    pub(crate) fn is_enabled(&self) -> bool {
        self.socket.is_some()
    }

    /// Sends one raw message such as `READY=1`. Errors are ignored: systemd
    /// going away must not take the robot down.
    pub(crate) fn send(&self, msg: &str) {
        if let Some(s) = &self.socket {
            let _ = s.send(msg.as_bytes());
        }
    }

    /// `READY=1`.
    pub(crate) fn ready(&self) {
        self.send("READY=1");
    }

    /// `WATCHDOG=1`.
    pub(crate) fn watchdog(&self) {
        self.send("WATCHDOG=1");
    }

    /// `STOPPING=1`.
    pub(crate) fn stopping(&self) {
        self.send("STOPPING=1");
    }

    /// `STATUS=…` (one line).
    pub(crate) fn status(&self, text: &str) {
        if self.socket.is_some() {
            let line: String = text.chars().filter(|&c| c != '\n').collect();
            self.send(&format!("STATUS={line}"));
        }
    }
}

fn connect(s: &UnixDatagram, path: &str) -> std::io::Result<()> {
    if let Some(name) = path.strip_prefix('@') {
        use std::os::linux::net::SocketAddrExt;
        let addr = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())?;
        s.connect_addr(&addr)
    } else {
        s.connect(path)
    }
}

/// The watchdog interval from `WATCHDOG_USEC`/`WATCHDOG_PID`, if it is for
/// process `pid`.
fn watchdog_from(usec: Option<&str>, wpid: Option<&str>, pid: u32) -> Option<Duration> {
    let usec: u64 = usec?.trim().parse().ok().filter(|&u| u > 0)?;
    if let Some(w) = wpid {
        if w.trim().parse::<u32>().ok()? != pid {
            return None;
        }
    }
    Some(Duration::from_micros(usec))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_env_parsing() {
        assert_eq!(
            watchdog_from(Some("2000000"), None, 7),
            Some(Duration::from_secs(2))
        );
        assert_eq!(
            watchdog_from(Some("2000000"), Some("7"), 7),
            Some(Duration::from_secs(2))
        );
        assert_eq!(watchdog_from(Some("2000000"), Some("8"), 7), None);
        assert_eq!(watchdog_from(Some("0"), None, 7), None);
        assert_eq!(watchdog_from(Some("x"), None, 7), None);
        assert_eq!(watchdog_from(None, None, 7), None);
    }

    #[test]
    fn messages_reach_the_socket() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let server = UnixDatagram::bind(&path).unwrap();
        let client = UnixDatagram::unbound().unwrap();
        connect(&client, path.to_str().unwrap()).unwrap();
        let n = Notifier {
            socket: Some(client),
            watchdog: Some(Duration::from_secs(4)),
        };
        n.ready();
        n.status("tracking\nsource");
        let mut buf = [0u8; 64];
        let k = server.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"READY=1");
        let k = server.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"STATUS=trackingsource");
        assert_eq!(n.watchdog_interval(), Some(Duration::from_secs(2)));
        // A disabled notifier is silent and harmless.
        Notifier::disabled().ready();
    }
}
