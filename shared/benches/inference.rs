//! Inference, heatmap and reading speed, each beside a baseline measured in the same run.
//!
//! `cargo bench -p ddt-core --bench inference` (one thread; criterion prints the time per
//! iteration and the throughput). The baselines: the textbook implementation (an iterator dot
//! product per node, path probabilities as products of p and 1 - p), and for batches the path
//! ddt-core took before its matrix product (a vectorised dot product per node and state); for
//! reading a tree file, serde's derived reading of the nodes (every valid file's before nodes
//! were read by hand) and the path-tracking parse (plus a header pass) before that.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use ddt_core::format::{Conv2dSpec, InputSpec, LeafSpec, NodeSpec, TreeFile};
use ddt_core::RewardTree;
use ndarray::Array2;
use std::hint::black_box;

fn tree(depth: usize, dim: usize) -> RewardTree {
    let nodes = (0..(1 << depth) - 1)
        .map(|i| NodeSpec::Simple {
            weights: (0..dim)
                .map(|j| (((i * 131 + j * 17) % 200) as f32 - 100.0) / 1000.0)
                .collect(),
            bias: 0.1,
        })
        .collect();
    RewardTree::from_file(TreeFile {
        format: "ddt-reward-tree".into(),
        version: 1,
        input: InputSpec::Image {
            channels: 1,
            height: 28,
            width: dim / 28,
            value_range: [0.0, 1.0],
            normalization: None,
        },
        depth,
        beta: 1.0,
        nodes,
        leaves: LeafSpec::Interpolation {
            r_min: 0.0,
            r_max: 9.0,
            logits: (0..1 << depth).map(|l| vec![l as f32 * 0.1, 0.0]).collect(),
        },
        metadata: Default::default(),
    })
    .expect("valid bench tree")
}

/// The textbook soft reward: what a direct port of the reference code computes.
fn naive_soft_reward(tree: &RewardTree, x: &[f32]) -> f32 {
    let weights: Vec<(&[f32], f32)> = tree
        .spec()
        .nodes
        .iter()
        .map(|n| match n {
            NodeSpec::Simple { weights, bias } => (weights.as_slice(), *bias),
            NodeSpec::Sophisticated { .. } => unreachable!(),
        })
        .collect();
    let p: Vec<f32> = weights
        .iter()
        .map(|(w, b)| 1.0 / (1.0 + (-(w.iter().zip(x).map(|(a, b)| a * b).sum::<f32>() + b)).exp()))
        .collect();
    let d = tree.depth();
    (0..tree.n_leaves())
        .map(|l| {
            let (mut i, mut path) = (0, 1.0f32);
            for level in (0..d).rev() {
                let right = (l >> level) & 1 == 1;
                path *= if right { 1.0 - p[i] } else { p[i] };
                i = 2 * i + 1 + usize::from(right);
            }
            path * tree.leaf_rewards()[l]
        })
        .sum()
}

fn images(n: usize) -> Array2<f32> {
    Array2::from_shape_fn((n, 784), |(i, j)| {
        (((i * 7919 + j * 31) % 256) as f32) / 255.0
    })
}

/// ddt-core's batch path before the matrix product: every state's nodes one vectorised dot
/// product at a time ([`ddt_core::math::dot`]), then the same log-sigmoid routing.
fn dot_per_node_soft_reward(tree: &RewardTree, weights: &[(&[f32], f32)], x: &[f32]) -> f32 {
    let n = weights.len();
    let mut log_reach = vec![0.0f32; 2 * n + 1];
    for (i, (w, b)) in weights.iter().enumerate() {
        let (_, left, right) =
            ddt_core::math::sigmoid_and_logs(tree.spec().beta * (ddt_core::math::dot(w, x) + b));
        log_reach[2 * i + 1] = log_reach[i] + left;
        log_reach[2 * i + 2] = log_reach[i] + right;
    }
    log_reach[n..]
        .iter()
        .zip(tree.leaf_rewards())
        .map(|(lr, r)| lr.exp() * r)
        .sum()
}

fn batch(c: &mut Criterion) {
    for depth in [2, 3, 4] {
        let t = tree(depth, 784);
        let x = images(1024);
        let weights: Vec<(&[f32], f32)> = t
            .spec()
            .nodes
            .iter()
            .map(|n| match n {
                NodeSpec::Simple { weights, bias } => (weights.as_slice(), *bias),
                NodeSpec::Sophisticated { .. } => unreachable!(),
            })
            .collect();
        let mut g = c.benchmark_group(format!("batch_depth{depth}_784_x1024"));
        g.throughput(Throughput::Elements(1024));
        g.bench_function("ddt_core_matrix_product", |b| {
            b.iter(|| black_box(t.forward_batch(black_box(x.view())).expect("shape")))
        });
        g.bench_function("dot_per_node", |b| {
            b.iter(|| {
                x.outer_iter()
                    .map(|r| dot_per_node_soft_reward(&t, &weights, r.as_slice().expect("rows")))
                    .sum::<f32>()
            })
        });
        g.bench_function("naive_baseline", |b| {
            b.iter(|| {
                x.outer_iter()
                    .map(|r| naive_soft_reward(&t, r.as_slice().expect("contiguous")))
                    .sum::<f32>()
            })
        });
        g.finish();
    }
}

fn single(c: &mut Criterion) {
    let mut g = c.benchmark_group("single_state_784");
    for depth in [2, 4] {
        let t = tree(depth, 784);
        let x = images(1);
        let x = x.as_slice().expect("contiguous");
        let mut buf = t.buffers();
        g.bench_with_input(BenchmarkId::new("ddt_core", depth), &depth, |b, _| {
            b.iter(|| black_box(t.forward_state(black_box(x), &mut buf).expect("shape")))
        });
        g.bench_with_input(BenchmarkId::new("naive_baseline", depth), &depth, |b, _| {
            b.iter(|| black_box(naive_soft_reward(&t, black_box(x))))
        });
    }
    g.finish();
}

fn heatmaps(c: &mut Criterion) {
    let t = tree(4, 784);
    let mut g = c.benchmark_group("heatmaps_depth4_784");
    g.bench_function("ddt_core_closed_form", |b| {
        b.iter(|| black_box(t.pixel_heatmaps().expect("image")))
    });
    // Baseline: the definition, one forward per one-pixel image (785 images, batched).
    let mut one_pixel = Array2::<f32>::zeros((785, 784));
    for j in 0..784 {
        one_pixel[[j + 1, j]] = 1.0;
    }
    g.bench_function("batch_of_one_pixel_images", |b| {
        b.iter(|| black_box(t.forward_batch(one_pixel.view()).expect("shape")))
    });
    g.finish();
}

/// The path-tracking reader every file went through before (the one that still reads files
/// that fail, for messages naming the field).
fn read_tracking_paths(text: &str) -> RewardTree {
    #[derive(serde::Deserialize)]
    #[allow(dead_code)] // read for the pass over the text, as the reader's header check does
    struct Header {
        format: Option<serde_json::Value>,
        version: Option<serde_json::Value>,
    }
    let header: Header = serde_json::from_str(text).expect("valid");
    black_box(header);
    let mut de = serde_json::Deserializer::from_str(text);
    let spec: TreeFile = serde_path_to_error::deserialize(&mut de).expect("valid");
    RewardTree::from_file(spec).expect("valid")
}

/// The reading of valid files before ddt-core read nodes by hand: serde's derive for the
/// internally tagged node enum (it buffers each node object, every weight as a generic number).
fn read_derived_nodes(text: &str) -> RewardTree {
    #[derive(serde::Deserialize)]
    #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
    enum DerivedNode {
        Simple {
            weights: Vec<f32>,
            bias: f32,
        },
        Sophisticated {
            conv: Conv2dSpec,
            leaky_relu_slope: f32,
            weights: Vec<f32>,
            bias: f32,
        },
    }
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct DerivedFile {
        format: String,
        version: u32,
        input: InputSpec,
        depth: usize,
        beta: f32,
        nodes: Vec<DerivedNode>,
        leaves: LeafSpec,
        #[serde(default)]
        metadata: serde_json::Map<String, serde_json::Value>,
    }
    let f: DerivedFile = serde_json::from_str(text).expect("valid");
    let nodes = f
        .nodes
        .into_iter()
        .map(|n| match n {
            DerivedNode::Simple { weights, bias } => NodeSpec::Simple { weights, bias },
            DerivedNode::Sophisticated {
                conv,
                leaky_relu_slope,
                weights,
                bias,
            } => NodeSpec::Sophisticated {
                conv,
                leaky_relu_slope,
                weights,
                bias,
            },
        })
        .collect();
    RewardTree::from_file(TreeFile {
        format: f.format,
        version: f.version,
        input: f.input,
        depth: f.depth,
        beta: f.beta,
        nodes,
        leaves: f.leaves,
        metadata: f.metadata,
    })
    .expect("valid")
}

fn read_json(c: &mut Criterion) {
    // A depth-8 image tree: 255 nodes x 784 weights written as trained ones are (shortest
    // round-trip f32s, mostly 9 digits).
    let mut spec = tree(8, 784).spec().clone();
    let mut state: u64 = 7;
    for node in &mut spec.nodes {
        if let NodeSpec::Simple { weights, .. } = node {
            for w in weights.iter_mut() {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                *w = ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.1;
            }
        }
    }
    let tree = RewardTree::from_file(spec.clone()).expect("valid");
    // As ddt-train writes it (pretty: a number per line), compact, and compact with 6-digit
    // weights (as the browser tests' deep-tree generator writes them).
    let pretty = tree.to_json();
    let compact = serde_json::to_string(tree.spec()).expect("serialisable");
    for node in &mut spec.nodes {
        if let NodeSpec::Simple { weights, .. } = node {
            for w in weights.iter_mut() {
                *w = format!("{w:.5e}").parse().expect("a number");
            }
        }
    }
    let short = serde_json::to_string(&spec).expect("serialisable");
    for (name, text) in [
        ("pretty", &pretty),
        ("compact", &compact),
        ("compact_6_digits", &short),
    ] {
        let mut g = c.benchmark_group(format!("read_json_depth8_784_{name}"));
        g.throughput(Throughput::Bytes(text.len() as u64));
        g.sample_size(20);
        g.bench_function("ddt_core_from_json", |b| {
            b.iter(|| black_box(RewardTree::from_json(text).expect("valid")))
        });
        g.bench_function("derived_nodes_baseline", |b| {
            b.iter(|| black_box(read_derived_nodes(text)))
        });
        g.bench_function("path_tracking_baseline", |b| {
            b.iter(|| black_box(read_tracking_paths(text)))
        });
        g.finish();
    }
}

criterion_group!(benches, batch, single, heatmaps, read_json);
criterion_main!(benches);
