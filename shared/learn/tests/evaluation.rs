//! Evaluation scores each distinct observation once: on a dataset whose snippets share
//! observation rows (as MNIST trajectories share digits), the model sees each row once, and the
//! scores equal those worked out here from per-state sums.
#![cfg(not(target_arch = "wasm32"))]
#![allow(missing_docs, clippy::unwrap_used)]

#[path = "common/tiny.rs"]
mod tiny;

use std::sync::atomic::{AtomicUsize, Ordering};

use ddt_learn::error::LearnError;
use ddt_learn::pairs::{evaluate_rewards, StateRewards};
use ndarray::ArrayView2;

/// r(x) = x0 - x2; counts the rows it is asked about.
#[derive(Default)]
struct Counting(AtomicUsize);

impl StateRewards for Counting {
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
        self.0.fetch_add(states.nrows(), Ordering::Relaxed);
        let soft: Vec<f32> = states.rows().into_iter().map(|x| x[0] - x[2]).collect();
        // An "argmax" reward that ties every pair: its tie rate must be 1.
        let flat = vec![1.0; soft.len()];
        Ok((soft, Some(flat)))
    }
}

#[test]
fn shared_rows_are_scored_once_and_scores_match_per_state_sums() {
    let mut data = tiny::dataset();
    // 48 snippet steps over only 20 observation rows.
    data.steps = (0..48).map(|i| (i * 7) % 20).collect();
    let all: Vec<usize> = (0..data.pairs.len()).collect();
    let model = Counting::default();
    let eval = evaluate_rewards(&model, &data, &all, &[0, 1, 2]).unwrap();
    // Every row is used (7 is coprime with 20), each is evaluated once: 20, not 96.
    assert_eq!(model.0.load(Ordering::Relaxed), 20);

    let reward = |row: usize| {
        let x = data.observations.row(row);
        f64::from(x[0] - x[2])
    };
    let sum = |s: usize| {
        data.snippet_steps(s)
            .iter()
            .map(|&r| reward(r))
            .sum::<f64>()
    };
    let (mut loss, mut correct, mut decided) = (0.0, 0.0, 0);
    for p in &data.pairs {
        let d = sum(p.b) - sum(p.a);
        let y = f64::from(p.label);
        let sig = 1.0 / (1.0 + (-d).exp());
        loss -= y * sig.ln() + (1.0 - y) * (1.0 - sig).ln();
        if p.label == 0.0 || p.label == 1.0 {
            decided += 1;
            correct += f64::from(u8::from((d > 0.0) == (p.label == 1.0)));
        }
    }
    let n = data.pairs.len() as f64;
    assert_eq!(eval.soft.pairs, 16);
    assert!(
        (eval.soft.loss - loss / n).abs() < 1e-9,
        "{} vs {}",
        eval.soft.loss,
        loss / n
    );
    assert!((eval.soft.accuracy - correct / f64::from(decided)).abs() < 1e-12);
    assert_eq!(eval.soft.tie_rate, 0.0);
    let argmax = eval.argmax.unwrap();
    assert_eq!((argmax.tie_rate, argmax.accuracy), (1.0, 0.5));
}
