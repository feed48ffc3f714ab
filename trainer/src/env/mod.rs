//! Environments that produce trajectories, with their true rewards (used only to label
//! preferences synthetically and to evaluate).

pub mod cartpole;
pub mod gridworld;

use ddt_learn::rng::Rng;

/// An environment with a discrete action space and a true per-state reward.
///
/// The convention throughout: a trajectory is the sequence of states s_0 .. s_{T-1} visited
/// (s_0 from `reset`), and its true return is the sum of `true_reward` over those states.
pub trait Environment {
    /// Length of [`Environment::observation`].
    fn observation_len(&self) -> usize;
    /// Number of discrete actions.
    fn n_actions(&self) -> usize;
    /// Starts a new episode.
    fn reset(&mut self, rng: &mut Rng);
    /// Takes `action` (< `n_actions`), moving to the next state.
    fn step(&mut self, action: usize, rng: &mut Rng);
    /// The current observation.
    fn observation(&self) -> &[f32];
    /// The true reward of the current state.
    fn true_reward(&self) -> f32;
}

/// N environments stepped together (PPO's vectorised rollouts).
#[derive(Debug, Clone)]
pub struct VecEnv<E> {
    /// The environments.
    pub envs: Vec<E>,
}

impl<E: Environment> VecEnv<E> {
    /// Wraps `envs`.
    pub fn new(envs: Vec<E>) -> Self {
        Self { envs }
    }

    /// Resets every environment, each from its own generator.
    pub fn reset(&mut self, rngs: &mut [Rng]) {
        for (e, r) in self.envs.iter_mut().zip(rngs) {
            e.reset(r);
        }
    }

    /// Steps every environment with its action; returns the true rewards of the new states.
    pub fn step(&mut self, actions: &[usize], rngs: &mut [Rng]) -> Vec<f32> {
        self.envs
            .iter_mut()
            .zip(actions)
            .zip(rngs)
            .map(|((e, &a), r)| {
                e.step(a, r);
                e.true_reward()
            })
            .collect()
    }

    /// All observations, concatenated ([N * observation_len]).
    pub fn observations(&self) -> Vec<f32> {
        self.envs
            .iter()
            .flat_map(|e| e.observation().iter().copied())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::cartpole::{CartPole, StartDistribution};
    use super::*;

    #[test]
    fn vec_env_steps_each_environment_with_its_action() {
        // Two carts at rest; pushing one right and one left mirrors them (x_dot = +-0.19512195
        // after one step; env/cartpole.rs works the number out by hand).
        let mut v = VecEnv::new(vec![CartPole::new(StartDistribution::InDistribution); 2]);
        let mut rngs = vec![Rng::new(1), Rng::new(2)];
        v.reset(&mut rngs);
        for e in &mut v.envs {
            e.set_state([0.0; 4]);
        }
        let rewards = v.step(&[1, 0], &mut rngs);
        assert_eq!(rewards, vec![1.0, 1.0]);
        let obs = v.observations();
        assert_eq!(obs.len(), 8);
        assert!(
            (obs[1] - 0.195_121_95).abs() < 1e-6 && (obs[5] + 0.195_121_95).abs() < 1e-6,
            "{obs:?}"
        );
    }
}
