//! The simple-node reward DDT with a hand-derived gradient: the training fast path.
//!
//! burn's autodiff spends most of a small tree's step on per-op bookkeeping (`ddt-train bench`
//! prints the ratio), so trees with simple nodes train here instead: the forward is two small
//! GEMMs plus O(nodes) work per state, the backward the mirror image. The maths is exactly
//! [`crate::model::RewardDdt`]'s; a test checks loss and every gradient against burn's autodiff
//! on the same parameters, with and without the routing penalty and a trained beta.
//!
//! Backward in brief (heap order: node i has children 2i+1, 2i+2; children >= n are leaves):
//! with g_s = dL/dr_s from the Bradley-Terry loss and P_sl = exp(log path), the adjoint of a
//! leaf's log path is g_s P_sl v_l; going up, a node's log-reach adjoint is the sum of its
//! children's and dL/dz_i = adj_left (1 - p_i) - adj_right p_i (d log sigma(z)/dz = 1 - sigma).
//! The penalty adds d/d log P_i = dC/dalpha_i P_i (p_i - alpha_i) / den_i and
//! d/dz_i = dC/dalpha_i P_i p_i (1 - p_i) / den_i.

use std::ops::Range;

use ddt_core::format::{InputSpec, NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION};
use ddt_core::RewardTree;
use ndarray::{Array2, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::model::ddt::{LeafConfig, NodeConfig, RewardDdtConfig};

/// Parameters of a simple-node tree, flat (the layout of [`crate::model::RewardDdt`]'s tensors).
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

/// What one batch gives: the loss and its parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchLoss {
    /// Mean Bradley-Terry loss.
    pub preference: f64,
    /// Routing penalty (0 when lambda is 0).
    pub penalty: f64,
}

impl BatchLoss {
    /// The optimised total.
    pub fn total(&self) -> f64 {
        self.preference + self.penalty
    }
}

/// A batch of pairs: states [M, F], the rows of each pair's snippets, the labels.
pub struct PairBatch<'a> {
    /// [M, input_len].
    pub states: ArrayView2<'a, f32>,
    /// Per pair: (rows of a, rows of b).
    pub ranges: &'a [(Range<usize>, Range<usize>)],
    /// Per pair: P(b preferred).
    pub labels: &'a [f32],
}

fn log_sigmoid(z: f32) -> f32 {
    z.min(0.0) - (-z.abs()).exp().ln_1p()
}

fn sigmoid(z: f32) -> f32 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

impl SimpleTree {
    /// The parameters of `tree` (which must have simple nodes); `train_beta` as in the config.
    pub fn from_tree(tree: &RewardTree, train_beta: bool) -> Result<Self, DataError> {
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
                return Err(DataError::parameter(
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
        match &self.config.leaves {
            LeafConfig::Classes { rewards } => rewards.clone(),
            LeafConfig::Interpolation { r_min, r_max } => vec![*r_min, *r_max],
        }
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
    pub fn apply(&mut self, adam: &mut crate::optim::Adam, grads: &SimpleTreeGrads) {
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

    /// Per-leaf softmax (q) and leaf values v = q . R.
    fn leaf_values(&self, rewards: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let c = rewards.len();
        let mut q = vec![0.0; self.leaf_logits.len()];
        let mut v = Vec::with_capacity(self.n_nodes() + 1);
        for (logits, q) in self.leaf_logits.chunks(c).zip(q.chunks_mut(c)) {
            let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mut sum = 0.0;
            for (qk, &l) in q.iter_mut().zip(logits) {
                *qk = (l - max).exp();
                sum += *qk;
            }
            q.iter_mut().for_each(|qk| *qk /= sum);
            v.push(q.iter().zip(rewards).map(|(a, b)| a * b).sum());
        }
        (q, v)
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
        let n_leaves = n + 1;
        let m = batch.states.nrows();
        let rewards = self.rewards();
        let c = rewards.len();
        let beta = if self.config.train_beta {
            self.log_beta.exp()
        } else {
            self.config.beta
        };
        let w = ArrayView2::from_shape((self.input_len(), n), &self.weights)
            .unwrap_or_else(|_| unreachable!("weights are [input_len, n_nodes]"));
        // Forward: z = beta (x W + b), then log reach of nodes and leaves level by level.
        let mut z = batch.states.dot(&w); // [M, n]
        for mut row in z.rows_mut() {
            for (zi, &b) in row.iter_mut().zip(&self.bias) {
                *zi = beta * (*zi + b);
            }
        }
        let (q, values) = self.leaf_values(&rewards);
        let mut p = Array2::<f32>::zeros((m, n));
        let mut log_reach = Array2::<f32>::zeros((m, n)); // nodes
        let mut path = Array2::<f32>::zeros((m, n_leaves)); // leaves, probabilities
        let mut reward = vec![0.0f32; m];
        for (s, r) in reward.iter_mut().enumerate() {
            let (zs, mut ps, mut lr, mut pl) = (
                z.row(s),
                p.row_mut(s),
                log_reach.row_mut(s),
                path.row_mut(s),
            );
            for i in 0..n {
                ps[i] = sigmoid(zs[i]);
                let (left, right) = (lr[i] + log_sigmoid(zs[i]), lr[i] + log_sigmoid(-zs[i]));
                for (child, value) in [(2 * i + 1, left), (2 * i + 2, right)] {
                    if child < n {
                        lr[child] = value;
                    } else {
                        pl[child - n] = value.exp();
                    }
                }
            }
            *r = pl.iter().zip(&values).map(|(a, b)| a * b).sum();
        }
        // Bradley-Terry on summed snippet rewards: dL/dR_b = (sigma(R_b - R_a) - y) / B.
        let b = batch.labels.len().max(1) as f64;
        let mut preference = 0.0f64;
        let mut g = vec![0.0f32; m];
        for ((ra, rb), &y) in batch.ranges.iter().zip(batch.labels) {
            let sum =
                |r: &Range<usize>| reward[r.clone()].iter().map(|&v| f64::from(v)).sum::<f64>();
            let d = sum(rb) - sum(ra);
            let softplus = |x: f64| x.max(0.0) + (-x.abs()).exp().ln_1p();
            let y = f64::from(y);
            preference += y * softplus(-d) + (1.0 - y) * softplus(d);
            let sig = if d >= 0.0 {
                1.0 / (1.0 + (-d).exp())
            } else {
                d.exp() / (1.0 + d.exp())
            };
            let gd = ((sig - y) / b) as f32;
            g[rb.clone()].iter_mut().for_each(|v| *v += gd);
            g[ra.clone()].iter_mut().for_each(|v| *v -= gd);
        }
        preference /= b;
        // Leaf values: dL/dv_l = sum_s g_s P_sl; dv_l/dphi_lk = q_lk (R_k - v_l).
        let mut grad_values = vec![0.0f32; n_leaves];
        for (gs, row) in g.iter().zip(path.rows()) {
            for (gv, &pl) in grad_values.iter_mut().zip(row) {
                *gv += gs * pl;
            }
        }
        let mut grad_logits = vec![0.0f32; n_leaves * c];
        for l in 0..n_leaves {
            for k in 0..c {
                grad_logits[l * c + k] = grad_values[l] * q[l * c + k] * (rewards[k] - values[l]);
            }
        }
        // Adjoints of log path (leaves) and log reach (nodes), and of z.
        let mut adj_leaf = Array2::<f32>::zeros((m, n_leaves));
        for ((gs, row), mut adj) in g.iter().zip(path.rows()).zip(adj_leaf.rows_mut()) {
            for ((a, &pl), &v) in adj.iter_mut().zip(row).zip(&values) {
                *a = gs * pl * v;
            }
        }
        let mut adj_reach = Array2::<f32>::zeros((m, n));
        let mut adj_z = Array2::<f32>::zeros((m, n));
        let mut penalty = 0.0f64;
        if lambda > 0.0 {
            let reach = log_reach.mapv(f32::exp);
            let den = reach.sum_axis(Axis(0));
            let num = (&reach * &p).sum_axis(Axis(0));
            for i in 0..n {
                let alpha_raw = num[i] / den[i];
                let alpha = alpha_raw.clamp(1e-8, 1.0 - 1e-8);
                let weight = lambda * 0.5f32.powi(RewardTree::node_depth(i) as i32);
                penalty -= f64::from(weight * 0.5 * (alpha.ln() + (1.0 - alpha).ln()));
                // The clamp passes no gradient outside its range (as burn's).
                if !(1e-8..=1.0 - 1e-8).contains(&alpha_raw) {
                    continue;
                }
                let d_alpha = -weight * 0.5 * (1.0 / alpha - 1.0 / (1.0 - alpha));
                let k = d_alpha / den[i];
                for s in 0..m {
                    let (r, ps) = (reach[[s, i]], p[[s, i]]);
                    adj_reach[[s, i]] += k * (ps - alpha) * r;
                    adj_z[[s, i]] += k * r * ps * (1.0 - ps);
                }
            }
        }
        for s in 0..m {
            for i in (0..n).rev() {
                let adj = |child: usize| {
                    if child < n {
                        adj_reach[[s, child]]
                    } else {
                        adj_leaf[[s, child - n]]
                    }
                };
                let (al, ar) = (adj(2 * i + 1), adj(2 * i + 2));
                let ps = p[[s, i]];
                adj_z[[s, i]] += al * (1.0 - ps) - ar * ps;
                adj_reach[[s, i]] += al + ar;
            }
        }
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
            BatchLoss {
                preference,
                penalty,
            },
            SimpleTreeGrads {
                weights: grad_w.into_raw_vec_and_offset().0,
                bias: grad_b.to_vec(),
                leaf_logits: grad_logits,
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
