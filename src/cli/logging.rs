//! Log set-up: tracing everywhere; under systemd, to the journal with
//! structured fields; otherwise human-readable lines on stderr.
//!
//! The code logs through `tracing` only. Under systemd (stderr connected to
//! the journal, `$JOURNAL_STREAM`) a small [`JournalLayer`] turns each tracing
//! event into one journal entry through `systemd-journal-logger`, with the
//! event's fields as journal fields (`STATE=fault`, `REASON=…`). The bridge
//! goes one way only: no `log` logger is installed, so nothing can loop back.

use std::fmt::Write as _;
use tracing::field::{Field, Visit};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;

fn filter(default_filter: &str) -> EnvFilter {
    EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(default_filter))
        .unwrap_or_else(|_| EnvFilter::new("info"))
}

/// Installs a stderr subscriber filtered by RUST_LOG, or by `default_filter`.
pub(super) fn init_stderr(default_filter: &str) {
    // A second init (tests) is harmless: ignore the error.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter(default_filter))
        .with_writer(std::io::stderr)
        .try_init();
}

/// Installs the journal subscriber when stderr is connected to the journal
/// (the daemon under systemd), otherwise the stderr one. Returns whether the
/// journal is used.
pub(super) fn init_for_daemon(default_filter: &str) -> bool {
    if systemd_journal_logger::connected_to_journal() {
        if let Ok(journal) = systemd_journal_logger::JournalLog::new() {
            let _ = tracing_subscriber::registry()
                .with(filter(default_filter))
                .with(JournalLayer { journal })
                .try_init();
            return true;
        }
    }
    init_stderr(default_filter);
    false
}

/// Forwards tracing events to the systemd journal.
pub(super) struct JournalLayer {
    journal: systemd_journal_logger::JournalLog,
}

impl std::fmt::Debug for JournalLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JournalLayer").finish_non_exhaustive()
    }
}

/// Collects an event's message and fields.
#[derive(Default)]
struct Fields {
    message: String,
    pairs: Vec<(String, String)>,
}

impl Visit for Fields {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.message, "{value:?}");
        } else {
            self.pairs
                .push((journal_key(field.name()), format!("{value:?}")));
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message.push_str(value);
        } else {
            self.pairs
                .push((journal_key(field.name()), value.to_owned()));
        }
    }
}

/// Journal field names are upper-case ASCII letters, digits and `_`.
fn journal_key(name: &str) -> String {
    let mut k: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    if k.starts_with(|c: char| c.is_ascii_digit() || c == '_') {
        k.insert(0, 'F');
    }
    k
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for JournalLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let mut fields = Fields::default();
        event.record(&mut fields);
        let meta = event.metadata();
        let level = match *meta.level() {
            tracing::Level::ERROR => log::Level::Error,
            tracing::Level::WARN => log::Level::Warn,
            tracing::Level::INFO => log::Level::Info,
            tracing::Level::DEBUG => log::Level::Debug,
            tracing::Level::TRACE => log::Level::Trace,
        };
        let kvs: Vec<(&str, &str)> = fields
            .pairs
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect();
        let kvs = kvs.as_slice();
        let message = &fields.message;
        log::Log::log(
            &self.journal,
            &log::Record::builder()
                .args(format_args!("{message}"))
                .level(level)
                .target(meta.target())
                .module_path(meta.module_path())
                .file(meta.file())
                .line(meta.line())
                .key_values(&kvs)
                .build(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_keys_are_well_formed() {
        assert_eq!(journal_key("state"), "STATE");
        assert_eq!(journal_key("fault.reason"), "FAULT_REASON");
        assert_eq!(journal_key("2x"), "F2X");
        assert_eq!(journal_key("_x"), "F_X");
    }
}
