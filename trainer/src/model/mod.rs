//! Reward models: the reward DDT (burn, and the simple- and sophisticated-node fast paths with
//! hand-derived gradients) and the paper's neural baselines (MLP, MNIST CNN, T-REX CNN; the
//! CNNs train on a hand-derived gradient too, [`native_cnn`]).
//!
//! Models have no backend type parameter (burn 0.22): a [`burn::tensor::Device`] picks the
//! backend: `Device::ndarray()` (default, CPU) or a GPU device when ddt-train is built with the
//! `wgpu` feature (see the README's Training section); `.autodiff()` for training.

pub mod cnn;
pub mod conv_tree;
pub mod ddt;
pub mod mlp;
pub mod native_cnn;
pub mod params;
pub mod reward_model;
pub mod simple_tree;
pub mod tree_grad;

pub use cnn::{CnnReward, CnnRewardConfig};
pub use conv_tree::ConvTree;
pub use ddt::{LeafConfig, NodeConfig, RewardDdt, RewardDdtConfig};
pub use mlp::{MlpReward, MlpRewardConfig};
pub use native_cnn::NativeCnn;
pub use reward_model::{ModelConfig, RewardModel};
pub use simple_tree::SimpleTree;
