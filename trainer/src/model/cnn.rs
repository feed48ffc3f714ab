//! The paper's convolutional reward baselines, as one configurable CNN: convolutions with
//! LeakyReLU, flattened, then fully connected layers down to one reward.
//!
//! - MNIST: conv 1->5 k7, conv 5->1 k5, FC 324-10-1 ([`CnnRewardConfig::mnist`]);
//! - T-REX (Atari, 84x84x4): convs of 16 filters k 7/5/3/3, strides 3/2/1/1, FC 784-64-1
//!   ([`CnnRewardConfig::trex`]).

use burn::module::{Module, Param};
use burn::tensor::activation::leaky_relu;
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::rng::Rng;

/// One convolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvLayerConfig {
    /// Output channels.
    pub out_channels: usize,
    /// Square kernel size.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
}

/// A CNN reward on images of `channels` x `height` x `width`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CnnRewardConfig {
    /// Input channels.
    pub channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Convolutions, in order (no padding).
    pub convs: Vec<ConvLayerConfig>,
    /// Hidden widths of the fully connected part (the last layer has one output).
    pub hidden: Vec<usize>,
    /// LeakyReLU slope after every layer but the last.
    pub leaky_relu_slope: f32,
}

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

/// A dense layer's parameters.
#[derive(Module, Debug)]
pub struct DenseLayer {
    /// [in, out].
    pub weight: Param<Tensor<2>>,
    /// [out].
    pub bias: Param<Tensor<1>>,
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

/// Uniform +-1/sqrt(fan_in) weights and biases (PyTorch's default for Linear and Conv2d).
pub(crate) fn uniform_param<const D: usize>(
    shape: [usize; D],
    fan_in: usize,
    device: &Device,
    rng: &mut Rng,
) -> Param<Tensor<D>> {
    let k = 1.0 / (fan_in.max(1) as f64).sqrt();
    let n = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| rng.range(-k, k) as f32).collect();
    Param::from_tensor(Tensor::from_data(TensorData::new(v, shape), device))
}

impl CnnRewardConfig {
    /// The paper's MNIST baseline on 28x28 digits.
    pub fn mnist() -> Self {
        Self {
            channels: 1,
            height: 28,
            width: 28,
            convs: vec![
                ConvLayerConfig {
                    out_channels: 5,
                    kernel: 7,
                    stride: 1,
                },
                ConvLayerConfig {
                    out_channels: 1,
                    kernel: 5,
                    stride: 1,
                },
            ],
            hidden: vec![10],
            leaky_relu_slope: 0.01,
        }
    }

    /// T-REX's Atari reward network on 84x84 stacks of 4 frames.
    pub fn trex() -> Self {
        let conv = |kernel, stride| ConvLayerConfig {
            out_channels: 16,
            kernel,
            stride,
        };
        Self {
            channels: 4,
            height: 84,
            width: 84,
            convs: vec![conv(7, 3), conv(5, 2), conv(3, 1), conv(3, 1)],
            hidden: vec![64],
            leaky_relu_slope: 0.01,
        }
    }

    /// Channels, height and width after each convolution; an error if a kernel does not fit.
    pub fn shapes(&self) -> Result<Vec<(usize, usize, usize)>, DataError> {
        let mut shape = (self.channels, self.height, self.width);
        let mut out = vec![shape];
        for (i, c) in self.convs.iter().enumerate() {
            let (_, h, w) = shape;
            if c.kernel == 0 || c.stride == 0 || c.out_channels == 0 || c.kernel > h || c.kernel > w
            {
                return Err(DataError::parameter(
                    format!("convs[{i}]"),
                    "kernel, stride, channels >= 1 and a kernel that fits",
                    format!("kernel {} stride {} on {h}x{w}", c.kernel, c.stride),
                ));
            }
            shape = (
                c.out_channels,
                (h - c.kernel) / c.stride + 1,
                (w - c.kernel) / c.stride + 1,
            );
            out.push(shape);
        }
        Ok(out)
    }

    /// Input values per state.
    pub fn input_len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// The model, with weights drawn from `rng`.
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Result<CnnReward, DataError> {
        let shapes = self.shapes()?;
        let convs = self
            .convs
            .iter()
            .zip(&shapes)
            .map(|(c, &(ch, _, _))| {
                let fan_in = ch * c.kernel * c.kernel;
                ConvLayer {
                    weight: uniform_param(
                        [c.out_channels, ch, c.kernel, c.kernel],
                        fan_in,
                        device,
                        rng,
                    ),
                    bias: uniform_param([c.out_channels], fan_in, device, rng),
                    stride: c.stride,
                }
            })
            .collect();
        let (c, h, w) = shapes[shapes.len() - 1];
        let mut dims = vec![c * h * w];
        dims.extend(&self.hidden);
        dims.push(1);
        let dense = dims
            .windows(2)
            .map(|d| DenseLayer {
                weight: uniform_param([d[0], d[1]], d[0], device, rng),
                bias: uniform_param([d[1]], d[0], device, rng),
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
