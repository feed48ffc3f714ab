//! The reward DDT as a burn module: the autodiff reference (`--gradient autodiff`, the gradient
//! tests) for ddt-learn's hand-derived trees, with exactly ddt-core's maths (`shared/FORMAT.md`):
//! the parity test in `tests/` pins this forward to ddt-core's inference on exported trees.
//! Its configuration and initial draw are ddt-learn's ([`RewardDdtConfig`]).

use burn::module::{Module, Param};
use burn::tensor::activation::{leaky_relu, log_sigmoid, sigmoid, softmax};
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use ddt_core::format::{
    Conv2dSpec, InputSpec, LeafSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION,
};
use ddt_core::RewardTree;
pub use ddt_learn::config::{ConvOut, LeafConfig, NodeConfig, RewardDdtConfig};
use ddt_learn::rng::Rng;
use ddt_learn::tree::{SimpleTree, SophisticatedTree};

use crate::error::TrainerError;
use crate::model::BurnInit;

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

impl BurnInit for RewardDdtConfig {
    type Module = RewardDdt;

    /// The module holding ddt-learn's initial draw ([`SimpleTree::init`],
    /// [`SophisticatedTree::init`]): the same numbers the hand-derived trees start from.
    fn init(&self, device: &Device, rng: &mut Rng) -> Result<RewardDdt, TrainerError> {
        let tree = match self.node {
            NodeConfig::Simple => SimpleTree::init(self, rng)?.export(Default::default()),
            NodeConfig::Sophisticated { .. } => {
                SophisticatedTree::init(self, rng)?.export(Default::default())
            }
        }
        .map_err(|e| TrainerError::input("initial tree", "a valid tree", e))?;
        let mut module = RewardDdt::from_tree(&tree, self.train_beta, device)?;
        // The config as given (the exported tree's may differ in beta by a rounding of ln/exp).
        module.fixed.config = self.clone();
        Ok(module)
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
    ) -> Result<Self, TrainerError> {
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
        let (_, conv_out) = config.check()?;
        let (mut node_weights, mut node_bias, mut conv_nodes) = (None, None, Vec::new());
        if config.node == NodeConfig::Simple {
            let (w, b) = simple_params(tree, device)?;
            (node_weights, node_bias) = (Some(w), Some(b));
        } else {
            conv_nodes = conv_nodes_of(tree, device)?;
        }
        let rewards = config.leaves.rewards();
        let c = rewards.len();
        let logits: Vec<f32> = match &spec.leaves {
            LeafSpec::Classes { logits, .. } | LeafSpec::Interpolation { logits, .. } => {
                logits.concat()
            }
        };
        Ok(Self {
            node_weights,
            node_bias,
            conv_nodes,
            leaf_logits: Param::from_tensor(tensor2(logits, [n_nodes + 1, c], device)),
            log_beta: train_beta.then(|| Param::from_tensor(tensor1(vec![spec.beta.ln()], device))),
            fixed: Fixed {
                config,
                rewards,
                conv_out,
            },
        })
    }
}

fn mixed_nodes() -> TrainerError {
    TrainerError::input("nodes", "all simple or all sophisticated", "a mix")
}

/// A simple-node tree's weights [input_len, n_nodes] (column i is node i's) and biases.
fn simple_params(
    tree: &RewardTree,
    device: &Device,
) -> Result<(Param<Tensor<2>>, Param<Tensor<1>>), TrainerError> {
    let (n_nodes, input_len) = (tree.n_nodes(), tree.input_len());
    let mut wv = vec![0.0; input_len * n_nodes];
    let mut bv = vec![0.0; n_nodes];
    for (i, n) in tree.spec().nodes.iter().enumerate() {
        let NodeSpec::Simple { weights, bias } = n else {
            return Err(mixed_nodes());
        };
        for (j, v) in weights.iter().enumerate() {
            wv[j * n_nodes + i] = *v;
        }
        bv[i] = *bias;
    }
    Ok((
        Param::from_tensor(tensor2(wv, [input_len, n_nodes], device)),
        Param::from_tensor(tensor1(bv, device)),
    ))
}

/// A sophisticated-node tree's nodes as burn parameters.
fn conv_nodes_of(tree: &RewardTree, device: &Device) -> Result<Vec<ConvNode>, TrainerError> {
    let spec = tree.spec();
    let InputSpec::Image { channels, .. } = spec.input else {
        return Err(mixed_nodes());
    };
    spec.nodes
        .iter()
        .map(|n| {
            let NodeSpec::Sophisticated {
                conv,
                weights,
                bias,
                ..
            } = n
            else {
                return Err(mixed_nodes());
            };
            let shape = [conv.out_channels, channels, conv.kernel, conv.kernel];
            Ok(ConvNode {
                conv_weight: Param::from_tensor(Tensor::from_data(
                    TensorData::new(conv.weights.clone(), shape),
                    device,
                )),
                conv_bias: Param::from_tensor(tensor1(conv.bias.clone(), device)),
                linear_weight: Param::from_tensor(tensor2(
                    weights.clone(),
                    [weights.len(), 1],
                    device,
                )),
                linear_bias: Param::from_tensor(tensor1(vec![*bias], device)),
            })
        })
        .collect()
}
