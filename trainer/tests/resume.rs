//! Checkpoints: an interrupted run resumed from its checkpoint ends exactly where the
//! uninterrupted run with the same seed ends, for the hand-derived tree and CNN paths, burn's
//! autodiff path and the MLP baseline; a bad checkpoint is refused with a clear error.
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::PathBuf;

use ddt_core::format::InputSpec;
use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::{
    CnnRewardConfig, ConvLayerConfig, LeafConfig, MlpRewardConfig, ModelConfig, NodeConfig,
    RewardDdtConfig,
};
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::metrics::{Silent, TrainOutcome};
use ddt_learn::train_config::{GradientEngine, TrainConfig};
use ddt_train::recipes::{self, CartPoleDataConfig};
use ddt_train::train::{train, TrainRequest};

fn dataset() -> PreferenceDataset {
    let mut c = CartPoleDataConfig::fast();
    c.train_pairs = 120;
    c.validation_pairs = 40;
    recipes::cartpole(&c, 3).unwrap()
}

fn tree_model() -> ModelConfig {
    ModelConfig::Ddt(RewardDdtConfig {
        input: InputSpec::Features {
            names: vec!["cart_position".into(), "pole_angle".into()],
            display_ranges: None,
        },
        depth: 2,
        beta: 1.0,
        train_beta: true,
        node: NodeConfig::Simple,
        leaves: LeafConfig::Classes {
            rewards: vec![0.0, 1.0],
        },
    })
}

fn settings(epochs: usize, gradient: GradientEngine) -> TrainConfig {
    TrainConfig {
        epochs,
        batch_pairs: 8,
        learning_rate: 1e-2,
        weight_decay: 1e-4,
        patience: 100,
        penalty_lambda: 0.01,
        seed: 5,
        gradient,
        objective: Default::default(),
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ddt-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(
    data: &PreferenceDataset,
    model: &ModelConfig,
    config: &TrainConfig,
    checkpoint: Option<PathBuf>,
    resume: Option<Checkpoint>,
) -> TrainOutcome {
    let mut r = TrainRequest::new(data, model, config);
    r.checkpoint = checkpoint;
    r.resume = resume;
    train(r, &mut Silent).unwrap()
}

fn same_result(name: &str, model: ModelConfig, gradient: GradientEngine) {
    let data = dataset();
    let dir = scratch(name);
    let whole = run(&data, &model, &settings(4, gradient), None, None);
    // "Interrupted" after epoch 2: its checkpoint is all that survives.
    let path = dir.join("checkpoint.json");
    run(
        &data,
        &model,
        &settings(2, gradient),
        Some(path.clone()),
        None,
    );
    let saved = Checkpoint::read(&path).unwrap();
    assert_eq!(saved.epochs_done, 2);
    let resumed = run(
        &data,
        &model,
        &settings(4, gradient),
        Some(path.clone()),
        Some(saved),
    );
    assert_eq!(resumed.history.len(), 4);
    for (a, b) in whole.history.iter().zip(&resumed.history) {
        assert_eq!(a.train_loss, b.train_loss, "{name}: epoch {}", a.epoch);
        assert_eq!(
            a.validation_loss, b.validation_loss,
            "{name}: epoch {}",
            a.epoch
        );
        assert_eq!(a.accuracy_soft, b.accuracy_soft);
    }
    assert_eq!(
        whole.best, resumed.best,
        "{name}: the best model is bit-identical"
    );
    assert_eq!(whole.best_epoch, resumed.best_epoch);
    // Training moved: later epochs differ from the first.
    assert_ne!(whole.history[0].train_loss, whole.history[3].train_loss);
    assert_eq!(Checkpoint::read(&path).unwrap().epochs_done, 4);
}

#[test]
fn hand_derived_tree_resumes_to_the_same_result() {
    same_result("simple", tree_model(), GradientEngine::Auto);
}

#[test]
fn autodiff_tree_resumes_to_the_same_result() {
    same_result("autodiff", tree_model(), GradientEngine::Autodiff);
}

fn paper_mlp() -> ModelConfig {
    ModelConfig::Mlp(MlpRewardConfig {
        input: 2,
        hidden: vec![16, 16],
    })
}

#[test]
fn mlp_baseline_resumes_to_the_same_result() {
    same_result("mlp", paper_mlp(), GradientEngine::Auto);
}

#[test]
fn autodiff_mlp_resumes_to_the_same_result() {
    same_result("mlp-autodiff", paper_mlp(), GradientEngine::Autodiff);
}

/// A CNN on CartPole's (x, theta) as a 1 x 1 x 2 image: a 1x1 convolution to 3 channels, a
/// hidden layer of 4 (the hand-derived CNN path at a size a test can afford).
fn tiny_cnn() -> ModelConfig {
    ModelConfig::Cnn(CnnRewardConfig {
        channels: 1,
        height: 1,
        width: 2,
        convs: vec![ConvLayerConfig {
            out_channels: 3,
            kernel: 1,
            stride: 1,
        }],
        hidden: vec![4],
        leaky_relu_slope: 0.01,
    })
}

#[test]
fn hand_derived_cnn_resumes_to_the_same_result() {
    same_result("cnn", tiny_cnn(), GradientEngine::Auto);
}

#[test]
fn hand_derived_and_autodiff_training_agree() {
    // Same init, same batches: the two engines follow the same trajectory (to rounding).
    for model in [tree_model(), tiny_cnn(), paper_mlp()] {
        engines_agree(&model);
    }
}

fn engines_agree(model: &ModelConfig) {
    let data = dataset();
    let a = run(&data, model, &settings(3, GradientEngine::Auto), None, None);
    let b = run(
        &data,
        model,
        &settings(3, GradientEngine::Autodiff),
        None,
        None,
    );
    for (x, y) in a.history.iter().zip(&b.history) {
        assert!(
            (x.train_loss - y.train_loss).abs() < 1e-3 * x.train_loss.abs().max(1.0),
            "epoch {}: {} vs {}",
            x.epoch,
            x.train_loss,
            y.train_loss
        );
        assert!((x.validation_loss - y.validation_loss).abs() < 1e-3);
    }
}

#[test]
fn resume_refuses_another_dataset_or_settings() {
    let data = dataset();
    let dir = scratch("refuse");
    let path = dir.join("checkpoint.json");
    let model = tree_model();
    run(
        &data,
        &model,
        &settings(1, GradientEngine::Auto),
        Some(path.clone()),
        None,
    );
    let saved = Checkpoint::read(&path).unwrap();
    let mut other = settings(3, GradientEngine::Auto);
    other.learning_rate = 0.5;
    let mut r = TrainRequest::new(&data, &model, &other);
    r.resume = Some(saved.clone());
    let err = train(r, &mut Silent).err().unwrap().to_string();
    assert!(
        err.contains("only the number of epochs may change"),
        "{err}"
    );
    let mut c = CartPoleDataConfig::fast();
    c.train_pairs = 100;
    c.validation_pairs = 40;
    let smaller = recipes::cartpole(&c, 3).unwrap();
    let config = settings(3, GradientEngine::Auto);
    let mut r = TrainRequest::new(&smaller, &model, &config);
    r.resume = Some(saved);
    let err = train(r, &mut Silent).err().unwrap().to_string();
    assert!(
        err.contains("resume: dataset") && err.contains("train_pairs: 120"),
        "{err}"
    );
    // A truncated checkpoint names the file and the problem.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let err = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint.json") && err.contains("JSON"),
        "{err}"
    );
    std::fs::write(&path, r#"{"format":"ddt-reward-tree","version":1}"#).unwrap();
    let err = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(
        err.contains("expected ddt-train-checkpoint, found ddt-reward-tree"),
        "{err}"
    );
}
