//! The rows the service reads and writes, and the queries that move them.

use sqlx::any::AnyRow;
use sqlx::Row;

use crate::answer::Answer;
use crate::error::ServiceError;
use crate::store::{Backend, Store};

/// A pool as stored, without its file.
#[derive(Debug, Clone, PartialEq)]
pub struct PoolRow {
    /// Its id.
    pub id: i64,
    /// The name it was uploaded under.
    pub name: String,
    /// The dataset file's fingerprint.
    pub fingerprint: String,
    /// The dataset's environment.
    pub environment: String,
    /// How many pairs it has.
    pub pairs: i64,
    /// How many people answer each pair.
    pub overlap: i64,
    /// How the next pair is chosen (`random` / `uncertain`).
    pub rule: String,
    /// How long a handed-out pair stays with its annotator.
    pub lease_ms: i64,
    /// Seeds the pool's random order.
    pub seed: i64,
    /// When it was uploaded.
    pub created_ms: i64,
}

/// A pool to store.
#[derive(Debug, Clone)]
pub struct NewPool {
    /// Everything but the id.
    pub row: PoolRow,
    /// The dataset file, as uploaded.
    pub file: Vec<u8>,
}

/// An invite link's record.
#[derive(Debug, Clone, PartialEq)]
pub struct InviteRow {
    /// Its id.
    pub id: i64,
    /// The pool it opens.
    pub pool_id: i64,
    /// The annotator's name.
    pub name: String,
    /// SHA-256 of its secret, hex.
    pub secret_hash: String,
    /// It cannot be used after this.
    pub expires_ms: i64,
    /// The admin took it back (its annotator's token stops working too).
    pub revoked: bool,
    /// When it was made.
    pub created_ms: i64,
}

/// A person who joined through an invite.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotatorRow {
    /// Its id.
    pub id: i64,
    /// The pool they label.
    pub pool_id: i64,
    /// The invite they joined with.
    pub invite_id: i64,
    /// Their name.
    pub name: String,
    /// SHA-256 of their token's secret, hex.
    pub secret_hash: String,
    /// When they joined.
    pub joined_ms: i64,
}

/// A pair handed to an annotator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssignmentRow {
    /// Who.
    pub annotator_id: i64,
    /// The pool pair.
    pub pair: i64,
    /// When.
    pub assigned_ms: i64,
}

/// One answer as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct AnswerRow {
    /// The id the client generated (a retry carries the same one).
    pub client_id: String,
    /// The pool.
    pub pool_id: i64,
    /// The pool pair.
    pub pair: i64,
    /// Who answered.
    pub annotator_id: i64,
    /// What they pressed.
    pub answer: Answer,
    /// The pair's `b` was on the left.
    pub shown_swapped: bool,
    /// How long they looked, milliseconds.
    pub took_ms: i64,
    /// When the service received it.
    pub received_ms: i64,
}

/// A write the batching writer commits.
#[derive(Debug, Clone)]
pub enum Write {
    /// A pair handed out.
    Assign(AssignmentRow),
    /// An answer.
    Answer(AnswerRow),
}

fn pool_row(r: &AnyRow) -> Result<PoolRow, sqlx::Error> {
    Ok(PoolRow {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        fingerprint: r.try_get("fingerprint")?,
        environment: r.try_get("environment")?,
        pairs: r.try_get("pairs")?,
        overlap: r.try_get("overlap")?,
        rule: r.try_get("rule")?,
        lease_ms: r.try_get("lease_ms")?,
        seed: r.try_get("seed")?,
        created_ms: r.try_get("created_ms")?,
    })
}

fn answer_row(r: &AnyRow) -> Result<AnswerRow, ServiceError> {
    let text: String = r.try_get("answer")?;
    Ok(AnswerRow {
        client_id: r.try_get("client_id")?,
        pool_id: r.try_get("pool_id")?,
        pair: r.try_get("pair")?,
        annotator_id: r.try_get("annotator_id")?,
        answer: Answer::parse(&text).ok_or_else(|| ServiceError::Corrupt {
            what: "answers.answer".into(),
            found: text.clone(),
        })?,
        shown_swapped: r.try_get::<i64, _>("shown_swapped")? != 0,
        took_ms: r.try_get("took_ms")?,
        received_ms: r.try_get("received_ms")?,
    })
}

impl Store {
    /// Makes `hash` the only admin token.
    pub async fn set_admin_token(&self, hash: &str, now_ms: i64) -> Result<(), ServiceError> {
        let mut tx = self.pool.begin().await?;
        sqlx::query("DELETE FROM admin_tokens")
            .execute(&mut *tx)
            .await?;
        sqlx::query("INSERT INTO admin_tokens (token_hash, created_ms) VALUES ($1, $2)")
            .bind(hash)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Stores a pool and its first batch (the file as uploaded); returns its id. A taken name
    /// is refused.
    pub async fn insert_pool(&self, p: &NewPool) -> Result<i64, ServiceError> {
        let r = &p.row;
        let mut tx = self.pool.begin().await?;
        let id: i64 = sqlx::query(
            "INSERT INTO pools (name, file, fingerprint, environment, pairs, overlap, rule, \
             lease_ms, seed, created_ms) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) \
             ON CONFLICT (name) DO NOTHING RETURNING id",
        )
        .bind(&r.name)
        .bind(p.file.clone())
        .bind(&r.fingerprint)
        .bind(&r.environment)
        .bind(r.pairs)
        .bind(r.overlap)
        .bind(&r.rule)
        .bind(r.lease_ms)
        .bind(r.seed)
        .bind(r.created_ms)
        .fetch_optional(&mut *tx)
        .await?
        .ok_or_else(|| ServiceError::Conflict(format!("a pool named {:?} exists already", r.name)))?
        .try_get(0)?;
        let first = crate::store::BatchRow {
            pool_id: id,
            fingerprint: r.fingerprint.clone(),
            first_pair: 0,
            pairs: r.pairs,
            created_ms: r.created_ms,
        };
        crate::store::batches::insert_batch(&mut tx, &first).await?;
        tx.commit().await?;
        Ok(id)
    }

    /// Every pool, oldest first.
    pub async fn pools(&self) -> Result<Vec<PoolRow>, ServiceError> {
        let rows = sqlx::query(
            "SELECT id, name, fingerprint, environment, pairs, overlap, rule, lease_ms, seed, \
             created_ms FROM pools ORDER BY id",
        )
        .fetch_all(&self.pool)
        .await?;
        Ok(rows.iter().map(pool_row).collect::<Result<_, _>>()?)
    }

    /// A pool's dataset file.
    pub async fn pool_file(&self, id: i64) -> Result<Vec<u8>, ServiceError> {
        let row = sqlx::query("SELECT file FROM pools WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| ServiceError::NotFound(format!("no pool {id}")))?;
        Ok(row.try_get(0)?)
    }

    /// Stores an invite; returns its id.
    pub async fn insert_invite(&self, i: &InviteRow) -> Result<i64, ServiceError> {
        let row = sqlx::query(
            "INSERT INTO invites (pool_id, name, secret_hash, expires_ms, revoked, created_ms) \
             VALUES ($1, $2, $3, $4, $5, $6) RETURNING id",
        )
        .bind(i.pool_id)
        .bind(&i.name)
        .bind(&i.secret_hash)
        .bind(i.expires_ms)
        .bind(i64::from(i.revoked))
        .bind(i.created_ms)
        .fetch_one(&self.pool)
        .await?;
        Ok(row.try_get(0)?)
    }

    /// Takes an invite back.
    pub async fn revoke_invite(&self, id: i64) -> Result<(), ServiceError> {
        sqlx::query("UPDATE invites SET revoked = $1 WHERE id = $2")
            .bind(1i64)
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Every invite.
    pub async fn invites(&self) -> Result<Vec<InviteRow>, ServiceError> {
        let rows = sqlx::query(
            "SELECT id, pool_id, name, secret_hash, expires_ms, revoked, created_ms FROM invites \
             ORDER BY id",
        )
        .fetch_all(&self.pool)
        .await?;
        let row = |r: &AnyRow| -> Result<InviteRow, sqlx::Error> {
            Ok(InviteRow {
                id: r.try_get("id")?,
                pool_id: r.try_get("pool_id")?,
                name: r.try_get("name")?,
                secret_hash: r.try_get("secret_hash")?,
                expires_ms: r.try_get("expires_ms")?,
                revoked: r.try_get::<i64, _>("revoked")? != 0,
                created_ms: r.try_get("created_ms")?,
            })
        };
        Ok(rows.iter().map(row).collect::<Result<_, _>>()?)
    }

    /// Stores the annotator an invite made; None when the invite was used already.
    pub async fn insert_annotator(&self, a: &AnnotatorRow) -> Result<Option<i64>, ServiceError> {
        let row = sqlx::query(
            "INSERT INTO annotators (pool_id, invite_id, name, secret_hash, joined_ms) \
             VALUES ($1, $2, $3, $4, $5) ON CONFLICT (invite_id) DO NOTHING RETURNING id",
        )
        .bind(a.pool_id)
        .bind(a.invite_id)
        .bind(&a.name)
        .bind(&a.secret_hash)
        .bind(a.joined_ms)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.map(|r| r.try_get(0)).transpose()?)
    }

    /// Every annotator.
    pub async fn annotators(&self) -> Result<Vec<AnnotatorRow>, ServiceError> {
        let rows = sqlx::query(
            "SELECT id, pool_id, invite_id, name, secret_hash, joined_ms FROM annotators ORDER BY id",
        )
        .fetch_all(&self.pool)
        .await?;
        let row = |r: &AnyRow| -> Result<AnnotatorRow, sqlx::Error> {
            Ok(AnnotatorRow {
                id: r.try_get("id")?,
                pool_id: r.try_get("pool_id")?,
                invite_id: r.try_get("invite_id")?,
                name: r.try_get("name")?,
                secret_hash: r.try_get("secret_hash")?,
                joined_ms: r.try_get("joined_ms")?,
            })
        };
        Ok(rows.iter().map(row).collect::<Result<_, _>>()?)
    }

    /// Every assignment.
    pub async fn assignments(&self) -> Result<Vec<AssignmentRow>, ServiceError> {
        let rows = sqlx::query("SELECT annotator_id, pair, assigned_ms FROM assignments")
            .fetch_all(&self.pool)
            .await?;
        let row = |r: &AnyRow| -> Result<AssignmentRow, sqlx::Error> {
            Ok(AssignmentRow {
                annotator_id: r.try_get("annotator_id")?,
                pair: r.try_get("pair")?,
                assigned_ms: r.try_get("assigned_ms")?,
            })
        };
        Ok(rows.iter().map(row).collect::<Result<_, _>>()?)
    }

    /// Every answer (of one pool when given), in the order received.
    pub async fn answers(&self, pool: Option<i64>) -> Result<Vec<AnswerRow>, ServiceError> {
        let sql = "SELECT client_id, pool_id, pair, annotator_id, answer, shown_swapped, took_ms, \
                   received_ms FROM answers";
        let rows = match pool {
            Some(p) => {
                sqlx::query(&format!("{sql} WHERE pool_id = $1 ORDER BY id"))
                    .bind(p)
                    .fetch_all(&self.pool)
                    .await?
            }
            None => {
                sqlx::query(&format!("{sql} ORDER BY id"))
                    .fetch_all(&self.pool)
                    .await?
            }
        };
        rows.iter().map(answer_row).collect()
    }

    /// Commits `writes` in one transaction; per write, whether it added a row (false: the
    /// row was there already, a retried answer or a repeated assignment).
    pub async fn commit(&self, writes: &[Write]) -> Result<Vec<bool>, ServiceError> {
        let mut tx = self.pool.begin().await?;
        let mut added = Vec::with_capacity(writes.len());
        for w in writes {
            let done = match w {
                Write::Assign(a) => sqlx::query(
                    "INSERT INTO assignments (annotator_id, pair, assigned_ms) VALUES ($1, $2, $3) \
                     ON CONFLICT DO NOTHING",
                )
                .bind(a.annotator_id)
                .bind(a.pair)
                .bind(a.assigned_ms)
                .execute(&mut *tx)
                .await?,
                Write::Answer(a) => sqlx::query(
                    "INSERT INTO answers (client_id, pool_id, pair, annotator_id, answer, \
                     shown_swapped, took_ms, received_ms) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
                     ON CONFLICT DO NOTHING",
                )
                .bind(&a.client_id)
                .bind(a.pool_id)
                .bind(a.pair)
                .bind(a.annotator_id)
                .bind(a.answer.name())
                .bind(i64::from(a.shown_swapped))
                .bind(a.took_ms)
                .bind(a.received_ms)
                .execute(&mut *tx)
                .await?,
            };
            added.push(done.rows_affected() == 1);
        }
        tx.commit().await?;
        Ok(added)
    }

    /// Records an export.
    pub async fn insert_export(
        &self,
        pool_id: i64,
        labels: &str,
        answers: i64,
        fingerprint: &str,
        now_ms: i64,
    ) -> Result<(), ServiceError> {
        sqlx::query(
            "INSERT INTO exports (pool_id, labels, answers, fingerprint, created_ms) \
             VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(pool_id)
        .bind(labels)
        .bind(answers)
        .bind(fingerprint)
        .bind(now_ms)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// SQLite's page count (the file's size in pages); PostgreSQL's database size in 4 KiB
    /// pages.
    pub async fn page_count(&self) -> Result<u64, ServiceError> {
        let sql = match self.backend {
            Backend::Sqlite => "SELECT page_count FROM pragma_page_count()",
            Backend::Postgres => "SELECT pg_database_size(current_database()) / 4096",
        };
        let n: i64 = sqlx::query(sql).fetch_one(&self.pool).await?.try_get(0)?;
        Ok(n as u64)
    }

    /// The admin token hashes (one).
    pub async fn admin_hashes(&self) -> Result<Vec<String>, ServiceError> {
        let rows = sqlx::query("SELECT token_hash FROM admin_tokens")
            .fetch_all(&self.pool)
            .await?;
        Ok(rows
            .iter()
            .map(|r| r.try_get(0))
            .collect::<Result<_, _>>()?)
    }
}

impl Backend {
    /// The name messages use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sqlite => "SQLite",
            Self::Postgres => "PostgreSQL",
        }
    }
}
