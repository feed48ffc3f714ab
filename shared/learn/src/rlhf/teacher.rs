//! Simulated teachers: B-Pref's six (Lee et al. 2021, arXiv 2111.03026, its `get_label`), who
//! answer a query from the two clips' per-step true rewards.
//!
//! For clips a and b of T steps with true rewards `r_a[k]`, `r_b[k]`, and the sums
//! `S_a = sum_k r_a[k]`, `S_b = sum_k r_b[k]`, in B-Pref's order:
//!
//! 1. **skip**: the query is dropped when `max(S_a, S_b) <= eps_skip * margin`;
//! 2. **equal**: it is a tie when `|S_a - S_b| < eps_equal * margin` (undiscounted sums);
//! 3. **myopic**: step k weighs `gamma^(T-1-k)` (the last step 1), `D_a = sum_k gamma^(T-1-k) r_a[k]`;
//! 4. **the label** P(b preferred): rational, 1 when `D_b > D_a`, 0 when `D_b < D_a`; or, with
//!    rationality `beta`, a draw of Bernoulli(`sigmoid(beta * (D_b - D_a))`) (Bradley-Terry, the
//!    softmax of `beta * (D_a, D_b)`);
//! 5. **mistake**: the label flipped (`1 - label`) with probability `eps_mistake`;
//! 6. the ties of step 2 written last, as 0.5.
//!
//! `margin` is the return scale: the mean true return of the agent's recent episodes scaled to
//! the clip's length (`mean return * T / episode length`), as B-Pref sets its thresholds.
//!
//! One deviation: where the discounted sums are exactly equal, the rational label here is 0.5;
//! B-Pref's `1 * (sum_1 < sum_2)` writes 0 ("a is better") for every exact tie, a bias towards
//! the first clip that CartPole, where many clips score the same, would turn into noise.

use serde::{Deserialize, Serialize};

use crate::error::LearnError;
use crate::rng::Rng;

/// Which of B-Pref's teachers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TeacherKind {
    /// Rational: the larger true return.
    Oracle,
    /// Bradley-Terry with rationality beta 1.
    Stochastic,
    /// The oracle's answer flipped with probability 0.1.
    Mistake,
    /// Discount 0.9 on earlier steps (later steps weigh more).
    Myopic,
    /// Queries whose returns are both at most 0.1 of the return scale are dropped.
    Skip,
    /// A tie when the returns differ by less than 0.1 of the return scale.
    Equal,
}

impl TeacherKind {
    /// Every kind, in B-Pref's table order.
    pub const ALL: [TeacherKind; 6] = [
        Self::Oracle,
        Self::Stochastic,
        Self::Mistake,
        Self::Myopic,
        Self::Skip,
        Self::Equal,
    ];

    /// The name files and flags use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Oracle => "oracle",
            Self::Stochastic => "stochastic",
            Self::Mistake => "mistake",
            Self::Myopic => "myopic",
            Self::Skip => "skip",
            Self::Equal => "equal",
        }
    }
}

/// A teacher's parameters (see the module docs for the formula).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Teacher {
    /// Bradley-Terry rationality; `None` answers rationally (B-Pref's beta = -1).
    pub beta: Option<f64>,
    /// Discount of earlier steps (1 = none).
    pub gamma: f64,
    /// Probability of flipping the label.
    pub eps_mistake: f64,
    /// Skip threshold, as a fraction of the return scale (0 = never skip).
    pub eps_skip: f64,
    /// Tie threshold, as a fraction of the return scale (0 = only exact ties).
    pub eps_equal: f64,
}

/// A teacher's answer to one query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answer {
    /// Dropped (the skip teacher); costs no label.
    Skipped,
    /// P(b preferred): 0, 1, or 0.5 for a tie.
    Label(f32),
}

impl Teacher {
    /// B-Pref's preset for `kind` (its README's defaults).
    pub fn preset(kind: TeacherKind) -> Self {
        let oracle = Self {
            beta: None,
            gamma: 1.0,
            eps_mistake: 0.0,
            eps_skip: 0.0,
            eps_equal: 0.0,
        };
        match kind {
            TeacherKind::Oracle => oracle,
            TeacherKind::Stochastic => Self {
                beta: Some(1.0),
                ..oracle
            },
            TeacherKind::Mistake => Self {
                eps_mistake: 0.1,
                ..oracle
            },
            TeacherKind::Myopic => Self {
                gamma: 0.9,
                ..oracle
            },
            TeacherKind::Skip => Self {
                eps_skip: 0.1,
                ..oracle
            },
            TeacherKind::Equal => Self {
                eps_equal: 0.1,
                ..oracle
            },
        }
    }

    /// Checks the parameters' ranges.
    pub fn check(&self) -> Result<(), LearnError> {
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        if self.beta.is_some_and(|b| !(b.is_finite() && b > 0.0)) {
            return Err(LearnError::config(
                "teacher beta",
                "a finite value > 0",
                format!("{:?}", self.beta),
            ));
        }
        for (what, v) in [
            ("teacher gamma", self.gamma),
            ("teacher eps_mistake", self.eps_mistake),
            ("teacher eps_skip", self.eps_skip),
            ("teacher eps_equal", self.eps_equal),
        ] {
            if !unit(v) {
                return Err(LearnError::config(what, "a value in [0, 1]", v));
            }
        }
        Ok(())
    }

    /// The answer to clips with per-step true rewards `a` and `b` (the same length), at return
    /// scale `margin`. Draws from `rng` only for the Bradley-Terry label and a possible mistake.
    pub fn answer(&self, a: &[f32], b: &[f32], margin: f64, rng: &mut Rng) -> Answer {
        let sum = |r: &[f32]| r.iter().map(|&v| f64::from(v)).sum::<f64>();
        let (sa, sb) = (sum(a), sum(b));
        if self.eps_skip > 0.0 && sa.max(sb) <= self.eps_skip * margin {
            return Answer::Skipped;
        }
        let tie = (sa - sb).abs() < self.eps_equal * margin;
        let discounted = |r: &[f32]| {
            let t = r.len();
            r.iter()
                .enumerate()
                .map(|(k, &v)| self.gamma.powi((t - 1 - k) as i32) * f64::from(v))
                .sum::<f64>()
        };
        let (da, db) = (discounted(a), discounted(b));
        let mut label = match self.beta {
            None if db > da => 1.0,
            None if db < da => 0.0,
            None => 0.5,
            Some(beta) => {
                let p = 1.0 / (1.0 + (-beta * (db - da)).exp());
                if rng.bernoulli(p) {
                    1.0
                } else {
                    0.0
                }
            }
        };
        if self.eps_mistake > 0.0 && rng.uniform() < self.eps_mistake {
            label = 1.0 - label;
        }
        Answer::Label(if tie { 0.5 } else { label })
    }
}

/// The return scale of B-Pref's thresholds: the mean of `episode_returns` (each over
/// `episode_len` steps) scaled to clips of `clip_len` steps; 0 without episodes.
pub fn return_scale(episode_returns: &[f64], episode_len: usize, clip_len: usize) -> f64 {
    if episode_returns.is_empty() || episode_len == 0 {
        return 0.0;
    }
    let mean = episode_returns.iter().sum::<f64>() / episode_returns.len() as f64;
    mean * clip_len as f64 / episode_len as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(kind: TeacherKind, a: &[f32], b: &[f32], margin: f64) -> Answer {
        Teacher::preset(kind).answer(a, b, margin, &mut Rng::new(1))
    }

    #[test]
    fn the_oracle_prefers_the_larger_return_and_ties_at_half() {
        assert_eq!(
            answer(TeacherKind::Oracle, &[1.0, 0.0], &[1.0, 1.0], 1.0),
            Answer::Label(1.0)
        );
        assert_eq!(
            answer(TeacherKind::Oracle, &[1.0, 1.0], &[0.0, 1.0], 1.0),
            Answer::Label(0.0)
        );
        assert_eq!(
            answer(TeacherKind::Oracle, &[1.0, 0.0], &[0.0, 1.0], 1.0),
            Answer::Label(0.5)
        );
    }

    #[test]
    fn the_myopic_teacher_weighs_the_last_steps_more() {
        // a = (1, 1, 0): 0.81 + 0.9 + 0 = 1.71; b = (0, 0, 1): 1. The oracle says a (2 > 1),
        // the myopic teacher too; but a = (1, 0, 0) -> 0.81 against b = (0, 0, 1) -> 1: b,
        // where the oracle sees a tie.
        assert_eq!(
            answer(TeacherKind::Myopic, &[1.0, 1.0, 0.0], &[0.0, 0.0, 1.0], 1.0),
            Answer::Label(0.0)
        );
        assert_eq!(
            answer(TeacherKind::Myopic, &[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0], 1.0),
            Answer::Label(1.0)
        );
        assert_eq!(
            answer(TeacherKind::Oracle, &[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0], 1.0),
            Answer::Label(0.5)
        );
    }

    #[test]
    fn skip_and_equal_thresholds_are_relative_to_the_return_scale() {
        // Margin 20: skip threshold 2, equal threshold 2.
        let (two, three) = ([1.0f32, 1.0], [1.0f32, 1.0, 1.0]);
        let pad = |v: &[f32]| {
            let mut x = v.to_vec();
            x.resize(3, 0.0);
            x
        };
        // max(2, 0) = 2 <= 2: skipped; max(3, 0) = 3 > 2: answered.
        assert_eq!(
            answer(TeacherKind::Skip, &pad(&two), &[0.0; 3], 20.0),
            Answer::Skipped
        );
        assert_eq!(
            answer(TeacherKind::Skip, &three, &[0.0; 3], 20.0),
            Answer::Label(0.0)
        );
        // |3 - 2| = 1 < 2: a tie; |3 - 0| = 3: the oracle's label.
        assert_eq!(
            answer(TeacherKind::Equal, &three, &pad(&two), 20.0),
            Answer::Label(0.5)
        );
        assert_eq!(
            answer(TeacherKind::Equal, &three, &[0.0; 3], 20.0),
            Answer::Label(0.0)
        );
        // At margin 5 the thresholds are 0.5: nothing skipped, no tie.
        assert_eq!(
            answer(TeacherKind::Skip, &pad(&two), &[0.0; 3], 5.0),
            Answer::Label(0.0)
        );
        assert_eq!(
            answer(TeacherKind::Equal, &three, &pad(&two), 5.0),
            Answer::Label(0.0)
        );
    }

    #[test]
    fn the_mistake_teacher_flips_with_its_probability_on_the_same_draws() {
        // The flip uses one uniform draw per answer: replaying the draws by hand gives the labels.
        let t = Teacher::preset(TeacherKind::Mistake);
        let (mut rng, mut replay) = (Rng::new(9), Rng::new(9));
        let mut flips = 0;
        for _ in 0..20_000 {
            let flipped = replay.uniform() < 0.1;
            let got = t.answer(&[0.0], &[1.0], 1.0, &mut rng);
            assert_eq!(got, Answer::Label(if flipped { 0.0 } else { 1.0 }));
            flips += usize::from(flipped);
        }
        // 2,000 expected; standard deviation sqrt(20000 * 0.09) = 42.4; 5 of them.
        assert!((flips as i64 - 2_000).abs() < 212, "{flips}");
    }

    #[test]
    fn the_stochastic_teacher_draws_bradley_terry_labels() {
        // Returns 1 and 2 at beta 1: b with sigmoid(1) = 0.7310586; the same draw replayed.
        let t = Teacher::preset(TeacherKind::Stochastic);
        let (mut rng, mut replay) = (Rng::new(4), Rng::new(4));
        for _ in 0..1_000 {
            let b = replay.uniform() < 0.731_058_578_630_004_9;
            let got = t.answer(&[1.0], &[2.0], 1.0, &mut rng);
            assert_eq!(got, Answer::Label(if b { 1.0 } else { 0.0 }));
        }
    }

    #[test]
    fn presets_match_b_prefs_table_and_bad_parameters_are_refused() {
        assert_eq!(Teacher::preset(TeacherKind::Stochastic).beta, Some(1.0));
        assert_eq!(Teacher::preset(TeacherKind::Myopic).gamma, 0.9);
        for k in TeacherKind::ALL {
            Teacher::preset(k).check().unwrap();
        }
        let bad = Teacher {
            eps_mistake: 1.5,
            ..Teacher::preset(TeacherKind::Oracle)
        };
        assert!(bad.check().unwrap_err().to_string().contains("eps_mistake"));
        assert_eq!(return_scale(&[150.0, 50.0], 200, 20), 10.0);
        assert_eq!(return_scale(&[], 200, 20), 0.0);
    }
}
