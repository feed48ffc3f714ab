//! What a CartPole loop run is asked to do ([`LoopRunConfig`], its `config.json`): where the
//! agent starts, who teaches, how queries are chosen, the label budgets, the round sizes, the
//! initial pool and the agent's PPO settings.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::env::cartpole::StartDistribution;
use crate::error::TrainerError;
use crate::rl::ppo::PpoConfig;
use ddt_learn::rlhf::select::QueryRule;
use ddt_learn::rlhf::teacher::TeacherKind;

/// Who answers a round's queries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TeacherChoice {
    /// One of B-Pref's simulated teachers (with its preset), on the environment's true reward.
    Simulated(TeacherKind),
    /// People: the queries are written as a label pool and the round waits for an answers file
    /// in `dir` (the label tab's download, or `data merge` of several).
    File {
        /// Where answers files are looked for.
        dir: PathBuf,
        /// Give up after this many seconds without one (none: wait).
        timeout_seconds: Option<u64>,
    },
    /// People through the label service (`ddt-train serve`): the round's queries grow one
    /// pool of the run, and the round waits for their answers.
    Service(ServiceTeacher),
    /// Nobody: the tree stays the pool's (the "no loop" baseline, same agent steps).
    None,
}

/// The label service as the loop's teacher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServiceTeacher {
    /// The service's address (`http://127.0.0.1:8080`).
    pub url: String,
    /// The file holding its admin token (`serve --admin-token-file`).
    pub admin_token_file: PathBuf,
    /// The run's pool (made by the first round, grown by each later one).
    pub pool: String,
    /// People per query.
    pub overlap: usize,
    /// Invite links made with the pool, one per name (written to `invites.json`).
    pub invites: Vec<String>,
    /// The round's deadline, seconds after its queries were posted (none: every query
    /// answered `overlap` times).
    pub timeout_seconds: Option<u64>,
    /// At the deadline, go on with the queries answered if at least this many.
    pub min_answers: usize,
}

impl TeacherChoice {
    /// The name tables use.
    pub fn name(&self) -> String {
        match self {
            Self::Simulated(k) => k.name().into(),
            Self::File { .. } => "file".into(),
            Self::Service(_) => "service".into(),
            Self::None => "none".into(),
        }
    }
}

/// The labels the loop starts from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoolChoice {
    /// The paper's usual-start dataset (`data create cartpole`, 2000 + 200 random-policy pairs)
    /// of this seed.
    Paper {
        /// Its seed.
        seed: u64,
    },
    /// The same at the fast preset's size (300 + 100 pairs), for smoke tests.
    Fast {
        /// Its seed.
        seed: u64,
    },
    /// A CartPole dataset file.
    File(PathBuf),
    /// No labels: the first tree is an untrained one.
    None,
}

/// A CartPole loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopRunConfig {
    /// Where the agent's episodes start (training; evaluation runs both starts).
    pub start: StartDistribution,
    /// Who answers.
    pub teacher: TeacherChoice,
    /// How queries are chosen.
    pub query: QueryRule,
    /// Label counts at which the run reports (the loop asks until the largest).
    pub budgets: Vec<usize>,
    /// Queries per round.
    pub per_round: usize,
    /// Agent steps per round.
    pub steps_per_round: usize,
    /// States per clip.
    pub clip_len: usize,
    /// Candidate pairs per query.
    pub candidates_per_query: usize,
    /// Trees of the disagreement ensemble.
    pub ensemble: usize,
    /// Retrain from the previous weights.
    pub warm_start: bool,
    /// Training pairs a retraining after the first passes over at most
    /// ([`ddt_learn::rlhf::reward_loop::LoopConfig::retrain_pairs`]).
    pub retrain_pairs: usize,
    /// Evaluation episodes per start, per round.
    pub eval_episodes: usize,
    /// Rounds at most (a cap on [`Self::planned_rounds`]).
    pub max_rounds: usize,
    /// The initial labels.
    pub pool: PoolChoice,
    /// The agent (its `seed` is the run's; `total_steps` is unused: rounds decide).
    pub ppo: PpoConfig,
}

impl LoopRunConfig {
    /// The largest budget.
    pub fn last_budget(&self) -> usize {
        self.budgets.iter().copied().max().unwrap_or(0)
    }

    /// Checks what the loop cannot run with; the error names the setting.
    pub fn check(&self) -> Result<(), TrainerError> {
        if self.budgets.is_empty() || self.budgets.contains(&0) {
            return Err(TrainerError::parameter(
                "--labels",
                "label budgets >= 1",
                format!("{:?}", self.budgets),
            ));
        }
        if self.per_round == 0 {
            return Err(TrainerError::parameter(
                "--per-round",
                "at least 1 label per round",
                0,
            ));
        }
        if self.steps_per_round == 0
            || self.eval_episodes == 0
            || self.max_rounds == 0
            || self.retrain_pairs == 0
        {
            return Err(TrainerError::parameter(
                "--steps-per-round, --eval-episodes, --max-rounds, --retrain-pairs",
                ">= 1 each",
                format!(
                    "{}, {}, {}, {}",
                    self.steps_per_round, self.eval_episodes, self.max_rounds, self.retrain_pairs
                ),
            ));
        }
        if self.clip_len == 0 || self.clip_len > crate::env::cartpole::HORIZON {
            return Err(TrainerError::parameter(
                "--clip-len",
                format!(
                    "1 ..= {} states (an episode)",
                    crate::env::cartpole::HORIZON
                ),
                self.clip_len,
            ));
        }
        Ok(())
    }

    /// The rounds of every run: the pool's round, then one per `per_round` labels up to the
    /// last budget, then one more whose agent trains on the last tree.
    pub fn planned_rounds(&self) -> usize {
        (self.last_budget().div_ceil(self.per_round) + 2).min(self.max_rounds)
    }
}
