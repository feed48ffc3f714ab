//! Any reward model as a burn module, initialised from its configuration (ddt-learn's
//! [`ModelConfig`], stored in run directories and checkpoints).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
pub use ddt_learn::config::ModelConfig;
use ddt_learn::rng::Rng;

use crate::error::TrainerError;
use crate::model::cnn::CnnReward;
use crate::model::ddt::{DdtOutput, RewardDdt};
use crate::model::mlp::MlpReward;

/// A configuration that builds a burn module from ddt-learn's seeded initial draw.
pub trait BurnInit {
    /// The module.
    type Module;
    /// The module with the parameters drawn from `rng`.
    fn init(&self, device: &Device, rng: &mut Rng) -> Result<Self::Module, TrainerError>;
}

impl BurnInit for ModelConfig {
    type Module = RewardModel;

    /// The burn module, weights drawn from `rng` (ddt-learn's draw).
    fn init(&self, device: &Device, rng: &mut Rng) -> Result<RewardModel, TrainerError> {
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
