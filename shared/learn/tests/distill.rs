//! Distillation on the tiny dataset, against numbers worked out by hand: a teacher whose reward
//! is the true reward x0 - x2 (so its snippet sums are the stored true returns).
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use ddt_learn::distill::{fidelity, relabel, snippet_sums, teacher_rewards};
use ddt_learn::error::LearnError;
use ddt_learn::pairs::StateRewards;
use ndarray::ArrayView2;

/// r(x) = sign * (x0 - x2), on states of the three features.
struct Linear(f32);

impl StateRewards for Linear {
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
        Ok((
            states
                .rows()
                .into_iter()
                .map(|x| self.0 * (x[0] - x[2]))
                .collect(),
            None,
        ))
    }
}

#[test]
fn the_teacher_rewards_every_observation_and_relabels_every_pair() {
    let data = tiny::dataset();
    let rewards = teacher_rewards(&Linear(1.0), &data, &[0, 1, 2]).unwrap();
    assert_eq!(rewards.len(), 48);
    for (r, &v) in rewards.iter().enumerate() {
        let x = data.observations.row(r);
        assert_eq!(v, x[0] - x[2]);
    }
    // Snippet sums equal the true returns the dataset stores (both sums of x0 - x2 in order).
    for (s, sum) in snippet_sums(&data, &rewards).unwrap().iter().enumerate() {
        assert!(
            (sum - f64::from(data.snippets[s].true_return)).abs() < 1e-5,
            "{s}"
        );
    }
    let taught = relabel(&data, &rewards, "x0 - x2").unwrap();
    // Rewards of the wrong length are an error, not an index out of bounds.
    assert!(relabel(&data, &rewards[1..], "short").is_err());
    assert!(fidelity(&Linear(1.0), &rewards[1..], &data, &[0, 1, 2]).is_err());
    assert_eq!(taught.meta.labeler, "distilled from x0 - x2");
    for (p, q) in data.pairs.iter().zip(&taught.pairs) {
        let margin = data.snippets[p.b].true_return - data.snippets[p.a].true_return;
        let want = 1.0 / (1.0 + (-f64::from(margin)).exp());
        assert!((f64::from(q.label) - want).abs() < 1e-5);
        assert_eq!((p.a, p.b, p.split), (q.a, q.b, q.split));
    }
}

#[test]
fn a_student_equal_to_its_teacher_is_faithful_and_its_negation_is_not() {
    let data = tiny::dataset();
    let rewards = teacher_rewards(&Linear(1.0), &data, &[0, 1, 2]).unwrap();
    let same = fidelity(&Linear(1.0), &rewards, &data, &[0, 1, 2]).unwrap();
    // 4 validation pairs k = 12..15, (k, 5k + 3 mod 16): (12, 15), (13, 4), (14, 9), (15, 14),
    // so 6 distinct snippets of 3 states each: 18 states.
    assert_eq!((same.pairs, same.states), (4, 18));
    assert_eq!(same.pair_agreement, 1.0);
    assert!((same.spearman - 1.0).abs() < 1e-12);
    assert_eq!(same.own_label_accuracy, 1.0);
    let flipped = fidelity(&Linear(-1.0), &rewards, &data, &[0, 1, 2]).unwrap();
    assert_eq!(flipped.pair_agreement, 0.0);
    assert!((flipped.spearman + 1.0).abs() < 1e-12);
    assert_eq!(flipped.own_label_accuracy, 0.0);
}
