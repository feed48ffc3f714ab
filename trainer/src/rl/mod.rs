//! Does a learned reward lead to good behaviour? Exact RL on MNIST gridworlds: value iteration
//! on the learned per-cell reward, the greedy policy evaluated exactly under the true reward.

pub mod gridworld_score;
pub mod value_iteration;
