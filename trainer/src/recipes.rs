//! The paper's datasets, built end to end: environment -> trajectories -> snippets -> labels.

use serde::{Deserialize, Serialize};

use crate::env::cartpole::{CartPole, StartDistribution, HORIZON, REWARD_FEATURES, STATE_NAMES};
use crate::env::gridworld::Grid;
use crate::error::TrainerError;
use crate::prefs::fragmenter::random_snippet_pairs;
use crate::prefs::gatherer::SyntheticLabeler;
use crate::prefs::trajectory::{rollout, RandomPolicy, Trajectory};
use crate::sources::mnist::DigitImages;
use ddt_learn::dataset::store::{ObservationData, ObservationStore};
use ddt_learn::dataset::{DatasetMeta, PairRecord, PreferenceDataset, SnippetRecord, Split};
use ddt_learn::rng::Rng;

/// Give up after this many labelled-pair draws per requested pair (all ties, say).
const MAX_DRAWS_PER_PAIR: usize = 1000;

/// CartPole random-policy data (the paper's Section 4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartPoleDataConfig {
    /// Episodes rolled out with the random policy (the paper: 100).
    pub episodes: usize,
    /// States per episode (200, never terminating).
    pub horizon: usize,
    /// States per snippet (20).
    pub snippet_len: usize,
    /// Training pairs (2000).
    pub train_pairs: usize,
    /// Validation pairs (200), cut from held-out episodes.
    pub validation_pairs: usize,
    /// Episodes (out of `episodes`) held out for validation pairs (10).
    pub validation_episodes: usize,
    /// How pairs are labelled.
    pub labeler: SyntheticLabeler,
}

impl CartPoleDataConfig {
    /// The paper's scale.
    pub fn paper() -> Self {
        Self {
            episodes: 100,
            horizon: HORIZON,
            snippet_len: 20,
            train_pairs: 2000,
            validation_pairs: 200,
            validation_episodes: 10,
            labeler: SyntheticLabeler::default(),
        }
    }

    /// Seconds-scale, for smoke tests.
    pub fn fast() -> Self {
        Self {
            episodes: 20,
            train_pairs: 300,
            validation_pairs: 100,
            validation_episodes: 4,
            ..Self::paper()
        }
    }
}

/// Fails once `draws` exceeds the budget for `n` pairs (a labeler that only ever sees ties).
fn draw_budget(n: usize, made: usize, draws: usize) -> Result<(), TrainerError> {
    if draws > n.max(1) * MAX_DRAWS_PER_PAIR {
        return Err(TrainerError::input(
            "pair labelling",
            format!("{n} pairs that are not ties"),
            format!("only {made} after {} draws", draws - 1),
        ));
    }
    Ok(())
}

/// Labels `n` snippet pairs drawn by `draw`, dropping ties as the labeler says.
fn labelled_pairs(
    n: usize,
    split: Split,
    labeler: &SyntheticLabeler,
    rng: &mut Rng,
    mut draw: impl FnMut(&mut Rng) -> Result<(SnippetRecord, SnippetRecord), TrainerError>,
    snippets: &mut Vec<SnippetRecord>,
    pairs: &mut Vec<PairRecord>,
) -> Result<(), TrainerError> {
    let mut made = 0;
    let mut draws = 0;
    while made < n {
        draws += 1;
        draw_budget(n, made, draws)?;
        let (a, b) = draw(rng)?;
        let Some(label) = labeler.label(a.true_return, b.true_return, rng) else {
            continue;
        };
        let ia = snippets.len();
        snippets.push(a);
        snippets.push(b);
        pairs.push(PairRecord {
            a: ia,
            b: ia + 1,
            label,
            split,
        });
        made += 1;
    }
    Ok(())
}

/// Random-policy CartPole trajectories (full 4-D states kept; the reward model reads (x, theta)),
/// cut into labelled snippet pairs. Validation pairs come only from the held-out episodes.
pub fn cartpole(config: &CartPoleDataConfig, seed: u64) -> Result<PreferenceDataset, TrainerError> {
    if config.validation_episodes >= config.episodes {
        return Err(TrainerError::parameter(
            "validation episodes",
            format!("fewer than the {} episodes", config.episodes),
            config.validation_episodes,
        ));
    }
    let root = Rng::new(seed);
    let mut rng = root.fork(1);
    let mut store = ObservationStore::new_f32(vec![4]);
    let mut env = CartPole::new(StartDistribution::InDistribution);
    let trajectories: Vec<Trajectory> = (0..config.episodes)
        .map(|_| {
            rollout(
                &mut env,
                &mut RandomPolicy,
                config.horizon,
                &mut store,
                &mut rng,
            )
        })
        .collect::<Result<_, _>>()?;
    let steps: Vec<usize> = trajectories
        .iter()
        .flat_map(|t| t.steps.iter().copied())
        .collect();
    let offsets: Vec<usize> = trajectories
        .iter()
        .scan(0, |o, t| {
            let s = *o;
            *o += t.len();
            Some(s)
        })
        .collect();
    let (train_eps, val_eps) = trajectories.split_at(config.episodes - config.validation_episodes);
    let mut snippets = Vec::new();
    let mut pairs = Vec::new();
    for (split, eps, first, n, stream) in [
        (Split::Train, train_eps, 0, config.train_pairs, 2),
        (
            Split::Validation,
            val_eps,
            train_eps.len(),
            config.validation_pairs,
            3,
        ),
    ] {
        let mut rng = root.fork(stream);
        let record = |s: crate::prefs::fragmenter::Snippet| {
            let t = &eps[s.trajectory];
            SnippetRecord {
                offset: offsets[first + s.trajectory] + s.start,
                len: s.len,
                true_return: t.true_return(s.start, s.len),
            }
        };
        labelled_pairs(
            n,
            split,
            &config.labeler,
            &mut rng,
            |r| {
                let (a, b) = random_snippet_pairs(eps, config.snippet_len, 1, r)?[0];
                Ok((record(a), record(b)))
            },
            &mut snippets,
            &mut pairs,
        )?;
    }
    let mut meta = DatasetMeta::new(
        "cartpole",
        "random policy, gymnasium CartPole-v1 dynamics, fixed horizon",
        Some(seed),
        &config.labeler.describe(),
    );
    meta.feature_names = STATE_NAMES.iter().map(|s| (*s).to_string()).collect();
    meta.reward_features = Some(REWARD_FEATURES.to_vec());
    meta.extra.insert(
        "config".into(),
        serde_json::to_value(config).unwrap_or_default(),
    );
    Ok(PreferenceDataset {
        observations: store,
        steps,
        snippets,
        pairs,
        observation_classes: None,
        meta,
    })
}

/// Which MNIST gridworld.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MnistTask {
    /// 5x5, digits {0, 1}, trajectories of 5 states.
    ZeroOne,
    /// 5x5, digits {0..3}, trajectories of 5 states.
    ZeroThree,
    /// 10x10, digits {0..9}, trajectories of 10 states.
    ZeroNine,
}

impl MnistTask {
    /// The digits shown.
    pub fn digits(self) -> Vec<u8> {
        match self {
            Self::ZeroOne => vec![0, 1],
            Self::ZeroThree => vec![0, 1, 2, 3],
            Self::ZeroNine => (0..10).collect(),
        }
    }

    /// Side of the grid (and states per trajectory): 5 for 0/1 and 0-3, 10 for 0-9.
    pub fn grid_size(self) -> usize {
        match self {
            Self::ZeroOne | Self::ZeroThree => 5,
            Self::ZeroNine => 10,
        }
    }

    /// The task whose [`Self::name`] is `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::ZeroOne, Self::ZeroThree, Self::ZeroNine]
            .into_iter()
            .find(|t| t.name() == name)
    }

    /// The environment name used in files and run directories.
    pub fn name(self) -> &'static str {
        match self {
            Self::ZeroOne => "mnist-0-1",
            Self::ZeroThree => "mnist-0-3",
            Self::ZeroNine => "mnist-0-9",
        }
    }
}

/// MNIST gridworld preference data (the paper's Section 4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridworldDataConfig {
    /// Which gridworld.
    pub task: MnistTask,
    /// Side of the grid.
    pub grid_size: usize,
    /// States per trajectory.
    pub trajectory_len: usize,
    /// Training pairs (built from training images only).
    pub train_pairs: usize,
    /// Validation pairs (built from validation images only).
    pub validation_pairs: usize,
    /// Seed of the fixed train/validation image split.
    pub split_seed: u64,
    /// How pairs are labelled.
    pub labeler: SyntheticLabeler,
    /// Each walk of a pair starts from its own uniformly drawn cell (absent or false: both from
    /// one cell, the paper's; single-state snippets need their own, or every pair is a tie).
    #[serde(default)]
    pub independent_starts: bool,
}

impl GridworldDataConfig {
    /// The paper's scale: 5x5 (10x10 for 0-9), 5 (10) states per trajectory, 30,000 training
    /// and 25,000 validation pairs (the reference code's 500 batches of 50; it resampled 150,000
    /// training pairs every epoch). Measured on 0-9 (depth 4, IL): 30,000 fixed pairs give 89.3%
    /// soft / 84.1% argmax validation accuracy, 5,000 give 87.2% / 80.4% (early stopping).
    pub fn paper(task: MnistTask) -> Self {
        let (grid_size, trajectory_len) = (task.grid_size(), task.grid_size());
        Self {
            task,
            grid_size,
            trajectory_len,
            train_pairs: 30_000,
            validation_pairs: 25_000,
            split_seed: 0,
            labeler: SyntheticLabeler::default(),
            independent_starts: false,
        }
    }

    /// Seconds-scale, for smoke tests.
    pub fn fast(task: MnistTask) -> Self {
        Self {
            train_pairs: 400,
            validation_pairs: 400,
            ..Self::paper(task)
        }
    }
}

/// The images a gridworld dataset stores (every image of its digits), and the per-digit pools
/// of store rows for each split.
pub struct GridworldImages {
    /// The store: [N, 1, 28, 28] u8, scale 1/255.
    pub store: ObservationStore,
    /// Per digit, the store rows of training images.
    pub train: Vec<Vec<usize>>,
    /// Per digit, the store rows of validation images.
    pub validation: Vec<Vec<usize>>,
    /// Per store row, the digit.
    pub digits: Vec<u8>,
}

/// Selects the images of `task`'s digits and splits them with the fixed seeded rule.
pub fn gridworld_images(images: &DigitImages, task: MnistTask, split_seed: u64) -> GridworldImages {
    let split = images.split(split_seed);
    let mut data = Vec::new();
    let mut digits = Vec::new();
    let (mut train, mut validation) = (vec![Vec::new(); 10], vec![Vec::new(); 10]);
    for d in task.digits() {
        let d = usize::from(d);
        for (src, dst) in [
            (&split.train[d], &mut train[d]),
            (&split.validation[d], &mut validation[d]),
        ] {
            for &i in src {
                dst.push(digits.len());
                digits.push(d as u8);
                data.extend_from_slice(images.image(i));
            }
        }
    }
    GridworldImages {
        store: ObservationStore {
            shape: vec![1, 28, 28],
            data: ObservationData::U8 {
                data,
                scale: 1.0 / 255.0,
            },
        },
        train,
        validation,
        digits,
    }
}

/// The growing step, snippet and pair tables of a dataset under construction.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairTables {
    /// Observation row per step.
    pub steps: Vec<usize>,
    /// Snippets (ranges of `steps`).
    pub snippets: Vec<SnippetRecord>,
    /// Labelled pairs.
    pub pairs: Vec<PairRecord>,
}

/// Draws `n` labelled pairs for one split: each pair on a fresh random grid built from that
/// split's images, both random walks starting from the same uniformly chosen cell. Used for the
/// stored dataset and for resampling training pairs every epoch.
pub fn gridworld_pairs(
    config: &GridworldDataConfig,
    imgs: &GridworldImages,
    split: Split,
    n: usize,
    rng: &mut Rng,
    out: &mut PairTables,
) -> Result<(), TrainerError> {
    let PairTables {
        steps,
        snippets,
        pairs,
    } = out;
    let pool = if split == Split::Train {
        &imgs.train
    } else {
        &imgs.validation
    };
    let digits = config.task.digits();
    let (mut made, mut draws) = (0, 0);
    while made < n {
        draws += 1;
        draw_budget(n, made, draws)?;
        let grid = Grid::random(config.grid_size, &digits, pool, rng)?;
        let start = rng.below(grid.n_states());
        let first = grid.random_walk(start, config.trajectory_len, rng);
        let start = if config.independent_starts {
            rng.below(grid.n_states())
        } else {
            start
        };
        let walks = [first, grid.random_walk(start, config.trajectory_len, rng)];
        let returns = walks
            .clone()
            .map(|w| w.iter().map(|&c| f32::from(grid.digits[c])).sum::<f32>());
        let Some(label) = config.labeler.label(returns[0], returns[1], rng) else {
            continue;
        };
        let first = snippets.len();
        for (cells, true_return) in walks.iter().zip(returns) {
            snippets.push(SnippetRecord {
                offset: steps.len(),
                len: cells.len(),
                true_return,
            });
            steps.extend(cells.iter().map(|&c| grid.images[c]));
        }
        pairs.push(PairRecord {
            a: first,
            b: first + 1,
            label,
            split,
        });
        made += 1;
    }
    Ok(())
}

/// An MNIST gridworld preference dataset.
pub fn gridworld(
    config: &GridworldDataConfig,
    images: &DigitImages,
    seed: u64,
) -> Result<PreferenceDataset, TrainerError> {
    if config.grid_size == 0 || config.trajectory_len == 0 {
        return Err(TrainerError::parameter(
            "grid size and trajectory length",
            ">= 1",
            format!("{} and {}", config.grid_size, config.trajectory_len),
        ));
    }
    let imgs = gridworld_images(images, config.task, config.split_seed);
    let root = Rng::new(seed);
    let mut t = PairTables::default();
    gridworld_pairs(
        config,
        &imgs,
        Split::Train,
        config.train_pairs,
        &mut root.fork(1),
        &mut t,
    )?;
    gridworld_pairs(
        config,
        &imgs,
        Split::Validation,
        config.validation_pairs,
        &mut root.fork(2),
        &mut t,
    )?;
    let mut meta = DatasetMeta::new(
        config.task.name(),
        &images.source,
        Some(seed),
        &config.labeler.describe(),
    );
    meta.extra.insert(
        "config".into(),
        serde_json::to_value(config).unwrap_or_default(),
    );
    Ok(PreferenceDataset {
        observations: imgs.store,
        steps: t.steps,
        snippets: t.snippets,
        pairs: t.pairs,
        observation_classes: Some(imgs.digits.iter().map(|&d| Some(u16::from(d))).collect()),
        meta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_labeler_that_only_sees_ties_fails_clearly() {
        // Snippets of one state of a fresh random-policy episode all start inside the track:
        // every return is 1, every pair a tie, and ties are dropped.
        let config = CartPoleDataConfig {
            episodes: 3,
            horizon: 1,
            snippet_len: 1,
            train_pairs: 2,
            validation_pairs: 1,
            validation_episodes: 1,
            labeler: SyntheticLabeler::default(),
        };
        let e = cartpole(&config, 0).unwrap_err().to_string();
        assert!(
            e.contains("2 pairs that are not ties") && e.contains("only 0 after 2000 draws"),
            "{e}"
        );
    }
}
