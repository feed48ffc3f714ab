//! The service's state and its operations, independent of HTTP: what is stored is in the
//! database; what requests read (pools, tokens, queues, which answers exist) is kept in memory
//! behind one lock, rebuilt from the database at start, and every write goes through the
//! [`Writer`] and is acknowledged only once committed.

mod batches;
mod labelling;
mod live;
mod pools;
mod results;

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

use ddt_learn::dataset::file::parse_dataset;
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::rng::Rng;

use crate::answer::Answer;
use crate::auth::{self, TokenKind};
use crate::error::ServiceError;
use crate::queue::PairQueue;
use crate::store::{AnnotatorRow, InviteRow, PoolRow, Store};
use crate::writer::Writer;

pub use batches::{Batch, BatchStats};
pub use labelling::{Ack, AnswerIn, Handed, NextPairs};
pub use pools::{check_name, Invite, Joined, PoolParams, PoolSummary};
pub use results::{AnnotatorStats, ExportLabels, PoolStats};

/// Settings of a running service.
#[derive(Debug, Clone)]
pub struct ServiceSettings {
    /// Annotators per pair when an upload does not say.
    pub overlap: usize,
    /// How long a handed-out pair stays with its annotator when an upload does not say.
    pub lease_ms: i64,
    /// How long an invite link works.
    pub invite_ms: i64,
    /// Retrain a pool's live tree after this many new answers (0: never).
    pub retrain_every: usize,
    /// The address invite links point at (`http://127.0.0.1:8080`; empty: the address the
    /// service listens on).
    pub public_url: String,
}

/// A pool in memory.
#[derive(Debug)]
pub(crate) struct LivePool {
    pub row: PoolRow,
    pub dataset: Arc<PreferenceDataset>,
    pub queue: PairQueue,
    /// Stored answers that are not skips.
    pub answers: usize,
    /// The live tree and its training's state.
    pub live: LiveState,
    /// The files it was made from and grew by, in order.
    pub batches: Vec<crate::store::BatchRow>,
}

/// A pool's live tree: the latest, what it was trained on, whether one is training.
#[derive(Debug, Default)]
pub(crate) struct LiveState {
    pub tree: Option<crate::live_tree::LiveTree>,
    pub trained_on: usize,
    pub training: bool,
    pub trees: u64,
    pub error: Option<String>,
    /// When the last training ended, and whether a later start is already scheduled.
    pub last_done: Option<std::time::Instant>,
    pub scheduled: bool,
}

/// An answer the service knows (stored, or on its way to the database).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct KnownAnswer {
    pub annotator: i64,
    pub pair: usize,
    pub answer: Answer,
    pub shown_swapped: bool,
    pub stored: bool,
}

/// What requests read, behind one lock.
#[derive(Debug, Default)]
pub(crate) struct Hub {
    pub admin_hash: String,
    pub pools: HashMap<i64, LivePool>,
    pub invites: HashMap<i64, InviteRow>,
    pub annotators: HashMap<i64, AnnotatorRow>,
    pub answers: HashMap<String, KnownAnswer>,
    pub answered: HashMap<(i64, usize), String>,
    pub per_annotator: HashMap<i64, usize>,
}

/// The running service.
#[derive(Debug)]
pub struct Service {
    /// The database.
    pub store: Store,
    writer: Writer,
    hub: Mutex<Hub>,
    /// One pool grows at a time (a batch is checked, stored, then shown).
    growing: tokio::sync::Mutex<()>,
    /// Its settings.
    pub settings: ServiceSettings,
}

/// A pool's order of pairs before any tree: its training pairs (its validation pairs are not
/// handed out: they stay the pool's own check, as in the label tab), shuffled by its seed.
pub(crate) fn seeded_order(dataset: &PreferenceDataset, seed: i64) -> Vec<usize> {
    let mut order = dataset.pair_indices(Split::Train);
    Rng::new(seed as u64).shuffle(&mut order);
    order
}

pub(crate) fn live_pool(row: PoolRow, file: &[u8]) -> Result<LivePool, ServiceError> {
    let dataset = parse_dataset(Path::new(&row.name), file)?;
    let queue = PairQueue::new(
        seeded_order(&dataset, row.seed),
        dataset.pairs.len(),
        row.overlap as usize,
        row.lease_ms,
    );
    Ok(LivePool {
        row,
        dataset: Arc::new(dataset),
        queue,
        answers: 0,
        live: LiveState::default(),
        batches: Vec::new(),
    })
}

impl Service {
    /// Loads everything `store` holds, makes `admin_secret` the admin token's secret (None:
    /// keeps the stored one, for commands beside a running service) and starts the writer.
    pub async fn start(
        store: Store,
        admin_secret: Option<&str>,
        settings: ServiceSettings,
    ) -> Result<Arc<Self>, ServiceError> {
        let now = crate::clock::now_ms();
        let admin_hash = match admin_secret {
            Some(secret) => {
                let hash = auth::hash_secret(secret);
                store.set_admin_token(&hash, now).await?;
                hash
            }
            None => store.admin_hashes().await?.pop().unwrap_or_default(),
        };
        let mut hub = Hub {
            admin_hash,
            ..Hub::default()
        };
        for row in store.pools().await? {
            let file = store.pool_file(row.id).await?;
            hub.pools.insert(row.id, live_pool(row, &file)?);
        }
        for b in store.batches().await? {
            if let Some(p) = hub.pools.get_mut(&b.pool_id) {
                p.batches.push(b);
            }
        }
        hub.invites = store
            .invites()
            .await?
            .into_iter()
            .map(|i| (i.id, i))
            .collect();
        hub.annotators = store
            .annotators()
            .await?
            .into_iter()
            .map(|a| (a.id, a))
            .collect();
        restore_queues(&store, &mut hub, now).await?;
        let (writer, _task) = Writer::spawn(store.clone());
        Ok(Arc::new(Self {
            store,
            writer,
            hub: Mutex::new(hub),
            growing: tokio::sync::Mutex::new(()),
            settings,
        }))
    }

    pub(crate) fn hub(&self) -> MutexGuard<'_, Hub> {
        // A panic while holding the lock leaves plain data behind; keep serving it.
        self.hub.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Checks the admin token.
    pub fn check_admin(&self, token: &str) -> Result<(), ServiceError> {
        let hub = self.hub();
        match auth::parse_token(TokenKind::Admin, token) {
            Some((None, secret)) if auth::secret_matches(secret, &hub.admin_hash) => Ok(()),
            _ => Err(ServiceError::Unauthorized(
                "not the admin token (it is printed at start, or read from --admin-token-file)"
                    .into(),
            )),
        }
    }
}

/// The annotator `token` names, checked: its secret, and its invite not revoked.
pub(crate) fn annotator_of(hub: &Hub, token: &str) -> Result<AnnotatorRow, ServiceError> {
    let unknown = || ServiceError::Unauthorized("not an annotator's token of this service".into());
    let Some((Some(id), secret)) = auth::parse_token(TokenKind::Annotator, token) else {
        return Err(unknown());
    };
    let a = hub.annotators.get(&id).ok_or_else(unknown)?;
    if !auth::secret_matches(secret, &a.secret_hash) {
        return Err(unknown());
    }
    if hub.invites.get(&a.invite_id).is_some_and(|i| i.revoked) {
        return Err(ServiceError::Forbidden(format!(
            "the invite {} that {} joined with was revoked",
            a.invite_id, a.name
        )));
    }
    Ok(a.clone())
}

async fn restore_queues(store: &Store, hub: &mut Hub, now: i64) -> Result<(), ServiceError> {
    let pool_of: HashMap<i64, i64> = hub.annotators.values().map(|a| (a.id, a.pool_id)).collect();
    let mut assigned: HashMap<i64, Vec<(i64, usize, i64)>> = HashMap::new();
    for a in store.assignments().await? {
        if let Some(&pool) = pool_of.get(&a.annotator_id) {
            assigned.entry(pool).or_default().push((
                a.annotator_id,
                a.pair as usize,
                a.assigned_ms,
            ));
        }
    }
    let mut answered: HashMap<i64, Vec<(i64, usize, bool)>> = HashMap::new();
    for a in store.answers(None).await? {
        let pair = a.pair as usize;
        answered.entry(a.pool_id).or_default().push((
            a.annotator_id,
            pair,
            a.answer == Answer::Skip,
        ));
        hub.answered
            .insert((a.annotator_id, pair), a.client_id.clone());
        *hub.per_annotator.entry(a.annotator_id).or_default() += 1;
        hub.answers.insert(
            a.client_id,
            KnownAnswer {
                annotator: a.annotator_id,
                pair,
                answer: a.answer,
                shown_swapped: a.shown_swapped,
                stored: true,
            },
        );
    }
    for (id, pool) in &mut hub.pools {
        pool.answers = answered
            .get(id)
            .map_or(0, |v| v.iter().filter(|a| !a.2).count());
        pool.queue.restore(
            assigned.get(id).map_or(&[][..], |v| v),
            answered.get(id).map_or(&[][..], |v| v),
            now,
        );
    }
    Ok(())
}
