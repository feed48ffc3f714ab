//! The classification objective (a tree trained on labelled observations, Frosst & Hinton's):
//! the loss and its gradient by hand, which rows train and which validate, a classifier's
//! accuracies on a tree whose routing is worked out by hand, a run that learns a 4-class rule a
//! depth-2 tree can express, and the refusals (no classes, interpolation leaves, resampling).
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use ddt_core::format::InputSpec;
use ddt_learn::classify::{evaluate_classifier, labelled_split};
use ddt_learn::config::{LeafConfig, ModelConfig, NodeConfig, RewardDdtConfig};
use ddt_learn::dataset::file::{dataset_bytes, parse_dataset};
use ddt_learn::dataset::{
    DatasetMeta, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split,
};
use ddt_learn::learner::{Learner, NativeLearner};
use ddt_learn::loss::classification_backward;
use ddt_learn::metrics::Step;
use ddt_learn::rng::Rng;
use ddt_learn::train_config::{Objective, TrainConfig};
use ddt_learn::tree::SimpleTree;
use ddt_learn::TrainSession;
use ndarray::array;

#[test]
fn cross_entropy_and_its_gradient_by_hand() {
    // One state, class 1, paths (0.25, 0.75), leaf distributions (0.5, 0.5) and (0.1, 0.9):
    // m = 0.25 * 0.5 + 0.75 * 0.9 = 0.8, L = -ln 0.8; dL/dP = -(0.5, 0.9) / 0.8;
    // dL/dQ[l][1] = -P_l / 0.8, dL/dQ[l][0] = 0.
    let path = array![[0.25f32, 0.75]];
    let (loss, d_path, d_q) = classification_backward(path.view(), &[0.5, 0.5, 0.1, 0.9], &[1]);
    assert!((loss + 0.8f64.ln()).abs() < 1e-7, "{loss}");
    assert!((d_path[[0, 0]] + 0.625).abs() < 1e-6 && (d_path[[0, 1]] + 1.125).abs() < 1e-6);
    let want = [0.0, -0.3125, 0.0, -0.9375];
    assert!(
        d_q.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6),
        "{d_q:?}"
    );
    // Two states average: the second (class 0, all on leaf 0) adds -ln 0.5.
    let path = array![[0.25f32, 0.75], [1.0, 0.0]];
    let (loss, _, _) = classification_backward(path.view(), &[0.5, 0.5, 0.1, 0.9], &[1, 0]);
    assert!((loss - (-(0.8f64.ln()) - 0.5f64.ln()) / 2.0).abs() < 1e-7);
}

#[test]
fn rows_only_validation_pairs_show_validate() {
    // tiny: snippet s is rows 3s..3s+3; training pairs show snippets 0..=13, validation pairs
    // 4, 9, 12..=15, so only snippets 14 and 15 (rows 42..48) are validation-only.
    let mut data = tiny::dataset();
    let mut classes: Vec<Option<u16>> = (0..48).map(|r| Some((r % 3) as u16)).collect();
    classes[0] = None;
    data.observation_classes = Some(classes);
    let rows = labelled_split(&data).unwrap();
    assert_eq!(rows.train, (1..42).collect::<Vec<_>>());
    assert_eq!(rows.validation, (42..48).collect::<Vec<_>>());
    assert_eq!(rows.classes, 3);
    // Without validation-only rows, the last tenth of the labelled rows validates.
    data.pairs.iter_mut().for_each(|p| p.split = Split::Train);
    let rows = labelled_split(&data).unwrap();
    assert_eq!(rows.validation, (44..48).collect::<Vec<_>>());
    // The classes survive the file.
    let back = parse_dataset("t".as_ref(), &dataset_bytes("t".as_ref(), &data).unwrap()).unwrap();
    assert_eq!(back.observation_classes, data.observation_classes);
    data.observation_classes = None;
    let e = labelled_split(&data).unwrap_err().to_string();
    assert!(e.contains("observation_classes"), "{e}");
}

/// Depth 1 on (x0, x1): p_left = sigmoid(x0); leaf 0 = (0.75, 0.25), leaf 1 = (0.25, 0.75).
fn hand_tree() -> ddt_core::RewardTree {
    let ln3 = 3f32.ln();
    SimpleTree {
        config: RewardDdtConfig {
            input: InputSpec::Features {
                names: vec!["x0".into(), "x1".into()],
                display_ranges: None,
            },
            depth: 1,
            beta: 1.0,
            train_beta: false,
            node: NodeConfig::Simple,
            leaves: LeafConfig::Classes {
                rewards: vec![0.0, 1.0],
            },
        },
        weights: vec![1.0, 0.0],
        bias: vec![0.0],
        leaf_logits: vec![ln3, 0.0, 0.0, ln3],
        log_beta: 0.0,
    }
    .export(Default::default())
    .unwrap()
}

/// Rows of (x0, x1) with classes, each its own one-state snippet, in pairs (row 2k, 2k + 1):
/// the first `train` pairs training, the rest validation.
fn labelled(rows: &[([f32; 2], u16)], train: usize) -> PreferenceDataset {
    let mut observations = ObservationStore::new_f32(vec![2]);
    for (x, _) in rows {
        observations.push_f32(x).unwrap();
    }
    let snippets = (0..rows.len())
        .map(|r| SnippetRecord {
            offset: r,
            len: 1,
            true_return: f32::NAN,
        })
        .collect();
    let pairs = (0..rows.len() / 2)
        .map(|k| PairRecord {
            a: 2 * k,
            b: 2 * k + 1,
            label: 0.5,
            split: if k < train {
                Split::Train
            } else {
                Split::Validation
            },
        })
        .collect();
    PreferenceDataset {
        observations,
        steps: (0..rows.len()).collect(),
        snippets,
        pairs,
        observation_classes: Some(rows.iter().map(|&(_, c)| Some(c)).collect()),
        meta: DatasetMeta::new("labelled", "tests/classification.rs", None, "ground truth"),
    }
}

#[test]
fn a_classifier_is_scored_on_its_mixture_and_its_most_probable_leaf() {
    let ln3 = 3f32.ln();
    // x0 = ln 3: p = 0.75, mixture (0.625, 0.375) -> class 0, leaf 0 -> class 0.
    // x0 = -ln 3: p = 0.25, mixture (0.375, 0.625) -> class 1, leaf 1 -> class 1.
    // x0 = 0: p = 0.5, mixture (0.5, 0.5) -> class 0 (ties: lowest), leaf 0 (ties) -> 0.
    let data = labelled(
        &[
            ([ln3, 0.0], 0),
            ([-ln3, 5.0], 0),
            ([0.0, 0.0], 1),
            ([ln3, 1.0], 0),
        ],
        0,
    );
    let s = evaluate_classifier(&hand_tree(), &data, &[0, 1, 2, 3], &[0, 1]).unwrap();
    assert!((s.accuracy_soft - 0.5).abs() < 1e-12 && (s.accuracy_argmax - 0.5).abs() < 1e-12);
    let want = -(0.625f64.ln() + 0.375f64.ln() + 0.5f64.ln() + 0.625f64.ln()) / 4.0;
    assert!((s.loss - want).abs() < 1e-6, "{} vs {want}", s.loss);
    assert_eq!(s.confusion, vec![vec![2, 1], vec![1, 0]]);
}

fn classify_settings() -> TrainConfig {
    TrainConfig {
        epochs: 60,
        batch_pairs: 16,
        learning_rate: 0.05,
        weight_decay: 0.0,
        patience: 100,
        penalty_lambda: 0.0,
        seed: 1,
        gradient: Default::default(),
        objective: Objective::Classification,
    }
}

fn four_class_tree(leaves: LeafConfig) -> ModelConfig {
    ModelConfig::Ddt(RewardDdtConfig {
        input: InputSpec::Features {
            names: vec!["x0".into(), "x1".into()],
            display_ranges: None,
        },
        depth: 2,
        beta: 1.0,
        train_beta: false,
        node: NodeConfig::Simple,
        leaves,
    })
}

#[test]
fn a_depth_2_tree_learns_the_quadrant_of_a_point() {
    // class = 2 [x0 > 0] + [x1 > 0]: the root splits on x0, its children on x1. (Seeds 3 and 4
    // settle in a local optimum at 76%, one child separating nothing: soft trees have them.)
    let mut rng = Rng::new(8);
    let rows: Vec<([f32; 2], u16)> = (0..400)
        .map(|_| {
            let x = [rng.range(-2.0, 2.0) as f32, rng.range(-2.0, 2.0) as f32];
            (x, 2 * u16::from(x[0] > 0.0) + u16::from(x[1] > 0.0))
        })
        .collect();
    let data = labelled(&rows, 150);
    let model = four_class_tree(LeafConfig::Classes {
        rewards: vec![0.0, 1.0, 2.0, 3.0],
    });
    let config = classify_settings();
    let init = |model: &ModelConfig| {
        let mut rng = TrainSession::<NativeLearner>::init_rng(&config);
        NativeLearner::init(model, config.gradient, &mut rng)
            .unwrap()
            .unwrap()
    };
    let validation: Vec<usize> = (300..400).collect();
    let untrained = init(&model)
        .snapshot()
        .tree(Default::default())
        .unwrap()
        .unwrap();
    let before = evaluate_classifier(&untrained, &data, &validation, &[0, 1]).unwrap();
    assert!(
        before.accuracy_soft < 0.5,
        "the untrained tree guesses: {before:?}"
    );
    let mut session = TrainSession::new(&data, &model, &config, init(&model)).unwrap();
    while !matches!(session.step().unwrap(), Step::Finished) {}
    let best = session
        .history()
        .iter()
        .map(|m| m.accuracy_soft)
        .fold(0.0, f64::max);
    assert!(best >= 0.95, "validation accuracy {best}");
    let tree = session
        .best()
        .unwrap()
        .model
        .tree(Default::default())
        .unwrap()
        .unwrap();
    let s = evaluate_classifier(&tree, &data, &validation, &[0, 1]).unwrap();
    assert!(s.accuracy_argmax >= 0.9, "{s:?}");

    // Interpolation leaves, too few classes, and resampled pairs are refused.
    let il = four_class_tree(LeafConfig::Interpolation {
        r_min: 0.0,
        r_max: 3.0,
    });
    let e = TrainSession::new(&data, &il, &config, init(&il))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("class (CRL) leaves"), "{e}");
    let two = four_class_tree(LeafConfig::Classes {
        rewards: vec![0.0, 1.0],
    });
    let e = TrainSession::new(&data, &two, &config, init(&two))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("at least 4 values"), "{e}");
    let fresh = |_: usize| Ok(data.clone());
    let mut resampled = TrainSession::new(&data, &model, &config, init(&model))
        .unwrap()
        .with_resampler(Some(&fresh));
    let e = resampled.step().unwrap_err().to_string();
    assert!(e.contains("classification objective"), "{e}");
}
