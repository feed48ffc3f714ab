//! A tiny preference dataset and a depth-2 training run on it, shared by the native and the
//! wasm32 tests: the same code must give the same loss trajectory on both.
#![allow(dead_code)] // each test file uses part of it

use ddt_core::format::InputSpec;
use ddt_learn::config::{LeafConfig, ModelConfig, NodeConfig, RewardDdtConfig};
use ddt_learn::dataset::{
    DatasetMeta, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split,
};
use ddt_learn::learner::NativeLearner;
use ddt_learn::metrics::Step;
use ddt_learn::rng::Rng;
use ddt_learn::train_config::TrainConfig;
use ddt_learn::TrainSession;

/// 16 snippets of 3 states with 3 features; 12 training and 4 validation pairs labelled by the
/// true reward x0 - x2 (one soft label, 0.7).
pub fn dataset() -> PreferenceDataset {
    let mut rng = Rng::new(11);
    let mut observations = ObservationStore::new_f32(vec![3]);
    let mut snippets = Vec::new();
    let mut returns = Vec::new();
    for s in 0..16 {
        let mut ret = 0.0f32;
        for _ in 0..3 {
            let x: Vec<f32> = (0..3).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            ret += x[0] - x[2];
            observations.push_f32(&x).unwrap();
        }
        snippets.push(SnippetRecord {
            offset: 3 * s,
            len: 3,
            true_return: ret,
        });
        returns.push(ret);
    }
    let pairs = (0..16)
        .map(|k| {
            let (a, b) = (k, (k * 5 + 3) % 16);
            let mut label = if returns[b] > returns[a] { 1.0 } else { 0.0 };
            if k == 2 {
                label = 0.7;
            }
            PairRecord {
                a,
                b,
                label,
                split: if k < 12 {
                    Split::Train
                } else {
                    Split::Validation
                },
            }
        })
        .collect();
    let mut meta = DatasetMeta::new("tiny", "tests/common/tiny.rs", Some(11), "true return");
    meta.feature_names = vec!["x0".into(), "x1".into(), "x2".into()];
    PreferenceDataset {
        observations,
        steps: (0..48).collect(),
        snippets,
        pairs,
        observation_classes: None,
        meta,
    }
}

/// A depth-2 IL tree with a trained beta and the routing penalty.
pub fn model() -> ModelConfig {
    ModelConfig::Ddt(RewardDdtConfig {
        input: InputSpec::Features {
            names: vec!["x0".into(), "x1".into(), "x2".into()],
            display_ranges: None,
        },
        depth: 2,
        beta: 1.0,
        train_beta: true,
        node: NodeConfig::Simple,
        leaves: LeafConfig::Interpolation {
            r_min: -1.0,
            r_max: 1.0,
        },
    })
}

/// 10 epochs of 3 batches of 4 pairs, no early stop.
pub fn settings() -> TrainConfig {
    TrainConfig {
        epochs: 10,
        batch_pairs: 4,
        learning_rate: 0.05,
        weight_decay: 1e-4,
        patience: 100,
        penalty_lambda: 0.1,
        seed: 5,
        gradient: Default::default(),
        objective: Default::default(),
    }
}

/// The running mean loss after each of the first `steps` batches, and each finished epoch's
/// validation loss.
pub fn trajectory(steps: usize) -> (Vec<f64>, Vec<f64>) {
    let data = dataset();
    let (model, config) = (model(), settings());
    let mut rng = TrainSession::<NativeLearner>::init_rng(&config);
    let learner = NativeLearner::init(&model, config.gradient, &mut rng)
        .unwrap()
        .unwrap();
    let mut session = TrainSession::new(&data, &model, &config, learner).unwrap();
    let (mut losses, mut validation) = (Vec::new(), Vec::new());
    while losses.len() < steps {
        match session.step().unwrap() {
            Step::Batch { mean_loss, .. } => losses.push(mean_loss),
            Step::Epoch(m) => validation.push(m.validation_loss),
            Step::Finished => break,
        }
    }
    (losses, validation)
}
