//! The label tab's training off the page's thread: a Web Worker (the `label-worker` binary, built
//! by trunk beside the explorer) holds the pool and a [`LiveTrainer`], trains on every batch of
//! answers the page sends, and posts the best tree back (at most every [`POST_EVERY_MS`], and
//! when training stops), or, when no better tree would come within about [`LIVE_EVERY_MS`], the
//! tree in training as it stands. Messages both ways are [`Request`] / [`Reply`] values through
//! serde-wasm-bindgen; the pool's bytes go over once, transferred. The page falls back to
//! training in its own time slices where no worker starts.

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::human::{HumanLabel, LabellingInfo};

use crate::label_training::{TrainerStatus, TreeChoice};

/// The worker posts a changed tree at most this often (ms).
pub const POST_EVERY_MS: f64 = 250.0;
/// The worker posts the tree in training as it stands when no better tree would otherwise have
/// come for this long by the end of its next training step, so the tree panel changes at
/// least once a second while training runs (an epoch on an Atari pool takes seconds in wasm,
/// one step of [`crate::label_training::CONV_BATCH_PAIRS`] pairs 0.2-0.6 s, and answers that
/// come faster restart the epoch).
pub const LIVE_EVERY_MS: f64 = 850.0;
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
    /// A tree (the best so far, or the one in training), and the numbers. It crosses as the
    /// tree worker's pieces ([`crate::tree_worker::encode`]): the page puts the weights back
    /// and validates instead of parsing the JSON of every node on its own thread.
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

/// What the worker posts after a slice of training.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Post {
    /// The best tree (a new one, or again after a mid-epoch one once training stops).
    Best,
    /// The tree in training, mid-epoch.
    Live,
    /// Only the numbers.
    Status,
    /// Nothing yet (the last post was under [`POST_EVERY_MS`] ago).
    Nothing,
}

/// The moment after a slice of training, as [`what_to_post`] weighs it (times in ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostClock {
    /// Since the last post.
    pub since_post: f64,
    /// Since the last tree posted.
    pub since_tree: f64,
    /// Until the worker's next look (after its rest and the next training step), estimated.
    pub next_look: f64,
}

/// What to post: `best_is_new` whether the best tree is one the page has not had,
/// `showing_live` whether the page shows a mid-epoch tree.
pub fn what_to_post(
    clock: PostClock,
    best_is_new: bool,
    running: bool,
    showing_live: bool,
) -> Post {
    if running && clock.since_post < POST_EVERY_MS {
        return Post::Nothing;
    }
    if best_is_new || !running && showing_live {
        return Post::Best;
    }
    // Waiting for the next step would leave the panel unchanged past LIVE_EVERY_MS.
    if running && clock.since_tree + clock.next_look >= LIVE_EVERY_MS {
        return Post::Live;
    }
    Post::Status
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

#[cfg(target_arch = "wasm32")]
mod browser;

#[cfg(test)]
mod tests {
    use super::{what_to_post, Post, PostClock, LIVE_EVERY_MS, POST_EVERY_MS};

    #[test]
    fn a_slow_epoch_shows_its_tree_mid_epoch_and_the_best_one_at_the_end() {
        let clock = |since_post, since_tree, next_look| PostClock {
            since_post,
            since_tree,
            next_look,
        };
        let soon = POST_EVERY_MS / 2.0;
        let late = LIVE_EVERY_MS + 1.0;
        // Within the post interval nothing goes while training runs.
        assert_eq!(
            what_to_post(clock(soon, late, 0.0), true, true, false),
            Post::Nothing
        );
        // A new best tree goes first; without one, the tree in training once a second.
        assert_eq!(
            what_to_post(clock(late, late, 0.0), true, true, false),
            Post::Best
        );
        assert_eq!(
            what_to_post(clock(late, late, 0.0), false, true, false),
            Post::Live
        );
        let half = LIVE_EVERY_MS / 2.0;
        assert_eq!(
            what_to_post(clock(late, half, 10.0), false, true, true),
            Post::Status,
            "the next look comes in time"
        );
        assert_eq!(
            what_to_post(clock(late, half, 700.0), false, true, true),
            Post::Live,
            "the next look would be too late (a long Atari step, a busy machine): post now"
        );
        // When training stops, a page showing a mid-epoch tree gets the best one back.
        assert_eq!(
            what_to_post(clock(soon, soon, 0.0), false, false, true),
            Post::Best
        );
        assert_eq!(
            what_to_post(clock(soon, soon, 0.0), false, false, false),
            Post::Status
        );
    }
}

#[cfg(target_arch = "wasm32")]
pub use browser::{serve, LabelWorker};
