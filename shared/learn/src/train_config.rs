//! What a training run is asked to do: its settings ([`TrainConfig`]), which gradient engine
//! and objective, and which of a dataset's pairs and features it uses.

use serde::{Deserialize, Serialize};

use crate::dataset::{PreferenceDataset, Split};
use crate::error::LearnError;

/// How gradients are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientEngine {
    /// The hand-derived gradients of every model: trees (simple and sophisticated nodes), the
    /// MLP and the CNN baselines.
    #[default]
    Auto,
    /// burn's autodiff for every model (ddt-train only; the reference for tests).
    Autodiff,
}

/// What a training step minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The Bradley-Terry loss on the pairs' labels.
    #[default]
    Preference,
    /// The mean squared error of each state's reward to a per-state target (distillation's
    /// regression on a teacher's normalised rewards, [`crate::distill::regression_targets`]),
    /// on the states of the same batches of pairs; the best epoch is still the one with the
    /// lowest validation Bradley-Terry loss on the (teacher's) pair labels.
    Regression,
    /// The cross-entropy of a class-leaf tree's path-weighted leaf distributions on labelled
    /// observation rows ([`crate::classify`]): batches hold `batch_pairs` rows, and the epoch
    /// metrics' loss and accuracies are the validation rows' cross-entropy and classification
    /// accuracies (soft: the mixture's class; argmax: the most probable leaf's).
    Classification,
}

/// Optimisation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Passes over the training pairs.
    pub epochs: usize,
    /// Pairs per gradient step.
    pub batch_pairs: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// L2 weight decay (Adam's, as PyTorch's `weight_decay`).
    pub weight_decay: f32,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Routing penalty strength lambda (0 = off).
    pub penalty_lambda: f32,
    /// Seed of initialisation and shuffling.
    pub seed: u64,
    /// How gradients are computed.
    #[serde(default)]
    pub gradient: GradientEngine,
    /// What a step minimises (absent in files written before it existed: the preference loss).
    #[serde(default)]
    pub objective: Objective,
}

impl TrainConfig {
    /// Checks the settings; the error names the wrong one.
    pub fn check(&self) -> Result<(), LearnError> {
        if self.batch_pairs == 0 || self.epochs == 0 {
            return Err(LearnError::config(
                "batch pairs and epochs",
                ">= 1",
                format!("{} and {}", self.batch_pairs, self.epochs),
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(LearnError::config(
                "learning rate",
                "a finite number > 0",
                self.learning_rate,
            ));
        }
        Ok(())
    }
}

/// The features a model reads from a dataset's observations (all, unless the dataset says).
pub fn model_features(dataset: &PreferenceDataset) -> Vec<usize> {
    dataset
        .meta
        .reward_features
        .clone()
        .unwrap_or_else(|| (0..dataset.observations.row_len()).collect())
}

/// The pairs training uses: the file's split, or, for a file with no validation pairs (no
/// `split` tensor), its last max(1, P/10) pairs held out for validation. A dataset needs at
/// least two pairs; `ddt-train data validate` reports the same split.
pub fn training_split(dataset: &PreferenceDataset) -> Result<(Vec<usize>, Vec<usize>), LearnError> {
    let train = dataset.pair_indices(Split::Train);
    let val = dataset.pair_indices(Split::Validation);
    if !val.is_empty() && !train.is_empty() {
        return Ok((train, val));
    }
    if val.is_empty() && train.len() >= 2 {
        let k = (train.len() / 10).max(1);
        let (t, v) = train.split_at(train.len() - k);
        return Ok((t.to_vec(), v.to_vec()));
    }
    Err(LearnError::config(
        "dataset pairs",
        "at least one training and one validation pair (or, with no validation pairs, at least \
         2 pairs: the last tenth is held out)",
        format!("{} train, {} validation", train.len(), val.len()),
    ))
}
