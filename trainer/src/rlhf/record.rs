//! What each round of a loop run writes (`rounds/NNN/round.json`) and the files of a run
//! directory, named once.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use ddt_learn::rlhf::reward_loop::Retrained;

/// A loop run's files.
pub struct LoopDir {
    /// The run's directory.
    pub root: PathBuf,
}

impl LoopDir {
    /// What the run was asked (`resume` compares it).
    pub const CONFIG: &'static str = "config.json";
    /// The checkpoint after the last finished round (the agent and the loop).
    pub const STATE: &'static str = "state.json";
    /// A round's labels so far (the loop's answers; the pool is the config's).
    pub const LABELS: &'static str = "labels.safetensors";
    /// Every round's record, in order.
    pub const SUMMARY: &'static str = "rounds.json";
    /// A round's tree.
    pub const TREE: &'static str = "tree.json";
    /// A round's record.
    pub const ROUND: &'static str = "round.json";
    /// A round's queries as a label pool (people as the teacher).
    pub const QUERIES: &'static str = "queries.safetensors";

    /// The directory of `root`.
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
        }
    }

    /// A file of the run.
    pub fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Round `r`'s directory, `rounds/NNN`.
    pub fn round(&self, r: usize) -> PathBuf {
        self.root.join("rounds").join(format!("{r:03}"))
    }
}

/// Wall time of a round's parts, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RoundSeconds {
    /// PPO on the current tree.
    pub ppo: f64,
    /// The agent's evaluation episodes (both starts).
    pub evaluation: f64,
    /// Clips, candidates and the query rule.
    pub queries: f64,
    /// The teacher's answers (for people: the wait).
    pub teacher: f64,
    /// Retraining the tree and the ensemble.
    pub training: f64,
    /// The round's files and the checkpoint.
    pub writing: f64,
}

impl RoundSeconds {
    /// The loop's own work: clips, queries, a simulated teacher and retraining.
    pub fn loop_work(&self) -> f64 {
        self.queries + self.teacher + self.training
    }
}

/// One round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundRecord {
    /// The round (0: the tree of the initial pool, before the agent trains).
    pub round: usize,
    /// Agent steps so far.
    pub agent_steps: usize,
    /// Loop labels the agent's reward was trained on (the pool's not counted).
    pub labels_before: usize,
    /// Loop labels after this round's answers.
    pub labels_after: usize,
    /// Queries shown to the teacher.
    pub asked: usize,
    /// Of those, skipped (the skip teacher).
    pub skipped: usize,
    /// Mean true return of the agent's evaluation episodes from the usual start.
    pub return_in: f64,
    /// The same from the track's edge.
    pub return_out: f64,
    /// The round's tree's preferred pole angle at x = 2.4 (degrees; `rl cartpole-probe`).
    pub theta_star_degrees: f64,
    /// The tree's retraining.
    pub retrained: Retrained,
    /// The teachers' return scale (mean episode return scaled to a clip).
    pub margin: f64,
    /// Clips and candidate pairs the queries came from.
    pub clips: usize,
    /// See above.
    pub candidates: usize,
    /// Where the time went.
    pub seconds: RoundSeconds,
}
