//! PPO on CartPole, in one module in the style of CleanRL: vectorised environments, GAE, the
//! clipped surrogate objective, a value loss, an entropy bonus, minibatch epochs, gradient-norm
//! clipping; separate 64x64 tanh actor and critic MLPs trained with Adam.
//!
//! The reward during training comes from a [`RewardSource`]: the ground truth, or a learned
//! reward (a tree's soft or argmax reward, a baseline) computed on (x, theta) of each new state.
//! Episodes are the paper's fixed-horizon CartPole (`env::cartpole`): 200 steps, never ending
//! early, even when the pole falls or the cart leaves the track (the time limit is bootstrapped
//! with the critic's value). The true return is the number of the 200 states inside the track
//! with the pole within 12 degrees. (With gymnasium's termination a start at x > 2.4 would end at
//! once, and a learned reward's arbitrary offset would decide whether ending early pays.)
//!
//! The networks are plain f32 parameters ([`ActorCritic`]): rollouts pass every environment's
//! observation through both networks in one batch per step, and each minibatch's loss gradient
//! is derived by hand (`actor_critic`, batched matrix products). burn's autodiff of the same loss (`ppo_autodiff`, feature `burn`) is the
//! reference it is tested against, and can train instead ([`PpoGradient::Autodiff`]).

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::actor_critic::{ActorCritic, LossCoefficients, Minibatch, PlainMlp, OBS};
use crate::env::cartpole::{CartPole, StartDistribution, HORIZON, REWARD_FEATURES};
use crate::env::Environment;
use crate::error::TrainerError;
use ddt_learn::adam::{Adam, AdamSettings};
use ddt_learn::pairs::StateRewards;
use ddt_learn::rlhf::clips::Episode;
use ddt_learn::rng::Rng;

/// How each minibatch's gradient is computed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum PpoGradient {
    /// Derived by hand (`actor_critic`).
    #[default]
    HandDerived,
    /// burn's autodiff of the same loss (the path before; slower, the tests' reference).
    #[cfg(feature = "burn")]
    Autodiff,
}

/// PPO's hyperparameters (defaults: the paper's, via stable-baselines3 where it is silent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    /// Parallel environments (5).
    pub n_envs: usize,
    /// Steps per environment per rollout (2048).
    pub n_steps: usize,
    /// Minibatch size (1024).
    pub batch_size: usize,
    /// Passes over each rollout (20).
    pub epochs: usize,
    /// Adam learning rate (1e-3).
    pub learning_rate: f32,
    /// Discount (0.98).
    pub gamma: f64,
    /// GAE lambda (0.8).
    pub gae_lambda: f64,
    /// Ratio clip (0.2).
    pub clip: f32,
    /// Entropy bonus coefficient (0.0, SB3's default; the term is computed and logged).
    pub entropy_coef: f32,
    /// Value loss coefficient (0.5).
    pub value_coef: f32,
    /// Global gradient-norm clip (0.5).
    pub max_grad_norm: f32,
    /// Environment steps in all (500,000).
    pub total_steps: usize,
    /// Hidden width of actor and critic (64, two layers).
    pub hidden: usize,
    /// Seed of initialisation, environments and minibatches.
    pub seed: u64,
    /// How minibatch gradients are computed (hand-derived).
    #[serde(default)]
    pub gradient: PpoGradient,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            n_envs: 5,
            n_steps: 2048,
            batch_size: 1024,
            epochs: 20,
            learning_rate: 1e-3,
            gamma: 0.98,
            gae_lambda: 0.8,
            clip: 0.2,
            entropy_coef: 0.0,
            value_coef: 0.5,
            max_grad_norm: 0.5,
            total_steps: 500_000,
            hidden: 64,
            seed: 0,
            gradient: PpoGradient::HandDerived,
        }
    }
}

/// Where the training reward comes from.
pub enum RewardSource<'a> {
    /// The true per-state reward: 1 inside the track with the pole within 12 degrees, else 0.
    GroundTruth,
    /// A learned reward on (x, theta): `argmax` picks a tree's argmax reward over its soft one.
    Learned {
        /// The model.
        model: &'a dyn StateRewards,
        /// Use the argmax reward (trees only).
        argmax: bool,
    },
}

/// A trained policy: its actor, and the training curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainedPolicy {
    /// The actor.
    pub actor: PlainMlp,
    /// Per rollout in which episodes finished: (environment steps so far, their mean true return).
    pub curve: Vec<(usize, f64)>,
}

impl TrainedPolicy {
    /// The deterministic action (the larger logit; ties go left).
    pub fn act(&self, obs: &[f32]) -> usize {
        let l = self.actor.forward(obs);
        usize::from(l[1] > l[0])
    }
}

fn sample_action(logits: &[f32], rng: &mut Rng) -> (usize, f32) {
    let m = logits[0].max(logits[1]);
    let (e0, e1) = ((logits[0] - m).exp(), (logits[1] - m).exp());
    let p1 = e1 / (e0 + e1);
    let a = usize::from(rng.uniform() < f64::from(p1));
    let lp = if a == 1 { p1.ln() } else { (1.0 - p1).ln() };
    (a, lp)
}

/// The parallel environments, their random streams and the running episodes' lengths and
/// true returns; while recording, each running episode's states and true rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Envs {
    envs: Vec<CartPole>,
    rngs: Vec<Rng>,
    lengths: Vec<usize>,
    true_returns: Vec<f64>,
    /// Per environment, the running episode's states so far (the state after each step, as the
    /// reward reads it) and their true rewards.
    running: Vec<Episode>,
}

impl Envs {
    /// Records the state `e` is in after a step of environment `k`.
    fn record(&mut self, k: usize) {
        let e = &self.envs[k];
        self.running[k]
            .observations
            .extend_from_slice(e.observation());
        self.running[k].rewards.push(e.true_reward());
    }
}

/// One rollout of `n_steps` x `n_envs` transitions, time-major (index t * n_envs + env).
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<usize>,
    logps: Vec<f32>,
    vals: Vec<f64>,
    rewards: Vec<f64>,
    /// The episode ended after this step.
    done: Vec<bool>,
    /// The critic's value of the state a time limit cut off (0 when the episode terminated).
    boot: Vec<f64>,
    /// Episodes finished in this rollout, and the sum of their true returns.
    finished: usize,
    finished_sum: f64,
}

/// The reward of each environment's step: the learned model's on the next states' features, or
/// `None` for the true reward.
fn learned_rewards(
    reward: &RewardSource<'_>,
    next_xy: &Array2<f32>,
) -> Result<Option<Vec<f32>>, TrainerError> {
    match reward {
        RewardSource::GroundTruth => Ok(None),
        RewardSource::Learned { model, argmax } => {
            let (soft, hard) = model.rewards(next_xy.view())?;
            if *argmax {
                let hard = hard.ok_or_else(|| {
                    TrainerError::parameter("reward", "a tree (for argmax)", "a network")
                })?;
                Ok(Some(hard))
            } else {
                Ok(Some(soft))
            }
        }
    }
}

/// Steps every environment `config.n_steps` times with actions sampled from `net`'s actor
/// (all environments' observations through the networks in one batch per step).
fn collect_rollout(
    config: &PpoConfig,
    envs: &mut Envs,
    net: &ActorCritic,
    act_rng: &mut Rng,
    reward: &RewardSource<'_>,
    finished: Option<&mut Vec<Episode>>,
) -> Result<Rollout, TrainerError> {
    let mut finished = finished;
    let (n, t_max) = (config.n_envs, config.n_steps);
    let m = n * t_max;
    let mut r = Rollout {
        obs: vec![0.0; m * 4],
        actions: vec![0; m],
        logps: vec![0.0; m],
        vals: vec![0.0; m],
        rewards: vec![0.0; m],
        done: vec![false; m],
        boot: vec![0.0; m],
        finished: 0,
        finished_sum: 0.0,
    };
    let mut next_xy = Array2::<f32>::zeros((n, 2));
    for t in 0..t_max {
        let step_obs = &mut r.obs[t * n * OBS..(t + 1) * n * OBS];
        for (k, e) in envs.envs.iter().enumerate() {
            step_obs[k * OBS..(k + 1) * OBS].copy_from_slice(e.observation());
        }
        let (logits, values) = net.policy_and_values(observations(step_obs));
        for (k, e) in envs.envs.iter_mut().enumerate() {
            let i = t * n + k;
            let (a, lp) = sample_action(&[logits[[k, 0]], logits[[k, 1]]], act_rng);
            r.actions[i] = a;
            r.logps[i] = lp;
            r.vals[i] = f64::from(values[k]);
            e.step(a, &mut envs.rngs[k]);
            envs.lengths[k] += 1;
            for (j, &f) in REWARD_FEATURES.iter().enumerate() {
                next_xy[[k, j]] = e.observation()[f];
            }
        }
        let learned = learned_rewards(reward, &next_xy)?;
        for (k, e) in envs.envs.iter_mut().enumerate() {
            let i = t * n + k;
            r.rewards[i] = learned
                .as_ref()
                .map_or(f64::from(e.true_reward()), |l| f64::from(l[k]));
            envs.true_returns[k] += f64::from(e.true_reward());
        }
        for k in 0..n {
            let i = t * n + k;
            if finished.is_some() {
                envs.record(k);
            }
            if envs.lengths[k] >= HORIZON {
                let e = &mut envs.envs[k];
                r.done[i] = true;
                r.boot[i] = f64::from(net.values(observations(e.observation()))[0]);
                r.finished += 1;
                r.finished_sum += envs.true_returns[k];
                envs.lengths[k] = 0;
                envs.true_returns[k] = 0.0;
                e.reset(&mut envs.rngs[k]);
                let episode = std::mem::take(&mut envs.running[k]);
                if let Some(f) = finished.as_deref_mut() {
                    f.push(episode);
                }
            }
        }
    }
    Ok(r)
}

/// Observations as the networks' input.
///
/// # Shapes
/// - `obs`: [N * 4] -> [N, 4]
fn observations(obs: &[f32]) -> ndarray::ArrayView2<'_, f32> {
    ndarray::ArrayView2::from_shape((obs.len() / OBS, OBS), obs)
        .unwrap_or_else(|_| unreachable!("OBS values per observation"))
}

/// GAE over each environment's sequence, bootstrapping the rollout's last state.
fn advantages(config: &PpoConfig, r: &Rollout, envs: &Envs, net: &ActorCritic) -> Vec<f64> {
    let (n, t_max) = (config.n_envs, config.n_steps);
    let mut adv = vec![0.0f64; n * t_max];
    for (k, env) in envs.envs.iter().enumerate() {
        let mut last = 0.0;
        let tail_value = f64::from(net.values(observations(env.observation()))[0]);
        for t in (0..t_max).rev() {
            let i = t * n + k;
            let next_value = if r.done[i] {
                r.boot[i]
            } else if t + 1 < t_max {
                r.vals[(t + 1) * n + k]
            } else {
                tail_value
            };
            let delta = r.rewards[i] + config.gamma * next_value - r.vals[i];
            last = delta
                + if r.done[i] {
                    0.0
                } else {
                    config.gamma * config.gae_lambda * last
                };
            adv[i] = last;
        }
    }
    adv
}

/// A PPO agent on CartPole that trains in stages (the RLHF loop's rounds), each on the reward
/// of the moment: its networks, optimiser state, environments and random streams, all of which
/// serialise, so a saved agent continues exactly where it stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoAgent {
    config: PpoConfig,
    net: ActorCritic,
    adam: Adam,
    envs: Envs,
    act_rng: Rng,
    batch_rng: Rng,
    /// Environment steps taken.
    steps: usize,
    /// Rollouts done.
    rollouts: usize,
    curve: Vec<(usize, f64)>,
}

impl PpoAgent {
    /// A fresh agent (initialised from `config.seed`) whose episodes start from `start`.
    pub fn new(config: &PpoConfig, start: StartDistribution) -> Result<Self, TrainerError> {
        if config.n_envs == 0 || config.n_steps == 0 || config.batch_size == 0 || config.epochs == 0
        {
            return Err(TrainerError::parameter(
                "PPO sizes",
                "n_envs, n_steps, batch_size and epochs >= 1",
                format!(
                    "{} {} {} {}",
                    config.n_envs, config.n_steps, config.batch_size, config.epochs
                ),
            ));
        }
        let root = Rng::new(config.seed);
        let net = ActorCritic::init(config.hidden, &mut root.fork(0));
        let n = config.n_envs;
        let mut envs = Envs {
            rngs: (0..n).map(|i| root.fork(100 + i as u64)).collect(),
            envs: (0..n).map(|_| CartPole::new(start)).collect(),
            lengths: vec![0; n],
            true_returns: vec![0.0; n],
            running: vec![Episode::default(); n],
        };
        for (e, r) in envs.envs.iter_mut().zip(&mut envs.rngs) {
            e.reset(r);
        }
        Ok(Self {
            adam: Learner::adam(config, &net),
            config: config.clone(),
            net,
            envs,
            act_rng: root.fork(1),
            batch_rng: root.fork(2),
            steps: 0,
            rollouts: 0,
            curve: Vec::new(),
        })
    }

    /// Environment steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Trains on `reward` for at least `steps` environment steps (whole rollouts of
    /// `n_envs * n_steps`); with `record`, returns the episodes that finished meanwhile.
    pub fn train(
        &mut self,
        steps: usize,
        reward: &RewardSource<'_>,
        record: bool,
    ) -> Result<Vec<Episode>, TrainerError> {
        let config = &self.config;
        let learner = Learner::new(config);
        let m = config.n_envs * config.n_steps;
        let mut finished = Vec::new();
        for _ in 0..steps.div_ceil(m) {
            let r = collect_rollout(
                config,
                &mut self.envs,
                &self.net,
                &mut self.act_rng,
                reward,
                record.then_some(&mut finished),
            )?;
            let adv = advantages(config, &r, &self.envs, &self.net);
            let returns: Vec<f64> = adv.iter().zip(&r.vals).map(|(a, v)| a + v).collect();
            for _ in 0..config.epochs {
                let mut idx: Vec<usize> = (0..m).collect();
                self.batch_rng.shuffle(&mut idx);
                for chunk in idx.chunks(config.batch_size) {
                    let batch = minibatch(chunk, &r, &adv, &returns);
                    learner.step(&mut self.net, &mut self.adam, &batch);
                }
            }
            self.rollouts += 1;
            self.steps += m;
            if r.finished > 0 {
                self.curve
                    .push((self.rollouts * m, r.finished_sum / r.finished as f64));
            }
        }
        Ok(finished)
    }

    /// The policy as it is now, with the training curve so far.
    pub fn policy(&self) -> TrainedPolicy {
        TrainedPolicy {
            actor: self.net.actor(),
            curve: self.curve.clone(),
        }
    }
}

/// Trains PPO on CartPole from `start` with `reward`.
pub fn train_ppo(
    config: &PpoConfig,
    start: StartDistribution,
    reward: &RewardSource<'_>,
) -> Result<TrainedPolicy, TrainerError> {
    let mut agent = PpoAgent::new(config, start)?;
    agent.train(config.total_steps, reward, false)?;
    Ok(agent.policy())
}

/// The transitions `chunk` of a rollout, advantages normalised over the minibatch (SB3).
fn minibatch(chunk: &[usize], r: &Rollout, adv: &[f64], returns: &[f64]) -> Minibatch {
    let b = chunk.len();
    let obs: Vec<f32> = chunk
        .iter()
        .flat_map(|&i| r.obs[i * OBS..(i + 1) * OBS].iter().copied())
        .collect();
    let a: Vec<f64> = chunk.iter().map(|&i| adv[i]).collect();
    let mean = a.iter().sum::<f64>() / b as f64;
    let std = (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (b.max(2) - 1) as f64).sqrt();
    Minibatch {
        obs: Array2::from_shape_vec((b, OBS), obs)
            .unwrap_or_else(|_| unreachable!("OBS values per transition")),
        actions: chunk.iter().map(|&i| r.actions[i]).collect(),
        old_logp: chunk.iter().map(|&i| r.logps[i]).collect(),
        advantages: a
            .iter()
            .map(|v| ((v - mean) / (std + 1e-8)) as f32)
            .collect(),
        returns: chunk.iter().map(|&i| returns[i] as f32).collect(),
    }
}

/// The step on the actor-critic's slots, with the configured gradient (the Adam state is the
/// agent's).
struct Learner {
    coefficients: LossCoefficients,
    max_grad_norm: f32,
    gradient: PpoGradient,
    #[cfg(feature = "burn")]
    device: burn::tensor::Device,
}

impl Learner {
    fn new(config: &PpoConfig) -> Self {
        Self {
            coefficients: LossCoefficients {
                clip: config.clip,
                entropy: config.entropy_coef,
                value: config.value_coef,
            },
            max_grad_norm: config.max_grad_norm,
            gradient: config.gradient,
            #[cfg(feature = "burn")]
            device: crate::model::cpu_device().autodiff(),
        }
    }

    /// Fresh Adam moments for `net`'s slots.
    fn adam(config: &PpoConfig, net: &ActorCritic) -> Adam {
        Adam::new(
            AdamSettings {
                epsilon: 1e-5, // PyTorch Adam as SB3 configures it
                ..AdamSettings::new(config.learning_rate, 0.0)
            },
            &net.slot_lengths(),
        )
    }

    /// One Adam step on `batch`'s loss, the gradient first clipped to the global norm.
    fn step(&self, net: &mut ActorCritic, adam: &mut Adam, batch: &Minibatch) {
        let (_, mut grads) = match self.gradient {
            PpoGradient::HandDerived => net.loss_and_gradients(batch, self.coefficients),
            #[cfg(feature = "burn")]
            PpoGradient::Autodiff => {
                super::ppo_autodiff::loss_and_gradients(net, batch, self.coefficients, &self.device)
            }
        };
        clip_global_norm(&mut grads, self.max_grad_norm);
        let mut params: Vec<&mut [f32]> = net.slots.iter_mut().map(Vec::as_mut_slice).collect();
        let grads: Vec<&[f32]> = grads.iter().map(Vec::as_slice).collect();
        adam.step(&mut params, &grads);
    }
}

/// Scales `grads` so their global L2 norm is at most `max_norm` (PyTorch's `clip_grad_norm_`:
/// by max_norm / (norm + 1e-6)); returns the norm before.
fn clip_global_norm(grads: &mut [Vec<f32>], max_norm: f32) -> f32 {
    let sum_squares: f64 = grads
        .iter()
        .flatten()
        .map(|&g| f64::from(g) * f64::from(g))
        .sum();
    let norm = sum_squares.sqrt() as f32;
    if norm > max_norm {
        let scale = max_norm / (norm + 1e-6);
        grads.iter_mut().flatten().for_each(|g| *g *= scale);
    }
    norm
}

/// One RL seed: its policy, the policy's true returns and the wall time of both.
#[derive(Debug, Clone)]
pub struct SeedRun {
    /// The seed (of PPO; evaluation episodes use `1_000 + seed`).
    pub seed: u64,
    /// The trained policy (and its curve).
    pub policy: TrainedPolicy,
    /// True returns of the evaluation episodes.
    pub returns: Vec<f64>,
    /// Training plus evaluation, seconds.
    pub seconds: f64,
}

/// Trains and evaluates one PPO run per seed in `seeds`, `threads` at a time. A seed's run
/// depends only on its seed, so the results (in `seeds` order) are the same for any thread
/// count; `on_done` hears each run as it finishes (in finishing order).
pub fn run_seeds(
    config: &PpoConfig,
    seeds: &[u64],
    start: StartDistribution,
    reward: &RewardSource<'_>,
    episodes: usize,
    threads: usize,
    on_done: &(dyn Fn(&SeedRun) + Sync),
) -> Result<Vec<SeedRun>, TrainerError> {
    ddt_learn::parallel::map_on_threads(seeds, threads, |&seed| {
        let t0 = std::time::Instant::now();
        let policy = train_ppo(
            &PpoConfig {
                seed,
                ..config.clone()
            },
            start,
            reward,
        )?;
        let returns = evaluate_policy(&policy, start, episodes, 1_000 + seed);
        let run = SeedRun {
            seed,
            policy,
            returns,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_done(&run);
        Ok(run)
    })
}

/// Mean, standard deviation and interquartile mean of returns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReturnStats {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Mean of the middle 50% (the 25% lowest and highest dropped).
    pub iqm: f64,
    /// Episodes.
    pub episodes: usize,
}

impl ReturnStats {
    /// Statistics of `returns`.
    pub fn of(returns: &[f64]) -> Self {
        let n = returns.len().max(1) as f64;
        let mean = returns.iter().sum::<f64>() / n;
        let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mut sorted = returns.to_vec();
        sorted.sort_by(f64::total_cmp);
        let cut = sorted.len() / 4;
        let middle = &sorted[cut..sorted.len() - cut];
        let iqm = middle.iter().sum::<f64>() / middle.len().max(1) as f64;
        Self {
            mean,
            std,
            iqm,
            episodes: returns.len(),
        }
    }
}

/// True returns (states inside the track, pole within 12 degrees, of 200) of `episodes`
/// deterministic episodes from `start`.
pub fn evaluate_policy(
    policy: &TrainedPolicy,
    start: StartDistribution,
    episodes: usize,
    seed: u64,
) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    (0..episodes)
        .map(|_| {
            let mut env = CartPole::new(start);
            env.reset(&mut rng);
            (0..HORIZON)
                .map(|_| {
                    env.step(policy.act(env.observation()), &mut rng);
                    f64::from(env.true_reward())
                })
                .sum::<f64>()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn return_stats_by_hand() {
        // 8 returns: the IQM drops the two lowest and two highest.
        let s = ReturnStats::of(&[0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 200.0]);
        assert_eq!(s.mean, 51.25);
        assert_eq!(s.iqm, 35.0);
        // Squared deviations from 51.25 sum to 28087.5; / 8 = 3510.9375; sqrt = 59.2532.
        assert!((s.std - 59.2532).abs() < 1e-3, "{}", s.std);
    }

    #[test]
    fn seeds_on_threads_match_seeds_in_turn() {
        let config = PpoConfig {
            n_envs: 2,
            n_steps: 256,
            batch_size: 128,
            epochs: 2,
            total_steps: 1024,
            ..PpoConfig::default()
        };
        let run = |threads| {
            run_seeds(
                &config,
                &[4, 1, 7],
                StartDistribution::OutOfDistribution,
                &RewardSource::GroundTruth,
                5,
                threads,
                &|_| {},
            )
            .unwrap()
        };
        let (one, three) = (run(1), run(3));
        assert_eq!(
            one.iter().map(|r| r.seed).collect::<Vec<_>>(),
            vec![4, 1, 7]
        );
        for (a, b) in one.iter().zip(&three) {
            assert_eq!(a.seed, b.seed);
            assert_eq!(a.policy, b.policy);
            assert_eq!(a.returns, b.returns);
        }
        // Different seeds train different policies; 200-step episodes end in each rollout.
        assert_ne!(one[0].policy.actor, one[1].policy.actor);
        assert_eq!(one[0].policy.curve.len(), 2);
    }

    #[test]
    fn clipping_scales_to_the_global_norm() {
        // Norm sqrt(9 + 16) = 5 over two slots; clipped to 0.5 by 0.5 / (5 + 1e-6).
        let mut g = vec![vec![3.0f32], vec![0.0, 4.0]];
        assert_eq!(clip_global_norm(&mut g, 0.5), 5.0);
        let scale = 0.5 / (5.0 + 1e-6);
        assert_eq!(g, vec![vec![3.0 * scale], vec![0.0, 4.0 * scale]]);
        // Below the limit nothing changes.
        let mut small = vec![vec![0.1f32, -0.2]];
        clip_global_norm(&mut small, 0.5);
        assert_eq!(small, vec![vec![0.1, -0.2]]);
    }
}

#[cfg(test)]
mod learning {
    use super::*;

    #[test]
    fn ppo_learns_cartpole_on_the_true_reward() {
        // A fixed, seeded budget: 100k steps in rollouts of 4 x 1024, minibatches of 512.
        let config = PpoConfig {
            n_envs: 4,
            n_steps: 1024,
            batch_size: 512,
            epochs: 10,
            total_steps: 100_000,
            seed: 3,
            ..PpoConfig::default()
        };
        let policy = train_ppo(
            &config,
            StartDistribution::InDistribution,
            &RewardSource::GroundTruth,
        )
        .unwrap();
        let s = ReturnStats::of(&evaluate_policy(
            &policy,
            StartDistribution::InDistribution,
            100,
            9,
        ));
        assert!(
            s.mean >= 190.0,
            "mean true return {} after {:?}",
            s.mean,
            policy.curve
        );
        // And it learned: the first rollout's episodes were short.
        assert!(policy.curve[0].1 < 60.0, "{:?}", policy.curve[0]);
    }
}
