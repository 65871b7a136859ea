//! The Python of `scripts/setup`'s venv (`.cache/venv`, gitignored), which
//! holds the pinned independent peers the tests check against: cantools,
//! mcap, canopen, python-can and pyroomacoustics. Include it with `mod venv;`.
//!
//! Invariant: a missing venv FAILS the test that needs it, naming what it
//! needs; it never skips.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The venv's interpreter; `needs` says what for, in the failure message.
pub fn python(needs: &str) -> PathBuf {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join(".cache/venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: {needs}; run scripts/setup",
        py.display()
    );
    py
}
