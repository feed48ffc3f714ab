//! Does a learned reward lead to good behaviour? Exact RL on MNIST gridworlds: value iteration
//! on the learned per-cell reward, the greedy policy evaluated exactly under the true reward;
//! and PPO on CartPole with a learned reward, evaluated on the true one.

pub mod gridworld_score;
#[cfg(feature = "burn")]
pub mod ppo;
pub mod reward_probe;
pub mod value_iteration;
