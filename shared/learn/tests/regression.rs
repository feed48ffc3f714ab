//! The regression objective (distillation on a teacher's per-state rewards): the loss and its
//! gradient by hand, the affine normalisation onto the leaves' range, and a tiny run that learns
//! the targets better than the best constant does; a regression run without targets is an error.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use ddt_learn::distill::regression_targets;
use ddt_learn::learner::NativeLearner;
use ddt_learn::loss::regression_backward;
use ddt_learn::metrics::Step;
use ddt_learn::train_config::Objective;
use ddt_learn::TrainSession;
use ndarray::Array2;

#[test]
fn squared_error_and_its_gradient_by_hand() {
    // r = (1, 2), t = (0, 4): L = (1 + 4) / 2 = 2.5; dL/dr = 2 (r - t) / 2 = (1, -2).
    let (loss, g) = regression_backward(&[1.0, 2.0], &[0.0, 4.0]);
    assert!((loss - 2.5).abs() < 1e-12);
    assert_eq!(g, vec![1.0, -2.0]);
}

#[test]
fn targets_span_the_leaves_range() {
    assert_eq!(
        regression_targets(&[2.0, 4.0, 3.0], 0.0, 1.0),
        vec![0.0, 1.0, 0.5]
    );
    assert_eq!(regression_targets(&[-5.0, 5.0], -1.0, 3.0), vec![-1.0, 3.0]);
    assert_eq!(regression_targets(&[7.0, 7.0], 0.0, 1.0), vec![0.5, 0.5]);
}

#[test]
fn a_regression_run_fits_the_targets_better_than_a_constant() {
    let data = tiny::dataset();
    let model = tiny::model();
    let mut config = tiny::settings();
    config.objective = Objective::Regression;
    config.penalty_lambda = 0.0;
    config.epochs = 40;
    // The teacher: x0 - x2, mapped onto the tree's leaves' range [-1, 1].
    let raw: Vec<f32> = (0..data.observations.len())
        .map(|r| {
            let x = data.observations.row(r);
            x[0] - x[2]
        })
        .collect();
    let targets = regression_targets(&raw, -1.0, 1.0);
    let init = || {
        let mut rng = TrainSession::<NativeLearner>::init_rng(&config);
        NativeLearner::init(&model, config.gradient, &mut rng)
            .unwrap()
            .unwrap()
    };

    // Without targets the first step says what is missing.
    let mut bare = TrainSession::new(&data, &model, &config, init()).unwrap();
    let e = bare.step().unwrap_err().to_string();
    assert!(e.contains("per-state targets"), "{e}");
    let e = TrainSession::new(&data, &model, &config, init())
        .unwrap()
        .with_state_targets(&targets[1..])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("one per observation row"), "{e}");

    let mut session = TrainSession::new(&data, &model, &config, init())
        .unwrap()
        .with_state_targets(&targets)
        .unwrap();
    while !matches!(session.step().unwrap(), Step::Finished) {}
    let best = session.best().unwrap().model.scorer().unwrap();
    let states = Array2::from_shape_fn((data.observations.len(), 3), |(r, j)| {
        data.observations.row(r)[j]
    });
    let (soft, _) = best.rewards(states.view()).unwrap();
    let n = targets.len() as f64;
    let mean = targets.iter().map(|&t| f64::from(t)).sum::<f64>() / n;
    let constant_mse = targets
        .iter()
        .map(|&t| (f64::from(t) - mean).powi(2))
        .sum::<f64>()
        / n;
    let mse = soft
        .iter()
        .zip(&targets)
        .map(|(&r, &t)| (f64::from(r) - f64::from(t)).powi(2))
        .sum::<f64>()
        / n;
    assert!(
        mse < 0.5 * constant_mse,
        "mse {mse} vs constant {constant_mse}"
    );
}
