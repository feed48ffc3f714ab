//! The paper's CartPole neural baseline, an MLP reward 2-16-16-1 (LeakyReLU), as a burn module:
//! the autodiff reference for ddt-learn's `NativeMlp` (which trains it by default and
//! evaluates it everywhere).

use burn::module::Module;
use burn::tensor::activation::leaky_relu;
use burn::tensor::{Device, Tensor};
pub use ddt_learn::config::MlpRewardConfig;
use ddt_learn::rng::Rng;

use crate::error::TrainerError;
use crate::model::layers::{param, DenseLayer};
use crate::model::BurnInit;

/// The MLP reward model.
#[derive(Module, Debug)]
pub struct MlpReward {
    /// The layers, the last with one output.
    pub layers: Vec<DenseLayer>,
}

impl BurnInit for MlpRewardConfig {
    type Module = MlpReward;

    /// The module holding ddt-learn's initial draw ([`MlpRewardConfig::draw`]).
    fn init(&self, device: &Device, rng: &mut Rng) -> Result<MlpReward, TrainerError> {
        let mut values = self.draw(rng)?.into_iter();
        let mut next = || values.next().unwrap_or_default();
        Ok(MlpReward {
            layers: self
                .layers()
                .into_iter()
                .map(|(i, o)| DenseLayer {
                    weight: param(next(), [i, o], device),
                    bias: param(next(), [o], device),
                })
                .collect(),
        })
    }
}

impl MlpReward {
    /// Reward of each state.
    ///
    /// # Shapes
    /// - `x`: [N, input] -> [N]
    pub fn forward(&self, x: Tensor<2>) -> Tensor<1> {
        let [n, _] = x.dims();
        let last = self.layers.len().saturating_sub(1);
        let mut h = x;
        for (i, layer) in self.layers.iter().enumerate() {
            h = h.matmul(layer.weight.val()) + layer.bias.val().unsqueeze::<2>();
            if i < last {
                h = leaky_relu(h, 0.01);
            }
        }
        h.reshape([n])
    }
}
