//! The hand-derived gradients of simple- and sophisticated-node trees and of the MLP and CNN baselines
//! against burn's autodiff (the preference, and the classification objective's loss), and the
//! project's Adam against burn's, on the same parameters and batches.
#![allow(missing_docs, clippy::unwrap_used)]

use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Tensor;
use ddt_core::format::InputSpec;
use ddt_learn::adam::{Adam, AdamSettings};
use ddt_learn::baselines::{NativeCnn, NativeMlp};
use ddt_learn::config::MlpRewardConfig;
use ddt_learn::loss::PairBatch;
use ddt_learn::pairs::PairStates;
use ddt_learn::rng::Rng;
use ddt_learn::tree::{SimpleTree, SophisticatedTree};
use ddt_train::model::cnn::ConvLayerConfig;
use ddt_train::model::ddt::values;
use ddt_train::model::{
    cpu_device, params, BurnInit, CnnRewardConfig, LeafConfig, NodeConfig, RewardDdtConfig,
};
use ddt_train::train::{bradley_terry_loss, PairTensors};
use ndarray::Array2;

const FEATURES: usize = 7;

fn config(depth: usize, leaves: LeafConfig, train_beta: bool) -> RewardDdtConfig {
    RewardDdtConfig {
        input: InputSpec::Features {
            names: (0..FEATURES).map(|i| format!("f{i}")).collect(),
            display_ranges: None,
        },
        depth,
        beta: 1.7,
        train_beta,
        node: NodeConfig::Simple,
        leaves,
    }
}

/// `pairs` pairs of snippets whose lengths `lengths(k)` gives, `width` values per state
/// ~ U(lo, hi) drawn from `rng` after the lengths, labels 0, 1 and 0.5 in turn.
fn random_pairs(
    pairs: usize,
    width: usize,
    (lo, hi): (f64, f64),
    lengths: impl Fn(usize) -> (usize, usize),
    rng: &mut Rng,
) -> PairStates {
    let mut ranges = Vec::new();
    let mut at = 0;
    for k in 0..pairs {
        let (la, lb) = lengths(k);
        ranges.push((at..at + la, at + la..at + la + lb));
        at += la + lb;
    }
    PairStates {
        states: Array2::from_shape_fn((at, width), |_| rng.range(lo, hi) as f32),
        ranges,
        labels: (0..pairs).map(|k| [0.0, 1.0, 0.5][k % 3]).collect(),
        targets: None,
        classes: None,
    }
}

/// `pairs` pairs of snippets of 2..=4 states, values ~ U(-2, 2), labels 0, 1 and 0.5.
fn batch(pairs: usize, seed: u64) -> PairStates {
    let lengths = |k| (2 + k % 3, 2 + (k + 1) % 3);
    random_pairs(pairs, FEATURES, (-2.0, 2.0), lengths, &mut Rng::new(seed))
}

fn close(name: &str, ours: &[f32], burn: &[f32]) {
    assert_eq!(ours.len(), burn.len(), "{name}: lengths");
    let scale = burn.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-3);
    for (i, (a, b)) in ours.iter().zip(burn).enumerate() {
        assert!(
            (a - b).abs() <= 2e-4 * scale + 1e-6,
            "{name}[{i}]: hand-derived {a}, autodiff {b} (scale {scale})"
        );
    }
}

/// Backpropagates `loss` through burn's simple-node tree and compares every gradient with the
/// hand-derived `grads` (log beta when it is trained).
fn close_simple_grads(
    model: &ddt_train::model::RewardDdt,
    grads: &ddt_learn::tree::SimpleTreeGrads,
    loss: burn::tensor::Tensor<1>,
    train_beta: bool,
) {
    let g = loss.backward();
    let grad1 = |t: burn::tensor::Tensor<1>| values(t.grad(&g).unwrap());
    let grad2 = |t: burn::tensor::Tensor<2>| values(t.grad(&g).unwrap());
    close(
        "weights",
        &grads.weights,
        &grad2(model.node_weights.as_ref().unwrap().val()),
    );
    close(
        "bias",
        &grads.bias,
        &grad1(model.node_bias.as_ref().unwrap().val()),
    );
    close(
        "leaf logits",
        &grads.leaf_logits,
        &grad2(model.leaf_logits.val()),
    );
    if train_beta {
        close(
            "log beta",
            &[grads.log_beta],
            &grad1(model.log_beta.as_ref().unwrap().val()),
        );
    }
}

/// The same for a sophisticated-node tree: every node's convolution and linear layer, the leaf
/// logits and (when trained) log beta.
fn close_conv_grads(
    model: &ddt_train::model::RewardDdt,
    grads: &ddt_learn::tree::SophisticatedTreeGrads,
    loss: burn::tensor::Tensor<1>,
    train_beta: bool,
) {
    let g = loss.backward();
    let grad1 = |t: burn::tensor::Tensor<1>| values(t.grad(&g).unwrap());
    let grad2 = |t: burn::tensor::Tensor<2>| values(t.grad(&g).unwrap());
    let grad4 = |t: burn::tensor::Tensor<4>| values(t.grad(&g).unwrap());
    let cat = |f: &dyn Fn(&ddt_train::model::ddt::ConvNode) -> Vec<f32>| -> Vec<f32> {
        model.conv_nodes.iter().flat_map(f).collect()
    };
    close(
        "conv weights",
        &grads.conv_weights,
        &cat(&|n| grad4(n.conv_weight.val())),
    );
    close(
        "conv bias",
        &grads.conv_bias,
        &cat(&|n| grad1(n.conv_bias.val())),
    );
    close(
        "linear weights",
        &grads.linear_weights,
        &cat(&|n| grad2(n.linear_weight.val())),
    );
    close(
        "linear bias",
        &grads.linear_bias,
        &cat(&|n| grad1(n.linear_bias.val())),
    );
    close(
        "leaf logits",
        &grads.leaf_logits,
        &grad2(model.leaf_logits.val()),
    );
    if train_beta {
        close(
            "log beta",
            &[grads.log_beta],
            &grad1(model.log_beta.as_ref().unwrap().val()),
        );
    }
}

fn check(depth: usize, leaves: LeafConfig, train_beta: bool, lambda: f32, seed: u64) {
    let device = cpu_device().autodiff();
    let cfg = config(depth, leaves, train_beta);
    let mut model = cfg.init(&device, &mut Rng::new(seed)).unwrap();
    // Spread the leaf logits so leaf values differ clearly (init draws them in +-0.1).
    let logits: Vec<f32> = values(model.leaf_logits.val())
        .iter()
        .map(|v| v * 20.0)
        .collect();
    let shape = model.leaf_logits.val().dims();
    model.leaf_logits = burn::module::Param::from_tensor(burn::tensor::Tensor::from_data(
        burn::tensor::TensorData::new(logits, shape),
        &device,
    ));
    let tree = model.export(Default::default()).unwrap();
    let simple = SimpleTree::from_tree(&tree, train_beta).unwrap();
    let b = batch(9, seed + 100);
    let (ours, grads) = simple.loss_and_grads(&b.as_batch(), lambda);
    let (x, sel, y) = b.tensors(&device);
    let out = model.forward(x);
    let bt = bradley_terry_loss(out.soft_reward.clone(), sel, y);
    let mut loss = bt.clone();
    if lambda > 0.0 {
        loss = loss + model.routing_penalty(&out, lambda);
    }
    let burn_bt = f64::from(values(bt)[0]);
    let burn_total = f64::from(values(loss.clone())[0]);
    assert!(
        (ours.preference - burn_bt).abs() < 1e-5,
        "{ours:?} vs {burn_bt}"
    );
    assert!(
        (ours.total() - burn_total).abs() < 1e-5,
        "{ours:?} vs {burn_total}"
    );
    if lambda > 0.0 {
        assert!(ours.penalty > 0.0, "the penalty is on: {ours:?}");
    }
    close_simple_grads(&model, &grads, loss, train_beta);
}

#[test]
fn il_depth_2_matches_autodiff() {
    check(
        2,
        LeafConfig::Interpolation {
            r_min: 0.0,
            r_max: 3.0,
        },
        false,
        0.0,
        1,
    );
}

#[test]
fn crl_depth_3_with_penalty_and_trained_beta_matches_autodiff() {
    let leaves = LeafConfig::Classes {
        rewards: vec![-1.0, 0.0, 2.5],
    };
    check(3, leaves, true, 0.3, 2);
}

#[test]
fn il_depth_4_with_penalty_matches_autodiff() {
    check(
        4,
        LeafConfig::Interpolation {
            r_min: 0.0,
            r_max: 9.0,
        },
        false,
        0.05,
        3,
    );
}

#[test]
fn depth_1_crl_matches_autodiff() {
    let leaves = LeafConfig::Classes {
        rewards: vec![0.0, 1.0],
    };
    check(1, leaves, true, 0.0, 4);
}

/// 2 x 9 x 8 images, conv 2 -> 3, kernel 3, stride 2, padding 1 (the parity test's geometry:
/// borders, padding and a stride that does not divide the input).
fn conv_config(depth: usize, leaves: LeafConfig, train_beta: bool) -> RewardDdtConfig {
    RewardDdtConfig {
        input: InputSpec::Image {
            channels: 2,
            height: 9,
            width: 8,
            value_range: [0.0, 1.0],
            normalization: None,
        },
        depth,
        beta: 1.3,
        train_beta,
        node: NodeConfig::Sophisticated {
            out_channels: 3,
            kernel: 3,
            stride: 2,
            padding: 1,
            leaky_relu_slope: 0.1,
        },
        leaves,
    }
}

fn check_conv(depth: usize, leaves: LeafConfig, train_beta: bool, lambda: f32, seed: u64) {
    let device = cpu_device().autodiff();
    let cfg = conv_config(depth, leaves, train_beta);
    let model = cfg.init(&device, &mut Rng::new(seed)).unwrap();
    let tree = model.export(Default::default()).unwrap();
    let conv = SophisticatedTree::from_tree(&tree, train_beta).unwrap();
    // 37 states: more than two chunks of 16, so the threaded sum is exercised.
    let lengths = |k| (2 + k % 3, 2 + (k + 1) % 4);
    let b = random_pairs(7, 144, (-1.0, 1.0), lengths, &mut Rng::new(seed + 50));
    let batch = b.as_batch();
    let (ours, grads) = conv.loss_and_grads(&batch, lambda, 1).unwrap();
    let (ours3, grads3) = conv.loss_and_grads(&batch, lambda, 3).unwrap();
    assert_eq!(ours, ours3, "the thread count does not change the loss");
    assert_eq!(grads, grads3, "nor the gradients");
    let (x, sel, y) = b.tensors(&device);
    let out = model.forward(x);
    let mut loss = bradley_terry_loss(out.soft_reward.clone(), sel, y);
    if lambda > 0.0 {
        loss = loss + model.routing_penalty(&out, lambda);
        assert!(ours.penalty > 0.0, "the penalty is on: {ours:?}");
    }
    let burn_total = f64::from(values(loss.clone())[0]);
    assert!(
        (ours.total() - burn_total).abs() < 1e-5,
        "{ours:?} vs {burn_total}"
    );
    close_conv_grads(&model, &grads, loss, train_beta);
    // The export is the same tree.
    assert_eq!(
        conv.export(Default::default()).unwrap().to_json(),
        tree.to_json()
    );
}

#[test]
fn sophisticated_il_depth_2_with_penalty_matches_autodiff() {
    let leaves = LeafConfig::Interpolation {
        r_min: 0.0,
        r_max: 1.0,
    };
    check_conv(2, leaves, false, 0.05, 21);
}

#[test]
fn sophisticated_crl_depth_1_with_trained_beta_matches_autodiff() {
    let leaves = LeafConfig::Classes {
        rewards: vec![-1.0, 0.5, 2.0],
    };
    check_conv(1, leaves, true, 0.0, 22);
}

#[test]
fn adam_steps_match_burns_optimiser() {
    // Three steps with weight decay on the same model and batch: the parameters agree.
    let device = cpu_device().autodiff();
    let cfg = config(
        2,
        LeafConfig::Interpolation {
            r_min: 0.0,
            r_max: 1.0,
        },
        false,
    );
    let mut ours = cfg.init(&device, &mut Rng::new(9)).unwrap();
    let mut theirs = cfg.init(&device, &mut Rng::new(9)).unwrap();
    let b = batch(6, 11);
    let mut adam = Adam::new(AdamSettings::new(0.05, 0.01), &params::slot_lengths(&ours));
    let mut optim = AdamConfig::new()
        .with_epsilon(1e-8)
        .with_weight_decay(Some(WeightDecayConfig::new(0.01)))
        .init();
    let loss = |m: &ddt_train::model::RewardDdt| {
        let (x, sel, y) = b.tensors(&device);
        bradley_terry_loss(m.forward(x).soft_reward, sel, y)
    };
    for _ in 0..3 {
        let l = loss(&ours);
        ours = params::adam_step(ours, &mut adam, l);
        let l = loss(&theirs);
        let grads = GradientsParams::from_grads(l.backward(), &theirs);
        theirs = optim.step(0.05, theirs, grads);
    }
    let (a, b) = (params::flatten(&ours), params::flatten(&theirs));
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        close(&format!("slot {k}"), x, y);
    }
    // And the parameters moved (the comparison is not of two untouched models).
    let fresh = params::flatten(&cfg.init(&device, &mut Rng::new(9)).unwrap());
    assert!(a[0]
        .iter()
        .zip(&fresh[0])
        .any(|(x, y)| (x - y).abs() > 1e-3));
}

/// Our preference loss against burn's on the same rewards.
fn loss_matches(ours: f64, loss: &Tensor<1>) {
    let burn_loss = f64::from(values(loss.clone())[0]);
    assert!((ours - burn_loss).abs() < 1e-5, "{ours} vs {burn_loss}");
}

/// Our gradients against burn's, parameter by parameter (visiting order), each one non-zero.
fn grads_match(ours: &[Vec<f32>], theirs: &[Vec<f32>]) {
    assert_eq!(ours.len(), theirs.len());
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        close(&format!("parameter {k}"), a, b);
        assert!(
            b.iter().any(|v| v.abs() > 1e-6),
            "parameter {k} has a gradient"
        );
    }
}

/// The hand-derived CNN gradient against burn's autodiff: rewards, loss and every parameter's
/// gradient (in burn's visiting order), on 1 and 3 threads.
fn check_cnn(config: &CnnRewardConfig, seed: u64) {
    let device = cpu_device().autodiff();
    let model = config.init(&device, &mut Rng::new(seed)).unwrap();
    let native = NativeCnn::new(&model.config, params::flatten(&model)).unwrap();
    // 37 states: more than two chunks of 16, so the chunked sum is exercised.
    let lengths = |k| (2 + k % 3, 2 + (k + 1) % 4);
    let width = config.input_len();
    let b = random_pairs(7, width, (0.0, 1.0), lengths, &mut Rng::new(seed + 50));
    let batch = b.as_batch();
    let (ours, grads) = native.loss_and_grads(&batch, 1).unwrap();
    let (ours3, grads3) = native.loss_and_grads(&batch, 3).unwrap();
    assert_eq!(ours, ours3, "the thread count does not change the loss");
    assert_eq!(grads, grads3, "nor the gradients");
    let (x, sel, y) = b.tensors(&device);
    let rewards = model.forward(x);
    close(
        "rewards",
        &native.rewards_on(b.states.view(), 2).unwrap(),
        &values(rewards.clone()),
    );
    let loss = bradley_terry_loss(rewards, sel, y);
    loss_matches(ours.preference, &loss);
    let g = loss.backward();
    let mut theirs: Vec<Vec<f32>> = Vec::new();
    for conv in &model.convs {
        theirs.push(values(conv.weight.val().grad(&g).unwrap()));
        theirs.push(values(conv.bias.val().grad(&g).unwrap()));
    }
    for dense in &model.dense {
        theirs.push(values(dense.weight.val().grad(&g).unwrap()));
        theirs.push(values(dense.bias.val().grad(&g).unwrap()));
    }
    grads_match(&grads, &theirs);
}

/// The hand-derived MLP gradient against burn's autodiff: rewards, loss and every parameter's
/// gradient (in burn's visiting order), for the paper's 2-16-16-1 network and a deeper one.
fn check_mlp(config: &MlpRewardConfig, seed: u64) {
    let device = cpu_device().autodiff();
    let model = config.init(&device, &mut Rng::new(seed)).unwrap();
    let native = NativeMlp::new(config, params::flatten(&model)).unwrap();
    assert_eq!(
        native.params(),
        NativeMlp::init(config, &mut Rng::new(seed))
            .unwrap()
            .params(),
        "both draw the same initial weights"
    );
    let lengths = |k| (1 + k % 3, 2 + k % 2);
    let b = random_pairs(
        6,
        config.input,
        (-3.0, 3.0),
        lengths,
        &mut Rng::new(seed + 50),
    );
    let batch = b.as_batch();
    let (ours, grads) = native.loss_and_grads(&batch).unwrap();
    let (x, sel, y) = b.tensors(&device);
    let rewards = model.forward(x);
    close(
        "rewards",
        &native.forward(b.states.view()).unwrap(),
        &values(rewards.clone()),
    );
    let loss = bradley_terry_loss(rewards, sel, y);
    loss_matches(ours.preference, &loss);
    let g = loss.backward();
    let mut theirs: Vec<Vec<f32>> = Vec::new();
    for layer in &model.layers {
        theirs.push(values(layer.weight.val().grad(&g).unwrap()));
        theirs.push(values(layer.bias.val().grad(&g).unwrap()));
    }
    grads_match(&grads, &theirs);
}

#[test]
fn paper_mlp_matches_autodiff() {
    check_mlp(
        &MlpRewardConfig {
            input: 2,
            hidden: vec![16, 16],
        },
        41,
    );
}

#[test]
fn deeper_mlp_matches_autodiff() {
    check_mlp(
        &MlpRewardConfig {
            input: 5,
            hidden: vec![7, 3, 4],
        },
        42,
    );
}

#[test]
fn mnist_cnn_matches_autodiff() {
    check_cnn(&CnnRewardConfig::mnist(), 31);
}

#[test]
fn strided_cnn_with_two_hidden_layers_matches_autodiff() {
    // 2 x 11 x 10: stride 2 that does not divide the input, then a 2x2 kernel, two hidden layers.
    let config = CnnRewardConfig {
        channels: 2,
        height: 11,
        width: 10,
        convs: vec![
            ConvLayerConfig {
                out_channels: 3,
                kernel: 3,
                stride: 2,
            },
            ConvLayerConfig {
                out_channels: 2,
                kernel: 2,
                stride: 1,
            },
        ],
        hidden: vec![4, 3],
        leaky_relu_slope: 0.1,
    };
    check_cnn(&config, 32);
}

/// Frosst & Hinton's classification loss written with burn's ops: the mean negative log of the
/// path-weighted mixture of the leaves' softmax distributions at each state's class.
fn burn_classification_loss(
    path: burn::tensor::Tensor<2>,
    leaf_logits: burn::tensor::Tensor<2>,
    classes: &[u16],
    c: usize,
) -> burn::tensor::Tensor<1> {
    let device = path.device();
    let m = classes.len();
    let mut onehot = vec![0.0f32; m * c];
    for (s, &y) in classes.iter().enumerate() {
        onehot[s * c + usize::from(y)] = 1.0;
    }
    let onehot = burn::tensor::Tensor::<2>::from_data(
        burn::tensor::TensorData::new(onehot, [m, c]),
        &device,
    );
    let mixture = path.matmul(burn::tensor::activation::softmax(leaf_logits, 1));
    (mixture * onehot).sum_dim(1).log().mean().neg()
}

/// `m` random states of `f` values with classes 0..c cycling (every class present).
fn labelled_states(m: usize, f: usize, c: usize, seed: u64) -> (PairStates, Vec<u16>) {
    let mut rng = Rng::new(seed);
    let classes: Vec<u16> = (0..m).map(|s| ((s * 7 + 3) % c) as u16).collect();
    let states = PairStates {
        states: Array2::from_shape_fn((m, f), |_| rng.range(-1.0, 1.0) as f32),
        ranges: Vec::new(),
        labels: Vec::new(),
        targets: None,
        classes: Some(classes.clone()),
    };
    (states, classes)
}

/// The classification objective's hand-derived gradient (simple nodes) against autodiff.
fn check_classification(depth: usize, c: usize, train_beta: bool, lambda: f32, seed: u64) {
    let device = cpu_device().autodiff();
    let leaves = LeafConfig::Classes {
        rewards: (0..c).map(|k| k as f32).collect(),
    };
    let model = config(depth, leaves, train_beta)
        .init(&device, &mut Rng::new(seed))
        .unwrap();
    let tree = model.export(Default::default()).unwrap();
    let simple = SimpleTree::from_tree(&tree, train_beta).unwrap();
    let (b, classes) = labelled_states(23, FEATURES, c, seed + 7);
    let batch = PairBatch {
        states: b.states.view(),
        ranges: &[],
        labels: &[],
        targets: None,
        classes: Some(&classes),
    };
    let (ours, grads) = simple.loss_and_grads(&batch, lambda);
    let (x, _, _) = b.tensors(&device);
    let out = model.forward(x);
    let ce = burn_classification_loss(out.path.clone(), model.leaf_logits.val(), &classes, c);
    let burn_ce = f64::from(values(ce.clone())[0]);
    let mut loss = ce;
    if lambda > 0.0 {
        loss = loss + model.routing_penalty(&out, lambda);
        assert!(ours.penalty > 0.0, "the penalty is on: {ours:?}");
    }
    assert!(
        (ours.preference - burn_ce).abs() < 1e-5,
        "{ours:?} vs {burn_ce}"
    );
    let burn_total = f64::from(values(loss.clone())[0]);
    assert!(
        (ours.total() - burn_total).abs() < 1e-5,
        "{ours:?} vs {burn_total}"
    );
    close_simple_grads(&model, &grads, loss, train_beta);
}

#[test]
fn classification_depth_2_four_classes_matches_autodiff() {
    check_classification(2, 4, false, 0.0, 31);
}

#[test]
fn classification_depth_3_with_penalty_and_trained_beta_matches_autodiff() {
    check_classification(3, 10, true, 0.2, 32);
}

#[test]
fn sophisticated_classification_matches_autodiff() {
    let device = cpu_device().autodiff();
    let c = 3;
    let leaves = LeafConfig::Classes {
        rewards: vec![0.0, 1.0, 2.0],
    };
    let model = conv_config(2, leaves, true)
        .init(&device, &mut Rng::new(33))
        .unwrap();
    let tree = model.export(Default::default()).unwrap();
    let conv = SophisticatedTree::from_tree(&tree, true).unwrap();
    let (b, classes) = labelled_states(37, 144, c, 34);
    let batch = PairBatch {
        states: b.states.view(),
        ranges: &[],
        labels: &[],
        targets: None,
        classes: Some(&classes),
    };
    let (ours, grads) = conv.loss_and_grads(&batch, 0.05, 3).unwrap();
    let (x, _, _) = b.tensors(&device);
    let out = model.forward(x);
    let loss = burn_classification_loss(out.path.clone(), model.leaf_logits.val(), &classes, c)
        + model.routing_penalty(&out, 0.05);
    let burn_total = f64::from(values(loss.clone())[0]);
    assert!(
        (ours.total() - burn_total).abs() < 1e-5,
        "{ours:?} vs {burn_total}"
    );
    close_conv_grads(&model, &grads, loss, true);
}
