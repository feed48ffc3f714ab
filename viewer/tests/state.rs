//! The explorer's state logic, natively: loading, error handling, live evaluation.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

use ddt_viewer::state::AppState;
use leptos::prelude::*;

const CARTPOLE: &str = include_str!("../../shared/tests/fixtures/cartpole_depth2_crl.json");

#[test]
fn a_bad_file_keeps_the_current_tree_and_names_the_problem() {
    let owner = Owner::new();
    owner.with(|| {
        let state = AppState::new();
        state.load_text("cartpole.json", None, CARTPOLE);
        assert_eq!(
            state.tree.get_untracked().map(|t| t.name),
            Some("cartpole.json".into())
        );
        // Golden: state (0, 0) -> soft 0.66136485 (shared/tests/common/golden_cases.rs).
        let soft = state
            .evaluation
            .get_untracked()
            .unwrap()
            .unwrap()
            .soft_reward;
        assert!((soft - 0.66136485).abs() < 2e-6);

        state.load_text(
            "broken.json",
            None,
            &CARTPOLE.replacen("\"depth\": 2", "\"depth\": 2, \"depth\": 3", 1),
        );
        let err = state.error.get_untracked().unwrap();
        assert!(err.starts_with("broken.json: "), "{err}");
        assert!(err.contains("duplicate field"), "{err}");
        assert_eq!(
            state.tree.get_untracked().map(|t| t.name),
            Some("cartpole.json".into())
        );

        // Moving the pole angle to ln(3)/10 gives the golden 0.9173308 with the cart at 1.
        state.input.set(vec![1.0, 0.10986123]);
        let soft = state
            .evaluation
            .get_untracked()
            .unwrap()
            .unwrap()
            .soft_reward;
        assert!((soft - 0.9173308).abs() < 2e-6, "{soft}");
    });
}

#[test]
fn an_image_tree_opens_on_a_sample_digit_not_a_blank_pad() {
    const MNIST: &str = include_str!("../../www/trees/mnist-0-3.json");
    const DIGITS: &str = include_str!("../../www/samples/mnist-digits.json");
    let owner = Owner::new();
    owner.with(|| {
        let state = AppState::new();
        // Without samples: the blank image.
        state.load_text("mnist.json", None, MNIST);
        assert!(state.input.get_untracked().iter().all(|&v| v == 0.0));
        // Samples arriving later replace the untouched blank start with the 4th sample (a 3).
        let set = ddt_core::samples::SampleSet::from_json(DIGITS).unwrap();
        let third = set
            .state(ddt_viewer::state::FIRST_SAMPLE, 0.0, 1.0)
            .unwrap();
        assert_eq!(set.samples[ddt_viewer::state::FIRST_SAMPLE].label, "3");
        state.samples.set(Some(std::sync::Arc::new(set)));
        state.samples_arrived();
        assert_eq!(state.input.get_untracked(), third);
        // A tree loaded with samples present starts on it too; an edited input is kept.
        state.load_text("again.json", None, MNIST);
        assert_eq!(state.input.get_untracked(), third);
        state.input.update(|x| x[0] = 0.5);
        state.samples_arrived();
        assert_eq!(state.input.get_untracked()[0], 0.5);
    });
}
