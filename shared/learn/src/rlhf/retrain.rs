//! Retraining a round's trees: the tree the agent's reward comes from, and the ensemble whose
//! disagreement picks queries, each trained on bootstrap resamples of the training pairs. A tree
//! continues from its previous weights (warm start; fresh Adam moments) unless asked to start
//! over, with `train`'s early stopping on the validation pairs.

use crate::config::ModelConfig;
use crate::dataset::{PreferenceDataset, Split};
use crate::error::LearnError;
use crate::learner::NativeLearner;
use crate::metrics::{Silent, TrainOutcome};
use crate::rng::Rng;
use crate::session::TrainSession;
use crate::snapshot::Snapshot;
use crate::train_config::TrainConfig;

/// Whether `dataset` has what a training run needs: a training and a validation pair.
pub fn can_train(dataset: &PreferenceDataset) -> bool {
    let has = |s: Split| dataset.pairs.iter().any(|p| p.split == s);
    has(Split::Train) && has(Split::Validation)
}

/// Trains `model` on `dataset` from `previous` (warm start) or, when `None`, from the seeded
/// initialisation of `config.seed` (as `train` does).
pub fn train_from(
    dataset: &PreferenceDataset,
    model: &ModelConfig,
    config: &TrainConfig,
    previous: Option<&Snapshot>,
) -> Result<TrainOutcome, LearnError> {
    let learner = match previous {
        Some(s) => {
            if &s.config() != model {
                return Err(LearnError::config(
                    "warm start",
                    "a snapshot of the loop's model",
                    "another model",
                ));
            }
            NativeLearner::from_snapshot(s, config.gradient)?
        }
        None => NativeLearner::init(
            model,
            config.gradient,
            &mut TrainSession::<NativeLearner>::init_rng(config),
        )?,
    }
    .ok_or_else(|| {
        LearnError::config(
            "gradient",
            "a model with a hand-derived gradient (the loop trains without burn)",
            "autodiff",
        )
    })?;
    let mut session = TrainSession::new(dataset, model, config, learner)?;
    session.run_while(|| true, &mut Silent)?;
    session.finish(Default::default())
}

/// `dataset` with its training pairs replaced by as many drawn with replacement (validation
/// pairs as they are).
pub fn bootstrap(dataset: &PreferenceDataset, rng: &mut Rng) -> PreferenceDataset {
    let train = dataset.pair_indices(Split::Train);
    let mut d = dataset.clone();
    d.pairs = dataset
        .pairs
        .iter()
        .copied()
        .filter(|p| p.split == Split::Validation)
        .collect();
    d.pairs
        .extend((0..train.len()).map(|_| dataset.pairs[train[rng.below(train.len())]]));
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{DatasetMeta, PairRecord};
    use crate::presets::{default_model, default_train, preset_values, ModelKind, Preset};
    use crate::rlhf::clips::{ClipSet, Episode};
    use crate::rlhf::labels::{append_answers, empty_like};

    /// Clips of one feature whose true reward is the feature itself, answered by the oracle.
    fn toy(seed: u64, n: usize) -> PreferenceDataset {
        let mut rng = Rng::new(seed);
        let values: Vec<f32> = (0..n * 8).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let e = Episode {
            observations: values.clone(),
            rewards: values.iter().map(|&v| f32::from(v > 0.0)).collect(),
        };
        let set = ClipSet::cut(&[e], 1, 4).unwrap();
        let pairs = set.candidate_pairs(n, n, &mut rng).unwrap();
        let (pool, _) = set
            .pool(&pairs, DatasetMeta::new("toy", "test", None, "oracle"))
            .unwrap();
        let answers: Vec<(usize, f32)> = pool
            .pairs
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    i,
                    f32::from(pool.snippets[p.b].true_return > pool.snippets[p.a].true_return),
                )
            })
            .collect();
        let mut d = empty_like(pool.meta.clone(), 1);
        append_answers(&mut d, &pool, &answers, 0, "toy").unwrap();
        d
    }

    fn settings(d: &PreferenceDataset) -> (ModelConfig, TrainConfig) {
        let p = preset_values("cartpole", Preset::Paper, ModelKind::Ddt);
        (
            default_model(d, ModelKind::Ddt, &p).unwrap(),
            TrainConfig {
                epochs: 3,
                patience: 10,
                ..default_train(&p)
            },
        )
    }

    #[test]
    fn a_warm_start_continues_from_the_previous_weights() {
        let d = toy(1, 60);
        let (model, config) = settings(&d);
        let first = train_from(&d, &model, &config, None).unwrap();
        // A warm start begins at the previous model: with a learning rate of 1e-30 (steps far
        // below f32's resolution of these weights) its one epoch ends exactly there.
        let frozen = TrainConfig {
            learning_rate: 1e-30,
            epochs: 1,
            ..config.clone()
        };
        let warm = train_from(&d, &model, &frozen, Some(&first.best)).unwrap();
        assert_eq!(warm.best, first.best);
        let cold = train_from(&d, &model, &frozen, None).unwrap();
        assert_ne!(cold.best, first.best);
        // And with learning, the warm start's validation loss starts where the first run ended.
        let more = train_from(&d, &model, &config, Some(&first.best)).unwrap();
        let ended = first.history[first.best_epoch - 1].validation_loss;
        assert!(
            more.history
                .iter()
                .map(|m| m.validation_loss)
                .fold(f64::INFINITY, f64::min)
                <= ended + 0.05,
            "{ended} {:?}",
            more.history
        );
        let ModelConfig::Ddt(c) = &model else {
            unreachable!("a tree preset")
        };
        let shallower = ModelConfig::Ddt(crate::config::RewardDdtConfig {
            depth: 1,
            ..c.clone()
        });
        let err = train_from(&d, &shallower, &config, Some(&first.best))
            .err()
            .unwrap();
        assert!(err.to_string().contains("warm start"), "{err}");
    }

    #[test]
    fn a_bootstrap_keeps_the_validation_pairs_and_resamples_the_rest() {
        let d = toy(2, 40);
        let b = bootstrap(&d, &mut Rng::new(5));
        let count =
            |d: &PreferenceDataset, s: Split| d.pairs.iter().filter(|p| p.split == s).count();
        assert_eq!(count(&b, Split::Validation), count(&d, Split::Validation));
        assert_eq!(count(&b, Split::Train), count(&d, Split::Train));
        let train: Vec<PairRecord> = d
            .pairs
            .iter()
            .copied()
            .filter(|p| p.split == Split::Train)
            .collect();
        assert!(b
            .pairs
            .iter()
            .all(|p| p.split == Split::Validation || train.contains(p)));
        // 32 draws with replacement from 32 repeat some pair (1 - 32!/32^32 ~ 1).
        let distinct: std::collections::HashSet<(usize, usize)> = b
            .pairs
            .iter()
            .filter(|p| p.split == Split::Train)
            .map(|p| (p.a, p.b))
            .collect();
        assert!(distinct.len() < train.len());
        assert!(can_train(&d) && !can_train(&empty_like(d.meta.clone(), 1)));
    }
}
