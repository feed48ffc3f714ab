//! Training reward models: ddt-learn's one training loop ([`ddt_learn::TrainSession`]) with a
//! checkpoint written atomically after every epoch, on ddt-learn's hand-derived models (trees,
//! MLPs, CNNs) or, with the `burn` feature and `--gradient autodiff`, on burn's autodiff (the
//! reference the hand-derived gradients are tested against).
//!
//! [`TrainRequest::resume`] continues from a checkpoint and reaches the same result as an
//! uninterrupted run (per-epoch randomness is derived from the seed and the epoch number alone).

use std::path::PathBuf;

#[cfg(feature = "burn")]
use burn::tensor::{activation::log_softmax, Device, Tensor, TensorData};
use ddt_core::RewardTree;
use ddt_learn::adam::Adam;
use ddt_learn::checkpoint::Checkpoint;
use ddt_learn::config::{ModelConfig, RewardDdtConfig};
use ddt_learn::learner::{Learner, NativeLearner};
use ddt_learn::metrics::Step;
use ddt_learn::metrics::{EpochMetrics, Progress, TrainOutcome};
use ddt_learn::pairs::PairStates;
use ddt_learn::session::Resampler;
use ddt_learn::snapshot::Snapshot;
use ddt_learn::train_config::TrainConfig;
use ddt_learn::{LearnError, TrainSession};

use crate::error::TrainerError;
#[cfg(feature = "burn")]
use crate::model::{cpu_device, ddt::values, params, BurnInit, RewardModel};
use ddt_learn::dataset::PreferenceDataset;

/// Mean Bradley-Terry loss of a batch from per-state rewards.
///
/// # Shapes
/// - `rewards`: [M]; `selection`: [M, 2B] (1 where a state belongs to a snippet); `labels`: [B]
#[cfg(feature = "burn")]
pub fn bradley_terry_loss(
    rewards: Tensor<1>,
    selection: Tensor<2>,
    labels: Tensor<1>,
) -> Tensor<1> {
    let [m] = rewards.dims();
    let [_, two_b] = selection.dims();
    let b = two_b / 2;
    let sums = rewards.reshape([1, m]).matmul(selection).reshape([b, 2]); // [B, 2]: (R_a, R_b)
    let lsm = log_softmax(sums, 1); // [B, 2]
    let y = labels.reshape([b, 1]);
    let per_pair =
        (lsm.clone().narrow(1, 1, 1) * y.clone() + lsm.narrow(1, 0, 1) * (y.neg() + 1.0)).neg(); // [B, 1]
    per_pair.mean()
}

/// A batch of pairs as burn tensors.
#[cfg(feature = "burn")]
pub trait PairTensors {
    /// States [M, F], selection [M, 2B] (1 where row m belongs to pair k's snippet a (column
    /// 2k) or b (2k + 1)), labels [B].
    fn tensors(&self, device: &Device) -> (Tensor<2>, Tensor<2>, Tensor<1>);
}

#[cfg(feature = "burn")]
impl PairTensors for PairStates {
    fn tensors(&self, device: &Device) -> (Tensor<2>, Tensor<2>, Tensor<1>) {
        let (m, f) = self.states.dim();
        let b = self.labels.len();
        let mut sel = vec![0.0f32; m * 2 * b];
        for (k, (ra, rb)) in self.ranges.iter().enumerate() {
            for r in ra.clone() {
                sel[r * 2 * b + 2 * k] = 1.0;
            }
            for r in rb.clone() {
                sel[r * 2 * b + 2 * k + 1] = 1.0;
            }
        }
        let states = Tensor::from_data(
            TensorData::new(self.states.iter().copied().collect::<Vec<f32>>(), [m, f]),
            device,
        );
        let selection = Tensor::from_data(TensorData::new(sel, [m, 2 * b]), device);
        let labels = Tensor::from_data(TensorData::new(self.labels.clone(), [b]), device);
        (states, selection, labels)
    }
}

/// What to train, on what, and where to keep checkpoints.
pub struct TrainRequest<'a> {
    /// The dataset (validation always uses its validation pairs).
    pub dataset: &'a PreferenceDataset,
    /// The model.
    pub model: &'a ModelConfig,
    /// Optimisation.
    pub config: &'a TrainConfig,
    /// Metadata written into exported trees.
    pub metadata: serde_json::Map<String, serde_json::Value>,
    /// Fresh training pairs per epoch, if any.
    pub resample: Option<Resampler<'a>>,
    /// Where to write the checkpoint after every epoch.
    pub checkpoint: Option<PathBuf>,
    /// A checkpoint to continue from.
    pub resume: Option<Checkpoint>,
    /// Per observation row of `dataset`: the regression target, for
    /// [`ddt_learn::train_config::Objective::Regression`].
    pub state_targets: Option<&'a [f32]>,
    /// The device of burn models (not autodiff; training adds it). CPU by default.
    #[cfg(feature = "burn")]
    pub device: Device,
}

impl<'a> TrainRequest<'a> {
    /// A request with no checkpointing, resampling or resume, on the CPU.
    pub fn new(
        dataset: &'a PreferenceDataset,
        model: &'a ModelConfig,
        config: &'a TrainConfig,
    ) -> Self {
        Self {
            dataset,
            model,
            config,
            metadata: Default::default(),
            resample: None,
            checkpoint: None,
            resume: None,
            state_targets: None,
            #[cfg(feature = "burn")]
            device: cpu_device(),
        }
    }
}

/// A burn module trained on burn's autodiff, with Adam on its flat parameters.
#[cfg(feature = "burn")]
struct BurnLearner {
    model: Option<RewardModel>,
    config: ModelConfig,
    device: Device,
}

#[cfg(feature = "burn")]
impl Learner for BurnLearner {
    fn slot_lengths(&self) -> Vec<usize> {
        self.model
            .as_ref()
            .map_or_else(Vec::new, params::slot_lengths)
    }

    fn step(
        &mut self,
        batch: &PairStates,
        adam: &mut Adam,
        lambda: f32,
    ) -> Result<f64, LearnError> {
        let Some(m) = self.model.take() else {
            unreachable!("the module is put back after every step")
        };
        let (x, sel, y) = batch.tensors(&self.device);
        let (rewards, tree) = m.forward(x);
        let mut loss = bradley_terry_loss(rewards, sel, y);
        if let (Some(out), RewardModel::Ddt(d)) = (&tree, &m) {
            if lambda > 0.0 {
                loss = loss + d.routing_penalty(out, lambda);
            }
        }
        let value = f64::from(values(loss.clone())[0]);
        self.model = Some(if value.is_finite() {
            params::adam_step(m, adam, loss)
        } else {
            m
        });
        Ok(value)
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::Burn {
            config: self.config.clone(),
            params: self.model.as_ref().map_or_else(Vec::new, params::flatten),
        }
    }
}

/// The model being trained: ddt-learn's hand-derived one, or a burn module.
// One per training run: the size difference between variants does not matter.
#[allow(clippy::large_enum_variant)]
enum AnyLearner {
    Native(NativeLearner),
    #[cfg(feature = "burn")]
    Burn(BurnLearner),
}

impl AnyLearner {
    fn new(request: &TrainRequest<'_>) -> Result<Self, TrainerError> {
        let mut rng = TrainSession::<AnyLearner>::init_rng(request.config);
        let (model, gradient) = (request.model, request.config.gradient);
        if let Some(native) = NativeLearner::init(model, gradient, &mut rng)? {
            return Ok(Self::Native(native));
        }
        #[cfg(feature = "burn")]
        let module = |device: &Device| model.init(device, &mut rng);
        #[cfg(not(feature = "burn"))]
        let module = ();
        Self::burn(request, module, model.clone())
    }

    #[cfg(feature = "burn")]
    fn burn(
        request: &TrainRequest<'_>,
        module: impl FnOnce(&Device) -> Result<RewardModel, TrainerError>,
        config: ModelConfig,
    ) -> Result<Self, TrainerError> {
        if request.config.objective != ddt_learn::train_config::Objective::Preference {
            return Err(TrainerError::parameter(
                "objective",
                "the preference loss for a burn model (the regression and classification \
                 objectives need a hand-derived gradient: a tree (or the CNN, regression only), \
                 --gradient auto)",
                format!("{:?}", request.config.objective),
            ));
        }
        let device = request.device.clone().autodiff();
        Ok(Self::Burn(BurnLearner {
            model: Some(module(&device)?),
            config,
            device,
        }))
    }

    /// Without burn: the models that need it are refused, with the fix named.
    #[cfg(not(feature = "burn"))]
    fn burn<F>(
        request: &TrainRequest<'_>,
        _: F,
        config: ModelConfig,
    ) -> Result<Self, TrainerError> {
        Err(TrainerError::parameter(
            format!(
                "model {} with gradient {:?}",
                config.short_name(),
                request.config.gradient
            ),
            "the hand-derived gradient (--gradient auto, every model); burn's autodiff needs \
             the `burn` feature: rebuild with `cargo build --release -p ddt-train --features burn`",
            "one that trains on burn's autodiff",
        ))
    }

    fn from_checkpoint(request: &TrainRequest<'_>, c: &Checkpoint) -> Result<Self, TrainerError> {
        let gradient = request.config.gradient;
        if let Some(native) = NativeLearner::from_snapshot(&c.model, gradient)? {
            return Ok(Self::Native(native));
        }
        #[cfg(feature = "burn")]
        let module = |device: &Device| params::module_of(&c.model, device);
        #[cfg(not(feature = "burn"))]
        let module = ();
        Self::burn(request, module, c.model.config())
    }
}

impl Learner for AnyLearner {
    fn slot_lengths(&self) -> Vec<usize> {
        match self {
            Self::Native(l) => l.slot_lengths(),
            #[cfg(feature = "burn")]
            Self::Burn(l) => l.slot_lengths(),
        }
    }

    fn step(
        &mut self,
        batch: &PairStates,
        adam: &mut Adam,
        lambda: f32,
    ) -> Result<f64, LearnError> {
        match self {
            Self::Native(l) => l.step(batch, adam, lambda),
            #[cfg(feature = "burn")]
            Self::Burn(l) => l.step(batch, adam, lambda),
        }
    }

    fn snapshot(&self) -> Snapshot {
        match self {
            Self::Native(l) => l.snapshot(),
            #[cfg(feature = "burn")]
            Self::Burn(l) => l.snapshot(),
        }
    }
}

/// Trains a model; returns the best by validation loss. A checkpoint is written after every
/// epoch when the request names a path.
pub fn train(
    request: TrainRequest<'_>,
    progress: &mut dyn Progress,
) -> Result<TrainOutcome, TrainerError> {
    request.config.check()?;
    let mut session = match &request.resume {
        Some(c) => {
            let learner = AnyLearner::from_checkpoint(&request, c)?;
            TrainSession::resume(
                request.dataset,
                request.model,
                request.config,
                c.clone(),
                learner,
            )?
        }
        None => {
            let learner = AnyLearner::new(&request)?;
            TrainSession::new(request.dataset, request.model, request.config, learner)?
        }
    }
    .with_resampler(request.resample);
    if let Some(targets) = request.state_targets {
        session = session.with_state_targets(targets)?;
    }
    loop {
        match session.step() {
            Ok(Step::Batch {
                epoch,
                done,
                total,
                mean_loss,
            }) => progress.batch(epoch, done, total, mean_loss),
            Ok(Step::Epoch(m)) => {
                progress.epoch(&m);
                if let Some(path) = &request.checkpoint {
                    session.checkpoint().write(path)?;
                }
            }
            Ok(Step::Finished) => break,
            Err(LearnError::Diverged {
                epoch, batch, loss, ..
            }) => {
                let note = match (&request.checkpoint, epoch > 1) {
                    (Some(p), true) => format!(
                        "; the checkpoint of epoch {} is kept at {}",
                        epoch - 1,
                        p.display()
                    ),
                    _ => String::new(),
                };
                return Err(LearnError::Diverged {
                    epoch,
                    batch,
                    loss,
                    note,
                }
                .into());
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(session.finish(request.metadata)?)
}

/// The result of training a tree.
pub struct TreeOutcome {
    /// The tree with the best validation loss, exported.
    pub best_tree: RewardTree,
    /// Every epoch's metrics.
    pub history: Vec<EpochMetrics>,
    /// The epoch of the best tree.
    pub best_epoch: usize,
}

/// Trains a reward DDT with no checkpoints; returns the best tree by validation loss.
pub fn train_ddt(
    dataset: &PreferenceDataset,
    model_config: &RewardDdtConfig,
    config: &TrainConfig,
    metadata: serde_json::Map<String, serde_json::Value>,
    progress: &mut dyn Progress,
) -> Result<TreeOutcome, TrainerError> {
    let model = ModelConfig::Ddt(model_config.clone());
    let mut request = TrainRequest::new(dataset, &model, config);
    request.metadata = metadata;
    let out = train(request, progress)?;
    Ok(TreeOutcome {
        best_tree: out
            .best_tree
            .ok_or_else(|| TrainerError::parameter("model", "a tree", "a network"))?,
        history: out.history,
        best_epoch: out.best_epoch,
    })
}
