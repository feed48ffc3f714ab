//! Reward models in burn: the reward DDT and the paper's neural baselines.
//!
//! Models have no backend type parameter (burn 0.22): a [`burn::tensor::Device`] picks the
//! backend: `Device::ndarray()` (default, CPU) or a GPU device when burn is built with one
//! (see the README's Training section); `.autodiff()` for training.

pub mod ddt;
pub mod mlp;

pub use ddt::{LeafConfig, NodeConfig, RewardDdt, RewardDdtConfig};
pub use mlp::{MlpReward, MlpRewardConfig};
