//! Preference accuracy on pairs nothing chose. Every trained cell's best epoch is picked by its
//! loss on the validation pairs that the accuracy table then scores (the paper's protocol), so
//! that table leans optimistic. Here the same models are scored on validation pairs drawn
//! afresh (data seed [`UNSEEN_SEED`]: new grids and walks over the same held-out digits), which
//! neither training nor the choice of epoch saw.

use std::time::Instant;

use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::pairs::evaluate_rewards;
use ddt_learn::train_config::model_features;
use minijinja::context;
use serde::{Deserialize, Serialize};

use crate::error::TrainerError;
use crate::recipes::GridworldDataConfig;

use super::cells::{data_stem, Kind, Run, Task};
use super::prose::passage;
use super::tables::pct;

/// Data seed of the unseen pairs (the tables' dataset is seed 0; the CartPole datasets study
/// draws seeds 0 to 9).
pub(super) const UNSEEN_SEED: u64 = 1000;

/// One model's accuracy on the unseen pairs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct UnseenCell {
    pairs: usize,
    accuracy_soft: f64,
    accuracy_argmax: Option<f64>,
    seconds: f64,
}

impl Run<'_> {
    /// `env`'s unseen pairs: as many validation pairs as the tables' dataset has, one training
    /// pair (nothing trains on this file).
    fn unseen_dataset(&mut self, env: Task) -> Result<PreferenceDataset, TrainerError> {
        let Task::Mnist(task) = env else {
            return Err(TrainerError::parameter(
                "unseen pairs",
                "an MNIST gridworld",
                env,
            ));
        };
        let (fast, pairs) = (self.sizes.data_fast, self.sizes.pairs);
        let validation = pairs.map_or_else(
            || {
                if fast {
                    GridworldDataConfig::fast(task).validation_pairs
                } else {
                    GridworldDataConfig::paper(task).validation_pairs
                }
            },
            |(_, v)| v,
        );
        let stem = format!("{}-unseen", data_stem(env, UNSEEN_SEED));
        self.dataset_file(env, &stem, fast, Some((1, validation)), UNSEEN_SEED)
    }

    fn unseen(&mut self, env: Task, kind: Kind) -> Result<UnseenCell, TrainerError> {
        let trained = self.trained(env, kind)?;
        self.cell(&format!("unseen__{env}__{kind}"), |run| {
            let t0 = Instant::now();
            let d = run.unseen_dataset(env)?;
            let pairs = d.pair_indices(Split::Validation);
            let scorer = run.scorer(&trained)?;
            let e = evaluate_rewards(scorer.as_ref(), &d, &pairs, &model_features(&d))?;
            Ok(UnseenCell {
                pairs: pairs.len(),
                accuracy_soft: e.soft.accuracy,
                accuracy_argmax: e.argmax.map(|a| a.accuracy),
                seconds: t0.elapsed().as_secs_f64(),
            })
        })
    }
}

/// The MNIST accuracy table's models scored on unseen pairs, each beside its accuracy on the
/// validation pairs that picked its epoch.
pub(super) fn unseen_pairs_table(run: &mut Run<'_>, md: &mut String) -> Result<(), TrainerError> {
    md.push_str(&passage(
        "unseen_pairs_intro",
        context! { unseen_seed => format!("{UNSEEN_SEED}") },
    )?);
    for env in Task::MNIST {
        let mut cells = Vec::new();
        let mut pairs = 0;
        for kind in [Kind::Crl, Kind::Il, Kind::Cnn] {
            let trained = run.trained(env, kind)?;
            let unseen = run.unseen(env, kind)?;
            pairs = unseen.pairs;
            cells.push(format!(
                "{} ({})",
                pct(Some(unseen.accuracy_soft)),
                pct(Some(trained.accuracy_soft))
            ));
            if kind != Kind::Cnn {
                cells.push(format!(
                    "{} ({})",
                    pct(unseen.accuracy_argmax),
                    pct(trained.accuracy_argmax)
                ));
            }
        }
        md.push_str(&format!("| {env} | {pairs} | {} |\n", cells.join(" | ")));
    }
    md.push('\n');
    Ok(())
}
