//! The paper's CartPole neural baseline: an MLP reward 2-16-16-1 (LeakyReLU).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::leaky_relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

/// An MLP reward: input -> hidden... -> 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpRewardConfig {
    /// Input dimension.
    pub input: usize,
    /// Hidden layer widths (the paper's CartPole baseline: [16, 16]).
    pub hidden: Vec<usize>,
}

/// The MLP reward model.
#[derive(Module, Debug)]
pub struct MlpReward {
    /// The layers, the last with one output.
    pub layers: Vec<Linear>,
}

impl MlpRewardConfig {
    /// Builds the layers (burn's default initialisation).
    pub fn init(&self, device: &Device) -> MlpReward {
        let mut dims = vec![self.input];
        dims.extend(&self.hidden);
        dims.push(1);
        MlpReward {
            layers: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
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
            h = layer.forward(h);
            if i < last {
                h = leaky_relu(h, 0.01);
            }
        }
        h.reshape([n])
    }
}
