//! Shared helpers of Ringside's end-to-end tests: where the real captures are, and a
//! skip message when they are not.
//!
//! The test files under `tests/` exercise the crates together: import of every real capture,
//! differential tests against `bvh_anim`, the bad-input corpus, and later the whole pipeline.

use std::path::PathBuf;

/// The folder of real captures (`../shared/mocap` beside the repository), if present.
/// Prints a skip message and returns `None` when it is missing.
#[must_use]
pub fn mocap_dir(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/mocap");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipping {test}: {} is missing (real captures live beside the repository)",
            dir.display()
        );
        None
    }
}

/// One real capture by file name, or `None` (with a skip message) when the folder is absent.
#[must_use]
pub fn mocap_file(test: &str, name: &str) -> Option<PathBuf> {
    mocap_dir(test).map(|d| d.join(name))
}

/// The repository root.
#[must_use]
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}
