//! Random valid trees for property tests.
#![allow(dead_code, missing_docs)]

use ddt_core::format::{Conv2dSpec, InputSpec, LeafSpec, NodeSpec, TreeFile};
use proptest::prelude::*;

fn vec_f32(n: usize, scale: f32) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(-scale..scale, n)
}

fn leaves(n_leaves: usize) -> impl Strategy<Value = LeafSpec> {
    prop_oneof![
        (1usize..5).prop_flat_map(move |c| {
            (
                vec_f32(c, 5.0),
                prop::collection::vec(vec_f32(c, 4.0), n_leaves),
            )
                .prop_map(|(rewards, logits)| LeafSpec::Classes { rewards, logits })
        }),
        (
            -5.0f32..5.0,
            0.1f32..5.0,
            prop::collection::vec(vec_f32(2, 4.0), n_leaves)
        )
            .prop_map(|(r_min, span, logits)| LeafSpec::Interpolation {
                r_min,
                r_max: r_min + span,
                logits
            }),
    ]
}

/// A tree over a feature vector with simple nodes, and a few states for it.
pub fn feature_tree(max_depth: usize) -> impl Strategy<Value = (TreeFile, Vec<Vec<f32>>)> {
    (1usize..=max_depth, 1usize..6, 0.2f32..4.0).prop_flat_map(|(depth, dim, beta)| {
        let n_nodes = (1 << depth) - 1;
        let nodes = prop::collection::vec(
            (vec_f32(dim, 3.0), -2.0f32..2.0)
                .prop_map(|(weights, bias)| NodeSpec::Simple { weights, bias }),
            n_nodes,
        );
        let states = prop::collection::vec(vec_f32(dim, 3.0), 1..6);
        (nodes, leaves(1 << depth), states).prop_map(move |(nodes, leaves, states)| {
            let tree = TreeFile {
                format: "ddt-reward-tree".into(),
                version: 1,
                input: InputSpec::Features {
                    names: (0..dim).map(|j| format!("f{j}")).collect(),
                    display_ranges: None,
                },
                depth,
                beta,
                nodes,
                leaves,
                metadata: Default::default(),
            };
            (tree, states)
        })
    })
}

/// A small image tree whose nodes are sophisticated or simple, with states in [0, 1].
pub fn image_tree() -> impl Strategy<Value = (TreeFile, Vec<Vec<f32>>)> {
    (
        1usize..=2,
        1usize..=2,
        3usize..=6,
        3usize..=6,
        1usize..=3,
        1usize..=2,
        0usize..=1,
        1usize..=2,
        any::<bool>(),
    )
        .prop_flat_map(|(depth, c, h, w, k, s, p, o, normalise)| {
            let n_nodes = (1 << depth) - 1;
            let oh = (h + 2 * p - k) / s + 1;
            let ow = (w + 2 * p - k) / s + 1;
            let node = prop_oneof![
                (
                    vec_f32(o * c * k * k, 1.5),
                    vec_f32(o, 0.5),
                    vec_f32(o * oh * ow, 1.5),
                    -1.0f32..1.0,
                    0.0f32..0.3
                )
                    .prop_map(move |(kw, kb, lw, bias, slope)| {
                        NodeSpec::Sophisticated {
                            conv: Conv2dSpec {
                                out_channels: o,
                                kernel: k,
                                stride: s,
                                padding: p,
                                weights: kw,
                                bias: kb,
                            },
                            leaky_relu_slope: slope,
                            weights: lw,
                            bias,
                        }
                    }),
                (vec_f32(c * h * w, 1.5), -1.0f32..1.0)
                    .prop_map(|(weights, bias)| NodeSpec::Simple { weights, bias }),
            ];
            let nodes = prop::collection::vec(node, n_nodes);
            let states = prop::collection::vec(prop::collection::vec(0.0f32..1.0, c * h * w), 1..4);
            (
                nodes,
                leaves(1 << depth),
                states,
                Just((depth, c, h, w, normalise)),
            )
        })
        .prop_map(|(nodes, leaves, states, (depth, c, h, w, normalise))| {
            let normalization = normalise.then(|| ddt_core::format::Normalization {
                mean: (0..c).map(|i| 0.1 * i as f32 + 0.3).collect(),
                std: (0..c).map(|i| 0.2 + 0.1 * i as f32).collect(),
            });
            let tree = TreeFile {
                format: "ddt-reward-tree".into(),
                version: 1,
                input: InputSpec::Image {
                    channels: c,
                    height: h,
                    width: w,
                    value_range: [0.0, 1.0],
                    normalization,
                },
                depth,
                beta: 1.0,
                nodes,
                leaves,
                metadata: Default::default(),
            };
            (tree, states)
        })
}
