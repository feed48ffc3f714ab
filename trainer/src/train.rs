//! Training reward models on preference datasets: the Bradley-Terry loss on summed snippet
//! rewards, the optional routing penalty, Adam with weight decay, validation every epoch and
//! early stopping on the validation loss.
//!
//! Validation runs on the exported tree through ddt-core (the code the browser runs), so the
//! accuracy reported is the accuracy of the file that is written.

use std::time::Instant;

use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor, TensorData};
use ddt_core::RewardTree;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::model::ddt::{values, RewardDdt, RewardDdtConfig};
use crate::prefs::dataset::{PreferenceDataset, Split};
use crate::rng::Rng;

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
    /// ... with the argmax reward.
    pub accuracy_argmax: f64,
    /// Fraction of validation pairs the soft reward scores equal.
    pub tie_rate_soft: f64,
    /// ... the argmax reward scores equal (common: few distinct leaf values).
    pub tie_rate_argmax: f64,
    /// Wall time of the epoch.
    pub seconds: f64,
}

/// Accuracy and loss of per-state rewards on a set of pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PairScores {
    /// Bradley-Terry loss (mean; `NaN` for argmax rewards, which are not probabilities).
    pub loss: f64,
    /// Fraction of decided pairs (label 0 or 1) ranked correctly; ties count half.
    pub accuracy: f64,
    /// Fraction of decided pairs ranked as ties.
    pub tie_rate: f64,
    /// Pairs counted.
    pub pairs: usize,
}

/// The states of a set of pairs, gathered once: the features, and which rows make each snippet.
pub struct PairStates {
    /// [M, features].
    pub states: Array2<f32>,
    /// Per pair: (rows of a, rows of b) as ranges of `states`.
    pub ranges: Vec<(std::ops::Range<usize>, std::ops::Range<usize>)>,
    /// Per pair: the label.
    pub labels: Vec<f32>,
}

impl PairStates {
    /// Gathers pairs `indices` of `dataset`, keeping `features` of each observation.
    pub fn gather(dataset: &PreferenceDataset, indices: &[usize], features: &[usize]) -> Self {
        let row = dataset.observations.row_len();
        let total: usize = indices
            .iter()
            .map(|&i| {
                dataset.snippets[dataset.pairs[i].a].len + dataset.snippets[dataset.pairs[i].b].len
            })
            .sum();
        let mut flat = Vec::with_capacity(total * features.len());
        let mut buf = vec![0.0; row];
        let mut ranges = Vec::with_capacity(indices.len());
        let mut at = 0;
        for &i in indices {
            let p = dataset.pairs[i];
            let mut span = |s: usize| {
                let start = at;
                for &r in dataset.snippet_steps(s) {
                    dataset.observations.row_into(r, &mut buf);
                    flat.extend(features.iter().map(|&j| buf[j]));
                    at += 1;
                }
                start..at
            };
            let a = span(p.a);
            let b = span(p.b);
            ranges.push((a, b));
        }
        let states = Array2::from_shape_vec((at, features.len()), flat)
            .unwrap_or_else(|_| Array2::zeros((0, features.len())));
        Self {
            states,
            ranges,
            labels: indices.iter().map(|&i| dataset.pairs[i].label).collect(),
        }
    }

    /// Scores per-state rewards `r` ([M]) on these pairs.
    pub fn score(&self, r: &[f32], with_loss: bool) -> PairScores {
        let (mut correct, mut ties, mut decided, mut loss) = (0.0f64, 0usize, 0usize, 0.0f64);
        for ((a, b), &label) in self.ranges.iter().zip(&self.labels) {
            let ra: f64 = r[a.clone()].iter().map(|&v| f64::from(v)).sum();
            let rb: f64 = r[b.clone()].iter().map(|&v| f64::from(v)).sum();
            if with_loss {
                // -[y log sigma(rb - ra) + (1 - y) log sigma(ra - rb)], stably.
                let d = rb - ra;
                let log_sig = |x: f64| -((-x).max(0.0) + (-x.abs()).exp().ln_1p());
                loss -= f64::from(label) * log_sig(d) + (1.0 - f64::from(label)) * log_sig(-d);
            }
            if label == 0.0 || label == 1.0 {
                decided += 1;
                if ra == rb {
                    ties += 1;
                    correct += 0.5;
                } else if (rb > ra) == (label == 1.0) {
                    correct += 1.0;
                }
            }
        }
        let n = self.labels.len().max(1) as f64;
        PairScores {
            loss: if with_loss { loss / n } else { f64::NAN },
            accuracy: correct / decided.max(1) as f64,
            tie_rate: ties as f64 / decided.max(1) as f64,
            pairs: self.labels.len(),
        }
    }

    /// Soft- and argmax-reward scores of an exported tree on these pairs (ddt-core inference).
    pub fn evaluate_tree(&self, tree: &RewardTree) -> Result<(PairScores, PairScores), DataError> {
        let out = tree
            .forward_batch(self.states.view())
            .map_err(|e| DataError::parameter("states", "states matching the tree's input", e))?;
        let soft = out.soft_reward.to_vec();
        let argmax = out.argmax_reward.to_vec();
        Ok((self.score(&soft, true), self.score(&argmax, false)))
    }
}

/// Pairs scored per chunk by [`evaluate_pairs`]: bounds the memory of the gathered states
/// (1024 pairs of two 10-image snippets are 64 MB of f32).
const EVAL_CHUNK_PAIRS: usize = 1024;

/// Soft- and argmax-reward scores of `tree` on pairs `indices`, gathered chunk by chunk so
/// memory stays bounded however many validation pairs there are.
pub fn evaluate_pairs(
    tree: &RewardTree,
    dataset: &PreferenceDataset,
    indices: &[usize],
    features: &[usize],
) -> Result<(PairScores, PairScores), DataError> {
    let (mut soft, mut argmax) = (PairScores::default(), PairScores::default());
    let add = |total: &mut PairScores, part: PairScores, decided: f64| {
        // Weighted by pair counts (loss) and decided-pair counts (accuracy, ties).
        let n = total.pairs as f64;
        let m = part.pairs as f64;
        total.loss = if n + m > 0.0 {
            (total.loss * n + part.loss * m) / (n + m)
        } else {
            0.0
        };
        total.accuracy += part.accuracy * decided;
        total.tie_rate += part.tie_rate * decided;
        total.pairs += part.pairs;
    };
    let mut decided_total = 0.0;
    for chunk in indices.chunks(EVAL_CHUNK_PAIRS) {
        let states = PairStates::gather(dataset, chunk, features);
        let decided = states
            .labels
            .iter()
            .filter(|&&l| l == 0.0 || l == 1.0)
            .count() as f64;
        let (s, a) = states.evaluate_tree(tree)?;
        add(&mut soft, s, decided);
        add(&mut argmax, a, decided);
        decided_total += decided;
    }
    for t in [&mut soft, &mut argmax] {
        t.accuracy /= decided_total.max(1.0);
        t.tie_rate /= decided_total.max(1.0);
    }
    argmax.loss = f64::NAN;
    Ok((soft, argmax))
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

/// The result of a training run.
pub struct TrainOutcome {
    /// The tree with the best validation loss, exported.
    pub best_tree: RewardTree,
    /// Every epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The epoch of the best tree.
    pub best_epoch: usize,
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

/// A batch as tensors: states [M, F], selection [M, 2B], labels [B].
pub fn batch_tensors(
    dataset: &PreferenceDataset,
    indices: &[usize],
    features: &[usize],
    device: &Device,
) -> (Tensor<2>, Tensor<2>, Tensor<1>) {
    let ps = PairStates::gather(dataset, indices, features);
    let (m, f) = ps.states.dim();
    let b = indices.len();
    let mut sel = vec![0.0f32; m * 2 * b];
    for (k, (ra, rb)) in ps.ranges.iter().enumerate() {
        for r in ra.clone() {
            sel[r * 2 * b + 2 * k] = 1.0;
        }
        for r in rb.clone() {
            sel[r * 2 * b + 2 * k + 1] = 1.0;
        }
    }
    let states = Tensor::from_data(
        TensorData::new(ps.states.into_raw_vec_and_offset().0, [m, f]),
        device,
    );
    let selection = Tensor::from_data(TensorData::new(sel, [m, 2 * b]), device);
    let labels = Tensor::from_data(TensorData::new(ps.labels, [b]), device);
    (states, selection, labels)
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

/// Trains a reward DDT; returns the best tree by validation loss.
pub fn train_ddt(
    dataset: &PreferenceDataset,
    model_config: &RewardDdtConfig,
    config: &TrainConfig,
    metadata: serde_json::Map<String, serde_json::Value>,
    progress: &mut dyn Progress,
) -> Result<TrainOutcome, DataError> {
    train_ddt_resampled(dataset, model_config, config, metadata, progress, None)
}

/// [`train_ddt`], optionally drawing fresh training pairs every epoch from `resample`
/// (validation always uses `dataset`'s validation pairs).
pub fn train_ddt_resampled(
    dataset: &PreferenceDataset,
    model_config: &RewardDdtConfig,
    config: &TrainConfig,
    metadata: serde_json::Map<String, serde_json::Value>,
    progress: &mut dyn Progress,
    resample: Option<Resampler<'_>>,
) -> Result<TrainOutcome, DataError> {
    if config.batch_pairs == 0 || config.epochs == 0 {
        return Err(DataError::parameter(
            "batch pairs and epochs",
            ">= 1",
            format!("{} and {}", config.batch_pairs, config.epochs),
        ));
    }
    let features = model_features(dataset);
    let device = cpu_device().autodiff();
    let root = Rng::new(config.seed);
    let mut model: RewardDdt = model_config.init(&device, &mut root.fork(0))?;
    let mut optim = AdamConfig::new()
        .with_epsilon(1e-8)
        .with_weight_decay(
            (config.weight_decay > 0.0).then(|| WeightDecayConfig::new(config.weight_decay)),
        )
        .init();
    let train = dataset.pair_indices(Split::Train);
    let val = dataset.pair_indices(Split::Validation);
    if train.is_empty() || val.is_empty() {
        return Err(DataError::parameter(
            "dataset",
            "training and validation pairs",
            format!("{} train, {} validation", train.len(), val.len()),
        ));
    }
    let mut history = Vec::new();
    let mut best: Option<(f64, usize, RewardTree)> = None;
    for epoch in 1..=config.epochs {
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
            let (x, sel, y) = batch_tensors(source, batch, &features, &device);
            let out = model.forward(x);
            let mut loss = bradley_terry_loss(out.soft_reward.clone(), sel, y);
            if config.penalty_lambda > 0.0 {
                loss = loss + model.routing_penalty(&out, config.penalty_lambda);
            }
            let value = f64::from(values(loss.clone())[0]);
            if !value.is_finite() {
                return Err(DataError::parameter(
                    format!("training loss at epoch {epoch}, batch {}", k + 1),
                    "a finite number (lower the learning rate?)",
                    value,
                ));
            }
            total += value;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(config.learning_rate, model, grads);
            progress.batch(epoch, k + 1, batches.len(), total / (k + 1) as f64);
        }
        let tree = model
            .export(metadata.clone())
            .map_err(|e| DataError::parameter("exported tree", "a valid tree", e))?;
        let (soft, argmax) = evaluate_pairs(&tree, dataset, &val, &features)?;
        let m = EpochMetrics {
            epoch,
            train_loss: total / batches.len() as f64,
            validation_loss: soft.loss,
            accuracy_soft: soft.accuracy,
            accuracy_argmax: argmax.accuracy,
            tie_rate_soft: soft.tie_rate,
            tie_rate_argmax: argmax.tie_rate,
            seconds: t0.elapsed().as_secs_f64(),
        };
        progress.epoch(&m);
        let improved = best.as_ref().is_none_or(|(l, _, _)| m.validation_loss < *l);
        history.push(m);
        if improved {
            best = Some((history[history.len() - 1].validation_loss, epoch, tree));
        } else if best
            .as_ref()
            .is_some_and(|(_, e, _)| epoch - e >= config.patience)
        {
            break;
        }
    }
    let (_, best_epoch, best_tree) =
        best.ok_or_else(|| DataError::parameter("epochs", ">= 1", 0))?;
    Ok(TrainOutcome {
        best_tree,
        history,
        best_epoch,
    })
}
