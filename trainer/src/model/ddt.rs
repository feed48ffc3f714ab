//! The reward DDT in burn, with exactly ddt-core's maths (`shared/FORMAT.md`): the parity test
//! in `tests/` pins this forward to ddt-core's inference on exported trees.

use burn::module::{Module, Param};
use burn::tensor::activation::{leaky_relu, log_sigmoid, sigmoid, softmax};
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use ddt_core::format::{
    Conv2dSpec, InputSpec, LeafSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION,
};
use ddt_core::RewardTree;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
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
}

/// Configuration of a reward DDT (checked by [`RewardDdtConfig::init`]).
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

/// A sophisticated node's parameters.
#[derive(Module, Debug)]
pub struct ConvNode {
    /// [O, C, K, K].
    pub conv_weight: Param<Tensor<4>>,
    /// [O].
    pub conv_bias: Param<Tensor<1>>,
    /// [O * H' * W', 1].
    pub linear_weight: Param<Tensor<2>>,
    /// [1].
    pub linear_bias: Param<Tensor<1>>,
}

/// A reward DDT.
#[derive(Module, Debug)]
pub struct RewardDdt {
    /// Simple nodes: [input_len, n_nodes] (column i is node i's weights).
    pub node_weights: Option<Param<Tensor<2>>>,
    /// Simple nodes: [n_nodes].
    pub node_bias: Option<Param<Tensor<1>>>,
    /// Sophisticated nodes, in heap order.
    pub conv_nodes: Vec<ConvNode>,
    /// Leaf logits [n_leaves, c].
    pub leaf_logits: Param<Tensor<2>>,
    /// log beta, when beta is trained.
    pub log_beta: Option<Param<Tensor<1>>>,
    /// Everything that is not a parameter.
    #[module(skip)]
    pub fixed: Fixed,
}

/// The constant part of a tree.
#[derive(Debug, Clone)]
pub struct Fixed {
    /// The config the tree was made from.
    pub config: RewardDdtConfig,
    /// Reward values R (c of them; (r_min, r_max) for IL).
    pub rewards: Vec<f32>,
    /// Convolution output (O, H', W') of sophisticated nodes.
    pub conv_out: Option<(usize, usize, usize)>,
}

/// What a forward pass returns.
pub struct DdtOutput {
    /// [N] soft reward.
    pub soft_reward: Tensor<1>,
    /// [N, n_nodes] p(left).
    pub routing: Tensor<2>,
    /// [N, n_nodes] log probability of reaching each internal node.
    pub log_reach_nodes: Tensor<2>,
    /// [N, n_leaves] path probabilities.
    pub path: Tensor<2>,
}

fn tensor1(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

fn tensor2(v: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// Values of a tensor as a Vec (the model's tensors are f32).
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

impl RewardDdtConfig {
    /// Checks the config; the returned error says which field is wrong.
    pub fn check(&self) -> Result<(usize, Option<ConvOut>), DataError> {
        if !(1..=ddt_core::format::MAX_DEPTH).contains(&self.depth) {
            return Err(DataError::parameter("depth", "1..=12", self.depth));
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return Err(DataError::parameter(
                "beta",
                "a finite number > 0",
                self.beta,
            ));
        }
        let input_len = self
            .input
            .len_checked()
            .filter(|&n| n > 0)
            .ok_or_else(|| DataError::parameter("input", "a non-empty input", "empty"))?;
        match &self.leaves {
            LeafConfig::Classes { rewards } if rewards.is_empty() => {
                return Err(DataError::parameter(
                    "leaf rewards",
                    "at least one value",
                    "none",
                ))
            }
            LeafConfig::Interpolation { r_min, r_max }
                if r_min >= r_max || r_min.is_nan() || r_max.is_nan() =>
            {
                return Err(DataError::parameter(
                    "leaf reward range",
                    "r_min < r_max",
                    format!("{r_min} .. {r_max}"),
                ))
            }
            _ => {}
        }
        let conv_out = match (&self.node, &self.input) {
            (NodeConfig::Simple, _) => None,
            (
                NodeConfig::Sophisticated {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                    ..
                },
                InputSpec::Image { height, width, .. },
            ) => {
                let out = |n: usize| {
                    (n + 2 * padding)
                        .checked_sub(*kernel)
                        .map(|d| d / stride.max(&1) + 1)
                };
                match (out(*height), out(*width)) {
                    (Some(h), Some(w)) if *out_channels > 0 && *stride > 0 => {
                        Some((*out_channels, h, w))
                    }
                    _ => {
                        return Err(DataError::parameter(
                            "convolution",
                            "a kernel that fits the padded input, stride and channels >= 1",
                            format!("kernel {kernel} on {height}x{width}"),
                        ))
                    }
                }
            }
            (NodeConfig::Sophisticated { .. }, InputSpec::Features { .. }) => {
                return Err(DataError::parameter(
                    "node",
                    "simple nodes for feature inputs",
                    "sophisticated",
                ))
            }
        };
        Ok((input_len, conv_out))
    }

    /// A tree with weights drawn from `rng` (uniform in +-1/sqrt(fan_in), as PyTorch's Linear
    /// and Conv2d; leaf logits uniform in [-0.1, 0.1]).
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Result<RewardDdt, DataError> {
        let (input_len, conv_out) = self.check()?;
        let n_nodes = (1usize << self.depth) - 1;
        let mut uniform =
            |n: usize, k: f64| -> Vec<f32> { (0..n).map(|_| rng.range(-k, k) as f32).collect() };
        let (node_weights, node_bias, conv_nodes) = match conv_out {
            None => {
                let k = 1.0 / (input_len as f64).sqrt();
                (
                    Some(Param::from_tensor(tensor2(
                        uniform(input_len * n_nodes, k),
                        [input_len, n_nodes],
                        device,
                    ))),
                    Some(Param::from_tensor(tensor1(uniform(n_nodes, k), device))),
                    Vec::new(),
                )
            }
            Some((o, h, w)) => {
                let (NodeConfig::Sophisticated { kernel, .. }, InputSpec::Image { channels, .. }) =
                    (&self.node, &self.input)
                else {
                    return Err(DataError::parameter("node", "sophisticated", "simple"));
                };
                let kc = 1.0 / ((channels * kernel * kernel) as f64).sqrt();
                let kl = 1.0 / ((o * h * w) as f64).sqrt();
                let nodes = (0..n_nodes)
                    .map(|_| ConvNode {
                        conv_weight: Param::from_tensor(Tensor::from_data(
                            TensorData::new(
                                uniform(o * channels * kernel * kernel, kc),
                                [o, *channels, *kernel, *kernel],
                            ),
                            device,
                        )),
                        conv_bias: Param::from_tensor(tensor1(uniform(o, kc), device)),
                        linear_weight: Param::from_tensor(tensor2(
                            uniform(o * h * w, kl),
                            [o * h * w, 1],
                            device,
                        )),
                        linear_bias: Param::from_tensor(tensor1(uniform(1, kl), device)),
                    })
                    .collect();
                (None, None, nodes)
            }
        };
        let rewards = match &self.leaves {
            LeafConfig::Classes { rewards } => rewards.clone(),
            LeafConfig::Interpolation { r_min, r_max } => vec![*r_min, *r_max],
        };
        let c = rewards.len();
        let leaf_logits = Param::from_tensor(tensor2(
            uniform((n_nodes + 1) * c, 0.1),
            [n_nodes + 1, c],
            device,
        ));
        let log_beta = self
            .train_beta
            .then(|| Param::from_tensor(tensor1(vec![self.beta.ln()], device)));
        Ok(RewardDdt {
            node_weights,
            node_bias,
            conv_nodes,
            leaf_logits,
            log_beta,
            fixed: Fixed {
                config: self.clone(),
                rewards,
                conv_out,
            },
        })
    }
}

impl RewardDdt {
    /// Depth.
    pub fn depth(&self) -> usize {
        self.fixed.config.depth
    }

    /// beta as a tensor [1] (trained or fixed).
    fn beta(&self, device: &Device) -> Tensor<1> {
        match &self.log_beta {
            Some(b) => b.val().exp(),
            None => tensor1(vec![self.fixed.config.beta], device),
        }
    }

    /// Pre-sigmoid node values beta (w . h(x) + b).
    ///
    /// # Shapes
    /// - `x`: [N, input_len] -> [N, n_nodes]
    pub fn node_logits(&self, x: Tensor<2>) -> Tensor<2> {
        let device = x.device();
        let [n, _] = x.dims();
        let linear = match (&self.node_weights, &self.node_bias) {
            (Some(w), Some(b)) => x.matmul(w.val()) + b.val().unsqueeze::<2>(), // [N, n_nodes]
            _ => {
                let cfg = &self.fixed.config;
                let (
                    NodeConfig::Sophisticated {
                        stride,
                        padding,
                        leaky_relu_slope,
                        ..
                    },
                    InputSpec::Image {
                        channels,
                        height,
                        width,
                        ..
                    },
                ) = (&cfg.node, &cfg.input)
                else {
                    unreachable!(
                        "a tree without simple weights has sophisticated nodes on an image input"
                    )
                };
                let images = x.reshape([n, *channels, *height, *width]); // [N, C, H, W]
                let cols: Vec<Tensor<2>> = self
                    .conv_nodes
                    .iter()
                    .map(|node| {
                        let h = conv2d(
                            images.clone(),
                            node.conv_weight.val(),
                            Some(node.conv_bias.val()),
                            ConvOptions::new([*stride; 2], [*padding; 2], [1, 1], 1),
                        );
                        let h = leaky_relu(h, f64::from(*leaky_relu_slope)); // [N, O, H', W']
                        let [_, o, oh, ow] = h.dims();
                        h.reshape([n, o * oh * ow]).matmul(node.linear_weight.val())
                            + node.linear_bias.val().unsqueeze::<2>() // [N, 1]
                    })
                    .collect();
                Tensor::cat(cols, 1) // [N, n_nodes]
            }
        };
        linear * self.beta(&device).unsqueeze::<2>()
    }

    /// Leaf values softmax(phi_l) . R.
    ///
    /// # Shapes
    /// - returns [n_leaves]
    pub fn leaf_values(&self) -> Tensor<1> {
        let device = self.leaf_logits.val().device();
        let q = softmax(self.leaf_logits.val(), 1); // [L, c]
        let c = self.fixed.rewards.len();
        let r = tensor2(self.fixed.rewards.clone(), [c, 1], &device);
        let [l, _] = q.dims();
        q.matmul(r).reshape([l]) // [L]
    }

    /// Soft reward, routing and path probabilities.
    ///
    /// # Shapes
    /// - `x`: [N, input_len] -> soft [N], routing [N, n_nodes], path [N, n_leaves]
    pub fn forward(&self, x: Tensor<2>) -> DdtOutput {
        let [n, _] = x.dims();
        let z = self.node_logits(x); // [N, n_nodes]
        let log_left = log_sigmoid(z.clone());
        let log_right = log_sigmoid(z.clone().neg());
        let device = z.device();
        // Level by level: the reach of level d's nodes [N, 2^d] -> level d+1's [N, 2^(d+1)];
        // node k of a level has children 2k (left) and 2k + 1 (right) on the next level.
        let mut reach = Tensor::<2>::zeros([n, 1], &device);
        let mut node_reach = Vec::with_capacity(self.depth());
        for d in 0..self.depth() {
            let (first, width) = ((1usize << d) - 1, 1usize << d);
            node_reach.push(reach.clone());
            let l = reach.clone() + log_left.clone().narrow(1, first, width);
            let r = reach + log_right.clone().narrow(1, first, width);
            reach = Tensor::stack::<3>(vec![l, r], 2).reshape([n, 2 * width]);
        }
        let path = reach.exp(); // [N, L]
        let values = self.leaf_values(); // [L]
        let [_, n_leaves] = path.dims();
        let soft = path
            .clone()
            .matmul(values.reshape([n_leaves, 1]))
            .reshape([n]);
        DdtOutput {
            soft_reward: soft,
            routing: sigmoid(z),
            log_reach_nodes: Tensor::cat(node_reach, 1),
            path,
        }
    }

    /// The Frosst & Hinton routing penalty over a batch (the paper's appendix):
    /// alpha_i = sum_x P_i(x) p_i(x) / sum_x P_i(x) over ALL states, clamped to [1e-8, 1 - 1e-8];
    /// C = -sum_i lambda 2^-depth(i) (0.5 log alpha_i + 0.5 log(1 - alpha_i)).
    ///
    /// # Shapes
    /// - `out`: a forward over [N] states -> [1]
    pub fn routing_penalty(&self, out: &DdtOutput, lambda: f32) -> Tensor<1> {
        let reach = out.log_reach_nodes.clone().exp(); // [N, n_nodes]
        let num = (reach.clone() * out.routing.clone()).sum_dim(0); // [1, n_nodes]
        let den = reach.sum_dim(0);
        let alpha = (num / den).clamp(1e-8, 1.0 - 1e-8);
        let [_, n_nodes] = alpha.dims();
        let weights: Vec<f32> = (0..n_nodes)
            .map(|i| lambda * 0.5f32.powi(RewardTree::node_depth(i) as i32))
            .collect();
        let w = tensor2(weights, [1, n_nodes], &alpha.device());
        let per_node = (alpha.clone().log() + (alpha.neg() + 1.0).log()) * 0.5; // [1, n_nodes]
        (per_node * w).sum().neg()
    }

    /// The tree in ddt-core's format (validated), with `metadata`.
    pub fn export(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<RewardTree, ddt_core::FormatError> {
        let cfg = &self.fixed.config;
        let n_nodes = (1usize << cfg.depth) - 1;
        let beta = match &self.log_beta {
            Some(b) => values(b.val().exp())[0],
            None => cfg.beta,
        };
        let nodes = match (&self.node_weights, &self.node_bias) {
            (Some(w), Some(b)) => {
                let w = values(w.val()); // [input_len, n_nodes] row-major
                let b = values(b.val());
                (0..n_nodes)
                    .map(|i| NodeSpec::Simple {
                        weights: w.iter().skip(i).step_by(n_nodes).copied().collect(),
                        bias: b[i],
                    })
                    .collect()
            }
            _ => {
                let NodeConfig::Sophisticated {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                    leaky_relu_slope,
                } = cfg.node.clone()
                else {
                    unreachable!("checked at init")
                };
                self.conv_nodes
                    .iter()
                    .map(|n| NodeSpec::Sophisticated {
                        conv: Conv2dSpec {
                            out_channels,
                            kernel,
                            stride,
                            padding,
                            weights: values(n.conv_weight.val()),
                            bias: values(n.conv_bias.val()),
                        },
                        leaky_relu_slope,
                        weights: values(n.linear_weight.val()),
                        bias: values(n.linear_bias.val())[0],
                    })
                    .collect()
            }
        };
        let c = self.fixed.rewards.len();
        let logits: Vec<Vec<f32>> = values(self.leaf_logits.val())
            .chunks(c)
            .map(<[f32]>::to_vec)
            .collect();
        let leaves = cfg.leaves.spec(logits);
        RewardTree::from_file(TreeFile {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            input: cfg.input.clone(),
            depth: cfg.depth,
            beta,
            nodes,
            leaves,
            metadata,
        })
    }

    /// A model holding an exported tree's parameters (to resume training or fine-tune).
    pub fn from_tree(
        tree: &RewardTree,
        train_beta: bool,
        device: &Device,
    ) -> Result<Self, DataError> {
        let spec = tree.spec();
        let n_nodes = tree.n_nodes();
        let (n, l) = (&spec.nodes[0], &spec.leaves);
        let (node, leaves) = (
            match n {
                NodeSpec::Simple { .. } => NodeConfig::Simple,
                NodeSpec::Sophisticated {
                    conv,
                    leaky_relu_slope,
                    ..
                } => NodeConfig::Sophisticated {
                    out_channels: conv.out_channels,
                    kernel: conv.kernel,
                    stride: conv.stride,
                    padding: conv.padding,
                    leaky_relu_slope: *leaky_relu_slope,
                },
            },
            LeafConfig::from_spec(l).0,
        );
        let config = RewardDdtConfig {
            input: spec.input.clone(),
            depth: spec.depth,
            beta: spec.beta,
            train_beta,
            node,
            leaves,
        };
        let mut model = config.init(device, &mut Rng::new(0))?;
        let input_len = tree.input_len();
        match (&mut model.node_weights, &mut model.node_bias) {
            (Some(w), Some(b)) => {
                let mut wv = vec![0.0; input_len * n_nodes];
                let mut bv = vec![0.0; n_nodes];
                for (i, n) in spec.nodes.iter().enumerate() {
                    let NodeSpec::Simple { weights, bias } = n else {
                        return Err(DataError::parameter(
                            "nodes",
                            "all simple or all sophisticated",
                            "a mix",
                        ));
                    };
                    for (j, v) in weights.iter().enumerate() {
                        wv[j * n_nodes + i] = *v;
                    }
                    bv[i] = *bias;
                }
                *w = Param::from_tensor(tensor2(wv, [input_len, n_nodes], device));
                *b = Param::from_tensor(tensor1(bv, device));
            }
            _ => {
                for (node, n) in model.conv_nodes.iter_mut().zip(&spec.nodes) {
                    let NodeSpec::Sophisticated {
                        conv,
                        weights,
                        bias,
                        ..
                    } = n
                    else {
                        return Err(DataError::parameter(
                            "nodes",
                            "all simple or all sophisticated",
                            "a mix",
                        ));
                    };
                    let shape = node.conv_weight.val().dims();
                    node.conv_weight = Param::from_tensor(Tensor::from_data(
                        TensorData::new(conv.weights.clone(), shape),
                        device,
                    ));
                    node.conv_bias = Param::from_tensor(tensor1(conv.bias.clone(), device));
                    node.linear_weight =
                        Param::from_tensor(tensor2(weights.clone(), [weights.len(), 1], device));
                    node.linear_bias = Param::from_tensor(tensor1(vec![*bias], device));
                }
            }
        }
        let c = model.fixed.rewards.len();
        let logits: Vec<f32> = match &spec.leaves {
            LeafSpec::Classes { logits, .. } | LeafSpec::Interpolation { logits, .. } => {
                logits.concat()
            }
        };
        model.leaf_logits = Param::from_tensor(tensor2(logits, [n_nodes + 1, c], device));
        Ok(model)
    }
}
