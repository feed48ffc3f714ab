//! A run's checkpoint: the model, Adam's state, every epoch's metrics and the best model so
//! far, tied to its dataset by a fingerprint, so a resumed run reaches the result of one never
//! stopped.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::dataset::{PreferenceDataset, Split};
use crate::error::LearnError;
use crate::metrics::EpochMetrics;
use crate::snapshot::Snapshot;
use crate::train_config::TrainConfig;

/// Identifies the dataset a checkpoint was trained on, so a resume refuses another one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetFingerprint {
    /// `meta.environment`.
    pub environment: String,
    /// `meta.seed`.
    pub seed: Option<u64>,
    /// Training pairs.
    pub train_pairs: usize,
    /// Validation pairs.
    pub validation_pairs: usize,
    /// Stored observations.
    pub observations: usize,
}

impl DatasetFingerprint {
    /// The fingerprint of `dataset`.
    pub fn of(dataset: &PreferenceDataset) -> Self {
        Self {
            environment: dataset.meta.environment.clone(),
            seed: dataset.meta.seed,
            train_pairs: dataset.pair_indices(Split::Train).len(),
            validation_pairs: dataset.pair_indices(Split::Validation).len(),
            observations: dataset.observations.len(),
        }
    }
}

/// The best model so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestModel {
    /// Its epoch.
    pub epoch: usize,
    /// Its validation loss.
    pub validation_loss: f64,
    /// Its parameters.
    pub model: Snapshot,
}

/// Checkpoint format name.
pub const CHECKPOINT_FORMAT: &str = "ddt-train-checkpoint";

/// Everything needed to continue a run exactly (written after every epoch).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// "ddt-train-checkpoint".
    pub format: String,
    /// 1.
    pub version: u32,
    /// The run's optimisation settings.
    pub train: TrainConfig,
    /// The dataset it trains on.
    pub dataset: DatasetFingerprint,
    /// Epochs finished.
    pub epochs_done: usize,
    /// The model after the last finished epoch.
    pub model: Snapshot,
    /// Adam's state after it.
    pub adam: Adam,
    /// Every finished epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The best model by validation loss.
    pub best: Option<BestModel>,
    /// Early stopping ended the run.
    pub stopped: bool,
}

impl Checkpoint {
    /// Parses and checks a checkpoint's text; `path` names it in errors.
    pub fn parse(path: &Path, text: &[u8]) -> Result<Self, LearnError> {
        let checkpoint: Self = crate::snapshot::parse_json(path, text, CHECKPOINT_FORMAT)?;
        let best = checkpoint.best.as_ref().map(|b| ("best.model", &b.model));
        for (field, model) in std::iter::once(("model", &checkpoint.model)).chain(best) {
            model.check().map_err(|e| {
                LearnError::invalid(path, field, "parameters matching the model's config", e)
            })?;
        }
        Ok(checkpoint)
    }

    /// Writes atomically (temp file, then rename): a crash leaves the previous checkpoint.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn write(&self, path: &Path) -> Result<(), LearnError> {
        crate::snapshot::write_json(path, self)
    }

    /// Reads and checks a checkpoint.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read(path: &Path) -> Result<Self, LearnError> {
        Self::parse(
            path,
            &crate::snapshot::read_bounded(path, CHECKPOINT_FORMAT)?,
        )
    }
}
