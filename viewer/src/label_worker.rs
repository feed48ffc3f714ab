//! The label tab's training off the page's thread: a Web Worker (the `label-worker` binary, built
//! by trunk beside the explorer) holds the pool and a [`LiveTrainer`], trains on every batch of
//! answers the page sends, and posts the best tree back (at most every [`POST_EVERY_MS`], and
//! when training stops). Messages both ways are [`Request`] / [`Reply`] values through
//! serde-wasm-bindgen; the pool's bytes go over once, transferred. The page falls back to
//! training in its own time slices where no worker starts.

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::human::{HumanLabel, LabellingInfo};

use crate::label_training::{TrainerStatus, TreeChoice};

/// The worker posts a changed tree at most this often (ms).
pub const POST_EVERY_MS: f64 = 250.0;
/// Milliseconds of training between looks at the worker's message queue.
pub const WORKER_SLICE_MS: f64 = 30.0;
/// Milliseconds the worker rests after each slice: at most 60% of a core, so on a 2-core
/// machine the page's thread and its compositor keep theirs.
pub const WORKER_REST_MS: i32 = 20;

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
    /// The best tree so far, and the numbers.
    Tree {
        /// The tree file's JSON.
        json: String,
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
        }
    }
}

#[cfg(target_arch = "wasm32")]
mod browser;

#[cfg(target_arch = "wasm32")]
pub use browser::{serve, LabelWorker};
