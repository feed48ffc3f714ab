//! Golden files: hand-made trees whose outputs were worked out by hand (see golden_cases.rs).
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/golden_cases.rs"]
mod golden_cases;

use ddt_core::RewardTree;
use golden_cases::{cases, check_case, IMAGE_IL, IMAGE_IL_HEATMAP, SOPHISTICATED};

#[test]
fn every_golden_case_matches_the_hand_computed_numbers() {
    for case in cases() {
        check_case(&case).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn the_transcendentals_give_the_pinned_bits() {
    golden_cases::check_pinned_transcendentals().unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn golden_files_round_trip_through_json() {
    for text in [golden_cases::CARTPOLE, IMAGE_IL, SOPHISTICATED] {
        let tree = RewardTree::from_json(text).expect("golden file parses");
        let again = RewardTree::from_json(&tree.to_json()).expect("written file parses");
        assert_eq!(tree, again);
    }
}

#[test]
fn image_heatmap_matches_the_closed_form_by_hand() {
    let tree = RewardTree::from_json(IMAGE_IL).expect("parses");
    let h = tree.pixel_heatmap(0).expect("image tree");
    assert!((h.blank_probability - 0.3775407).abs() < 1e-6);
    for (got, want) in h.values.iter().zip(IMAGE_IL_HEATMAP) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
}

#[test]
fn sophisticated_heatmap_of_the_golden_tree_by_hand() {
    // Black image: every conv output is -0.5 -> LeakyReLU -0.05; linear = -0.05 * (1 + 2 - 1
    // + 0.5) + 0.1 = -0.025; p_blank = sigma(-0.025) = 0.4937503.
    // Pixel c0 (0,0) on: only output (0,0) sees it, with kernel weight 1: pre = 0.5 -> 0.5;
    // linear = -0.025 + 1 * (0.5 - (-0.05)) = 0.525; sigma(0.525) = 0.6283162;
    // heatmap = 0.6283162 - 0.4937503 = 0.1345659.
    // Pixel c1 (0,1) on: outputs (0,0) (kernel c1 (0,1) = -1) and (0,1) (kernel c1 (0,0) = 0):
    // output (0,0): pre = -1.5 -> -0.15, change -0.1, times linear weight 1 -> -0.1;
    // linear = -0.125, sigma = 0.4687906; heatmap = -0.0249597.
    let tree = RewardTree::from_json(SOPHISTICATED).expect("parses");
    let h = tree.pixel_heatmap(0).expect("image tree");
    assert!(
        (h.blank_probability - 0.4937503).abs() < 1e-6,
        "{}",
        h.blank_probability
    );
    assert!(
        (h.values[[0, 0, 0]] - 0.1345659).abs() < 1e-6,
        "{}",
        h.values[[0, 0, 0]]
    );
    assert!(
        (h.values[[1, 0, 1]] + 0.0249597).abs() < 1e-6,
        "{}",
        h.values[[1, 0, 1]]
    );
}
