//! Any reward model ddt-train trains: its configuration (serialisable, stored in run
//! directories and checkpoints) and the burn module it initialises.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::model::cnn::{CnnReward, CnnRewardConfig};
use crate::model::ddt::{DdtOutput, NodeConfig, RewardDdt, RewardDdtConfig};
use crate::model::mlp::{MlpReward, MlpRewardConfig};
use crate::rng::Rng;

/// Which model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum ModelConfig {
    /// A reward DDT.
    Ddt(RewardDdtConfig),
    /// An MLP reward (the CartPole baseline).
    Mlp(MlpRewardConfig),
    /// A CNN reward (the MNIST and T-REX Atari baselines).
    Cnn(CnnRewardConfig),
}

impl ModelConfig {
    /// A short name for run directories: `ddt-il-d2`, `mlp`, `cnn`.
    pub fn short_name(&self) -> String {
        match self {
            Self::Ddt(c) => {
                let leaves = match c.leaves {
                    crate::model::LeafConfig::Classes { .. } => "crl",
                    crate::model::LeafConfig::Interpolation { .. } => "il",
                };
                let node = match c.node {
                    NodeConfig::Simple => "",
                    NodeConfig::Sophisticated { .. } => "-conv",
                };
                format!("ddt-{leaves}-d{}{node}", c.depth)
            }
            Self::Mlp(_) => "mlp".into(),
            Self::Cnn(_) => "cnn".into(),
        }
    }

    /// Input values per state the model reads.
    pub fn input_len(&self) -> Option<usize> {
        match self {
            Self::Ddt(c) => c.input.len_checked(),
            Self::Mlp(c) => Some(c.input),
            Self::Cnn(c) => Some(c.input_len()),
        }
    }

    /// The burn module, weights drawn from `rng`.
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Result<RewardModel, DataError> {
        Ok(match self {
            Self::Ddt(c) => RewardModel::Ddt(c.init(device, rng)?),
            Self::Mlp(c) => RewardModel::Mlp(c.init(device, rng)?),
            Self::Cnn(c) => RewardModel::Cnn(c.init(device, rng)?),
        })
    }
}

/// A reward model as a burn module.
// One per training run: the size difference between variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum RewardModel {
    /// A reward DDT.
    Ddt(RewardDdt),
    /// An MLP.
    Mlp(MlpReward),
    /// A CNN.
    Cnn(CnnReward),
}

impl RewardModel {
    /// Per-state rewards (soft for trees) and, for trees, the whole forward (for the penalty).
    ///
    /// # Shapes
    /// - `x`: [N, input_len] -> [N]
    pub fn forward(&self, x: Tensor<2>) -> (Tensor<1>, Option<DdtOutput>) {
        match self {
            Self::Ddt(m) => {
                let out = m.forward(x);
                (out.soft_reward.clone(), Some(out))
            }
            Self::Mlp(m) => (m.forward(x), None),
            Self::Cnn(m) => (m.forward(x), None),
        }
    }
}
