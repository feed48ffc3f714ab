//! Leaf usage over a set of states: which leaves the argmax rule ever picks.
//!
//! The paper found leaves on its unpenalised Atari trees that no state reached; such dead
//! leaves are flagged here.

use ndarray::ArrayView2;

use crate::error::InputError;
use crate::tree::RewardTree;

/// How a set of states uses the leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct LeafUsage {
    /// Number of states.
    pub states: usize,
    /// Per leaf: number of states whose argmax leaf it is.
    pub argmax_count: Vec<usize>,
    /// Per leaf: mean path probability over the states.
    pub mean_path_probability: Vec<f64>,
}

impl LeafUsage {
    /// Leaves that are never the argmax leaf.
    pub fn dead_leaves(&self) -> Vec<usize> {
        (0..self.argmax_count.len())
            .filter(|&l| self.argmax_count[l] == 0)
            .collect()
    }

    /// Fraction of the states whose argmax leaf is `leaf` (0 for an empty set).
    pub fn argmax_fraction(&self, leaf: usize) -> f64 {
        if self.states == 0 {
            0.0
        } else {
            self.argmax_count.get(leaf).copied().unwrap_or(0) as f64 / self.states as f64
        }
    }
}

impl RewardTree {
    /// Leaf usage over a set of states.
    ///
    /// # Shapes
    /// - `states`: [N, input_len]
    pub fn leaf_usage(&self, states: ArrayView2<'_, f32>) -> Result<LeafUsage, InputError> {
        let out = self.forward_batch(states)?;
        let l = self.n_leaves();
        let mut argmax_count = vec![0; l];
        let mut sums = vec![0.0f64; l];
        for (row, &leaf) in out.path.outer_iter().zip(out.argmax_leaf.iter()) {
            argmax_count[leaf] += 1;
            for (s, &p) in sums.iter_mut().zip(row.iter()) {
                *s += f64::from(p);
            }
        }
        let n = out.path.nrows();
        let mean_path_probability = sums
            .into_iter()
            .map(|s| if n == 0 { 0.0 } else { s / n as f64 })
            .collect();
        Ok(LeafUsage {
            states: n,
            argmax_count,
            mean_path_probability,
        })
    }
}
