//! `ddt-train bench --case ppo`: PPO on CartPole end to end (rollouts, GAE, minibatch epochs,
//! Adam), the paper's settings, ground-truth reward, from the edge; on the calling thread, once
//! with the hand-derived gradient and once with burn's autodiff (the path before), same seed.
//!
//! Beside the two times it states the run's arithmetic: the multiply-adds of every minibatch's
//! forward and backward passes and of the rollouts' policy and value calls, and the time that
//! arithmetic takes at the rate this machine's matrix product (ndarray, f32) reaches on the
//! minibatch's largest product, measured in the same run: the compute bound.

use std::time::Instant;

use ndarray::Array2;

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::rl::actor_critic::multiply_adds;
use crate::rl::ppo::{
    evaluate_policy, train_ppo, PpoConfig, PpoGradient, ReturnStats, RewardSource,
};

/// One engine's run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PpoRun {
    /// Training wall time, seconds.
    pub seconds: f64,
    /// Environment steps per second of training.
    pub steps_per_second: f64,
    /// The trained policy's mean true return over 100 deterministic episodes from the edge.
    pub mean_return: f64,
}

/// The PPO case.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PpoBenchResult {
    /// Environment steps trained (whole rollouts).
    pub steps: usize,
    /// Hand-derived gradient.
    pub hand_derived: PpoRun,
    /// burn 0.22.1 autodiff (ndarray backend).
    pub autodiff: PpoRun,
    /// Floating-point operations of the run's network arithmetic (2 per multiply-add).
    pub flops: f64,
    /// f32 matrix-product rate measured here on [batch, 64] x [64, 64], FLOP/s.
    pub matmul_flops_per_second: f64,
}

impl PpoBenchResult {
    /// The time the run's arithmetic takes at the measured matrix-product rate.
    pub fn bound_seconds(&self) -> f64 {
        self.flops / self.matmul_flops_per_second
    }
}

/// Network FLOPs of a PPO run of `config`: per transition, one actor and one critic forward in
/// the rollout, and `epochs` forward and backward passes in the minibatches.
pub fn ppo_flops(config: &PpoConfig) -> f64 {
    let m = config.n_envs * config.n_steps;
    let transitions = (config.total_steps.div_ceil(m) * m) as f64;
    let (forward, backward) = multiply_adds(config.hidden);
    let per_transition =
        forward as f64 * (1.0 + config.epochs as f64) + backward as f64 * config.epochs as f64;
    2.0 * transitions * per_transition
}

/// The f32 matrix-product rate on a minibatch's hidden layer, [rows, width] x [width, width],
/// repeated for at least `min_seconds`.
pub fn matmul_rate(rows: usize, width: usize, min_seconds: f64) -> f64 {
    let a = Array2::from_shape_fn((rows, width), |(i, j)| ((i * 7 + j) % 13) as f32 * 0.1);
    let b = Array2::from_shape_fn((width, width), |(i, j)| ((i + 3 * j) % 11) as f32 * 0.1);
    let mut products = 0usize;
    let mut sink = 0.0f32;
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < min_seconds || products < 10 {
        let c = a.dot(&b);
        sink += c[[products % rows, 0]];
        products += 1;
    }
    std::hint::black_box(sink);
    2.0 * (rows * width * width * products) as f64 / t0.elapsed().as_secs_f64()
}

fn run_one(config: &PpoConfig, gradient: PpoGradient) -> Result<PpoRun, TrainerError> {
    let start = StartDistribution::OutOfDistribution;
    let t0 = Instant::now();
    let policy = train_ppo(
        &PpoConfig {
            gradient,
            ..config.clone()
        },
        start,
        &RewardSource::GroundTruth,
    )?;
    let seconds = t0.elapsed().as_secs_f64();
    let m = config.n_envs * config.n_steps;
    let steps = config.total_steps.div_ceil(m) * m;
    let returns = evaluate_policy(&policy, start, 100, 1_000 + config.seed);
    Ok(PpoRun {
        seconds,
        steps_per_second: steps as f64 / seconds,
        mean_return: ReturnStats::of(&returns).mean,
    })
}

/// Trains `config` (ground truth, from the edge) with both gradients on this thread;
/// `on_engine` hears each engine's name before it starts.
pub fn bench_ppo(
    config: &PpoConfig,
    on_engine: &dyn Fn(&str),
) -> Result<PpoBenchResult, TrainerError> {
    on_engine("hand-derived gradient");
    let hand_derived = run_one(config, PpoGradient::HandDerived)?;
    on_engine("burn autodiff");
    let autodiff = run_one(config, PpoGradient::Autodiff)?;
    let m = config.n_envs * config.n_steps;
    Ok(PpoBenchResult {
        steps: config.total_steps.div_ceil(m) * m,
        hand_derived,
        autodiff,
        flops: ppo_flops(config),
        matmul_flops_per_second: matmul_rate(config.batch_size, config.hidden, 1.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flops_of_the_paper_run() {
        // 49 rollouts of 10,240 transitions; per transition 8,896 forward multiply-adds x 21
        // and 17,280 backward x 20.
        let f = ppo_flops(&PpoConfig::default());
        let expected = 2.0 * 49.0 * 10_240.0 * (8_896.0 * 21.0 + 17_280.0 * 20.0);
        assert_eq!(f, expected);
    }

    #[test]
    fn a_toy_bench_runs_both_engines() {
        let config = PpoConfig {
            n_envs: 2,
            n_steps: 64,
            batch_size: 64,
            epochs: 1,
            total_steps: 128,
            hidden: 8,
            ..PpoConfig::default()
        };
        let heard = std::sync::Mutex::new(Vec::new());
        let r = bench_ppo(&config, &|e| heard.lock().unwrap().push(e.to_string())).unwrap();
        assert_eq!(r.steps, 128);
        assert_eq!(heard.into_inner().unwrap().len(), 2);
        assert!(r.hand_derived.seconds > 0.0 && r.autodiff.seconds > 0.0);
        assert!(r.matmul_flops_per_second > 0.0 && r.bound_seconds() > 0.0);
    }
}
