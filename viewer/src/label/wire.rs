//! The label worker's messages: what the page asks ([`Request`]) and what the worker tells it
//! ([`Reply`]), through serde-wasm-bindgen; the pool's bytes go over once, transferred, and a
//! tree crosses as [`crate::tree_wire`]'s pieces.

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::human::{HumanLabel, LabellingInfo};

use crate::label::training::{TrainerStatus, TreeChoice};

/// What the page asks the worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Request {
    /// Read this pool (its bytes follow in the message's `bytes` field, a transferred
    /// `Uint8Array`) and start a trainer for it.
    Open {
        /// The file's name, for errors.
        name: String,
        /// The tree to train.
        tree: TreeChoice,
    },
    /// Start over with this tree on the open pool.
    Model {
        /// The tree to train.
        tree: TreeChoice,
    },
    /// Train on these answers (restarting from the best tree so far).
    Labels {
        /// The answers so far.
        labels: Vec<HumanLabel>,
        /// The session's labelling record.
        info: LabellingInfo,
    },
}

/// What the worker tells the page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reply {
    /// The worker is listening (messages sent before this would be lost).
    Ready,
    /// A request failed.
    Error {
        /// The message (the reader's or the trainer's).
        message: String,
    },
    /// A tree (the best so far, or the one in training), and the numbers, as
    /// [`crate::tree_wire::encode`]'s pieces.
    Tree {
        /// The tree with its nodes' weights taken out, as JSON.
        header: String,
        /// The nodes' weights one after another (a transferred `Float32Array` field
        /// `weights` of the message, outside serde).
        #[serde(skip)]
        weights: Vec<f32>,
        /// The trainer's status.
        status: WireStatus,
    },
    /// The numbers changed, the tree did not.
    Status {
        /// The trainer's status.
        status: WireStatus,
    },
}

/// [`TrainerStatus`] as it crosses to the page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireStatus {
    /// See [`TrainerStatus::labels`].
    pub labels: usize,
    /// See [`TrainerStatus::epochs`].
    pub epochs: usize,
    /// See [`TrainerStatus::running`].
    pub running: bool,
    /// See [`TrainerStatus::agreement`].
    pub agreement: Option<f64>,
    /// See [`TrainerStatus::live`].
    pub live: bool,
    /// The longest training step so far (ms), in the worker.
    pub longest_step_ms: f64,
}

impl WireStatus {
    /// The page's view of it.
    pub fn status(&self) -> TrainerStatus {
        TrainerStatus {
            labels: self.labels,
            epochs: self.epochs,
            running: self.running,
            agreement: self.agreement,
            live: self.live,
        }
    }
}
