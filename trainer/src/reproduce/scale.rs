//! How big a reproduction is: its [`Scale`] (smoke, fast, paper), which experiments run, and
//! the sizes each scale gives every cell.

use ddt_learn::presets::Preset;
use serde::{Deserialize, Serialize};

/// The scale of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Toy sizes for the test command (a minute in a debug build).
    Smoke,
    /// Minutes: the `fast` data and training presets, PPO 100k steps x 2 seeds.
    Fast,
    /// The paper: its datasets and settings, PPO 500k steps x 10 seeds x 100 episodes.
    Paper,
}

/// Which of the paper's experiments a reproduction runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiments {
    /// CartPole and MNIST.
    All,
    /// CartPole: the trees' and the MLP's training, PPO in and out of distribution.
    Cartpole,
    /// MNIST gridworlds: training, value-iteration RL scores, validation accuracy.
    Mnist,
}

impl Experiments {
    pub(super) fn cartpole(self) -> bool {
        self != Self::Mnist
    }

    pub(super) fn mnist(self) -> bool {
        self != Self::Cartpole
    }
}

pub(super) struct Sizes {
    pub(super) data_fast: bool,
    pub(super) train_preset: Preset,
    pub(super) epochs: Option<usize>,
    pub(super) pairs: Option<(usize, usize)>,
    pub(super) ppo_steps: usize,
    pub(super) ppo_seeds: u64,
    pub(super) episodes: usize,
    pub(super) grids: usize,
    /// CartPole trees (seeds 0..n) whose out-of-distribution RL is compared with what the tree
    /// asks of the pole at the track's edge (one PPO seed each).
    pub(super) tree_seeds: u64,
    /// MNIST CRL trees (seeds 0..n) trained with the reference code's CRL settings.
    pub(super) reference_seeds: u64,
    /// CartPole datasets (data seeds 0..n) whose trees' and MLPs' out-of-distribution RL is
    /// compared (one PPO seed each).
    pub(super) data_seeds: u64,
    /// Random-policy episodes per start behind the fresh pairs of the CartPole distillation.
    pub(super) fresh_episodes: usize,
}

pub(super) fn sizes(scale: Scale) -> Sizes {
    match scale {
        Scale::Smoke => Sizes {
            data_fast: true,
            train_preset: Preset::Fast,
            epochs: Some(1),
            pairs: Some((120, 60)),
            ppo_steps: 4096,
            ppo_seeds: 1,
            episodes: 10,
            grids: 5,
            tree_seeds: 2,
            reference_seeds: 1,
            data_seeds: 2,
            fresh_episodes: 3,
        },
        Scale::Fast => Sizes {
            data_fast: true,
            train_preset: Preset::Fast,
            epochs: None,
            pairs: None,
            ppo_steps: 100_000,
            ppo_seeds: 2,
            episodes: 100,
            grids: 100,
            tree_seeds: 3,
            reference_seeds: 3,
            data_seeds: 3,
            fresh_episodes: 20,
        },
        Scale::Paper => Sizes {
            data_fast: false,
            train_preset: Preset::Paper,
            epochs: None,
            pairs: None,
            ppo_steps: 500_000,
            ppo_seeds: 10,
            episodes: 100,
            grids: 100,
            tree_seeds: 10,
            reference_seeds: 5,
            data_seeds: 10,
            fresh_episodes: 50,
        },
    }
}
