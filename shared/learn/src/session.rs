//! [`TrainSession`]: the one training loop, as a state machine a caller drives batch by batch.
//!
//! An epoch: a generator forked from the seed by the epoch number shuffles the training pairs
//! into batches (after the resampler, if any, replaced them); each batch is one [`Learner`]
//! step; then the model is validated on the dataset's validation pairs, the best model by
//! validation loss is kept, and training stops after `patience` epochs without a better one.

use std::borrow::Cow;

use ddt_core::RewardTree;

use crate::adam::{Adam, AdamSettings};
use crate::checkpoint::{BestModel, Checkpoint, DatasetFingerprint, CHECKPOINT_FORMAT};
use crate::classify;
use crate::config::ModelConfig;
use crate::dataset::PreferenceDataset;
use crate::error::LearnError;
use crate::learner::Learner;
use crate::metrics::{EpochMetrics, Progress, Step, TrainOutcome};
use crate::pairs::{evaluate_rewards, PairStates};
use crate::rng::Rng;
use crate::snapshot::Snapshot;
use crate::train_config::{model_features, training_split, Objective, TrainConfig};

/// Fresh training pairs for an epoch (the reference code resampled MNIST pairs every epoch):
/// called with the epoch number, returns a dataset whose training pairs replace the stored ones.
pub type Resampler<'a> = &'a dyn Fn(usize) -> Result<PreferenceDataset, LearnError>;

/// Seconds on some monotonic clock.
pub type Clock = Box<dyn Fn() -> f64>;

/// The clock of a native build (seconds since the first call); wasm32 has none by default.
pub fn default_clock() -> Clock {
    #[cfg(not(target_arch = "wasm32"))]
    {
        let start = std::time::Instant::now();
        Box::new(move || start.elapsed().as_secs_f64())
    }
    #[cfg(target_arch = "wasm32")]
    {
        Box::new(|| 0.0)
    }
}

/// The epoch in progress.
struct EpochRun {
    number: usize,
    /// This epoch's resampled pairs, if any.
    fresh: Option<PreferenceDataset>,
    batches: Vec<Vec<usize>>,
    next: usize,
    total: f64,
    started: f64,
}

/// Adam at `config`'s settings with zeroed moments for `learner`'s parameters.
fn fresh_adam<L: Learner>(config: &TrainConfig, learner: &L) -> Adam {
    Adam::new(
        AdamSettings::new(config.learning_rate as f32, config.weight_decay),
        &learner.slot_lengths(),
    )
}

/// A training run in progress over one dataset.
pub struct TrainSession<'a, L: Learner> {
    /// Borrowed, or owned by a session that outlives its caller's frame (the browser's).
    dataset: Cow<'a, PreferenceDataset>,
    model: ModelConfig,
    config: TrainConfig,
    features: Vec<usize>,
    train: Vec<usize>,
    validation: Vec<usize>,
    root: Rng,
    resample: Option<Resampler<'a>>,
    /// Per observation row: the regression target ([`Objective::Regression`]).
    state_targets: Option<&'a [f32]>,
    clock: Clock,
    learner: L,
    adam: Adam,
    history: Vec<EpochMetrics>,
    best: Option<BestModel>,
    epochs_done: usize,
    stopped: bool,
    current: Option<EpochRun>,
}

impl<'a, L: Learner> TrainSession<'a, L> {
    /// A session from a fresh `learner` (initialised from `Rng::new(config.seed).fork(0)`, as
    /// [`crate::learner::NativeLearner::init`] is given it).
    pub fn new(
        dataset: &'a PreferenceDataset,
        model: &ModelConfig,
        config: &TrainConfig,
        learner: L,
    ) -> Result<Self, LearnError> {
        let adam = fresh_adam(config, &learner);
        Self::start(Cow::Borrowed(dataset), model, config, learner, adam)
    }

    /// [`Self::new`] on a dataset the session owns, so it can live across the browser's time
    /// slices (where nothing on the stack outlives one slice).
    pub fn new_owned(
        dataset: PreferenceDataset,
        model: &ModelConfig,
        config: &TrainConfig,
        learner: L,
    ) -> Result<Self, LearnError> {
        let adam = fresh_adam(config, &learner);
        Self::start(Cow::Owned(dataset), model, config, learner, adam)
    }

    /// The generator a fresh learner is initialised from.
    pub fn init_rng(config: &TrainConfig) -> Rng {
        Rng::new(config.seed).fork(0)
    }

    fn start(
        dataset: Cow<'a, PreferenceDataset>,
        model: &ModelConfig,
        config: &TrainConfig,
        learner: L,
        adam: Adam,
    ) -> Result<Self, LearnError> {
        config.check()?;
        let features = model_features(&dataset);
        if model.input_len() != Some(features.len()) {
            return Err(LearnError::config(
                "model input",
                format!("{} values per state (the dataset's)", features.len()),
                model
                    .input_len()
                    .map_or("an invalid size".to_string(), |n| n.to_string()),
            ));
        }
        // Pairs, or for the classification objective labelled observation rows.
        let (train, validation) = if config.objective == Objective::Classification {
            let rows = classify::labelled_split(&dataset)?;
            classify::check_classifier(model, rows.classes)?;
            (rows.train, rows.validation)
        } else {
            training_split(&dataset)?
        };
        Ok(Self {
            dataset,
            model: model.clone(),
            config: config.clone(),
            features,
            train,
            validation,
            root: Rng::new(config.seed),
            resample: None,
            state_targets: None,
            clock: default_clock(),
            learner,
            adam,
            history: Vec::new(),
            best: None,
            epochs_done: 0,
            stopped: false,
            current: None,
        })
    }

    /// Continues from `checkpoint`, whose model `learner` holds; refuses another dataset, model
    /// or settings (only the number of epochs may change).
    pub fn resume(
        dataset: &'a PreferenceDataset,
        model: &ModelConfig,
        config: &TrainConfig,
        checkpoint: Checkpoint,
        learner: L,
    ) -> Result<Self, LearnError> {
        let fingerprint = DatasetFingerprint::of(dataset);
        if checkpoint.dataset != fingerprint {
            return Err(LearnError::config(
                "resume: dataset",
                format!("the checkpoint's ({:?})", checkpoint.dataset),
                format!("{fingerprint:?}"),
            ));
        }
        let same_settings = TrainConfig {
            epochs: config.epochs,
            ..checkpoint.train.clone()
        } == *config;
        if &checkpoint.model.config() != model || !same_settings {
            return Err(LearnError::config(
                "resume: model and training settings",
                "the checkpoint's (only the number of epochs may change)",
                "different ones",
            ));
        }
        if checkpoint.adam.slot_lengths() != learner.slot_lengths() {
            return Err(LearnError::config(
                "resume: optimiser state",
                "one slot per parameter",
                "a mismatch",
            ));
        }
        let mut session = Self::start(
            Cow::Borrowed(dataset),
            model,
            config,
            learner,
            checkpoint.adam,
        )?;
        session.history = checkpoint.history;
        session.best = checkpoint.best;
        session.epochs_done = checkpoint.epochs_done;
        session.stopped = checkpoint.stopped;
        Ok(session)
    }

    /// Fresh training pairs every epoch.
    pub fn with_resampler(mut self, resample: Option<Resampler<'a>>) -> Self {
        self.resample = resample;
        self
    }

    /// Per-observation-row regression targets for [`Objective::Regression`] (one finite value
    /// per observation row of the dataset).
    pub fn with_state_targets(mut self, targets: &'a [f32]) -> Result<Self, LearnError> {
        let rows = self.dataset.observations.len();
        crate::distill::check_teacher_rewards(targets, rows, "regression targets")?;
        self.state_targets = Some(targets);
        Ok(self)
    }

    /// The clock epochs are timed with (the browser passes `performance.now()` in seconds).
    pub fn with_clock(mut self, clock: Clock) -> Self {
        self.clock = clock;
        self
    }

    /// The model being trained.
    pub fn learner(&self) -> &L {
        &self.learner
    }

    /// Every finished epoch's metrics.
    pub fn history(&self) -> &[EpochMetrics] {
        &self.history
    }

    /// The best model so far.
    pub fn best(&self) -> Option<&BestModel> {
        self.best.as_ref()
    }

    /// All epochs ran, or early stopping ended the run.
    pub fn is_finished(&self) -> bool {
        self.current.is_none() && (self.stopped || self.epochs_done >= self.config.epochs)
    }

    /// One batch, or the end of an epoch (validation), or [`Step::Finished`].
    pub fn step(&mut self) -> Result<Step, LearnError> {
        if self.is_finished() {
            return Ok(Step::Finished);
        }
        let run = match self.current.take() {
            Some(run) => run,
            None => self.begin_epoch()?,
        };
        if run.next < run.batches.len() {
            self.batch(run)
        } else {
            self.end_epoch(run).map(Step::Epoch)
        }
    }

    /// Steps while `keep_going()` says so (checked before each step) and the run is not over,
    /// reporting to `progress`; returns the epochs that ended.
    pub fn run_while(
        &mut self,
        mut keep_going: impl FnMut() -> bool,
        progress: &mut dyn Progress,
    ) -> Result<Vec<EpochMetrics>, LearnError> {
        let mut ended = Vec::new();
        while keep_going() {
            match self.step()? {
                Step::Batch {
                    epoch,
                    done,
                    total,
                    mean_loss,
                } => progress.batch(epoch, done, total, mean_loss),
                Step::Epoch(m) => {
                    progress.epoch(&m);
                    ended.push(m);
                }
                Step::Finished => break,
            }
        }
        Ok(ended)
    }

    fn begin_epoch(&mut self) -> Result<EpochRun, LearnError> {
        let number = self.epochs_done + 1;
        let started = (self.clock)();
        let mut rng = self.root.fork(number as u64);
        if self.resample.is_some() && self.config.objective == Objective::Classification {
            return Err(LearnError::config(
                "resampled pairs",
                "none with the classification objective (it trains on the stored rows)",
                "a resampler",
            ));
        }
        let fresh = self.resample.map(|r| r(number)).transpose()?;
        let train = match &fresh {
            Some(d) => training_split(d)?.0,
            None => self.train.clone(),
        };
        let batches = PreferenceDataset::batches(&train, self.config.batch_pairs, Some(&mut rng));
        Ok(EpochRun {
            number,
            fresh,
            batches,
            next: 0,
            total: 0.0,
            started,
        })
    }

    fn batch(&mut self, mut run: EpochRun) -> Result<Step, LearnError> {
        let k = run.next;
        let source = run.fresh.as_ref().unwrap_or(&self.dataset);
        let states =
            match (self.config.objective, self.state_targets) {
                (Objective::Preference, _) => {
                    PairStates::gather(source, &run.batches[k], &self.features)
                }
                (Objective::Classification, _) => {
                    classify::gather_labelled(source, &run.batches[k], &self.features)?
                }
                (Objective::Regression, Some(t)) if run.fresh.is_none() => {
                    PairStates::gather_with_targets(source, &run.batches[k], &self.features, t)
                }
                (Objective::Regression, _) => return Err(LearnError::config(
                    "objective",
                    "per-state targets for the regression objective, on the dataset's own pairs \
                     (ddt-train distill --objective regress; not with resampled pairs)",
                    "none",
                )),
            };
        let value = self
            .learner
            .step(&states, &mut self.adam, self.config.penalty_lambda)?;
        if !value.is_finite() {
            return Err(LearnError::Diverged {
                epoch: run.number,
                batch: k + 1,
                loss: value,
                note: String::new(),
            });
        }
        run.total += value;
        run.next += 1;
        let step = Step::Batch {
            epoch: run.number,
            done: run.next,
            total: run.batches.len(),
            mean_loss: run.total / run.next as f64,
        };
        self.current = Some(run);
        Ok(step)
    }

    fn end_epoch(&mut self, run: EpochRun) -> Result<EpochMetrics, LearnError> {
        let epoch = run.number;
        let current = self.learner.snapshot();
        let mut m = self.validate(&current)?;
        m.epoch = epoch;
        m.train_loss = run.total / run.batches.len().max(1) as f64;
        m.seconds = (self.clock)() - run.started;
        if self
            .best
            .as_ref()
            .is_none_or(|b| m.validation_loss < b.validation_loss)
        {
            self.best = Some(BestModel {
                epoch,
                validation_loss: m.validation_loss,
                model: current,
            });
        } else if self
            .best
            .as_ref()
            .is_some_and(|b| epoch - b.epoch >= self.config.patience)
        {
            self.stopped = true;
        }
        self.history.push(m.clone());
        self.epochs_done = epoch;
        Ok(m)
    }

    /// The validation numbers of `current` (epoch, training loss and time left at 0): on the
    /// validation pairs, or for the classification objective the validation rows.
    fn validate(&self, current: &Snapshot) -> Result<EpochMetrics, LearnError> {
        let mut m = EpochMetrics {
            epoch: 0,
            train_loss: 0.0,
            validation_loss: 0.0,
            accuracy_soft: 0.0,
            accuracy_argmax: None,
            tie_rate_soft: 0.0,
            tie_rate_argmax: None,
            seconds: 0.0,
        };
        if self.config.objective == Objective::Classification {
            let tree = current.tree(Default::default())?.ok_or_else(|| {
                LearnError::config("model", "a tree for the classification objective", "none")
            })?;
            let s = classify::evaluate_classifier(
                &tree,
                &self.dataset,
                &self.validation,
                &self.features,
            )?;
            (m.validation_loss, m.accuracy_soft) = (s.loss, s.accuracy_soft);
            (m.accuracy_argmax, m.tie_rate_argmax) = (Some(s.accuracy_argmax), Some(0.0));
            return Ok(m);
        }
        let eval = evaluate_rewards(
            current.scorer()?.as_ref(),
            &self.dataset,
            &self.validation,
            &self.features,
        )?;
        (m.validation_loss, m.accuracy_soft) = (eval.soft.loss, eval.soft.accuracy);
        m.accuracy_argmax = eval.argmax.map(|a| a.accuracy);
        (m.tie_rate_soft, m.tie_rate_argmax) =
            (eval.soft.tie_rate, eval.argmax.map(|a| a.tie_rate));
        Ok(m)
    }

    /// Everything needed to continue from the last finished epoch; take it right after a
    /// [`Step::Epoch`] (mid-epoch, the model would be ahead of `epochs_done`).
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: 1,
            train: self.config.clone(),
            dataset: DatasetFingerprint::of(&self.dataset),
            epochs_done: self.epochs_done,
            model: self.learner.snapshot(),
            adam: self.adam.clone(),
            history: self.history.clone(),
            best: self.best.clone(),
            stopped: self.stopped,
        }
    }

    /// The model a step would train, its configuration.
    pub fn model(&self) -> &ModelConfig {
        &self.model
    }

    /// The best model, exported with `metadata` for trees.
    pub fn finish(
        self,
        metadata: serde_json::Map<String, serde_json::Value>,
    ) -> Result<TrainOutcome, LearnError> {
        let best = self
            .best
            .ok_or_else(|| LearnError::config("epochs", ">= 1 finished", 0))?;
        let best_tree: Option<RewardTree> = best.model.tree(metadata)?;
        Ok(TrainOutcome {
            best_tree,
            best: best.model,
            history: self.history,
            best_epoch: best.epoch,
        })
    }
}
