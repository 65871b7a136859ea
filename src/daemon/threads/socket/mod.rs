//! The control socket: a Unix stream socket, one JSON object per line each
//! way, served by a single-threaded tokio runtime that never touches the
//! fast path.
//!
//! Purpose: `status`, `start`/`stop`/`estop`, `get`/`set` tuning, `reload`,
//! `save`, `record` start/stop ([`recording`]) and a `subscribe` telemetry stream for `phonotaxis ctl` and any
//! other client (`socat`, scripts).
//!
//! Algorithm: the listener accepts up to `socket.max_clients` connections.
//! A connection beyond that (at most [`OVERFLOW_MAX`] of them at once) is
//! still read for [`OVERFLOW_DEADLINE`]: if its first line is `estop` or
//! `stop` it is obeyed and answered, anything else gets a one-line
//! `too_many_clients` error; then it is closed. So idle or hostile clients
//! holding every slot can never lock out an emergency stop. Each connection
//! has a reader (bytes → [`LineFramer`] → [`parse_request`] → [`Hub`]) and a
//! writer task fed by a bounded channel; every write has a deadline
//! (`socket.write_timeout_s`), and a client that does not read its replies
//! in time is dropped, reader and all. A client that sends no complete line
//! for `socket.idle_timeout_s` (unless subscribed) is dropped too, so a
//! slot is always freed by idle, slow and dropped clients. Telemetry lines
//! that do not fit the channel are dropped and counted, so a slow
//! subscriber can only lose its own lines.
//!
//! Binding replaces only a stale *socket* at the path (never a live one,
//! never another kind of file); a clean exit removes the socket file it
//! created.
//!
//! Invariants: malformed JSON, unknown commands, over-long lines, slow or
//! stuck clients and floods of clients each get a clear error or a
//! disconnect, and none of them affects the control loop: the only path from
//! here to the control thread is a bounded lock-free queue and a mailbox.
//! No file I/O runs on this runtime (see [`hub`]).

pub(crate) mod hub;
pub(crate) mod recording;
pub(crate) mod status;

use crate::config::SocketConfig;
use crate::daemon::logic::state::OperatorCommand;
use crate::daemon::threads::stats::Stats;
use crate::protocol::ctl::{LineFramer, Reply, Request, parse_request};
use hub::{Hub, HubError};
use serde_json::{Map, Value as Json, json};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{mpsc, watch};

/// Lines queued for one client before telemetry is dropped.
const WRITE_QUEUE: usize = 64;
/// Connections beyond `max_clients` read for a first `estop`/`stop` line
/// at once; more than that are refused at once.
pub(crate) const OVERFLOW_MAX: usize = 64;
/// How long a connection beyond `max_clients` may take to send its line.
pub(crate) const OVERFLOW_DEADLINE: Duration = Duration::from_secs(1);

/// Why the socket could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SocketError {
    /// Binding, permissions or the parent directory failed.
    #[error("control socket {path}: {what}: {source}")]
    Setup {
        /// The socket path.
        path: String,
        /// The step that failed.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Another daemon answers on the path.
    #[error("control socket {0} is in use by a running daemon")]
    InUse(String),
    /// Something other than a socket is at the path.
    #[error("control socket {0}: the path exists and is not a socket; refusing to remove it")]
    NotASocket(String),
}

/// The socket file a [`bind`] created, removed again by [`SocketFile::remove`]
/// if it is still that very file.
#[derive(Debug)]
pub(crate) struct SocketFile {
    path: std::path::PathBuf,
    dev_ino: Option<(u64, u64)>,
}

impl SocketFile {
    /// Removes the socket file, unless another one has replaced it.
    pub(crate) fn remove(&self) {
        use std::os::unix::fs::MetadataExt as _;
        if let Ok(m) = std::fs::symlink_metadata(&self.path) {
            if Some((m.dev(), m.ino())) == self.dev_ino {
                let _ = std::fs::remove_file(&self.path);
            }
        }
    }
}

/// Binds the socket at `cfg.path` with `cfg.mode`, replacing a stale socket
/// file left by a crashed daemon (but never a live one, and never a file
/// that is not a socket).
pub(crate) fn bind(cfg: &SocketConfig) -> Result<(UnixListener, SocketFile), SocketError> {
    use std::os::unix::fs::{FileTypeExt as _, MetadataExt as _};
    let path = Path::new(&cfg.path);
    let err = |what, source| SocketError::Setup {
        path: cfg.path.clone(),
        what,
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| err("create directory", e))?;
    }
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_socket() => {
            return Err(SocketError::NotASocket(cfg.path.clone()));
        }
        Ok(_) => {
            if std::os::unix::net::UnixStream::connect(path).is_ok() {
                return Err(SocketError::InUse(cfg.path.clone()));
            }
            std::fs::remove_file(path).map_err(|e| err("remove stale socket", e))?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(err("inspect the path", e)),
    }
    let listener = UnixListener::bind(path).map_err(|e| err("bind", e))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(cfg.mode))
        .map_err(|e| err("set mode", e))?;
    let dev_ino = std::fs::symlink_metadata(path)
        .ok()
        .map(|m| (m.dev(), m.ino()));
    Ok((
        listener,
        SocketFile {
            path: path.to_path_buf(),
            dev_ino,
        },
    ))
}

/// Decrements a connection counter when the connection ends, however.
struct Slot(Arc<AtomicUsize>);

impl Slot {
    fn take(n: &Arc<AtomicUsize>) -> Slot {
        n.fetch_add(1, Ordering::Relaxed);
        Slot(Arc::clone(n))
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Serves until `shutdown` turns true and every admitted connection has
/// closed (each answers the request in hand first).
pub(crate) async fn serve(
    listener: UnixListener,
    hub: Arc<Hub>,
    stats: Arc<Stats>,
    cfg: SocketConfig,
    rate_hz: f64,
    mut shutdown: watch::Receiver<bool>,
) {
    let active = Arc::new(AtomicUsize::new(0));
    let overflow = Arc::new(AtomicUsize::new(0));
    let write_timeout = Duration::from_secs_f64(cfg.write_timeout_s);
    let idle_timeout = Duration::from_secs_f64(cfg.idle_timeout_s);
    loop {
        let stream = tokio::select! {
            r = listener.accept() => match r {
                Ok((s, _)) => s,
                Err(_) => {
                    // EMFILE and friends: back off instead of spinning.
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = shutdown.changed() => break,
        };
        let conn = Connection {
            hub: Arc::clone(&hub),
            stats: Arc::clone(&stats),
            write_timeout,
            idle_timeout,
            rate_hz,
        };
        if active.load(Ordering::Relaxed) >= cfg.max_clients as usize {
            stats.socket.refused.inc();
            let line = Reply::error_with_code(
                format!(
                    "too many clients (at most {}); estop and stop are still accepted",
                    cfg.max_clients
                ),
                "too_many_clients",
            )
            .to_line();
            if overflow.load(Ordering::Relaxed) >= OVERFLOW_MAX {
                tokio::spawn(async move {
                    let mut s = stream;
                    let _ = tokio::time::timeout(write_timeout, s.write_all(line.as_bytes())).await;
                });
            } else {
                let slot = Slot::take(&overflow);
                tokio::spawn(async move {
                    conn.overflow(stream, line).await;
                    drop(slot);
                });
            }
            continue;
        }
        stats.socket.connections.inc();
        let slot = Slot::take(&active);
        let shutdown = shutdown.clone();
        tokio::spawn(async move {
            conn.run(stream, shutdown).await;
            drop(slot);
        });
    }
    // Each connection finishes the request in hand (its reply may come
    // from the control thread's very last tick: an estop that ended the
    // shutdown ramp), flushes and closes. The caller bounds this wait.
    while active.load(Ordering::Relaxed) > 0 {
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}

struct Connection {
    hub: Arc<Hub>,
    stats: Arc<Stats>,
    write_timeout: Duration,
    idle_timeout: Duration,
    rate_hz: f64,
}

impl Connection {
    /// A connection beyond `max_clients`: obeys a first `estop` or `stop`
    /// line, refuses anything else (or nothing) with `refusal`, closes.
    async fn overflow(self, stream: UnixStream, refusal: String) {
        let (mut rd, mut wr) = stream.into_split();
        let mut framer = LineFramer::new();
        let mut buf = vec![0u8; 1024];
        let first = tokio::time::timeout(OVERFLOW_DEADLINE, async {
            loop {
                let n = match rd.read(&mut buf).await {
                    Ok(0) | Err(_) => return None,
                    Ok(n) => n,
                };
                let mut input = &buf[..n];
                if let Some(line) = framer.next_line(&mut input) {
                    return Some(line.ok().and_then(|l| parse_request(l).ok()));
                }
            }
        })
        .await;
        let line = match first {
            Ok(Some(Some(req @ (Request::Estop | Request::Stop)))) => {
                self.handle(req).await.to_line()
            }
            Ok(None) => return,
            _ => refusal,
        };
        let _ = tokio::time::timeout(self.write_timeout, wr.write_all(line.as_bytes())).await;
    }

    async fn run(self, stream: UnixStream, mut shutdown: watch::Receiver<bool>) {
        let (mut rd, mut wr) = stream.into_split();
        let (tx, mut rx) = mpsc::channel::<String>(WRITE_QUEUE);
        let stats = Arc::clone(&self.stats);
        let timeout = self.write_timeout;
        let mut writer = tokio::spawn(async move {
            while let Some(line) = rx.recv().await {
                match tokio::time::timeout(timeout, wr.write_all(line.as_bytes())).await {
                    Ok(Ok(())) => {}
                    Ok(Err(_)) => return,
                    Err(_) => {
                        stats.socket.slow_clients.inc();
                        return;
                    }
                }
            }
        });
        let mut framer = LineFramer::new();
        let mut buf = vec![0u8; 8192];
        let mut telemetry: Option<tokio::task::JoinHandle<()>> = None;
        let mut writer_done = false;
        let mut idle_until = tokio::time::Instant::now() + self.idle_timeout;
        'conn: loop {
            let idle = tokio::time::sleep_until(idle_until);
            let n = tokio::select! {
                r = rd.read(&mut buf) => match r {
                    Ok(0) | Err(_) => break,
                    Ok(n) => n,
                },
                // A writer that gave up (client not reading) ends the
                // connection, so its slot is freed.
                _ = &mut writer => {
                    writer_done = true;
                    break;
                }
                () = idle, if telemetry.is_none() => {
                    self.stats.socket.idle_dropped.inc();
                    break;
                }
                _ = shutdown.changed() => break,
            };
            let mut input = &buf[..n];
            while let Some(line) = framer.next_line(&mut input) {
                idle_until = tokio::time::Instant::now() + self.idle_timeout;
                let reply = match line {
                    Err(e) => {
                        self.stats.socket.lines_too_long.inc();
                        Reply::error_with_code(e.to_string(), "line_too_long")
                    }
                    Ok(line) if line.iter().all(u8::is_ascii_whitespace) => continue,
                    Ok(line) => match parse_request(line) {
                        Err(e) => {
                            self.stats.socket.bad_requests.inc();
                            Reply::from_request_error(&e)
                        }
                        Ok(Request::Subscribe { rate_hz }) => {
                            if let Some(t) = telemetry.take() {
                                t.abort();
                            }
                            telemetry = Some(self.spawn_telemetry(tx.clone(), rate_hz));
                            let mut m = Map::new();
                            m.insert("subscribed".into(), json!(true));
                            m.insert("rate_hz".into(), json!(rate_hz));
                            Reply::ok(m)
                        }
                        Ok(Request::Unsubscribe) => {
                            if let Some(t) = telemetry.take() {
                                t.abort();
                            }
                            Reply::ok_empty()
                        }
                        Ok(req) => self.handle(req).await,
                    },
                };
                // A reply waits for room (bounded by the write deadline); a
                // client that stops reading is dropped by the writer.
                if tx.send(reply.to_line()).await.is_err() {
                    break 'conn;
                }
            }
        }
        if let Some(t) = telemetry {
            t.abort();
        }
        drop(tx);
        if !writer_done {
            // Flush what is queued (each write has its deadline).
            let _ = writer.await;
        }
    }

    fn spawn_telemetry(
        &self,
        tx: mpsc::Sender<String>,
        rate_hz: f64,
    ) -> tokio::task::JoinHandle<()> {
        let hub = Arc::clone(&self.hub);
        let stats = Arc::clone(&self.stats);
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        tokio::spawn(async move {
            let mut every = tokio::time::interval(period);
            every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            loop {
                every.tick().await;
                let line =
                    Reply::event("telemetry", status::telemetry_json(&hub.status())).to_line();
                match tx.try_send(line) {
                    Ok(()) => {}
                    Err(mpsc::error::TrySendError::Full(_)) => stats.socket.telemetry_dropped.inc(),
                    Err(mpsc::error::TrySendError::Closed(_)) => return,
                }
            }
        })
    }

    async fn handle(&self, req: Request) -> Reply {
        let hub = &self.hub;
        let result: Result<Map<String, Json>, HubError> = match req {
            Request::Status => Ok(status::status_json(
                &hub.status(),
                &self.stats,
                self.rate_hz,
                hub.uptime_s(),
            )),
            Request::Start => hub.command(OperatorCommand::Start).await.map(state_map),
            Request::Stop => hub.command(OperatorCommand::Stop).await.map(state_map),
            Request::Estop => hub.command(OperatorCommand::EStop).await.map(state_map),
            Request::Get { key } => hub.get(&key).map(|v| {
                let mut m = Map::new();
                m.insert("key".into(), json!(key));
                m.insert("value".into(), v);
                m
            }),
            Request::Set { key, value } => hub.set(&key, value.to_json()).map(|v| {
                let mut m = Map::new();
                m.insert("key".into(), json!(key));
                m.insert("value".into(), v);
                m
            }),
            Request::Reload => hub.reload().await.map(|r| {
                let mut m = Map::new();
                m.insert("applied".into(), json!(r.applied));
                m.insert("need_restart".into(), json!(r.need_restart));
                m
            }),
            Request::Save => hub.save().await.map(|(n, path)| {
                let mut m = Map::new();
                m.insert("keys_written".into(), json!(n));
                m.insert("path".into(), json!(path_str(&path)));
                m
            }),
            Request::RecordStart { name } => hub.record_start(&name).await.map(|p| {
                let mut m = Map::new();
                m.insert("recording".into(), json!(true));
                m.insert("path".into(), json!(path_str(&p)));
                m
            }),
            Request::RecordStop => hub.record_stop().await.map(|p| {
                let mut m = Map::new();
                m.insert("recording".into(), json!(false));
                m.insert("path".into(), json!(p));
                m
            }),
            // Handled by the connection itself.
            Request::Subscribe { .. } | Request::Unsubscribe => Ok(Map::new()),
        };
        match result {
            Ok(m) => Reply::ok(m),
            Err(e) => Reply::error(e.to_string()),
        }
    }
}

fn state_map(s: crate::daemon::logic::state::RunState) -> Map<String, Json> {
    let mut m = Map::new();
    m.insert("state".into(), json!(s.name()));
    m
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}
