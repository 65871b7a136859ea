//! The socket thread's view of the daemon: the live configuration, the
//! command queue to the control thread, and the newest status.
//!
//! Purpose: every control-socket connection talks to one `Hub`. Commands go
//! to the control thread through a lock-free queue and come back as replies
//! routed by id; tuning builds a new validated configuration here (off the
//! real-time path) and posts the control thread's part through its mailbox,
//! to be swapped in at the next tick boundary.
//!
//! Invariants: the hub's lock is only taken by tasks of the socket thread's
//! single-threaded runtime and never held across an `.await`, so it can
//! neither deadlock nor delay the control loop, which never takes it.

use crate::clock::{Clock, Time};
use crate::config::Config;
use crate::daemon::control::{ControlStatus, CoreConfig};
use crate::daemon::control_loop::{CommandMsg, ReplyMsg};
use crate::daemon::state::{Command, RunState};
use crate::daemon::tuning::{self, TuneError};
use crate::localize::{LocalizeError, Localizer};
use crate::rt::{latest, mailbox};
use serde_json::Value as Json;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::oneshot;

/// How long a command waits for the control thread's answer.
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(1);

/// Why a command or a tuning request failed.
#[derive(Debug, thiserror::Error)]
pub enum HubError {
    /// The control thread refused the command.
    #[error("{0}")]
    Refused(#[from] crate::daemon::state::Refused),
    /// The control thread did not answer in time.
    #[error("control loop did not answer within {0:?}")]
    Timeout(Duration),
    /// The command queue is full (many commands at once).
    #[error("busy: too many commands in flight, try again")]
    Busy,
    /// A tuning request failed.
    #[error(transparent)]
    Tune(#[from] TuneError),
    /// `reload` could not use the file.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// `save` failed.
    #[error(transparent)]
    Save(#[from] tuning::SaveError),
    /// There is no config file to reload or save to.
    #[error("the daemon was started without a config file")]
    NoFile,
    /// The new configuration cannot drive the controller.
    #[error("{0}")]
    Pilot(#[from] crate::pilot::PilotError),
    /// The new configuration cannot drive the localizer.
    #[error("{0}")]
    Localizer(#[from] LocalizeError),
}

struct Inner {
    config: Config,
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
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

/// What `reload` changed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReloadReport {
    /// Keys applied now.
    pub applied: Vec<String>,
    /// Keys that changed in the file but only take effect after a restart.
    pub need_restart: Vec<String>,
}

impl Hub {
    /// A hub over the control thread's queues.
    pub fn new(
        config: Config,
        config_path: Option<PathBuf>,
        commands: rtrb::Producer<CommandMsg>,
        core_config: mailbox::Poster<CoreConfig>,
        localizer: mailbox::Poster<Localizer>,
        status: latest::Reader<ControlStatus>,
        clock: Arc<dyn Clock>,
    ) -> Hub {
        let started = clock.now();
        Hub {
            inner: Mutex::new(Inner {
                config,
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
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Seconds since the daemon started.
    pub fn uptime_s(&self) -> f64 {
        self.clock.now().secs_since(self.started)
    }

    /// The newest status of the control thread.
    pub fn status(&self) -> ControlStatus {
        self.lock().status.read()
    }

    /// A copy of the live configuration.
    pub fn config(&self) -> Config {
        self.lock().config.clone()
    }

    /// Routes one reply of the control thread to its waiting command.
    pub fn deliver(&self, reply: ReplyMsg) {
        if let Some(tx) = self.lock().waiting.remove(&reply.id) {
            let _ = tx.send(reply);
        }
    }

    /// Sends a command to the control thread and waits for its answer.
    pub async fn command(&self, cmd: Command) -> Result<RunState, HubError> {
        let (tx, rx) = oneshot::channel();
        let id = {
            let mut g = self.lock();
            let id = g.next_id;
            g.next_id += 1;
            if g.commands.push(CommandMsg { id, cmd }).is_err() {
                return Err(HubError::Busy);
            }
            g.waiting.insert(id, tx);
            id
        };
        match tokio::time::timeout(COMMAND_TIMEOUT, rx).await {
            Ok(Ok(reply)) => Ok(reply.result?),
            _ => {
                self.lock().waiting.remove(&id);
                Err(HubError::Timeout(COMMAND_TIMEOUT))
            }
        }
    }

    /// `get {key}`.
    pub fn get(&self, key: &str) -> Result<Json, HubError> {
        Ok(tuning::get(&self.lock().config, key)?)
    }

    /// `set {key, value}`: validates, posts to the control thread, and
    /// returns the value now in force.
    pub fn set(&self, key: &str, value: Json) -> Result<Json, HubError> {
        let mut g = self.lock();
        let new = tuning::set(&g.config, key, value)?;
        let core = CoreConfig::from_config(&new)?;
        let loc = if new.localizer != g.config.localizer {
            Some(Localizer::new(&new.localizer, new.audio.rate_hz)?)
        } else {
            None
        };
        g.core_config.post(core);
        if let Some(l) = loc {
            g.localizer.post(l);
        }
        g.config = new;
        Ok(tuning::get(&g.config, key)?)
    }

    /// `reload`: re-reads the file; on any error the old config stays.
    pub fn reload(&self) -> Result<ReloadReport, HubError> {
        let path = self.lock().config_path.clone().ok_or(HubError::NoFile)?;
        let fresh = Config::from_file(&path)?;
        let core = CoreConfig::from_config(&fresh)?;
        let mut g = self.lock();
        let loc = if fresh.localizer != g.config.localizer {
            Some(Localizer::new(&fresh.localizer, g.config.audio.rate_hz)?)
        } else {
            None
        };
        if let Some(l) = loc {
            g.localizer.post(l);
        }
        let (applied, need_restart) = changed_keys(&g.config, &fresh);
        // Live sections take effect now; the others keep their running values
        // until a restart (they stay as they are in memory, so `get` and
        // `save` keep telling the truth about what runs).
        let mut live = g.config.clone();
        live.robot = fresh.robot;
        live.controller = fresh.controller;
        live.localizer = fresh.localizer;
        g.core_config.post(core);
        g.config = live;
        Ok(ReloadReport {
            applied,
            need_restart,
        })
    }

    /// `save`: writes the live tuning into the file, keeping its comments.
    pub fn save(&self) -> Result<(usize, PathBuf), HubError> {
        let g = self.lock();
        let path = g.config_path.clone().ok_or(HubError::NoFile)?;
        let n = tuning::save(&path, &g.config)?;
        Ok((n, path))
    }
}

/// Keys whose values differ, split into live-tunable and restart-only.
fn changed_keys(old: &Config, new: &Config) -> (Vec<String>, Vec<String>) {
    let mut live = Vec::new();
    let mut restart = Vec::new();
    let a = serde_json::to_value(old).unwrap_or(Json::Null);
    let b = serde_json::to_value(new).unwrap_or(Json::Null);
    let mut path = String::new();
    walk(&a, &b, &mut path, &mut |k| {
        let section = k.split(['.', '[']).next().unwrap_or("");
        if tuning::LIVE_SECTIONS.contains(&section) {
            live.push(k.to_owned());
        } else {
            restart.push(k.to_owned());
        }
    });
    (live, restart)
}

fn walk(a: &Json, b: &Json, path: &mut String, out: &mut dyn FnMut(&str)) {
    match (a, b) {
        (Json::Object(x), Json::Object(y)) => {
            for (k, vb) in y {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                match x.get(k) {
                    Some(va) => walk(va, vb, path, out),
                    None => out(path),
                }
                path.truncate(len);
            }
        }
        _ if a != b => out(path),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changed_keys_are_split_by_section() {
        let a = Config::default();
        let mut b = a.clone();
        b.controller.k_v = 7.0;
        b.control.rate_hz = 100.0;
        let (live, restart) = changed_keys(&a, &b);
        assert_eq!(live, ["controller.k_v"]);
        assert_eq!(restart, ["control.rate_hz"]);
    }
}
