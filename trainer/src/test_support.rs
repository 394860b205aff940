//! Helpers of the unit tests.

use std::path::PathBuf;

/// A file of the repository by its path from the root. The crate's folder is read when the
/// test runs (cargo and nextest set it): a test binary cargo reuses from a clone elsewhere,
/// sharing the target directory, reads this clone's files.
pub(crate) fn repo_file(path: &str) -> PathBuf {
    let manifest_dir =
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    PathBuf::from(manifest_dir).join("..").join(path)
}
