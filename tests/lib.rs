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
