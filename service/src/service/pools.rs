//! Pools, invites and joining: what the admin sets up and how an annotator gets a token.

use serde::{Deserialize, Serialize};

use ddt_learn::dataset::file::fingerprint;

use crate::auth::{self, TokenKind};
use crate::error::ServiceError;
use crate::service::{live_pool, LivePool, Service};
use crate::store::{AnnotatorRow, InviteRow, NewPool, PoolRow};

/// How a pool is labelled (the upload's query string).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoolParams {
    /// The pool's name: 1 to 64 letters, digits, '.', '_' or '-', not starting with '.'.
    pub name: String,
    /// Annotators per pair (default: the service's `--overlap`).
    pub overlap: Option<usize>,
    /// `random` (the default) or `uncertain` (the live tree's most uncertain pairs first, once
    /// it exists).
    pub rule: Option<String>,
    /// Lease of a handed-out pair, seconds (default: the service's).
    pub lease_s: Option<f64>,
    /// Seeds the pool's random order (default 0).
    pub seed: Option<u64>,
}

/// A pool, as the API lists it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PoolSummary {
    /// Its id.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// The dataset file's fingerprint.
    pub fingerprint: String,
    /// The environment.
    pub environment: String,
    /// Its pairs.
    pub pairs: usize,
    /// Of which handed out to label: its training pairs (validation pairs stay its own check).
    pub to_label: usize,
    /// Annotators per pair.
    pub overlap: usize,
    /// How the next pair is chosen.
    pub rule: String,
    /// Lease, seconds.
    pub lease_s: f64,
}

/// An invite link, shown once.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Invite {
    /// Its id (to revoke it).
    pub id: i64,
    /// The secret invite (a token of its own).
    pub invite: String,
    /// The link that opens the label tab on it.
    pub url: String,
    /// It stops working then (ms since the epoch).
    pub expires_ms: i64,
}

/// What joining gives an annotator.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Joined {
    /// Their token (the browser keeps it).
    pub token: String,
    /// Their id.
    pub annotator: i64,
    /// Their name.
    pub name: String,
    /// The pool.
    pub pool: PoolSummary,
}

/// Checks a pool's or an annotator's name.
pub fn check_name(field: &str, name: &str) -> Result<(), ServiceError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(ServiceError::bad(
            field,
            "1 to 64 letters, digits, '.', '_' or '-', not starting with '.' (no path characters)",
            format!("{name:?}"),
        ))
    }
}

pub(crate) fn summary(pool: &LivePool) -> PoolSummary {
    let row = &pool.row;
    PoolSummary {
        to_label: pool.queue.to_label(),
        id: row.id,
        name: row.name.clone(),
        fingerprint: row.fingerprint.clone(),
        environment: row.environment.clone(),
        pairs: row.pairs as usize,
        overlap: row.overlap as usize,
        rule: row.rule.clone(),
        lease_s: row.lease_ms as f64 / 1000.0,
    }
}

impl Service {
    /// Stores `file` (a dataset file, checked by the dataset reader) as a new pool.
    pub async fn create_pool(
        &self,
        params: &PoolParams,
        file: Vec<u8>,
    ) -> Result<PoolSummary, ServiceError> {
        check_name("name", &params.name)?;
        let overlap = params.overlap.unwrap_or(self.settings.overlap);
        if !(1..=64).contains(&overlap) {
            return Err(ServiceError::bad(
                "overlap",
                "1 to 64 annotators per pair",
                overlap,
            ));
        }
        let rule = params.rule.clone().unwrap_or_else(|| "random".into());
        if !matches!(rule.as_str(), "random" | "uncertain") {
            return Err(ServiceError::bad("rule", "random or uncertain", rule));
        }
        let lease_ms = match params.lease_s {
            Some(s) if !(1.0..=30.0 * 86_400.0).contains(&s) => {
                return Err(ServiceError::bad("lease_s", "1 s to 30 days", s))
            }
            Some(s) => (s * 1000.0) as i64,
            None => self.settings.lease_ms,
        };
        let row = PoolRow {
            id: 0,
            name: params.name.clone(),
            fingerprint: fingerprint(&file),
            environment: String::new(),
            pairs: 0,
            overlap: overlap as i64,
            rule,
            lease_ms,
            seed: params.seed.unwrap_or(0) as i64,
            created_ms: crate::clock::now_ms(),
        };
        let mut live = live_pool(row, &file)?;
        live.row.environment = live.dataset.meta.environment.clone();
        live.row.pairs = live.dataset.pairs.len() as i64;
        let id = self
            .store
            .insert_pool(&NewPool {
                row: live.row.clone(),
                file,
            })
            .await?;
        live.row.id = id;
        live.batches.push(crate::store::BatchRow {
            pool_id: id,
            fingerprint: live.row.fingerprint.clone(),
            first_pair: 0,
            pairs: live.row.pairs,
            created_ms: live.row.created_ms,
        });
        let out = summary(&live);
        self.hub().pools.insert(id, live);
        Ok(out)
    }

    /// Every pool.
    pub fn pools(&self) -> Vec<PoolSummary> {
        let hub = self.hub();
        let mut out: Vec<PoolSummary> = hub.pools.values().map(summary).collect();
        out.sort_by_key(|p| p.id);
        out
    }

    /// A new invite link to `pool` for the annotator `name` (unique in the pool).
    pub async fn invite(
        &self,
        pool: i64,
        name: &str,
        expires_in_s: Option<f64>,
    ) -> Result<Invite, ServiceError> {
        check_name("name", name)?;
        let expires_in_ms = match expires_in_s {
            Some(s) if !(1.0..=365.0 * 86_400.0).contains(&s) => {
                return Err(ServiceError::bad("expires_in_s", "1 s to 365 days", s))
            }
            Some(s) => (s * 1000.0) as i64,
            None => self.settings.invite_ms,
        };
        {
            let hub = self.hub();
            if !hub.pools.contains_key(&pool) {
                return Err(ServiceError::NotFound(format!("no pool {pool}")));
            }
            if hub
                .invites
                .values()
                .any(|i| i.pool_id == pool && i.name == name)
            {
                return Err(ServiceError::Conflict(format!(
                    "pool {pool} has an invite for {name:?} already: pick another name"
                )));
            }
        }
        let secret = auth::new_secret()?;
        let now = crate::clock::now_ms();
        let mut row = InviteRow {
            id: 0,
            pool_id: pool,
            name: name.into(),
            secret_hash: auth::hash_secret(&secret),
            expires_ms: now + expires_in_ms,
            revoked: false,
            created_ms: now,
        };
        row.id = self.store.insert_invite(&row).await?;
        let invite = auth::token(TokenKind::Invite, Some(row.id), &secret);
        let out = Invite {
            id: row.id,
            url: format!("{}/?invite={invite}", self.settings.public_url),
            invite,
            expires_ms: row.expires_ms,
        };
        self.hub().invites.insert(row.id, row);
        Ok(out)
    }

    /// Revokes an invite: it cannot be used, and the token of whoever joined with it stops.
    pub async fn revoke(&self, invite: i64) -> Result<(), ServiceError> {
        if !self.hub().invites.contains_key(&invite) {
            return Err(ServiceError::NotFound(format!("no invite {invite}")));
        }
        self.store.revoke_invite(invite).await?;
        if let Some(i) = self.hub().invites.get_mut(&invite) {
            i.revoked = true;
        }
        Ok(())
    }

    /// Turns an invite into an annotator's token (once per invite).
    pub async fn join(&self, invite: &str) -> Result<Joined, ServiceError> {
        let unknown = || ServiceError::Unauthorized("not an invite of this service".into());
        let Some((Some(id), secret)) = auth::parse_token(TokenKind::Invite, invite) else {
            return Err(unknown());
        };
        let row = self.hub().invites.get(&id).cloned().ok_or_else(unknown)?;
        if !auth::secret_matches(secret, &row.secret_hash) {
            return Err(unknown());
        }
        let now = crate::clock::now_ms();
        if row.revoked {
            return Err(ServiceError::Forbidden(format!("invite {id} was revoked")));
        }
        if row.expires_ms <= now {
            return Err(ServiceError::Forbidden(format!(
                "invite {id} expired {} s ago",
                (now - row.expires_ms) / 1000
            )));
        }
        let token_secret = auth::new_secret()?;
        let mut a = AnnotatorRow {
            id: 0,
            pool_id: row.pool_id,
            invite_id: id,
            name: row.name.clone(),
            secret_hash: auth::hash_secret(&token_secret),
            joined_ms: now,
        };
        a.id = self.store.insert_annotator(&a).await?.ok_or_else(|| {
            ServiceError::Forbidden(format!("invite {id} was used already: ask for a new one"))
        })?;
        let mut hub = self.hub();
        let pool = hub
            .pools
            .get(&a.pool_id)
            .map(summary)
            .ok_or_else(|| ServiceError::NotFound(format!("no pool {}", a.pool_id)))?;
        let out = Joined {
            token: auth::token(TokenKind::Annotator, Some(a.id), &token_secret),
            annotator: a.id,
            name: a.name.clone(),
            pool,
        };
        hub.annotators.insert(a.id, a);
        Ok(out)
    }
}
