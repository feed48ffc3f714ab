//! The report's cells: what they are named by (environment, model, PPO reward), what a
//! finished one stores, and the cache that loads a finished cell instead of recomputing it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use ddt_learn::metrics::EpochMetrics;
use ddt_learn::presets::ModelKind;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::TrainerError;
use crate::recipes::MnistTask;
use crate::rl::ppo::ReturnStats;
use crate::sources::mnist::DigitImages;

use super::scale::Sizes;

/// A finished training cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct TrainedCell {
    pub(super) accuracy_soft: f64,
    pub(super) accuracy_argmax: Option<f64>,
    pub(super) history: Vec<EpochMetrics>,
    /// Relative to the report directory (so the directory can move).
    pub(super) model_file: PathBuf,
    pub(super) seconds: f64,
}

/// A finished PPO cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct PpoCell {
    pub(super) stats: ReturnStats,
    pub(super) curves: Vec<Vec<(usize, f64)>>,
    pub(super) seconds: f64,
}

pub(super) struct Run<'a> {
    pub(super) out: PathBuf,
    /// Cells already reported in this invocation (loaded again silently).
    pub(super) seen: std::collections::HashSet<String>,
    pub(super) images: &'a DigitImages,
    pub(super) sizes: Sizes,
    pub(super) log: &'a mut dyn FnMut(&str),
    /// Per cell, in order of first use: its compute time when it ran (loaded cells: the time
    /// they store).
    pub(super) timings: Vec<(String, f64)>,
}

/// An environment of the report; its name is part of cell names, files and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Task {
    /// CartPole (cart position and pole angle).
    CartPole,
    /// An MNIST gridworld.
    Mnist(MnistTask),
}

impl Task {
    /// The three MNIST gridworlds, in the paper's order.
    pub(crate) const MNIST: [Task; 3] = [
        Task::Mnist(MnistTask::ZeroOne),
        Task::Mnist(MnistTask::ZeroThree),
        Task::Mnist(MnistTask::ZeroNine),
    ];
    /// Every environment, in the report's order.
    pub(crate) const ALL: [Task; 4] = [
        Task::CartPole,
        Self::MNIST[0],
        Self::MNIST[1],
        Self::MNIST[2],
    ];

    /// The name datasets and run directories use.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::CartPole => "cartpole",
            Self::Mnist(t) => t.name(),
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The file stem (and cell-name part) of `env`'s dataset with data seed `seed`: `env` itself for
/// seed 0, so the tables' cells keep their names.
pub(super) fn data_stem(env: Task, seed: u64) -> String {
    if seed == 0 {
        env.to_string()
    } else {
        format!("{env}-data{seed}")
    }
}

/// A model the report trains; its name is part of cell names, files and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// A tree with class (CRL) leaves.
    Crl,
    /// A tree with interpolation (IL) leaves.
    Il,
    /// The MLP baseline.
    Mlp,
    /// The MNIST CNN baseline.
    Cnn,
}

impl Kind {
    pub(super) fn model_kind(self) -> ModelKind {
        match self {
            Self::Crl | Self::Il => ModelKind::Ddt,
            Self::Mlp => ModelKind::Mlp,
            Self::Cnn => ModelKind::Cnn,
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Crl => "crl",
            Self::Il => "il",
            Self::Mlp => "mlp",
            Self::Cnn => "cnn",
        })
    }
}

/// The reward a PPO cell optimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PpoReward {
    /// CartPole's own reward.
    Truth,
    /// A trained model's soft reward (or a tree's argmax reward).
    Learned {
        /// Which model.
        kind: Kind,
        /// The argmax reward instead of the soft one.
        argmax: bool,
    },
    /// The CartPole tree mirrored in x (the edge study's control).
    Mirrored,
}

impl PpoReward {
    /// (model, reward) as cell names write them.
    pub(super) fn names(self) -> (String, &'static str) {
        match self {
            Self::Truth => ("none".into(), "true"),
            Self::Learned { kind, argmax } => {
                (kind.to_string(), if argmax { "argmax" } else { "soft" })
            }
            Self::Mirrored => ("crl-mirrored".into(), "soft"),
        }
    }
}

pub(super) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainerError + '_ {
    move |source| TrainerError::from(crate::error::LearnError::io(path)(source))
}

impl Run<'_> {
    /// What a study over seeds 0..n with one PPO run each tells its intro passage: the number
    /// of seeds, the last one, PPO's steps and the evaluation episodes.
    pub(super) fn seed_study_values(&self, n: u64) -> minijinja::Value {
        minijinja::context! {
            n => n.to_string(),
            last_seed => n.saturating_sub(1).to_string(),
            steps => self.sizes.ppo_steps.to_string(),
            episodes => self.sizes.episodes.to_string(),
        }
    }

    pub(super) fn cell<T: Serialize + DeserializeOwned>(
        &mut self,
        name: &str,
        compute: impl FnOnce(&mut Self) -> Result<T, TrainerError>,
    ) -> Result<T, TrainerError> {
        let path = self.out.join("cells").join(format!("{name}.json"));
        if let Ok(text) = std::fs::read_to_string(&path) {
            let value: Option<serde_json::Value> = serde_json::from_str(&text).ok();
            if let Some((value, v)) =
                value.and_then(|j| Some((j.clone(), serde_json::from_value::<T>(j).ok()?)))
            {
                if self.seen.insert(name.to_string()) {
                    (self.log)(&format!("{name}: done earlier (cells/{name}.json)"));
                    if let Some(seconds) = value.get("seconds").and_then(|s| s.as_f64()) {
                        self.timings.push((name.to_string(), seconds));
                    }
                }
                return Ok(v);
            }
        }
        self.seen.insert(name.to_string());
        let t0 = Instant::now();
        (self.log)(&format!("{name}: running"));
        let v = compute(self)?;
        std::fs::create_dir_all(self.out.join("cells")).map_err(io(&self.out))?;
        let json = serde_json::to_value(&v)
            .map_err(|e| TrainerError::invalid(&path, "report cell", "serialisable values", e))?;
        let text = serde_json::to_vec_pretty(&json)
            .map_err(|e| TrainerError::invalid(&path, "report cell", "serialisable values", e))?;
        ddt_core::io::write_atomic(&path, &text).map_err(io(&path))?;
        // A cell's own `seconds` (a resumed training's includes its earlier invocations) is
        // what the timing table shows, as when the cell is loaded later.
        let seconds = json
            .get("seconds")
            .and_then(|s| s.as_f64())
            .unwrap_or_else(|| t0.elapsed().as_secs_f64());
        (self.log)(&format!(
            "{name}: finished in {:.1} s",
            t0.elapsed().as_secs_f64()
        ));
        self.timings.push((name.to_string(), seconds));
        Ok(v)
    }
}
