//! What a finished training writes, in one place, for `ddt-train train` and `reproduce` alike:
//! every epoch's metrics (`metrics.jsonl`, `metrics.csv`), the best model (a tree as
//! `tree.json` with its metrics in the metadata, plus its explanation figures; a baseline as
//! `model.json`), each file written atomically.

use std::path::{Path, PathBuf};

use ddt_core::RewardTree;
use ddt_learn::run_dir::RunDir;
use ddt_learn::snapshot::{ModelFile, MODEL_FORMAT};

use crate::error::TrainerError;
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::metrics::{EpochMetrics, TrainOutcome};

/// The best model of a run, as written.
pub enum SavedModel {
    /// A reward tree (the `ddt-tree` format).
    Tree(RewardTree),
    /// A baseline (`model.json`).
    Baseline(ModelFile),
}

impl SavedModel {
    /// Writes the model to `path` (atomically; parent directories are created).
    pub fn write(&self, path: &Path) -> Result<(), TrainerError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(TrainerError::io(dir))?;
        }
        match self {
            Self::Tree(tree) => ddt_core::io::write_atomic(path, tree.to_json().as_bytes())
                .map_err(TrainerError::io(path)),
            Self::Baseline(file) => Ok(file.write(path)?),
        }
    }

    /// The file name a run directory gives it.
    pub fn file_name(&self) -> &'static str {
        match self {
            Self::Tree(_) => RunDir::TREE,
            Self::Baseline(_) => RunDir::MODEL,
        }
    }
}

/// The summary stored with a trained model: its epoch, validation accuracy and loss, and the
/// training time.
pub fn best_metrics(outcome: &TrainOutcome, seconds: f64) -> serde_json::Value {
    let best = &outcome.history[outcome.best_epoch - 1];
    serde_json::json!({
        "best_epoch": outcome.best_epoch,
        "validation_accuracy_soft": best.accuracy_soft,
        "validation_accuracy_argmax": best.accuracy_argmax,
        "validation_loss": best.validation_loss,
        "train_seconds": seconds,
    })
}

/// Every epoch's metrics as `metrics.jsonl` and `metrics.csv` in `dir`.
pub fn write_metrics(dir: &Path, history: &[EpochMetrics]) -> Result<(), TrainerError> {
    let mut jsonl = String::new();
    let mut csv = String::from("epoch,train_loss,validation_loss,accuracy_soft,accuracy_argmax,tie_rate_soft,tie_rate_argmax,seconds\n");
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for m in history {
        let line = serde_json::to_string(m).map_err(|e| {
            TrainerError::invalid(
                dir.join(RunDir::METRICS_JSONL),
                "epoch metrics",
                "serialisable",
                e,
            )
        })?;
        jsonl.push_str(&line);
        jsonl.push('\n');
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            m.epoch,
            m.train_loss,
            m.validation_loss,
            m.accuracy_soft,
            opt(m.accuracy_argmax),
            m.tie_rate_soft,
            opt(m.tie_rate_argmax),
            m.seconds
        ));
    }
    for (name, text) in [(RunDir::METRICS_JSONL, jsonl), (RunDir::METRICS_CSV, csv)] {
        let path = dir.join(name);
        ddt_core::io::write_atomic(&path, text.as_bytes()).map_err(TrainerError::io(&path))?;
    }
    Ok(())
}

/// Where a run's best model goes and what it records.
pub struct BestModelOutput<'a> {
    /// The run directory (`tree.json` or `model.json` goes here).
    pub dir: &'a Path,
    /// Where a tree's explanation figures go.
    pub figures: &'a Path,
    /// The baseline's metadata (a tree carries the training request's metadata already).
    pub metadata: serde_json::Map<String, serde_json::Value>,
    /// [`best_metrics`].
    pub metrics: serde_json::Value,
}

/// Writes `outcome`'s best model (see the module docs) and a tree's figures; returns the model
/// and the path of its file.
pub fn write_best_model(
    outcome: &TrainOutcome,
    dataset: &PreferenceDataset,
    out: BestModelOutput<'_>,
) -> Result<(SavedModel, PathBuf), TrainerError> {
    let best = &outcome.history[outcome.best_epoch - 1];
    let saved = match &outcome.best_tree {
        Some(tree) => {
            let mut tree = tree.clone();
            tree.metadata_mut().insert("metrics".into(), out.metrics);
            let argmax = best
                .accuracy_argmax
                .map_or(String::new(), |a| format!(", {:.1}% argmax", 100.0 * a));
            let title = format!(
                "{} {}: validation accuracy {:.1}% soft{argmax}",
                dataset.meta.environment,
                outcome.best.config().short_name(),
                100.0 * best.accuracy_soft,
            );
            crate::figures::explain(&tree, Some(dataset), out.figures, &title)?;
            SavedModel::Tree(tree)
        }
        None => {
            let mut metadata = out.metadata;
            metadata.insert("metrics".into(), out.metrics);
            // What the network reads, in the tree format's terms (feature names, image shape
            // and value range): readers such as the Python package show and check it.
            let input = ddt_learn::presets::input_spec(dataset);
            if let Ok(input) = serde_json::to_value(input) {
                metadata.insert("input".into(), input);
            }
            SavedModel::Baseline(ModelFile {
                format: MODEL_FORMAT.into(),
                version: 1,
                model: outcome.best.clone(),
                metadata,
            })
        }
    };
    let path = out.dir.join(saved.file_name());
    saved.write(&path)?;
    Ok((saved, path))
}
