//! What the explorer shows for the current tree and input: ddt-core's outputs, in plain data.

use ddt_core::RewardTree;

/// The outputs of one state, as displayed.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Soft reward.
    pub soft_reward: f32,
    /// Argmax leaf.
    pub argmax_leaf: usize,
    /// Argmax reward.
    pub argmax_reward: f32,
    /// p(left) at each internal node.
    pub routing: Vec<f32>,
    /// Path probability of each leaf.
    pub path: Vec<f32>,
    /// Probability of reaching each heap slot (internal nodes, then leaves).
    pub reach: Vec<f32>,
}

/// Runs the tree on one state (errors are ddt-core's, e.g. a wrong input length).
pub fn evaluate(tree: &RewardTree, state: &[f32]) -> Result<Evaluation, String> {
    let mut buffers = tree.buffers();
    let out = tree
        .forward_state(state, &mut buffers)
        .map_err(|e| e.to_string())?;
    Ok(Evaluation {
        soft_reward: out.soft_reward,
        argmax_leaf: out.argmax_leaf,
        argmax_reward: out.argmax_reward,
        routing: buffers.routing().to_vec(),
        path: buffers.path().to_vec(),
        reach: buffers.log_reach().iter().map(|l| l.exp()).collect(),
    })
}

/// The state a tree starts from: zeros for features (or the middle of each display range),
/// a black image for images.
pub fn initial_state(tree: &RewardTree) -> Vec<f32> {
    match tree.input() {
        ddt_core::format::InputSpec::Features {
            names,
            display_ranges,
        } => match display_ranges {
            Some(r) => r
                .iter()
                .map(|[lo, hi]| {
                    if *lo <= 0.0 && *hi >= 0.0 {
                        0.0
                    } else {
                        (lo + hi) / 2.0
                    }
                })
                .collect(),
            None => vec![0.0; names.len()],
        },
        ddt_core::format::InputSpec::Image { value_range, .. } => {
            vec![value_range[0]; tree.input_len()]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CARTPOLE: &str = include_str!("../../../shared/tests/fixtures/cartpole_depth2_crl.json");

    #[test]
    fn evaluation_matches_the_golden_numbers() {
        // shared/tests/common/golden_cases.rs: state (0, 0) gives soft 0.66136485, leaf 2.
        let tree = RewardTree::from_json(CARTPOLE).unwrap();
        let e = evaluate(&tree, &initial_state(&tree)).unwrap();
        assert!((e.soft_reward - 0.66136485).abs() < 2e-6);
        assert_eq!(e.argmax_leaf, 2);
        assert_eq!(e.reach.len(), 7);
        assert_eq!(e.reach[0], 1.0);
        assert!((e.reach[5] - 0.3655293).abs() < 1e-6);
        assert!(evaluate(&tree, &[0.0])
            .unwrap_err()
            .contains("expected shape [2]"));
    }
}
