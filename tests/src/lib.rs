//! Cross-crate tests of ddt (see `tests/tests/`): the dataset pipeline and files, and parity
//! between burn's forward and ddt-core's inference on exported trees.
//!
//! This library holds the helpers the test files share.

use std::path::PathBuf;

/// A fresh, empty temporary directory for one test (removed by the caller if it likes).
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ddt-tests-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
    dir
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}
