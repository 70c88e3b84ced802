//! Helpers of the end-to-end tests: paths, and building and running the Cortex-M4F firmware
//! check (`tests/firmware`) under QEMU.

pub mod qemu;

use std::path::PathBuf;

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// The README's Rust snippets, compiled and run as doc-tests (`cargo test -p mlcur-tests --doc`).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
