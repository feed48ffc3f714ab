//! Does a learned reward lead to good behaviour? Exact RL on MNIST gridworlds: value iteration
//! on the learned per-cell reward, the greedy policy evaluated exactly under the true reward;
//! and PPO on CartPole with a learned reward, evaluated on the true one (hand-derived
//! gradients; burn's autodiff as their reference with feature `burn`).

pub mod actor_critic;
pub mod gridworld_score;
pub mod ppo;
#[cfg(feature = "burn")]
pub mod ppo_autodiff;
pub mod reward_probe;
pub mod tanh;
pub mod value_iteration;
