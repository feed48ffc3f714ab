//! Training reward models on preference datasets: the Bradley-Terry loss on summed snippet
//! rewards, the optional routing penalty, Adam with weight decay, validation every epoch and
//! early stopping on the validation loss.
//!
//! Trees are validated on the exported tree through ddt-core (the code the browser runs), so the
//! accuracy reported is the accuracy of the file that is written. Trees train on the
//! hand-derived gradients ([`crate::model::simple_tree`], [`crate::model::conv_tree`]), as do
//! the CNN baselines ([`crate::model::native_cnn`]); the MLP (and `--gradient autodiff`) on
//! burn's autodiff.
//! After every epoch a checkpoint is written atomically; [`TrainRequest::resume`] continues
//! from one and reaches the same result as an uninterrupted run (per-epoch randomness is
//! derived from the seed and the epoch number alone).

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor};
use ddt_core::RewardTree;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{BestModel, Checkpoint, DatasetFingerprint, Snapshot, CHECKPOINT_FORMAT};
use crate::error::DataError;
use crate::evaluate::{evaluate_rewards, PairStates};
use crate::model::ddt::{values, NodeConfig, RewardDdtConfig};
use crate::model::simple_tree::PairBatch;
use crate::model::{params, ConvTree, ModelConfig, NativeCnn, RewardModel, SimpleTree};
use crate::optim::{Adam, AdamSettings};
use crate::prefs::dataset::{PreferenceDataset, Split};
use crate::rng::Rng;

/// How gradients are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientEngine {
    /// The hand-derived gradients for trees (simple and sophisticated nodes) and the CNN
    /// baselines, burn's autodiff for the MLP.
    #[default]
    Auto,
    /// burn's autodiff for every model (slower on small trees; the reference for tests).
    Autodiff,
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
}

/// The features a model reads from a dataset's observations (all, unless the dataset says).
pub fn model_features(dataset: &PreferenceDataset) -> Vec<usize> {
    dataset
        .meta
        .reward_features
        .clone()
        .unwrap_or_else(|| (0..dataset.observations.row_len()).collect())
}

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
    /// Wall time of the epoch.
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

/// Mean Bradley-Terry loss of a batch from per-state rewards.
///
/// # Shapes
/// - `rewards`: [M]; `selection`: [M, 2B] (1 where a state belongs to a snippet); `labels`: [B]
pub fn bradley_terry_loss(
    rewards: Tensor<1>,
    selection: Tensor<2>,
    labels: Tensor<1>,
) -> Tensor<1> {
    let [m] = rewards.dims();
    let [_, two_b] = selection.dims();
    let b = two_b / 2;
    let sums = rewards.reshape([1, m]).matmul(selection).reshape([b, 2]); // [B, 2]: (R_a, R_b)
    let lsm = log_softmax(sums, 1); // [B, 2]
    let y = labels.reshape([b, 1]);
    let per_pair =
        (lsm.clone().narrow(1, 1, 1) * y.clone() + lsm.narrow(1, 0, 1) * (y.neg() + 1.0)).neg(); // [B, 1]
    per_pair.mean()
}

/// The default CPU device: burn's ndarray backend (deprecated in burn 0.22 in favour of flex,
/// but the one this project pins and measures).
#[allow(deprecated)]
pub fn cpu_device() -> Device {
    Device::ndarray()
}

/// Fresh training pairs for an epoch (the reference code resampled MNIST pairs every epoch):
/// called with the epoch number, returns a dataset whose training pairs replace the stored ones.
pub type Resampler<'a> = &'a dyn Fn(usize) -> Result<PreferenceDataset, DataError>;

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

/// What to train, on what, and where to keep checkpoints.
pub struct TrainRequest<'a> {
    /// The dataset (validation always uses its validation pairs).
    pub dataset: &'a PreferenceDataset,
    /// The model.
    pub model: &'a ModelConfig,
    /// Optimisation.
    pub config: &'a TrainConfig,
    /// Metadata written into exported trees.
    pub metadata: serde_json::Map<String, serde_json::Value>,
    /// Fresh training pairs per epoch, if any.
    pub resample: Option<Resampler<'a>>,
    /// Where to write the checkpoint after every epoch.
    pub checkpoint: Option<PathBuf>,
    /// A checkpoint to continue from.
    pub resume: Option<Checkpoint>,
    /// The device of burn models (not autodiff; training adds it). CPU by default.
    pub device: Device,
}

impl<'a> TrainRequest<'a> {
    /// A request with no checkpointing, resampling or resume, on the CPU.
    pub fn new(
        dataset: &'a PreferenceDataset,
        model: &'a ModelConfig,
        config: &'a TrainConfig,
    ) -> Self {
        Self {
            dataset,
            model,
            config,
            metadata: Default::default(),
            resample: None,
            checkpoint: None,
            resume: None,
            device: cpu_device(),
        }
    }
}

/// The model being trained (one per run: variant sizes do not matter).
#[allow(clippy::large_enum_variant)]
enum Learner {
    Simple(SimpleTree),
    Conv(ConvTree),
    Cnn(NativeCnn),
    Burn(RewardModel),
}

impl Learner {
    fn new(
        model: &ModelConfig,
        config: &TrainConfig,
        device: &Device,
        rng: &mut Rng,
    ) -> Result<Self, DataError> {
        let module = model.init(device, rng)?;
        match (module, model, config.gradient) {
            (RewardModel::Ddt(m), ModelConfig::Ddt(c), GradientEngine::Auto)
                if c.node == NodeConfig::Simple =>
            {
                // Initialised exactly as the burn module (the same draws), then exported.
                let tree = m
                    .export(Default::default())
                    .map_err(|e| DataError::parameter("initial tree", "a valid tree", e))?;
                Ok(Self::Simple(SimpleTree::from_tree(&tree, c.train_beta)?))
            }
            (RewardModel::Ddt(m), ModelConfig::Ddt(c), GradientEngine::Auto) => {
                let tree = m
                    .export(Default::default())
                    .map_err(|e| DataError::parameter("initial tree", "a valid tree", e))?;
                Ok(Self::Conv(ConvTree::from_tree(&tree, c.train_beta)?))
            }
            (RewardModel::Cnn(m), _, GradientEngine::Auto) => {
                Ok(Self::Cnn(NativeCnn::from_module(&m)?))
            }
            (m, _, _) => Ok(Self::Burn(m)),
        }
    }

    fn from_snapshot(
        s: &Snapshot,
        gradient: GradientEngine,
        device: &Device,
    ) -> Result<Self, DataError> {
        Ok(match s {
            Snapshot::SimpleTree(t) => Self::Simple(t.clone()),
            Snapshot::ConvTree(t) => Self::Conv(t.clone()),
            Snapshot::Burn {
                config: ModelConfig::Cnn(c),
                params,
            } if gradient == GradientEngine::Auto => Self::Cnn(NativeCnn::new(c, params.clone())?),
            Snapshot::Burn { .. } => Self::Burn(s.module(device)?),
        })
    }

    fn snapshot(&self, model: &ModelConfig) -> Snapshot {
        match self {
            Self::Simple(t) => Snapshot::SimpleTree(t.clone()),
            Self::Conv(t) => Snapshot::ConvTree(t.clone()),
            Self::Cnn(t) => Snapshot::Burn {
                config: model.clone(),
                params: t.params().to_vec(),
            },
            Self::Burn(m) => Snapshot::Burn {
                config: model.clone(),
                params: params::flatten(m),
            },
        }
    }

    fn slot_lengths(&self) -> Vec<usize> {
        match self {
            Self::Simple(t) => t.slot_lengths(),
            Self::Conv(t) => t.slot_lengths(),
            Self::Cnn(t) => t.slot_lengths(),
            Self::Burn(m) => params::slot_lengths(m),
        }
    }

    /// One optimiser step on a batch; returns the loss before the step (no step if it is not
    /// finite).
    fn step(
        self,
        batch: &PairStates,
        adam: &mut Adam,
        lambda: f32,
        device: &Device,
    ) -> Result<(Self, f64), DataError> {
        Ok(match self {
            Self::Simple(mut t) => {
                let (loss, grads) = t.loss_and_grads(
                    &PairBatch {
                        states: batch.states.view(),
                        ranges: &batch.ranges,
                        labels: &batch.labels,
                    },
                    lambda,
                );
                let total = loss.total();
                if total.is_finite() {
                    t.apply(adam, &grads);
                }
                (Self::Simple(t), total)
            }
            Self::Conv(mut t) => {
                let batch = PairBatch {
                    states: batch.states.view(),
                    ranges: &batch.ranges,
                    labels: &batch.labels,
                };
                let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
                let (loss, grads) = t.loss_and_grads(&batch, lambda, threads)?;
                let total = loss.total();
                if total.is_finite() {
                    t.apply(adam, &grads);
                }
                (Self::Conv(t), total)
            }
            Self::Cnn(mut t) => {
                let batch = PairBatch {
                    states: batch.states.view(),
                    ranges: &batch.ranges,
                    labels: &batch.labels,
                };
                let (loss, grads) = t.loss_and_grads(&batch, crate::parallel::cores())?;
                let total = loss.total();
                if total.is_finite() {
                    t.apply(adam, &grads);
                }
                (Self::Cnn(t), total)
            }
            Self::Burn(m) => {
                let (x, sel, y) = batch.tensors(device);
                let (rewards, tree) = m.forward(x);
                let mut loss = bradley_terry_loss(rewards, sel, y);
                if let (Some(out), RewardModel::Ddt(d)) = (&tree, &m) {
                    if lambda > 0.0 {
                        loss = loss + d.routing_penalty(out, lambda);
                    }
                }
                let value = f64::from(values(loss.clone())[0]);
                if !value.is_finite() {
                    return Ok((Self::Burn(m), value));
                }
                (Self::Burn(params::adam_step(m, adam, loss)), value)
            }
        })
    }
}

/// Trains a model; returns the best by validation loss.
pub fn train(
    request: TrainRequest<'_>,
    progress: &mut dyn Progress,
) -> Result<TrainOutcome, DataError> {
    let TrainRequest {
        dataset,
        model,
        config,
        metadata,
        resample,
        checkpoint,
        resume,
        device,
    } = request;
    if config.batch_pairs == 0 || config.epochs == 0 {
        return Err(DataError::parameter(
            "batch pairs and epochs",
            ">= 1",
            format!("{} and {}", config.batch_pairs, config.epochs),
        ));
    }
    if !(config.learning_rate.is_finite() && config.learning_rate > 0.0) {
        return Err(DataError::parameter(
            "learning rate",
            "a finite number > 0",
            config.learning_rate,
        ));
    }
    let features = model_features(dataset);
    if model.input_len() != Some(features.len()) {
        return Err(DataError::parameter(
            "model input",
            format!("{} values per state (the dataset's)", features.len()),
            model
                .input_len()
                .map_or("an invalid size".to_string(), |n| n.to_string()),
        ));
    }
    let train = dataset.pair_indices(Split::Train);
    let val = dataset.pair_indices(Split::Validation);
    if train.is_empty() || val.is_empty() {
        return Err(DataError::parameter(
            "dataset",
            "training and validation pairs",
            format!("{} train, {} validation", train.len(), val.len()),
        ));
    }
    let ad = device.autodiff();
    let root = Rng::new(config.seed);
    let fingerprint = DatasetFingerprint::of(dataset);
    let (mut learner, mut adam, mut history, mut best, first_epoch, mut stopped) = match resume {
        Some(c) => {
            if c.dataset != fingerprint {
                return Err(DataError::parameter(
                    "resume: dataset",
                    format!("the checkpoint's ({:?})", c.dataset),
                    format!("{fingerprint:?}"),
                ));
            }
            let same_settings = TrainConfig {
                epochs: config.epochs,
                ..c.train.clone()
            } == *config;
            if &c.model.config() != model || !same_settings {
                return Err(DataError::parameter(
                    "resume: model and training settings",
                    "the checkpoint's (only the number of epochs may change)",
                    "different ones",
                ));
            }
            let learner = Learner::from_snapshot(&c.model, config.gradient, &ad)?;
            if c.adam.slot_lengths() != learner.slot_lengths() {
                return Err(DataError::parameter(
                    "resume: optimiser state",
                    "one slot per parameter",
                    "a mismatch",
                ));
            }
            (
                learner,
                c.adam,
                c.history,
                c.best,
                c.epochs_done + 1,
                c.stopped,
            )
        }
        None => {
            let learner = Learner::new(model, config, &ad, &mut root.fork(0))?;
            let adam = Adam::new(
                AdamSettings::new(config.learning_rate as f32, config.weight_decay),
                &learner.slot_lengths(),
            );
            (learner, adam, Vec::new(), None, 1, false)
        }
    };
    for epoch in first_epoch..=config.epochs {
        if stopped {
            break;
        }
        let t0 = Instant::now();
        let mut rng = root.fork(epoch as u64);
        let fresh = resample.map(|r| r(epoch)).transpose()?;
        let (source, train) = match &fresh {
            Some(d) => (d, d.pair_indices(Split::Train)),
            None => (dataset, train.clone()),
        };
        let batches = PreferenceDataset::batches(&train, config.batch_pairs, Some(&mut rng));
        let mut total = 0.0;
        for (k, batch) in batches.iter().enumerate() {
            let states = PairStates::gather(source, batch, &features);
            let (next, value) = learner.step(&states, &mut adam, config.penalty_lambda, &ad)?;
            learner = next;
            if !value.is_finite() {
                let kept = match (&checkpoint, epoch > 1) {
                    (Some(p), true) => format!(
                        "; the checkpoint of epoch {} is kept at {}",
                        epoch - 1,
                        p.display()
                    ),
                    _ => String::new(),
                };
                return Err(DataError::parameter(
                    format!("training loss at epoch {epoch}, batch {}", k + 1),
                    format!("a finite number (lower the learning rate?){kept}"),
                    value,
                ));
            }
            total += value;
            progress.batch(epoch, k + 1, batches.len(), total / (k + 1) as f64);
        }
        let current = learner.snapshot(model);
        let eval = evaluate_rewards(current.scorer()?.as_ref(), dataset, &val, &features)?;
        let m = EpochMetrics {
            epoch,
            train_loss: total / batches.len().max(1) as f64,
            validation_loss: eval.soft.loss,
            accuracy_soft: eval.soft.accuracy,
            accuracy_argmax: eval.argmax.map(|a| a.accuracy),
            tie_rate_soft: eval.soft.tie_rate,
            tie_rate_argmax: eval.argmax.map(|a| a.tie_rate),
            seconds: t0.elapsed().as_secs_f64(),
        };
        progress.epoch(&m);
        if best
            .as_ref()
            .is_none_or(|b: &BestModel| m.validation_loss < b.validation_loss)
        {
            best = Some(BestModel {
                epoch,
                validation_loss: m.validation_loss,
                model: current.clone(),
            });
        } else if best
            .as_ref()
            .is_some_and(|b| epoch - b.epoch >= config.patience)
        {
            stopped = true;
        }
        history.push(m);
        if let Some(path) = &checkpoint {
            Checkpoint {
                format: CHECKPOINT_FORMAT.into(),
                version: 1,
                train: config.clone(),
                dataset: fingerprint.clone(),
                epochs_done: epoch,
                model: current,
                adam: adam.clone(),
                history: history.clone(),
                best: best.clone(),
                stopped,
            }
            .write(path)?;
        }
    }
    let best = best.ok_or_else(|| DataError::parameter("epochs", ">= 1 finished", 0))?;
    Ok(TrainOutcome {
        best_tree: best.model.tree(metadata)?,
        best: best.model,
        history,
        best_epoch: best.epoch,
    })
}

/// The result of training a tree.
pub struct TreeOutcome {
    /// The tree with the best validation loss, exported.
    pub best_tree: RewardTree,
    /// Every epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The epoch of the best tree.
    pub best_epoch: usize,
}

/// Trains a reward DDT with no checkpoints; returns the best tree by validation loss.
pub fn train_ddt(
    dataset: &PreferenceDataset,
    model_config: &RewardDdtConfig,
    config: &TrainConfig,
    metadata: serde_json::Map<String, serde_json::Value>,
    progress: &mut dyn Progress,
) -> Result<TreeOutcome, DataError> {
    let model = ModelConfig::Ddt(model_config.clone());
    let mut request = TrainRequest::new(dataset, &model, config);
    request.metadata = metadata;
    let out = train(request, progress)?;
    Ok(TreeOutcome {
        best_tree: out
            .best_tree
            .ok_or_else(|| DataError::parameter("model", "a tree", "a network"))?,
        history: out.history,
        best_epoch: out.best_epoch,
    })
}
