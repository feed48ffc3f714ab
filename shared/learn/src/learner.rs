//! A model being trained, one optimiser step per batch: the [`Learner`] trait and the models
//! whose gradients are derived by hand ([`NativeLearner`]); ddt-train's burn modules are the
//! other learners.

use crate::adam::Adam;
use crate::baselines::{NativeCnn, NativeMlp};
use crate::config::{ModelConfig, NodeConfig};
use crate::error::LearnError;
use crate::loss::BatchLoss;
use crate::pairs::PairStates;
use crate::parallel::threads;
use crate::rng::Rng;
use crate::snapshot::Snapshot;
use crate::train_config::GradientEngine;
use crate::tree::{SimpleTree, SophisticatedTree};

/// A model being trained: one optimiser step per batch.
pub trait Learner {
    /// Lengths of the parameter slots (the Adam state's layout).
    fn slot_lengths(&self) -> Vec<usize>;
    /// One Adam step on `batch`; returns the loss before the step (and takes no step if it is
    /// not finite).
    fn step(&mut self, batch: &PairStates, adam: &mut Adam, lambda: f32)
        -> Result<f64, LearnError>;
    /// The current parameters.
    fn snapshot(&self) -> Snapshot;
}

/// The models that train without burn.
#[derive(Debug, Clone)]
pub enum NativeLearner {
    /// A simple-node tree.
    Simple(SimpleTree),
    /// A sophisticated-node tree.
    Sophisticated(SophisticatedTree),
    /// A CNN baseline.
    Cnn(NativeCnn),
    /// An MLP baseline.
    Mlp(NativeMlp),
}

impl NativeLearner {
    /// A freshly initialised model, or `None` when `model` trains on burn (any model under
    /// [`GradientEngine::Autodiff`]).
    pub fn init(
        model: &ModelConfig,
        gradient: GradientEngine,
        rng: &mut Rng,
    ) -> Result<Option<Self>, LearnError> {
        if gradient == GradientEngine::Autodiff {
            return Ok(None);
        }
        Ok(Some(match model {
            ModelConfig::Ddt(c) if c.node == NodeConfig::Simple => {
                Self::Simple(SimpleTree::init(c, rng)?)
            }
            ModelConfig::Ddt(c) => Self::Sophisticated(SophisticatedTree::init(c, rng)?),
            ModelConfig::Cnn(c) => Self::Cnn(NativeCnn::init(c, rng)?),
            ModelConfig::Mlp(c) => Self::Mlp(NativeMlp::init(c, rng)?),
        }))
    }

    /// The model a snapshot holds, or `None` when it trains on burn.
    pub fn from_snapshot(
        s: &Snapshot,
        gradient: GradientEngine,
    ) -> Result<Option<Self>, LearnError> {
        Ok(match s {
            Snapshot::SimpleTree(t) => Some(Self::Simple(t.clone())),
            Snapshot::SophisticatedTree(t) => Some(Self::Sophisticated(t.clone())),
            Snapshot::Burn {
                config: ModelConfig::Cnn(c),
                params,
            } if gradient == GradientEngine::Auto => {
                Some(Self::Cnn(NativeCnn::new(c, params.clone())?))
            }
            Snapshot::Burn {
                config: ModelConfig::Mlp(c),
                params,
            } if gradient == GradientEngine::Auto => {
                Some(Self::Mlp(NativeMlp::new(c, params.clone())?))
            }
            Snapshot::Burn { .. } => None,
        })
    }
}

/// The batch's total loss; the optimiser step `apply` is taken only when it is finite.
fn stepped(loss: BatchLoss, apply: impl FnOnce()) -> f64 {
    let total = loss.total();
    if total.is_finite() {
        apply();
    }
    total
}

impl Learner for NativeLearner {
    fn slot_lengths(&self) -> Vec<usize> {
        match self {
            Self::Simple(t) => t.slot_lengths(),
            Self::Sophisticated(t) => t.slot_lengths(),
            Self::Cnn(t) => t.slot_lengths(),
            Self::Mlp(t) => t.slot_lengths(),
        }
    }

    fn step(
        &mut self,
        batch: &PairStates,
        adam: &mut Adam,
        lambda: f32,
    ) -> Result<f64, LearnError> {
        let batch = batch.as_batch();
        let total = match self {
            Self::Simple(t) => {
                let (loss, grads) = t.loss_and_grads(&batch, lambda);
                stepped(loss, || t.apply(adam, &grads))
            }
            Self::Sophisticated(t) => {
                let (loss, grads) = t.loss_and_grads(&batch, lambda, threads())?;
                stepped(loss, || t.apply(adam, &grads))
            }
            Self::Cnn(t) => {
                let (loss, grads) = t.loss_and_grads(&batch, threads())?;
                stepped(loss, || t.apply(adam, &grads))
            }
            Self::Mlp(t) => {
                let (loss, grads) = t.loss_and_grads(&batch)?;
                stepped(loss, || t.apply(adam, &grads))
            }
        };
        Ok(total)
    }

    fn snapshot(&self) -> Snapshot {
        match self {
            Self::Simple(t) => Snapshot::SimpleTree(t.clone()),
            Self::Sophisticated(t) => Snapshot::SophisticatedTree(t.clone()),
            Self::Cnn(t) => Snapshot::Burn {
                config: ModelConfig::Cnn(t.config().clone()),
                params: t.params().to_vec(),
            },
            Self::Mlp(t) => Snapshot::Burn {
                config: ModelConfig::Mlp(t.config().clone()),
                params: t.params().to_vec(),
            },
        }
    }
}
