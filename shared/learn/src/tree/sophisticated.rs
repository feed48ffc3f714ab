//! The sophisticated-node reward DDT (the paper's Atari trees) with a hand-derived gradient.
//!
//! Node i: z_i = beta (w_i . flatten(LeakyReLU(conv_i(x))) + b_i). All nodes convolve the same
//! input with the same geometry, so one state's patches ([`ddt_core::inference::patch_row`],
//! the code the browser runs) feed one GEMM for every node's kernels at once:
//! pre [P, n*O] = cols [P, C*K*K] . W^T. Backward: dL/dpre from the linear layer and the
//! LeakyReLU, then dW = dpre^T . cols (the patches are rebuilt rather than stored: 1.2 MB per
//! Atari stack). No gradient flows into the input. burn's CPU convolution with autodiff is an
//! order of magnitude slower on these shapes (`ddt-train bench --node sophisticated`).
//!
//! States are processed in fixed chunks of [`CHUNK`] on up to `threads` threads; partial
//! gradients are summed in chunk order, so the result does not depend on the thread count.
//! The routing part is [`crate::tree::routing`]; a test in ddt-train checks every gradient
//! against burn's autodiff.

use ddt_core::format::{Conv2dSpec, InputSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION};
use ddt_core::{ConvGeometry, RewardTree};
use ndarray::{Array2, ArrayView2, ArrayViewMut2};
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::config::{uniform, LeafConfig, NodeConfig, RewardDdtConfig};
use crate::conv::{leaky, patches};
use crate::error::LearnError;
use crate::loss::{BatchLoss, PairBatch};
use crate::parallel::{parallel_map, run_chunks};
use crate::rng::Rng;
use crate::tree::routing::{routing_backward, RoutingGrads};

/// States per work item.
pub const CHUNK: usize = 16;

/// Parameters of a sophisticated-node tree, flat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SophisticatedTree {
    /// The configuration (sophisticated nodes on an image input).
    pub config: RewardDdtConfig,
    /// [n_nodes * O, C * K * K]: node i's kernels are rows i*O .. (i+1)*O.
    pub conv_weights: Vec<f32>,
    /// [n_nodes * O].
    pub conv_bias: Vec<f32>,
    /// [n_nodes, O * H' * W'] (flattened (o, y, x), as the format).
    pub linear_weights: Vec<f32>,
    /// [n_nodes].
    pub linear_bias: Vec<f32>,
    /// [n_leaves, c] row-major.
    pub leaf_logits: Vec<f32>,
    /// log beta (trained only when the config says so).
    pub log_beta: f32,
}

/// Gradients, in [`SophisticatedTree`]'s layout.
#[derive(Debug, Clone, PartialEq)]
pub struct SophisticatedTreeGrads {
    /// d/d conv weights.
    pub conv_weights: Vec<f32>,
    /// d/d conv bias.
    pub conv_bias: Vec<f32>,
    /// d/d linear weights.
    pub linear_weights: Vec<f32>,
    /// d/d linear bias.
    pub linear_bias: Vec<f32>,
    /// d/d leaf logits.
    pub leaf_logits: Vec<f32>,
    /// d/d log beta (0 unless beta is trained).
    pub log_beta: f32,
}

impl SophisticatedTreeGrads {
    fn zeros(t: &SophisticatedTree) -> Self {
        Self {
            conv_weights: vec![0.0; t.conv_weights.len()],
            conv_bias: vec![0.0; t.conv_bias.len()],
            linear_weights: vec![0.0; t.linear_weights.len()],
            linear_bias: vec![0.0; t.linear_bias.len()],
            leaf_logits: Vec::new(),
            log_beta: 0.0,
        }
    }

    fn add(&mut self, other: &Self) {
        for (a, b) in [
            (&mut self.conv_weights, &other.conv_weights),
            (&mut self.conv_bias, &other.conv_bias),
            (&mut self.linear_weights, &other.linear_weights),
            (&mut self.linear_bias, &other.linear_bias),
        ] {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }
}

/// The convolution geometry and LeakyReLU slope of `config` (sophisticated nodes on an image).
pub fn geometry(config: &RewardDdtConfig) -> Result<(ConvGeometry, f32), LearnError> {
    let (
        NodeConfig::Sophisticated {
            out_channels,
            kernel,
            stride,
            padding,
            leaky_relu_slope,
        },
        InputSpec::Image {
            channels,
            height,
            width,
            ..
        },
    ) = (&config.node, &config.input)
    else {
        return Err(LearnError::config(
            "node",
            "sophisticated nodes on an image input",
            "another combination",
        ));
    };
    let out = |n: usize| {
        (n + 2 * padding)
            .checked_sub(*kernel)
            .map(|d| d / stride + 1)
    };
    let (Some(out_height), Some(out_width)) = (out(*height), out(*width)) else {
        return Err(LearnError::config(
            "kernel",
            "no larger than the padded input",
            kernel,
        ));
    };
    Ok((
        ConvGeometry {
            in_channels: *channels,
            in_height: *height,
            in_width: *width,
            out_channels: *out_channels,
            kernel: *kernel,
            stride: *stride,
            padding: *padding,
            out_height,
            out_width,
        },
        *leaky_relu_slope,
    ))
}

impl SophisticatedTree {
    /// The parameters of `tree` (which must have sophisticated nodes of one geometry).
    pub fn from_tree(tree: &RewardTree, train_beta: bool) -> Result<Self, LearnError> {
        let spec = tree.spec();
        let mut first: Option<(usize, usize, usize, usize, f32)> = None;
        let (mut conv_weights, mut conv_bias, mut linear_weights, mut linear_bias) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (i, node) in spec.nodes.iter().enumerate() {
            let NodeSpec::Sophisticated {
                conv,
                leaky_relu_slope,
                weights,
                bias,
            } = node
            else {
                return Err(LearnError::config(
                    format!("nodes[{i}]"),
                    "a sophisticated node",
                    "a simple node",
                ));
            };
            let shape = (
                conv.out_channels,
                conv.kernel,
                conv.stride,
                conv.padding,
                *leaky_relu_slope,
            );
            if first.is_some_and(|f| f != shape) {
                return Err(LearnError::config(
                    format!("nodes[{i}].conv"),
                    "the geometry of nodes[0]",
                    "another one",
                ));
            }
            first = Some(shape);
            conv_weights.extend_from_slice(&conv.weights);
            conv_bias.extend_from_slice(&conv.bias);
            linear_weights.extend_from_slice(weights);
            linear_bias.push(*bias);
        }
        let Some((out_channels, kernel, stride, padding, leaky_relu_slope)) = first else {
            return Err(LearnError::config("nodes", "at least one", 0));
        };
        let (leaves, logits) = LeafConfig::from_spec(&spec.leaves);
        Ok(Self {
            config: RewardDdtConfig {
                input: spec.input.clone(),
                depth: spec.depth,
                beta: spec.beta,
                train_beta,
                node: NodeConfig::Sophisticated {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                    leaky_relu_slope,
                },
                leaves,
            },
            conv_weights,
            conv_bias,
            linear_weights,
            linear_bias,
            leaf_logits: logits.concat(),
            log_beta: spec.beta.ln(),
        })
    }

    /// A tree with weights drawn from `rng`, node by node in heap order: kernels and their
    /// biases uniform in +-1/sqrt(C K K), the linear layer's weights and bias in
    /// +-1/sqrt(O H' W') (PyTorch's Conv2d and Linear); then leaf logits in [-0.1, 0.1].
    pub fn init(config: &RewardDdtConfig, rng: &mut Rng) -> Result<Self, LearnError> {
        let (_, conv) = config.check()?;
        let ((g, _), Some((o, h, w))) = (geometry(config)?, conv) else {
            return Err(LearnError::config("node", "sophisticated nodes", "simple"));
        };
        let n = config.n_nodes();
        let kc = 1.0 / (g.patch_len() as f64).sqrt();
        let kl = 1.0 / ((o * h * w) as f64).sqrt();
        let (mut conv_weights, mut conv_bias, mut linear_weights, mut linear_bias) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            conv_weights.extend(uniform(rng, o * g.patch_len(), kc));
            conv_bias.extend(uniform(rng, o, kc));
            linear_weights.extend(uniform(rng, o * h * w, kl));
            linear_bias.extend(uniform(rng, 1, kl));
        }
        let leaf_logits = uniform(rng, (n + 1) * config.leaves.rewards().len(), 0.1);
        Ok(Self {
            config: config.clone(),
            conv_weights,
            conv_bias,
            linear_weights,
            linear_bias,
            leaf_logits,
            log_beta: config.beta.ln(),
        })
    }

    /// Internal nodes.
    pub fn n_nodes(&self) -> usize {
        self.linear_bias.len()
    }

    /// Lengths of the optimiser slots: conv weights, conv bias, linear weights, linear bias,
    /// leaf logits, and log beta if trained.
    pub fn slot_lengths(&self) -> Vec<usize> {
        let mut v = vec![
            self.conv_weights.len(),
            self.conv_bias.len(),
            self.linear_weights.len(),
            self.linear_bias.len(),
            self.leaf_logits.len(),
        ];
        if self.config.train_beta {
            v.push(1);
        }
        v
    }

    /// One Adam step with `grads`.
    pub fn apply(&mut self, adam: &mut Adam, grads: &SophisticatedTreeGrads) {
        let mut beta = [self.log_beta];
        let beta_grad = [grads.log_beta];
        let mut params: Vec<&mut [f32]> = vec![
            &mut self.conv_weights,
            &mut self.conv_bias,
            &mut self.linear_weights,
            &mut self.linear_bias,
            &mut self.leaf_logits,
        ];
        let mut g: Vec<&[f32]> = vec![
            &grads.conv_weights,
            &grads.conv_bias,
            &grads.linear_weights,
            &grads.linear_bias,
            &grads.leaf_logits,
        ];
        if self.config.train_beta {
            params.push(&mut beta);
            g.push(&beta_grad);
        }
        adam.step(&mut params, &g);
        self.log_beta = beta[0];
    }

    fn beta(&self) -> f32 {
        if self.config.train_beta {
            self.log_beta.exp()
        } else {
            self.config.beta
        }
    }

    /// Node logits and pre-activations of `states`.
    ///
    /// # Shapes
    /// - `states`: [M, C*H*W] -> z [M, n_nodes], pre [M, P * n*O] (per state [P, n*O])
    fn forward(
        &self,
        g: &ConvGeometry,
        slope: f32,
        states: ArrayView2<'_, f32>,
        threads: usize,
    ) -> (Array2<f32>, Array2<f32>) {
        let (n, o) = (self.n_nodes(), g.out_channels);
        let (p_len, patch) = (g.out_height * g.out_width, g.patch_len());
        let m = states.nrows();
        let kernels = ArrayView2::from_shape((n * o, patch), &self.conv_weights)
            .unwrap_or_else(|_| unreachable!("conv weights are [n*O, C*K*K]"));
        let mut z = Array2::<f32>::zeros((m, n));
        let mut pre = Array2::<f32>::zeros((m, p_len * n * o));
        let beta = self.beta();
        let work = |rows: std::ops::Range<usize>,
                    mut z: ArrayViewMut2<'_, f32>,
                    mut pre: ArrayViewMut2<'_, f32>| {
            let mut cols = Array2::<f32>::zeros((p_len, patch));
            for (k, s) in rows.enumerate() {
                let row = states.row(s);
                let owned;
                let x = match row.as_slice() {
                    Some(x) => x,
                    None => {
                        owned = row.to_vec();
                        &owned
                    }
                };
                patches(g, x, cols.as_slice_mut().unwrap_or_else(|| unreachable!()));
                let mut out = ArrayViewMut2::from_shape(
                    (p_len, n * o),
                    pre.row_mut(k)
                        .into_slice()
                        .unwrap_or_else(|| unreachable!()),
                )
                .unwrap_or_else(|_| unreachable!("pre rows are [P, n*O]"));
                ndarray::linalg::general_mat_mul(1.0, &cols, &kernels.t(), 0.0, &mut out);
                for i in 0..n {
                    let lin = &self.linear_weights[i * o * p_len..][..o * p_len];
                    let mut acc = 0.0f32;
                    for c in 0..o {
                        let b = self.conv_bias[i * o + c];
                        let w = &lin[c * p_len..][..p_len];
                        for (p, &wp) in w.iter().enumerate() {
                            let v = &mut out[[p, i * o + c]];
                            *v += b;
                            acc += leaky(*v, slope) * wp;
                        }
                    }
                    z[[k, i]] = beta * (acc + self.linear_bias[i]);
                }
            }
        };
        run_chunks(m, CHUNK, threads, &mut z, &mut pre, work);
        (z, pre)
    }

    /// Loss of a batch and its gradient with respect to every parameter, on up to `threads`
    /// threads.
    ///
    /// # Shapes
    /// - `batch.states`: [M, C*H*W]; `batch.ranges`, `batch.labels`: [B]
    pub fn loss_and_grads(
        &self,
        batch: &PairBatch<'_>,
        lambda: f32,
        threads: usize,
    ) -> Result<(BatchLoss, SophisticatedTreeGrads), LearnError> {
        let (g, slope) = geometry(&self.config)?;
        let (n, o) = (self.n_nodes(), g.out_channels);
        let (p_len, patch) = (g.out_height * g.out_width, g.patch_len());
        let (z, pre) = self.forward(&g, slope, batch.states, threads);
        let RoutingGrads {
            loss,
            adj_z,
            leaf_logits,
        } = routing_backward(
            &z,
            &self.leaf_logits,
            &self.config.leaves.rewards(),
            batch,
            lambda,
        );
        let beta = self.beta();
        let m = z.nrows();
        let chunks: Vec<std::ops::Range<usize>> = (0..m)
            .step_by(CHUNK)
            .map(|s| s..(s + CHUNK).min(m))
            .collect();
        let backward = |rows: std::ops::Range<usize>| -> SophisticatedTreeGrads {
            let mut grads = SophisticatedTreeGrads::zeros(self);
            let mut cols = Array2::<f32>::zeros((p_len, patch));
            let mut d_pre = Array2::<f32>::zeros((p_len, n * o));
            let mut d_kernels = Array2::<f32>::zeros((n * o, patch));
            for s in rows {
                let row = batch.states.row(s);
                let owned;
                let x = match row.as_slice() {
                    Some(x) => x,
                    None => {
                        owned = row.to_vec();
                        &owned
                    }
                };
                let pre = ArrayView2::from_shape(
                    (p_len, n * o),
                    pre.row(s).to_slice().unwrap_or_else(|| unreachable!()),
                )
                .unwrap_or_else(|_| unreachable!("pre rows are [P, n*O]"));
                for i in 0..n {
                    // z_i = beta (lin_i . act + b_i).
                    let d_lin = beta * adj_z[[s, i]];
                    grads.linear_bias[i] += d_lin;
                    for c in 0..o {
                        let col = i * o + c;
                        let w = &self.linear_weights[(i * o + c) * p_len..][..p_len];
                        let gw = &mut grads.linear_weights[(i * o + c) * p_len..][..p_len];
                        let mut d_bias = 0.0f32;
                        for p in 0..p_len {
                            let v = pre[[p, col]];
                            gw[p] += d_lin * leaky(v, slope);
                            let d = d_lin * w[p] * if v >= 0.0 { 1.0 } else { slope };
                            d_pre[[p, col]] = d;
                            d_bias += d;
                        }
                        grads.conv_bias[col] += d_bias;
                    }
                }
                patches(&g, x, cols.as_slice_mut().unwrap_or_else(|| unreachable!()));
                ndarray::linalg::general_mat_mul(1.0, &d_pre.t(), &cols, 1.0, &mut d_kernels);
            }
            grads.conv_weights = d_kernels.into_raw_vec_and_offset().0;
            grads
        };
        let partial = parallel_map(&chunks, threads, backward);
        let mut grads = SophisticatedTreeGrads::zeros(self);
        for p in &partial {
            grads.add(p);
        }
        grads.leaf_logits = leaf_logits;
        grads.log_beta = if self.config.train_beta {
            (&adj_z * &z).sum()
        } else {
            0.0
        };
        Ok((loss, grads))
    }

    /// The tree in ddt-core's format, validated, with `metadata`.
    pub fn export(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<RewardTree, ddt_core::FormatError> {
        let n = self.n_nodes();
        let rewards = self.config.leaves.rewards();
        let logits: Vec<Vec<f32>> = self
            .leaf_logits
            .chunks(rewards.len())
            .map(<[f32]>::to_vec)
            .collect();
        let NodeConfig::Sophisticated {
            out_channels,
            kernel,
            stride,
            padding,
            leaky_relu_slope,
        } = self.config.node
        else {
            unreachable!("a SophisticatedTree has sophisticated nodes")
        };
        let per_kernel = self.conv_weights.len() / n.max(1);
        let per_linear = self.linear_weights.len() / n.max(1);
        RewardTree::from_file(TreeFile {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            input: self.config.input.clone(),
            depth: self.config.depth,
            beta: self.beta(),
            nodes: (0..n)
                .map(|i| NodeSpec::Sophisticated {
                    conv: Conv2dSpec {
                        out_channels,
                        kernel,
                        stride,
                        padding,
                        weights: self.conv_weights[i * per_kernel..][..per_kernel].to_vec(),
                        bias: self.conv_bias[i * out_channels..][..out_channels].to_vec(),
                    },
                    leaky_relu_slope,
                    weights: self.linear_weights[i * per_linear..][..per_linear].to_vec(),
                    bias: self.linear_bias[i],
                })
                .collect(),
            leaves: self.config.leaves.spec(logits),
            metadata,
        })
    }
}
