//! Sophisticated-node trees whose nodes share one geometry (the paper's Atari trees) convolve
//! all nodes' kernels directly on one phase-split copy of the input (`direct_conv`): the same
//! numbers as the per-node path within float rounding, and one state and a batch bit for bit.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_core::RewardTree;
use ndarray::Array2;

const BREAKOUT: &str = include_str!("../../www/trees/atari-breakout.json");

/// Deterministic pseudo-random stacks in [0, 1] (an LCG: no rand dependency).
fn stacks(n: usize, len: usize) -> Array2<f32> {
    let mut state = 12345u64;
    Array2::from_shape_fn((n, len), |_| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 40) as f32 / (1u64 << 24) as f32).min(1.0)
    })
}

#[test]
fn the_shared_convolution_equals_the_per_node_path() {
    let tree = RewardTree::from_json(BREAKOUT).unwrap();
    let x = stacks(5, tree.input_len());
    let (mut shared, mut per_node) = (tree.buffers(), tree.buffers());
    for row in x.outer_iter() {
        let row = row.as_slice().unwrap();
        let a = tree.forward_state(row, &mut shared).unwrap();
        let b = tree.forward_state_per_node(row, &mut per_node).unwrap();
        assert!(
            (a.soft_reward - b.soft_reward).abs() < 1e-5,
            "{a:?} vs {b:?}"
        );
        assert_eq!(a.argmax_leaf, b.argmax_leaf);
        for (p, q) in shared.routing().iter().zip(per_node.routing()) {
            assert!(
                (p - q).abs() < 1e-5,
                "{:?} vs {:?}",
                shared.routing(),
                per_node.routing()
            );
        }
    }
}

#[test]
fn one_state_and_a_batch_give_the_same_bits() {
    let tree = RewardTree::from_json(BREAKOUT).unwrap();
    let x = stacks(3, tree.input_len());
    let batch = tree.forward_batch(x.view()).unwrap();
    let mut buffers = tree.buffers();
    for (r, row) in x.outer_iter().enumerate() {
        let one = tree
            .forward_state(row.as_slice().unwrap(), &mut buffers)
            .unwrap();
        assert_eq!(one.soft_reward.to_bits(), batch.soft_reward[r].to_bits());
        for (p, q) in buffers.routing().iter().zip(batch.routing.row(r)) {
            assert_eq!(p.to_bits(), q.to_bits());
        }
    }
}

#[test]
fn one_node_traces_use_the_shared_convolution_bit_for_bit() {
    // `synthetic_trace` evaluates one node's kernels on the phase-split state; the batch
    // traces come from `forward_batch`'s shared convolution of all nodes: the same bits.
    let tree = RewardTree::from_json(BREAKOUT).unwrap();
    let x = stacks(6, tree.input_len());
    let all = tree.synthetic_traces(x.view()).unwrap();
    for (node, batch) in all.iter().enumerate() {
        let one = tree.synthetic_trace(node, x.view()).unwrap();
        assert_eq!(one.entries.len(), batch.entries.len(), "node {node}");
        for (a, b) in one.entries.iter().zip(&batch.entries) {
            assert_eq!(a.state, b.state, "node {node}");
            assert_eq!(a.p_left.to_bits(), b.p_left.to_bits(), "node {node}");
        }
    }
    assert!(all[0].entries.len() == 6 && all[1].entries.len() + all[2].entries.len() == 6);
}
