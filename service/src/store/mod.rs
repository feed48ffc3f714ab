//! Where everything the service is told is kept: one storage interface over sqlx's Any driver,
//! SQLite (a file, WAL mode, foreign keys on, every commit synced) or PostgreSQL (a server),
//! the same SQL for both but for the two words [`schema`] swaps.

pub mod batches;
pub mod rows;
pub mod schema;

use std::path::Path;
use std::str::FromStr;

use sqlx::any::{AnyConnectOptions, AnyPoolOptions};
use sqlx::{AnyPool, Executor};

use crate::error::ServiceError;

pub use batches::BatchRow;
pub use rows::{AnnotatorRow, AnswerRow, AssignmentRow, InviteRow, NewPool, PoolRow, Write};

/// Which database a [`Store`] talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// A file, through the bundled SQLite.
    Sqlite,
    /// A PostgreSQL server.
    Postgres,
}

/// Where the database is: a SQLite file path (created if missing), `sqlite://PATH`, or a
/// `postgres://` / `postgresql://` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DbLocation {
    /// The URL sqlx connects to.
    pub url: String,
    /// Its kind.
    pub backend: Backend,
}

impl DbLocation {
    /// Reads `--db`'s value.
    pub fn parse(db: &str) -> Result<Self, ServiceError> {
        let bad = |expected: &str| ServiceError::Config {
            what: "--db".into(),
            expected: expected.into(),
            found: db.into(),
        };
        if db.starts_with("postgres://") || db.starts_with("postgresql://") {
            return Ok(Self {
                url: db.into(),
                backend: Backend::Postgres,
            });
        }
        let path = db.strip_prefix("sqlite://").unwrap_or(db);
        if path.is_empty() || path.contains(['?', '#']) {
            return Err(bad(
                "a SQLite file path without '?' or '#', or a postgres:// URL",
            ));
        }
        Ok(Self {
            url: format!("sqlite://{path}?mode=rwc"),
            backend: Backend::Sqlite,
        })
    }

    /// The SQLite file, for messages (None for PostgreSQL).
    pub fn sqlite_path(&self) -> Option<&Path> {
        let rest = self.url.strip_prefix("sqlite://")?;
        Some(Path::new(rest.split('?').next().unwrap_or(rest)))
    }
}

/// The database, migrated to this build's schema.
#[derive(Debug, Clone)]
pub struct Store {
    pub(crate) pool: AnyPool,
    /// Which database it is.
    pub backend: Backend,
}

/// Settings that bound the database (SQLite only).
#[derive(Debug, Clone, Copy, Default)]
pub struct StoreLimits {
    /// At most this many 4 KiB pages (`PRAGMA max_page_count`): writes past it fail as a full
    /// disk would, so an operator can cap the file.
    pub max_pages: Option<u64>,
}

impl Store {
    /// Connects to `db` and applies the migrations it lacks.
    pub async fn open(db: &DbLocation, limits: StoreLimits) -> Result<Self, ServiceError> {
        sqlx::any::install_default_drivers();
        let options = AnyConnectOptions::from_str(&db.url)?;
        let backend = db.backend;
        let pool = AnyPoolOptions::new()
            .max_connections(if backend == Backend::Sqlite { 4 } else { 8 })
            .after_connect(move |conn, _| {
                Box::pin(async move {
                    if backend == Backend::Sqlite {
                        conn.execute(
                            "PRAGMA journal_mode = WAL; PRAGMA foreign_keys = ON; \
                             PRAGMA synchronous = FULL; PRAGMA busy_timeout = 10000;",
                        )
                        .await?;
                        if let Some(pages) = limits.max_pages {
                            conn.execute(format!("PRAGMA max_page_count = {pages};").as_str())
                                .await?;
                        }
                    }
                    Ok(())
                })
            })
            .connect_with(options)
            .await
            .map_err(|e| ServiceError::Open {
                db: db
                    .sqlite_path()
                    .map_or_else(|| redact(&db.url), |p| p.display().to_string()),
                message: e.to_string(),
            })?;
        schema::migrate(&pool, backend).await?;
        Ok(Self { pool, backend })
    }

    /// Closes every connection (SQLite checkpoints its write-ahead log).
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

/// A database URL without its password, for messages.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let user = &url[s + 3..at];
            let name = user.split(':').next().unwrap_or("");
            format!("{}{}@{}", &url[..s + 3], name, &url[at + 1..])
        }
        _ => url.to_string(),
    }
}
