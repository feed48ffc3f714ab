//! A run directory's layout: the one place its file names are spelled. `ddt-train train`,
//! `distill` and `reproduce` write runs (ddt-train's `run` module); everything that reads one
//! (`eval`, `rl`, `inspect`, `export`, Python) finds its files here.
//!
//! ```text
//! <run>/config.json      what was asked (the request; `--resume` reads it)
//! <run>/checkpoint.json  the state after the last finished epoch
//! <run>/metrics.jsonl    every epoch's metrics (and metrics.csv)
//! <run>/tree.json        the best tree (shared/FORMAT.md), or model.json for a baseline
//! <run>/explain/         the tree's explanation figures
//! <run>/fidelity.json    a distilled model's agreement with its teacher
//! ```

use std::path::{Path, PathBuf};

/// A run directory (it need not exist yet).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// The request the run was started with.
    pub const CONFIG: &'static str = "config.json";
    /// The checkpoint after the last finished epoch.
    pub const CHECKPOINT: &'static str = "checkpoint.json";
    /// A tree's best model.
    pub const TREE: &'static str = "tree.json";
    /// A baseline's best model.
    pub const MODEL: &'static str = "model.json";
    /// Every epoch's metrics, one JSON object per line.
    pub const METRICS_JSONL: &'static str = "metrics.jsonl";
    /// Every epoch's metrics as CSV.
    pub const METRICS_CSV: &'static str = "metrics.csv";
    /// A distilled model's fidelity to its teacher.
    pub const FIDELITY: &'static str = "fidelity.json";
    /// The folder of a tree's explanation figures.
    pub const EXPLAIN: &'static str = "explain";

    /// The run directory at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    /// The directory itself.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `config.json`.
    pub fn config(&self) -> PathBuf {
        self.path.join(Self::CONFIG)
    }

    /// `checkpoint.json`.
    pub fn checkpoint(&self) -> PathBuf {
        self.path.join(Self::CHECKPOINT)
    }

    /// `tree.json`.
    pub fn tree(&self) -> PathBuf {
        self.path.join(Self::TREE)
    }

    /// `model.json`.
    pub fn model(&self) -> PathBuf {
        self.path.join(Self::MODEL)
    }

    /// `fidelity.json`.
    pub fn fidelity(&self) -> PathBuf {
        self.path.join(Self::FIDELITY)
    }

    /// `explain/`.
    pub fn explain(&self) -> PathBuf {
        self.path.join(Self::EXPLAIN)
    }

    /// A file of the run by name (the constants above).
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// The best model: `tree.json` if the run has one, else `model.json`.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn best_model(&self) -> PathBuf {
        let tree = self.tree();
        if tree.exists() {
            tree
        } else {
            self.model()
        }
    }
}

// The filesystem is native only.
#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;

    #[test]
    fn a_run_names_its_files_and_prefers_its_tree() {
        let dir = std::env::temp_dir().join(format!("ddt-run-dir-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run = RunDir::new(&dir);
        assert_eq!(run.checkpoint(), dir.join("checkpoint.json"));
        assert_eq!(run.config(), dir.join("config.json"));
        assert_eq!(run.best_model(), dir.join("model.json"), "no tree yet");
        std::fs::write(run.tree(), "{}").unwrap();
        assert_eq!(run.best_model(), dir.join("tree.json"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
