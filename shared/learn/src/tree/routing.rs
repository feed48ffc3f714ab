//! The part of a reward DDT's hand-derived gradient that does not depend on the node kind:
//! from node logits z to the Bradley-Terry loss (or the regression and classification losses),
//! the routing penalty, the leaf-logit gradient and dL/dz. [`crate::tree::SimpleTree`] and [`crate::tree::SophisticatedTree`] add their nodes'
//! forward and backward around it.
//!
//! Backward in brief (heap order: node i has children 2i+1, 2i+2; children >= n are leaves):
//! with g_s = dL/dr_s from the Bradley-Terry loss and P_sl = exp(log path), the adjoint of a
//! leaf's log path is g_s P_sl v_l; going up, a node's log-reach adjoint is the sum of its
//! children's and dL/dz_i = adj_left (1 - p_i) - adj_right p_i (d log sigma(z)/dz = 1 - sigma).
//! The penalty adds d/d log P_i = dC/dalpha_i P_i (p_i - alpha_i) / den_i and
//! d/dz_i = dC/dalpha_i P_i p_i (1 - p_i) / den_i.

use ddt_core::RewardTree;
use ndarray::{Array2, Axis};

use crate::loss::{BatchLoss, PairBatch};

/// The routing part's results.
pub(crate) struct RoutingGrads {
    pub loss: BatchLoss,
    /// dL/dz, [M, n_nodes].
    pub adj_z: Array2<f32>,
    /// dL/d leaf logits, [n_leaves, c] row-major.
    pub leaf_logits: Vec<f32>,
}

pub(crate) fn log_sigmoid(z: f32) -> f32 {
    z.min(0.0) - (-z.abs()).exp().ln_1p()
}

pub(crate) fn sigmoid(z: f32) -> f32 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// Per-leaf softmax (q) and leaf values v = q . R.
fn leaf_values(leaf_logits: &[f32], rewards: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let c = rewards.len();
    let mut q = vec![0.0; leaf_logits.len()];
    let mut v = Vec::with_capacity(leaf_logits.len() / c.max(1));
    for (logits, q) in leaf_logits.chunks(c).zip(q.chunks_mut(c)) {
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

/// Loss of a batch given its node logits, and the gradients with respect to the logits and the
/// leaf logits.
///
/// # Shapes
/// - `z`: [M, n_nodes] (beta included); `leaf_logits`: [n_nodes + 1, c]; `rewards`: [c];
///   `ranges`, `labels`: [B]
pub(crate) fn routing_backward(
    z: &Array2<f32>,
    leaf_logits: &[f32],
    rewards: &[f32],
    batch: &PairBatch<'_>,
    lambda: f32,
) -> RoutingGrads {
    let (m, n) = z.dim();
    let n_leaves = n + 1;
    let (q, values) = leaf_values(leaf_logits, rewards);
    let mut p = Array2::<f32>::zeros((m, n));
    let mut log_reach = Array2::<f32>::zeros((m, n)); // nodes
    let mut path = Array2::<f32>::zeros((m, n_leaves)); // leaves, probabilities
    for s in 0..m {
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
    }
    let (preference, adj_leaf, grad_logits) = match batch.classes {
        Some(classes) => classification_leaves(&path, &q, classes),
        None => reward_leaves(&path, &q, &values, rewards, batch),
    };
    // Adjoints of log reach (nodes) and of z.
    let mut adj_reach = Array2::<f32>::zeros((m, n));
    let mut adj_z = Array2::<f32>::zeros((m, n));
    let penalty = if lambda > 0.0 {
        penalty_backward(&p, &log_reach, lambda, &mut adj_reach, &mut adj_z)
    } else {
        0.0
    };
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
    RoutingGrads {
        loss: BatchLoss {
            preference,
            penalty,
        },
        adj_z,
        leaf_logits: grad_logits,
    }
}

/// The reward losses (Bradley-Terry, or regression to targets) from the leaves: the loss, the
/// adjoint of each state's log path to each leaf, and dL/d leaf logits. With g_s = dL/dr_s:
/// the log-path adjoint is g_s P_sl v_l, dL/dv_l = sum_s g_s P_sl, dv_l/dphi_lk = q_lk (R_k - v_l).
///
/// # Shapes
/// - `path`: [M, L]; `q`: [L, c]; `values`: [L]; `rewards`: [c] -> (loss, [M, L], [L * c])
fn reward_leaves(
    path: &Array2<f32>,
    q: &[f32],
    values: &[f32],
    rewards: &[f32],
    batch: &PairBatch<'_>,
) -> (f64, Array2<f32>, Vec<f32>) {
    let (n_leaves, c) = (values.len(), rewards.len());
    let reward: Vec<f32> = path
        .rows()
        .into_iter()
        .map(|pl| pl.iter().zip(values).map(|(a, b)| a * b).sum())
        .collect();
    let (loss, g) = batch.loss_backward(&reward);
    let mut grad_values = vec![0.0f32; n_leaves];
    let mut adj_leaf = Array2::<f32>::zeros(path.dim());
    for ((gs, row), mut adj) in g.iter().zip(path.rows()).zip(adj_leaf.rows_mut()) {
        for (((gv, a), &pl), &v) in grad_values
            .iter_mut()
            .zip(adj.iter_mut())
            .zip(row)
            .zip(values)
        {
            *gv += gs * pl;
            *a = gs * pl * v;
        }
    }
    let mut grad_logits = vec![0.0f32; n_leaves * c];
    for l in 0..n_leaves {
        for k in 0..c {
            grad_logits[l * c + k] = grad_values[l] * q[l * c + k] * (rewards[k] - values[l]);
        }
    }
    (loss, adj_leaf, grad_logits)
}

/// The classification loss from the leaves ([`crate::loss::classification_backward`]): the
/// log-path adjoint is P_sl dL/dP_sl, and through each leaf's softmax
/// dL/dphi_lj = q_lj (dL/dq_lj - sum_k q_lk dL/dq_lk).
///
/// # Shapes
/// - `path`: [M, L]; `q`: [L, c]; `classes`: [M] -> (loss, [M, L], [L * c])
fn classification_leaves(
    path: &Array2<f32>,
    q: &[f32],
    classes: &[u16],
) -> (f64, Array2<f32>, Vec<f32>) {
    let (loss, d_path, d_q) = crate::loss::classification_backward(path.view(), q, classes);
    let adj_leaf = &d_path * path;
    let c = q.len() / path.ncols().max(1);
    let mut grad_logits = vec![0.0f32; q.len()];
    for ((g, ql), dq) in grad_logits
        .chunks_mut(c)
        .zip(q.chunks(c))
        .zip(d_q.chunks(c))
    {
        let mean: f32 = ql.iter().zip(dq).map(|(a, b)| a * b).sum();
        for ((gj, &qj), &dj) in g.iter_mut().zip(ql).zip(dq) {
            *gj = qj * (dj - mean);
        }
    }
    (loss, adj_leaf, grad_logits)
}

/// The routing penalty of a batch, adding its gradient to the adjoints of log reach and of z.
///
/// # Shapes
/// - `p`, `log_reach`, `adj_reach`, `adj_z`: [M, n_nodes]
fn penalty_backward(
    p: &Array2<f32>,
    log_reach: &Array2<f32>,
    lambda: f32,
    adj_reach: &mut Array2<f32>,
    adj_z: &mut Array2<f32>,
) -> f64 {
    let (m, n) = p.dim();
    let mut penalty = 0.0f64;
    let reach = log_reach.mapv(f32::exp);
    let den = reach.sum_axis(Axis(0));
    let num = (&reach * p).sum_axis(Axis(0));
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
    penalty
}
