//! The on-disk schema of a reward tree (`shared/FORMAT.md` describes it for people).
//!
//! These structs are exactly what the JSON holds; they are not validated. [`crate::RewardTree`]
//! is built from a [`TreeFile`] by [`crate::RewardTree::from_file`], which checks every rule
//! before any array is sized from the file's numbers.

use serde::{Deserialize, Serialize};

/// The value of the `format` field.
pub const FORMAT_NAME: &str = "ddt-reward-tree";
/// The only version this reader understands.
pub const FORMAT_VERSION: u32 = 1;
/// Depths accepted by the reader (2^12 = 4096 leaves at most).
pub const MAX_DEPTH: usize = 12;
/// Largest tree text accepted, in bytes (a depth-2 Atari tree is about 1 MB of JSON).
pub const MAX_FILE_BYTES: usize = 256 << 20;
/// Largest number of input values (features, or channels x height x width).
pub const MAX_INPUT_LEN: usize = 1 << 22;
/// Largest number of values a sophisticated node's convolution may produce.
pub const MAX_CONV_OUTPUT_LEN: usize = 1 << 22;
/// Largest number of reward classes of a CRL leaf.
pub const MAX_CLASSES: usize = 1 << 16;
/// Most characters (Unicode scalar values) in a feature name.
pub const MAX_NAME_CHARS: usize = 256;

/// Checks one feature name: 1 ..= [`MAX_NAME_CHARS`] characters, none of them a control
/// character (Unicode category Cc: U+0000-U+001F, U+007F-U+009F; so no newline or tab). Names
/// travel between people and end up in figures and reports: the bound keeps a label a label.
/// Returns what was found, for the error message, when the name is refused.
pub fn check_name(name: &str) -> Result<(), String> {
    let chars = name.chars().count();
    if chars == 0 || chars > MAX_NAME_CHARS {
        return Err(format!("{chars} characters"));
    }
    match name.char_indices().find(|(_, c)| c.is_control()) {
        Some((at, c)) => Err(format!("control character {:?} at byte {at}", c)),
        None => Ok(()),
    }
}

/// One reward tree, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TreeFile {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// Always [`FORMAT_VERSION`].
    pub version: u32,
    /// What one observation is.
    pub input: InputSpec,
    /// Depth D: 2^D - 1 internal nodes and 2^D leaves.
    pub depth: usize,
    /// Inverse temperature of every internal node: p = sigmoid(beta * (w . x + b)).
    pub beta: f32,
    /// The 2^D - 1 internal nodes in heap order (children of i are 2i+1 (left) and 2i+2).
    pub nodes: Vec<NodeSpec>,
    /// The 2^D leaves, left to right.
    pub leaves: LeafSpec,
    /// Free JSON: environment, dataset, training config, metrics, creation time, ...
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

/// What one observation is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InputSpec {
    /// A vector of named features, e.g. `["cart_position", "pole_angle"]`.
    Features {
        /// One name per feature; the input dimension is their count.
        names: Vec<String>,
        /// Optional `[low, high]` per feature, for sliders and 2-D routing maps.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        display_ranges: Option<Vec<[f32; 2]>>,
    },
    /// An image tensor, channels first (C, H, W), flattened row-major.
    Image {
        /// C.
        channels: usize,
        /// H.
        height: usize,
        /// W.
        width: usize,
        /// `[black, white]`: the range of raw pixel values (this project uses `[0, 1]`).
        value_range: [f32; 2],
        /// Per-channel normalisation applied by inference itself: x' = (x - mean[c]) / std[c].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        normalization: Option<Normalization>,
    },
}

/// Per-channel normalisation of an image input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// Subtracted from every pixel of channel c.
    pub mean: Vec<f32>,
    /// Divides every pixel of channel c after the mean is subtracted (> 0).
    pub std: Vec<f32>,
}

/// One internal node. Written as serde derives it (`"kind"`, then the variant's fields); read
/// by hand (`crate::node_reader`: the same JSON and messages, without serde's buffering of
/// internally tagged enums).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeSpec {
    /// p = sigmoid(beta * (weights . x + bias)); one weight per input value.
    Simple {
        /// One per input value (in the input's flattened order).
        weights: Vec<f32>,
        /// Added to the dot product.
        bias: f32,
    },
    /// p = sigmoid(beta * (weights . flatten(LeakyReLU(conv(x))) + bias)).
    Sophisticated {
        /// The convolution over the (C, H, W) input.
        conv: Conv2dSpec,
        /// LeakyReLU slope for negative inputs (PyTorch's default is 0.01).
        leaky_relu_slope: f32,
        /// One per convolution output value, flattened (out_channel, row, column).
        weights: Vec<f32>,
        /// Added to the dot product.
        bias: f32,
    },
}

/// A 2-D convolution with square kernels (PyTorch's `Conv2d` semantics, zero padding).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conv2dSpec {
    /// Output channels O.
    pub out_channels: usize,
    /// Kernel size K (K x K).
    pub kernel: usize,
    /// Stride S in both directions.
    pub stride: usize,
    /// Zero padding P on every side.
    pub padding: usize,
    /// Kernel weights, shape [O, C, K, K] flattened row-major.
    pub weights: Vec<f32>,
    /// One bias per output channel.
    pub bias: Vec<f32>,
}

/// The leaves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LeafSpec {
    /// CRL: leaf l's soft reward is softmax(logits[l]) . rewards.
    Classes {
        /// The reward vector R = (r_1 .. r_c), at least one value.
        rewards: Vec<f32>,
        /// One logit vector of length c per leaf.
        logits: Vec<Vec<f32>>,
    },
    /// IL: leaf l's reward is softmax(logits[l]) . (r_min, r_max).
    Interpolation {
        /// R_min.
        r_min: f32,
        /// R_max (> R_min).
        r_max: f32,
        /// One pair of logits per leaf.
        logits: Vec<Vec<f32>>,
    },
}

impl InputSpec {
    /// Number of input values, or `None` if it overflows.
    pub fn len_checked(&self) -> Option<usize> {
        match self {
            InputSpec::Features { names, .. } => Some(names.len()),
            InputSpec::Image {
                channels,
                height,
                width,
                ..
            } => channels.checked_mul(*height)?.checked_mul(*width),
        }
    }
}
