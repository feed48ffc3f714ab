//! The paper's CartPole neural baseline: an MLP reward 2-16-16-1 (LeakyReLU).

use burn::module::Module;
use burn::tensor::activation::leaky_relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::model::cnn::{uniform_param, DenseLayer};
use crate::rng::Rng;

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
    pub layers: Vec<DenseLayer>,
}

impl MlpRewardConfig {
    /// The parameter lengths in burn's visiting order (weight [in, out], bias [out] per
    /// layer); sizes that overflow are an error.
    pub fn parameter_lengths(&self) -> Result<Vec<usize>, DataError> {
        let mut dims = vec![self.input];
        dims.extend(&self.hidden);
        dims.push(1);
        let mut lengths = Vec::new();
        for w in dims.windows(2) {
            lengths.push(w[0].checked_mul(w[1]).ok_or_else(|| {
                DataError::parameter("mlp widths", "sizes that fit in memory", "an overflow")
            })?);
            lengths.push(w[1]);
        }
        Ok(lengths)
    }

    /// The layers, weights uniform in +-1/sqrt(fan_in) from `rng` (PyTorch's Linear default).
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Result<MlpReward, DataError> {
        if self.input == 0 || self.hidden.contains(&0) {
            return Err(DataError::parameter(
                "mlp widths",
                "input and hidden widths >= 1",
                format!("input {}, hidden {:?}", self.input, self.hidden),
            ));
        }
        let mut dims = vec![self.input];
        dims.extend(&self.hidden);
        dims.push(1);
        Ok(MlpReward {
            layers: dims
                .windows(2)
                .map(|w| DenseLayer {
                    weight: uniform_param([w[0], w[1]], w[0], device, rng),
                    bias: uniform_param([w[1]], w[0], device, rng),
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
