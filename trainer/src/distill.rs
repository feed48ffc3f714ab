//! Distillation's data: the pairs a student tree learns from, labelled by its teacher. The
//! teacher is a model the project evaluates (a baseline's `model.json` or a tree) or per-state
//! rewards computed anywhere; with a model teacher on CartPole, fresh snippet pairs from both
//! starts ([`crate::fresh_pairs`]) can be added, since the teacher can score any state.

use ddt_learn::distill::{relabel, teacher_rewards};
use ddt_learn::pairs::StateRewards;

use crate::error::TrainerError;
use crate::fresh_pairs::{with_fresh_cartpole_pairs, FreshPairs};
use ddt_learn::dataset::PreferenceDataset;

/// Who labels the pairs.
pub enum Teacher<'a> {
    /// A reward model, evaluated on every observation (its soft reward).
    Model(&'a dyn StateRewards),
    /// One reward per observation row of the dataset (checked by `relabel`).
    Rewards(Vec<f32>),
}

/// A dataset relabelled by a teacher.
pub struct Taught {
    /// The pairs the student trains on: the dataset's (and any fresh ones), labelled with the
    /// teacher's preference probability.
    pub dataset: PreferenceDataset,
    /// The teacher's reward of each observation row of `dataset` (the original dataset's rows
    /// first, then any fresh ones).
    pub rewards: Vec<f32>,
    /// Observation rows of the original dataset.
    pub original_rows: usize,
}

impl Taught {
    /// The teacher's rewards of the original dataset's rows (what fidelity is measured
    /// against).
    pub fn original_rewards(&self) -> &[f32] {
        &self.rewards[..self.original_rows.min(self.rewards.len())]
    }
}

/// `dataset`'s pairs, plus `fresh` ones when given, relabelled by `teacher` (named `name` in
/// the taught dataset's labeler). `features` are the columns the teacher reads. Fresh pairs
/// need a model teacher: a rewards file covers only the dataset's own rows.
pub fn taught_dataset(
    dataset: &PreferenceDataset,
    teacher: Teacher<'_>,
    fresh: Option<FreshPairs>,
    features: &[usize],
    name: &str,
) -> Result<Taught, TrainerError> {
    let rows = dataset.observations.len();
    let (source, all_rewards) =
        match (teacher, fresh) {
            (Teacher::Model(model), Some(fresh)) => {
                let extended = with_fresh_cartpole_pairs(dataset, fresh)?;
                let rewards = teacher_rewards(model, &extended, features)?;
                (extended, rewards)
            }
            (Teacher::Model(model), None) => {
                (dataset.clone(), teacher_rewards(model, dataset, features)?)
            }
            (Teacher::Rewards(_), Some(_)) => return Err(TrainerError::parameter(
                "fresh pairs",
                "a teacher model (--teacher): a rewards file scores only the dataset's own states",
                "--teacher-rewards",
            )),
            (Teacher::Rewards(rewards), None) => (dataset.clone(), rewards),
        };
    let taught = relabel(&source, &all_rewards, name)?;
    // The fresh states were appended after the dataset's own, so its rows come first.
    Ok(Taught {
        dataset: taught,
        rewards: all_rewards,
        original_rows: rows,
    })
}
