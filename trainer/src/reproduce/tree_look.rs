//! What the appendix comparisons read off an MNIST tree, on the held-out images of its task:
//! the leaves (distributions, argmax values), which leaf each digit's images reach, and how
//! smooth each node's pixel heatmap is. The paper judges these by eye; these are the numbers
//! behind a side-by-side reading.

use ddt_core::RewardTree;
use ddt_learn::classify::{gather_labelled, labelled_split};
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::train_config::model_features;

use crate::error::TrainerError;

/// A tree as the appendix compares it.
#[derive(Debug, Clone)]
pub(super) struct TreeLook {
    /// Per leaf: its distribution Q_l over the leaf's classes.
    pub leaf_distributions: Vec<Vec<f32>>,
    /// Per leaf: its argmax reward (CRL: the most probable class's value; IL: its value).
    pub leaf_values: Vec<f32>,
    /// [digit][leaf]: held-out images of the digit whose argmax leaf is the leaf.
    pub digit_leaf: Vec<Vec<usize>>,
    /// Per node: the neighbour correlation of its pixel heatmap (1: smooth strokes, 0: speckle).
    pub smoothness: Vec<f64>,
    /// Per node: its heatmap, flattened.
    heatmaps: Vec<Vec<f32>>,
}

/// Pearson's correlation of paired values (0 when either side is constant).
fn pearson(pairs: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
    let n = pairs.clone().count().max(1) as f64;
    let (ma, mb) = pairs
        .clone()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}

/// The correlation of a [C, H, W] map with itself shifted one pixel right and one down.
///
/// # Shapes
/// - `map`: [C, H, W]
fn neighbour_correlation(map: &ndarray::Array3<f32>) -> f64 {
    let (c, h, w) = map.dim();
    let right = (0..c).flat_map(move |k| {
        (0..h).flat_map(move |i| (0..w.saturating_sub(1)).map(move |j| ((k, i, j), (k, i, j + 1))))
    });
    let down = (0..c).flat_map(move |k| {
        (0..h.saturating_sub(1)).flat_map(move |i| (0..w).map(move |j| ((k, i, j), (k, i + 1, j))))
    });
    pearson(
        right
            .chain(down)
            .map(|(a, b)| (f64::from(map[a]), f64::from(map[b]))),
    )
}

/// Looks at `tree` on the held-out (validation) images of `dataset`, which must carry each
/// image's digit.
pub(super) fn look(
    tree: &RewardTree,
    dataset: &PreferenceDataset,
) -> Result<TreeLook, TrainerError> {
    let rows = labelled_split(dataset)?;
    let held_out = gather_labelled(dataset, &rows.validation, &model_features(dataset))?;
    let out = tree
        .forward_batch(held_out.states.view())
        .map_err(|e| TrainerError::input("held-out images", "the tree's input", e))?;
    let mut digit_leaf = vec![vec![0usize; tree.n_leaves()]; rows.classes];
    for (&leaf, &digit) in out
        .argmax_leaf
        .iter()
        .zip(held_out.classes.as_deref().unwrap_or_default())
    {
        digit_leaf[usize::from(digit)][leaf] += 1;
    }
    let maps = tree
        .pixel_heatmaps()
        .map_err(|e| TrainerError::input("tree", "an image tree", e))?;
    Ok(TreeLook {
        leaf_distributions: tree.leaf_distributions().to_vec(),
        leaf_values: tree.leaf_argmax_rewards().to_vec(),
        digit_leaf,
        smoothness: maps
            .iter()
            .map(|m| neighbour_correlation(&m.values))
            .collect(),
        heatmaps: maps
            .iter()
            .map(|m| m.values.iter().copied().collect())
            .collect(),
    })
}

impl TreeLook {
    /// Per node (heap order): |Pearson r| between this tree's heatmap and `other`'s (a node
    /// that routes the same images the other way has the negated map).
    pub(super) fn heatmap_agreement(&self, other: &TreeLook) -> Vec<f64> {
        self.heatmaps
            .iter()
            .zip(&other.heatmaps)
            .map(|(a, b)| {
                pearson(a.iter().zip(b).map(|(&x, &y)| (f64::from(x), f64::from(y)))).abs()
            })
            .collect()
    }

    /// Mean |Pearson r| between the heatmaps of this tree's nodes, over every pair of nodes:
    /// near 1 when the nodes all look at the same feature.
    pub(super) fn node_similarity(&self) -> f64 {
        let n = self.heatmaps.len();
        let pairs: Vec<f64> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (a, b) = (&self.heatmaps[i], &self.heatmaps[j]);
                pearson(a.iter().zip(b).map(|(&x, &y)| (f64::from(x), f64::from(y)))).abs()
            })
            .collect();
        pairs.iter().sum::<f64>() / pairs.len().max(1) as f64
    }

    /// Per leaf: the share of the held-out images whose argmax leaf it is.
    pub(super) fn leaf_shares(&self) -> Vec<f64> {
        let total: usize = self.digit_leaf.iter().flatten().sum();
        (0..self.leaf_values.len())
            .map(|l| {
                self.digit_leaf.iter().map(|c| c[l]).sum::<usize>() as f64 / total.max(1) as f64
            })
            .collect()
    }

    /// Mean heatmap smoothness over the nodes.
    pub(super) fn mean_smoothness(&self) -> f64 {
        self.smoothness.iter().sum::<f64>() / self.smoothness.len().max(1) as f64
    }

    /// Distinct leaves that are the most common argmax leaf of some digit: 4 when each of
    /// MNIST 0-3's digits has a leaf of its own, 1 when one leaf takes every digit.
    pub(super) fn digit_leaves(&self) -> usize {
        let mut leaves: Vec<usize> = self.digit_leaf.iter().map(|c| majority(c).0).collect();
        leaves.sort_unstable();
        leaves.dedup();
        leaves.len()
    }

    /// "0 -> leaf 3 (91%), 1 -> ...": each digit's most common argmax leaf and its share.
    pub(super) fn digit_routes(&self) -> String {
        self.digit_leaf
            .iter()
            .enumerate()
            .map(|(d, counts)| {
                let (leaf, share) = majority(counts);
                format!("{d} → leaf {leaf} ({:.0}%)", 100.0 * share)
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// How many different argmax values the leaves take (2 for the paper's CRL (0, 0, 3, 3)).
    pub(super) fn distinct_leaf_values(&self) -> usize {
        let mut v: Vec<i64> = self
            .leaf_values
            .iter()
            .map(|x| (x * 100.0).round() as i64)
            .collect();
        v.sort_unstable();
        v.dedup();
        v.len()
    }

    /// The leaves' argmax values, "(0, 0, 3, 3)".
    pub(super) fn leaf_value_list(&self) -> String {
        let v: Vec<String> = self.leaf_values.iter().map(|v| format!("{v:.2}")).collect();
        format!("({})", v.join(", "))
    }
}

/// The index of the largest count (lowest on ties) and its share of the total.
fn majority(counts: &[usize]) -> (usize, f64) {
    let (best, n) = counts.iter().enumerate().fold(
        (0, 0),
        |(bi, bn), (i, &n)| if n > bn { (i, n) } else { (bi, bn) },
    );
    (best, n as f64 / counts.iter().sum::<usize>().max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::{majority, neighbour_correlation, pearson};

    #[test]
    fn pearson_of_a_line_and_of_a_constant() {
        let line = (0..5).map(|x| (f64::from(x), 2.0 * f64::from(x) + 1.0));
        assert!((pearson(line) - 1.0).abs() < 1e-12);
        let flat = (0..5).map(|x| (f64::from(x), 3.0));
        assert_eq!(pearson(flat), 0.0);
    }

    #[test]
    fn a_checkerboard_is_speckle_and_a_ramp_is_smooth() {
        let board = ndarray::Array3::from_shape_fn((1, 6, 6), |(_, i, j)| ((i + j) % 2) as f32);
        assert!((neighbour_correlation(&board) + 1.0).abs() < 1e-12);
        let ramp = ndarray::Array3::from_shape_fn((1, 6, 6), |(_, i, j)| (i + j) as f32);
        assert!(neighbour_correlation(&ramp) > 0.8);
    }

    #[test]
    fn majority_takes_the_lowest_of_equal_counts() {
        assert_eq!(majority(&[1, 5, 5, 0]), (1, 5.0 / 11.0));
        assert_eq!(majority(&[0, 0]), (0, 0.0));
    }
}
