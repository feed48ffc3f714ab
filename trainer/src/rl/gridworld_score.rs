//! The paper's MNIST RL score: for each of many random grids built from validation images, the
//! learned reward of every cell gives (by value iteration) a greedy policy, evaluated exactly
//! under the true reward (the digits); score = mean_s V^pi(s) / mean_s V*(s), averaged over grids.

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use crate::env::gridworld::Grid;
use crate::error::TrainerError;
use crate::rl::value_iteration::{Policy, TabularMdp};
use crate::sources::mnist::{DigitImages, PIXELS};
use ddt_learn::pairs::StateRewards;
use ddt_learn::rng::Rng;

/// Discount of the paper's gridworlds.
pub const GAMMA: f64 = 0.9;

/// Value iteration stops when a sweep changes no value by more than this.
pub const TOLERANCE: f64 = 1e-9;

/// Settings of a gridworld evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct GridworldRlConfig {
    /// Grid side (5 for 0/1 and 0-3, 10 for 0-9).
    pub size: usize,
    /// The digits cells may show.
    pub digits: Vec<u8>,
    /// Random grids averaged over (the paper: 100).
    pub grids: usize,
    /// Seed of the grids.
    pub seed: u64,
}

/// Mean scores (fractions of optimal) over the grids.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridworldScores {
    /// Greedy policy of the soft (or only) learned reward.
    pub soft: f64,
    /// ... of the argmax reward (trees).
    pub argmax: Option<f64>,
    /// The uniformly random policy.
    pub random: f64,
    /// Grids evaluated.
    pub grids: usize,
    /// Wall time of value iteration and exact evaluation (all policies, all grids), seconds.
    pub seconds_solving: f64,
}

fn score(
    mdp: &TabularMdp,
    truth: &[f64],
    learned: &[f64],
    optimal_mean: f64,
) -> Result<f64, TrainerError> {
    let (v, _) = mdp.value_iteration(learned, TOLERANCE, 100_000)?;
    let v_pi = mdp.evaluate(truth, &Policy::Deterministic(mdp.greedy(&v)));
    Ok(mean(&v_pi) / optimal_mean)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Scores `model` on `config.grids` random grids whose images come from `pool[digit]`
/// (validation images of `images`).
pub fn gridworld_scores(
    model: &dyn StateRewards,
    images: &DigitImages,
    pool: &[Vec<usize>],
    config: &GridworldRlConfig,
) -> Result<GridworldScores, TrainerError> {
    let mut rng = Rng::new(config.seed);
    let (mut soft, mut argmax, mut random) = (0.0, 0.0, 0.0);
    let mut has_argmax = true;
    let mut solving = std::time::Duration::ZERO;
    for _ in 0..config.grids {
        let grid = Grid::random(config.size, &config.digits, pool, &mut rng)?;
        let t0 = std::time::Instant::now();
        let mdp = TabularMdp::gridworld(&grid, GAMMA);
        let truth: Vec<f64> = grid.digits.iter().map(|&d| f64::from(d)).collect();
        let (v_star, _) = mdp.value_iteration(&truth, TOLERANCE, 100_000)?;
        let optimal = mdp.evaluate(&truth, &Policy::Deterministic(mdp.greedy(&v_star)));
        let optimal_mean = mean(&optimal);
        solving += t0.elapsed();
        if optimal_mean <= 0.0 {
            // An all-zero grid: every policy is optimal.
            soft += 1.0;
            argmax += 1.0;
            random += 1.0;
            continue;
        }
        let n = grid.n_states();
        let mut states = Array2::<f32>::zeros((n, PIXELS));
        for (mut row, &img) in states.rows_mut().into_iter().zip(&grid.images) {
            for (o, &p) in row.iter_mut().zip(images.image(img)) {
                *o = f32::from(p) / 255.0;
            }
        }
        let (s, a) = model.rewards(states.view())?;
        let t0 = std::time::Instant::now();
        let to_f64 = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        soft += score(&mdp, &truth, &to_f64(&s), optimal_mean)?;
        match a {
            Some(a) => argmax += score(&mdp, &truth, &to_f64(&a), optimal_mean)?,
            None => has_argmax = false,
        }
        random += mean(&mdp.evaluate(&truth, &Policy::UniformRandom)) / optimal_mean;
        solving += t0.elapsed();
    }
    let g = config.grids.max(1) as f64;
    Ok(GridworldScores {
        soft: soft / g,
        argmax: has_argmax.then_some(argmax / g),
        random: random / g,
        grids: config.grids,
        seconds_solving: solving.as_secs_f64(),
    })
}
