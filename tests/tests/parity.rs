//! Parity: burn's forward of a trained reward DDT and ddt-core's inference on the exported tree
//! agree on soft reward, argmax reward and every routing probability (within 1e-5), for simple
//! and sophisticated nodes and both leaf kinds, on inputs the tree was not trained on.
#![allow(missing_docs, clippy::unwrap_used)]

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Tensor, TensorData};
use ddt_core::format::InputSpec;
use ddt_learn::rng::Rng;
use ddt_train::model::ddt::values;
use ddt_train::model::{BurnInit, LeafConfig, NodeConfig, RewardDdt, RewardDdtConfig};
use ddt_train::train::bradley_terry_loss;

fn random_states(rng: &mut Rng, n: usize, d: usize) -> Vec<f32> {
    (0..n * d).map(|_| rng.range(0.0, 1.0) as f32).collect()
}

/// A few Adam steps on random preference batches, so the weights are not the initial ones.
fn trained(config: &RewardDdtConfig, d: usize, seed: u64) -> RewardDdt {
    let device = ddt_train::model::cpu_device().autodiff();
    let mut rng = Rng::new(seed);
    let mut model = config.init(&device, &mut rng).unwrap();
    let mut optim = AdamConfig::new().init();
    for _ in 0..5 {
        // 4 pairs of 3-state snippets: 24 states; selection sums states 3k..3k+3 into column k.
        let x = Tensor::<2>::from_data(
            TensorData::new(random_states(&mut rng, 24, d), [24, d]),
            &device,
        );
        let sel: Vec<f32> = (0..24)
            .flat_map(|r| (0..8).map(move |c| if r / 3 == c { 1.0 } else { 0.0 }))
            .collect();
        let sel = Tensor::<2>::from_data(TensorData::new(sel, [24, 8]), &device);
        let y = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 0.0, 1.0, 0.5], [4]), &device);
        let out = model.forward(x);
        let loss =
            bradley_terry_loss(out.soft_reward.clone(), sel, y) + model.routing_penalty(&out, 0.05);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-2, model, grads);
    }
    model
}

fn check_parity(config: RewardDdtConfig, d: usize) {
    let model = trained(&config, d, 11);
    let tree = model.export(Default::default()).unwrap();
    let device = ddt_train::model::cpu_device();
    let model = RewardDdt::from_tree(&tree, false, &device).unwrap();
    let mut rng = Rng::new(99);
    let n = 16;
    let x = random_states(&mut rng, n, d);
    let out = model.forward(Tensor::<2>::from_data(
        TensorData::new(x.clone(), [n, d]),
        &device,
    ));
    let soft = values(out.soft_reward);
    let routing = values(out.routing);
    let path = values(out.path);
    let n_leaves = tree.n_leaves();
    let core = tree
        .forward_batch(ndarray::Array2::from_shape_vec((n, d), x).unwrap().view())
        .unwrap();
    for i in 0..n {
        assert!(
            (soft[i] - core.soft_reward[i]).abs() <= 1e-5,
            "soft {i}: burn {} core {}",
            soft[i],
            core.soft_reward[i]
        );
        for j in 0..tree.n_nodes() {
            let (a, b) = (routing[i * tree.n_nodes() + j], core.routing[[i, j]]);
            assert!((a - b).abs() <= 1e-5, "routing {i},{j}: burn {a} core {b}");
        }
        // burn's argmax leaf (lowest index on ties) and its argmax reward.
        let row = &path[i * n_leaves..(i + 1) * n_leaves];
        let leaf = (0..n_leaves).fold(0, |best, l| if row[l] > row[best] { l } else { best });
        assert_eq!(leaf, core.argmax_leaf[i], "argmax leaf of state {i}");
        assert!((tree.leaf_argmax_rewards()[leaf] - core.argmax_reward[i]).abs() <= 1e-5);
    }
    // The model rebuilt from the file is the trained model: export again gives the same tree.
    assert_eq!(model.export(Default::default()).unwrap(), tree);
}

fn features(n: usize) -> InputSpec {
    InputSpec::Features {
        names: (0..n).map(|j| format!("f{j}")).collect(),
        display_ranges: None,
    }
}

#[test]
fn simple_nodes_interpolation_leaves() {
    check_parity(
        RewardDdtConfig {
            input: features(5),
            depth: 3,
            beta: 1.5,
            train_beta: true,
            node: NodeConfig::Simple,
            leaves: LeafConfig::Interpolation {
                r_min: -1.0,
                r_max: 2.0,
            },
        },
        5,
    );
}

#[test]
fn simple_nodes_class_leaves() {
    check_parity(
        RewardDdtConfig {
            input: features(2),
            depth: 2,
            beta: 1.0,
            train_beta: false,
            node: NodeConfig::Simple,
            leaves: LeafConfig::Classes {
                rewards: vec![0.0, 1.0, 5.0],
            },
        },
        2,
    );
}

#[test]
fn sophisticated_nodes_both_leaf_kinds() {
    let image = InputSpec::Image {
        channels: 2,
        height: 9,
        width: 8,
        value_range: [0.0, 1.0],
        normalization: None,
    };
    let node = NodeConfig::Sophisticated {
        out_channels: 3,
        kernel: 3,
        stride: 2,
        padding: 1,
        leaky_relu_slope: 0.01,
    };
    check_parity(
        RewardDdtConfig {
            input: image.clone(),
            depth: 2,
            beta: 1.0,
            train_beta: false,
            node: node.clone(),
            leaves: LeafConfig::Interpolation {
                r_min: 0.0,
                r_max: 1.0,
            },
        },
        144,
    );
    check_parity(
        RewardDdtConfig {
            input: image,
            depth: 1,
            beta: 2.0,
            train_beta: false,
            node,
            leaves: LeafConfig::Classes {
                rewards: vec![-1.0, 1.0],
            },
        },
        144,
    );
}
