//! The tree that learns while a person labels: the environment's default tree and training
//! settings (`ddt_learn::presets`, as `ddt-train train` takes them; convolution trees in
//! steps of [`CONV_BATCH_PAIRS`] pairs) trained with ddt-learn's [`TrainSession`] on the
//! answers so far, a little at a time so the page stays responsive.
//! Each new answer restarts training on all answers, warm-started from the best tree so far;
//! the held-out answers are the validation pairs, so the best epoch's validation accuracy is
//! the tree's agreement with the person (picked on those answers, so it leans optimistic; the
//! session's foresight, `crate::label::session`, is the unbiased figure).

use ddt_core::RewardTree;
use ddt_learn::config::{LeafConfig, ModelConfig, NodeConfig, RewardDdtConfig};
use ddt_learn::dataset::human::{human_dataset, HumanLabel, LabellingInfo};
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::learner::{Learner, NativeLearner};
use ddt_learn::metrics::Silent;
use ddt_learn::pairs::evaluate_pairs;
use ddt_learn::presets::{default_model, default_train, preset_values, ModelKind, Preset};
use ddt_learn::snapshot::Snapshot;
use ddt_learn::train_config::{model_features, TrainConfig};
use ddt_learn::{LearnError, TrainSession};
use serde::{Deserialize, Serialize};

use crate::label::session::FIRST_RANDOM;

/// Answers before the first tree (two of them held out).
pub const TRAIN_FROM: usize = FIRST_RANDOM;

/// The deepest tree the tab offers (63 nodes: trained in seconds, drawn whole).
pub const MAX_DEPTH: usize = 6;

/// The routing penalty's weight when it is on: the paper's Atari value (its lambda).
pub const PENALTY_LAMBDA: f32 = 0.05;

/// Pairs per training step for trees of convolution (sophisticated) nodes: an Atari step of
/// the preset's 10 pairs (500 frame stacks forward and back) takes 1-2 s in wasm, and the tree
/// panel can change only between steps; 2 pairs take 0.2-0.6 s. Simple-node trees keep the
/// preset's batch (their steps take milliseconds).
pub const CONV_BATCH_PAIRS: usize = 2;

/// The leaves a person may choose instead of the environment's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeafChoice {
    /// IL: a reward between the preset's lowest and highest reward.
    Interpolation,
    /// CRL: a distribution over the preset's reward values (every whole number between its
    /// lowest and highest reward when they are at most 10 apart, else those two).
    Classes,
}

impl LeafChoice {
    /// The name the page's selector uses.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interpolation => "il",
            Self::Classes => "crl",
        }
    }

    /// The choice a selector's value names (`None`: the environment's leaves).
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Interpolation, Self::Classes]
            .into_iter()
            .find(|c| c.name() == name)
    }

    /// `preset`'s leaves turned into this kind, over the same reward range.
    pub fn leaves(self, preset: &LeafConfig) -> LeafConfig {
        let (lo, hi) = match preset {
            LeafConfig::Interpolation { r_min, r_max } => (*r_min, *r_max),
            LeafConfig::Classes { rewards } => rewards
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &r| {
                    (a.min(r), b.max(r))
                }),
        };
        match (self, preset) {
            (Self::Interpolation, LeafConfig::Interpolation { .. })
            | (Self::Classes, LeafConfig::Classes { .. }) => preset.clone(),
            (Self::Interpolation, _) => LeafConfig::Interpolation {
                r_min: lo,
                r_max: hi,
            },
            (Self::Classes, _) => {
                let whole = lo.fract() == 0.0 && hi.fract() == 0.0 && hi - lo <= 10.0;
                let rewards = if whole {
                    (0..=(hi - lo) as usize).map(|k| lo + k as f32).collect()
                } else {
                    vec![lo, hi]
                };
                LeafConfig::Classes { rewards }
            }
        }
    }
}

/// The tree a person chose for the tab: each `None` / `false` is the environment's default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TreeChoice {
    /// Depth, 1 ..= [`MAX_DEPTH`].
    pub depth: Option<usize>,
    /// The leaves.
    pub leaves: Option<LeafChoice>,
    /// Train with the routing penalty ([`PENALTY_LAMBDA`]).
    pub penalty: bool,
}

/// What the page shows about the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainerStatus {
    /// Answers the shown tree was trained on (training and held out).
    pub labels: usize,
    /// Epochs run for the latest answers.
    pub epochs: usize,
    /// Training on the latest answers goes on.
    pub running: bool,
    /// The best tree's accuracy on the held-out answers, in [0, 1].
    pub agreement: Option<f64>,
    /// The tree shown is the one in training as it stood mid-epoch (posted while epochs run
    /// longer than a second: an Atari pool's), not the best epoch's.
    pub live: bool,
}

/// Training across answers.
pub struct LiveTrainer {
    environment: String,
    model: ModelConfig,
    config: TrainConfig,
    run: Option<TrainSession<'static, NativeLearner>>,
    /// Answers the current run trains on.
    run_labels: usize,
    best: Option<Snapshot>,
    tree: Option<RewardTree>,
    status: Option<TrainerStatus>,
    /// Bumped whenever `tree` changes.
    version: u64,
}

impl LiveTrainer {
    /// The default tree and settings for `pool`'s environment (paper preset).
    pub fn for_pool(pool: &PreferenceDataset) -> Result<Self, LearnError> {
        Self::for_pool_with(pool, TreeChoice::default())
    }

    /// [`Self::for_pool`] with the tree `choice` describes; depths outside 1 ..= [`MAX_DEPTH`]
    /// are refused.
    pub fn for_pool_with(pool: &PreferenceDataset, choice: TreeChoice) -> Result<Self, LearnError> {
        let preset = preset_values(&pool.meta.environment, Preset::Paper, ModelKind::Ddt);
        let mut model = default_model(pool, ModelKind::Ddt, &preset)?;
        if let ModelConfig::Ddt(c) = &mut model {
            if let Some(d) = choice.depth {
                if !(1..=MAX_DEPTH).contains(&d) {
                    return Err(LearnError::config(
                        "tree depth",
                        format!("1 ..= {MAX_DEPTH}"),
                        d,
                    ));
                }
                c.depth = d;
            }
            if let Some(l) = choice.leaves {
                c.leaves = l.leaves(&preset.leaves);
            }
        }
        let mut config = default_train(&preset);
        if let ModelConfig::Ddt(RewardDdtConfig {
            node: NodeConfig::Sophisticated { .. },
            ..
        }) = &model
        {
            config.batch_pairs = config.batch_pairs.min(CONV_BATCH_PAIRS);
        }
        if choice.penalty {
            config.penalty_lambda = PENALTY_LAMBDA;
        }
        Ok(Self {
            environment: pool.meta.environment.clone(),
            model,
            config,
            run: None,
            run_labels: 0,
            best: None,
            tree: None,
            status: None,
            version: 0,
        })
    }

    /// The model being trained.
    pub fn model(&self) -> &ModelConfig {
        &self.model
    }

    /// The training settings.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Restarts training on `labels` (from [`TRAIN_FROM`] answers on; fewer stop it),
    /// warm-started from the best tree so far.
    pub fn labels_changed(
        &mut self,
        pool: &PreferenceDataset,
        labels: &[HumanLabel],
        info: &LabellingInfo,
    ) -> Result<(), LearnError> {
        self.run = None;
        if labels.len() < TRAIN_FROM {
            return Ok(());
        }
        let data = human_dataset(pool, labels, info)?;
        let learner = match &self.best {
            Some(s) => NativeLearner::from_snapshot(s, self.config.gradient)?,
            None => NativeLearner::init(
                &self.model,
                self.config.gradient,
                &mut TrainSession::<NativeLearner>::init_rng(&self.config),
            )?,
        }
        .ok_or_else(|| LearnError::config("model", "a tree (trained without burn)", "another"))?;
        self.run = Some(TrainSession::new_owned(
            data,
            &self.model,
            &self.config,
            learner,
        )?);
        self.run_labels = labels.len();
        Ok(())
    }

    /// Trains while `keep_going()` (checked before every batch) and the run is not over;
    /// true when the tree changed.
    pub fn work(&mut self, keep_going: impl FnMut() -> bool) -> Result<bool, LearnError> {
        let Some(run) = self.run.as_mut() else {
            return Ok(false);
        };
        let ended = run.run_while(keep_going, &mut Silent)?;
        let finished = run.is_finished();
        let mut changed = false;
        if !ended.is_empty() {
            if let Some(best) = run.best() {
                if self.best.as_ref() != Some(&best.model) {
                    let metadata = tree_metadata(&self.environment, self.run_labels);
                    self.tree = best.model.tree(metadata)?;
                    self.best = Some(best.model.clone());
                    self.version += 1;
                    changed = true;
                }
                let agreement = run
                    .history()
                    .iter()
                    .find(|m| m.epoch == best.epoch)
                    .map(|m| m.accuracy_soft);
                self.status = Some(TrainerStatus {
                    labels: self.run_labels,
                    epochs: run.history().len(),
                    running: !finished,
                    agreement,
                    live: false,
                });
            }
        }
        if finished {
            if let Some(s) = self.status.as_mut() {
                s.running = false;
            }
            self.run = None;
        }
        Ok(changed)
    }

    /// Training has work left.
    pub fn is_running(&self) -> bool {
        self.run.is_some()
    }

    /// The tree in training as it stands now, mid-epoch, and its numbers (the best epoch's
    /// agreement, if any); `None` between runs.
    pub fn live_tree(&self) -> Result<Option<(RewardTree, TrainerStatus)>, LearnError> {
        let Some(run) = &self.run else {
            return Ok(None);
        };
        let metadata = tree_metadata(&self.environment, self.run_labels);
        let status = TrainerStatus {
            labels: self.run_labels,
            epochs: run.history().len(),
            running: true,
            agreement: self.status.as_ref().and_then(|s| s.agreement),
            live: true,
        };
        Ok(run
            .learner()
            .snapshot()
            .tree(metadata)?
            .map(|t| (t, status)))
    }

    /// The best tree so far.
    pub fn tree(&self) -> Option<&RewardTree> {
        self.tree.as_ref()
    }

    /// Changes whenever [`Self::tree`] does.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// What the page shows.
    pub fn status(&self) -> Option<&TrainerStatus> {
        self.status.as_ref()
    }
}

/// `tree`'s soft-reward accuracy on `pool`'s own labels of its validation pairs (the synthetic
/// answers a generated pool carries); `None` without such pairs.
pub fn agreement_with_file(tree: &RewardTree, pool: &PreferenceDataset) -> Option<f64> {
    let pairs = pool.pair_indices(ddt_learn::dataset::Split::Validation);
    if pairs.is_empty() {
        return None;
    }
    let (soft, _) = evaluate_pairs(tree, pool, &pairs, &model_features(pool)).ok()?;
    Some(soft.accuracy)
}

/// What a tree trained in the page says about itself.
fn tree_metadata(environment: &str, labels: usize) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    m.insert("environment".into(), environment.into());
    m.insert(
        "trained_on".into(),
        format!("{labels} human labels in the explorer's label tab").into(),
    );
    m
}
