//! Fresh CartPole snippet pairs for distillation: random-policy episodes from both starts (the
//! usual one and the track's edge), cut into snippet pairs and appended to a dataset as training
//! pairs. A teacher then labels them (`ddt_learn::distill::relabel`), so a distilled tree also
//! sees states the dataset never had, where a reward's behaviour decides RL from the edge.

use crate::env::cartpole::{CartPole, StartDistribution, HORIZON};
use crate::error::TrainerError;
use crate::prefs::fragmenter::random_snippet_pairs;
use crate::prefs::trajectory::{rollout, RandomPolicy, Trajectory};
use ddt_learn::dataset::store::ObservationData;
use ddt_learn::dataset::{PairRecord, PreferenceDataset, SnippetRecord, Split};
use ddt_learn::rng::Rng;

/// Most fresh pairs one call adds (their records are allocated up front).
pub const MAX_PAIRS: usize = 1_000_000;
/// Most episodes per start (10,000 x 2 x 200 CartPole states are 64 MB of observations).
pub const MAX_EPISODES_PER_START: usize = 10_000;

/// How many fresh pairs, from how many episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FreshPairs {
    /// Training pairs added (each snippet drawn from all the fresh episodes).
    pub pairs: usize,
    /// Random-policy episodes rolled out from each of the two starts.
    pub episodes_per_start: usize,
    /// Seed of the rollouts and of the snippet draws.
    pub seed: u64,
}

/// `dataset` (a CartPole dataset: 4-D f32 states) with `fresh.pairs` training pairs appended,
/// cut from `2 * fresh.episodes_per_start` new random-policy episodes of the environment's fixed
/// horizon ([`HORIZON`] states, never terminating, as the paper's recipe) with the dataset's
/// snippet length (its first snippet's). Their labels are 0.5 until a teacher relabels them; their true returns
/// are recorded as for any CartPole snippet.
pub fn with_fresh_cartpole_pairs(
    dataset: &PreferenceDataset,
    fresh: FreshPairs,
) -> Result<PreferenceDataset, TrainerError> {
    check_cartpole(dataset)?;
    if !(1..=MAX_PAIRS).contains(&fresh.pairs)
        || !(1..=MAX_EPISODES_PER_START).contains(&fresh.episodes_per_start)
    {
        return Err(TrainerError::parameter(
            "fresh pairs and episodes per start",
            format!("1 to {MAX_PAIRS} and 1 to {MAX_EPISODES_PER_START}"),
            format!("{} and {}", fresh.pairs, fresh.episodes_per_start),
        ));
    }
    let snippet_len = dataset.snippets.first().map_or(0, |s| s.len);
    let mut out = dataset.clone();
    let root = Rng::new(fresh.seed);
    let mut rng = root.fork(1);
    let mut trajectories: Vec<Trajectory> = Vec::with_capacity(2 * fresh.episodes_per_start);
    for start in [
        StartDistribution::InDistribution,
        StartDistribution::OutOfDistribution,
    ] {
        let mut env = CartPole::new(start);
        for _ in 0..fresh.episodes_per_start {
            trajectories.push(rollout(
                &mut env,
                &mut RandomPolicy,
                HORIZON,
                &mut out.observations,
                &mut rng,
            )?);
        }
    }
    let mut offsets = Vec::with_capacity(trajectories.len());
    for t in &trajectories {
        offsets.push(out.steps.len());
        out.steps.extend_from_slice(&t.steps);
    }
    let mut rng = root.fork(2);
    for (a, b) in random_snippet_pairs(&trajectories, snippet_len, fresh.pairs, &mut rng)? {
        let first = out.snippets.len();
        for s in [a, b] {
            out.snippets.push(SnippetRecord {
                offset: offsets[s.trajectory] + s.start,
                len: s.len,
                true_return: trajectories[s.trajectory].true_return(s.start, s.len),
            });
        }
        out.pairs.push(PairRecord {
            a: first,
            b: first + 1,
            label: 0.5,
            split: Split::Train,
        });
    }
    out.meta.extra.insert(
        "fresh_pairs".into(),
        serde_json::json!({
            "pairs": fresh.pairs,
            "episodes_per_start": fresh.episodes_per_start,
            "starts": ["in_distribution", "out_of_distribution"],
            "horizon": HORIZON,
            "seed": fresh.seed,
        }),
    );
    Ok(out)
}

/// Fresh pairs need the CartPole simulator: the dataset must be one of its (4-D f32 states).
fn check_cartpole(dataset: &PreferenceDataset) -> Result<(), TrainerError> {
    let env = dataset.meta.environment.as_str();
    let f32_states = matches!(dataset.observations.data, ObservationData::F32(_));
    if env != "cartpole" || dataset.observations.shape != [4] || !f32_states {
        return Err(TrainerError::input(
            "fresh pairs",
            "a CartPole dataset (environment \"cartpole\", f32 states of shape [4]): fresh \
             snippets come from the CartPole simulator",
            format!(
                "environment {env:?}, states of shape {:?}",
                dataset.observations.shape
            ),
        ));
    }
    if dataset.snippets.is_empty() {
        return Err(TrainerError::input(
            "fresh pairs",
            "a dataset with snippets (their length is reused)",
            "none",
        ));
    }
    Ok(())
}
