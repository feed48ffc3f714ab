//! What a training run reports: each epoch's numbers ([`EpochMetrics`]), the [`Progress`]
//! callbacks, what one step did ([`Step`]) and the result ([`TrainOutcome`]).

use ddt_core::RewardTree;
use serde::{Deserialize, Serialize};

use crate::snapshot::Snapshot;

/// One epoch's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean training loss (Bradley-Terry + penalty) over the epoch's batches.
    pub train_loss: f64,
    /// Validation Bradley-Terry loss with the soft reward.
    pub validation_loss: f64,
    /// Validation preference accuracy with the soft reward (ties count half).
    pub accuracy_soft: f64,
    /// ... with the argmax reward (trees only).
    pub accuracy_argmax: Option<f64>,
    /// Fraction of validation pairs the soft reward scores equal.
    pub tie_rate_soft: f64,
    /// ... the argmax reward scores equal (common: few distinct leaf values; trees only).
    pub tie_rate_argmax: Option<f64>,
    /// Wall time of the epoch (0 where no clock was given, as in the browser by default).
    pub seconds: f64,
}

/// Where training reports progress.
pub trait Progress {
    /// Called after every batch with the running mean loss.
    fn batch(&mut self, epoch: usize, done: usize, total: usize, loss: f64);
    /// Called after every epoch.
    fn epoch(&mut self, metrics: &EpochMetrics);
}

/// No output.
pub struct Silent;

impl Progress for Silent {
    fn batch(&mut self, _: usize, _: usize, _: usize, _: f64) {}
    fn epoch(&mut self, _: &EpochMetrics) {}
}

/// What one [`crate::TrainSession::step`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// One optimiser step.
    Batch {
        /// The epoch, from 1.
        epoch: usize,
        /// Batches done in it.
        done: usize,
        /// Its batches.
        total: usize,
        /// The running mean training loss of the epoch.
        mean_loss: f64,
    },
    /// An epoch ended: validation ran, the best model and early stopping were updated.
    Epoch(EpochMetrics),
    /// Nothing left to do (all epochs, or early stopping).
    Finished,
}

/// The result of a training run.
pub struct TrainOutcome {
    /// The model with the best validation loss.
    pub best: Snapshot,
    /// It, exported, for tree models.
    pub best_tree: Option<RewardTree>,
    /// Every epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The epoch of the best model.
    pub best_epoch: usize,
}
