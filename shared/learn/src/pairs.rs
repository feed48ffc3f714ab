//! Pairs as training and evaluation see them: the states of a set of pairs gathered once
//! ([`PairStates`]), per-state rewards scored on them (ties count half; the tie rate is
//! reported), chunked so memory stays bounded ([`evaluate_rewards`]), and [`StateRewards`], what
//! every model that scores states implements.

use ddt_core::RewardTree;
use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use crate::dataset::PreferenceDataset;
use crate::error::LearnError;
use crate::loss::PairBatch;
use crate::parallel::map_on_threads;

/// Accuracy and loss of per-state rewards on a set of pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PairScores {
    /// Bradley-Terry loss (mean; `NaN` for argmax rewards, which are not probabilities).
    pub loss: f64,
    /// Fraction of decided pairs (label 0 or 1) ranked correctly; ties count half.
    pub accuracy: f64,
    /// Fraction of decided pairs ranked as ties.
    pub tie_rate: f64,
    /// Pairs counted.
    pub pairs: usize,
}

/// The states of a set of pairs, gathered once: the features, and which rows make each snippet.
pub struct PairStates {
    /// [M, features].
    pub states: Array2<f32>,
    /// Per pair: (rows of a, rows of b) as ranges of `states`.
    pub ranges: Vec<(std::ops::Range<usize>, std::ops::Range<usize>)>,
    /// Per pair: the label.
    pub labels: Vec<f32>,
    /// Per state: the regression target (distillation's regression objective), or `None` for
    /// the preference loss.
    pub targets: Option<Vec<f32>>,
    /// Per state: its class, for the classification objective (no pairs then:
    /// [`crate::classify::gather_labelled`]).
    pub classes: Option<Vec<u16>>,
}

impl PairStates {
    /// The batch as the gradients read it, borrowed from these states.
    pub fn as_batch(&self) -> PairBatch<'_> {
        PairBatch {
            states: self.states.view(),
            ranges: &self.ranges,
            labels: &self.labels,
            targets: self.targets.as_deref(),
            classes: self.classes.as_deref(),
        }
    }

    /// Gathers pairs `indices` of `dataset`, keeping `features` of each observation.
    pub fn gather(dataset: &PreferenceDataset, indices: &[usize], features: &[usize]) -> Self {
        let row = dataset.observations.row_len();
        let total: usize = indices
            .iter()
            .map(|&i| {
                dataset.snippets[dataset.pairs[i].a].len + dataset.snippets[dataset.pairs[i].b].len
            })
            .sum();
        let mut flat = Vec::with_capacity(total * features.len());
        let mut buf = vec![0.0; row];
        let mut ranges = Vec::with_capacity(indices.len());
        let mut at = 0;
        for &i in indices {
            let p = dataset.pairs[i];
            let mut span = |s: usize| {
                let start = at;
                for &r in dataset.snippet_steps(s) {
                    dataset.observations.row_into(r, &mut buf);
                    flat.extend(features.iter().map(|&j| buf[j]));
                    at += 1;
                }
                start..at
            };
            let a = span(p.a);
            let b = span(p.b);
            ranges.push((a, b));
        }
        let states = Array2::from_shape_vec((at, features.len()), flat)
            .unwrap_or_else(|_| Array2::zeros((0, features.len())));
        Self {
            states,
            ranges,
            labels: indices.iter().map(|&i| dataset.pairs[i].label).collect(),
            targets: None,
            classes: None,
        }
    }

    /// [`Self::gather`] with each state's regression target: `per_row[r]` for a state of
    /// observation row r (one target per observation row of `dataset`).
    pub fn gather_with_targets(
        dataset: &PreferenceDataset,
        indices: &[usize],
        features: &[usize],
        per_row: &[f32],
    ) -> Self {
        let mut states = Self::gather(dataset, indices, features);
        let rows = indices.iter().flat_map(|&i| {
            let p = dataset.pairs[i];
            [p.a, p.b]
        });
        states.targets = Some(
            rows.flat_map(|s| dataset.snippet_steps(s).iter().map(|&r| per_row[r]))
                .collect(),
        );
        states
    }

    /// Scores per-state rewards `r` ([M]) on these pairs (accuracy by [`order_credit`]).
    pub fn score(&self, r: &[f32], with_loss: bool) -> PairScores {
        score_pairs(&self.ranges, &self.labels, r, with_loss)
    }
}

/// The states of a set of pairs with each distinct observation row once: evaluation scores a
/// model with one forward per distinct observation (MNIST pairs reuse a few thousand digits).
pub struct DistinctPairStates {
    /// [D, features]: each distinct observation row of the pairs' snippets, in order of first
    /// use.
    pub rows: Array2<f32>,
    /// Per state of the pairs' snippets, pair by pair (a, then b): its row of `rows`.
    pub of_state: Vec<usize>,
    /// Per pair: (states of a, states of b) as ranges of `of_state`.
    pub ranges: Vec<(std::ops::Range<usize>, std::ops::Range<usize>)>,
    /// Per pair: the label.
    pub labels: Vec<f32>,
}

impl DistinctPairStates {
    /// Gathers pairs `indices` of `dataset`, keeping `features` of each distinct observation.
    pub fn gather(dataset: &PreferenceDataset, indices: &[usize], features: &[usize]) -> Self {
        let mut position = std::collections::HashMap::new();
        let (mut distinct, mut of_state) = (Vec::new(), Vec::new());
        let mut ranges = Vec::with_capacity(indices.len());
        for &i in indices {
            let p = dataset.pairs[i];
            let mut span = |s: usize| {
                let start = of_state.len();
                for &r in dataset.snippet_steps(s) {
                    let k = *position.entry(r).or_insert_with(|| {
                        distinct.push(r);
                        distinct.len() - 1
                    });
                    of_state.push(k);
                }
                start..of_state.len()
            };
            let a = span(p.a);
            let b = span(p.b);
            ranges.push((a, b));
        }
        let mut buf = vec![0.0; dataset.observations.row_len()];
        let mut flat = Vec::with_capacity(distinct.len() * features.len());
        for &r in &distinct {
            dataset.observations.row_into(r, &mut buf);
            flat.extend(features.iter().map(|&j| buf[j]));
        }
        Self {
            rows: Array2::from_shape_vec((distinct.len(), features.len()), flat)
                .unwrap_or_else(|_| Array2::zeros((0, features.len()))),
            of_state,
            ranges,
            labels: indices.iter().map(|&i| dataset.pairs[i].label).collect(),
        }
    }

    /// Scores per-row rewards `r` ([D], one per row of `rows`) on these pairs, as
    /// [`PairStates::score`] scores per-state ones.
    pub fn score(&self, r: &[f32], with_loss: bool) -> PairScores {
        let per_state: Vec<f32> = self.of_state.iter().map(|&k| r[k]).collect();
        score_pairs(&self.ranges, &self.labels, &per_state, with_loss)
    }
}

/// Scores per-state rewards `r` ([M]) on pairs whose snippets are `ranges` of `r`.
///
/// # Shapes
/// - `ranges`, `labels`: [B]; `r`: [M] -> scores
fn score_pairs(
    ranges: &[(std::ops::Range<usize>, std::ops::Range<usize>)],
    labels: &[f32],
    r: &[f32],
    with_loss: bool,
) -> PairScores {
    let (mut correct, mut ties, mut decided, mut loss) = (0.0f64, 0usize, 0usize, 0.0f64);
    for ((a, b), &label) in ranges.iter().zip(labels) {
        let ra: f64 = r[a.clone()].iter().map(|&v| f64::from(v)).sum();
        let rb: f64 = r[b.clone()].iter().map(|&v| f64::from(v)).sum();
        if with_loss {
            // -[y log sigma(rb - ra) + (1 - y) log sigma(ra - rb)], stably.
            let d = rb - ra;
            let log_sig = |x: f64| -((-x).max(0.0) + (-x.abs()).exp().ln_1p());
            loss -= f64::from(label) * log_sig(d) + (1.0 - f64::from(label)) * log_sig(-d);
        }
        if let Some(credit) = order_credit(ra, rb, label) {
            decided += 1;
            ties += usize::from(ra == rb);
            correct += credit;
        }
    }
    let n = labels.len().max(1) as f64;
    PairScores {
        loss: if with_loss { loss / n } else { f64::NAN },
        accuracy: correct / decided.max(1) as f64,
        tie_rate: ties as f64 / decided.max(1) as f64,
        pairs: labels.len(),
    }
}

/// A pair's accuracy credit when its snippets' summed rewards are `ra` and `rb`: `None` for a
/// soft label (only labels of exactly 0 or 1 are decided), 0.5 for a tie (exact), 1 when the
/// rewards order the pair as the label does, else 0.
pub fn order_credit(ra: f64, rb: f64, label: f32) -> Option<f64> {
    if label != 0.0 && label != 1.0 {
        return None;
    }
    Some(if ra == rb {
        0.5
    } else if (rb > ra) == (label == 1.0) {
        1.0
    } else {
        0.0
    })
}

/// Bytes of f32 states [`evaluate_rewards`] gathers at once (1024 pairs of two 10-image MNIST
/// snippets; 23 pairs of two 25-stack Atari snippets).
const EVAL_CHUNK_BYTES: usize = 64 << 20;

/// Per-state rewards of a model: the soft reward and, for trees, the argmax reward.
pub trait StateRewards: Send + Sync {
    /// Rewards of each row of `states` ([M, input_len]): (soft [M], argmax [M] for trees).
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError>;
}

impl StateRewards for RewardTree {
    /// Rows are split across the machine's cores (each row's result does not depend on the
    /// split: ddt-core evaluates states one by one).
    fn rewards(
        &self,
        states: ArrayView2<'_, f32>,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
        let threads = crate::parallel::threads();
        let rows = states.nrows();
        // A part is worth a thread from about a million weight reads (nodes x inputs per row):
        // a CartPole tree's few thousand validation rows, or PPO's per-step call, run inline
        // (spawning cost more than the work, most on a busy machine); MNIST and Atari batches
        // still split.
        let per_row = (self.n_nodes() * self.input_len()).max(1);
        let per = rows.div_ceil(threads).max((1 << 20) / per_row).max(1);
        let parts: Vec<std::ops::Range<usize>> = (0..rows)
            .step_by(per)
            .map(|s| s..(s + per).min(rows))
            .collect();
        let parts = map_on_threads(&parts, threads, |r| {
            self.forward_batch(states.slice(ndarray::s![r.clone(), ..]))
                .map_err(|e| LearnError::input("states", "states matching the tree's input", e))
        })?;
        let (mut soft, mut argmax) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
        for out in parts {
            soft.extend(out.soft_reward.iter());
            argmax.extend(out.argmax_reward.iter());
        }
        Ok((soft, Some(argmax)))
    }
}

/// Scores of a model on pairs `indices` of `dataset`: soft, and argmax for trees.
pub struct Evaluation {
    /// With the soft (or only) reward.
    pub soft: PairScores,
    /// With the argmax reward (trees only).
    pub argmax: Option<PairScores>,
}

/// Scores of `model` on pairs `indices`, gathered chunk by chunk so memory stays bounded however
/// many validation pairs there are.
pub fn evaluate_rewards(
    model: &dyn StateRewards,
    dataset: &PreferenceDataset,
    indices: &[usize],
    features: &[usize],
) -> Result<Evaluation, LearnError> {
    // Sums weighted by pair counts (loss) and decided-pair counts (accuracy, ties).
    let (mut soft, mut argmax) = (PairScores::default(), None::<PairScores>);
    let mut decided_total = 0.0;
    let add = |total: &mut PairScores, part: PairScores, decided: f64| {
        let n = total.pairs as f64;
        let m = part.pairs as f64;
        total.loss = if n + m > 0.0 {
            (total.loss * n + part.loss * m) / (n + m)
        } else {
            0.0
        };
        total.accuracy += part.accuracy * decided;
        total.tie_rate += part.tie_rate * decided;
        total.pairs += part.pairs;
    };
    // Chunk by the largest pair's size, so no chunk of states exceeds EVAL_CHUNK_BYTES.
    let largest_pair = indices
        .iter()
        .map(|&i| {
            let p = dataset.pairs[i];
            dataset.snippets[p.a].len + dataset.snippets[p.b].len
        })
        .max()
        .unwrap_or(1);
    let per_pair = (largest_pair * features.len() * 4).max(1);
    let chunk_pairs = (EVAL_CHUNK_BYTES / per_pair).max(1);
    for chunk in indices.chunks(chunk_pairs) {
        let states = DistinctPairStates::gather(dataset, chunk, features);
        let decided = states
            .labels
            .iter()
            .filter(|&&l| l == 0.0 || l == 1.0)
            .count() as f64;
        let (s, a) = model.rewards(states.rows.view())?;
        add(&mut soft, states.score(&s, true), decided);
        if let Some(a) = a {
            add(
                argmax.get_or_insert_with(PairScores::default),
                states.score(&a, false),
                decided,
            );
        }
        decided_total += decided;
    }
    for t in std::iter::once(&mut soft).chain(argmax.as_mut()) {
        t.accuracy /= decided_total.max(1.0);
        t.tie_rate /= decided_total.max(1.0);
    }
    if let Some(a) = argmax.as_mut() {
        a.loss = f64::NAN;
    }
    Ok(Evaluation { soft, argmax })
}

/// Soft- and argmax-reward scores of `tree` on pairs `indices` (ddt-core inference).
pub fn evaluate_pairs(
    tree: &RewardTree,
    dataset: &PreferenceDataset,
    indices: &[usize],
    features: &[usize],
) -> Result<(PairScores, PairScores), LearnError> {
    let e = evaluate_rewards(tree, dataset, indices, features)?;
    Ok((e.soft, e.argmax.unwrap_or_default()))
}
