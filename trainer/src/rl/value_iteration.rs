//! Tabular MDPs with state rewards R(s): value iteration to a real tolerance, greedy policies and
//! exact policy evaluation (a linear solve, not more iterations).
//!
//! V(s) = R(s) + gamma * sum_s' P(s' | s, a) V(s'); no terminal states. The reference code's
//! stopping rule reduces to delta <= 0; here iteration stops once the largest change of a sweep
//! is at most `tolerance`, and fails (rather than returning an unconverged value) after
//! `max_sweeps`.

use crate::env::gridworld::{Grid, N_ACTIONS};
use crate::error::TrainerError;

/// A finite MDP: per (state, action), the successor states and their probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct TabularMdp {
    /// States.
    pub n_states: usize,
    /// Actions.
    pub n_actions: usize,
    /// [n_states * n_actions]: (next state, probability) pairs summing to 1.
    pub transitions: Vec<Vec<(usize, f64)>>,
    /// Discount.
    pub gamma: f64,
}

/// A policy: one action per state, or uniformly random.
#[derive(Debug, Clone, PartialEq)]
pub enum Policy {
    /// `actions[s]` in state s.
    Deterministic(Vec<usize>),
    /// Every action with probability 1 / n_actions.
    UniformRandom,
}

impl TabularMdp {
    /// The MNIST gridworld of `grid` (0.8 / 0.1 / 0.1 moves, walls keep you in place).
    pub fn gridworld(grid: &Grid, gamma: f64) -> Self {
        let n = grid.n_states();
        let transitions = (0..n)
            .flat_map(|s| (0..N_ACTIONS).map(move |a| (s, a)))
            .map(|(s, a)| grid.transitions(s, a).to_vec())
            .collect();
        Self {
            n_states: n,
            n_actions: N_ACTIONS,
            transitions,
            gamma,
        }
    }

    fn expected(&self, s: usize, a: usize, v: &[f64]) -> f64 {
        self.transitions[s * self.n_actions + a]
            .iter()
            .map(|&(t, p)| p * v[t])
            .sum()
    }

    /// Optimal values for `rewards` by value iteration; returns (V, sweeps).
    pub fn value_iteration(
        &self,
        rewards: &[f64],
        tolerance: f64,
        max_sweeps: usize,
    ) -> Result<(Vec<f64>, usize), TrainerError> {
        if rewards.len() != self.n_states {
            return Err(TrainerError::input(
                "rewards",
                format!("{} values (one per state)", self.n_states),
                rewards.len(),
            ));
        }
        if !(tolerance > 0.0 && self.gamma >= 0.0 && self.gamma < 1.0) {
            return Err(TrainerError::parameter(
                "tolerance and gamma",
                "tolerance > 0 and 0 <= gamma < 1",
                format!("{tolerance}, {}", self.gamma),
            ));
        }
        let mut v = vec![0.0; self.n_states];
        for sweep in 1..=max_sweeps {
            let mut delta = 0.0f64;
            for s in 0..self.n_states {
                let best = (0..self.n_actions)
                    .map(|a| self.expected(s, a, &v))
                    .fold(f64::NEG_INFINITY, f64::max);
                let new = rewards[s] + self.gamma * best;
                delta = delta.max((new - v[s]).abs());
                v[s] = new;
            }
            if delta <= tolerance {
                return Ok((v, sweep));
            }
        }
        Err(TrainerError::input(
            "value iteration",
            format!("convergence to {tolerance} within {max_sweeps} sweeps"),
            "no convergence",
        ))
    }

    /// The greedy policy for `values` (ties: the lowest action).
    pub fn greedy(&self, values: &[f64]) -> Vec<usize> {
        (0..self.n_states)
            .map(|s| {
                let mut best = (0, f64::NEG_INFINITY);
                for a in 0..self.n_actions {
                    let q = self.expected(s, a, values);
                    if q > best.1 {
                        best = (a, q);
                    }
                }
                best.0
            })
            .collect()
    }

    /// V^pi for `rewards`, exactly: solves (I - gamma P_pi) V = R (Gaussian elimination with
    /// partial pivoting; the matrix is strictly diagonally dominant for gamma < 1).
    pub fn evaluate(&self, rewards: &[f64], policy: &Policy) -> Vec<f64> {
        let n = self.n_states;
        let mut a = vec![0.0f64; n * n];
        let mut b = rewards.to_vec();
        for s in 0..n {
            a[s * n + s] += 1.0;
            let actions: Vec<(usize, f64)> = match policy {
                Policy::Deterministic(p) => vec![(p[s], 1.0)],
                Policy::UniformRandom => (0..self.n_actions)
                    .map(|act| (act, 1.0 / self.n_actions as f64))
                    .collect(),
            };
            for (act, w) in actions {
                for &(t, p) in &self.transitions[s * self.n_actions + act] {
                    a[s * n + t] -= self.gamma * w * p;
                }
            }
        }
        for col in 0..n {
            let pivot = (col..n)
                .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
                .unwrap_or(col);
            if pivot != col {
                for k in 0..n {
                    a.swap(col * n + k, pivot * n + k);
                }
                b.swap(col, pivot);
            }
            let d = a[col * n + col];
            for row in col + 1..n {
                let f = a[row * n + col] / d;
                if f != 0.0 {
                    for k in col..n {
                        a[row * n + k] -= f * a[col * n + k];
                    }
                    b[row] -= f * b[col];
                }
            }
        }
        let mut v = vec![0.0; n];
        for row in (0..n).rev() {
            let rest: f64 = (row + 1..n).map(|k| a[row * n + k] * v[k]).sum();
            v[row] = (b[row] - rest) / a[row * n + row];
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(size: usize, digits: Vec<u8>) -> Grid {
        Grid {
            size,
            images: vec![0; digits.len()],
            digits,
        }
    }

    #[test]
    fn one_cell_is_a_geometric_series() {
        let mdp = TabularMdp::gridworld(&grid(1, vec![3]), 0.9);
        let (v, _) = mdp.value_iteration(&[3.0], 1e-12, 10_000).unwrap();
        assert!((v[0] - 30.0).abs() < 1e-9);
        assert!((mdp.evaluate(&[3.0], &Policy::UniformRandom)[0] - 30.0).abs() < 1e-12);
    }

    #[test]
    fn two_by_two_values_by_hand() {
        // Digits [1, 0; 0, 0]. Optimal: from 0 push into a wall (stay 0.9, leave 0.1), from 1 and
        // 2 move towards 0 (0.8), from 3 towards 1 or 2. With g = 0.9 (by symmetry V2 = V1):
        //   V3 = g (0.9 V1 + 0.1 V3)             => V3 = 0.81 / 0.91 V1
        //   V1 = g (0.8 V0 + 0.1 V1 + 0.1 V3)    => V1 = 0.72 V0 / (1 - 0.09 - 0.09 * 0.81 / 0.91)
        //   V0 = 1 + g (0.9 V0 + 0.1 V1)          => V0 = 1 / (1 - 0.81 - 0.09 k), V1 = k V0
        let k = 0.72 / (1.0 - 0.09 - 0.09 * 0.81 / 0.91);
        let v0 = 1.0 / (1.0 - 0.81 - 0.09 * k);
        let expect = [v0, k * v0, k * v0, 0.81 / 0.91 * k * v0];
        let mdp = TabularMdp::gridworld(&grid(2, vec![1, 0, 0, 0]), 0.9);
        let r = [1.0, 0.0, 0.0, 0.0];
        let (v, sweeps) = mdp.value_iteration(&r, 1e-12, 10_000).unwrap();
        assert!(sweeps > 10);
        for (a, b) in v.iter().zip(expect) {
            assert!((a - b).abs() < 1e-9, "{v:?} vs {expect:?}");
        }
        let policy = mdp.greedy(&v);
        // Cell 0: up (into the wall, ties with left: the lowest wins); 1: left; 2: up; 3: up.
        assert_eq!(policy, vec![0, 3, 0, 0]);
        let exact = mdp.evaluate(&r, &Policy::Deterministic(policy));
        for (a, b) in exact.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12, "{exact:?}");
        }
    }

    /// Under the uniformly random policy every direction is taken with probability
    /// (0.8 + 0.1 + 0.1) / 4 = 1/4, so the transition matrix is symmetric (a move off the grid
    /// stays put) and hence doubly stochastic: 1^T P = 1^T, so
    /// mean_s V^rand(s) = 1^T (I - g P)^-1 r / n = mean(r) / (1 - g), exactly. With V* <=
    /// max(r) / (1 - g), the paper's score of the random policy is at least mean(r) / max(r),
    /// 1/2 in expectation for digits drawn uniformly from 0..=k.
    #[test]
    fn random_policy_mean_value_is_the_mean_reward_over_one_minus_gamma() {
        let mut rng = ddt_learn::rng::Rng::new(7);
        for (size, k) in [(2, 1u8), (5, 3), (10, 9)] {
            let digits: Vec<u8> = (0..size * size)
                .map(|_| rng.below(usize::from(k) + 1) as u8)
                .collect();
            let r: Vec<f64> = digits.iter().map(|&d| f64::from(d)).collect();
            let mdp = TabularMdp::gridworld(&grid(size, digits), 0.9);
            let n = r.len() as f64;
            let mean_r = r.iter().sum::<f64>() / n;
            let v_rand = mdp.evaluate(&r, &Policy::UniformRandom);
            let mean_rand = v_rand.iter().sum::<f64>() / n;
            assert!(
                (mean_rand - mean_r / 0.1).abs() < 1e-9 * mean_r.max(1.0),
                "{size}x{size}: {mean_rand} vs {}",
                mean_r / 0.1
            );
            let (v_star, _) = mdp.value_iteration(&r, 1e-12, 100_000).unwrap();
            let optimal = mdp.evaluate(&r, &Policy::Deterministic(mdp.greedy(&v_star)));
            let mean_star = optimal.iter().sum::<f64>() / n;
            let max_r = r.iter().copied().fold(0.0, f64::max);
            assert!(mean_star <= max_r / 0.1 + 1e-9);
            assert!(mean_rand / mean_star >= mean_r / max_r - 1e-12);
        }
    }

    #[test]
    fn unconverged_iteration_is_an_error() {
        let mdp = TabularMdp::gridworld(&grid(2, vec![1, 0, 0, 0]), 0.9);
        let err = mdp
            .value_iteration(&[1.0, 0.0, 0.0, 0.0], 1e-12, 3)
            .unwrap_err();
        assert!(err.to_string().contains("within 3 sweeps"), "{err}");
        assert!(mdp.value_iteration(&[1.0], 1e-6, 10).is_err());
    }
}
