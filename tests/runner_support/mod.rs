//! How the CLI tests start the built `phonotaxis` binary: directly, or
//! through `$PHONOTAXIS_RUNNER` when it is set.
//!
//! Cross-built tests (`cargo test --target aarch64-unknown-linux-gnu`) run
//! in qemu-aarch64 (cargo's runner, .cargo/config.toml), and so would every
//! aarch64 program they spawn — but without binfmt_misc the kernel cannot
//! execute one. The runner in .cargo/config.toml therefore also sets
//! PHONOTAXIS_RUNNER to its own command (`qemu-aarch64 -L ...`), which the
//! tests put in front of the binary. Native runs leave it unset.
#![allow(dead_code)] // each test binary uses its own subset

use std::process::Command;

/// A command that runs the program `bin`, through `$PHONOTAXIS_RUNNER`
/// (split at whitespace) if set.
pub fn command(bin: &str) -> Command {
    let runner = std::env::var("PHONOTAXIS_RUNNER").unwrap_or_default();
    let mut words = runner.split_whitespace();
    match words.next() {
        Some(program) => {
            let mut c = Command::new(program);
            c.args(words).arg(bin);
            c
        }
        None => Command::new(bin),
    }
}

/// The `phonotaxis` binary of this build.
pub fn phonotaxis() -> Command {
    command(env!("CARGO_BIN_EXE_phonotaxis"))
}
