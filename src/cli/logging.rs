//! Log set-up for the command-line tools: human-readable lines on stderr.

use tracing_subscriber::EnvFilter;

/// Installs a stderr subscriber filtered by RUST_LOG, or by `default_filter`.
pub fn init_stderr(default_filter: &str) {
    let filter = EnvFilter::try_from_default_env()
        .or_else(|_| EnvFilter::try_new(default_filter))
        .unwrap_or_else(|_| EnvFilter::new("info"));
    // A second init (tests) is harmless: ignore the error.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
