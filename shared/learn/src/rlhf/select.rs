//! Which of a round's candidate pairs the teacher is asked about: at random; the most uncertain
//! under the current tree (P(b preferred) nearest 1/2, the label tab's rule); or where an
//! ensemble of trees disagrees most (the largest standard deviation of its members' P(b
//! preferred), B-Pref's `disagreement` sampling).

use serde::{Deserialize, Serialize};

use crate::dataset::PreferenceDataset;
use crate::error::LearnError;
use crate::pairs::StateRewards;
use crate::query::preference_probabilities;
use crate::rng::Rng;

/// How a round's queries are chosen from its candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QueryRule {
    /// Uniformly.
    Random,
    /// P(b preferred) under the current tree nearest 1/2.
    Uncertain,
    /// The largest standard deviation of P(b preferred) over the ensemble.
    Disagreement,
}

impl QueryRule {
    /// The name files and flags use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Random => "random",
            Self::Uncertain => "uncertain",
            Self::Disagreement => "disagreement",
        }
    }
}

/// Population standard deviation of each column of `p` (rows: ensemble members).
pub fn member_spread(p: &[Vec<f64>]) -> Vec<f64> {
    let Some(first) = p.first() else {
        return Vec::new();
    };
    let k = p.len() as f64;
    (0..first.len())
        .map(|j| {
            let mean = p.iter().map(|m| m[j]).sum::<f64>() / k;
            (p.iter().map(|m| (m[j] - mean).powi(2)).sum::<f64>() / k).sqrt()
        })
        .collect()
}

/// `k` of `pool`'s pairs (indices, in the order picked) by `rule`. Random picks need no model;
/// without a tree (or ensemble) yet, the other rules pick at random too (the first round before
/// any label). Equal scores keep the candidates' order.
pub fn choose_queries(
    rule: QueryRule,
    pool: &PreferenceDataset,
    k: usize,
    tree: Option<&dyn StateRewards>,
    ensemble: &[&dyn StateRewards],
    features: &[usize],
    rng: &mut Rng,
) -> Result<Vec<usize>, LearnError> {
    let mut candidates: Vec<usize> = (0..pool.pairs.len()).collect();
    rng.shuffle(&mut candidates);
    let score: Vec<f64> = match (rule, tree) {
        (QueryRule::Uncertain, Some(tree)) => {
            preference_probabilities(tree, pool, &candidates, features)?
                .into_iter()
                .map(|p| -(p - 0.5).abs())
                .collect()
        }
        (QueryRule::Disagreement, _) if ensemble.len() >= 2 => {
            let p = ensemble
                .iter()
                .map(|m| preference_probabilities(*m, pool, &candidates, features))
                .collect::<Result<Vec<_>, _>>()?;
            member_spread(&p)
        }
        _ => {
            candidates.truncate(k);
            return Ok(candidates);
        }
    };
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    order.sort_by(|&i, &j| score[j].total_cmp(&score[i]).then(i.cmp(&j)));
    Ok(order.into_iter().take(k).map(|i| candidates[i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::DatasetMeta;
    use crate::rlhf::clips::{ClipSet, Episode};
    use ndarray::ArrayView2;

    /// A reward of `scale * x` on one-feature states.
    struct Linear(f32);

    impl StateRewards for Linear {
        fn rewards(
            &self,
            s: ArrayView2<'_, f32>,
        ) -> Result<(Vec<f32>, Option<Vec<f32>>), LearnError> {
            Ok((s.column(0).iter().map(|v| v * self.0).collect(), None))
        }
    }

    fn pool() -> PreferenceDataset {
        // Six one-state clips with values 0..6, every pair of them.
        let episode = Episode {
            observations: (0..6).map(|v| v as f32).collect(),
            rewards: vec![0.0; 6],
        };
        let set = ClipSet::cut(&[episode], 1, 1).unwrap();
        let pairs: Vec<(usize, usize)> = (0..6)
            .flat_map(|a| (a + 1..6).map(move |b| (a, b)))
            .collect();
        set.pool(&pairs, DatasetMeta::new("toy", "test", None, "none"))
            .unwrap()
            .0
    }

    #[test]
    fn disagreement_picks_what_a_brute_force_search_picks() {
        let pool = pool();
        let members: Vec<Linear> = vec![Linear(0.1), Linear(1.0), Linear(-0.5)];
        let ensemble: Vec<&dyn StateRewards> =
            members.iter().map(|m| m as &dyn StateRewards).collect();
        let picked = choose_queries(
            QueryRule::Disagreement,
            &pool,
            3,
            None,
            &ensemble,
            &[0],
            &mut Rng::new(3),
        )
        .unwrap();
        // By hand: for pair (a, b) member m says sigmoid(m * (b - a)); the spread is largest
        // where |b - a| is largest.
        let sigmoid = |z: f64| 1.0 / (1.0 + (-z).exp());
        let mut brute: Vec<(f64, usize)> = pool
            .pairs
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let d = (p.b as f64) - (p.a as f64);
                let ps: Vec<f64> = [0.1, 1.0, -0.5].iter().map(|m| sigmoid(m * d)).collect();
                let mean = ps.iter().sum::<f64>() / 3.0;
                (
                    (ps.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3.0).sqrt(),
                    i,
                )
            })
            .collect();
        brute.sort_by(|x, y| y.0.total_cmp(&x.0));
        // (0, 5) spreads most; then (0, 4) and (1, 5) equally: the set of the top 3.
        let mut top: Vec<usize> = brute[..3].iter().map(|&(_, i)| i).collect();
        let mut got = picked.clone();
        top.sort();
        got.sort();
        assert_eq!(got, top);
        assert_eq!(picked[0], brute[0].1);
    }

    #[test]
    fn uncertain_picks_the_nearest_even_odds_and_random_needs_no_model() {
        let pool = pool();
        let tree = Linear(1.0);
        let picked = choose_queries(
            QueryRule::Uncertain,
            &pool,
            5,
            Some(&tree),
            &[],
            &[0],
            &mut Rng::new(1),
        )
        .unwrap();
        // Adjacent clips (b - a = 1) are the five pairs nearest 1/2.
        assert!(
            picked
                .iter()
                .all(|&i| pool.pairs[i].b - pool.pairs[i].a == 1),
            "{picked:?}"
        );
        let random = choose_queries(
            QueryRule::Disagreement,
            &pool,
            4,
            None,
            &[],
            &[0],
            &mut Rng::new(1),
        )
        .unwrap();
        assert_eq!(random.len(), 4);
        // Members (0.2, 1.0) and (0.6, 1.0): spreads 0.2 and 0.
        let spread = member_spread(&[vec![0.2, 1.0], vec![0.6, 1.0]]);
        assert!(
            (spread[0] - 0.2).abs() < 1e-12 && spread[1] == 0.0,
            "{spread:?}"
        );
    }
}
