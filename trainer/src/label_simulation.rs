//! `ddt-train label simulate`: label efficiency with a simulated labeller (the dataset's own
//! labels). A session starts from [`FIRST_RANDOM`] random labels; every [`QUERY_BATCH`] more
//! labels a tree is trained from scratch on the labels so far (the dataset's preset settings) and
//! the next pairs are chosen by the strategy ([`ddt_learn::query`], the browser's code) with that
//! tree; at each budget the tree's accuracy on the test pairs is recorded.
//!
//! Which pairs choose and which measure: the labels within the budget are all the session has.
//! Every [`HOLD_OUT_EVERY`]th label (the 5th, 10th, ...: two of the first ten, as the label tab
//! holds out a person's answers) validates, picking the best epoch and stopping training; the
//! rest train. The dataset's validation pairs are the **test set**: never trained on, never used
//! to pick an epoch or to stop, only scored once per budget on the tree the labels picked.

use ddt_core::RewardTree;
use ddt_learn::dataset::human::is_held_out;
use ddt_learn::pairs::{evaluate_pairs, StateRewards};
use ddt_learn::query::{next_queries, QueryStrategy};
use ddt_learn::rng::Rng;
use serde::{Deserialize, Serialize};

use crate::error::TrainerError;
use crate::train::{train, TrainRequest};
use ddt_learn::config::ModelConfig;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::metrics::Silent;
use ddt_learn::train_config::{model_features, TrainConfig};

/// Labels before the first tree (picked at random whatever the strategy).
pub const FIRST_RANDOM: usize = 10;
/// Labels added between trees.
pub const QUERY_BATCH: usize = 10;
pub use ddt_learn::dataset::human::HOLD_OUT_EVERY;

/// One budget of one session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BudgetPoint {
    /// The strategy.
    pub strategy: QueryStrategy,
    /// The session's seed.
    pub seed: u64,
    /// Labels used.
    pub labels: usize,
    /// Accuracy on the test pairs (the dataset's validation pairs, unseen by training and by
    /// the choice of epoch) of the tree the labels picked (soft reward).
    pub accuracy_soft: f64,
    /// ... argmax reward.
    pub accuracy_argmax: Option<f64>,
    /// Accuracy on the held-out labels that picked the epoch (soft reward): what a session
    /// would see of itself (a few labels, and under uncertain sampling the hardest, so it
    /// errs either way).
    #[serde(default)]
    pub selection_accuracy_soft: Option<f64>,
}

/// `dataset` with the `labelled` pairs (indices of its training pairs, in the order labelled)
/// as its only pairs: every [`HOLD_OUT_EVERY`]th of them validates, the rest train. None of the
/// dataset's validation pairs (the test set) is in it.
pub fn labelled_subset(dataset: &PreferenceDataset, labelled: &[usize]) -> PreferenceDataset {
    let mut d = dataset.clone();
    d.pairs = labelled
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let mut p = dataset.pairs[i];
            p.split = if is_held_out(k) {
                Split::Validation
            } else {
                Split::Train
            };
            p
        })
        .collect();
    d
}

/// What one budget's tree scored.
struct Scored {
    tree: RewardTree,
    test_soft: f64,
    test_argmax: Option<f64>,
    selection_soft: f64,
}

/// Trains `model` on `labelled` pairs of `dataset` ([`labelled_subset`]); the tree of the best
/// epoch on the held-out labels, scored on the dataset's validation pairs (`test`).
fn train_on(
    dataset: &PreferenceDataset,
    labelled: &[usize],
    test: &[usize],
    features: &[usize],
    model: &ModelConfig,
    config: &TrainConfig,
) -> Result<Scored, TrainerError> {
    let subset = labelled_subset(dataset, labelled);
    let out = train(TrainRequest::new(&subset, model, config), &mut Silent)?;
    let selection_soft = out.history[out.best_epoch - 1].accuracy_soft;
    let tree = out
        .best_tree
        .ok_or_else(|| TrainerError::parameter("model", "a tree", "a baseline"))?;
    let (soft, argmax) = evaluate_pairs(&tree, dataset, test, features)?;
    Ok(Scored {
        tree,
        test_soft: soft.accuracy,
        test_argmax: (argmax.pairs > 0).then_some(argmax.accuracy),
        selection_soft,
    })
}

/// One simulated session: the accuracy at each of `budgets` (ascending; at most the training
/// pairs) with `strategy`, seed `seed` (the first labels, the candidates and the trees' seeds).
pub fn simulate(
    dataset: &PreferenceDataset,
    model: &ModelConfig,
    config: &TrainConfig,
    strategy: QueryStrategy,
    budgets: &[usize],
    seed: u64,
) -> Result<Vec<BudgetPoint>, TrainerError> {
    let features = model_features(dataset);
    let train_pairs = dataset.pair_indices(Split::Train);
    let test = dataset.pair_indices(Split::Validation);
    if test.is_empty() {
        return Err(TrainerError::parameter(
            "--data",
            "a dataset with validation pairs (the test set that scores each budget's tree)",
            "none",
        ));
    }
    let last = budgets.iter().copied().max().unwrap_or(0);
    if last > train_pairs.len() || budgets.iter().any(|&b| b < FIRST_RANDOM) {
        return Err(TrainerError::parameter(
            "--budget",
            format!(
                "label counts from {FIRST_RANDOM} to the dataset's {} training pairs",
                train_pairs.len()
            ),
            format!("{budgets:?}"),
        ));
    }
    let mut rng = Rng::new(seed).fork(7);
    let mut config = config.clone();
    config.seed = seed;
    let mut labelled = next_queries(
        QueryStrategy::Random,
        &train_pairs,
        FIRST_RANDOM,
        None,
        dataset,
        &features,
        &mut rng,
    )?;
    let mut points = Vec::new();
    loop {
        let scored = train_on(dataset, &labelled, &test, &features, model, &config)?;
        if budgets.contains(&labelled.len()) {
            points.push(BudgetPoint {
                strategy,
                seed,
                labels: labelled.len(),
                accuracy_soft: scored.test_soft,
                accuracy_argmax: scored.test_argmax,
                selection_accuracy_soft: Some(scored.selection_soft),
            });
        }
        if labelled.len() >= last {
            return Ok(points);
        }
        // The next budget may be nearer than a whole batch.
        let next = budgets
            .iter()
            .copied()
            .filter(|&b| b > labelled.len())
            .min()
            .unwrap_or(last);
        let k = QUERY_BATCH.min(next - labelled.len());
        let pool: Vec<usize> = train_pairs
            .iter()
            .copied()
            .filter(|i| !labelled.contains(i))
            .collect();
        let scorer: &dyn StateRewards = &scored.tree;
        labelled.extend(next_queries(
            strategy,
            &pool,
            k,
            Some(scorer),
            dataset,
            &features,
            &mut rng,
        )?);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recipes::{cartpole, CartPoleDataConfig};
    use ddt_learn::presets::{self, ModelKind, Preset};

    #[test]
    fn a_sessions_trees_never_see_the_test_pairs() {
        let d = cartpole(&CartPoleDataConfig::fast(), 3).unwrap();
        let train_pairs = d.pair_indices(Split::Train);
        let labelled: Vec<usize> = train_pairs.iter().copied().take(12).collect();
        let sub = labelled_subset(&d, &labelled);
        // Only the 12 labelled pairs, in order; the 5th and 10th validate.
        assert_eq!(sub.pairs.len(), 12);
        for (k, (p, &i)) in sub.pairs.iter().zip(&labelled).enumerate() {
            assert_eq!(
                (p.a, p.b, p.label),
                (d.pairs[i].a, d.pairs[i].b, d.pairs[i].label)
            );
            let held = k == 4 || k == 9;
            assert_eq!(p.split == Split::Validation, held, "label {k}");
        }
        // None of the dataset's validation (test) pairs is among them.
        let test: Vec<(usize, usize)> = d
            .pair_indices(Split::Validation)
            .iter()
            .map(|&i| (d.pairs[i].a, d.pairs[i].b))
            .collect();
        assert!(sub.pairs.iter().all(|p| !test.contains(&(p.a, p.b))));
    }

    #[test]
    fn a_budget_is_scored_on_the_test_pairs_by_the_tree_its_labels_picked() {
        let d = cartpole(&CartPoleDataConfig::fast(), 3).unwrap();
        let p = presets::preset_values(&d.meta.environment, Preset::Fast, ModelKind::Ddt);
        let model = presets::default_model(&d, ModelKind::Ddt, &p).unwrap();
        let config = presets::default_train(&p);
        let points = simulate(&d, &model, &config, QueryStrategy::Random, &[10], 1).unwrap();
        assert_eq!(points.len(), 1);
        // The same first labels and training, scored again here on the test pairs.
        let mut rng = Rng::new(1).fork(7);
        let features = model_features(&d);
        let labelled = next_queries(
            QueryStrategy::Random,
            &d.pair_indices(Split::Train),
            FIRST_RANDOM,
            None,
            &d,
            &features,
            &mut rng,
        )
        .unwrap();
        let mut c = config.clone();
        c.seed = 1;
        let out = train(
            TrainRequest::new(&labelled_subset(&d, &labelled), &model, &c),
            &mut Silent,
        )
        .unwrap();
        let tree = out.best_tree.unwrap();
        let (soft, _) =
            evaluate_pairs(&tree, &d, &d.pair_indices(Split::Validation), &features).unwrap();
        assert_eq!(points[0].accuracy_soft, soft.accuracy);
        assert_eq!(
            points[0].selection_accuracy_soft,
            Some(out.history[out.best_epoch - 1].accuracy_soft)
        );
    }
}
