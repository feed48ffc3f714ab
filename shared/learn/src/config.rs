//! What a reward model is: its configuration (serialisable: run directories, checkpoints and
//! model files store it), the checks that turn it into sizes, and the seeded draw of its
//! initial parameters. The burn modules in `ddt-train` and the hand-derived models here are
//! both built from these draws, so both start from the same numbers.

use ddt_core::format::{InputSpec, LeafSpec};
use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::rng::Rng;

/// Internal node architecture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeConfig {
    /// p = sigmoid(beta (w . x + b)).
    Simple,
    /// p = sigmoid(beta (w . flatten(LeakyReLU(conv(x))) + b)); image inputs only.
    Sophisticated {
        /// Output channels.
        out_channels: usize,
        /// Kernel size.
        kernel: usize,
        /// Stride.
        stride: usize,
        /// Zero padding.
        padding: usize,
        /// LeakyReLU slope (0.01 as PyTorch).
        leaky_relu_slope: f32,
    },
}

/// Leaf kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LeafConfig {
    /// CRL with the given reward values.
    Classes {
        /// R = (r_1 .. r_c).
        rewards: Vec<f32>,
    },
    /// IL between r_min and r_max.
    Interpolation {
        /// R_min.
        r_min: f32,
        /// R_max.
        r_max: f32,
    },
}

impl LeafConfig {
    /// The leaves in ddt-core's format with these logits (one row per leaf).
    pub fn spec(&self, logits: Vec<Vec<f32>>) -> LeafSpec {
        match self {
            Self::Classes { rewards } => LeafSpec::Classes {
                rewards: rewards.clone(),
                logits,
            },
            Self::Interpolation { r_min, r_max } => LeafSpec::Interpolation {
                r_min: *r_min,
                r_max: *r_max,
                logits,
            },
        }
    }

    /// The leaf kind of a tree file's leaves, and their logits.
    pub fn from_spec(spec: &LeafSpec) -> (Self, &[Vec<f32>]) {
        match spec {
            LeafSpec::Classes { rewards, logits } => (
                Self::Classes {
                    rewards: rewards.clone(),
                },
                logits,
            ),
            LeafSpec::Interpolation {
                r_min,
                r_max,
                logits,
            } => (
                Self::Interpolation {
                    r_min: *r_min,
                    r_max: *r_max,
                },
                logits,
            ),
        }
    }

    /// The lowest and highest reward a leaf can hold (the tree's soft reward stays within
    /// them).
    pub fn reward_range(&self) -> (f32, f32) {
        self.rewards()
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &r| {
                (lo.min(r), hi.max(r))
            })
    }

    /// The reward values R a leaf distribution is over (IL: (r_min, r_max)).
    pub fn rewards(&self) -> Vec<f32> {
        match self {
            Self::Classes { rewards } => rewards.clone(),
            Self::Interpolation { r_min, r_max } => vec![*r_min, *r_max],
        }
    }

    /// These leaves as IL: the range of the CRL reward values, or unchanged.
    pub fn as_interpolation(&self) -> Self {
        match self {
            Self::Interpolation { .. } => self.clone(),
            Self::Classes { rewards } => Self::Interpolation {
                r_min: rewards.iter().copied().fold(f32::INFINITY, f32::min),
                r_max: rewards.iter().copied().fold(f32::NEG_INFINITY, f32::max),
            },
        }
    }

    /// These leaves as CRL: one class per integer from round(r_min) to round(r_max) (the
    /// MNIST digits' rewards), or unchanged.
    pub fn as_classes(&self) -> Self {
        match self {
            Self::Classes { .. } => self.clone(),
            Self::Interpolation { r_min, r_max } => Self::Classes {
                rewards: (r_min.round() as i64..=r_max.round() as i64)
                    .map(|v| v as f32)
                    .collect(),
            },
        }
    }

    /// `crl` or `il`, as run names and reports write them.
    pub fn short_name(&self) -> &'static str {
        match self {
            Self::Classes { .. } => "crl",
            Self::Interpolation { .. } => "il",
        }
    }
}

/// Configuration of a reward DDT (checked by [`RewardDdtConfig::check`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardDdtConfig {
    /// The input (feature names or image shape), as the exported tree will declare it.
    pub input: InputSpec,
    /// Depth (1..=12).
    pub depth: usize,
    /// Inverse temperature (default 1).
    pub beta: f32,
    /// Train beta too (stored as log beta so it stays positive).
    pub train_beta: bool,
    /// Internal nodes.
    pub node: NodeConfig,
    /// Leaves.
    pub leaves: LeafConfig,
}

/// (out channels, out height, out width) of a sophisticated node's convolution.
pub type ConvOut = (usize, usize, usize);

/// `n` values uniform in [-k, k) from `rng` (PyTorch's Linear and Conv2d initialisation with
/// k = 1/sqrt(fan_in)).
pub fn uniform(rng: &mut Rng, n: usize, k: f64) -> Vec<f32> {
    (0..n).map(|_| rng.range(-k, k) as f32).collect()
}

impl RewardDdtConfig {
    /// Internal nodes of a tree of this depth.
    pub fn n_nodes(&self) -> usize {
        (1usize << self.depth.min(ddt_core::format::MAX_DEPTH)) - 1
    }

    /// Checks the config; returns the input length and, for sophisticated nodes, the
    /// convolution's output shape. The error names the wrong field.
    pub fn check(&self) -> Result<(usize, Option<ConvOut>), LearnError> {
        if !(1..=ddt_core::format::MAX_DEPTH).contains(&self.depth) {
            return Err(LearnError::config("depth", "1..=12", self.depth));
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return Err(LearnError::config("beta", "a finite number > 0", self.beta));
        }
        // ddt-core's own check of a tree file's `input`: what it refuses in the exported tree
        // is refused here, before any training.
        let input_len = self.input.check().map_err(|e| match e {
            ddt_core::FormatError::Invalid {
                path,
                expected,
                found,
            } => LearnError::config(path, expected, found),
            other => LearnError::config("input", "an input the tree format accepts", other),
        })?;
        match &self.leaves {
            LeafConfig::Classes { rewards } if rewards.is_empty() => {
                return Err(LearnError::config(
                    "leaf rewards",
                    "at least one value",
                    "none",
                ))
            }
            LeafConfig::Interpolation { r_min, r_max }
                if r_min >= r_max || r_min.is_nan() || r_max.is_nan() =>
            {
                return Err(LearnError::config(
                    "leaf reward range",
                    "r_min < r_max",
                    format!("{r_min} .. {r_max}"),
                ))
            }
            _ => {}
        }
        Ok((input_len, self.conv_out()?))
    }

    fn conv_out(&self) -> Result<Option<ConvOut>, LearnError> {
        let (out_channels, kernel, stride, padding, height, width) = match (&self.node, &self.input)
        {
            (NodeConfig::Simple, _) => return Ok(None),
            (NodeConfig::Sophisticated { .. }, InputSpec::Features { .. }) => {
                return Err(LearnError::config(
                    "node",
                    "simple nodes for feature inputs",
                    "sophisticated",
                ))
            }
            (
                NodeConfig::Sophisticated {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                    ..
                },
                InputSpec::Image { height, width, .. },
            ) => (*out_channels, *kernel, *stride, *padding, *height, *width),
        };
        let out = |n: usize| {
            (n + 2 * padding)
                .checked_sub(kernel)
                .map(|d| d / stride.max(1) + 1)
        };
        match (out(height), out(width)) {
            (Some(h), Some(w)) if out_channels > 0 && stride > 0 => Ok(Some((out_channels, h, w))),
            _ => Err(LearnError::config(
                "convolution",
                "a kernel that fits the padded input, stride and channels >= 1",
                format!("kernel {kernel} on {height}x{width}"),
            )),
        }
    }
}

/// An MLP reward: input -> hidden... -> 1, LeakyReLU (0.01) between layers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpRewardConfig {
    /// Input dimension.
    pub input: usize,
    /// Hidden layer widths (the paper's CartPole baseline: [16, 16]).
    pub hidden: Vec<usize>,
}

impl MlpRewardConfig {
    /// (in, out) of each dense layer.
    pub fn layers(&self) -> Vec<(usize, usize)> {
        let mut dims = vec![self.input];
        dims.extend(&self.hidden);
        dims.push(1);
        dims.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// The parameter lengths in burn's visiting order (weight [in, out], bias [out] per
    /// layer); sizes that overflow are an error.
    pub fn parameter_lengths(&self) -> Result<Vec<usize>, LearnError> {
        let mut lengths = Vec::new();
        for (i, o) in self.layers() {
            lengths.push(i.checked_mul(o).ok_or_else(|| {
                LearnError::config("mlp widths", "sizes that fit in memory", "an overflow")
            })?);
            lengths.push(o);
        }
        Ok(lengths)
    }

    /// Initial parameters in visiting order, uniform in +-1/sqrt(fan_in) from `rng`.
    pub fn draw(&self, rng: &mut Rng) -> Result<Vec<Vec<f32>>, LearnError> {
        if self.input == 0 || self.hidden.contains(&0) {
            return Err(LearnError::config(
                "mlp widths",
                "input and hidden widths >= 1",
                format!("input {}, hidden {:?}", self.input, self.hidden),
            ));
        }
        self.parameter_lengths()?;
        let mut params = Vec::new();
        for (i, o) in self.layers() {
            let k = 1.0 / (i.max(1) as f64).sqrt();
            params.push(uniform(rng, i * o, k));
            params.push(uniform(rng, o, k));
        }
        Ok(params)
    }
}

/// One convolution of a CNN reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvLayerConfig {
    /// Output channels.
    pub out_channels: usize,
    /// Square kernel size.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
}

/// A CNN reward on images of `channels` x `height` x `width`: convolutions with LeakyReLU,
/// flattened, then fully connected layers down to one reward.
///
/// - MNIST: conv 1->5 k7, conv 5->1 k5, FC 324-10-1 ([`CnnRewardConfig::mnist`]);
/// - T-REX (Atari, 84x84x4): convs of 16 filters k 7/5/3/3, strides 3/2/1/1, FC 784-64-1
///   ([`CnnRewardConfig::trex`]).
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

impl CnnRewardConfig {
    /// The paper's MNIST baseline on 28x28 digits.
    pub fn mnist() -> Self {
        let conv = |out_channels, kernel| ConvLayerConfig {
            out_channels,
            kernel,
            stride: 1,
        };
        Self {
            channels: 1,
            height: 28,
            width: 28,
            convs: vec![conv(5, 7), conv(1, 5)],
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
    pub fn shapes(&self) -> Result<Vec<(usize, usize, usize)>, LearnError> {
        let mut shape = (self.channels, self.height, self.width);
        let mut out = vec![shape];
        for (i, c) in self.convs.iter().enumerate() {
            let (_, h, w) = shape;
            if c.kernel == 0 || c.stride == 0 || c.out_channels == 0 || c.kernel > h || c.kernel > w
            {
                return Err(LearnError::config(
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

    /// (in, out) of each dense layer.
    pub fn dense_layers(&self) -> Result<Vec<(usize, usize)>, LearnError> {
        let shapes = self.shapes()?;
        let (c, h, w) = shapes[shapes.len() - 1];
        let mut dims = vec![c * h * w];
        dims.extend(&self.hidden);
        dims.push(1);
        Ok(dims.windows(2).map(|d| (d[0], d[1])).collect())
    }

    /// Initial parameters in visiting order (per convolution weight [O, C, K, K] and bias [O],
    /// per dense layer weight [in, out] and bias [out]), uniform in +-1/sqrt(fan_in).
    pub fn draw(&self, rng: &mut Rng) -> Result<Vec<Vec<f32>>, LearnError> {
        let shapes = self.shapes()?;
        let mut params = Vec::new();
        for (c, &(ch, _, _)) in self.convs.iter().zip(&shapes) {
            let fan_in = ch * c.kernel * c.kernel;
            let k = 1.0 / (fan_in.max(1) as f64).sqrt();
            params.push(uniform(rng, c.out_channels * fan_in, k));
            params.push(uniform(rng, c.out_channels, k));
        }
        for (i, o) in self.dense_layers()? {
            let k = 1.0 / (i.max(1) as f64).sqrt();
            params.push(uniform(rng, i * o, k));
            params.push(uniform(rng, o, k));
        }
        Ok(params)
    }
}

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
    /// A short name for run directories: `ddt-il-d2`, `ddt-crl-d2-conv`, `mlp`, `cnn`.
    pub fn short_name(&self) -> String {
        match self {
            Self::Ddt(c) => {
                let node = match c.node {
                    NodeConfig::Simple => "",
                    NodeConfig::Sophisticated { .. } => "-conv",
                };
                format!("ddt-{}-d{}{node}", c.leaves.short_name(), c.depth)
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
}

/// An error naming the first of `found`'s parameters whose length is not `expected`'s (`model`
/// names the model in the message).
pub fn check_lengths(
    model: &str,
    expected: &[usize],
    found: &[Vec<f32>],
) -> Result<(), LearnError> {
    let found: Vec<usize> = found.iter().map(Vec::len).collect();
    check_slot_lengths(model, expected, &found)
}

/// [`check_lengths`] on the lengths alone.
pub(crate) fn check_slot_lengths(
    model: &str,
    expected: &[usize],
    found: &[usize],
) -> Result<(), LearnError> {
    if found.len() != expected.len() {
        return Err(LearnError::input(
            format!("{model} parameters"),
            format!("{} tensors", expected.len()),
            found.len(),
        ));
    }
    for (k, (&p, &n)) in found.iter().zip(expected).enumerate() {
        if p != n {
            return Err(LearnError::input(
                format!("{model} parameter {k}"),
                format!("{n} values"),
                p,
            ));
        }
    }
    Ok(())
}
