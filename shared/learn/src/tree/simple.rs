//! The simple-node reward DDT with a hand-derived gradient: how every simple-node tree trains.
//!
//! burn's autodiff spends most of a small tree's step on per-op bookkeeping (`ddt-train bench`
//! prints the ratio), so trees with simple nodes train here instead: the forward is two small
//! GEMMs plus O(nodes) work per state, the backward the mirror image. The maths is exactly that
//! of ddt-train's burn reference module (`ddt_train::model::burn_reference::RewardDdt`); a test
//! there checks loss and every gradient against burn's autodiff on the same parameters, with and
//! without the routing penalty and a trained beta.
//!
//! The routing part of the backward is [`crate::tree::routing`].

use ddt_core::format::{InputSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION};
use ddt_core::RewardTree;
use ndarray::{ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::config::{uniform, LeafConfig, NodeConfig, RewardDdtConfig};
use crate::error::LearnError;
use crate::loss::{BatchLoss, PairBatch};
use crate::rng::Rng;
use crate::tree::routing::{routing_backward, RoutingGrads};

/// Parameters of a simple-node tree, flat (the layout of the burn reference module's tensors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleTree {
    /// The configuration (simple nodes).
    pub config: RewardDdtConfig,
    /// [input_len, n_nodes] row-major: column i is node i's weights.
    pub weights: Vec<f32>,
    /// [n_nodes].
    pub bias: Vec<f32>,
    /// [n_leaves, c] row-major.
    pub leaf_logits: Vec<f32>,
    /// log beta (trained only when the config says so).
    pub log_beta: f32,
}

/// Gradients, in [`SimpleTree`]'s layout.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleTreeGrads {
    /// d/d weights.
    pub weights: Vec<f32>,
    /// d/d bias.
    pub bias: Vec<f32>,
    /// d/d leaf logits.
    pub leaf_logits: Vec<f32>,
    /// d/d log beta (0 unless beta is trained).
    pub log_beta: f32,
}

impl SimpleTree {
    /// The parameters of `tree` (which must have simple nodes); `train_beta` as in the config.
    pub fn from_tree(tree: &RewardTree, train_beta: bool) -> Result<Self, LearnError> {
        let spec = tree.spec();
        let n = tree.n_nodes();
        let input_len = tree.input_len();
        let mut weights = vec![0.0; input_len * n];
        let mut bias = vec![0.0; n];
        for (i, node) in spec.nodes.iter().enumerate() {
            let NodeSpec::Simple {
                weights: w,
                bias: b,
            } = node
            else {
                return Err(LearnError::config(
                    format!("nodes[{i}]"),
                    "a simple node",
                    "a sophisticated node",
                ));
            };
            for (j, v) in w.iter().enumerate() {
                weights[j * n + i] = *v;
            }
            bias[i] = *b;
        }
        let (leaves, logits) = LeafConfig::from_spec(&spec.leaves);
        Ok(Self {
            config: RewardDdtConfig {
                input: spec.input.clone(),
                depth: spec.depth,
                beta: spec.beta,
                train_beta,
                node: NodeConfig::Simple,
                leaves,
            },
            weights,
            bias,
            leaf_logits: logits.concat(),
            log_beta: spec.beta.ln(),
        })
    }

    /// Internal nodes.
    pub fn n_nodes(&self) -> usize {
        self.bias.len()
    }

    /// Input features per state.
    pub fn input_len(&self) -> usize {
        self.weights.len() / self.n_nodes().max(1)
    }

    /// The reward values R (IL: (r_min, r_max)).
    fn rewards(&self) -> Vec<f32> {
        self.config.leaves.rewards()
    }

    /// A tree with weights drawn from `rng`: node weights and biases uniform in
    /// +-1/sqrt(input_len) (PyTorch's Linear), leaf logits uniform in [-0.1, 0.1], in that order.
    pub fn init(config: &RewardDdtConfig, rng: &mut Rng) -> Result<Self, LearnError> {
        let (input_len, conv) = config.check()?;
        if conv.is_some() {
            return Err(LearnError::config("node", "simple nodes", "sophisticated"));
        }
        let n = config.n_nodes();
        let k = 1.0 / (input_len as f64).sqrt();
        let weights = uniform(rng, input_len * n, k);
        let bias = uniform(rng, n, k);
        let leaf_logits = uniform(rng, (n + 1) * config.leaves.rewards().len(), 0.1);
        Ok(Self {
            config: config.clone(),
            weights,
            bias,
            leaf_logits,
            log_beta: config.beta.ln(),
        })
    }

    /// Lengths of the optimiser slots: weights, bias, leaf logits, and log beta if trained.
    pub fn slot_lengths(&self) -> Vec<usize> {
        let mut v = vec![self.weights.len(), self.bias.len(), self.leaf_logits.len()];
        if self.config.train_beta {
            v.push(1);
        }
        v
    }

    /// One Adam step with `grads`.
    pub fn apply(&mut self, adam: &mut Adam, grads: &SimpleTreeGrads) {
        let mut beta = [self.log_beta];
        let beta_grad = [grads.log_beta];
        let mut params: Vec<&mut [f32]> =
            vec![&mut self.weights, &mut self.bias, &mut self.leaf_logits];
        let mut g: Vec<&[f32]> = vec![&grads.weights, &grads.bias, &grads.leaf_logits];
        if self.config.train_beta {
            params.push(&mut beta);
            g.push(&beta_grad);
        }
        adam.step(&mut params, &g);
        self.log_beta = beta[0];
    }

    /// Loss of a batch and its gradient with respect to every parameter.
    ///
    /// # Shapes
    /// - `batch.states`: [M, input_len]; `batch.ranges`, `batch.labels`: [B]
    pub fn loss_and_grads(
        &self,
        batch: &PairBatch<'_>,
        lambda: f32,
    ) -> (BatchLoss, SimpleTreeGrads) {
        let n = self.n_nodes();
        let beta = if self.config.train_beta {
            self.log_beta.exp()
        } else {
            self.config.beta
        };
        let w = ArrayView2::from_shape((self.input_len(), n), &self.weights)
            .unwrap_or_else(|_| unreachable!("weights are [input_len, n_nodes]"));
        // Forward: z = beta (x W + b).
        let mut z = batch.states.dot(&w); // [M, n]
        for mut row in z.rows_mut() {
            for (zi, &b) in row.iter_mut().zip(&self.bias) {
                *zi = beta * (*zi + b);
            }
        }
        let RoutingGrads {
            loss,
            mut adj_z,
            leaf_logits,
        } = routing_backward(&z, &self.leaf_logits, &self.rewards(), batch, lambda);
        // z = beta (x W + b): dW = x^T (beta adj_z), db = sum_s beta adj_z, dlogbeta = sum adj_z z.
        let log_beta = if self.config.train_beta {
            (&adj_z * &z).sum()
        } else {
            0.0
        };
        adj_z.mapv_inplace(|v| v * beta);
        let grad_w = batch.states.t().dot(&adj_z); // [F, n]
        let grad_b = adj_z.sum_axis(Axis(0));
        (
            loss,
            SimpleTreeGrads {
                weights: grad_w.into_raw_vec_and_offset().0,
                bias: grad_b.to_vec(),
                leaf_logits,
                log_beta,
            },
        )
    }

    /// The tree in ddt-core's format, validated, with `metadata`.
    pub fn export(
        &self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<RewardTree, ddt_core::FormatError> {
        let n = self.n_nodes();
        let rewards = self.rewards();
        let logits: Vec<Vec<f32>> = self
            .leaf_logits
            .chunks(rewards.len())
            .map(<[f32]>::to_vec)
            .collect();
        let leaves = self.config.leaves.spec(logits);
        let input: InputSpec = self.config.input.clone();
        RewardTree::from_file(TreeFile {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            input,
            depth: self.config.depth,
            beta: if self.config.train_beta {
                self.log_beta.exp()
            } else {
                self.config.beta
            },
            nodes: (0..n)
                .map(|i| NodeSpec::Simple {
                    weights: self.weights.iter().skip(i).step_by(n).copied().collect(),
                    bias: self.bias[i],
                })
                .collect(),
            leaves,
            metadata,
        })
    }
}
