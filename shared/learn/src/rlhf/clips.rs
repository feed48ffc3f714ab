//! The agent's episodes cut into clips of a fixed length, and the candidate pairs a round's
//! queries are chosen from, as a label pool (a dataset file whose pairs are not yet answered).

use crate::dataset::{
    DatasetMeta, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split,
};
use crate::error::LearnError;
use crate::rng::Rng;

/// The label a pool's unanswered pairs carry (the file format needs one; nothing trains on it).
pub const UNANSWERED: f32 = 0.5;

/// One episode the agent played.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// [T * D] the observation of each state, row after row.
    pub observations: Vec<f32>,
    /// [T] the true reward of each state (the environment's).
    pub rewards: Vec<f32>,
}

/// Clips of `len` states, cut back to back from the start of each episode (a shorter tail is
/// dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSet {
    /// Values per observation.
    pub row_len: usize,
    /// States per clip.
    pub len: usize,
    /// [N * len * row_len] observations.
    pub observations: Vec<f32>,
    /// [N * len] true rewards.
    pub rewards: Vec<f32>,
}

impl ClipSet {
    /// The clips of `episodes`, each observation `row_len` values.
    pub fn cut(episodes: &[Episode], row_len: usize, len: usize) -> Result<Self, LearnError> {
        if len == 0 || row_len == 0 {
            return Err(LearnError::config(
                "clip length and observation size",
                ">= 1",
                format!("{len} and {row_len}"),
            ));
        }
        let mut set = Self {
            row_len,
            len,
            observations: Vec::new(),
            rewards: Vec::new(),
        };
        for (i, e) in episodes.iter().enumerate() {
            if e.observations.len() != e.rewards.len() * row_len {
                return Err(LearnError::input(
                    format!("episode {i}"),
                    format!("{row_len} observation values per reward"),
                    format!(
                        "{} values for {} rewards",
                        e.observations.len(),
                        e.rewards.len()
                    ),
                ));
            }
            for c in 0..e.rewards.len() / len {
                set.observations
                    .extend_from_slice(&e.observations[c * len * row_len..(c + 1) * len * row_len]);
                set.rewards
                    .extend_from_slice(&e.rewards[c * len..(c + 1) * len]);
            }
        }
        Ok(set)
    }

    /// Number of clips.
    pub fn len(&self) -> usize {
        self.rewards.len() / self.len
    }

    /// No clips.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Clip `i`'s true rewards.
    pub fn rewards_of(&self, i: usize) -> &[f32] {
        &self.rewards[i * self.len..(i + 1) * self.len]
    }

    /// Distinct pairs of clips that can be drawn: n (n - 1) / 2.
    pub fn distinct_pairs(&self) -> usize {
        let n = self.len();
        n * n.saturating_sub(1) / 2
    }

    /// `count` distinct pairs of different clips, uniformly (each pair's order random), or an
    /// error naming `wanted` (the labels asked for) when there are fewer than `wanted` pairs.
    pub fn candidate_pairs(
        &self,
        count: usize,
        wanted: usize,
        rng: &mut Rng,
    ) -> Result<Vec<(usize, usize)>, LearnError> {
        let available = self.distinct_pairs();
        if wanted > available {
            return Err(LearnError::config(
                "labels per round",
                format!(
                    "at most the {available} distinct pairs of this round's {} clips of {} states",
                    self.len(),
                    self.len
                ),
                wanted,
            ));
        }
        let count = count.min(available);
        let n = self.len();
        let mut seen = std::collections::HashSet::with_capacity(count);
        let mut pairs = Vec::with_capacity(count);
        // Rejection while the draws are sparse; every pair enumerated and shuffled when dense.
        if count * 4 < available {
            while pairs.len() < count {
                let (a, b) = (rng.below(n), rng.below(n));
                if a != b && seen.insert((a.min(b), a.max(b))) {
                    pairs.push((a, b));
                }
            }
        } else {
            let mut all: Vec<(usize, usize)> = (0..n)
                .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
                .collect();
            rng.shuffle(&mut all);
            all.truncate(count);
            for (a, b) in all {
                pairs.push(if rng.bernoulli(0.5) { (b, a) } else { (a, b) });
            }
        }
        Ok(pairs)
    }

    /// The pool of `pairs` (clip indices): one snippet per clip used (its true return the clip's
    /// summed reward), every pair [`UNANSWERED`] and a training pair, with `meta`; and per
    /// snippet of the pool, its clip.
    pub fn pool(
        &self,
        pairs: &[(usize, usize)],
        meta: DatasetMeta,
    ) -> Result<(PreferenceDataset, Vec<usize>), LearnError> {
        let mut observations = ObservationStore::new_f32(vec![self.row_len]);
        let mut snippet_of_clip = std::collections::HashMap::new();
        let (mut snippets, mut clips, mut steps) = (Vec::new(), Vec::new(), Vec::new());
        let mut snippet = |clip: usize, obs: &mut ObservationStore| -> Result<usize, LearnError> {
            if let Some(&s) = snippet_of_clip.get(&clip) {
                return Ok(s);
            }
            let offset = steps.len();
            for k in 0..self.len {
                let row = (clip * self.len + k) * self.row_len;
                steps.push(obs.push_f32(&self.observations[row..row + self.row_len])?);
            }
            snippets.push(SnippetRecord {
                offset,
                len: self.len,
                true_return: self.rewards_of(clip).iter().sum(),
            });
            clips.push(clip);
            snippet_of_clip.insert(clip, snippets.len() - 1);
            Ok(snippets.len() - 1)
        };
        let mut records = Vec::with_capacity(pairs.len());
        for &(a, b) in pairs {
            let (a, b) = (
                snippet(a, &mut observations)?,
                snippet(b, &mut observations)?,
            );
            records.push(PairRecord {
                a,
                b,
                label: UNANSWERED,
                split: Split::Train,
            });
        }
        let pool = PreferenceDataset {
            observations,
            steps,
            snippets,
            pairs: records,
            observation_classes: None,
            meta,
        };
        Ok((pool, clips))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(t: usize, first: f32) -> Episode {
        Episode {
            observations: (0..t * 2).map(|v| first + v as f32).collect(),
            rewards: (0..t).map(|k| (k % 2) as f32).collect(),
        }
    }

    #[test]
    fn clips_are_cut_back_to_back_and_tails_dropped() {
        let set = ClipSet::cut(&[episode(7, 0.0), episode(3, 100.0)], 2, 3).unwrap();
        // 7 states -> clips [0, 3) and [3, 6); 3 states -> one clip.
        assert_eq!(set.len(), 3);
        assert_eq!(&set.observations[..6], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(&set.observations[6..12], &[6.0, 7.0, 8.0, 9.0, 10.0, 11.0]);
        assert_eq!(
            &set.observations[12..18],
            &[100.0, 101.0, 102.0, 103.0, 104.0, 105.0]
        );
        assert_eq!(set.rewards_of(1), &[1.0, 0.0, 1.0]);
        assert!(ClipSet::cut(
            &[Episode {
                observations: vec![0.0; 3],
                rewards: vec![0.0; 2]
            }],
            2,
            1
        )
        .is_err());
    }

    #[test]
    fn candidate_pairs_are_distinct_and_bounded() {
        let set = ClipSet::cut(&[episode(30, 0.0)], 2, 3).unwrap();
        assert_eq!(set.distinct_pairs(), 45);
        for count in [5, 30, 45, 100] {
            let pairs = set
                .candidate_pairs(count, 5, &mut Rng::new(count as u64))
                .unwrap();
            assert_eq!(pairs.len(), count.min(45));
            let mut keys: Vec<_> = pairs.iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
            assert!(pairs.iter().all(|&(a, b)| a != b && a < 10 && b < 10));
            keys.sort();
            keys.dedup();
            assert_eq!(keys.len(), pairs.len());
        }
        let err = set
            .candidate_pairs(100, 46, &mut Rng::new(0))
            .unwrap_err()
            .to_string();
        assert!(err.contains("at most the 45 distinct pairs"), "{err}");
    }

    #[test]
    fn a_pool_holds_each_clip_once_with_its_return() {
        let set = ClipSet::cut(&[episode(9, 0.0)], 2, 3).unwrap();
        let (pool, clips) = set
            .pool(
                &[(2, 0), (0, 1)],
                DatasetMeta::new("toy", "test", None, "none"),
            )
            .unwrap();
        assert_eq!(clips, vec![2, 0, 1]);
        assert_eq!(pool.snippets.len(), 3);
        assert_eq!(pool.pairs[1].a, 1);
        // Clip 2's rewards are (0, 1, 0) (steps 6, 7, 8): return 1; its first state is row 6.
        assert_eq!(pool.snippets[0].true_return, 1.0);
        assert_eq!(pool.observations.row(pool.steps[0]), vec![12.0, 13.0]);
        pool.validate(std::path::Path::new("pool")).unwrap();
    }
}
