//! A pool's batches: the dataset files it was made from and grew by, in order (the first is
//! the upload; the loop appends one per round). A batch is named by its file's fingerprint,
//! so the same file sent twice (a loop resumed after a crash) adds nothing the second time.

use sqlx::any::AnyRow;
use sqlx::{Any, Row, Transaction};

use crate::error::ServiceError;
use crate::store::Store;

/// One batch of a pool.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchRow {
    /// The pool.
    pub pool_id: i64,
    /// The batch file's fingerprint (`sha256:...`).
    pub fingerprint: String,
    /// The pool pair its first pair became.
    pub first_pair: i64,
    /// Its pairs (pool pairs `first_pair .. first_pair + pairs`).
    pub pairs: i64,
    /// When it was added.
    pub created_ms: i64,
}

/// Inserts `b` inside `tx`.
pub(crate) async fn insert_batch(
    tx: &mut Transaction<'_, Any>,
    b: &BatchRow,
) -> Result<(), ServiceError> {
    sqlx::query(
        "INSERT INTO pool_batches (pool_id, fingerprint, first_pair, pairs, created_ms) \
         VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(b.pool_id)
    .bind(&b.fingerprint)
    .bind(b.first_pair)
    .bind(b.pairs)
    .bind(b.created_ms)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

fn batch_row(r: &AnyRow) -> Result<BatchRow, sqlx::Error> {
    Ok(BatchRow {
        pool_id: r.try_get("pool_id")?,
        fingerprint: r.try_get("fingerprint")?,
        first_pair: r.try_get("first_pair")?,
        pairs: r.try_get("pairs")?,
        created_ms: r.try_get("created_ms")?,
    })
}

impl Store {
    /// Every batch, by pool and then in the order they were added.
    pub async fn batches(&self) -> Result<Vec<BatchRow>, ServiceError> {
        let rows = sqlx::query(
            "SELECT pool_id, fingerprint, first_pair, pairs, created_ms FROM pool_batches \
             ORDER BY pool_id, first_pair",
        )
        .fetch_all(&self.pool)
        .await?;
        Ok(rows.iter().map(batch_row).collect::<Result<_, _>>()?)
    }

    /// Replaces pool `batch.pool_id`'s file by `file` (the pool grown by `batch`, now
    /// `fingerprint` and `pairs` pairs) and records the batch, in one transaction.
    pub async fn grow_pool(
        &self,
        batch: &BatchRow,
        file: &[u8],
        fingerprint: &str,
        pairs: i64,
    ) -> Result<(), ServiceError> {
        let mut tx = self.pool.begin().await?;
        sqlx::query("UPDATE pools SET file = $1, fingerprint = $2, pairs = $3 WHERE id = $4")
            .bind(file.to_vec())
            .bind(fingerprint)
            .bind(pairs)
            .bind(batch.pool_id)
            .execute(&mut *tx)
            .await?;
        insert_batch(&mut tx, batch).await?;
        tx.commit().await?;
        Ok(())
    }
}
