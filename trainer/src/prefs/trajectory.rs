//! Trajectory sources: an environment stepped by a policy.

use crate::env::Environment;
use crate::error::TrainerError;
use ddt_learn::dataset::store::ObservationStore;
use ddt_learn::rng::Rng;

/// A trajectory: the observation row of each state visited, and its true reward.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// [T] rows in an [`ObservationStore`].
    pub steps: Vec<usize>,
    /// [T] true reward of each state.
    pub rewards: Vec<f32>,
}

impl Trajectory {
    /// Number of states.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// No states.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Sum of true rewards of states `start .. start + len`.
    pub fn true_return(&self, start: usize, len: usize) -> f32 {
        self.rewards[start..start + len].iter().sum()
    }
}

/// A policy: picks an action for an observation.
pub trait Policy {
    /// The action to take.
    fn act(&mut self, observation: &[f32], n_actions: usize, rng: &mut Rng) -> usize;
}

/// Uniformly random actions (the paper's CartPole data).
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomPolicy;

impl Policy for RandomPolicy {
    fn act(&mut self, _observation: &[f32], n_actions: usize, rng: &mut Rng) -> usize {
        rng.below(n_actions)
    }
}

/// Runs one episode of `len` states (s_0 from reset, then `len - 1` steps), appending the
/// observations to `store`.
pub fn rollout<E: Environment, P: Policy>(
    env: &mut E,
    policy: &mut P,
    len: usize,
    store: &mut ObservationStore,
    rng: &mut Rng,
) -> Result<Trajectory, TrainerError> {
    let mut steps = Vec::with_capacity(len);
    let mut rewards = Vec::with_capacity(len);
    env.reset(rng);
    for t in 0..len {
        if t > 0 {
            let a = policy.act(env.observation(), env.n_actions(), rng);
            env.step(a, rng);
        }
        steps.push(store.push_f32(env.observation())?);
        rewards.push(env.true_reward());
    }
    Ok(Trajectory { steps, rewards })
}
