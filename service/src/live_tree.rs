//! The tree a pool's answers train while people label: after every `--retrain-every` new
//! answers the consensus so far (the export's majority labels, every fifth pool pair held out)
//! trains a reward tree with the environment's preset (ddt-learn, the code `ddt-train train`
//! runs), on a blocking thread so no request waits. Its agreement with the held-out consensus
//! is what the admin watches; under the `uncertain` rule the pairs it is least sure about go
//! out first.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use ddt_core::RewardTree;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::presets::{default_model, default_train, preset_values, ModelKind, Preset};
use ddt_learn::query::preference_probabilities;
use ddt_learn::rlhf::retrain::{can_train, train_from};
use ddt_learn::train_config::model_features;

use crate::error::ServiceError;

/// What the admin sees of a pool's live tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveTreeInfo {
    /// Counts the trees of this pool since the service started, from 1.
    pub version: u64,
    /// Answers (not skips) it was trained on.
    pub answers: usize,
    /// Consensus pairs: training and held out.
    pub train_pairs: usize,
    /// Held-out consensus pairs.
    pub validation_pairs: usize,
    /// Its soft-reward agreement with the held-out consensus (the epoch it picked).
    pub validation_agreement: f64,
    /// The epoch kept.
    pub best_epoch: usize,
    /// Training time, seconds.
    pub seconds: f64,
    /// When it was done (ms since the epoch).
    pub trained_ms: i64,
}

/// A pool's live tree.
#[derive(Debug, Clone)]
pub struct LiveTree {
    /// Its numbers.
    pub info: LiveTreeInfo,
    /// The tree (the explorer's format).
    pub tree: Arc<RewardTree>,
}

/// Trains the tree of `consensus` (None when it lacks a training or a held-out pair).
pub fn train_tree(
    consensus: &PreferenceDataset,
    answers: usize,
    version: u64,
) -> Result<Option<LiveTree>, ServiceError> {
    if !can_train(consensus) {
        return Ok(None);
    }
    let t0 = std::time::Instant::now();
    let preset = preset_values(&consensus.meta.environment, Preset::Paper, ModelKind::Ddt);
    let model = default_model(consensus, ModelKind::Ddt, &preset)?;
    let outcome = train_from(consensus, &model, &default_train(&preset), None)?;
    let Some(tree) = outcome.best_tree else {
        return Ok(None);
    };
    let best = outcome
        .history
        .iter()
        .find(|m| m.epoch == outcome.best_epoch);
    let count = |s: Split| consensus.pairs.iter().filter(|p| p.split == s).count();
    Ok(Some(LiveTree {
        info: LiveTreeInfo {
            version,
            answers,
            train_pairs: count(Split::Train),
            validation_pairs: count(Split::Validation),
            validation_agreement: best.map_or(0.0, |m| m.accuracy_soft),
            best_epoch: outcome.best_epoch,
            seconds: t0.elapsed().as_secs_f64(),
            trained_ms: crate::clock::now_ms(),
        },
        tree: Arc::new(tree),
    }))
}

/// `pairs` (pool pair indices) ordered most uncertain first under `tree`: P(b better) nearest
/// 1/2 (the label tab's rule over the whole set), ties in the given order.
pub fn most_uncertain_first(
    tree: &RewardTree,
    pool: &PreferenceDataset,
    pairs: &[usize],
) -> Result<Vec<usize>, ServiceError> {
    let p = preference_probabilities(tree, pool, pairs, &model_features(pool))?;
    let mut order: Vec<usize> = (0..pairs.len()).collect();
    order.sort_by(|&i, &j| {
        (p[i] - 0.5)
            .abs()
            .total_cmp(&(p[j] - 0.5).abs())
            .then(i.cmp(&j))
    });
    Ok(order.into_iter().map(|k| pairs[k]).collect())
}
