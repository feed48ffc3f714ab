//! Growing a pool by a batch of pairs (`POST /api/pools/{id}/pairs`): the RLHF loop posts each
//! round's queries to one pool, so the people it invited keep one link for the whole run and
//! their tab finds the new pairs when they come. The pool's earlier pairs keep their numbers;
//! the batch's pairs follow them, its clips appended as `ddt-train`'s loop concatenates
//! datasets. The same file twice adds nothing (a batch is named by its fingerprint).

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::file::{dataset_bytes, fingerprint, parse_dataset};
use ddt_learn::dataset::{PreferenceDataset, Split};
use ddt_learn::rlhf::labels::concatenated;
use ddt_learn::rng::Rng;

use crate::error::ServiceError;
use crate::service::pools::summary;
use crate::service::{PoolSummary, Service};
use crate::store::BatchRow;

/// A batch of a pool, as the API gives it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Batch {
    /// The pool, after the batch.
    pub pool: PoolSummary,
    /// The batch file's fingerprint (its name).
    pub fingerprint: String,
    /// The pool pair its first pair is.
    pub first_pair: usize,
    /// Its pairs: pool pairs `first_pair .. first_pair + pairs`.
    pub pairs: usize,
    /// Whether this request added it (false: it was there already).
    pub added: bool,
}

/// How far a batch's pairs are answered (in a pool's stats).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct BatchStats {
    /// The batch file's fingerprint.
    pub fingerprint: String,
    /// Its first pool pair.
    pub first_pair: usize,
    /// Its pairs.
    pub pairs: usize,
    /// Of its pairs handed out (its training pairs), those with an answer that is not a skip.
    pub answered: usize,
    /// ... and those with `overlap` such answers.
    pub complete: usize,
    /// Its pairs handed out.
    pub to_label: usize,
}

/// Checks that `batch` can follow `pool`'s pairs: the same environment, feature names and
/// observation shape (the concatenation checks the store).
fn check_batch(
    pool: &PreferenceDataset,
    batch: &PreferenceDataset,
    name: &str,
) -> Result<(), ServiceError> {
    let field = |f: &str| format!("batch for pool {name:?}: {f}");
    if batch.meta.environment != pool.meta.environment {
        return Err(ServiceError::bad(
            field("metadata.environment"),
            format!("{:?} (the pool's)", pool.meta.environment),
            format!("{:?}", batch.meta.environment),
        ));
    }
    if batch.meta.feature_names != pool.meta.feature_names {
        return Err(ServiceError::bad(
            field("metadata.feature_names"),
            format!("{:?} (the pool's)", pool.meta.feature_names),
            format!("{:?}", batch.meta.feature_names),
        ));
    }
    if batch.pairs.is_empty() {
        return Err(ServiceError::bad(field("pairs"), "at least one pair", 0));
    }
    Ok(())
}

impl Service {
    /// Grows `pool` by the pairs of `file` (a dataset file of the pool's environment), unless
    /// a batch with its fingerprint is there already. The grown pool may hold `max_bytes`.
    pub async fn add_pairs(
        &self,
        pool: i64,
        file: &[u8],
        max_bytes: usize,
    ) -> Result<Batch, ServiceError> {
        let _one_at_a_time = self.growing.lock().await;
        let key = fingerprint(file);
        let (old, row) = {
            let hub = self.hub();
            let p = hub
                .pools
                .get(&pool)
                .ok_or_else(|| ServiceError::NotFound(format!("no pool {pool}")))?;
            if let Some(b) = p.batches.iter().find(|b| b.fingerprint == key) {
                return Ok(batch_out(summary(p), b, false));
            }
            (p.dataset.clone(), p.row.clone())
        };
        let upload = parse_dataset(Path::new(&format!("{}+batch", row.name)), file)?;
        check_batch(&old, &upload, &row.name)?;
        let grown = concatenated(&old, &upload)?;
        let bytes = dataset_bytes(Path::new(&row.name), &grown)?;
        if bytes.len() > max_bytes {
            return Err(ServiceError::TooLarge { limit: max_bytes });
        }
        let batch = BatchRow {
            pool_id: pool,
            fingerprint: key,
            first_pair: old.pairs.len() as i64,
            pairs: upload.pairs.len() as i64,
            created_ms: crate::clock::now_ms(),
        };
        let grown_print = fingerprint(&bytes);
        self.store
            .grow_pool(&batch, &bytes, &grown_print, grown.pairs.len() as i64)
            .await?;
        let mut hub = self.hub();
        let p = hub
            .pools
            .get_mut(&pool)
            .ok_or_else(|| ServiceError::NotFound(format!("no pool {pool}")))?;
        let first = old.pairs.len();
        let mut order: Vec<usize> = upload
            .pair_indices(Split::Train)
            .into_iter()
            .map(|k| first + k)
            .collect();
        Rng::new((p.row.seed as u64).wrapping_add(first as u64)).shuffle(&mut order);
        p.queue.extend(order, grown.pairs.len());
        p.row.fingerprint = grown_print;
        p.row.pairs = grown.pairs.len() as i64;
        p.dataset = Arc::new(grown);
        p.batches.push(batch.clone());
        Ok(batch_out(summary(p), &batch, true))
    }
}

fn batch_out(pool: PoolSummary, b: &BatchRow, added: bool) -> Batch {
    Batch {
        pool,
        fingerprint: b.fingerprint.clone(),
        first_pair: b.first_pair as usize,
        pairs: b.pairs as usize,
        added,
    }
}

/// Per batch of `dataset`'s pool: how many of its handed-out pairs have answers
/// (`per_pair`: non-skip answers per pool pair) and how many have `overlap` of them.
pub(crate) fn batch_stats(
    batches: &[BatchRow],
    dataset: &PreferenceDataset,
    per_pair: &std::collections::BTreeMap<i64, usize>,
    overlap: usize,
) -> Vec<BatchStats> {
    batches
        .iter()
        .map(|b| {
            let range = b.first_pair..b.first_pair + b.pairs;
            let handed: Vec<i64> = range
                .filter(|&p| {
                    dataset
                        .pairs
                        .get(p as usize)
                        .is_some_and(|r| r.split == Split::Train)
                })
                .collect();
            let n = |p: &i64| per_pair.get(p).copied().unwrap_or(0);
            BatchStats {
                fingerprint: b.fingerprint.clone(),
                first_pair: b.first_pair as usize,
                pairs: b.pairs as usize,
                answered: handed.iter().filter(|p| n(p) > 0).count(),
                complete: handed.iter().filter(|p| n(p) >= overlap).count(),
                to_label: handed.len(),
            }
        })
        .collect()
}
