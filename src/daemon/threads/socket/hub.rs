//! The socket thread's view of the daemon: the live configuration, the
//! command queue to the control thread, and the newest status.
//!
//! Purpose: every control-socket connection talks to one `Hub`. Commands go
//! to the control thread through a lock-free queue and come back as replies
//! routed by id; tuning builds a new validated configuration here (off the
//! real-time path) and posts the control thread's part through its mailbox,
//! to be swapped in at the next tick boundary.
//!
//! Algorithm:
//! - `reload` compares the file with what the file said when it was last
//!   read (or saved), not with the running configuration, so command-line
//!   overrides (`--autostart`, `--socket`) and the simulator's calibration
//!   survive it. Changed keys of the live sections are applied (the whole
//!   new configuration validated first); changed keys elsewhere, and
//!   `[robot]` geometry, are only reported in `need_restart` and keep their
//!   running values, so the reply, `get` and the control thread agree. A
//!   file with no settings at all is refused.
//! - `set` records its key as tuned; `save` writes only tuned keys, so an
//!   edit of the file that was not reloaded and the command-line overrides
//!   are never written back.
//! - File reads and writes run on tokio's blocking pool under a deadline,
//!   one at a time; the socket runtime keeps serving `estop` meanwhile.
//! - Ordinary commands may fill at most half of the command queue; `estop`
//!   never waits for that and retries a full queue until its deadline.
//!
//! Invariants: the hub's lock is only taken by tasks of the socket thread's
//! runtime and never held across an `.await` or any file I/O, so it can
//! neither deadlock nor delay the control loop, which never takes it.

use super::recording::{Recording, RecordingError};
use crate::clock::{Clock, Time};
use crate::config::Config;
use crate::daemon::logic::control::{ControlStatus, CoreConfig};
use crate::daemon::logic::state::{OperatorCommand, RunState};
use crate::daemon::logic::tuning::{self, Change, TuneError};
use crate::daemon::threads::control_loop::{CommandMsg, ReplyMsg};
use crate::localize::{LocalizeError, Localizer};
use crate::rt::{latest, mailbox};
use serde_json::Value as Json;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::oneshot;

/// How long a command waits for the control thread's answer.
pub(crate) const COMMAND_TIMEOUT: Duration = Duration::from_secs(1);
/// How long `reload` or `save` waits for the file system.
pub(crate) const FILE_IO_TIMEOUT: Duration = Duration::from_secs(10);
/// Commands other than `estop` in flight at once (the queue holds 16).
pub(crate) const ORDINARY_COMMANDS_IN_FLIGHT: usize = 8;

/// Why a command or a tuning request failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum HubError {
    /// The control thread refused the command.
    #[error("{0}")]
    Refused(#[from] crate::daemon::logic::state::Refused),
    /// The control thread did not answer in time.
    #[error("control loop did not answer within {0:?}")]
    Timeout(Duration),
    /// The command queue is full (many commands at once).
    #[error("busy: too many commands in flight, try again")]
    Busy,
    /// The daemon is shutting down: nothing may arm the wheels.
    #[error("the daemon is shutting down; only stop and estop are accepted")]
    ShuttingDown,
    /// A tuning request failed.
    #[error(transparent)]
    Tune(#[from] TuneError),
    /// `reload` could not use the file.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// `reload` found a file without a single setting.
    #[error(
        "refusing to reload {0}: it holds no settings at all (it would reset \
         everything to the defaults); the old configuration stays"
    )]
    EmptyFile(String),
    /// `save` failed.
    #[error(transparent)]
    Save(#[from] tuning::SaveError),
    /// The file system did not answer in time.
    #[error("the config file did not answer within {0:?}; nothing was changed")]
    FileTimeout(Duration),
    /// The task reading or writing the file failed.
    #[error("the config file task failed; nothing was changed")]
    FileTask,
    /// There is no config file to reload or save to.
    #[error("the daemon was started without a config file")]
    NoFile,
    /// The new configuration cannot drive the controller.
    #[error("{0}")]
    Pilot(#[from] crate::pilot::PilotError),
    /// The new configuration cannot drive the localizer.
    #[error("{0}")]
    Localizer(#[from] LocalizeError),
    /// `record start` or `record stop` failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The daemon has no recorder.
    #[error("this daemon has no recorder")]
    NoRecorder,
}

struct Inner {
    /// What runs.
    config: Config,
    /// What the file said at start: `need_restart` is measured from it.
    boot_file: Config,
    /// What the file said when it was last read or saved: `reload` applies
    /// what changed since.
    file_config: Config,
    /// Keys changed by `set` and not yet saved or reloaded.
    tuned: BTreeSet<String>,
    config_path: Option<PathBuf>,
    commands: rtrb::Producer<CommandMsg>,
    waiting: HashMap<u64, oneshot::Sender<ReplyMsg>>,
    next_id: u64,
    core_config: mailbox::Poster<CoreConfig>,
    localizer: mailbox::Poster<Localizer>,
    status: latest::Reader<ControlStatus>,
}

/// Shared by every connection of the control socket.
pub struct Hub {
    inner: Mutex<Inner>,
    clock: Arc<dyn Clock>,
    started: Time,
    /// One `reload` or `save` at a time.
    file_ops: tokio::sync::Mutex<()>,
    /// Room in the command queue for commands other than `estop`.
    ordinary: tokio::sync::Semaphore,
    shutting_down: AtomicBool,
    /// `record start/stop` and the configuration changes it records.
    recording: Option<Recording>,
    /// Told each time a command is sent: the reply pump polls the control
    /// thread's reply queue only while a command waits for its answer.
    commands_sent: tokio::sync::Notify,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

/// What `reload` changed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ReloadReport {
    /// Keys applied now.
    pub applied: Vec<String>,
    /// Keys whose value in the file differs from the one running since the
    /// start; they only take effect after a restart.
    pub need_restart: Vec<String>,
}

/// The hub's ends of the queues to the control thread (and the localizer's
/// mailbox), made when the threads start.
pub(crate) struct ControlEnds {
    /// Operator commands to the control thread.
    pub(crate) commands: rtrb::Producer<CommandMsg>,
    /// A new controller configuration (`set`, `reload`).
    pub(crate) core_config: mailbox::Poster<CoreConfig>,
    /// A new localizer (a `set` of a `[localizer]` key).
    pub(crate) localizer: mailbox::Poster<Localizer>,
    /// The control thread's latest status.
    pub(crate) status: latest::Reader<ControlStatus>,
}

impl Hub {
    /// A hub over the control thread's queues. `config` is what runs (with
    /// command-line overrides); `file_config` is what the file at
    /// `config_path` says (without them).
    pub(crate) fn new(
        config: Config,
        file_config: Config,
        config_path: Option<PathBuf>,
        ends: ControlEnds,
        clock: Arc<dyn Clock>,
    ) -> Hub {
        let ControlEnds {
            commands,
            core_config,
            localizer,
            status,
        } = ends;
        let started = clock.now();
        Hub {
            inner: Mutex::new(Inner {
                config,
                boot_file: file_config.clone(),
                file_config,
                tuned: BTreeSet::new(),
                config_path,
                commands,
                waiting: HashMap::new(),
                next_id: 1,
                core_config,
                localizer,
                status,
            }),
            clock,
            started,
            file_ops: tokio::sync::Mutex::new(()),
            ordinary: tokio::sync::Semaphore::new(ORDINARY_COMMANDS_IN_FLIGHT),
            shutting_down: AtomicBool::new(false),
            recording: None,
            commands_sent: tokio::sync::Notify::new(),
        }
    }

    /// The hub with `record start/stop`; every applied `set` and `reload`
    /// is recorded as a configuration change.
    pub(crate) fn with_recording(mut self, r: Recording) -> Hub {
        self.recording = Some(r);
        self
    }

    /// `record start {name}`: the file's path.
    pub(crate) async fn record_start(&self, name: &str) -> Result<PathBuf, HubError> {
        let r = self.recording.as_ref().ok_or(HubError::NoRecorder)?;
        let config = serde_json::to_string(&self.config()).unwrap_or_default();
        Ok(r.start(name, config).await?)
    }

    /// `record stop`: the finished file's path.
    pub(crate) async fn record_stop(&self) -> Result<String, HubError> {
        let r = self.recording.as_ref().ok_or(HubError::NoRecorder)?;
        Ok(r.stop().await?)
    }

    /// Hands the running configuration to the recorder.
    fn record_config(&self, running: &Config) {
        if let Some(r) = &self.recording {
            r.config_changed(|| serde_json::to_string(running).ok());
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Seconds since the daemon started.
    pub(crate) fn uptime_s(&self) -> f64 {
        self.clock.now().secs_since(self.started)
    }

    /// The newest status of the control thread.
    pub(crate) fn status(&self) -> ControlStatus {
        self.lock().status.read()
    }

    /// A copy of the live configuration.
    pub(crate) fn config(&self) -> Config {
        self.lock().config.clone()
    }

    /// From now on `start` is refused (the shutdown ramp runs).
    pub(crate) fn begin_shutdown(&self) {
        self.shutting_down.store(true, Ordering::SeqCst);
    }

    /// Routes one reply of the control thread to its waiting command.
    pub(crate) fn deliver(&self, reply: ReplyMsg) {
        if let Some(tx) = self.lock().waiting.remove(&reply.id) {
            let _ = tx.send(reply);
        }
    }

    /// Whether a command waits for the control thread's reply.
    pub(crate) fn awaiting_replies(&self) -> bool {
        !self.lock().waiting.is_empty()
    }

    /// Resolves when a command has been sent since the last call returned
    /// (`Notify` keeps the one permit when nobody waits, so a command sent
    /// between a check of [`Self::awaiting_replies`] and this wait is not
    /// missed).
    pub(crate) async fn command_sent(&self) {
        self.commands_sent.notified().await;
    }

    /// Sends a command to the control thread and waits for its answer.
    pub(crate) async fn command(&self, cmd: OperatorCommand) -> Result<RunState, HubError> {
        if cmd == OperatorCommand::Start && self.shutting_down.load(Ordering::SeqCst) {
            return Err(HubError::ShuttingDown);
        }
        let deadline = tokio::time::Instant::now() + COMMAND_TIMEOUT;
        // `estop` never queues behind other commands for room.
        let _permit = if cmd == OperatorCommand::EStop {
            None
        } else {
            match tokio::time::timeout_at(deadline, self.ordinary.acquire()).await {
                Ok(Ok(p)) => Some(p),
                _ => return Err(HubError::Busy),
            }
        };
        let (tx, rx) = oneshot::channel();
        let mut tx = Some(tx);
        let id = loop {
            {
                let mut g = self.lock();
                let id = g.next_id;
                g.next_id += 1;
                if g.commands.push(CommandMsg { id, cmd }).is_ok() {
                    if let Some(tx) = tx.take() {
                        g.waiting.insert(id, tx);
                    }
                    drop(g);
                    self.commands_sent.notify_one();
                    break id;
                }
            }
            if cmd != OperatorCommand::EStop || tokio::time::Instant::now() >= deadline {
                return Err(HubError::Busy);
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        };
        match tokio::time::timeout_at(deadline, rx).await {
            Ok(Ok(reply)) => Ok(reply.result?),
            _ => {
                self.lock().waiting.remove(&id);
                Err(HubError::Timeout(COMMAND_TIMEOUT))
            }
        }
    }

    /// `get {key}`.
    pub(crate) fn get(&self, key: &str) -> Result<Json, HubError> {
        Ok(tuning::get(&self.lock().config, key)?)
    }

    /// `set {key, value}`: validates, posts to the control thread, and
    /// returns the value now in force.
    pub(crate) fn set(&self, key: &str, value: Json) -> Result<Json, HubError> {
        let mut g = self.lock();
        let new = tuning::set(&g.config, key, value)?;
        let canonical = tuning::canonical_key(&new, key)?;
        post_live(&mut g, &new)?;
        g.config = new;
        g.tuned.insert(canonical);
        self.record_config(&g.config);
        Ok(tuning::get(&g.config, key)?)
    }

    /// `reload`: re-reads the file (off this runtime); on any error the old
    /// configuration stays.
    pub(crate) async fn reload(&self) -> Result<ReloadReport, HubError> {
        let _one = self.file_ops.lock().await;
        let path = self.lock().config_path.clone().ok_or(HubError::NoFile)?;
        let fresh = off_runtime(move || read_for_reload(&path)).await??;
        self.apply_reload(fresh)
    }

    /// Applies a freshly read file; see the module header.
    fn apply_reload(&self, fresh: Config) -> Result<ReloadReport, HubError> {
        let mut g = self.lock();
        let now: Vec<Change> = tuning::changes(&g.file_config, &fresh)
            .into_iter()
            .filter(|c| tuning::applies_on_reload(&c.key))
            .collect();
        let need_restart: Vec<String> = tuning::changes(&g.boot_file, &fresh)
            .into_iter()
            .filter(|c| !tuning::applies_on_reload(&c.key))
            .map(|c| c.key)
            .collect();
        let live = tuning::apply(&g.config, &now)?;
        if live != g.config {
            post_live(&mut g, &live)?;
        }
        // The file now decides these keys.
        for c in &now {
            g.tuned.remove(&c.key);
        }
        if live != g.config {
            self.record_config(&live);
        }
        g.config = live;
        g.file_config = fresh;
        Ok(ReloadReport {
            applied: now.into_iter().map(|c| c.key).collect(),
            need_restart,
        })
    }

    /// `save`: writes the tuned keys into the file (off this runtime),
    /// keeping its comments and everything else in it.
    pub(crate) async fn save(&self) -> Result<(usize, PathBuf), HubError> {
        let _one = self.file_ops.lock().await;
        let (path, running, tuned) = {
            let g = self.lock();
            let path = g.config_path.clone().ok_or(HubError::NoFile)?;
            (path, g.config.clone(), g.tuned.clone())
        };
        let job = (path.clone(), running.clone(), tuned.clone());
        let n = off_runtime(move || {
            let (p, r, t) = job;
            tuning::save(&p, &r, t.iter().map(String::as_str))
        })
        .await??;
        let saved: Vec<Change> = tuned
            .into_iter()
            .filter_map(|key| {
                let value = tuning::get(&running, &key).ok()?;
                Some(Change { key, value })
            })
            .collect();
        let mut g = self.lock();
        // The file holds these values now: a reload compares against them,
        // and they are pending no more (unless `set` changed them since).
        if let Ok(f) = tuning::apply(&g.file_config, &saved) {
            g.file_config = f;
        }
        for c in saved {
            if tuning::get(&g.config, &c.key).ok().as_ref() == Some(&c.value) {
                g.tuned.remove(&c.key);
            }
        }
        Ok((n, path))
    }
}

/// Posts the control thread's and the localizer's parts of `new` (the
/// localizer only when its section changed); nothing when either fails.
fn post_live(g: &mut Inner, new: &Config) -> Result<(), HubError> {
    let core = CoreConfig::from_config(new)?;
    let loc = if new.localizer != g.config.localizer {
        Some(Localizer::new(&new.localizer, new.audio.rate_hz)?)
    } else {
        None
    };
    g.core_config.post(core);
    if let Some(l) = loc {
        g.localizer.post(l);
    }
    Ok(())
}

/// Runs blocking file I/O on tokio's blocking pool, under [`FILE_IO_TIMEOUT`].
async fn off_runtime<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, HubError> {
    match tokio::time::timeout(FILE_IO_TIMEOUT, tokio::task::spawn_blocking(f)).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(_)) => Err(HubError::FileTask),
        Err(_) => Err(HubError::FileTimeout(FILE_IO_TIMEOUT)),
    }
}

/// Reads and validates the file for `reload`; refuses one without settings.
fn read_for_reload(path: &Path) -> Result<Config, HubError> {
    let origin = path.display().to_string();
    let text = crate::config::read_regular_file(path).map_err(|source| {
        crate::config::ConfigError::Io {
            path: origin.clone(),
            source,
        }
    })?;
    if text.parse::<toml::Table>().is_ok_and(|t| t.is_empty()) {
        return Err(HubError::EmptyFile(origin));
    }
    Ok(Config::from_toml(&text, &origin)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::MonotonicClock;

    struct Rig {
        hub: Hub,
        core: mailbox::Taker<CoreConfig>,
        _status: latest::Writer<ControlStatus>,
        _commands: rtrb::Consumer<CommandMsg>,
        _loc: mailbox::Taker<Localizer>,
        dir: tempfile::TempDir,
        rt: tokio::runtime::Runtime,
    }

    impl Rig {
        /// A hub over a file holding `text`, running `running(file)`.
        fn new(text: &str, running: impl FnOnce(&Config) -> Config) -> Rig {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("p.toml");
            std::fs::write(&path, text).unwrap();
            let file = Config::from_file(&path).unwrap();
            let (cmd_p, cmd_c) = rtrb::RingBuffer::new(16);
            let (core_post, core) = mailbox::mailbox();
            let (loc_post, loc) = mailbox::mailbox();
            let (status_w, status_r) = latest::channel(ControlStatus::default());
            let hub = Hub::new(
                running(&file),
                file,
                Some(path),
                ControlEnds {
                    commands: cmd_p,
                    core_config: core_post,
                    localizer: loc_post,
                    status: status_r,
                },
                Arc::new(MonotonicClock),
            );
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .unwrap();
            Rig {
                hub,
                core,
                _status: status_w,
                _commands: cmd_c,
                _loc: loc,
                dir,
                rt,
            }
        }

        fn rewrite(&self, text: &str) {
            std::fs::write(self.dir.path().join("p.toml"), text).unwrap();
        }

        fn reload(&self) -> Result<ReloadReport, HubError> {
            self.rt.block_on(self.hub.reload())
        }

        /// The control thread's configuration after the posts so far.
        fn posted(&mut self, before: CoreConfig) -> CoreConfig {
            let mut c = before;
            self.core.take_into(&mut c);
            c
        }
    }

    const BOOT: &str = "[controller]\nk_v = 5.0\n";

    #[test]
    fn reload_keeps_restart_only_keys() {
        let mut rig = Rig::new(BOOT, Config::clone);
        let before = CoreConfig::from_config(&rig.hub.config()).unwrap();
        rig.rewrite(
            "[controller]\nk_v = 4.5\n[control]\nrate_hz = 10.0\nheartbeat_timeout_s = 0.005\nir_timeout_s = 10.0\n",
        );
        let r = rig.reload().unwrap();
        assert_eq!(r.applied, ["controller.k_v"]);
        for k in [
            "control.rate_hz",
            "control.heartbeat_timeout_s",
            "control.ir_timeout_s",
        ] {
            assert!(r.need_restart.iter().any(|n| n == k), "{k}: {r:?}");
        }
        let posted = rig.posted(before);
        assert_eq!(posted.period, before.period, "rate_hz applied live");
        assert_eq!(posted.heartbeat_timeout, before.heartbeat_timeout);
        assert_eq!(posted.ir_timeout, before.ir_timeout);
        assert_ne!(posted.params, before.params, "k_v was applied");
        assert_eq!(rig.hub.get("control.rate_hz").unwrap(), 200.0);
        assert_eq!(rig.hub.get("controller.k_v").unwrap(), 4.5);
        // Still pending at the next reload of the same file.
        assert!(rig.reload().unwrap().need_restart.len() >= 3);
    }

    #[test]
    fn reload_copies_pilot_and_keeps_overrides_and_calibration() {
        // As `run --sim --socket … --autostart` does: overrides and a
        // calibrated reference level that the file does not have.
        let rig = Rig::new(BOOT, |f| {
            let mut c = f.clone();
            c.socket.path = "/tmp/elsewhere.sock".into();
            c.daemon.autostart = true;
            c.localizer.reference_level_db = Some(-31.0);
            c
        });
        let r = rig.reload().unwrap();
        assert!(r.applied.is_empty() && r.need_restart.is_empty(), "{r:?}");
        rig.rewrite(&format!("{BOOT}[pilot.scan]\nenabled = false\n"));
        let r = rig.reload().unwrap();
        assert_eq!(r.applied, ["pilot.scan.enabled"]);
        assert!(r.need_restart.is_empty(), "{r:?}");
        assert_eq!(rig.hub.get("pilot.scan.enabled").unwrap(), false);
        assert_eq!(rig.hub.get("localizer.reference_level_db").unwrap(), -31.0);
        assert_eq!(rig.hub.get("daemon.autostart").unwrap(), true);
        // An unrelated set keeps the reloaded pilot.
        rig.hub.set("controller.k_v", serde_json::json!(4)).unwrap();
        assert_eq!(rig.hub.get("pilot.scan.enabled").unwrap(), false);
    }

    #[test]
    fn reload_refuses_an_empty_file_and_defers_geometry() {
        let rig = Rig::new(
            "[robot]\nmass_kg = 9.0\n[controller]\nk_v = 4.0\n",
            Config::clone,
        );
        for empty in ["", "\n# nothing but a comment\n"] {
            rig.rewrite(empty);
            let e = rig.reload().unwrap_err();
            assert!(matches!(e, HubError::EmptyFile(_)), "{e}");
            assert_eq!(rig.hub.get("robot.mass_kg").unwrap(), 9.0);
            assert_eq!(rig.hub.get("controller.k_v").unwrap(), 4.0);
        }
        rig.rewrite("[robot]\nmass_kg = 3.0\n[controller]\nk_v = 4.0\n");
        let r = rig.reload().unwrap();
        assert!(r.applied.is_empty(), "{r:?}");
        assert_eq!(r.need_restart, ["robot.mass_kg"]);
        assert_eq!(rig.hub.get("robot.mass_kg").unwrap(), 9.0);
    }

    #[test]
    fn save_after_reload_keeps_file_edits() {
        let rig = Rig::new(BOOT, |f| {
            let mut c = f.clone();
            c.daemon.autostart = true;
            c
        });
        // A restart-only edit, not reloaded.
        rig.rewrite(&format!("{BOOT}[can]\ninterface = \"can7\"\n"));
        rig.hub
            .set("robot.ir_sensors[0].alpha", serde_json::json!(0.25))
            .unwrap();
        let (n, path) = rig.rt.block_on(rig.hub.save()).unwrap();
        assert_eq!(n, 1);
        let text = std::fs::read_to_string(path).unwrap();
        assert!(text.contains("interface = \"can7\""), "{text}");
        assert!(!text.contains("autostart"), "{text}");
        let saved = Config::from_toml(&text, "saved").unwrap();
        assert_eq!(saved.robot.ir_sensors[0].alpha, 0.25);
        // Nothing is pending any more: a second save writes nothing.
        assert_eq!(rig.rt.block_on(rig.hub.save()).unwrap().0, 0);
    }
}
