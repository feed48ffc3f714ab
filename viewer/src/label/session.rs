//! A labelling session over one pool (a dataset file): which pair is shown and on which sides,
//! the answers, the skip queue, undo, and the progress line. Pure and serialisable: the page
//! stores it after every answer (keyed by the pool file's fingerprint) and a reload resumes it.
//!
//! Pairs are the pool's training pairs (its validation pairs, when it has synthetic labels, are
//! what the "answers" switch scores the tree on). The first [`FIRST_RANDOM`] pairs are drawn
//! at random, then by the session's strategy ([`ddt_learn::query`], the code
//! `ddt-train label simulate` runs); every [`HOLD_OUT_EVERY`]th answer is held out from
//! training and picks the tree's best epoch. Since those answers choose the tree, its agreement
//! with them leans optimistic; the unbiased number is the *foresight*: with every answer the
//! session records what the tree on screen predicted for that pair, a tree that had not seen
//! the answer and was not chosen by it ([`Progress::foresight`]).

use std::collections::HashSet;

use ddt_learn::dataset::human::{is_held_out, HumanLabel};
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::pairs::StateRewards;
use ddt_learn::query::{next_queries, QueryStrategy};
use ddt_learn::rng::Rng;
use ddt_learn::LearnError;
use serde::{Deserialize, Serialize};

/// Answers before the strategy applies (there is no tree to be uncertain about before them).
pub const FIRST_RANDOM: usize = 10;
pub use ddt_learn::dataset::human::HOLD_OUT_EVERY;

/// What the person said about the pair on screen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// The left snippet is better.
    Left,
    /// The right snippet is better.
    Right,
    /// Equally good (stored as 0.5).
    Equal,
}

/// The pair on screen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shown {
    /// Its index in the pool.
    pub pair: usize,
    /// The pair's second snippet (`b`) is on the left.
    pub swapped: bool,
}

impl Shown {
    /// (left, right) snippet indices of the pool.
    pub fn sides(self, pool: &PreferenceDataset) -> (usize, usize) {
        let p = pool.pairs[self.pair];
        if self.swapped {
            (p.b, p.a)
        } else {
            (p.a, p.b)
        }
    }
}

/// The progress line's numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Answers.
    pub labelled: usize,
    /// Of which held out.
    pub held_out: usize,
    /// Pairs waiting in the skip queue.
    pub skipped: usize,
    /// Answers "left is better".
    pub left: usize,
    /// Answers "equally good".
    pub ties: usize,
    /// Pairs still to label (not answered, not skipped).
    pub remaining: usize,
    /// Answers per minute between the first and the last (None before two).
    pub per_minute: Option<f64>,
    /// (agreed, predicted): of the decided answers (not "equally good") given while a tree was
    /// on screen, how many that tree predicted, before training on them.
    pub foresight: (usize, usize),
}

impl Progress {
    /// The foresight in percent, once any decided answer had a prediction.
    pub fn foresight_percent(&self) -> Option<f64> {
        let (agreed, n) = self.foresight;
        (n > 0).then(|| 100.0 * agreed as f64 / n as f64)
    }
}

/// One person's labelling of one pool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelSession {
    /// The pool file's fingerprint (`sha256:...`).
    pub fingerprint: String,
    /// The pool's file name.
    pub source_name: String,
    /// Seeds the draws (pairs and sides), so a resumed session continues the same sequence.
    pub seed: u64,
    /// Draws so far.
    pub draws: u64,
    /// How pairs are chosen after the first [`FIRST_RANDOM`].
    pub strategy: QueryStrategy,
    /// The answers, in order.
    pub labels: Vec<HumanLabel>,
    /// Per answer, the tree on screen's P(b better) for its pair when it was given (`None`: no
    /// tree yet). Sessions stored before this field read as no predictions.
    #[serde(default)]
    pub predicted: Vec<Option<f32>>,
    /// Skipped pairs, asked again when every other pair is answered.
    pub skipped: Vec<usize>,
    /// The pair on screen.
    pub current: Option<Shown>,
}

impl LabelSession {
    /// A fresh session over a pool with fingerprint `fingerprint`.
    pub fn new(fingerprint: &str, source_name: &str, seed: u64) -> Self {
        Self {
            fingerprint: fingerprint.into(),
            source_name: source_name.into(),
            seed,
            draws: 0,
            strategy: QueryStrategy::Uncertain,
            labels: Vec::new(),
            predicted: Vec::new(),
            skipped: Vec::new(),
            current: None,
        }
    }

    /// Checks a stored session against its pool: every pair index in range; `None` if not (a
    /// stored session is outside data, so a bad one starts a new session, not a panic).
    pub fn checked(mut self, pool: &PreferenceDataset) -> Option<Self> {
        // An older session has no predictions: none for each of its answers.
        if self.predicted.is_empty() {
            self.predicted = vec![None; self.labels.len()];
        }
        let n = pool.pairs.len();
        let ok = self
            .labels
            .iter()
            .all(|l| l.pair < n && (0.0..=1.0).contains(&l.label))
            && self.skipped.iter().all(|&p| p < n)
            && self.current.is_none_or(|c| c.pair < n)
            && self.predicted.len() == self.labels.len()
            && self
                .predicted
                .iter()
                .flatten()
                .all(|p| (0.0..=1.0).contains(p));
        ok.then_some(self)
    }

    /// The pool pairs a person labels: its training pairs.
    pub fn labellable(pool: &PreferenceDataset) -> Vec<usize> {
        pool.pair_indices(Split::Train)
    }

    /// The pair on screen, drawing the next one if none is: an unanswered, unskipped pair by
    /// the strategy (random for the first answers, or without `model`), else the oldest
    /// skipped one; `None` when every pair is answered.
    pub fn next(
        &mut self,
        pool: &PreferenceDataset,
        model: Option<&dyn StateRewards>,
        features: &[usize],
    ) -> Result<Option<Shown>, LearnError> {
        if self.current.is_some() {
            return Ok(self.current);
        }
        let answered: HashSet<usize> = self.labels.iter().map(|l| l.pair).collect();
        let skipped: HashSet<usize> = self.skipped.iter().copied().collect();
        let open: Vec<usize> = Self::labellable(pool)
            .into_iter()
            .filter(|p| !answered.contains(p) && !skipped.contains(p))
            .collect();
        let mut rng = Rng::new(self.seed).fork(self.draws);
        self.draws += 1;
        let pair = if open.is_empty() {
            if self.skipped.is_empty() {
                return Ok(None);
            }
            self.skipped.remove(0)
        } else {
            let strategy = if self.labels.len() < FIRST_RANDOM {
                QueryStrategy::Random
            } else {
                self.strategy
            };
            let picked = next_queries(strategy, &open, 1, model, pool, features, &mut rng)?;
            picked[0]
        };
        self.current = Some(Shown {
            pair,
            swapped: rng.bernoulli(0.5),
        });
        Ok(self.current)
    }

    /// Records `choice` about the pair on screen (none: nothing happens) at `now_ms`, with
    /// `predicted`, the tree on screen's P(b better) for it ([`predicted_preference`]).
    pub fn answer(
        &mut self,
        choice: Choice,
        now_ms: f64,
        predicted: Option<f32>,
    ) -> Option<HumanLabel> {
        let shown = self.current.take()?;
        // Labels say P(b better); b is on the right unless swapped.
        let label = match (choice, shown.swapped) {
            (Choice::Equal, _) => 0.5,
            (Choice::Right, false) | (Choice::Left, true) => 1.0,
            (Choice::Left, false) | (Choice::Right, true) => 0.0,
        };
        let label = HumanLabel {
            pair: shown.pair,
            label,
            swapped: shown.swapped,
            held_out: is_held_out(self.labels.len()),
            at_ms: now_ms,
        };
        self.labels.push(label);
        self.predicted.push(predicted);
        Some(label)
    }

    /// Puts the pair on screen at the back of the skip queue.
    pub fn skip(&mut self) {
        if let Some(s) = self.current.take() {
            self.skipped.push(s.pair);
        }
    }

    /// Takes back the last answer: its pair is shown again, on the same sides (the pair that
    /// was on screen goes back among the unanswered).
    pub fn undo(&mut self) -> Option<HumanLabel> {
        let last = self.labels.pop()?;
        self.predicted.pop();
        self.current = Some(Shown {
            pair: last.pair,
            swapped: last.swapped,
        });
        Some(last)
    }

    /// The numbers of the progress line.
    pub fn progress(&self, pool: &PreferenceDataset) -> Progress {
        let left = self
            .labels
            .iter()
            .filter(|l| l.label == if l.swapped { 1.0 } else { 0.0 })
            .count();
        let per_minute = match (self.labels.first(), self.labels.last()) {
            (Some(a), Some(b)) if self.labels.len() >= 2 && b.at_ms > a.at_ms => {
                Some((self.labels.len() - 1) as f64 / ((b.at_ms - a.at_ms) / 60_000.0))
            }
            _ => None,
        };
        let total = Self::labellable(pool).len();
        Progress {
            labelled: self.labels.len(),
            held_out: self.labels.iter().filter(|l| l.held_out).count(),
            skipped: self.skipped.len(),
            left,
            ties: self.labels.iter().filter(|l| l.label == 0.5).count(),
            remaining: total.saturating_sub(self.labels.len() + self.skipped.len()),
            per_minute,
            foresight: self.foresight(),
        }
    }

    /// (agreed, predicted) over the decided answers that had a prediction: agreed when the
    /// prediction is on the answer's side of 0.5.
    fn foresight(&self) -> (usize, usize) {
        self.labels
            .iter()
            .zip(&self.predicted)
            .filter_map(|(l, p)| Some((l.label, (*p)?)))
            .filter(|&(label, _)| label != 0.5)
            .fold((0, 0), |(agreed, n), (label, p)| {
                let right = (p > 0.5) == (label == 1.0) && p != 0.5;
                (agreed + usize::from(right), n + 1)
            })
    }
}

/// `model`'s P(b better) for pool pair `pair`: the logistic of the difference of the two
/// snippets' summed rewards (Bradley-Terry, as training scores pairs).
pub fn predicted_preference(
    model: &dyn StateRewards,
    pool: &PreferenceDataset,
    features: &[usize],
    pair: usize,
) -> Result<f32, LearnError> {
    let p = pool.pairs[pair];
    let mut sums = [0.0f64; 2];
    for (sum, snippet) in sums.iter_mut().zip([p.a, p.b]) {
        let steps = pool.snippet_steps(snippet);
        let mut rows = ndarray::Array2::<f32>::zeros((steps.len(), features.len()));
        for (mut row, &t) in rows.rows_mut().into_iter().zip(steps) {
            let obs = pool.observations.row(t);
            for (v, &j) in row.iter_mut().zip(features) {
                *v = obs[j];
            }
        }
        let (soft, _) = model.rewards(rows.view())?;
        *sum = soft.iter().map(|&r| f64::from(r)).sum();
    }
    Ok((1.0 / (1.0 + (sums[0] - sums[1]).exp())) as f32)
}
