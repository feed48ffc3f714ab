//! The paper's convolutional reward baselines as a burn module: the autodiff reference for
//! ddt-learn's hand-derived `NativeCnn` (configuration and initial draw: ddt-learn's
//! [`CnnRewardConfig`]).

use burn::module::{Module, Param};
use burn::tensor::activation::leaky_relu;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor};
pub use ddt_learn::config::{CnnRewardConfig, ConvLayerConfig};
use ddt_learn::rng::Rng;

use crate::error::TrainerError;
use crate::model::layers::{param, DenseLayer};
use crate::model::BurnInit;

/// A convolution's parameters.
#[derive(Module, Debug)]
pub struct ConvLayer {
    /// [O, C, K, K].
    pub weight: Param<Tensor<4>>,
    /// [O].
    pub bias: Param<Tensor<1>>,
    /// Stride (not a parameter).
    #[module(skip)]
    pub stride: usize,
}

/// The CNN reward model.
#[derive(Module, Debug)]
pub struct CnnReward {
    /// Convolutions.
    pub convs: Vec<ConvLayer>,
    /// Dense layers, the last with one output.
    pub dense: Vec<DenseLayer>,
    /// Input shape and slope.
    #[module(skip)]
    pub config: CnnRewardConfig,
}

impl BurnInit for CnnRewardConfig {
    type Module = CnnReward;

    /// The module holding ddt-learn's initial draw ([`CnnRewardConfig::draw`]).
    fn init(&self, device: &Device, rng: &mut Rng) -> Result<CnnReward, TrainerError> {
        let shapes = self.shapes()?;
        let mut values = self.draw(rng)?.into_iter();
        let mut next = || values.next().unwrap_or_default();
        let convs = self
            .convs
            .iter()
            .zip(&shapes)
            .map(|(c, &(ch, _, _))| ConvLayer {
                weight: param(next(), [c.out_channels, ch, c.kernel, c.kernel], device),
                bias: param(next(), [c.out_channels], device),
                stride: c.stride,
            })
            .collect();
        let dense = self
            .dense_layers()?
            .into_iter()
            .map(|(i, o)| DenseLayer {
                weight: param(next(), [i, o], device),
                bias: param(next(), [o], device),
            })
            .collect();
        Ok(CnnReward {
            convs,
            dense,
            config: self.clone(),
        })
    }
}

impl CnnReward {
    /// Reward of each state.
    ///
    /// # Shapes
    /// - `x`: [N, C * H * W] (channel-major images, as datasets store them) -> [N]
    pub fn forward(&self, x: Tensor<2>) -> Tensor<1> {
        let [n, _] = x.dims();
        let cfg = &self.config;
        let slope = f64::from(cfg.leaky_relu_slope);
        let mut h = x.reshape([n, cfg.channels, cfg.height, cfg.width]); // [N, C, H, W]
        for conv in &self.convs {
            h = leaky_relu(
                conv2d(
                    h,
                    conv.weight.val(),
                    Some(conv.bias.val()),
                    ConvOptions::new([conv.stride; 2], [0, 0], [1, 1], 1),
                ),
                slope,
            ); // [N, O, H', W']
        }
        let [_, c, hh, ww] = h.dims();
        let mut f = h.reshape([n, c * hh * ww]); // [N, features]
        let last = self.dense.len().saturating_sub(1);
        for (i, d) in self.dense.iter().enumerate() {
            f = f.matmul(d.weight.val()) + d.bias.val().unsqueeze::<2>();
            if i < last {
                f = leaky_relu(f, slope);
            }
        }
        f.reshape([n])
    }
}
