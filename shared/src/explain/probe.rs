//! Feature probes: where along one input feature a tree's soft reward is largest, the other
//! features held fixed. For a CartPole tree on (cart position, pole angle) that is the pole
//! angle the reward asks for at a cart position: at the track's edge, a preferred lean outwards
//! pushes a policy trained on the reward off the track, a lean inwards pulls it back. The
//! explorer shows it live; `ddt-train rl cartpole-probe` computes the same for any model.

use ndarray::Array2;

use crate::error::InputError;
use crate::RewardTree;

/// `steps` evenly spaced values over `[lo, hi]`, both ends included: the k-th is
/// `lo + (hi - lo) * k / (steps - 1)`, in f64 (one value, `lo`, when `steps` is 1).
pub fn probe_values(lo: f64, hi: f64, steps: usize) -> Vec<f64> {
    let last = steps.saturating_sub(1).max(1) as f64;
    (0..steps)
        .map(|k| lo + (hi - lo) * k as f64 / last)
        .collect()
}

/// The value among `values` that maximises `tree`'s soft reward on `state` with feature `feature`
/// replaced by it, and that reward. Ties go to the earliest value. Runs one batch, so it equals
/// the trainer's probe of the same tree.
///
/// # Shapes
/// - `state`: [input_len]
pub fn preferred_value(
    tree: &RewardTree,
    state: &[f32],
    feature: usize,
    values: &[f64],
) -> Result<(f64, f32), InputError> {
    let d = tree.input_len();
    if state.len() != d {
        return Err(InputError::Shape {
            what: "probe state",
            expected: vec![d],
            found: vec![state.len()],
        });
    }
    if feature >= d {
        return Err(InputError::OutOfRange {
            what: "probed feature",
            expected: format!("< {d}"),
            found: feature.to_string(),
        });
    }
    if values.is_empty() {
        return Err(InputError::OutOfRange {
            what: "probe values",
            expected: "at least one".into(),
            found: "none".into(),
        });
    }
    let states = Array2::from_shape_fn((values.len(), d), |(i, j)| {
        if j == feature {
            values[i] as f32
        } else {
            state[j]
        }
    });
    let soft = tree.forward_batch(states.view())?.soft_reward;
    let (best, reward) =
        soft.iter()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |(bi, bv), (i, &v)| {
                if v > bv {
                    (i, v)
                } else {
                    (bi, bv)
                }
            });
    Ok((values[best], reward))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A depth-1 tree on (x, theta) whose node is sigmoid(w . (x, theta)), with IL leaves of
    /// reward (almost exactly) 1 on the left and 0 on the right: the soft reward is the node's
    /// p(left).
    fn tree_with(weights: [f32; 2]) -> RewardTree {
        RewardTree::from_json(&format!(
            r#"{{"format":"ddt-reward-tree","version":1,"depth":1,"beta":1.0,
            "input":{{"kind":"features","names":["cart_position","pole_angle"]}},
            "nodes":[{{"kind":"simple","weights":[{},{}],"bias":0.0}}],
            "leaves":{{"kind":"interpolation","r_min":0.0,"r_max":1.0,
                "logits":[[-20.0,20.0],[20.0,-20.0]]}},"metadata":{{}}}}"#,
            weights[0], weights[1]
        ))
        .unwrap()
    }

    /// sigmoid(theta - x): grows with theta, so the preferred theta is the largest probed.
    fn increasing_in_theta() -> RewardTree {
        tree_with([-1.0, 1.0])
    }

    #[test]
    fn probe_values_are_evenly_spaced_with_both_ends() {
        assert_eq!(probe_values(-1.0, 1.0, 5), vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        assert_eq!(probe_values(2.0, 3.0, 1), vec![2.0]);
        assert!(probe_values(0.0, 1.0, 0).is_empty());
    }

    #[test]
    fn the_preferred_value_is_the_argmax_of_the_soft_reward() {
        let tree = increasing_in_theta();
        let values = probe_values(-0.2, 0.2, 41);
        let (theta, reward) = preferred_value(&tree, &[2.4, 0.0], 1, &values).unwrap();
        assert_eq!(theta, 0.2);
        // sigmoid(0.2 - 2.4), the leaves being (almost exactly) 1 and 0.
        let expect = 1.0 / (1.0 + (2.2f32).exp());
        assert!((reward - expect).abs() < 1e-6, "{reward} vs {expect}");
        // Probing x instead: the reward falls with x, so the smallest x wins.
        let (x, _) = preferred_value(&tree, &[0.0, 0.1], 0, &values).unwrap();
        assert_eq!(x, -0.2);
    }

    #[test]
    fn ties_go_to_the_earliest_value() {
        // Weight 0 on theta: every probed theta gives the same reward.
        let flat = tree_with([-1.0, 0.0]);
        let (theta, _) = preferred_value(&flat, &[1.0, 0.0], 1, &[0.3, -0.1, 0.2]).unwrap();
        assert_eq!(theta, 0.3);
    }

    #[test]
    fn bad_probes_are_named_errors() {
        let tree = increasing_in_theta();
        let err = preferred_value(&tree, &[0.0], 1, &[0.0]).unwrap_err();
        assert!(err.to_string().contains("probe state"), "{err}");
        let err = preferred_value(&tree, &[0.0, 0.0], 2, &[0.0]).unwrap_err();
        assert!(
            err.to_string()
                .contains("probed feature: expected < 2, found 2"),
            "{err}"
        );
        let err = preferred_value(&tree, &[0.0, 0.0], 1, &[]).unwrap_err();
        assert!(err.to_string().contains("probe values"), "{err}");
    }
}
