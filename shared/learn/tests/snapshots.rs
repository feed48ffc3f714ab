//! Snapshots and checkpoints: parameters in burn's visiting order export the same tree as the
//! hand-derived layout, and a checkpoint whose tree does not fit its config is refused.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use std::path::Path;

use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::ModelConfig;
use ddt_learn::learner::NativeLearner;
use ddt_learn::metrics::Step;
use ddt_learn::snapshot::Snapshot;
use ddt_learn::TrainSession;

#[path = "common/tiny.rs"]
mod tiny;

/// A checkpoint of the tiny run after one epoch.
fn checkpoint() -> Checkpoint {
    let data = tiny::dataset();
    let (model, config) = (tiny::model(), tiny::settings());
    let mut rng = TrainSession::<NativeLearner>::init_rng(&config);
    let learner = NativeLearner::init(&model, config.gradient, &mut rng)
        .unwrap()
        .unwrap();
    let mut session = TrainSession::new(&data, &model, &config, learner).unwrap();
    while !matches!(session.step().unwrap(), Step::Epoch(_)) {}
    session.checkpoint()
}

#[test]
fn visiting_order_and_hand_derived_layout_export_the_same_tree() {
    let Snapshot::SimpleTree(t) = checkpoint().model else {
        unreachable!("the tiny model has simple nodes")
    };
    // burn's order for simple nodes: weights [F, n], biases, leaf logits, log beta (trained).
    let burn = Snapshot::Burn {
        config: ModelConfig::Ddt(t.config.clone()),
        params: vec![
            t.weights.clone(),
            t.bias.clone(),
            t.leaf_logits.clone(),
            vec![t.log_beta],
        ],
    };
    burn.check().unwrap();
    let (a, b) = (
        Snapshot::SimpleTree(t).tree(Default::default()).unwrap(),
        burn.tree(Default::default()).unwrap(),
    );
    assert_eq!(a, b);
}

#[test]
fn a_checkpoint_whose_tree_does_not_fit_its_config_is_refused() {
    let mut c = checkpoint();
    let text = serde_json::to_vec(&c).unwrap();
    Checkpoint::parse(Path::new("ok.json"), &text).unwrap();
    let Snapshot::SimpleTree(t) = &mut c.model else {
        unreachable!("the tiny model has simple nodes")
    };
    t.weights.pop();
    let text = serde_json::to_vec(&c).unwrap();
    let e = Checkpoint::parse(Path::new("cut.json"), &text)
        .unwrap_err()
        .to_string();
    // 3 features x 3 nodes.
    assert!(
        e.contains("cut.json: model") && e.contains("tree parameter 0") && e.contains("9 values"),
        "{e}"
    );
}
