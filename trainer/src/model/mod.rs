//! The burn reference modules: the reward DDT ([`ddt`]), the paper's neural baselines
//! ([`mlp`], [`cnn`]), and [`params`], their parameters as flat vectors.
//!
//! These are what `--gradient autodiff` trains, what the MLP trains on, and what the gradient
//! tests (`trainer/tests/gradients.rs`) hold ddt-learn's hand-derived models to; every other
//! tree and CNN trains on ddt-learn (`ddt_learn::tree`, `ddt_learn::baselines`). The
//! configurations and the seeded initial draws are ddt-learn's too ([`BurnInit`] builds a module
//! from them), so both start from the same numbers.
//!
//! Models have no backend type parameter (burn 0.22): a [`burn::tensor::Device`] picks the
//! backend: `Device::ndarray()` (default, CPU) or a GPU device when ddt-train is built with the
//! `wgpu` feature (see docs/training.md); `.autodiff()` for training.

pub mod cnn;
pub mod ddt;
pub mod layers;
pub mod mlp;
pub mod params;
pub mod reward_model;

pub use cnn::{CnnReward, CnnRewardConfig};
pub use ddt::{LeafConfig, NodeConfig, RewardDdt, RewardDdtConfig};
pub use mlp::{MlpReward, MlpRewardConfig};
pub use reward_model::{BurnInit, ModelConfig, RewardModel};

/// The default CPU device: burn's ndarray backend (deprecated in burn 0.22 in favour of flex,
/// but the one this project pins and measures).
#[allow(deprecated)]
pub fn cpu_device() -> burn::tensor::Device {
    burn::tensor::Device::ndarray()
}
