//! The label tab's state: the pool being labelled, the session, the tree learning from it, and
//! what the page shows about them (signals, copied freely like [`crate::state::AppState`]).

use std::sync::Arc;

use ddt_core::RewardTree;
use ddt_learn::dataset::PreferenceDataset;
use ddt_learn::train_config::model_features;
use leptos::prelude::*;
use serde::{Deserialize, Serialize};

use crate::background::{Lazy, Same};
use crate::label::remote::Outbox;
use crate::label::schedule::Shown;
use crate::label::session::LabelSession;
use crate::label::training::{LiveTrainer, TrainerStatus, TreeChoice};

/// A dataset file opened for labelling.
#[derive(Debug)]
pub struct Pool {
    /// Its file name or URL.
    pub name: String,
    /// Its fingerprint (`sha256:...`): the key of its stored session.
    pub fingerprint: String,
    /// The dataset.
    pub dataset: PreferenceDataset,
    /// The observation values a reward model reads (CartPole: x and theta).
    pub features: Vec<usize>,
}

impl Pool {
    /// A pool over a read dataset.
    pub fn new(name: &str, fingerprint: String, dataset: PreferenceDataset) -> Self {
        Self {
            name: name.into(),
            fingerprint,
            features: model_features(&dataset),
            dataset,
        }
    }
}

/// The soft reward of each observation row of a pool under a tree, made in the background (on
/// an Atari pool a frame stack costs milliseconds); the previous tree's values stand in.
pub type StateRewardsOf = Lazy<(Same<RewardTree>, Same<Pool>), usize, Option<f32>>;

/// Earlier trees' rewards may stand in for a later one's on the same pool.
fn same_pool(old: &(Same<RewardTree>, Same<Pool>), new: &(Same<RewardTree>, Same<Pool>)) -> bool {
    old.1 == new.1
}

/// Signals of the label tab: the session's data and choices, with the playback, the training
/// and the timing instruments each in their own part.
#[derive(Clone, Copy)]
pub struct LabelState {
    /// The label tab is shown (else the explorer's own input panel).
    pub active: RwSignal<bool>,
    /// The pool.
    pub pool: RwSignal<Option<Arc<Pool>>>,
    /// The session over it.
    pub session: RwSignal<Option<LabelSession>>,
    /// The tree to train (depth, leaves, penalty; each defaults to the environment's).
    pub tree_choice: RwSignal<TreeChoice>,
    /// The labeller's name written into downloads.
    pub labeller: RwSignal<String>,
    /// The last problem (a bad file, storage refused); the session stays.
    pub message: RwSignal<Option<String>>,
    /// How the snippets play.
    pub playback: Playback,
    /// The tree learning from the answers.
    pub training: Training,
    /// What a frame gap or a slow answer is made of.
    pub timing: Timing,
    /// The label service this tab answers for (`?invite=`), if any.
    pub service: ServiceLink,
}

/// How the snippets play, and what the page shows beside them.
#[derive(Clone, Copy)]
pub struct Playback {
    /// Position in the clips, in steps (both sides play in step).
    pub frame: RwSignal<f64>,
    /// Playback speed (1 = the environment's 50 steps per second).
    pub speed: RwSignal<f64>,
    /// Clips are playing.
    pub playing: RwSignal<bool>,
    /// Show the tree's agreement with the pool's own labels (off: a person labelling is not
    /// shown the answers).
    pub show_answers: RwSignal<bool>,
}

/// The tree learning from the answers: in the worker, or on the page in slices.
#[derive(Clone, Copy)]
pub struct Training {
    /// The page's own trainer (not `Send`: it lives on the page's thread), where no worker runs.
    pub trainer: StoredValue<Option<LiveTrainer>, LocalStorage>,
    /// The worker that trains off the page's thread (none: the page trains in time slices).
    #[cfg(target_arch = "wasm32")]
    pub worker: StoredValue<Option<crate::label::worker::LabelWorker>, LocalStorage>,
    /// The trainer's latest numbers.
    pub status: RwSignal<Option<TrainerStatus>>,
    /// The trainer's tree, as shown under the snippets and in the explorer.
    pub tree: RwSignal<Option<Arc<RewardTree>>>,
    /// Its rewards of the snippets' states.
    pub state_rewards: StateRewardsOf,
    /// The tree's accuracy on the pool's own validation labels (shown behind a switch).
    pub file_agreement: RwSignal<Option<f64>>,
    /// A slice of the page's own training is scheduled.
    pub scheduled: StoredValue<bool>,
    /// What the page's own training has shown ([`crate::label::schedule`], as the worker's).
    pub shown: StoredValue<Shown>,
}

/// The instruments behind the label tab's timing lines and its browser tests.
#[derive(Clone, Copy)]
pub struct Timing {
    /// When the last answer was given (`performance.now()`, ms), until the tree shows it.
    pub answered_at: StoredValue<Option<f64>>,
    /// Milliseconds from the last answer to the tree view updated.
    pub update_ms: RwSignal<Option<f64>>,
    /// Trees shown so far (each one the worker or the page's own training sent).
    pub trees_shown: RwSignal<u64>,
    /// The longest training slice and the longest tree update so far (ms): what a frame gap
    /// while training is made of.
    pub longest: RwSignal<(f64, f64)>,
}

impl LabelState {
    /// Fresh state: no pool.
    pub fn new() -> Self {
        Self {
            active: RwSignal::new(false),
            pool: RwSignal::new(None),
            session: RwSignal::new(None),
            tree_choice: RwSignal::new(TreeChoice::default()),
            labeller: RwSignal::new("anonymous".into()),
            message: RwSignal::new(None),
            playback: Playback {
                frame: RwSignal::new(0.0),
                speed: RwSignal::new(1.0),
                playing: RwSignal::new(true),
                show_answers: RwSignal::new(false),
            },
            training: Training {
                trainer: StoredValue::new_local(None),
                #[cfg(target_arch = "wasm32")]
                worker: StoredValue::new_local(None),
                status: RwSignal::new(None),
                tree: RwSignal::new(None),
                state_rewards: Lazy::new(same_pool),
                file_agreement: RwSignal::new(None),
                scheduled: StoredValue::new(false),
                shown: StoredValue::new(Shown::default()),
            },
            timing: Timing {
                answered_at: StoredValue::new(None),
                update_ms: RwSignal::new(None),
                trees_shown: RwSignal::new(0),
                longest: RwSignal::new((0.0, 0.0)),
            },
            service: ServiceLink::new(),
        }
    }
}

impl Default for LabelState {
    fn default() -> Self {
        Self::new()
    }
}

/// What joining gave this browser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joined {
    /// The annotator's token.
    pub token: String,
    /// Their id.
    pub annotator: i64,
    /// Their name.
    pub name: String,
}

/// The label service's client: who joined, the batch's pool pairs, the outbox, the connection
/// ([`crate::label::service_link`], [`crate::label::service_batches`]).
#[derive(Clone, Copy)]
pub struct ServiceLink {
    /// Joined (None: the tab labels a file, not for a service).
    pub joined: RwSignal<Option<Joined>>,
    /// Pool pair of each pair of the batch on screen.
    pub source_pairs: RwSignal<Vec<usize>>,
    /// Answers not yet acknowledged.
    pub outbox: RwSignal<Outbox>,
    /// The service answered the last request.
    pub online: RwSignal<bool>,
    /// The service has nothing more for this person.
    pub finished: RwSignal<bool>,
    /// A send loop runs.
    pub sending: StoredValue<bool>,
    /// An IndexedDB write runs (and another is wanted after it).
    pub saving: StoredValue<(bool, bool)>,
    /// A batch is being fetched.
    pub fetching: StoredValue<bool>,
    /// When the pair on screen was shown (ms since the epoch).
    pub shown_at: StoredValue<f64>,
}

impl ServiceLink {
    /// Not joined.
    pub fn new() -> Self {
        Self {
            joined: RwSignal::new(None),
            source_pairs: RwSignal::new(Vec::new()),
            outbox: RwSignal::new(Outbox::default()),
            online: RwSignal::new(true),
            finished: RwSignal::new(false),
            sending: StoredValue::new(false),
            saving: StoredValue::new((false, false)),
            fetching: StoredValue::new(false),
            shown_at: StoredValue::new(0.0),
        }
    }
}

impl Default for ServiceLink {
    fn default() -> Self {
        Self::new()
    }
}
