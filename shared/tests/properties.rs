//! Invariants of inference and explanations over random valid trees and inputs.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/support.rs"]
mod support;

use ddt_core::format::{InputSpec, NodeSpec, TreeFile};
use ddt_core::{LeafKind, RewardTree};
use ndarray::Array2;
use proptest::prelude::*;

/// Routing probabilities by the textbook loops, in f64: normalise, convolve every output from
/// its definition (zero padding), LeakyReLU, dot, sigmoid.
fn naive_routing(file: &TreeFile, x: &[f32]) -> Vec<f64> {
    let InputSpec::Image {
        channels,
        height,
        width,
        normalization,
        ..
    } = &file.input
    else {
        unreachable!("image trees only")
    };
    let (c_in, h, w) = (*channels, *height, *width);
    let x: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(j, &v)| match normalization {
            Some(n) => {
                (f64::from(v) - f64::from(n.mean[j / (h * w)])) / f64::from(n.std[j / (h * w)])
            }
            None => f64::from(v),
        })
        .collect();
    let beta = f64::from(file.beta);
    file.nodes
        .iter()
        .map(|node| {
            let z = match node {
                NodeSpec::Simple { weights, bias } => {
                    weights
                        .iter()
                        .zip(&x)
                        .map(|(&a, b)| f64::from(a) * b)
                        .sum::<f64>()
                        + f64::from(*bias)
                }
                NodeSpec::Sophisticated {
                    conv,
                    leaky_relu_slope,
                    weights,
                    bias,
                } => {
                    let (k, s, p) = (conv.kernel as i64, conv.stride as i64, conv.padding as i64);
                    let oh = (h as i64 + 2 * p - k) / s + 1;
                    let ow = (w as i64 + 2 * p - k) / s + 1;
                    let mut acc = f64::from(*bias);
                    for o in 0..conv.out_channels as i64 {
                        for oy in 0..oh {
                            for ox in 0..ow {
                                let mut v = f64::from(conv.bias[o as usize]);
                                for c in 0..c_in as i64 {
                                    for ky in 0..k {
                                        for kx in 0..k {
                                            let (iy, ix) = (oy * s + ky - p, ox * s + kx - p);
                                            if iy < 0 || ix < 0 || iy >= h as i64 || ix >= w as i64
                                            {
                                                continue;
                                            }
                                            let wi = (((o * c_in as i64 + c) * k + ky) * k + kx)
                                                as usize;
                                            let xi = ((c * h as i64 + iy) * w as i64 + ix) as usize;
                                            v += f64::from(conv.weights[wi]) * x[xi];
                                        }
                                    }
                                }
                                if v < 0.0 {
                                    v *= f64::from(*leaky_relu_slope);
                                }
                                acc += v * f64::from(weights[((o * oh + oy) * ow + ox) as usize]);
                            }
                        }
                    }
                    acc
                }
            };
            1.0 / (1.0 + (-beta * z).exp())
        })
        .collect()
}

fn rows(states: &[Vec<f32>]) -> Array2<f32> {
    let d = states[0].len();
    Array2::from_shape_fn((states.len(), d), |(i, j)| states[i][j])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn path_probabilities_are_a_distribution((file, states) in support::feature_tree(6)) {
        let tree = RewardTree::from_file(file).unwrap();
        let mut b = tree.buffers();
        let (lo, hi) = tree.reward_bounds();
        for s in &states {
            let out = tree.forward_state(s, &mut b).unwrap();
            let sum: f64 = b.path().iter().map(|&p| f64::from(p)).sum();
            prop_assert!((sum - 1.0).abs() <= 1e-6, "sum {sum}");
            prop_assert!(b.path().iter().all(|p| (0.0..=1.0).contains(p)));
            prop_assert!(b.routing().iter().all(|p| (0.0..=1.0).contains(p)));
            // The soft reward lies between the smallest and the largest leaf reward.
            let leaf_lo = tree.leaf_rewards().iter().copied().fold(f32::INFINITY, f32::min);
            let leaf_hi = tree.leaf_rewards().iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let eps = 1e-5 * (1.0 + leaf_lo.abs().max(leaf_hi.abs()));
            prop_assert!(out.soft_reward >= leaf_lo - eps && out.soft_reward <= leaf_hi + eps);
            prop_assert!(leaf_lo >= lo - eps && leaf_hi <= hi + eps);
            // The argmax reward is the reward of the leaf with the largest path probability.
            let max = b.path().iter().copied().fold(0.0f32, f32::max);
            prop_assert_eq!(b.path()[out.argmax_leaf], max);
            prop_assert_eq!(out.argmax_reward, tree.leaf_argmax_rewards()[out.argmax_leaf]);
        }
    }

    #[test]
    fn single_state_and_batch_agree_exactly((file, states) in support::feature_tree(5)) {
        let tree = RewardTree::from_file(file).unwrap();
        let batch = tree.forward_batch(rows(&states).view()).unwrap();
        let mut b = tree.buffers();
        for (i, s) in states.iter().enumerate() {
            let out = tree.forward_state(s, &mut b).unwrap();
            prop_assert_eq!(out.soft_reward.to_bits(), batch.soft_reward[i].to_bits());
            prop_assert_eq!(out.argmax_leaf, batch.argmax_leaf[i]);
            prop_assert_eq!(out.argmax_reward.to_bits(), batch.argmax_reward[i].to_bits());
            prop_assert_eq!(b.routing().to_vec(), batch.routing.row(i).to_vec());
            prop_assert_eq!(b.path().to_vec(), batch.path.row(i).to_vec());
        }
    }

    #[test]
    fn image_routing_matches_the_textbook_convolution((file, states) in support::image_tree()) {
        let tree = RewardTree::from_file(file.clone()).unwrap();
        let mut b = tree.buffers();
        for s in &states {
            tree.forward_state(s, &mut b).unwrap();
            for (i, (&got, want)) in b.routing().iter().zip(naive_routing(&file, s)).enumerate() {
                prop_assert!((f64::from(got) - want).abs() <= 1e-5, "node {i}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn json_round_trip_gives_identical_outputs((file, states) in support::image_tree()) {
        let tree = RewardTree::from_file(file).unwrap();
        let again = RewardTree::from_json(&tree.to_json()).unwrap();
        let (a, b) = (tree.forward_batch(rows(&states).view()).unwrap(), again.forward_batch(rows(&states).view()).unwrap());
        prop_assert_eq!(a, b);
    }

    #[test]
    fn soft_reward_converges_to_the_argmax_leaf_as_beta_grows((mut file, states) in support::feature_tree(4)) {
        // Keep states away from every decision boundary, so each sigmoid saturates.
        let tree = RewardTree::from_file(file.clone()).unwrap();
        let mut buffers = tree.buffers();
        for s in &states {
            tree.forward_state(s, &mut buffers).unwrap();
            let margins_ok = buffers.routing().iter().all(|&p| {
                let z = (p / (1.0 - p)).ln() / tree.beta();
                z.is_finite() && z.abs() > 0.05
            });
            prop_assume!(margins_ok);
        }
        file.beta = 1e4;
        let sharp = RewardTree::from_file(file).unwrap();
        let mut b = sharp.buffers();
        for s in &states {
            let out = sharp.forward_state(s, &mut b).unwrap();
            let leaf_value = sharp.leaf_rewards()[out.argmax_leaf];
            prop_assert!((out.soft_reward - leaf_value).abs() <= 1e-4 * (1.0 + leaf_value.abs()));
            if sharp.leaf_kind() == LeafKind::Interpolation {
                prop_assert!((out.soft_reward - out.argmax_reward).abs() <= 1e-4 * (1.0 + leaf_value.abs()));
            }
        }
    }

    #[test]
    fn heatmaps_equal_evaluating_every_one_pixel_image((file, _states) in support::image_tree()) {
        let tree = RewardTree::from_file(file).unwrap();
        let n = tree.input_len();
        // The batch the definition describes: the black image, then each one-pixel image.
        let mut images = Array2::<f32>::zeros((n + 1, n));
        for j in 0..n {
            images[[j + 1, j]] = 1.0;
        }
        let out = tree.forward_batch(images.view()).unwrap();
        for h in tree.pixel_heatmaps().unwrap() {
            let blank = out.routing[[0, h.node]];
            prop_assert!((h.blank_probability - blank).abs() <= 1e-6);
            for (j, v) in h.values.iter().enumerate() {
                let want = out.routing[[j + 1, h.node]] - blank;
                prop_assert!((v - want).abs() <= 2e-6, "node {} pixel {j}: {v} vs {want}", h.node);
            }
        }
    }
}

#[test]
fn depth_12_tree_does_not_underflow() {
    // 4095 nodes that all route left with p = sigmoid(-30) ~ 9.4e-14: the rightmost leaf has
    // path probability ~1 and the leftmost (9.4e-14)^12, far below f32's smallest normal
    // number; log-space products keep the distribution summing to 1.
    let depth = 12;
    let nodes: Vec<_> = (0..(1 << depth) - 1)
        .map(|_| ddt_core::format::NodeSpec::Simple {
            weights: vec![-30.0],
            bias: 0.0,
        })
        .collect();
    let file = ddt_core::format::TreeFile {
        format: "ddt-reward-tree".into(),
        version: 1,
        input: ddt_core::format::InputSpec::Features {
            names: vec!["x".into()],
            display_ranges: None,
        },
        depth,
        beta: 1.0,
        nodes,
        leaves: ddt_core::format::LeafSpec::Interpolation {
            r_min: 0.0,
            r_max: 1.0,
            logits: (0..1 << depth)
                .map(|l| vec![0.0, if l == (1 << depth) - 1 { 10.0 } else { -10.0 }])
                .collect(),
        },
        metadata: Default::default(),
    };
    let tree = RewardTree::from_file(file).unwrap();
    let mut b = tree.buffers();
    let out = tree.forward_state(&[1.0], &mut b).unwrap();
    let sum: f64 = b.path().iter().map(|&p| f64::from(p)).sum();
    assert!((sum - 1.0).abs() < 1e-6, "{sum}");
    assert_eq!(out.argmax_leaf, (1 << depth) - 1);
    // softmax(0, 10) . (0, 1) = 1 / (1 + e^-10) = 0.9999546
    assert!(
        (out.soft_reward - 0.9999546).abs() < 1e-5,
        "{}",
        out.soft_reward
    );
    assert!(b.log_reach()[tree.n_nodes()] < -300.0); // leftmost leaf: 12 * ln sigmoid(-30) = -360
}

/// A depth-4 simple tree on 784 inputs (the MNIST shape) with normalisation: every input
/// crosses several of the matrix product's blocks, and the batch crosses its row chunks.
fn mnist_tree() -> RewardTree {
    use ddt_core::format::{LeafSpec, Normalization};
    let nodes = (0..15)
        .map(|i| NodeSpec::Simple {
            weights: (0..784)
                .map(|j| ((i * 131 + j * 17) % 200) as f32 / 1000.0 - 0.1)
                .collect(),
            bias: 0.05 * i as f32 - 0.3,
        })
        .collect();
    RewardTree::from_file(TreeFile {
        format: "ddt-reward-tree".into(),
        version: 1,
        input: InputSpec::Image {
            channels: 1,
            height: 28,
            width: 28,
            value_range: [0.0, 1.0],
            normalization: Some(Normalization {
                mean: vec![0.13],
                std: vec![0.31],
            }),
        },
        depth: 4,
        beta: 0.7,
        nodes,
        leaves: LeafSpec::Interpolation {
            r_min: -1.0,
            r_max: 2.0,
            logits: (0..16).map(|l| vec![0.2 * l as f32, -0.1]).collect(),
        },
        metadata: Default::default(),
    })
    .unwrap()
}

#[test]
fn wide_inputs_give_the_same_bits_one_state_at_a_time_and_in_a_batch() {
    let tree = mnist_tree();
    let x = Array2::from_shape_fn((300, 784), |(i, j)| {
        ((i * 7919 + j * 31) % 256) as f32 / 255.0
    });
    let batch = tree.forward_batch(x.view()).unwrap();
    let mut b = tree.buffers();
    for (i, row) in x.rows().into_iter().enumerate() {
        let out = tree.forward_state(row.as_slice().unwrap(), &mut b).unwrap();
        assert_eq!(
            out.soft_reward.to_bits(),
            batch.soft_reward[i].to_bits(),
            "state {i}"
        );
        assert_eq!(
            b.routing(),
            batch.routing.row(i).as_slice().unwrap(),
            "state {i}"
        );
        assert_eq!(out.argmax_leaf, batch.argmax_leaf[i]);
    }
    // And the numbers are the definition's: sigmoid(beta (w . x' + b)) in f64, within 1e-5.
    let spec = tree.spec();
    for i in [0usize, 137, 299] {
        for (k, node) in spec.nodes.iter().enumerate() {
            let NodeSpec::Simple { weights, bias } = node else {
                unreachable!()
            };
            let dot: f64 = weights
                .iter()
                .zip(x.row(i))
                .map(|(&w, &v)| f64::from(w) * (f64::from(v) - 0.13) / 0.31)
                .sum();
            let p = 1.0 / (1.0 + (-0.7 * (dot + f64::from(*bias))).exp());
            let got = f64::from(batch.routing[[i, k]]);
            assert!((got - p).abs() < 1e-5, "state {i} node {k}: {got} vs {p}");
        }
    }
}
